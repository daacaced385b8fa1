"""How much memory carving a box takes, estimated before any array is allocated.

Carving descends the tree along the box's boundary: the nodes cut by a face are split down to
the last level, so a carve's peak memory grows with the number of last-level cells its faces
cross, ``(2**depth)**(d - 1)`` per face that spans the tree, whatever the box's volume. On a
fine tree of few axes (``d = 2``, ``depth = 31``: 2**31 cells along a face) one carve would
need terabytes. The tree refuses, with the estimate, a depth at which even the thinnest box
spanning one axis could not be carved, and any single carve whose estimate is over the
budget, rather than being killed for lack of memory halfway.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shrink_sampler.errors import ConfigurationError

if TYPE_CHECKING:
    from shrink_sampler.tree.voxel_grid import VoxelGrid

__all__ = ["CARVE_MEMORY_BUDGET_BYTES", "BYTES_PER_BOUNDARY_CELL", "probe_bytes", "carve_bytes", "check_depth",
           "check_carve"]

#: The most memory one carve may take: 2 GiB.
CARVE_MEMORY_BUDGET_BYTES = 2 * 2**30
#: Peak bytes per last-level cell a box's faces cross (326-450 measured with tracemalloc for
#: d = 2..6 on boxes that span the tree; a test checks the bound).
BYTES_PER_BOUNDARY_CELL = 512
def _gib(size: float) -> str:
    return f"{size / 2**30:,.1f} GiB"


def probe_bytes(d: int, depth: int) -> float:
    """Estimated peak of the cheapest carve that spans the tree along one axis.

    A box one voxel thick on ``d - 1`` axes and spanning the first: each of its ``2 (d - 1)``
    faces inside the tree crosses ``2**depth + 1`` cells along the spanning axis and 2 along
    each other thin one. When even it is over the budget, the depth is of no use for carving.
    """
    if d < 2:
        return 0.0
    return 2 * (d - 1) * (2.0**depth + 1.0) * 2.0 ** (d - 2) * BYTES_PER_BOUNDARY_CELL


def check_depth(d: int, depth: int) -> None:
    """Refuse a ``depth`` at which even the cheapest carve spanning one axis would exceed the budget.

    Raises
    ------
    ConfigurationError
        With the estimate and the deepest depth that fits.
    """
    estimate = probe_bytes(d, depth)
    if estimate <= CARVE_MEMORY_BUDGET_BYTES:
        return
    fitting = max((k for k in range(1, depth) if probe_bytes(d, k) <= CARVE_MEMORY_BUDGET_BYTES), default=0)
    raise ConfigurationError(
        f"depth {depth} on {d} axes is too fine: carving even a box one voxel thick that spans the tree along one "
        f"axis would take about {_gib(estimate)} (its faces cross {estimate / BYTES_PER_BOUNDARY_CELL:,.0f} "
        f"last-level cells), more than the {_gib(CARVE_MEMORY_BUDGET_BYTES)} limit; use depth {fitting} or less")


def carve_bytes(boxes: list[tuple[np.ndarray, np.ndarray]], low: np.ndarray, high: np.ndarray,
                voxel_size: np.ndarray) -> float:
    """Estimated peak of carving ``boxes`` (non-wrapping, unclipped) in the tree ``[low, high]``.

    A face cuts the nodes of the levels above the coarsest one whose node boundaries it lies on:
    none for a face on or beyond the tree's bound, the last-level cells it crosses for a face
    between voxel boundaries. The count of those nodes, times ``BYTES_PER_BOUNDARY_CELL``.
    """
    depth = int(round(float(np.log2((high[0] - low[0]) / voxel_size[0]))))
    total = 0.0
    for lo, hi in boxes:
        lo_c, hi_c = np.maximum(lo, low), np.minimum(hi, high)
        if np.any(hi_c < lo_c):
            continue
        extent = (hi_c - lo_c) / voxel_size  # in voxels, per axis
        for axis in range(len(low)):
            for face, inside in ((lo[axis], lo[axis] > low[axis]), (hi[axis], hi[axis] < high[axis])):
                if not inside:
                    continue
                size = _cut_node_voxels((face - low[axis]) / voxel_size[axis], depth)
                total += float(np.prod(np.delete(extent, axis) / size + 1.0)) * BYTES_PER_BOUNDARY_CELL
    return total


def _cut_node_voxels(offset: float, depth: int) -> float:
    """Voxels along an axis of the finest nodes a face at ``offset`` voxels from ``low`` cuts."""
    for level in range(1, depth + 1):
        size = 2.0 ** (depth - level)  # voxels per node of this level
        if offset / size == np.floor(offset / size):
            return 2.0 * size  # on this level's boundaries: only the coarser nodes are cut
    return 1.0


def check_carve(grid: VoxelGrid, lo: np.ndarray, hi: np.ndarray) -> None:
    """Refuse one carve (or restore) of ``[lo, hi]`` whose estimate exceeds the budget, before it allocates."""
    estimate = carve_bytes(grid.wrapped_boxes(lo, hi, clip=False), grid.low, grid.high, grid.voxel_size)
    if estimate > CARVE_MEMORY_BUDGET_BYTES:
        raise ConfigurationError(
            f"carving this box at depth {grid.depth} would take about {_gib(estimate)} (its faces cross "
            f"{estimate / BYTES_PER_BOUNDARY_CELL:,.0f} last-level cells), more than the "
            f"{_gib(CARVE_MEMORY_BUDGET_BYTES)} limit: carve smaller boxes, or build the tree shallower")
