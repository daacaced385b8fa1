"""A sparse 2**d-ary occupancy tree over a box, for sampling uniformly from free space.

The box ``[low, high]`` in ``d`` dimensions is cut into ``2**depth`` voxels per axis.  A voxel
is either *free* or *removed* (certainly in collision).  Nodes of the tree hold how many
voxels below them are removed; a child that is entirely free or entirely removed is not
stored but marked by a sentinel in its parent's slot, so memory grows with the boundary of
what was carved, not with its volume (the sparse occupancy tree of the shrinking-sampler
paper, section III).

Voxels are half-open, ``[low + k * size, low + (k + 1) * size)`` on each axis, except that a
coordinate exactly equal to ``high`` belongs to the last voxel.  On periodic axes (angles)
coordinates outside ``[low, high]`` are wrapped by the period ``high - low`` first.

See ``docs/sample_space_tree.md`` for the representation, the file format and benchmarks.
This module imports neither ompl nor pybullet.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import struct
from functools import lru_cache
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from shrink_sampler.tree import morton
from shrink_sampler.atomic_files import atomic_write_bytes
from shrink_sampler.tree.regions import BoxRegion

__all__ = ["SampleSpaceTree", "BufferedSampler", "NoFreeSpaceError", "FREE", "REMOVED"]

#: Sentinel in a child slot: the child is entirely free (not stored).
FREE = -1
#: Sentinel in a child slot: the child is entirely removed (not stored).
REMOVED = -2

#: Counts are int64, so a tree may hold at most 2**62 voxels (one bit spare for sums).
MAX_TOTAL_BITS = 62
#: The voxel children of a last-level node are the bits of one uint64 (2**d <= 64).
MAX_DIMENSIONS = 6

_MAGIC = b"SSTREE\r\n"
_FORMAT_VERSION = 1
_PREFIX = struct.Struct("<8sII")  # magic, format version, header length
_DIGEST_SIZE = 32
_INITIAL_CAPACITY = 16
_EMPTY_INDEX = np.empty(0, dtype=np.int64)
#: A region descent tests the cells of several levels in one call while they number at most
#: this many: the calls' fixed cost, not the boxes, dominates for small regions.
_BATCH_CELLS = 2048
#: Larger count tables are summed without BLAS: past this size it starts threads, which on
#: a busy machine cost far more CPU time than they save.
_MATMUL_SIZE = 16384
#: Integers up to this are exact in float64, and so are sums that stay below it.
_EXACT_FLOAT_INT = 2**53

RegionLike = object  # anything with contains()/intersects(), or a plain callable


class NoFreeSpaceError(RuntimeError):
    """Raised when sampling from a tree (or a neighbourhood) that has no free volume."""


def _popcount(words: np.ndarray) -> np.ndarray:
    """Set bits of each uint64; (n,) -> (n,) int64."""
    if hasattr(np, "bitwise_count"):  # numpy >= 2.0
        return np.bitwise_count(words).astype(np.int64)
    as_bytes = words.astype(np.uint64).view(np.uint8).reshape(-1, 8)
    return _BYTE_POPCOUNT[as_bytes].sum(axis=1, dtype=np.int64)


_BYTE_POPCOUNT = np.array([bin(v).count("1") for v in range(256)], dtype=np.int64)


class _Level:
    """Node pool of one tree level.

    Inner levels: ``slots[i, c]`` (int32) is child ``c`` of node ``i``, a row index in the
    next level's pool or a sentinel FREE / REMOVED; ``cumfree[i, c]`` is the number of free
    voxels in children ``0..c-1`` (exclusive prefix sums: what sampling descends by).  The last level (children are
    voxels): ``mask[i]`` (uint64) has bit ``c`` set when voxel child ``c`` is removed.  Every
    level: ``removed[i]`` counts removed voxels below node ``i``.  Released rows go on a free
    stack and are reused first.
    """

    __slots__ = ("slots", "cumfree", "slot_rows", "cumfree_rows", "mask", "removed", "removed_ext",
                 "node_voxels", "size", "free_stack", "n_free", "is_leaf_level")

    def __init__(self, branching: int, is_leaf_level: bool, count_dtype: type, node_voxels: int) -> None:
        self.is_leaf_level = is_leaf_level
        cap = _INITIAL_CAPACITY
        if is_leaf_level:
            self.mask = np.zeros(cap, dtype=np.uint64)
            self.slots = self.cumfree = None
        else:
            self.mask = None
            self.slots = np.zeros((cap, branching), dtype=np.int32)
            self.cumfree = np.zeros((cap, branching), dtype=count_dtype)
        self._row_views()
        # removed_ext.take(slot) is the removed count of a child slot: node i -> removed[i],
        # and through negative indices FREE (-1) -> 0, REMOVED (-2) -> all of a node.  One
        # gather then serves sentinels too.
        self.node_voxels = node_voxels
        self.removed_ext = np.zeros(cap + 2, dtype=np.int64)
        self.removed_ext[REMOVED] = node_voxels
        self.removed = self.removed_ext[:cap]
        self.size = 0  # high-water mark of used rows
        self.free_stack = np.zeros(cap, dtype=np.int64)
        self.n_free = 0

    @property
    def live_count(self) -> int:
        return self.size - self.n_free

    @property
    def nbytes(self) -> int:
        arrays = (self.slots, self.cumfree, self.mask, self.removed_ext, self.free_stack)
        return sum(a.nbytes for a in arrays if a is not None)

    @staticmethod
    def _grown(array: np.ndarray, used: int, capacity: int) -> np.ndarray:
        out = np.zeros((capacity,) + array.shape[1:], dtype=array.dtype)
        out[:used] = array[:used]
        return out

    def reserve(self, rows: int) -> None:
        capacity = self.removed.shape[0]
        if rows <= capacity:
            return
        capacity = max(rows, 2 * capacity)
        self.removed_ext = self._grown(self.removed_ext, self.size, capacity + 2)
        self.removed_ext[REMOVED] = self.node_voxels
        self.removed = self.removed_ext[:capacity]
        if self.is_leaf_level:
            self.mask = self._grown(self.mask, self.size, capacity)
        else:
            self.slots = self._grown(self.slots, self.size, capacity)
            self.cumfree = self._grown(self.cumfree, self.size, capacity)
        self._row_views()

    def _row_views(self) -> None:
        # Rows as single items: writing rows[nodes] = ... through these is 2-3x faster than
        # the same assignment of a 2-d array, which numpy copies element by element.
        if self.is_leaf_level:
            self.slot_rows = self.cumfree_rows = None
        else:
            self.slot_rows = _as_rows(self.slots)
            self.cumfree_rows = _as_rows(self.cumfree)

    def push_free(self, index: np.ndarray) -> None:
        if index.size == 0:
            return
        needed = self.n_free + index.size
        if needed > self.free_stack.size:
            self.free_stack = self._grown(self.free_stack, self.n_free, max(needed, 2 * self.free_stack.size))
        self.free_stack[self.n_free : needed] = index
        self.n_free = needed


class _RegionPlan:
    """Constants of a region descent that depend only on the tree and the region's axes.

    The descent tests "cells", the projections of child boxes onto the region's axes; a node
    has ``cells_per_node = 2**len(axes)`` distinct ones.  Built once per axes tuple by
    :meth:`SampleSpaceTree._region_plan`, because rebuilding them costs a good part of a carve.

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
        ``low + (k + side) * voxel_size`` exactly as :meth:`SampleSpaceTree.voxel_bounds`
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


class SampleSpaceTree:
    """Sparse occupancy tree over a box, sampling uniformly from its free voxels.

    Parameters
    ----------
    low, high : (d,) array of float
        Corners of the box; ``low < high`` on every axis, all finite; ``1 <= d <= 6``.
    depth : int
        ``2**depth`` voxels per axis; ``depth >= 1`` and ``d * depth <= 62``.
    periodic : (d,) array of bool, optional
        Axes that wrap around (angles).  Default: none.

    Attributes
    ----------
    d : int
    depth : int
    low, high : (d,) float ndarray
    periodic : (d,) bool ndarray
    voxel_size : (d,) float ndarray
    mutation_count : int
        Increases whenever a call changed the set of free voxels.
    grow_count : int
        Increases whenever a call made voxels free again (restore_*).
    signature : str
        Caller-supplied identity of the world / robot; written by :meth:`save`.

    Notes
    -----
    Every mutator returns the number of voxels whose state it changed.  Arrays follow the
    convention ``(n, d)``.
    """

    def __init__(
        self,
        low: Sequence[float] | np.ndarray,
        high: Sequence[float] | np.ndarray,
        depth: int,
        periodic: Sequence[bool] | np.ndarray | None = None,
    ) -> None:
        low_arr = np.array(low, dtype=float).reshape(-1)
        high_arr = np.array(high, dtype=float).reshape(-1)
        if low_arr.shape != high_arr.shape or low_arr.size == 0:
            raise ValueError(
                f"low {low_arr.shape} and high {high_arr.shape} must be non-empty and of equal shape"
            )
        if not (np.isfinite(low_arr).all() and np.isfinite(high_arr).all()):
            raise ValueError(f"low and high must be finite, got {low_arr} and {high_arr}")
        if not (low_arr < high_arr).all():
            bad = int(np.nonzero(~(low_arr < high_arr))[0][0])
            raise ValueError(
                f"low must be < high on every axis; axis {bad} has low={low_arr[bad]} high={high_arr[bad]}"
            )
        d = low_arr.size
        if d > MAX_DIMENSIONS:
            raise ValueError(
                f"d = {d} > {MAX_DIMENSIONS}: voxel children of a last-level node are bits of one uint64"
            )
        if isinstance(depth, bool) or not isinstance(depth, (int, np.integer)):
            raise ValueError(f"depth must be an integer, got {depth!r}")
        depth = int(depth)
        if depth < 1:
            raise ValueError(f"depth must be >= 1 (one tree level at least), got {depth}")
        if d * depth > MAX_TOTAL_BITS:
            raise ValueError(
                f"d * depth = {d}*{depth} = {d * depth} exceeds {MAX_TOTAL_BITS} bits "
                "(Morton codes are uint64 and voxel counts int64)"
            )
        if periodic is None:
            periodic_arr = np.zeros(d, dtype=bool)
        else:
            periodic_arr = np.asarray(periodic)
            if periodic_arr.shape != (d,) or periodic_arr.dtype != np.bool_:
                raise ValueError(f"periodic must be {d} booleans, got {periodic!r}")
            periodic_arr = periodic_arr.copy()

        self.d = d
        self.depth = depth
        self.low = low_arr
        self.high = high_arr
        self.periodic = periodic_arr
        self.signature = ""
        self.mutation_count = 0
        # Counts mutations that added free space: pre-drawn samples stay valid only without.
        self.grow_count = 0
        for arr in (self.low, self.high, self.periodic):
            arr.setflags(write=False)

        self._branching = 1 << d
        self._cells = 1 << depth  # voxels per axis
        self.voxel_size = (high_arr - low_arr) / self._cells
        self.voxel_size.setflags(write=False)
        self._period = high_arr - low_arr
        self._voxel_volume = float(np.prod(self.voxel_size))
        # Voxels below one node of each level (level `depth` is a single voxel).
        self._node_voxels = [1 << (d * (depth - level)) for level in range(depth + 1)]
        # Bit a of child index c is the child's offset along axis a (Morton order).
        self._offsets = ((np.arange(self._branching)[:, None] >> np.arange(d)) & 1).astype(np.int64)
        self._full_mask = np.uint64((1 << self._branching) - 1) if self._branching < 64 else np.uint64(2**64 - 1)
        self._child_bits_index = np.arange(self._branching, dtype=np.uint64)
        self._child_bits = np.uint64(1) << self._child_bits_index
        self._select_table = _select_table(d) if d <= 3 else None
        # _prefix_ones[j, c] = 1 for j < c or c = 2**d: counts @ _prefix_ones are the exclusive
        # prefix sums of a row of child counts followed by their total.
        self._prefix_ones = np.triu(np.ones((self._branching, self._branching + 1)), k=1)
        self._prefix_ones[:, -1] = 1.0
        # Per region axes, constants of the region descent (see _region_plan).
        self._plans: dict[tuple[int, ...], _RegionPlan] = {}
        # Plain floats for per-carve scalar code, where numpy scalars cost more.
        self._low_list = low_arr.tolist()
        self._high_list = high_arr.tolist()
        self._size_list = self.voxel_size.tolist()
        count_dtype = np.int32 if d * depth <= 30 else np.int64
        # cumfree row of a node whose children are all free, per level.
        self._free_cumfree = [
            (self._node_voxels[level + 1] * np.arange(self._branching)).astype(count_dtype)
            for level in range(depth)
        ]
        self._levels = [
            _Level(self._branching, level == depth - 1, count_dtype, self._node_voxels[level])
            for level in range(depth)
        ]
        self._alloc(0, 1, removed=False)  # the root, always stored

    # ------------------------------------------------------------------ node pool
    def _alloc(self, level: int, count: int, removed: bool) -> np.ndarray:
        """Allocate ``count`` nodes at ``level``, all children FREE (or all REMOVED)."""
        pool = self._levels[level]
        reuse = min(count, pool.n_free)
        fresh = count - reuse
        first_fresh = pool.size
        if fresh:
            pool.reserve(first_fresh + fresh)
            pool.size += fresh
            # New rows are contiguous: slice assignments are far cheaper than fancy ones.
            self._init_rows(level, slice(first_fresh, first_fresh + fresh), removed)
        index = np.arange(first_fresh - reuse, first_fresh + fresh)
        if reuse:
            index[:reuse] = pool.free_stack[pool.n_free - reuse : pool.n_free]
            pool.n_free -= reuse
            self._init_rows(level, index[:reuse], removed)
        return index

    def _init_rows(self, level: int, rows: slice | np.ndarray, removed: bool) -> None:
        """Make the nodes ``rows`` of ``level`` entirely free (or entirely removed)."""
        pool = self._levels[level]
        if pool.is_leaf_level:
            pool.mask[rows] = self._full_mask if removed else np.uint64(0)
        else:
            pool.slots[rows] = REMOVED if removed else FREE
            pool.cumfree[rows] = 0 if removed else self._free_cumfree[level]
        pool.removed[rows] = self._node_voxels[level] if removed else 0

    def _release_subtrees(self, level: int, index: np.ndarray) -> None:
        """Return nodes at ``level`` and everything below them to the free stacks."""
        while index.size and level < self.depth:
            pool = self._levels[level]
            if not pool.is_leaf_level:
                children = pool.slots.take(index, axis=0).ravel()
                children = children[children >= 0].astype(np.int64)
            else:
                children = np.empty(0, dtype=np.int64)
            pool.push_free(index)
            index, level = children, level + 1

    def _recount(self, visited: list[np.ndarray]) -> None:
        """Recompute counts of visited nodes bottom-up and prune uniform children.

        ``visited[level]`` holds unique node indices whose subtree may have changed; every
        ancestor of a visited node must be visited too.
        """
        for level in range(self.depth - 1, -1, -1):
            nodes = visited[level]
            if nodes.size == 0:
                continue
            pool = self._levels[level]
            if pool.is_leaf_level:
                pool.removed[nodes] = _popcount(pool.mask[nodes])
                continue
            rows = pool.slots.take(nodes, axis=0)
            child_full = self._node_voxels[level + 1]
            child_removed = self._levels[level + 1].removed_ext.take(rows)
            uniform = (child_removed == 0) | (child_removed == child_full)
            uniform &= rows >= 0
            if uniform.any():
                # A uniform child has only sentinel children (they were pruned first), so
                # releasing the single node is enough.
                self._levels[level + 1].push_free(rows[uniform].astype(np.int64))
                rows[uniform] = np.where(child_removed[uniform] == 0, FREE, REMOVED)
                pool.slots[nodes] = rows
            self._store_counts(level, nodes, child_removed)

    def _store_counts(self, level: int, nodes: np.ndarray, child_removed: np.ndarray) -> np.ndarray:
        """Set ``removed`` and ``cumfree`` of inner nodes from their children's removed counts.

        Parameters
        ----------
        level : int
            An inner level.
        nodes : (m,) int
            Node indices at ``level``.
        child_removed : (m, 2**d) int64
            Removed voxels below each child slot (sentinels included).

        Returns
        -------
        removed : (m,) int
            The new removed counts of ``nodes``.
        """
        pool = self._levels[level]
        if child_removed.size <= _MATMUL_SIZE and self._node_voxels[level] <= _EXACT_FLOAT_INT:
            # Prefix sums of the removed counts as one product with a (2**d, 2**d + 1) matrix
            # of ones (exclusive sums, then the total): BLAS beats a scan along the short
            # child axis 2-4x for small tables, and float64 sums of integers are exact
            # while every partial sum stays below 2**53.
            sums = child_removed.astype(np.float64) @ self._prefix_ones
            removed = sums[:, -1]
            pool.removed[nodes] = removed
            cumfree = self._free_cumfree[level] - sums[:, :-1]
            pool.cumfree_rows[nodes] = _as_rows(cumfree.astype(pool.cumfree.dtype))
            return removed
        free = self._node_voxels[level + 1] - child_removed
        if nodes.size < 512:
            cum = free.cumsum(axis=1, dtype=pool.cumfree.dtype)
        else:
            # Column by column: a scan along a short axis is slow in numpy for many rows.
            cum = np.empty(free.shape, dtype=pool.cumfree.dtype)
            cum[:, 0] = free[:, 0]
            for c in range(1, self._branching):
                np.add(cum[:, c - 1], free[:, c], out=cum[:, c])
        removed = self._node_voxels[level] - cum[:, -1]
        pool.removed[nodes] = removed
        cum -= free  # exclusive prefix sums
        pool.cumfree_rows[nodes] = _as_rows(cum)
        return removed

    # ------------------------------------------------------------------ coordinates
    def _keys_of(self, points: np.ndarray, name: str = "points") -> np.ndarray:
        """Validated voxel keys (n, d) int64 of float points (n, d)."""
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != self.d:
            raise ValueError(f"{name} must have shape (n, {self.d}), got {points.shape}")
        finite = np.isfinite(points).all(axis=1)
        if not finite.all():
            row = int(np.nonzero(~finite)[0][0])
            raise ValueError(f"row {row} of {name} is not finite: {points[row].tolist()}")
        if self.periodic.any():
            # Only wrap values outside [low, high] so that `high` stays in the last voxel.
            outside = (points < self.low) | (points > self.high)
            wrap = outside & self.periodic
            if wrap.any():
                points = np.where(wrap, self.low + np.mod(points - self.low, self._period), points)
        outside = ((points < self.low) | (points > self.high)).any(axis=1)
        if outside.any():
            row = int(np.nonzero(outside)[0][0])
            raise ValueError(
                f"row {row} of {name}, {points[row].tolist()}, lies outside the box "
                f"[{self.low.tolist()}, {self.high.tolist()}]"
            )
        return self._keys_unchecked(points)

    def _keys_unchecked(self, points: np.ndarray) -> np.ndarray:
        keys = np.floor((points - self.low) / self.voxel_size).astype(np.int64)
        np.clip(keys, 0, self._cells - 1, out=keys)
        return keys

    def _codes_of_keys(self, keys: np.ndarray, name: str = "keys") -> np.ndarray:
        keys = np.asarray(keys)
        if keys.ndim != 2 or keys.shape[1] != self.d:
            raise ValueError(f"{name} must have shape (n, {self.d}), got {keys.shape}")
        if keys.size and not np.issubdtype(keys.dtype, np.integer):
            raise ValueError(f"{name} must be integer voxel coordinates, got dtype {keys.dtype}")
        bad = ((keys < 0) | (keys >= self._cells)).any(axis=1)
        if bad.any():
            row = int(np.nonzero(bad)[0][0])
            raise ValueError(
                f"row {row} of {name}, {keys[row].tolist()}, is outside [0, {self._cells})"
            )
        return morton._encode_unchecked(keys.astype(np.uint64), self.depth)

    def voxel_keys(self, points: np.ndarray) -> np.ndarray:
        """Integer voxel coordinates of points.

        Parameters
        ----------
        points : (n, d) array of float

        Returns
        -------
        keys : (n, d) int64 in ``[0, 2**depth)``
        """
        return self._keys_of(points)

    def voxel_bounds(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float corners ``lo, hi`` (each (n, d)) of the voxels with integer coordinates ``keys``."""
        keys = np.asarray(keys, dtype=np.int64)
        return self.low + keys * self.voxel_size, self.low + (keys + 1) * self.voxel_size

    # ------------------------------------------------------------------ queries
    def _free_of_codes(self, codes: np.ndarray) -> np.ndarray:
        n = codes.size
        result = np.ones(n, dtype=bool)
        active = np.arange(n)
        node = np.zeros(n, dtype=np.int64)
        digit_mask = np.uint64(self._branching - 1)
        for level in range(self.depth):
            if active.size == 0:
                break
            shift = np.uint64(self.d * (self.depth - 1 - level))
            digit = (codes >> shift) & digit_mask
            pool = self._levels[level]
            if pool.is_leaf_level:
                result[active] = ((pool.mask[node] >> digit) & np.uint64(1)) == 0
                break
            slot = pool.slots.reshape(-1).take(node * self._branching + digit.astype(np.int64))
            result[active[slot == REMOVED]] = False
            deeper = slot >= 0
            active, node, codes = active[deeper], slot[deeper].astype(np.int64), codes[deeper]
        return result

    def is_free(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies in a free voxel.

        Parameters
        ----------
        points : (n, d) array of float
            Inside ``[low, high]`` (wrapped on periodic axes).

        Returns
        -------
        free : (n,) bool

        Raises
        ------
        ValueError
            If a row is NaN/inf or outside the box on a non-periodic axis (the message names
            the row).
        """
        keys = self._keys_of(points)
        return self._free_of_codes(morton._encode_unchecked(keys.astype(np.uint64), self.depth))

    def is_free_voxel(self, keys: np.ndarray) -> np.ndarray:
        """Whether voxels with integer coordinates ``keys`` (n, d) are free; (n,) bool."""
        return self._free_of_codes(self._codes_of_keys(keys))

    @property
    def total_voxels(self) -> int:
        return self._node_voxels[0]

    @property
    def removed_voxels(self) -> int:
        return int(self._levels[0].removed[0])

    @property
    def free_voxels(self) -> int:
        return self.total_voxels - self.removed_voxels

    @property
    def total_volume(self) -> float:
        """Volume of the whole box."""
        return float(np.prod(self.high - self.low))

    @property
    def free_volume(self) -> float:
        """Volume of the free voxels."""
        return self.free_voxels * self._voxel_volume

    @property
    def free_fraction(self) -> float:
        """Free voxels / all voxels (exact ratio of integers)."""
        return self.free_voxels / self.total_voxels

    @property
    def node_count(self) -> int:
        """Stored nodes, the root included."""
        return sum(pool.live_count for pool in self._levels)

    @property
    def nbytes(self) -> int:
        """Bytes held by the node arrays (allocated capacity, not just used rows)."""
        return sum(pool.nbytes for pool in self._levels)

    # ------------------------------------------------------------------ carving
    def _finish_mutation(self, before: int, carve: bool) -> int:
        changed = abs(self.removed_voxels - before)
        if changed:
            self.mutation_count += 1
            if not carve:
                self.grow_count += 1
        return changed

    def _apply_codes(self, codes: np.ndarray, carve: bool) -> int:
        """Set the voxels with Morton codes ``codes`` removed (carve) or free (restore)."""
        before = self.removed_voxels
        codes = np.unique(codes)  # sorted: equal prefixes are adjacent at every level
        target, other = (REMOVED, FREE) if carve else (FREE, REMOVED)
        visited = [np.empty(0, dtype=np.int64) for _ in range(self.depth)]
        node = np.zeros(codes.size, dtype=np.int64)
        digit_mask = np.uint64(self._branching - 1)
        B = self._branching
        for level in range(self.depth):
            if codes.size == 0:
                break
            shift = np.uint64(self.d * (self.depth - 1 - level))
            digit = ((codes >> shift) & digit_mask).astype(np.int64)
            pool = self._levels[level]
            first = np.ones(node.size, dtype=bool)
            first[1:] = node[1:] != node[:-1]  # nodes of sorted codes come in runs
            starts = np.nonzero(first)[0]
            visited[level] = node[starts]
            if pool.is_leaf_level:
                bits = np.bitwise_or.reduceat(self._child_bits[digit], starts)
                if carve:
                    pool.mask[node[starts]] |= bits
                else:
                    pool.mask[node[starts]] &= ~bits
                break
            flat = pool.slots.reshape(-1)
            where = node * B + digit
            slot = flat[where].astype(np.int64)
            keep = slot != target  # voxels already in the wanted state need no work
            codes, where, slot = codes[keep], where[keep], slot[keep]
            need = slot == other
            if need.any():
                need_at = where[need]
                new_first = np.ones(need_at.size, dtype=bool)
                new_first[1:] = need_at[1:] != need_at[:-1]
                new = self._alloc(level + 1, int(new_first.sum()), removed=not carve)
                flat = pool.slots.reshape(-1)
                flat[need_at[new_first]] = new
                slot[need] = new[np.cumsum(new_first) - 1]
            node = slot
        self._recount(visited)
        return self._finish_mutation(before, carve)

    def carve_voxels(self, keys: np.ndarray) -> int:
        """Remove voxels given by integer coordinates.

        Parameters
        ----------
        keys : (n, d) array of int in ``[0, 2**depth)``; duplicates allowed, n may be 0.

        Returns
        -------
        int
            Number of voxels newly removed.
        """
        return self._apply_codes(self._codes_of_keys(keys), carve=True)

    def restore_voxels(self, keys: np.ndarray) -> int:
        """Make voxels free again (inverse of :meth:`carve_voxels`); returns how many were freed."""
        return self._apply_codes(self._codes_of_keys(keys), carve=False)

    @staticmethod
    def _region_tests(
        region: RegionLike,
    ) -> tuple[Callable[[np.ndarray, np.ndarray], np.ndarray], Callable[[np.ndarray, np.ndarray], np.ndarray] | None]:
        if hasattr(region, "contains"):
            return region.contains, getattr(region, "intersects", None)
        if callable(region):
            return region, None
        raise TypeError(
            "region must have contains(lo, hi) (and ideally intersects(lo, hi)), or be a "
            f"callable inside(lo, hi); got {type(region).__name__}"
        )

    def _region_axes(self, region: RegionLike) -> tuple[int, ...]:
        axes = getattr(region, "axes", None)
        if axes is None or not hasattr(region, "contains"):
            return tuple(range(self.d))
        axes = tuple(sorted({int(a) for a in axes}))
        if axes and (axes[0] < 0 or axes[-1] >= self.d):
            raise ValueError(f"region axes {axes} do not exist in a {self.d}-d tree")
        return axes

    def _common_cell_level(self, region: RegionLike, axes: tuple[int, ...]) -> tuple[int, list[int]] | None:
        """Deepest level whose cells hold the region's whole bounding box, if it has one.

        Uses the optional ``region.bounds() -> (lo, hi)`` over ``region.axes``.  Returns
        ``(level, key)`` with ``key`` the voxel coordinates (d,) of the box's low corner on
        the region's axes; ``(0, ...)`` without bounds; None when no voxel can lie inside the
        region (its box misses the tree or fits within a single voxel).
        """
        bounds = getattr(region, "bounds", None) if hasattr(region, "contains") else None
        if bounds is None or not axes or getattr(region, "axes", None) is None:
            return 0, [0] * self.d
        b_lo, b_hi = bounds()
        region_axes = [int(a) for a in region.axes]  # bounds() follow the region's axis order
        if len(b_lo) != len(region_axes) or len(b_hi) != len(region_axes):
            raise ValueError(f"region.bounds() must give two arrays of {len(region_axes)} values")
        key = [0] * self.d
        differing_bits = 0
        # Plain floats: this runs once per carve on two numbers, where numpy calls cost more.
        for a, lo_a, hi_a in zip(region_axes, b_lo, b_hi):
            lo_a, hi_a = float(lo_a), float(hi_a)
            low, high = self._low_list[a], self._high_list[a]
            if not (hi_a >= low and lo_a <= high):  # misses the tree (or NaN)
                return None
            # Widen by a hair so that rounding can only make the walk start higher up.
            pad = 1e-9 * max(high - low, 1.0)
            size = self._size_list[a]
            k_lo = min(max(math.floor((max(lo_a - pad, low) - low) / size), 0), self._cells - 1)
            k_hi = min(max(math.floor((min(hi_a + pad, high) - low) / size), 0), self._cells - 1)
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
        d, B = self.d, self._branching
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
        plan.cell_bits = np.where(in_cell, self._child_bits, np.uint64(0)).sum(axis=1, dtype=np.uint64)
        plan.walk_tables = np.where(in_cell, 0, -1).astype(np.int32)[:, None, :]
        ignored = np.array([a not in axes for a in range(d)])[:, None]
        low, high, size = self.low[:, None], self.high[:, None], self.voxel_size[:, None]
        plan.box_base = np.stack([low, np.where(ignored, high, low)])
        plan.box_scale = np.stack([size, np.where(ignored, 0.0, size)])
        plan.box_shift = [
            np.stack([np.zeros((d, 1), dtype=np.int64), np.where(ignored, 0, 1 << (self.depth - level - 1))])
            for level in range(self.depth)
        ]
        self._plans[axes] = plan
        return plan

    def _apply_region(self, region: RegionLike, carve: bool) -> int:
        """Vectorised descent: contained children become uniform, intersected ones split.

        Regions that declare ``axes`` answer the same for boxes that differ only on other
        axes, so the tests run once per distinct projection (a "cell") and are shared by all
        nodes above it, e.g. by every yaw block of a disc extruded over yaw.

        The cells of several levels are tested in one call (see _CellBatch); per level, one
        gather of the cells' codes by (node, child) then says for every child of every node
        whether it is split (and into which cell), disjoint or inside.  The counts are
        recomputed afterwards from what the descent recorded (only the children it descended
        into can have changed, so only they can have become uniform).
        """
        contains, intersects = self._region_tests(region)
        classify = getattr(region, "classify", None) if hasattr(region, "contains") else None
        axes = self._region_axes(region)
        found = self._common_cell_level(region, axes)
        if found is None:
            return 0  # the region's bounds hold no whole voxel
        start, key = found
        plan = self._region_plan(axes)
        d, depth = self.d, self.depth

        before = self.removed_voxels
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
        tests = (contains, intersects, classify)
        batch: _CellBatch | None = None
        leaf_bits = None  # the voxel bits to set (or clear) in each node of the last level
        for level in range(depth):
            if nodes.size == 0:
                break
            pool = self._levels[level]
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
                    batch, node_cell = self._next_batch(batch, tests, plan, cell_origin, node_cell, level)
                j = level - batch.level
                if pool.is_leaf_level:
                    if leaf_bits is None:  # the first tested level is the last one
                        leaf_bits = batch.inside_bits(j, plan.cell_bits).take(node_cell - batch.parent_offset(j))
                    old_masks = pool.mask.take(nodes)
                    new_masks = old_masks | leaf_bits if carve else old_masks & ~leaf_bits
                    if (new_masks != old_masks).any():
                        pool.mask[nodes] = new_masks
                        changed = True
                    leaf = (nodes, new_masks)
                    break
                per_child = batch.code.take(batch.children[j] + node_cell[:, None])  # (m, B)
                any_inside = batch.any_inside[j]
            rows = pool.slots.take(nodes, axis=0)
            level_changed = False
            if any_inside:
                inside = per_child == -2
                swallowed = rows[inside]
                if (swallowed != target).any():
                    swallowed = swallowed[swallowed >= 0]
                    if swallowed.size:
                        self._release_subtrees(level + 1, swallowed.astype(np.int64))
                    rows[inside] = target
                    level_changed = True
            # ndarray methods rather than np.flatnonzero / np.count_nonzero: those add
            # Python-level wrappers, which cost about as much as the work on small arrays.
            split_at = ((per_child >= 0) & (rows != target)).reshape(-1).nonzero()[0]
            flat_rows = rows.reshape(-1)
            children = flat_rows.take(split_at)
            if level == depth - 2 and level >= start and split_at.size:
                # The children are leaves, so their new masks are known here: a new leaf
                # that would end up uniform (none or all of its voxels inside, common along
                # the boundary) is settled in its slot instead of created and pruned again.
                cells = per_child.reshape(-1).take(split_at)
                if level + 1 == batch.end:
                    batch, cells = self._next_batch(batch, tests, plan, cell_origin, cells, level + 1)
                j = level + 1 - batch.level
                leaf_bits = batch.inside_bits(j, plan.cell_bits).take(cells - batch.parent_offset(j))
                uniform = (leaf_bits == 0) | (leaf_bits == self._full_mask)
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
                children[need] = self._alloc(level + 1, need.size, removed=not carve)
                flat_rows[split_at] = children
                level_changed = True
            if level_changed:
                pool.slot_rows[nodes] = _as_rows(rows)
                changed = True
            inner.append((nodes, rows, split_at))
            if level >= start and leaf_bits is None:
                node_cell = per_child.reshape(-1).take(split_at)
            nodes = children
        if not changed:
            return 0  # nothing was created or carved: the counts still hold
        self._recount_descent(inner, leaf)
        return self._finish_mutation(before, carve)

    def _next_batch(self, batch: "_CellBatch | None", tests: tuple, plan: _RegionPlan,
                    start_cell: np.ndarray, cells: np.ndarray, level: int) -> tuple["_CellBatch", np.ndarray]:
        """The cell tests from ``level`` on, after ``batch`` (None: from ``start_cell`` (d, 1)).

        ``cells`` are the cells of nodes at ``level`` in ``batch``'s numbering (all 0 when
        ``batch`` is None); returned renumbered for the new batch.
        """
        if batch is None:
            parents = start_cell
        else:
            parents, cells = batch.split_cells(cells)
        return self._test_cells(*tests, plan, parents, level), cells

    def _test_cells(self, contains, intersects, classify, plan: _RegionPlan, parents: np.ndarray,
                    level: int) -> "_CellBatch":
        """Region tests of all cells below ``parents`` for one or more levels from ``level``.

        ``parents`` (d, p) int64 are the voxel origins of the cells of the nodes at ``level``.
        As many levels are tested, in one call, as hold at most ``_BATCH_CELLS`` cells
        together (at least one level).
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
        if classify is not None:
            status = _checked(classify(lo.T, hi.T), n, "classify", np.int8)
        else:
            # The last level only needs contains (a voxel cannot be split); its "split"
            # answers are not used.
            inside = _checked(contains(lo.T, hi.T), n, "contains")
            status = inside.view(np.int8) * np.int8(2)
            if intersects is None:
                status += ~inside
            else:
                status += _checked(intersects(lo.T, hi.T), n, "intersects") & ~inside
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
            counts = _popcount(masks)
            self._levels[-1].removed[nodes] = counts
        for level in range(len(inner) - 1, -1, -1):
            nodes, rows, split_at = inner[level]
            below = self._levels[level + 1]
            if counts.size:
                child_full = self._node_voxels[level + 1]
                uniform = (counts == 0) | (counts == child_full)
                if uniform.any():
                    # A uniform child has only sentinel children (they were pruned first), so
                    # releasing the single node is enough.
                    below_nodes = rows.reshape(-1).take(split_at[uniform])
                    below.push_free(below_nodes.astype(np.int64))
                    rows.reshape(-1)[split_at[uniform]] = np.where(counts[uniform] == 0, FREE, REMOVED)
                    self._levels[level].slot_rows[nodes] = _as_rows(rows)
            counts = self._store_counts(level, nodes, below.removed_ext.take(rows))

    def carve_region(self, region: RegionLike) -> int:
        """Remove every voxel that lies entirely inside a region.

        Parameters
        ----------
        region : object or callable
            Either an object with vectorised ``contains(lo, hi)`` and ``intersects(lo, hi)``
            (see :mod:`shrink_sampler.tree.regions`; cost grows with the region's boundary), or a
            plain callable ``inside(lo, hi) -> (n,) bool`` telling whether boxes lie entirely
            inside.  A plain callable (or an object without ``intersects``) gives no way to
            skip boxes, so the whole tree down to single voxels is visited: only viable for
            ``2**(d*depth)`` up to about 1e6.

        Returns
        -------
        int
            Number of voxels newly removed.
        """
        return self._apply_region(region, carve=True)

    def restore_region(self, region: RegionLike) -> int:
        """Make every voxel entirely inside ``region`` free again; returns how many were freed."""
        return self._apply_region(region, carve=False)

    def _wrapped_boxes(self, lo: np.ndarray, hi: np.ndarray, clip: bool) -> list[tuple[np.ndarray, np.ndarray]]:
        """Split a box into non-wrapping boxes inside the tree (periodic axes wrap).

        On a periodic axis ``lo > hi`` means the interval wraps through ``high``; an interval
        longer than the period covers the whole axis.  Non-periodic axes are clipped to the
        box when ``clip``.  Returns a (possibly empty) list of (lo, hi) pairs.
        """
        per_axis: list[list[tuple[float, float]]] = []
        for a in range(self.d):
            a_lo, a_hi = float(lo[a]), float(hi[a])
            low, high, period = float(self.low[a]), float(self.high[a]), float(self._period[a])
            if self.periodic[a]:
                if a_hi < a_lo:
                    a_hi += period * np.ceil((a_lo - a_hi) / period)
                if a_hi - a_lo >= period:
                    per_axis.append([(low, high)])
                    continue
                start = low + float(np.mod(a_lo - low, period))
                end = start + (a_hi - a_lo)
                if end <= high:
                    per_axis.append([(start, end)])
                else:
                    per_axis.append([(start, high), (low, end - period)])
            else:
                if a_hi < a_lo:
                    raise ValueError(
                        f"box lo > hi on non-periodic axis {a}: {a_lo} > {a_hi}"
                    )
                if clip:
                    a_lo, a_hi = max(a_lo, low), min(a_hi, high)
                    if a_hi < a_lo:
                        return []
                per_axis.append([(a_lo, a_hi)])
        boxes = [(np.empty(0), np.empty(0))]
        for intervals in per_axis:
            boxes = [
                (np.append(b_lo, i_lo), np.append(b_hi, i_hi))
                for b_lo, b_hi in boxes
                for i_lo, i_hi in intervals
            ]
        return boxes

    def _check_box(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo = np.asarray(lo, dtype=float).reshape(-1)
        hi = np.asarray(hi, dtype=float).reshape(-1)
        if lo.shape != (self.d,) or hi.shape != (self.d,):
            raise ValueError(f"lo and hi must have shape ({self.d},), got {lo.shape} and {hi.shape}")
        if np.isnan(lo).any() or np.isnan(hi).any():
            raise ValueError(f"box bounds must not be NaN: lo={lo.tolist()} hi={hi.tolist()}")
        return lo, hi

    def _apply_box(self, lo: np.ndarray, hi: np.ndarray, carve: bool) -> int:
        lo, hi = self._check_box(lo, hi)
        before_count = self.mutation_count
        changed = 0
        for b_lo, b_hi in self._wrapped_boxes(lo, hi, clip=False):
            changed += self._apply_region(BoxRegion(b_lo, b_hi), carve)
        self.mutation_count = before_count + (1 if changed else 0)
        return changed

    def carve_box(self, lo: np.ndarray, hi: np.ndarray) -> int:
        """Remove every voxel lying entirely inside the closed box ``[lo, hi]``.

        Parameters
        ----------
        lo, hi : (d,) array of float
            May reach outside the tree.  On periodic axes the box wraps: ``lo > hi`` or an
            interval crossing ``high`` continues from ``low``.  On other axes ``lo > hi`` is a
            ValueError.

        Returns
        -------
        int
            Number of voxels newly removed.
        """
        return self._apply_box(lo, hi, carve=True)

    def restore_box(self, lo: np.ndarray, hi: np.ndarray) -> int:
        """Make every voxel entirely inside ``[lo, hi]`` free again; returns how many were freed."""
        return self._apply_box(lo, hi, carve=False)

    def fill_enclosed(self, point: np.ndarray, max_voxels: int) -> int:
        """Remove the free component containing ``point`` if it has at most ``max_voxels`` voxels.

        Voxels are neighbours when they share a face (2*d neighbours, wrapping on periodic
        axes).  The flood fill stops as soon as the component grows beyond ``max_voxels`` and
        then changes nothing, so a leaky boundary cannot eat the free space; its cost is
        bounded by ``O(max_voxels * d * depth)``.

        Parameters
        ----------
        point : (d,) array of float
        max_voxels : int >= 0

        Returns
        -------
        int
            Voxels removed: the component size, or 0 if it was too big or ``point`` is not free.
        """
        if int(max_voxels) < 0:
            raise ValueError(f"max_voxels must be >= 0, got {max_voxels}")
        key = self._keys_of(np.asarray(point, dtype=float).reshape(1, -1), "point")
        seed = morton._encode_unchecked(key.astype(np.uint64), self.depth)
        if not self._free_of_codes(seed)[0]:
            return 0
        layers = [seed]
        previous = np.empty(0, dtype=np.uint64)
        total = 1
        if total > max_voxels:
            return 0
        while layers[-1].size:
            layer = layers[-1]
            keys = morton._decode_unchecked(layer, self.d, self.depth).astype(np.int64)
            neighbours = []
            for a in range(self.d):
                for step in (-1, 1):
                    moved = keys.copy()
                    moved[:, a] += step
                    if self.periodic[a]:
                        moved[:, a] %= self._cells
                    else:
                        moved = moved[(moved[:, a] >= 0) & (moved[:, a] < self._cells)]
                    neighbours.append(moved)
            cand = np.unique(
                morton._encode_unchecked(np.concatenate(neighbours).astype(np.uint64), self.depth)
            )
            # In breadth-first order, neighbours of layer k lie in layers k-1, k or k+1.
            cand = cand[~_sorted_member(cand, layer) & ~_sorted_member(cand, previous)]
            cand = cand[self._free_of_codes(cand)]
            total += cand.size
            if total > max_voxels:
                return 0
            previous = layer
            layers.append(cand)
        return self._apply_codes(np.concatenate(layers), carve=True)

    # ------------------------------------------------------------------ sampling
    def _descend(self, level0: np.ndarray, node0: np.ndarray, code0: np.ndarray, rank: np.ndarray) -> np.ndarray:
        """Full-depth Morton codes of the ``rank``-th free voxel below given start nodes.

        Parameters
        ----------
        level0, node0, code0 : (n,) int / int / uint64
            Start level, node index at that level and its Morton prefix.
        rank : (n,) int64
            In ``[0, free voxels below the start node)``.
        """
        d, depth, B = self.d, self.depth, self._branching
        n = rank.size
        out = np.zeros(n, dtype=np.uint64)
        uniform_start = n and level0.min() == level0.max() == 0
        if uniform_start:
            active, node, code, r = np.arange(n), node0, code0, rank
        else:
            active = np.empty(0, dtype=np.int64)
            node = np.empty(0, dtype=np.int64)
            code = np.empty(0, dtype=np.uint64)
            r = np.empty(0, dtype=np.int64)
        branch = np.uint64(d)
        for level in range(depth):
            if not uniform_start:
                start = np.nonzero(level0 == level)[0]
                if start.size:
                    active = np.concatenate([active, start])
                    node = np.concatenate([node, node0[start]])
                    code = np.concatenate([code, code0[start]])
                    r = np.concatenate([r, rank[start]])
            if active.size == 0:
                continue
            pool = self._levels[level]
            if pool.is_leaf_level:
                free_bits = ~pool.mask[node] & self._full_mask
                if self._select_table is not None:
                    # Table of "position of the r-th set bit" for every bit pattern.
                    child = self._select_table[(free_bits << np.uint64(d)) + r.astype(np.uint64)]
                else:
                    # Select the r-th free (zero) bit of the voxel mask by halving d times.
                    child = np.zeros(active.size, dtype=np.uint64)
                    for bit in range(d - 1, -1, -1):
                        half = np.uint64(1 << bit)
                        lower = (free_bits >> child) & np.uint64((1 << (1 << bit)) - 1)
                        count = _popcount(lower)
                        right = count <= r
                        r = r - np.where(right, count, 0)
                        child += np.where(right, half, np.uint64(0))
                out[active] = (code << branch) | child
                break
            # Exclusive prefix sums are non-decreasing, so "<= r" holds on a prefix of the
            # row; its length minus one is the child holding the r-th free voxel.
            rows = pool.cumfree.take(node, axis=0)
            child = _count_true_per_row(rows <= r[:, None]) - 1
            r = r - rows.reshape(-1).take(np.arange(0, child.size * B, B) + child)
            base = node * B
            code = (code << branch) | child.astype(np.uint64)
            slot = pool.slots.reshape(-1).take(base + child)
            done = slot == FREE
            if done.any():
                # The rank inside an entirely free block is the voxel's Morton suffix.
                shift = np.uint64(d * (depth - level - 1))
                out[active[done]] = (code[done] << shift) | r[done].astype(np.uint64)
                deeper = ~done
                active, code, r, slot = active[deeper], code[deeper], r[deeper], slot[deeper]
            node = slot.astype(np.int64)
        return out

    def _points_in_voxels(self, codes: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Uniform points inside the voxels with Morton codes ``codes``; (n, d)."""
        keys = morton._decode_unchecked(codes, self.d, self.depth).astype(np.int64)
        points = self.low + (keys + rng.random(keys.shape)) * self.voxel_size
        np.clip(points, self.low, self.high, out=points)
        # Rounding may put a point on the far face of its voxel; use the centre there so that
        # is_free() of a handed-out sample always looks at the voxel it was drawn from.
        off = (self._keys_unchecked(points) != keys).any(axis=1)
        if off.any():
            points[off] = self.low + (keys[off] + 0.5) * self.voxel_size
        return points

    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Points drawn independently and exactly uniformly from the free volume.

        Descends from the root choosing children in proportion to their free voxel counts
        (one integer rank per sample), then draws uniformly inside the voxel reached.

        Parameters
        ----------
        n : int >= 0
        rng : numpy.random.Generator

        Returns
        -------
        points : (n, d) float ndarray

        Raises
        ------
        NoFreeSpaceError
            If no voxel is free.
        """
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        free = self.free_voxels
        if free == 0:
            raise NoFreeSpaceError("the sample space tree has no free voxel left to sample")
        rank = rng.integers(0, free, size=n, dtype=np.int64)
        zeros = np.zeros(n, dtype=np.int64)
        codes = self._descend(zeros, zeros, np.zeros(n, dtype=np.uint64), rank)
        return self._points_in_voxels(codes, rng)

    def _neighbourhood_pieces(self, q_lo: np.ndarray, q_hi: np.ndarray):
        """Split the free part of the (non-wrapping) box [q_lo, q_hi] into sampleable pieces.

        Returns ``(box_lo, box_hi, box_key_lo, box_key_hi)`` for free blocks clipped to the
        box and ``(level, node, code, free_voxels)`` for stored nodes entirely inside it.
        """
        box_lo, box_hi, key_lo, key_hi = [], [], [], []
        sub_level, sub_node, sub_code, sub_free = [], [], [], []
        nodes = np.zeros(1, dtype=np.int64)
        codes = np.zeros(1, dtype=np.uint64)
        origins = np.zeros((1, self.d), dtype=np.int64)
        branch = np.uint64(self.d)
        for level in range(self.depth):
            if nodes.size == 0:
                break
            pool = self._levels[level]
            side = 1 << (self.depth - level - 1)
            corner = (origins[:, None, :] + self._offsets[None] * side).reshape(-1, self.d)
            child_code = ((codes[:, None] << branch) | np.arange(self._branching, dtype=np.uint64)).reshape(-1)
            if pool.is_leaf_level:
                flat = ((pool.mask[nodes][:, None] >> self._child_bits_index[None, :]) & np.uint64(1)).astype(bool).reshape(-1)
            else:
                flat = pool.slots.take(nodes, axis=0).reshape(-1)
            lo = self.low + corner * self.voxel_size
            hi = self.low + (corner + side) * self.voxel_size
            c_lo, c_hi = np.maximum(lo, q_lo), np.minimum(hi, q_hi)
            overlap = (c_hi > c_lo).all(axis=1)
            if pool.is_leaf_level:
                free_block = overlap & ~flat
            else:
                free_block = overlap & (flat == FREE)
            box_lo.append(c_lo[free_block])
            box_hi.append(c_hi[free_block])
            key_lo.append(corner[free_block])
            key_hi.append(corner[free_block] + side)
            if pool.is_leaf_level:
                break
            stored = overlap & (flat >= 0)
            whole = stored & ((lo >= q_lo) & (hi <= q_hi)).all(axis=1)
            if whole.any():
                child = flat[whole].astype(np.int64)
                sub_level.append(np.full(child.size, level + 1, dtype=np.int64))
                sub_node.append(child)
                sub_code.append(child_code[whole])
                sub_free.append(self._node_voxels[level + 1] - self._levels[level + 1].removed[child])
            split = stored & ~whole
            nodes, codes, origins = flat[split].astype(np.int64), child_code[split], corner[split]

        def cat(parts, shape_tail=(), dtype=float):
            return np.concatenate(parts) if parts else np.empty((0,) + shape_tail, dtype=dtype)

        return (
            (cat(box_lo, (self.d,)), cat(box_hi, (self.d,)), cat(key_lo, (self.d,), np.int64), cat(key_hi, (self.d,), np.int64)),
            (cat(sub_level, dtype=np.int64), cat(sub_node, dtype=np.int64), cat(sub_code, dtype=np.uint64), cat(sub_free, dtype=np.int64)),
        )

    def sample_near(
        self,
        center: np.ndarray,
        distance: float | np.ndarray,
        n: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """Points uniform over the free part of the box ``[center - distance, center + distance]``.

        On non-periodic axes the box is clipped to the tree; on periodic axes it wraps (and
        covers the whole axis once ``2 * distance`` reaches the period).  The neighbourhood is
        not voxel-aligned: partly covered free voxels count with the covered volume only, so
        the result is exactly uniform over (free voxels) intersected with the box.

        Parameters
        ----------
        center : (d,) array of float
        distance : float or (d,) array of float, > 0 (inf allowed)
        n : int >= 0
        rng : numpy.random.Generator

        Returns
        -------
        points : (n, d) float ndarray

        Raises
        ------
        NoFreeSpaceError
            If the neighbourhood holds no free volume.
        """
        center = np.asarray(center, dtype=float).reshape(-1)
        if center.shape != (self.d,) or not np.isfinite(center).all():
            raise ValueError(f"center must be {self.d} finite numbers, got {center.tolist()}")
        distance = np.broadcast_to(np.asarray(distance, dtype=float), (self.d,))
        if np.isnan(distance).any() or (distance <= 0).any():
            raise ValueError(f"distance must be > 0 on every axis, got {distance.tolist()}")
        n = int(n)
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        with np.errstate(invalid="ignore"):
            q_lo = np.where(np.isinf(distance), -np.inf, center - distance)
            q_hi = np.where(np.isinf(distance), np.inf, center + distance)
        q_lo = np.where(self.periodic & np.isinf(distance), self.low, q_lo)
        q_hi = np.where(self.periodic & np.isinf(distance), self.high, q_hi)
        blocks, subtrees = [], []
        for b_lo, b_hi in self._wrapped_boxes(q_lo, q_hi, clip=True):
            block, sub = self._neighbourhood_pieces(b_lo, b_hi)
            blocks.append(block)
            subtrees.append(sub)
        if not blocks:
            raise NoFreeSpaceError(f"the neighbourhood of {center.tolist()} lies outside the tree")
        b_lo, b_hi, k_lo, k_hi = (np.concatenate(parts) for parts in zip(*blocks))
        s_level, s_node, s_code, s_free = (np.concatenate(parts) for parts in zip(*subtrees))
        weights = np.concatenate([np.prod(b_hi - b_lo, axis=1), s_free * self._voxel_volume])
        total = float(weights.sum())
        if not total > 0:
            raise NoFreeSpaceError(
                f"no free volume within {distance.tolist()} of {center.tolist()}"
            )
        cumulative = np.cumsum(weights)
        piece = np.searchsorted(cumulative, rng.random(n) * cumulative[-1], side="right")
        piece = np.minimum(piece, weights.size - 1)
        # Guard against landing on a zero-weight piece through rounding at the very top.
        while True:
            zero = weights[piece] == 0
            if not zero.any():
                break
            piece[zero] -= 1
        points = np.empty((n, self.d))
        in_block = piece < b_lo.shape[0]
        if in_block.any():
            i = piece[in_block]
            p = b_lo[i] + rng.random((i.size, self.d)) * (b_hi[i] - b_lo[i])
            np.clip(p, self.low, self.high, out=p)
            keys = self._keys_unchecked(p)
            off = ((keys < k_lo[i]) | (keys >= k_hi[i])).any(axis=1)
            if off.any():  # rounding onto a neighbouring voxel: fall back to the piece centre
                p[off] = 0.5 * (b_lo[i][off] + b_hi[i][off])
            points[in_block] = p
        in_sub = ~in_block
        if in_sub.any():
            j = piece[in_sub] - b_lo.shape[0]
            rank = (rng.random(j.size) * s_free[j]).astype(np.int64)
            rank = np.minimum(rank, s_free[j] - 1)
            codes = self._descend(s_level[j], s_node[j], s_code[j], rank)
            points[in_sub] = self._points_in_voxels(codes, rng)
        return points

    def sampler(self, rng: np.random.Generator, batch_size: int = 1024) -> "BufferedSampler":
        """A :class:`BufferedSampler` handing out one sample at a time from batches."""
        return BufferedSampler(self, rng, batch_size)

    # ------------------------------------------------------------------ invariants
    def check_invariants(self) -> None:
        """Verify the tree structure; raise AssertionError describing the first violation.

        Checks that every stored node is reachable exactly once from the root, that the free
        stacks hold exactly the unreachable rows, that every count (removed voxels, cumulative
        free voxels per child) equals a recount from the children, and that no stored node
        except the root is entirely free or entirely removed.
        """
        reach = np.zeros(1, dtype=np.int64)
        for level, pool in enumerate(self._levels):
            full = self._node_voxels[level]
            stack = pool.free_stack[: pool.n_free]
            if (reach.size and (reach.min() < 0 or reach.max() >= pool.size)) or (
                stack.size and (stack.min() < 0 or stack.max() >= pool.size)
            ):
                raise AssertionError(f"level {level}: a node index is out of range")
            # Every row is either reachable exactly once or on the free stack exactly once.
            uses = np.bincount(np.concatenate([reach, stack]), minlength=pool.size)
            if pool.size and (uses != 1).any():
                row = int(np.nonzero(uses != 1)[0][0])
                raise AssertionError(
                    f"level {level}: row {row} is referenced or freed {uses[row]} times, not once"
                )
            if pool.is_leaf_level:
                masks = pool.mask[reach]
                if (masks & ~self._full_mask).any():
                    raise AssertionError(f"level {level}: mask bits beyond the {self._branching} children")
                recount = _popcount(masks)
                children = np.empty(0, dtype=np.int64)
            else:
                rows = pool.slots[reach]
                if ((rows < 0) & (rows != FREE) & (rows != REMOVED)).any():
                    raise AssertionError(f"level {level}: invalid sentinel")
                is_node = rows >= 0
                child_full = self._node_voxels[level + 1]
                nxt = self._levels[level + 1]
                if is_node.any() and rows[is_node].max() >= nxt.size:
                    raise AssertionError(f"level {level}: child index out of range")
                child_removed = nxt.removed[np.where(is_node, rows, 0)]
                removed = np.where(is_node, child_removed, np.where(rows == REMOVED, child_full, 0))
                free = child_full - removed
                if not np.array_equal(np.cumsum(free, axis=1) - free, pool.cumfree[reach]):
                    raise AssertionError(f"level {level}: cumulative free counts differ from a recount")
                recount = removed.sum(axis=1)
                children = rows[is_node].astype(np.int64)
            if not np.array_equal(recount, pool.removed[reach]):
                raise AssertionError(f"level {level}: removed counts differ from a recount")
            if level > 0:
                counts = pool.removed[reach]
                if ((counts == 0) | (counts == full)).any():
                    raise AssertionError(
                        f"level {level}: a stored node is entirely free or entirely removed"
                    )
            reach = children

    # ------------------------------------------------------------------ persistence
    def _canonical(self) -> list[np.ndarray]:
        """Per-level tables in breadth-first order with child indices renumbered.

        Inner levels: (m, 2**d) int32 slot tables; last level: (m,) uint64 voxel masks.
        """
        tables = []
        order = np.zeros(1, dtype=np.int64)
        for pool in self._levels:
            if pool.is_leaf_level:
                tables.append(pool.mask[order].copy())
                break
            rows = pool.slots[order].copy()
            is_node = rows >= 0
            order = rows[is_node].astype(np.int64)  # row-major: the next level's BFS order
            rows[is_node] = np.arange(order.size, dtype=np.int32)
            tables.append(rows)
        return tables

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SampleSpaceTree):
            return NotImplemented
        if (self.d, self.depth) != (other.d, other.depth):
            return False
        if not (np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high)
                and np.array_equal(self.periodic, other.periodic)):
            return False
        return all(np.array_equal(a, b) for a, b in zip(self._canonical(), other._canonical()))

    __hash__ = None  # type: ignore[assignment]

    def save(self, path: str | os.PathLike, signature: str | None = None) -> None:
        """Write the tree atomically (temporary file in the same folder, fsync, rename).

        Parameters
        ----------
        path : path-like
        signature : str, optional
            Identity of the world / robot the tree belongs to (default: ``self.signature``);
            :meth:`load` can refuse a file whose signature differs.
        """
        signature = self.signature if signature is None else str(signature)
        tables = self._canonical()
        chunks = []
        for table in tables:
            if table.dtype == np.uint64:
                chunks.append(table.astype("<u8").tobytes())
            else:
                chunks.append(table.astype("<i4").tobytes())
        payload = b"".join(chunks)
        header = {
            "d": self.d,
            "depth": self.depth,
            "low": [float(v) for v in self.low],
            "high": [float(v) for v in self.high],
            "periodic": [bool(v) for v in self.periodic],
            "signature": signature,
            "level_nodes": [int(t.shape[0]) for t in tables],
            "payload_length": len(payload),
            "payload_sha256": hashlib.sha256(payload).hexdigest(),
        }
        header_bytes = json.dumps(header, sort_keys=True).encode("utf-8")
        body = _PREFIX.pack(_MAGIC, _FORMAT_VERSION, len(header_bytes)) + header_bytes + payload
        data = body + hashlib.sha256(body).digest()
        atomic_write_bytes(path, data)

    @classmethod
    def load(cls, path: str | os.PathLike, expected_signature: str | None = None) -> "SampleSpaceTree":
        """Read a tree written by :meth:`save`, verifying everything.

        Parameters
        ----------
        path : path-like
        expected_signature : str, optional
            If given, a file with another signature is refused.

        Raises
        ------
        ValueError
            On a wrong magic, unknown version, truncation, checksum mismatch, inconsistent
            content or signature mismatch; the message says which.
        """
        data = Path(path).read_bytes()
        where = f"sample space tree file {str(path)!r}"
        if len(data) < _PREFIX.size:
            raise ValueError(f"{where} is truncated ({len(data)} bytes)")
        magic, version, header_length = _PREFIX.unpack_from(data)
        if magic != _MAGIC:
            raise ValueError(f"{where} is not a sample space tree file (bad magic {magic!r})")
        if version != _FORMAT_VERSION:
            raise ValueError(f"{where} has format version {version}; this code reads {_FORMAT_VERSION}")
        header_end = _PREFIX.size + header_length
        if len(data) < header_end + _DIGEST_SIZE:
            raise ValueError(f"{where} is truncated (header cut off)")
        try:
            header = json.loads(data[_PREFIX.size : header_end].decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{where} has a corrupted header: {exc}") from None
        if not isinstance(header, dict):
            raise ValueError(f"{where} has a corrupted header (not an object)")
        try:
            payload_length = int(header["payload_length"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{where} has a corrupted header (payload_length)") from None
        expected_size = header_end + payload_length + _DIGEST_SIZE
        if len(data) < expected_size:
            raise ValueError(f"{where} is truncated: {len(data)} of {expected_size} bytes")
        if len(data) > expected_size:
            raise ValueError(f"{where} has {len(data) - expected_size} trailing bytes")
        body = data[: -_DIGEST_SIZE]
        if hashlib.sha256(body).digest() != data[-_DIGEST_SIZE:]:
            raise ValueError(f"{where} is corrupted (checksum mismatch)")
        payload = data[header_end : header_end + payload_length]
        if hashlib.sha256(payload).hexdigest() != header.get("payload_sha256"):
            raise ValueError(f"{where} is corrupted (payload checksum mismatch)")
        try:
            signature = str(header["signature"])
            tree = cls(header["low"], header["high"], int(header["depth"]),
                       np.asarray(header["periodic"], dtype=bool))
            level_nodes = [int(v) for v in header["level_nodes"]]
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{where} has an invalid header: {exc}") from None
        if tree.d != int(header.get("d", -1)):
            raise ValueError(f"{where} has an invalid header (d)")
        if expected_signature is not None and signature != expected_signature:
            raise ValueError(
                f"{where} was saved for signature {signature!r}, not {expected_signature!r} "
                "(another world or robot)"
            )
        tree.signature = signature
        tree._read_payload(payload, level_nodes, where)
        return tree

    def _read_payload(self, payload: bytes, level_nodes: list[int], where: str) -> None:
        B = self._branching
        if len(level_nodes) != self.depth or level_nodes[0] != 1 or min(level_nodes) < 0:
            raise ValueError(f"{where} has an invalid node table layout {level_nodes}")
        offset = 0
        tables = []
        for level, count in enumerate(level_nodes):
            leaf = level == self.depth - 1
            size = count * (8 if leaf else 4 * B)
            if offset + size > len(payload):
                raise ValueError(f"{where}: payload shorter than its node tables")
            if leaf:
                table = np.frombuffer(payload, dtype="<u8", count=count, offset=offset).astype(np.uint64)
                if (table & ~self._full_mask).any():
                    raise ValueError(f"{where}: voxel mask bits beyond {B} children")
            else:
                table = np.frombuffer(payload, dtype="<i4", count=count * B, offset=offset)
                table = table.astype(np.int32).reshape(count, B)
                if ((table < 0) & (table != FREE) & (table != REMOVED)).any():
                    raise ValueError(f"{where}: invalid sentinel at level {level}")
                if not np.array_equal(table[table >= 0], np.arange(level_nodes[level + 1])):
                    raise ValueError(f"{where}: inconsistent child references at level {level}")
            offset += size
            tables.append(table)
        if offset != len(payload):
            raise ValueError(f"{where}: payload length does not match its node tables")
        # Install the tables; the root allocated by __init__ is row 0 of level 0.
        for level, table in enumerate(tables):
            pool = self._levels[level]
            pool.reserve(table.shape[0])
            if pool.is_leaf_level:
                pool.mask[: table.shape[0]] = table
            else:
                pool.slots[: table.shape[0]] = table
            pool.size = table.shape[0]
            pool.n_free = 0
        self._recount([np.arange(pool.size, dtype=np.int64) for pool in self._levels])
        try:
            self.check_invariants()
        except AssertionError as exc:
            raise ValueError(f"{where} holds an invalid tree: {exc}") from None

    def __repr__(self) -> str:
        return (
            f"SampleSpaceTree(d={self.d}, depth={self.depth}, low={self.low.tolist()}, "
            f"high={self.high.tolist()}, periodic={self.periodic.tolist()}, "
            f"free_fraction={self.free_fraction:.6g}, nodes={self.node_count})"
        )


@lru_cache(maxsize=None)
def _select_table(d: int) -> np.ndarray:
    """T[(pattern << d) + r] = position of the r-th set bit of a 2**d-bit pattern."""
    B = 1 << d
    table = np.zeros((1 << B) << d, dtype=np.uint64)
    for pattern in range(1 << B):
        ones = [c for c in range(B) if pattern >> c & 1]
        for rank, c in enumerate(ones):
            table[(pattern << d) + rank] = c
    return table


def _count_true_per_row(flags: np.ndarray) -> np.ndarray:
    """Number of True per row of a C-contiguous (m, B) bool array, B a power of two; int64.

    Rows of up to 8 flags are read as one integer whose bytes are 0/1 and summed with one
    multiplication (a reduction along a short axis is slow in numpy).
    """
    m, B = flags.shape
    flags = np.ascontiguousarray(flags)
    if B == 1:
        return flags[:, 0].astype(np.int64)
    if B <= 8:
        dtype = {2: np.uint16, 4: np.uint32, 8: np.uint64}[B]
        words = flags.view(dtype).reshape(m)
        ones = dtype(int.from_bytes(b"\x01" * B, "little"))
        return ((words * ones) >> dtype(8 * (B - 1))).astype(np.int64)
    words = flags.view(np.uint64)  # (m, B // 8)
    ones = np.uint64(0x0101010101010101)
    total = np.zeros(m, dtype=np.int64)
    for j in range(B // 8):
        total += ((words[:, j] * ones) >> np.uint64(56)).astype(np.int64)
    return total


def _as_rows(table: np.ndarray) -> np.ndarray:
    """A C-contiguous (m, k) array as (m,) items of k values each (a view)."""
    return table.view(_row_dtype(table.shape[1] * table.itemsize)).reshape(-1)


@lru_cache(maxsize=None)
def _row_dtype(nbytes: int) -> np.dtype:
    # Cached: building a dtype from a tuple goes through Python code and costs microseconds.
    return np.dtype((np.void, nbytes))


def _checked(out: np.ndarray, n: int, what: str, dtype: type = np.bool_) -> np.ndarray:
    """A region test's answer, verified to be an (n,) array of ``dtype``."""
    out = np.asarray(out)
    if out.shape != (n,) or out.dtype != dtype:
        raise ValueError(
            f"region.{what} must return a ({n},) {np.dtype(dtype)} array, got {out.dtype} {out.shape}"
        )
    return out


def _sorted_member(values: np.ndarray, sorted_set: np.ndarray) -> np.ndarray:
    """values[i] in sorted_set, for a sorted unique array."""
    if sorted_set.size == 0:
        return np.zeros(values.size, dtype=bool)
    pos = np.minimum(np.searchsorted(sorted_set, values), sorted_set.size - 1)
    return sorted_set[pos] == values


class BufferedSampler:
    """One uniform free sample at a time, drawn from pre-sampled batches.

    A sample handed out never lies in a voxel carved before it was handed out.  After a
    carve, samples are re-checked with :meth:`SampleSpaceTree.is_free` before they are handed
    out, in chunks of ``check_size`` (rejecting the now-removed ones keeps the others uniform
    over the smaller free set; checking lazily keeps a carve between draws cheap).  After a
    restore (the free set grew) the batch is discarded and redrawn.

    Parameters
    ----------
    tree : SampleSpaceTree
    rng : numpy.random.Generator
    batch_size : int >= 1
        Samples drawn per refill.
    check_size : int >= 1
        Samples re-checked at a time after a carve.
    """

    def __init__(self, tree: SampleSpaceTree, rng: np.random.Generator, batch_size: int = 1024,
                 check_size: int = 128) -> None:
        if int(batch_size) < 1 or int(check_size) < 1:
            raise ValueError(f"batch_size and check_size must be >= 1, got {batch_size}, {check_size}")
        self.tree = tree
        self.rng = rng
        self.batch_size = int(batch_size)
        self.check_size = int(check_size)
        self._rows: list[np.ndarray] = []  # remaining samples, next one last
        self._fresh = 0  # how many rows at the end of _rows are valid for the current tree
        self._mutations = tree.mutation_count
        self._grows = tree.grow_count

    def draw(self) -> np.ndarray:
        """One sample, shape (d,), a fresh array.  Raises NoFreeSpaceError when nothing is free."""
        tree = self.tree
        if self._mutations != tree.mutation_count:
            if self._grows != tree.grow_count:
                self._rows = []  # restored space must become reachable: start afresh
            self._fresh = 0
            self._mutations = tree.mutation_count
            self._grows = tree.grow_count
        rows = self._rows
        while self._fresh == 0:
            if not rows:
                # Rows of a fresh batch are disjoint views, so handing them out is like a copy.
                rows = self._rows = list(tree.sample(self.batch_size, self.rng)[::-1])
                self._fresh = len(rows)
                break
            chunk = np.array(rows[-self.check_size :])
            del rows[-self.check_size :]
            keep = chunk[tree.is_free(chunk)]
            rows.extend(keep)
            self._fresh = len(keep)
        self._fresh -= 1
        return rows.pop()

    __call__ = draw
