"""Sampling from a SampleSpaceTree: exact uniformity (chi-square), sample_near, batches."""

import numpy as np
import pytest
from dense_tree_model import DenseModel
from scipy import stats

from shrink_sampler import SampleSpaceTree
from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion
from shrink_sampler.tree.sample_space_tree import BufferedSampler, NoFreeSpaceError

P_MIN = 0.001


def irregular_tree(d, depth, periodic, seed):
    rng = np.random.default_rng(seed)
    low = np.array([-5.0, -3.0, -np.pi, -1.0][:d])
    high = np.array([5.0, 3.0, np.pi, 1.5][:d])
    tree = SampleSpaceTree(low, high, depth, periodic=np.array(periodic[:d]))
    model = DenseModel(tree)
    n = 1 << depth
    for _ in range(4):
        region = DiscRegion(rng.uniform(low[:2], high[:2]), rng.uniform(0.8, 2.0))
        model.apply(model.voxel_mask_region(region), True)
        tree.carve_region(region)
    region = RoundedRectangleRegion(rng.uniform(low[:2], high[:2]), (1.5, 0.4), 0.7, 0.3)
    model.apply(model.voxel_mask_region(region), True)
    tree.carve_region(region)
    keys = rng.integers(0, n, size=(n ** d // 5, d))  # scattered single voxels
    model.apply(_mask(model, keys), True)
    tree.carve_voxels(keys)
    restore = rng.integers(0, n, size=(n ** d // 10, d))
    model.apply(_mask(model, restore), False)
    tree.restore_voxels(restore)
    model.check()
    assert 0.15 < tree.free_fraction < 0.9
    return tree, model


def _mask(model, keys):
    mask = np.zeros(model.removed.shape, dtype=bool)
    mask[tuple(keys.T)] = True
    return mask


def chi_square_p(observed, expected):
    keep = expected >= 5
    assert keep.sum() >= 4
    assert observed[~keep].sum() <= 5 * max(1, (~keep).sum())
    obs, exp = observed[keep], expected[keep]
    exp = exp * obs.sum() / exp.sum()
    return stats.chisquare(obs, exp).pvalue


@pytest.mark.parametrize("d,depth,periodic,seed", [
    (2, 4, [False, True], 1),
    (3, 3, [False, False, True], 2),
    (4, 2, [False, False, True, False], 3),
])
def test_sample_is_uniform_over_free_voxels(d, depth, periodic, seed):
    tree, model = irregular_tree(d, depth, periodic, seed)
    rng = np.random.default_rng(100 + seed)
    n = 200_000
    points = tree.sample(n, rng)
    assert points.shape == (n, d)
    assert ((points >= tree.low) & (points <= tree.high)).all()
    assert tree.is_free(points).all()
    keys = tree.voxel_keys(points)
    flat = np.ravel_multi_index(tuple(keys.T), model.removed.shape)
    counts = np.bincount(flat, minlength=model.removed.size)
    free = ~model.removed.reshape(-1)
    assert counts[~free].sum() == 0
    expected = free * (n / free.sum())
    assert chi_square_p(counts.astype(float), expected) > P_MIN
    # Per-axis marginals at 4 sub-bins per voxel (periodic axes included), and uniformity
    # of the position inside the voxel.
    for a in range(d):
        sub = np.floor((points[:, a] - tree.low[a]) / tree.voxel_size[a] * 4).astype(int)
        sub = np.minimum(sub, 4 * model.n - 1)
        observed = np.bincount(sub, minlength=4 * model.n).astype(float)
        free_per_slice = np.moveaxis(~model.removed, a, 0).reshape(model.n, -1).sum(axis=1)
        expected = np.repeat(free_per_slice, 4) * (n / (4 * free.sum()))
        assert chi_square_p(observed, expected) > P_MIN, f"axis {a}"
        fraction = (points[:, a] - tree.low[a]) / tree.voxel_size[a] - keys[:, a]
        assert stats.kstest(fraction, "uniform").pvalue > P_MIN


def overlap_1d(tree, a, lo, hi):
    """Length of overlap of each voxel on axis a with [lo, hi] (wrapped if periodic)."""
    n = 1 << tree.depth
    v_lo = tree.low[a] + np.arange(n) * tree.voxel_size[a]
    v_hi = v_lo + tree.voxel_size[a]
    period = tree.high[a] - tree.low[a]
    shifts = range(-2, 3) if tree.periodic[a] else [0]
    total = np.zeros(n)
    for m in shifts:
        total += np.clip(np.minimum(v_hi, hi - m * period) - np.maximum(v_lo, lo - m * period), 0, None)
    return total


@pytest.mark.parametrize("center,distance", [
    ((0.3, 2.9), (1.7, 1.1)),     # wraps across the periodic seam on axis 1
    ((-4.8, 0.0), (2.0, 0.7)),    # clipped at the lower bound of axis 0
    ((1.0, -0.5), (0.4, 0.25)),   # small, not voxel aligned
])
def test_sample_near_is_uniform_over_free_part_of_box(center, distance):
    tree, model = irregular_tree(2, 4, [False, True], 7)
    # Axis 1 from -3 to 3 is periodic here: scale y centre into the box.
    rng = np.random.default_rng(5)
    n = 100_000
    points = tree.sample_near(np.array(center), np.array(distance), n, rng)
    assert tree.is_free(points).all()
    # Inside the (wrapped) neighbourhood.
    dx = np.abs(points[:, 0] - center[0])
    period = tree.high[1] - tree.low[1]
    dy = np.abs((points[:, 1] - center[1] + period / 2) % period - period / 2)
    assert (dx <= distance[0] + 1e-12).all() and (dy <= distance[1] + 1e-12).all()
    weight = np.outer(overlap_1d(tree, 0, center[0] - distance[0], center[0] + distance[0]),
                      overlap_1d(tree, 1, center[1] - distance[1], center[1] + distance[1]))
    weight[model.removed] = 0
    keys = tree.voxel_keys(points)
    counts = np.bincount(np.ravel_multi_index(tuple(keys.T), model.removed.shape),
                         minlength=model.removed.size).astype(float)
    assert counts[weight.reshape(-1) == 0].sum() == 0
    expected = weight.reshape(-1) / weight.sum() * n
    assert chi_square_p(counts, expected) > P_MIN


def test_sample_near_edge_cases():
    tree = SampleSpaceTree([0, 0], [4, 4], 2, periodic=[False, True])
    rng = np.random.default_rng(0)
    tree.carve_box([0, 0], [2, 4])
    with pytest.raises(NoFreeSpaceError, match="no free volume"):
        tree.sample_near([1.0, 2.0], 0.9, 5, rng)
    with pytest.raises(NoFreeSpaceError):
        tree.sample_near([-3.0, 2.0], 0.5, 5, rng)  # neighbourhood outside the box
    pts = tree.sample_near([1.0, 2.0], np.inf, 1000, rng)  # whole tree
    assert (pts[:, 0] >= 2).all()
    pts = tree.sample_near([100.0, 2.0], [98.5, 0.1], 1000, rng)  # clipped to [1.5, 4]
    assert (pts[:, 0] >= 2).all() and (np.abs(pts[:, 1] - 2) <= 0.1).all()
    assert tree.sample_near([3.0, 2.0], 0.1, 0, rng).shape == (0, 2)
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="distance"):
            tree.sample_near([3.0, 2.0], bad, 1, rng)
    with pytest.raises(ValueError, match="center"):
        tree.sample_near([3.0, np.nan], 0.1, 1, rng)
    with pytest.raises(ValueError, match="n must"):
        tree.sample(-1, rng)


def test_sample_exhaustion_and_last_free_voxel():
    tree = SampleSpaceTree([0, 0, 0], [1, 1, 1], 3)
    rng = np.random.default_rng(1)
    tree.carve_box([0, 0, 0], [1, 1, 1])
    tree.restore_voxels(np.array([[5, 2, 7]]))
    pts = tree.sample(500, rng)
    assert (tree.voxel_keys(pts) == [5, 2, 7]).all()
    tree.carve_voxels(np.array([[5, 2, 7]]))
    with pytest.raises(NoFreeSpaceError):
        tree.sample(1, rng)


def test_buffered_sampler_never_hands_out_carved_space():
    tree = SampleSpaceTree([-5, -3, -np.pi], [5, 3, np.pi], 6, periodic=[False, False, True])
    rng = np.random.default_rng(3)
    sampler = BufferedSampler(tree, rng, batch_size=500)
    first = np.array([sampler.draw() for _ in range(50)])
    assert tree.is_free(first).all()
    for step in range(30):
        # Carve around the next points of the batch so that the re-check must act.
        upcoming = sampler.peek(3)  # the next ones to be handed out
        for q in upcoming:
            tree.carve_region(DiscRegion(q[:2], 0.4))
        drawn = np.array([sampler.draw() for _ in range(20)])
        assert tree.is_free(drawn).all(), f"step {step}"
    # After a restore the batch is drawn afresh (restored space becomes reachable).
    grows = tree.grow_count
    tree.restore_box(tree.low, tree.high)
    assert tree.grow_count == grows + 1
    drawn = np.array([sampler() for _ in range(200)])
    assert tree.is_free(drawn).all()
    with pytest.raises(ValueError):
        BufferedSampler(tree, rng, batch_size=0)
    with pytest.raises(ValueError):
        BufferedSampler(tree, rng, check_size=0)


def test_buffered_sampler_checks_lazily_in_chunks():
    tree = SampleSpaceTree([0, 0], [1, 1], 5)
    rng = np.random.default_rng(8)
    sampler = BufferedSampler(tree, rng, batch_size=1000, check_size=16)
    sampler.draw()
    # Carve the whole left half: later samples there must be rejected chunk by chunk.
    tree.carve_box([0, 0], [0.5, 1])
    drawn = np.array([sampler.draw() for _ in range(600)])
    assert (drawn[:, 0] >= 0.5).all()
    # The same point drawn twice would mean rows were handed out twice.
    assert np.unique(drawn, axis=0).shape[0] == drawn.shape[0]


def _reference_draws(tree_args, carves, n, seed, batch_size):
    """The hand-outs of a buffer that re-checks every remaining row after every carve (brute force)."""
    tree = SampleSpaceTree(*tree_args)
    rng = np.random.default_rng(seed)
    rows, out = [], []
    for i in range(n):
        if i in carves:
            tree.carve_region(carves[i])
            rows = [r for r in rows if tree.is_free(r[None, :])[0]]
        if not rows:
            rows = list(tree.sample(batch_size, rng))
        out.append(rows.pop(0))
    return np.array(out)


@pytest.mark.parametrize("check_size", [1, 7, 128])
def test_buffered_draws_hand_out_what_a_full_recheck_would_whatever_the_chunks(check_size):
    tree_args = ([-5, -3], [5, 3], 7)
    rng = np.random.default_rng(12)
    centers = rng.uniform([-5, -3], [5, 3], size=(60, 2))
    carves = {int(i): DiscRegion(c, 0.6) for i, c in zip(rng.choice(3000, 60, replace=False), centers)}
    reference = _reference_draws(tree_args, carves, 3000, 13, 200)
    tree = SampleSpaceTree(*tree_args)
    sampler = BufferedSampler(tree, np.random.default_rng(13), batch_size=200, check_size=check_size)
    drawn = []
    for i in range(3000):
        if i in carves:
            tree.carve_region(carves[i])
        drawn.append(sampler.draw().copy())
        assert tree.is_free(drawn[-1][None, :])[0]  # free when handed out
    np.testing.assert_array_equal(np.array(drawn), reference)
