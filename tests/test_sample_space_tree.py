"""SampleSpaceTree against a dense boolean grid, plus queries and edge cases."""

import numpy as np
import pytest
from dense_tree_model import DenseModel
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shrink_sampler import SampleSpaceTree
from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion
from shrink_sampler.tree.regions import BoxRegion, Region
from shrink_sampler.tree.sample_space_tree import NoFreeSpaceError

DEPTHS = {1: 5, 2: 4, 3: 3, 4: 2}


def make_tree(d, depth, periodic):
    low = np.array([-1.0, 0.0, -np.pi, 2.0][:d])
    high = np.array([3.0, 6.0, np.pi, 2.5][:d])
    return SampleSpaceTree(low, high, depth, periodic=np.array(periodic[:d], dtype=bool))


def offgrid(tree, rng, u):
    """A coordinate at voxel units u + a fraction kept well away from voxel faces."""
    return tree.low + (u + rng.uniform(0.1, 0.9, size=tree.d)) * tree.voxel_size


def run_operation(tree, model, op, rng):
    kind, carve = op
    n = 1 << tree.depth
    if kind == "voxels":
        keys = rng.integers(0, n, size=(rng.integers(0, 12), tree.d))
        if rng.random() < 0.3 and keys.size:  # a compact block, so that pruning happens
            corner = rng.integers(0, n, size=tree.d)
            side = 1 << rng.integers(0, tree.depth + 1)
            corner = corner // side * side
            grid = np.stack(np.meshgrid(*[np.arange(side)] * tree.d, indexing="ij"), -1).reshape(-1, tree.d)
            keys = corner + grid
        mask = np.zeros(model.removed.shape, dtype=bool)
        mask[tuple(keys.T)] = True
        got = tree.carve_voxels(keys) if carve else tree.restore_voxels(keys)
    elif kind == "box":
        a = rng.integers(-2, n + 1, size=tree.d).astype(float)
        b = a + rng.integers(1, n + 2, size=tree.d)
        lo, hi = offgrid(tree, rng, a), offgrid(tree, rng, b)
        for ax in range(tree.d):  # wrapping form lo > hi on some periodic axes
            if tree.periodic[ax] and rng.random() < 0.3:
                lo[ax], hi[ax] = offgrid(tree, rng, rng.integers(0, n, tree.d))[ax], offgrid(tree, rng, rng.integers(0, n, tree.d))[ax]
        mask = model.voxel_mask_inside_box(lo, hi)
        got = tree.carve_box(lo, hi) if carve else tree.restore_box(lo, hi)
    else:
        centre = tree.low[:2] + rng.random(2) * (tree.high[:2] - tree.low[:2])
        size = float(np.min(tree.high[:2] - tree.low[:2]))
        if kind == "disc":
            region = DiscRegion(centre, rng.uniform(0.05, 0.5) * size, axes=(0, 1))
        else:
            region = RoundedRectangleRegion(centre, rng.uniform(0, 0.3, 2) * size, rng.uniform(-4, 4),
                                            rng.uniform(0, 0.2) * size, axes=(1, 0))
        mask = model.voxel_mask_region(region)
        got = tree.carve_region(region) if carve else tree.restore_region(region)
    expected = model.apply(mask, carve)
    assert got == expected


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    d=st.sampled_from([1, 2, 3, 4]),
    periodic=st.lists(st.booleans(), min_size=4, max_size=4),
    seed=st.integers(0, 2**32 - 1),
    ops=st.lists(st.tuples(st.sampled_from(["voxels", "box", "disc", "rounded"]), st.booleans()),
                 min_size=1, max_size=12),
)
def test_random_carve_restore_sequences_match_dense_grid(d, periodic, seed, ops):
    rng = np.random.default_rng(seed)
    tree = make_tree(d, DEPTHS[d], periodic)
    model = DenseModel(tree)
    model.check(rng)
    for op in ops:
        if d == 1 and op[0] in ("disc", "rounded"):
            op = ("box", op[1])
        before = tree.mutation_count
        run_operation(tree, model, op, rng)
        model.check(rng)
        assert tree.mutation_count >= before


@pytest.mark.parametrize("d", [1, 2, 3, 4])
def test_deterministic_sequence_all_dimensions(d):
    rng = np.random.default_rng(d)
    tree = make_tree(d, DEPTHS[d], [False, True, True, False])
    model = DenseModel(tree)
    kinds = ["voxels", "box"] + (["disc", "rounded"] if d >= 2 else [])
    for i in range(40):
        run_operation(tree, model, (kinds[i % len(kinds)], rng.random() < 0.65), rng)
        model.check(rng)


def test_memory_grows_with_boundary_not_volume():
    tree = SampleSpaceTree([0, 0, 0], [1, 1, 1], 6)
    tree.carve_box([0, 0, 0], [0.5, 0.5, 0.5])  # one whole octant: a single sentinel
    assert tree.node_count == 1
    assert tree.removed_voxels == 64**3 // 8
    tree.check_invariants()
    tree.carve_box([0, 0, 0], [1, 1, 1])
    assert tree.free_voxels == 0 and tree.node_count == 1
    tree.restore_box([-1, -1, -1], [2, 2, 2])
    assert tree.free_voxels == tree.total_voxels and tree.node_count == 1
    tree.check_invariants()


def test_region_protocol_forms_agree():
    """A region with every optional member, one with the defaults, one implementing all five
    itself without inheriting, and one whose intersects() is always (conservatively) True."""
    disc = DiscRegion((1.0, 1.0), 0.7)

    class Defaults(Region):  # no axes, bounds or classify: the descent tests every box
        def contains(self, lo, hi):
            return disc.contains(lo, hi)

        def intersects(self, lo, hi):
            return disc.intersects(lo, hi)

    class AlwaysIntersects(Defaults):
        def intersects(self, lo, hi):
            return np.ones(lo.shape[0], dtype=bool)

    class Structural:  # satisfies the protocol without inheriting from it
        axes = (0, 1)

        def contains(self, lo, hi):
            return disc.contains(lo, hi)

        def intersects(self, lo, hi):
            return disc.intersects(lo, hi)

        def bounds(self):
            return disc.bounds()

        def classify(self, lo, hi):
            return disc.classify(lo, hi)

    trees = []
    for region in (disc, Defaults(), AlwaysIntersects(), Structural()):
        tree = SampleSpaceTree([0, 0, 0], [2, 2, 1], 4)
        tree.carve_region(region)
        tree.check_invariants()
        trees.append(tree)
    assert trees[0] == trees[1] == trees[2] == trees[3]
    assert trees[0].removed_voxels > 0
    # The defaults: all axes, no bounds, classify() from contains() and intersects().
    assert Defaults().axes is None and Defaults().bounds() is None
    lo, hi = np.array([[0.9, 0.9, 0.0], [0.0, 0.0, 0.0], [1.9, 1.9, 0.0]]), np.array([[1.1, 1.1, 1.0], [1.0, 1.0, 1.0], [2.0, 2.0, 1.0]])
    assert Defaults().classify(lo, hi).tolist() == disc.classify(lo, hi).tolist() == [2, 1, 0]
    with pytest.raises(TypeError):
        Region()  # contains and intersects are required
    # Plain callables are not regions.
    with pytest.raises(AttributeError):
        trees[0].carve_region(disc.contains)

    class FloatAnswers(Defaults):
        def contains(self, lo, hi):
            return np.ones(lo.shape[0])

    with pytest.raises(ValueError, match="region.contains must return a .* bool array"):
        trees[0].carve_region(FloatAnswers())
    with pytest.raises(ValueError, match="axes"):
        trees[0].carve_region(DiscRegion((0, 0), 1, axes=(0, 5)))


def test_is_free_boundaries_and_errors():
    tree = SampleSpaceTree([0, 0], [4, 4], 2, periodic=[False, True])
    tree.carve_voxels(np.array([[3, 3], [0, 0]]))
    # A point on the upper bound belongs to the last voxel; low to the first.
    assert tree.is_free(np.array([[4.0, 4.0], [0.0, 0.0], [3.5, 0.5]])).tolist() == [False, False, True]
    # Half-open voxels: x = 1.0 is in voxel 1, not voxel 0.
    assert tree.is_free(np.array([[1.0, 0.5]])).tolist() == [True]
    assert tree.voxel_keys(np.array([[1.0, 0.999999], [4.0, 4.0]])).tolist() == [[1, 0], [3, 3]]
    # Periodic axis wraps values beyond the box; the other axis refuses them, naming the row.
    assert tree.is_free(np.array([[0.5, 4.5], [0.5, -0.5]])).tolist() == [False, True]
    with pytest.raises(ValueError, match="row 1"):
        tree.is_free(np.array([[1.0, 1.0], [4.0001, 1.0]]))
    with pytest.raises(ValueError, match="row 2.*not finite"):
        tree.is_free(np.array([[1.0, 1.0], [1.0, 1.0], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="shape"):
        tree.is_free(np.array([1.0, 1.0]))
    assert tree.is_free(np.zeros((0, 2))).shape == (0,)
    with pytest.raises(ValueError, match="row 0"):
        tree.carve_voxels(np.array([[4, 0]]))
    with pytest.raises(ValueError, match="integer"):
        tree.carve_voxels(np.array([[0.5, 0.0]]))


@pytest.mark.parametrize("kwargs,match", [
    (dict(low=[0, 0], high=[1, 1], depth=0), "depth must be >= 1"),
    (dict(low=[0, 0], high=[1, 1], depth=32), "exceeds 62"),
    (dict(low=[0, 0], high=[1, 1], depth=2.5), "integer"),
    (dict(low=[0, 1], high=[1, 1], depth=2), "axis 1"),
    (dict(low=[0, 2], high=[1, 1], depth=2), "low must be < high"),
    (dict(low=[0, 0], high=[1, np.inf], depth=2), "finite"),
    (dict(low=[0, 0], high=[1], depth=2), "shape"),
    (dict(low=[0] * 7, high=[1] * 7, depth=2), "d = 7"),
    (dict(low=[0, 0], high=[1, 1], depth=2, periodic=[True]), "periodic"),
])
def test_constructor_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SampleSpaceTree(**kwargs)


def test_largest_allowed_depths():
    assert SampleSpaceTree([0], [1], 62).total_voxels == 2**62
    tree = SampleSpaceTree([0] * 6, [1] * 6, 10)
    # Aligned with level-2 nodes: cheap even though the box holds 2**48 voxels.
    assert tree.carve_box([0.25] * 6, [0.5] * 6) == 2**48
    tree.carve_voxels(np.full((1, 6), 1023))
    tree.check_invariants()
    assert not tree.is_free(np.array([[0.3] * 6, [1.0] * 6])).any()
    assert tree.is_free(np.array([[0.2] * 6]))[0]
    assert tree.is_free(tree.sample(100, np.random.default_rng(0))).all()


def test_empty_carves_change_nothing():
    tree = SampleSpaceTree([0, 0], [1, 1], 3)
    assert tree.carve_voxels(np.zeros((0, 2), dtype=int)) == 0
    assert tree.carve_box([0.1, 0.1], [0.2, 0.2]) == 0  # smaller than a voxel
    assert tree.carve_box([2, 2], [3, 3]) == 0  # outside
    assert tree.carve_region(DiscRegion((0.5, 0.5), 0.01)) == 0
    assert tree.restore_box([0, 0], [1, 1]) == 0  # nothing removed yet
    assert tree.mutation_count == 0 and tree.node_count == 1
    tree.check_invariants()
    assert tree.carve_box([0, 0], [0.25, 0.25]) == 4
    assert tree.mutation_count == 1
    assert tree.carve_box([0, 0], [0.25, 0.25]) == 0
    assert tree.mutation_count == 1
    with pytest.raises(ValueError, match="lo > hi"):
        tree.carve_box([0.5, 0.5], [0.2, 0.9])
    with pytest.raises(ValueError, match="NaN"):
        tree.carve_box([np.nan, 0], [1, 1])


def test_periodic_box_wraps():
    tree = SampleSpaceTree([0, -np.pi], [1, np.pi], 3, periodic=[False, True])
    step = 2 * np.pi / 8
    # yaw interval from 3 voxels below +pi through the seam to 1 voxel above -pi
    removed = tree.carve_box([0.0, np.pi - 3.01 * step], [1.0, -np.pi + 1.01 * step])
    assert removed == 8 * 4
    yaw_free = tree.is_free(np.column_stack([np.full(8, 0.5), -np.pi + (np.arange(8) + 0.5) * step]))
    assert yaw_free.tolist() == [False, True, True, True, True, False, False, False]
    # The same interval written with hi beyond the period.
    other = SampleSpaceTree([0, -np.pi], [1, np.pi], 3, periodic=[False, True])
    other.carve_box([0.0, np.pi - 3.01 * step], [1.0, np.pi + 1.01 * step])
    assert other == tree
    # An interval longer than the period covers the whole axis.
    assert other.carve_box([0.0, 0.0], [0.13, 100.0]) == 8 - 4  # 4 of them were removed already
    assert not other.is_free(np.column_stack([np.full(8, 0.05), -np.pi + (np.arange(8) + 0.5) * step])).any()


def test_fully_carved_tree():
    tree = SampleSpaceTree([0, 0, 0], [1, 1, 1], 3)
    assert tree.carve_region(BoxRegion([-1, -1, -1], [2, 2, 2])) == 512
    assert tree.free_volume == 0.0 and tree.free_fraction == 0.0
    assert tree.node_count == 1
    tree.check_invariants()
    assert not tree.is_free(np.array([[0.5, 0.5, 0.5]]))[0]
    with pytest.raises(NoFreeSpaceError):
        tree.sample(10, np.random.default_rng(0))
    with pytest.raises(NoFreeSpaceError):
        tree.sample_near([0.5, 0.5, 0.5], 0.2, 3, np.random.default_rng(0))
    with pytest.raises(NoFreeSpaceError):
        tree.sampler(np.random.default_rng(0)).draw()
    assert tree.fill_enclosed([0.5, 0.5, 0.5], 100) == 0


def test_volumes_and_sizes():
    tree = SampleSpaceTree([0, 0, -np.pi], [10, 6, np.pi], 4, periodic=[False, False, True])
    assert np.isclose(tree.total_volume, 10 * 6 * 2 * np.pi)
    assert tree.free_fraction == 1.0 and tree.free_volume == pytest.approx(tree.total_volume)
    tree.carve_region(DiscRegion((5, 3), 1.0))
    assert 0 < tree.free_fraction < 1
    assert tree.nbytes > 0 and tree.node_count > 1
    assert "SampleSpaceTree(d=3" in repr(tree)


def test_d4_depth7_works():
    rng = np.random.default_rng(4)
    tree = SampleSpaceTree([0, 0, -np.pi, -1.5], [10, 6, np.pi, 1.5], 7, periodic=[False, False, True, False])
    assert tree.carve_box([2.0, 2.0, -np.pi, -0.4], [4.0, 3.0, 0.0, 0.9]) > 0
    removed = tree.carve_region(DiscRegion((7.0, 4.0), 0.15))
    assert removed > 0
    tree.check_invariants()
    pts = tree.sample(5000, rng)
    assert tree.is_free(pts).all()
    assert not tree.is_free(np.array([[7.0, 4.0, 0.1, 0.2], [3.0, 2.5, -1.0, 0.0]])).any()
    restored = tree.restore_region(DiscRegion((7.0, 4.0), 0.15))
    assert restored == removed
    tree.check_invariants()


def test_bounds_shortcut_agrees_with_full_descent():
    """Regions with bounds() walk straight down to their cell; the result must not change."""

    class NoBounds(Region):
        def __init__(self, region):
            self.region = region

        @property
        def axes(self):
            return self.region.axes

        def contains(self, lo, hi):
            return self.region.contains(lo, hi)

        def intersects(self, lo, hi):
            return self.region.intersects(lo, hi)

    rng = np.random.default_rng(11)
    low, high = np.array([-5.0, -3.0, -np.pi]), np.array([5.0, 3.0, np.pi])
    regions = [DiscRegion(rng.uniform(low[:2], high[:2]), rng.uniform(0.05, 1.5)) for _ in range(8)]
    regions += [RoundedRectangleRegion(rng.uniform(low[:2], high[:2]), rng.uniform(0, 1, 2),
                                       rng.uniform(-3, 3), rng.uniform(0, 0.3)) for _ in range(4)]
    regions += [DiscRegion((20.0, 0.0), 1.0), DiscRegion((-4.9, 2.9), 0.5)]  # outside, corner
    fast = SampleSpaceTree(low, high, 6, periodic=[False, False, True])
    slow = SampleSpaceTree(low, high, 6, periodic=[False, False, True])
    for region in regions:
        assert fast.carve_region(region) == slow.carve_region(NoBounds(region))
        fast.check_invariants()
    assert fast == slow
    # A box of exactly one voxel is carved; a box inside one voxel carves nothing.
    tree = SampleSpaceTree([0, 0], [3, 3], 3)
    lo, hi = tree.voxel_bounds(np.array([[5, 2]]))
    assert tree.carve_region(BoxRegion(lo[0], hi[0])) == 1
    assert tree.carve_region(BoxRegion(lo[0] + [0.4, 0], hi[0] + [0.2, 0])) == 0
    assert not tree.is_free_voxel(np.array([[5, 2]]))[0]
    assert tree.removed_voxels == 1


@pytest.mark.parametrize("d", [2, 5, 6])
def test_a_region_that_is_one_whole_last_level_node(d):
    # The region is a node of the level above the voxels' parents, entirely inside: nothing
    # splits at the second-to-last level. (Six-joint arm carving hit this: with 64 cells per
    # node the descent tested that level in a batch of its own and found no cell to test.)
    depth = 4
    tree = SampleSpaceTree(np.zeros(d), np.ones(d), depth)
    side = 2.0 / (1 << depth)  # two voxels per axis: one node whose children are voxels
    lo = np.full(d, 3 * side)
    removed = tree.carve_box(lo, lo + side)
    tree.check_invariants()
    assert removed == tree.removed_voxels == 2 ** d
    block = 6 + ((np.arange(2 ** d)[:, None] >> np.arange(d)) & 1)  # voxel keys 6 and 7 on every axis
    assert not tree.is_free_voxel(block).any()
