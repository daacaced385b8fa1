"""Carving and restoring a region: a level-synchronous descent that tests cells, not nodes.

The descent tests "cells", the projections of child boxes onto the axes a region depends on,
so a disc extruded over yaw is tested once per distinct (x, y) cell and the answer is shared
by every yaw block.  A child whose box is contained becomes a sentinel as high up as
possible, one that is only intersected is split, the others are skipped; the visited nodes
are recounted bottom-up afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from shrink_sampler.tree.bits import as_rows, popcount
from shrink_sampler.tree.node_pool import FREE, REMOVED, NodePool
from shrink_sampler.tree.regions import Region, checked_answer
from shrink_sampler.tree.voxel_grid import VoxelGrid

__all__ = ["RegionDescent"]

_EMPTY_INDEX = np.empty(0, dtype=np.int64)
#: A region descent tests the cells of several levels in one call while they number at most
#: this many: the calls' fixed cost, not the boxes, dominates for small regions.
_BATCH_CELLS = 2048


class _RegionPlan:
    """Constants of a region descent that depend only on the tree and the region's axes.

    The descent tests "cells", the projections of child boxes onto the region's axes; a node
    has ``cells_per_node = 2**len(axes)`` distinct ones.  Built once per axes tuple by
    :meth:`RegionDescent._region_plan`, because rebuilding them costs a good part of a carve.

    Attributes
    ----------
    cells_per_node : int
    child_cell : (2**d,) int64
        Index of each child's cell among its node's cells.
    cell_offsets : list of (d, cells_per_node, 1) int64
        Per level, the voxel offset of each cell from its node's origin (0 off the axes).
    cell_bits : (cells_per_node,) uint64
        Voxel-mask bits of the children that fall into each cell.
    walk_tables : (cells_per_node, 1, 2**d) int32
        For the walk down to the region's common cell: row ``j`` marks the children in cell
        ``j`` with 0 (descend) and the others with -1 (disjoint), like _CellBatch codes.
    box_base, box_scale : (2, d, 1) float
    box_shift : list of (2, d, 1) int64
        The low and high corners of the box of a cell with voxel origin ``k`` (d,) at a level
        are ``box_base + (k + box_shift[level]) * box_scale``: ``low + k * voxel_size`` and
        ``low + (k + side) * voxel_size`` exactly as :meth:`VoxelGrid.voxel_bounds`
        computes them, and on the axes the region ignores (where ``k`` is 0) ``low`` and
        ``high + 0 * 0``, the whole tree.
    """

    __slots__ = ("cells_per_node", "child_cell", "cell_offsets", "cell_bits", "walk_tables", "box_base",
                 "box_scale", "box_shift")


class _CellBatch:
    """Region tests of the cells of several consecutive levels below some parent cells.

    Level ``j`` of the batch (tree level ``level + j``) holds every child cell of every cell
    of level ``j - 1`` (of the ``p`` parents for ``j = 0``); all levels share one numbering,
    level ``j`` occupying ``offsets[j]:offsets[j + 1]``, and child ``c`` of the cell at
    ``offsets[j - 1] + q`` of a level of ``n`` cells sits at ``offsets[j] + c * n + q``.

    Attributes
    ----------
    level, end : int
        The tree levels covered are ``level .. end - 1``.
    origins : list of (d, n_j) int64
        Voxel origins of the cells, per level.
    offsets : list of int
        Where each level starts in the shared numbering (and, last, the total ``N``).
    status : (N,) int8
        0 disjoint, 1 split (intersects, not contained), 2 contained.
    code : (N,) int64
        Per cell, its own index when split, -1 when disjoint, -2 when contained: gathered
        per (node, child) this is what a level of the descent does with each child.
    children : list of (2**d,) int64
        ``children[j] + q`` indexes the cells of the children of a node whose own cell is
        ``q`` (an index of level ``j - 1``, or a parent number for ``j = 0``).
    any_inside : list of bool
        Whether level ``j`` has a contained cell.
    """

    __slots__ = ("level", "end", "origins", "status", "code", "offsets", "children", "any_inside")

    def __init__(self, level: int, parents: int, origins: list[np.ndarray], status: np.ndarray,
                 plan: _RegionPlan) -> None:
        self.level = level
        self.end = level + len(origins)
        self.origins = origins
        self.status = status
        sizes = [parents] + [o.shape[1] for o in origins]
        self.offsets = [0]
        for size in sizes[1:]:
            self.offsets.append(self.offsets[-1] + size)
        inside = status == 2
        self.code = np.where(status == 1, np.arange(status.size), np.where(inside, -2, -1))
        # Cells of level j - 1 are numbered from offsets[j - 1] (parents from 0).
        parent_starts = [0] + self.offsets[:-2]
        self.children = [plan.child_cell * sizes[j] + (self.offsets[j] - parent_starts[j])
                         for j in range(len(origins))]
        self.any_inside = np.logical_or.reduceat(inside, self.offsets[:-1]).tolist()

    def parent_offset(self, j: int) -> int:
        """Where the numbering of the cells one level above batch level ``j`` starts."""
        return self.offsets[j - 1] if j else 0

    def inside_bits(self, j: int, cell_bits: np.ndarray) -> np.ndarray:
        """Voxel-mask bits of the contained children, per cell of the level above ``j``."""
        inside = self.status[self.offsets[j] : self.offsets[j + 1]].reshape(cell_bits.size, -1) == 2
        return (inside * cell_bits[:, None]).sum(axis=0, dtype=np.uint64)

    def split_cells(self, node_cell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Origins of the split cells of the last level, and ``node_cell`` renumbered among them."""
        last = len(self.origins) - 1
        split = self.status[self.offsets[last] : self.offsets[last + 1]] == 1
        number = np.cumsum(split) - 1
        return self.origins[last][:, split], number.take(node_cell - self.offsets[last])


class RegionDescent:
    """Applies regions to the nodes of one tree.

    Parameters
    ----------
    grid : VoxelGrid
        The tree's box and voxels.
    pool : NodePool
        The tree's nodes, changed in place.
    """

    def __init__(self, grid: VoxelGrid, pool: NodePool) -> None:
        self._grid = grid
        self._pool = pool
        # The grid's, as plain attributes: the descent reads them in every loop.
        self.d = grid.d
        self.depth = grid.depth
        # Per region axes, constants of the descent (see _region_plan).
        self._plans: dict[tuple[int, ...], _RegionPlan] = {}

    def _sorted_axes(self, declared: tuple[int, ...] | None) -> tuple[int, ...]:
        """The axes a region declares, sorted and checked; all axes when it declares none."""
        if declared is None:
            return tuple(range(self.d))
        axes = tuple(sorted({int(a) for a in declared}))
        if axes and (axes[0] < 0 or axes[-1] >= self.d):
            raise ValueError(f"region axes {axes} do not exist in a {self.d}-d tree")
        return axes

    def _common_cell_level(self, region: Region, declared: tuple[int, ...] | None,
                           axes: tuple[int, ...]) -> tuple[int, list[int]] | None:
        """Deepest level whose cells hold the region's whole bounding box, if it has one.

        Uses ``region.bounds() -> (lo, hi)`` over ``declared``, the region's ``axes``
        (``axes`` are the same sorted).  Returns ``(level, key)`` with ``key`` the voxel
        coordinates (d,) of the box's low corner on the region's axes; ``(0, ...)`` without
        bounds; None when no voxel can lie inside the region (its box misses the tree or fits
        within a single voxel).
        """
        if declared is None or not axes:
            return 0, [0] * self.d
        bounds = region.bounds()
        if bounds is None:
            return 0, [0] * self.d
        b_lo, b_hi = bounds
        region_axes = [int(a) for a in declared]  # bounds() follow the region's axis order
        if len(b_lo) != len(region_axes) or len(b_hi) != len(region_axes):
            raise ValueError(f"region.bounds() must give two arrays of {len(region_axes)} values")
        key = [0] * self.d
        differing_bits = 0
        # Plain floats: this runs once per carve on two numbers, where numpy calls cost more.
        for a, lo_a, hi_a in zip(region_axes, b_lo, b_hi):
            lo_a, hi_a = float(lo_a), float(hi_a)
            low, high = self._grid.low_list[a], self._grid.high_list[a]
            if not (hi_a >= low and lo_a <= high):  # misses the tree (or NaN)
                return None
            # Widen by a hair so that rounding can only make the walk start higher up.
            pad = 1e-9 * max(high - low, 1.0)
            size = self._grid.size_list[a]
            k_lo = min(max(math.floor((max(lo_a - pad, low) - low) / size), 0), self._grid.cells - 1)
            k_hi = min(max(math.floor((min(hi_a + pad, high) - low) / size), 0), self._grid.cells - 1)
            key[a] = k_lo
            differing_bits = max(differing_bits, (k_lo ^ k_hi).bit_length())
        if differing_bits == 0:
            return None  # inside one voxel's half-open range: no whole voxel fits
        return self.depth - differing_bits, key

    def _region_plan(self, axes: tuple[int, ...]) -> _RegionPlan:
        """The (cached) descent constants for regions over ``axes``."""
        plan = self._plans.get(axes)
        if plan is not None:
            return plan
        d, B = self.d, self._pool.branching
        cells_per_node = 1 << len(axes)
        children = np.arange(B)
        child_cell = np.zeros(B, dtype=np.int64)
        offsets = np.zeros((d, cells_per_node), dtype=np.int64)
        for j, a in enumerate(axes):
            child_cell |= ((children >> a) & 1) << j
            offsets[a] = (np.arange(cells_per_node) >> j) & 1
        plan = _RegionPlan()
        plan.cells_per_node = cells_per_node
        plan.child_cell = child_cell
        plan.cell_offsets = [
            offsets[:, :, None] * (1 << (self.depth - level - 1)) for level in range(self.depth)
        ]
        in_cell = child_cell[None, :] == np.arange(cells_per_node)[:, None]  # (cells, B)
        plan.cell_bits = np.where(in_cell, self._pool.child_bits, np.uint64(0)).sum(axis=1, dtype=np.uint64)
        plan.walk_tables = np.where(in_cell, 0, -1).astype(np.int32)[:, None, :]
        ignored = np.array([a not in axes for a in range(d)])[:, None]
        low, high, size = self._grid.low[:, None], self._grid.high[:, None], self._grid.voxel_size[:, None]
        plan.box_base = np.stack([low, np.where(ignored, high, low)])
        plan.box_scale = np.stack([size, np.where(ignored, 0.0, size)])
        plan.box_shift = [
            np.stack([np.zeros((d, 1), dtype=np.int64), np.where(ignored, 0, 1 << (self.depth - level - 1))])
            for level in range(self.depth)
        ]
        self._plans[axes] = plan
        return plan

    def apply(self, region: Region, carve: bool) -> None:
        """Remove (carve) or free (restore) every voxel lying entirely inside ``region``.

        A vectorised descent: contained children become uniform, intersected ones split.

        Regions that declare ``axes`` answer the same for boxes that differ only on other
        axes, so the tests run once per distinct projection (a "cell") and are shared by all
        nodes above it, e.g. by every yaw block of a disc extruded over yaw.

        The cells of several levels are tested in one call (see _CellBatch); per level, one
        gather of the cells' codes by (node, child) then says for every child of every node
        whether it is split (and into which cell), disjoint or inside.  The counts are
        recomputed afterwards from what the descent recorded (only the children it descended
        into can have changed, so only they can have become uniform).
        """
        declared = region.axes
        axes = self._sorted_axes(declared)
        found = self._common_cell_level(region, declared, axes)
        if found is None:
            return  # the region's bounds hold no whole voxel
        start, key = found
        plan = self._region_plan(axes)
        d, depth = self.d, self.depth

        target, other = (REMOVED, FREE) if carve else (FREE, REMOVED)
        nodes = np.zeros(1, dtype=np.int64)
        node_cell = _EMPTY_INDEX  # each node's cell, an index into the batch's arrays
        # Voxel origin of the single cell at `start` that holds the region's bounding box.
        cell_origin = np.zeros((d, 1), dtype=np.int64)
        for a in axes:
            cell_origin[a, 0] = (key[a] >> (depth - start)) << (depth - start)
        inner: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # (nodes, rows, split at)
        leaf: tuple[np.ndarray, np.ndarray] | None = None  # (nodes, new masks)
        changed = False  # whether any slot or mask was written (else no recount is needed)
        classify = region.classify
        batch: _CellBatch | None = None
        leaf_bits = None  # the voxel bits to set (or clear) in each node of the last level
        for level in range(depth):
            if nodes.size == 0:
                break
            level_pool = self._pool.levels[level]
            if level < start:
                # Above `start` the region's bounding box lies inside a single cell, which
                # cannot be contained (it holds more than the box) and is the only one the
                # region can share volume with: walk straight down to it, creating nodes.
                shift = depth - level - 1
                cell = sum(((key[a] >> shift) & 1) << j for j, a in enumerate(axes))
                per_child, any_inside = plan.walk_tables[cell], False  # (1, B), broadcast
            else:
                if batch is None or level == batch.end:
                    if batch is None:
                        node_cell = np.zeros(nodes.size, dtype=np.int64)  # all in cell_origin
                    batch, node_cell = self._next_batch(batch, classify, plan, cell_origin, node_cell, level)
                j = level - batch.level
                if level_pool.is_leaf_level:
                    if leaf_bits is None:  # the first tested level is the last one
                        leaf_bits = batch.inside_bits(j, plan.cell_bits).take(node_cell - batch.parent_offset(j))
                    old_masks = level_pool.mask.take(nodes)
                    new_masks = old_masks | leaf_bits if carve else old_masks & ~leaf_bits
                    if (new_masks != old_masks).any():
                        level_pool.mask[nodes] = new_masks
                        changed = True
                    leaf = (nodes, new_masks)
                    break
                per_child = batch.code.take(batch.children[j] + node_cell[:, None])  # (m, B)
                any_inside = batch.any_inside[j]
            rows = level_pool.slots.take(nodes, axis=0)
            level_changed = False
            if any_inside:
                inside = per_child == -2
                swallowed = rows[inside]
                if (swallowed != target).any():
                    swallowed = swallowed[swallowed >= 0]
                    if swallowed.size:
                        self._pool.release_subtrees(level + 1, swallowed.astype(np.int64))
                    rows[inside] = target
                    level_changed = True
            # ndarray methods rather than np.flatnonzero / np.count_nonzero: those add
            # Python-level wrappers, which cost about as much as the work on small arrays.
            split_at = ((per_child >= 0) & (rows != target)).reshape(-1).nonzero()[0]
            flat_rows = rows.reshape(-1)
            children = flat_rows.take(split_at)
            if level == depth - 2 and level >= start and split_at.size:
                # (When no child splits, e.g. a region that is one whole child, there are no
                # leaves to settle and no cells below to test.)
                # The children are leaves, so their new masks are known here: a new leaf
                # that would end up uniform (none or all of its voxels inside, common along
                # the boundary) is settled in its slot instead of created and pruned again.
                cells = per_child.reshape(-1).take(split_at)
                if level + 1 == batch.end:
                    batch, cells = self._next_batch(batch, classify, plan, cell_origin, cells, level + 1)
                j = level + 1 - batch.level
                leaf_bits = batch.inside_bits(j, plan.cell_bits).take(cells - batch.parent_offset(j))
                uniform = (leaf_bits == 0) | (leaf_bits == self._pool.full_mask)
                settled = (uniform & (children == other)).nonzero()[0]
                if settled.size:
                    whole = settled[leaf_bits.take(settled) != 0]
                    if whole.size:
                        flat_rows[split_at.take(whole)] = target
                        level_changed = True
                    keep = np.ones(split_at.size, dtype=bool)
                    keep[settled] = False
                    split_at, children, leaf_bits = split_at[keep], children[keep], leaf_bits[keep]
            need = (children == other).nonzero()[0]
            if need.size:
                children[need] = self._pool.alloc(level + 1, need.size, removed=not carve)
                flat_rows[split_at] = children
                level_changed = True
            if level_changed:
                level_pool.slot_rows[nodes] = as_rows(rows)
                changed = True
            inner.append((nodes, rows, split_at))
            if level >= start and leaf_bits is None:
                node_cell = per_child.reshape(-1).take(split_at)
            nodes = children
        if not changed:
            return  # nothing was created or carved: the counts still hold
        self._recount_descent(inner, leaf)

    def _next_batch(self, batch: _CellBatch | None, classify: Callable[[np.ndarray, np.ndarray], np.ndarray],
                    plan: _RegionPlan, start_cell: np.ndarray, cells: np.ndarray, level: int) -> tuple[_CellBatch, np.ndarray]:
        """The cell tests from ``level`` on, after ``batch`` (None: from ``start_cell`` (d, 1)).

        ``cells`` are the cells of nodes at ``level`` in ``batch``'s numbering (all 0 when
        ``batch`` is None); returned renumbered for the new batch.
        """
        if batch is None:
            parents = start_cell
        else:
            parents, cells = batch.split_cells(cells)
        return self._test_cells(classify, plan, parents, level), cells

    def _test_cells(self, classify: Callable[[np.ndarray, np.ndarray], np.ndarray], plan: _RegionPlan,
                    parents: np.ndarray, level: int) -> _CellBatch:
        """Region tests of all cells below ``parents`` for one or more levels from ``level``.

        ``parents`` (d, p) int64 are the voxel origins of the cells of the nodes at ``level``.
        As many levels are tested, in one call, as hold at most ``_BATCH_CELLS`` cells
        together (at least one level).  ``classify`` is the region's; at the last level only
        its 0 / 2 answers matter (a voxel cannot be split).
        """
        d = self.d
        origins, corners, total = [], [], 0
        origin = parents
        while level + len(origins) < self.depth:
            at = level + len(origins)
            # Child-major (child c of cell q of p at c * p + q), so that numpy's inner loops
            # run along the long axis.
            origin = (plan.cell_offsets[at] + origin[:, None, :]).reshape(d, -1)
            total += origin.shape[1]
            if origins and total > _BATCH_CELLS:
                break
            origins.append(origin)
            corners.append(origin + plan.box_shift[at])
        # Converting first keeps the product a fast float-float loop; the values are those
        # of low + k * voxel_size all the same.
        corners = corners[0] if len(corners) == 1 else np.concatenate(corners, axis=2)
        # Boxes in (d, n) layout, passed transposed so that lo[:, a] is contiguous.
        lo, hi = plan.box_base + corners.astype(np.float64) * plan.box_scale
        n = lo.shape[1]
        status = checked_answer(classify(lo.T, hi.T), n, "classify", np.int8)
        return _CellBatch(level, parents.shape[1], origins, status, plan)

    def _recount_descent(self, inner: list[tuple[np.ndarray, np.ndarray, np.ndarray]],
                         leaf: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Recount the nodes a region descent visited, bottom-up, pruning uniform children.

        ``inner[level]`` is ``(nodes, rows, split_at)``: the visited nodes, their current slot
        rows and the flat positions in ``rows`` of the children visited one level down (in
        the order of that level's nodes); ``leaf`` is ``(nodes, masks)`` at the last level.
        Children outside ``split_at`` did not change, so they stay non-uniform.
        """
        counts = _EMPTY_INDEX  # new removed counts of the nodes one level down
        if leaf is not None:
            nodes, masks = leaf
            counts = popcount(masks)
            self._pool.levels[-1].removed[nodes] = counts
        for level in range(len(inner) - 1, -1, -1):
            nodes, rows, split_at = inner[level]
            below = self._pool.levels[level + 1]
            if counts.size:
                child_full = self._pool.node_voxels[level + 1]
                uniform = (counts == 0) | (counts == child_full)
                if uniform.any():
                    # A uniform child has only sentinel children (they were pruned first), so
                    # releasing the single node is enough.
                    below_nodes = rows.reshape(-1).take(split_at[uniform])
                    below.push_free(below_nodes.astype(np.int64))
                    rows.reshape(-1)[split_at[uniform]] = np.where(counts[uniform] == 0, FREE, REMOVED)
                    self._pool.levels[level].slot_rows[nodes] = as_rows(rows)
            counts = self._pool.store_counts(level, nodes, below.removed_ext.take(rows))
