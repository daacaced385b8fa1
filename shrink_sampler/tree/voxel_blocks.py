"""Certified boxes as whole voxels of a tree's grid: :func:`voxel_aligned_box` and :class:`VoxelBlock`.

A box of joint values that certainly collides (a penetration certificate's, say) is thin on
some axes and long on others; carved exactly, the tree would split along its long faces, node
by node. :func:`voxel_aligned_box` shrinks it to a block of the coarsest grid cells it holds
whole, and :class:`VoxelBlock` carves that block exactly. Used with
``ShrinkingSampler.carve_region`` (``docs/usage.md``, "your own robot").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shrink_sampler.tree.regions import Region

__all__ = ["voxel_aligned_box", "VoxelBlock"]


def voxel_aligned_box(low: np.ndarray, high: np.ndarray, bounds_low: np.ndarray, bounds_high: np.ndarray,
                      depth: int, max_cells: int = 1) -> VoxelBlock | None:
    """The voxels of a tree's grid to carve for a certified box ``[low, high]``, or None.

    The tree stores a carved box by its boundary, node by node, and its cells are cubes of the
    grid: a box thin on some axes and long on others (a certified box is long on the joints
    with short lever arms and spans every joint that does not move the link) would need a node
    for every cell along its long faces, millions in 6 dimensions. So the box is shrunk to the
    coarsest grid cells (``2**k`` voxels of a tree of ``depth`` over the bounds) of which it holds
    at least one whole cell on every axis, at most ``max_cells`` of them per axis around its
    centre, kept at least 1e-6 of a cell inside the box. None when the box holds no whole voxel
    on some axis.
    """
    voxel = (bounds_high - bounds_low) / 2**depth
    a, b = (low - bounds_low) / voxel, (high - bounds_low) / voxel
    for level in range(depth + 1):  # coarsest cells first
        size = 2 ** (depth - level)
        first, last = np.ceil(a / size + 1e-6), np.floor(b / size - 1e-6)
        if (last > first).all():
            break
    else:
        return None
    start = np.clip(np.round(0.5 * (a + b) / size - 0.5 * max_cells), first, np.maximum(last - max_cells, first))
    stop = np.minimum(start + max_cells, last)
    return VoxelBlock(bounds_low + start * size * voxel, bounds_low + stop * size * voxel, voxel)


@dataclass(frozen=True)
class VoxelBlock(Region):
    """The voxels of a grid whose centres lie in ``[low, high]``: a region to carve.

    A :class:`~shrink_sampler.tree.regions.Region`, deciding by voxel
    centres so that float rounding of cell edges cannot matter: a cell is contained when its
    first and last voxel centres are inside, and meets the region when some centre is. With
    ``low`` and ``high`` on grid lines (as :func:`voxel_aligned_box` makes them) the region is
    exactly the block of whole voxels between them, and carving it touches no neighbour
    (a box grown by a hair to pass ``carve_box``'s exact test would split every neighbouring
    cell down to its voxels: 20 ms a carve in 6 dimensions).
    """

    low: np.ndarray
    high: np.ndarray
    voxel: np.ndarray

    @property
    def axes(self) -> tuple[int, ...]:
        return tuple(range(len(self.low)))

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        half = 0.5 * self.voxel
        return ((lo + half >= self.low) & (hi - half <= self.high)).all(axis=1)

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        half = 0.5 * self.voxel
        return ((hi - half >= self.low) & (lo + half <= self.high)).all(axis=1)
