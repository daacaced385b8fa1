"""The node storage of a sample-space tree: one pool of rows per level, with their counts.

A child that is entirely free or entirely removed is not stored but marked by a sentinel in
its parent's slot (``FREE`` / ``REMOVED``), so memory grows with the boundary of what was
carved, not with its volume.  The pool allocates and releases node rows and recounts nodes
bottom-up after a mutation, turning children that became uniform back into sentinels.
"""

from __future__ import annotations

import numpy as np

from shrink_sampler.tree.bits import as_rows, popcount

__all__ = ["NodePool", "FREE", "REMOVED", "MAX_TOTAL_BITS", "MAX_DIMENSIONS"]

#: Sentinel in a child slot: the child is entirely free (not stored).
FREE = -1
#: Sentinel in a child slot: the child is entirely removed (not stored).
REMOVED = -2

#: Counts are int64, so a tree may hold at most 2**62 voxels (one bit spare for sums).
MAX_TOTAL_BITS = 62
#: The voxel children of a last-level node are the bits of one uint64 (2**d <= 64).
MAX_DIMENSIONS = 6

_INITIAL_CAPACITY = 16
#: Larger count tables are summed without BLAS: past this size it starts threads, which on
#: a busy machine cost far more CPU time than they save.
_MATMUL_SIZE = 16384
#: Integers up to this are exact in float64, and so are sums that stay below it.
_EXACT_FLOAT_INT = 2**53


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
            self.slot_rows = as_rows(self.slots)
            self.cumfree_rows = as_rows(self.cumfree)

    def push_free(self, index: np.ndarray) -> None:
        if index.size == 0:
            return
        needed = self.n_free + index.size
        if needed > self.free_stack.size:
            self.free_stack = self._grown(self.free_stack, self.n_free, max(needed, 2 * self.free_stack.size))
        self.free_stack[self.n_free : needed] = index
        self.n_free = needed


class NodePool:
    """The nodes of a 2**d-ary tree of ``depth`` levels over ``2**(d * depth)`` voxels.

    Level 0 holds the root, which is always stored; level ``depth - 1`` holds the last-level
    nodes, whose children are voxels.  Callers validate ``d`` and ``depth``
    (:class:`~shrink_sampler.tree.voxel_grid.VoxelGrid` does).

    Attributes
    ----------
    d, depth : int
    branching : int
        ``2**d`` children per node.
    levels : list of _Level
        One pool per level.
    node_voxels : list of int
        Voxels below one node of each level (entry ``depth``: a single voxel).
    child_offsets : (2**d, d) int64
        Bit ``a`` of child index ``c`` is the child's offset along axis ``a`` (Morton order).
    full_mask : uint64
        The mask of a last-level node whose voxels are all removed.
    child_bits_index, child_bits : (2**d,) uint64
        Child indices, and the mask bit of each child.
    """

    def __init__(self, d: int, depth: int) -> None:
        self.d = d
        self.depth = depth
        self.branching = 1 << d
        self.node_voxels = [1 << (d * (depth - level)) for level in range(depth + 1)]
        self.child_offsets = ((np.arange(self.branching)[:, None] >> np.arange(d)) & 1).astype(np.int64)
        self.full_mask = np.uint64((1 << self.branching) - 1) if self.branching < 64 else np.uint64(2**64 - 1)
        self.child_bits_index = np.arange(self.branching, dtype=np.uint64)
        self.child_bits = np.uint64(1) << self.child_bits_index
        # _prefix_ones[j, c] = 1 for j < c or c = 2**d: counts @ _prefix_ones are the exclusive
        # prefix sums of a row of child counts followed by their total.
        self._prefix_ones = np.triu(np.ones((self.branching, self.branching + 1)), k=1)
        self._prefix_ones[:, -1] = 1.0
        count_dtype = np.int32 if d * depth <= 30 else np.int64
        # cumfree row of a node whose children are all free, per level.
        self._free_cumfree = [
            (self.node_voxels[level + 1] * np.arange(self.branching)).astype(count_dtype)
            for level in range(depth)
        ]
        self.levels = [
            _Level(self.branching, level == depth - 1, count_dtype, self.node_voxels[level])
            for level in range(depth)
        ]
        self.alloc(0, 1, removed=False)  # the root, always stored

    @property
    def removed_voxels(self) -> int:
        return int(self.levels[0].removed[0])

    @property
    def node_count(self) -> int:
        """Stored nodes, the root included."""
        return sum(pool.live_count for pool in self.levels)

    @property
    def nbytes(self) -> int:
        """Bytes held by the node arrays (allocated capacity, not just used rows)."""
        return sum(pool.nbytes for pool in self.levels)

    def alloc(self, level: int, count: int, removed: bool) -> np.ndarray:
        """Allocate ``count`` nodes at ``level``, all children FREE (or all REMOVED)."""
        pool = self.levels[level]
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
        pool = self.levels[level]
        if pool.is_leaf_level:
            pool.mask[rows] = self.full_mask if removed else np.uint64(0)
        else:
            pool.slots[rows] = REMOVED if removed else FREE
            pool.cumfree[rows] = 0 if removed else self._free_cumfree[level]
        pool.removed[rows] = self.node_voxels[level] if removed else 0

    def release_subtrees(self, level: int, index: np.ndarray) -> None:
        """Return nodes at ``level`` and everything below them to the free stacks."""
        while index.size and level < self.depth:
            pool = self.levels[level]
            if not pool.is_leaf_level:
                children = pool.slots.take(index, axis=0).ravel()
                children = children[children >= 0].astype(np.int64)
            else:
                children = np.empty(0, dtype=np.int64)
            pool.push_free(index)
            index, level = children, level + 1

    def recount(self, visited: list[np.ndarray]) -> None:
        """Recompute counts of visited nodes bottom-up and prune uniform children.

        ``visited[level]`` holds unique node indices whose subtree may have changed; every
        ancestor of a visited node must be visited too.
        """
        for level in range(self.depth - 1, -1, -1):
            nodes = visited[level]
            if nodes.size == 0:
                continue
            pool = self.levels[level]
            if pool.is_leaf_level:
                pool.removed[nodes] = popcount(pool.mask[nodes])
                continue
            rows = pool.slots.take(nodes, axis=0)
            child_full = self.node_voxels[level + 1]
            child_removed = self.levels[level + 1].removed_ext.take(rows)
            uniform = (child_removed == 0) | (child_removed == child_full)
            uniform &= rows >= 0
            if uniform.any():
                # A uniform child has only sentinel children (they were pruned first), so
                # releasing the single node is enough.
                self.levels[level + 1].push_free(rows[uniform].astype(np.int64))
                rows[uniform] = np.where(child_removed[uniform] == 0, FREE, REMOVED)
                pool.slots[nodes] = rows
            self.store_counts(level, nodes, child_removed)

    def store_counts(self, level: int, nodes: np.ndarray, child_removed: np.ndarray) -> np.ndarray:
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
        pool = self.levels[level]
        if child_removed.size <= _MATMUL_SIZE and self.node_voxels[level] <= _EXACT_FLOAT_INT:
            # Prefix sums of the removed counts as one product with a (2**d, 2**d + 1) matrix
            # of ones (exclusive sums, then the total): BLAS beats a scan along the short
            # child axis 2-4x for small tables, and float64 sums of integers are exact
            # while every partial sum stays below 2**53.
            sums = child_removed.astype(np.float64) @ self._prefix_ones
            removed = sums[:, -1]
            pool.removed[nodes] = removed
            cumfree = self._free_cumfree[level] - sums[:, :-1]
            pool.cumfree_rows[nodes] = as_rows(cumfree.astype(pool.cumfree.dtype))
            return removed
        free = self.node_voxels[level + 1] - child_removed
        if nodes.size < 512:
            cum = free.cumsum(axis=1, dtype=pool.cumfree.dtype)
        else:
            # Column by column: a scan along a short axis is slow in numpy for many rows.
            cum = np.empty(free.shape, dtype=pool.cumfree.dtype)
            cum[:, 0] = free[:, 0]
            for c in range(1, self.branching):
                np.add(cum[:, c - 1], free[:, c], out=cum[:, c])
        removed = self.node_voxels[level] - cum[:, -1]
        pool.removed[nodes] = removed
        cum -= free  # exclusive prefix sums
        pool.cumfree_rows[nodes] = as_rows(cum)
        return removed
