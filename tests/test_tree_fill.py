"""fill_enclosed: flood fill of enclosed free pockets against a naive breadth-first search."""

from collections import deque

import numpy as np
import pytest
from dense_tree_model import DenseModel

from shrink_sampler import SampleSpaceTree


def naive_component(removed, start, periodic):
    """Face-connected free component of `start` in a dense grid (Python BFS)."""
    n = removed.shape[0]
    d = removed.ndim
    seen = {tuple(start)}
    queue = deque([tuple(start)])
    while queue:
        k = queue.popleft()
        for a in range(d):
            for step in (-1, 1):
                m = list(k)
                m[a] += step
                if periodic[a]:
                    m[a] %= n
                elif not 0 <= m[a] < n:
                    continue
                m = tuple(m)
                if m not in seen and not removed[m]:
                    seen.add(m)
                    queue.append(m)
    return seen


def centre(tree, key):
    return tree.low + (np.asarray(key) + 0.5) * tree.voxel_size


def test_fills_an_enclosed_pocket_and_nothing_else():
    tree = SampleSpaceTree([0, 0], [1, 1], 5)
    model = DenseModel(tree)
    ring = [(x, y) for x in range(5, 15) for y in range(4, 12)
            if x in (5, 14) or y in (4, 11)]
    ring += [(20, 20), (21, 21), (20, 22)]  # clutter elsewhere
    keys = np.array(ring)
    tree.carve_voxels(keys)
    model.removed[tuple(keys.T)] = True
    expected = naive_component(model.removed, (8, 7), [False, False])
    assert len(expected) == 8 * 6
    assert tree.fill_enclosed(centre(tree, (8, 7)), max_voxels=100) == 48
    for k in expected:
        model.removed[k] = True
    model.check()
    # Filling again (point now removed) does nothing.
    assert tree.fill_enclosed(centre(tree, (8, 7)), max_voxels=100) == 0


def test_leaky_boundary_changes_nothing():
    tree = SampleSpaceTree([0, 0], [1, 1], 5)
    ring = [(x, y) for x in range(5, 15) for y in range(4, 12) if x in (5, 14) or y in (4, 11)]
    ring.remove((14, 8))  # one hole
    tree.carve_voxels(np.array(ring))
    before_count = tree.mutation_count
    snapshot = SampleSpaceTree([0, 0], [1, 1], 5)
    snapshot.carve_voxels(np.array(ring))
    assert tree.fill_enclosed(centre(tree, (8, 7)), max_voxels=200) == 0
    assert tree == snapshot and tree.mutation_count == before_count
    tree.check_invariants()
    # With a generous limit the whole outside (the free component) goes.
    free = tree.free_voxels
    assert tree.fill_enclosed(centre(tree, (8, 7)), max_voxels=10_000) == free
    assert tree.free_voxels == 0
    with pytest.raises(ValueError, match="max_voxels"):
        tree.fill_enclosed(centre(tree, (8, 7)), max_voxels=-1)


def test_diagonal_wall_does_not_leak():
    tree = SampleSpaceTree([0, 0], [1, 1], 3)
    # Anti-diagonal staircase of removed voxels separates the lower-left corner.
    wall = np.array([(i, 3 - i) for i in range(4)])
    tree.carve_voxels(wall)
    assert tree.fill_enclosed(centre(tree, (0, 0)), max_voxels=20) == 6  # (0..2 triangle)


def test_periodic_pocket_wraps_across_the_seam():
    # Band closed on axis 0 by two walls, open across the periodic seam of axis 1.
    tree = SampleSpaceTree([0, -np.pi], [1, np.pi], 4, periodic=[False, True])
    model = DenseModel(tree)
    walls = [(x, y) for x in (3, 9) for y in range(16)]
    walls += [(x, 5) for x in range(3, 10)]  # a cross wall: the pocket must wrap to stay one
    keys = np.array(walls)
    tree.carve_voxels(keys)
    model.removed[tuple(keys.T)] = True
    expected = naive_component(model.removed, (6, 0), [False, True])
    assert len(expected) == 5 * 15
    assert tree.fill_enclosed(centre(tree, (6, 0)), max_voxels=len(expected)) == len(expected)
    for k in expected:
        model.removed[k] = True
    model.check()
    # Without periodicity the same walls leave the band split in two parts.
    flat = SampleSpaceTree([0, -np.pi], [1, np.pi], 4)
    flat.carve_voxels(keys)
    assert flat.fill_enclosed(centre(flat, (6, 0)), max_voxels=500) == 5 * 5


def test_three_dimensional_shell():
    tree = SampleSpaceTree([0, 0, 0], [1, 1, 1], 4)
    model = DenseModel(tree)
    g = np.arange(3, 11)
    shell = np.array([(x, y, z) for x in g for y in g for z in g
                      if min(x, y, z) == 3 or max(x, y, z) == 10])
    tree.carve_voxels(shell)
    model.removed[tuple(shell.T)] = True
    assert tree.fill_enclosed(centre(tree, (6, 6, 6)), max_voxels=216) == 6**3
    model.removed[4:10, 4:10, 4:10] = True
    model.check()
    assert tree.fill_enclosed(centre(tree, (0, 0, 0)), max_voxels=100) == 0  # outside: too big
