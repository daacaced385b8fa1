"""Flood fill of a free component, for removing small enclosed pockets of free space.

Voxels are neighbours when they share a face (2*d neighbours, wrapping on periodic axes).
The fill runs breadth-first in layers: layer k+1 is the free neighbours of layer k minus
layers k and k-1.
"""

from __future__ import annotations

import numpy as np

from shrink_sampler.tree import morton
from shrink_sampler.tree.node_pool import NodePool
from shrink_sampler.tree.voxel_codes import free_of_codes
from shrink_sampler.tree.voxel_grid import VoxelGrid

__all__ = ["enclosed_component"]

_NO_CODES = np.empty(0, dtype=np.uint64)


def enclosed_component(grid: VoxelGrid, pool: NodePool, point: np.ndarray, max_voxels: int) -> np.ndarray:
    """Morton codes of the free component containing ``point``, if it has at most ``max_voxels`` voxels.

    The fill stops as soon as the component grows beyond ``max_voxels``, so its cost is
    bounded by ``O(max_voxels * d * depth)``.

    Parameters
    ----------
    grid, pool : the tree's voxels and nodes
    point : (d,) array of float
    max_voxels : int >= 0

    Returns
    -------
    codes : (m,) uint64
        The component, unsorted; empty if it was too big or ``point`` is not free.
    """
    if int(max_voxels) < 0:
        raise ValueError(f"max_voxels must be >= 0, got {max_voxels}")
    key = grid.keys_of(np.asarray(point, dtype=float).reshape(1, -1), "point")
    seed = morton._encode_unchecked(key.astype(np.uint64), grid.depth)
    if not free_of_codes(pool, seed)[0]:
        return _NO_CODES
    layers = [seed]
    previous = np.empty(0, dtype=np.uint64)
    total = 1
    if total > max_voxels:
        return _NO_CODES
    while layers[-1].size:
        layer = layers[-1]
        keys = morton._decode_unchecked(layer, grid.d, grid.depth).astype(np.int64)
        neighbours = []
        for a in range(grid.d):
            for step in (-1, 1):
                moved = keys.copy()
                moved[:, a] += step
                if grid.periodic[a]:
                    moved[:, a] %= grid.cells
                else:
                    moved = moved[(moved[:, a] >= 0) & (moved[:, a] < grid.cells)]
                neighbours.append(moved)
        cand = np.unique(
            morton._encode_unchecked(np.concatenate(neighbours).astype(np.uint64), grid.depth)
        )
        # In breadth-first order, neighbours of layer k lie in layers k-1, k or k+1.
        cand = cand[~_sorted_member(cand, layer) & ~_sorted_member(cand, previous)]
        cand = cand[free_of_codes(pool, cand)]
        total += cand.size
        if total > max_voxels:
            return _NO_CODES
        previous = layer
        layers.append(cand)
    return np.concatenate(layers)


def _sorted_member(values: np.ndarray, sorted_set: np.ndarray) -> np.ndarray:
    """values[i] in sorted_set, for a sorted unique array."""
    if sorted_set.size == 0:
        return np.zeros(values.size, dtype=bool)
    pos = np.minimum(np.searchsorted(sorted_set, values), sorted_set.size - 1)
    return sorted_set[pos] == values
