"""The carve shortcuts: exact contained key ranges, the scalar free test, and carves that change nothing.

Each is checked against brute force (every voxel's float bounds, a dense boolean grid), and a
no-op or repeated carve must leave the tree exactly as it was: same canonical tables, same
counters, same draws from the same rng, and a later carve removing what the dense model does.
"""

from __future__ import annotations

import numpy as np
import pytest
from dense_tree_model import DenseModel

from shrink_sampler import SampleSpaceTree
from shrink_sampler.tree.voxel_codes import key_box_has_free
from shrink_sampler.tree.voxel_grid import VoxelGrid


def _brute_force_range(grid: VoxelGrid, lo: list[float], hi: list[float]):
    """Per axis, every k whose voxel [low + k size, low + (k + 1) size] lies in [lo, hi]."""
    k = np.arange(grid.cells)
    k_lo, k_hi = [], []
    for a in range(grid.d):
        v_lo = grid.low[a] + k * grid.voxel_size[a]
        v_hi = grid.low[a] + (k + 1) * grid.voxel_size[a]
        inside = np.flatnonzero((v_lo >= lo[a]) & (v_hi <= hi[a]))
        if inside.size == 0:
            return None
        assert np.array_equal(inside, np.arange(inside[0], inside[-1] + 1))  # one interval
        k_lo.append(int(inside[0]))
        k_hi.append(int(inside[-1]))
    return tuple(k_lo), tuple(k_hi)


def _edge_value(grid: VoxelGrid, a: int, rng: np.random.Generator) -> float:
    """A coordinate on, next to, between or beyond the voxel corners of axis ``a``."""
    k = int(rng.integers(-2, grid.cells + 3))
    corner = float(grid.low[a] + k * grid.voxel_size[a])
    choice = rng.integers(6)
    if choice == 0:
        return corner
    if choice == 1:
        return float(np.nextafter(corner, np.inf))
    if choice == 2:
        return float(np.nextafter(corner, -np.inf))
    if choice == 3:
        return corner + float(rng.random()) * float(grid.voxel_size[a])
    return [-np.inf, np.inf][int(rng.integers(2))] if choice == 4 else float(rng.uniform(-1e3, 1e3))


@pytest.mark.parametrize("seed", range(6))
def test_contained_key_range_equals_brute_force(seed):
    rng = np.random.default_rng(seed)
    d = int(rng.integers(1, 4))
    low = rng.uniform(-10, 10, d)
    grid = VoxelGrid(low, low + rng.uniform(0.01, 30, d), int(rng.integers(1, 7)))
    for _ in range(400):
        a_lo = [_edge_value(grid, a, rng) for a in range(d)]
        a_hi = [_edge_value(grid, a, rng) for a in range(d)]
        if rng.random() < 0.7:  # mostly proper boxes; the others are empty on some axis
            a_lo, a_hi = [min(p, q) for p, q in zip(a_lo, a_hi)], [max(p, q) for p, q in zip(a_lo, a_hi)]
        assert grid.contained_key_range(a_lo, a_hi) == _brute_force_range(grid, a_lo, a_hi), (a_lo, a_hi)


@pytest.mark.parametrize("d, depth", [(1, 6), (2, 5), (3, 4)])
def test_key_box_has_free_equals_dense(d, depth):
    rng = np.random.default_rng(d)
    tree = SampleSpaceTree([0.0] * d, [1.0] * d, depth)
    model = DenseModel(tree)
    n = 1 << depth
    unknown = 0
    for _ in range(60):
        lo = rng.uniform(-0.1, 1.0, d)
        hi = lo + rng.uniform(0.0, 0.6, d)
        model.apply(model.voxel_mask_inside_box(lo, hi), carve=True)
        tree.carve_box(lo, hi)
        for _ in range(20):
            k_lo = rng.integers(0, n, d)
            k_hi = np.minimum(k_lo + rng.integers(0, n // 2 + 1, d), n - 1)
            box = tuple(slice(a, b + 1) for a, b in zip(k_lo, k_hi))
            expected = bool((~model.removed[box]).any())
            assert key_box_has_free(tree._pool, k_lo.tolist(), k_hi.tolist(), budget=10**6) is expected
            small = key_box_has_free(tree._pool, k_lo.tolist(), k_hi.tolist(), budget=2)
            assert small in (expected, None)
            unknown += small is None
    assert unknown > 0  # the small budget did run out somewhere, so that path was taken


def _snapshot(tree: SampleSpaceTree) -> tuple:
    return tree.to_bytes(), tree.mutation_count, tree.grow_count, tree.removed_voxels, tree.node_count


@pytest.mark.parametrize("periodic", [False, True])
def test_noop_and_repeated_carves_change_nothing_and_later_carves_match_dense(periodic):
    d = 3
    tree = SampleSpaceTree([0.0] * d, [8.0] * d, 5, periodic=np.array([False, False, periodic]))
    twin = SampleSpaceTree([0.0] * d, [8.0] * d, 5, periodic=np.array([False, False, periodic]))
    model = DenseModel(tree)
    rng = np.random.default_rng(3)
    size = float(tree.voxel_size[0])
    carved = []
    for _ in range(40):
        lo = rng.uniform(0.0, 7.0, d)
        hi = lo + rng.uniform(0.5, 3.0, d)
        expected = model.apply(model.voxel_mask_inside_box(lo, hi), carve=True)
        assert tree.carve_box(lo, hi) == expected
        twin.carve_box(lo, hi)
        carved.append((lo, hi))
        before = _snapshot(tree)
        # Carves that remove nothing: inside one voxel, straddling a voxel face but holding
        # no whole voxel, the same box again (as arrays, as lists, as other float objects),
        # and a box inside one carved before.
        corner = np.floor(rng.uniform(0.0, 7.0, d) / size) * size
        noops = [(corner + 0.1 * size, corner + 0.9 * size), (corner - 0.4 * size, corner + 0.5 * size),
                 (lo, hi), (lo.tolist(), hi.tolist()), (lo.copy(), hi.copy())]
        old_lo, old_hi = carved[int(rng.integers(len(carved)))]
        noops.append((old_lo + 0.25 * (old_hi - old_lo), old_hi - 0.25 * (old_hi - old_lo)))
        for n_lo, n_hi in noops:
            assert tree.carve_box(n_lo, n_hi) == 0
            assert _snapshot(tree) == before
        assert tree == twin
        tree.check_invariants()
    # Same free set, so the same draws from equal generators.
    assert np.array_equal(tree.sample(500, np.random.default_rng(9)), twin.sample(500, np.random.default_rng(9)))
    assert np.array_equal(model.removed.reshape(-1), ~tree.is_free_voxel(model.keys))


def test_a_restore_makes_a_remembered_box_carvable_again():
    tree = SampleSpaceTree([0.0, 0.0], [1.0, 1.0], 6)
    model = DenseModel(tree)
    lo, hi = np.array([0.1, 0.2]), np.array([0.7, 0.9])
    full = model.apply(model.voxel_mask_inside_box(lo, hi), carve=True)
    assert tree.carve_box(lo, hi) == full > 0
    assert tree.carve_box(lo, hi) == 0
    part_lo, part_hi = np.array([0.3, 0.3]), np.array([0.5, 0.6])
    freed = model.apply(model.voxel_mask_inside_box(part_lo, part_hi), carve=False)
    assert tree.restore_box(part_lo, part_hi) == freed > 0
    assert tree.carve_box(lo, hi) == freed  # not taken for carved: the restore freed some of it
    model.apply(model.voxel_mask_inside_box(lo, hi), carve=True)
    assert tree.carve_box(part_lo, part_hi) == 0
    assert np.array_equal(model.removed.reshape(-1), ~tree.is_free_voxel(model.keys))


def test_bad_boxes_are_refused_even_after_a_remembered_carve():
    tree = SampleSpaceTree([0.0, 0.0], [1.0, 1.0], 4)
    tree.carve_box([0.1, 0.1], [0.6, 0.6])
    with pytest.raises(ValueError):
        tree.carve_box([0.1, 0.1, 0.6], [0.6])  # the same numbers, split otherwise
    with pytest.raises(ValueError):
        tree.carve_box([float("nan"), 0.1], [0.6, 0.6])
    with pytest.raises(ValueError):
        tree.carve_box([0.6, 0.1], [0.1, 0.6])  # lo > hi on a non-periodic axis


def test_boxes_over_whole_axes_carve_what_the_dense_model_removes():
    """A box reaching over a whole axis (infinite, past the bounds, a whole period) is carved as
    one unbounded on that axis: the same voxels, whichever way it is given."""
    tree = SampleSpaceTree([0.0, 0.0, -np.pi], [4.0, 4.0, np.pi], 5, periodic=np.array([False, False, True]))
    model = DenseModel(tree)
    rng = np.random.default_rng(5)
    for step in range(30):
        lo = rng.uniform(0.0, 3.5, 3)
        hi = lo + rng.uniform(0.2, 1.5, 3)
        which = step % 4
        if which == 0:
            lo[2], hi[2] = -np.inf, np.inf
        elif which == 1:
            lo[2], hi[2] = -np.pi, np.pi
        elif which == 2:
            lo[0], hi[0] = -1.0, 9.0  # past both bounds
        else:
            lo[2], hi[2] = 1.0, 8.0  # more than a whole period
        expected = model.apply(model.voxel_mask_inside_box(lo, hi), carve=True)
        assert tree.carve_box(lo, hi) == expected
    assert np.array_equal(model.removed.reshape(-1), ~tree.is_free_voxel(model.keys))
    tree.check_invariants()


@pytest.mark.parametrize("d, depth, periodic", [(1, 7, False), (2, 5, False), (2, 4, True), (3, 4, True)])
def test_small_boxes_carved_by_the_scalar_walk_match_the_dense_model(d, depth, periodic):
    """Boxes of up to a few voxels per axis (the scalar carve), on trees with carved
    boundaries, sometimes wrapping: the same voxels as the dense model, the invariants hold,
    and the tree equals one built by carving the same voxels one by one."""
    periodic_axes = np.array([periodic and a == d - 1 for a in range(d)])
    tree = SampleSpaceTree([0.0] * d, [1.0] * d, depth, periodic=periodic_axes)
    model = DenseModel(tree)
    rng = np.random.default_rng(depth * 10 + d)
    size = float(tree.voxel_size[0])
    for step in range(150):
        if step % 25 == 0:  # now and then a large box, carved by the descent
            lo = rng.uniform(0.0, 0.7, d)
            hi = lo + rng.uniform(0.1, 0.3, d)
        else:
            lo = rng.uniform(-size, 1.0, d)
            hi = lo + rng.uniform(0.5, 4.5, d) * size
        if periodic and rng.random() < 0.3:
            lo[-1], hi[-1] = 1.0 - size * 1.5, size * 1.2  # wraps through the top
        expected = model.apply(model.voxel_mask_inside_box(lo, hi), carve=True)
        assert tree.carve_box(lo, hi) == expected
        if step % 10 == 0:
            tree.check_invariants()
    tree.check_invariants()
    assert np.array_equal(model.removed.reshape(-1), ~tree.is_free_voxel(model.keys))
    voxel_by_voxel = SampleSpaceTree([0.0] * d, [1.0] * d, depth, periodic=periodic_axes)
    voxel_by_voxel.carve_voxels(model.keys[model.removed.reshape(-1)])
    assert tree == voxel_by_voxel
    assert tree.node_count == model.expected_node_count()
