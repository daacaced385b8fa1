"""Voxels addressed by Morton code or key box: whether they are free, and carving or restoring sets of them.

The ``d`` bits of level ``l`` of a code are the voxel's child slot in its level-``l`` node
(see :mod:`shrink_sampler.tree.morton`), so both walk down one gather per level.
:func:`key_box_has_free` answers for a box of integer keys with a scalar walk, which costs
microseconds where a vectorised walk costs tens of them per level.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from shrink_sampler.tree.node_pool import FREE, REMOVED, NodePool

__all__ = ["free_of_codes", "apply_codes", "key_box_has_free", "carve_key_box", "KEY_BOX_NODE_BUDGET", "SMALL_KEY_BOX"]

#: Nodes :func:`key_box_has_free` may open below the deepest node holding the box before it
#: gives up (answers None): it serves as a shortcut, and a box whose carved boundary runs
#: through many nodes is cheaper to settle by the vectorised descent.
KEY_BOX_NODE_BUDGET = 48


def free_of_codes(pool: NodePool, codes: np.ndarray) -> np.ndarray:
    """Whether the voxels with Morton codes ``codes`` (n,) uint64 are free; (n,) bool."""
    n = codes.size
    result = np.ones(n, dtype=bool)
    active = np.arange(n)
    node = np.zeros(n, dtype=np.int64)
    digit_mask = np.uint64(pool.branching - 1)
    for level in range(pool.depth):
        if active.size == 0:
            break
        shift = np.uint64(pool.d * (pool.depth - 1 - level))
        digit = (codes >> shift) & digit_mask
        level_pool = pool.levels[level]
        if level_pool.is_leaf_level:
            result[active] = ((level_pool.mask[node] >> digit) & np.uint64(1)) == 0
            break
        slot = level_pool.slots.reshape(-1).take(node * pool.branching + digit.astype(np.int64))
        result[active[slot == REMOVED]] = False
        deeper = slot >= 0
        active, node, codes = active[deeper], slot[deeper].astype(np.int64), codes[deeper]
    return result


def apply_codes(pool: NodePool, codes: np.ndarray, carve: bool) -> None:
    """Set the voxels with Morton codes ``codes`` removed (carve) or free (restore)."""
    codes = np.unique(codes)  # sorted: equal prefixes are adjacent at every level
    target, other = (REMOVED, FREE) if carve else (FREE, REMOVED)
    visited = [np.empty(0, dtype=np.int64) for _ in range(pool.depth)]
    node = np.zeros(codes.size, dtype=np.int64)
    digit_mask = np.uint64(pool.branching - 1)
    B = pool.branching
    for level in range(pool.depth):
        if codes.size == 0:
            break
        shift = np.uint64(pool.d * (pool.depth - 1 - level))
        digit = ((codes >> shift) & digit_mask).astype(np.int64)
        level_pool = pool.levels[level]
        first = np.ones(node.size, dtype=bool)
        first[1:] = node[1:] != node[:-1]  # nodes of sorted codes come in runs
        starts = np.nonzero(first)[0]
        visited[level] = node[starts]
        if level_pool.is_leaf_level:
            bits = np.bitwise_or.reduceat(pool.child_bits[digit], starts)
            if carve:
                level_pool.mask[node[starts]] |= bits
            else:
                level_pool.mask[node[starts]] &= ~bits
            break
        flat = level_pool.slots.reshape(-1)
        where = node * B + digit
        slot = flat[where].astype(np.int64)
        keep = slot != target  # voxels already in the wanted state need no work
        codes, where, slot = codes[keep], where[keep], slot[keep]
        need = slot == other
        if need.any():
            need_at = where[need]
            new_first = np.ones(need_at.size, dtype=bool)
            new_first[1:] = need_at[1:] != need_at[:-1]
            new = pool.alloc(level + 1, int(new_first.sum()), removed=not carve)
            flat = level_pool.slots.reshape(-1)
            flat[need_at[new_first]] = new
            slot[need] = new[np.cumsum(new_first) - 1]
        node = slot
    pool.recount(visited)


def key_box_has_free(pool: NodePool, k_lo: Sequence[int], k_hi: Sequence[int],
                     budget: int = KEY_BOX_NODE_BUDGET) -> bool | None:
    """Whether the box of voxel keys ``k_lo .. k_hi`` (inclusive, (d,) ints) holds a free voxel.

    Walks down to the deepest node whose block holds the whole box (one child per level),
    then depth first through the children the box's boundary cuts.  A stored node other than
    the root is never uniform (the tree prunes those), so a stored child lying entirely
    inside the box, like a FREE one overlapping it, proves a free voxel: the walk only goes
    on where the box cuts a child, and answers False only when every voxel of the box was
    seen removed.

    Returns
    -------
    bool or None
        None when more than ``budget`` nodes below the deepest holding node would have to
        be opened (unknown).
    """
    d, depth = pool.d, pool.depth
    levels = pool.levels
    # Levels above the first bit where the box's corners differ hold the box in one child.
    split_bit = max((lo ^ hi).bit_length() for lo, hi in zip(k_lo, k_hi))
    node = 0
    for level in range(depth - split_bit):
        shift = depth - level - 1
        child = 0
        for a in range(d):
            child |= ((k_lo[a] >> shift) & 1) << a
        level_pool = levels[level]
        if level_pool.is_leaf_level:  # the box is one voxel
            return not (int(level_pool.mask[node]) >> child) & 1
        slot = int(level_pool.slots[node, child])
        if slot < 0:
            return slot == FREE
        node = slot
    origin = [(k >> split_bit) << split_bit for k in k_lo]
    stack = [(depth - split_bit, node, origin)]
    while stack:
        level, node, origin = stack.pop()
        children = _cut_children(depth - level - 1, origin, k_lo, k_hi)
        level_pool = levels[level]
        if level_pool.is_leaf_level:
            mask = int(level_pool.mask[node])
            for child, _, _ in children:
                if not (mask >> child) & 1:
                    return True
            continue
        row = level_pool.slots[node].tolist()
        for child, inside, child_origin in children:
            slot = row[child]
            if slot == REMOVED:
                continue
            if slot == FREE or inside:
                return True
            budget -= 1
            if budget < 0:
                return None
            stack.append((level + 1, slot, child_origin))
    return False


def _cut_children(half_bits: int, origin: list[int], k_lo: Sequence[int],
                  k_hi: Sequence[int]) -> list[tuple[int, bool, list[int]]]:
    """The children of a node (voxel ``origin``, children ``2**half_bits`` voxels wide) that the
    key box overlaps: (child index, wholly inside the box, child origin)."""
    half = 1 << half_bits
    children = [(0, True, [])]
    for a, (o, lo, hi) in enumerate(zip(origin, k_lo, k_hi)):
        mid = o + half
        grown = []
        if lo < mid and hi >= o:
            inside = lo <= o and hi >= mid - 1
            grown.extend((c, w and inside, at + [o]) for c, w, at in children)
        if hi >= mid and lo < mid + half:
            inside = lo <= mid and hi >= mid + half - 1
            bit = 1 << a
            grown.extend((c | bit, w and inside, at + [mid]) for c, w, at in children)
        children = grown
    return children


#: :func:`carve_key_box` serves boxes of at most this many voxels: a scalar walk costs
#: microseconds per node it touches, a vectorised descent tens of them per level.
SMALL_KEY_BOX = 64


def carve_key_box(pool: NodePool, k_lo: Sequence[int], k_hi: Sequence[int]) -> None:
    """Remove every voxel of the box of keys ``k_lo .. k_hi`` (inclusive, (d,) ints), a small box.

    A scalar walk: down to the deepest node whose block holds the box (creating nodes
    where the path is FREE), then depth first through the children the box cuts; children
    wholly inside become REMOVED sentinels.  Counts are then set bottom-up on the nodes
    below and shifted by the number of newly removed voxels on the path above, and a node
    that became entirely removed is turned into a sentinel, so the tree keeps its
    invariants (checked by the tests against the dense model).
    """
    d, depth = pool.d, pool.depth
    levels = pool.levels
    split_bit = max((lo ^ hi).bit_length() for lo, hi in zip(k_lo, k_hi))
    top = min(depth - split_bit, depth - 1)  # the level of the node holding the box
    path = []  # (level, node, child) above it
    node = 0
    for level in range(top):
        shift = depth - level - 1
        child = 0
        for a in range(d):
            child |= ((k_lo[a] >> shift) & 1) << a
        slot = int(levels[level].slots[node, child])
        if slot == REMOVED:
            return  # the whole box lies in removed space
        if slot == FREE:
            slot = int(pool.alloc(level + 1, 1, removed=False)[0])
            levels[level].slots[node, child] = slot
        path.append((level, node, child))
        node = slot
    shift = depth - top
    delta, removed = _carve_below(pool, top, node, [(k >> shift) << shift for k in k_lo], k_lo, k_hi)
    for level, parent, child in reversed(path):
        if removed == pool.node_voxels[level + 1]:
            pool.release_subtrees(level + 1, np.array([levels[level].slots[parent, child]], dtype=np.int64))
            levels[level].slots[parent, child] = REMOVED
        level_pool = levels[level]
        level_pool.cumfree[parent, child + 1:] -= delta
        removed = int(level_pool.removed[parent]) + delta
        level_pool.removed[parent] = removed


def _carve_below(pool: NodePool, level: int, node: int, origin: list[int], k_lo: Sequence[int],
                 k_hi: Sequence[int]) -> tuple[int, int]:
    """Carve the key box inside node ``node`` of ``level`` (voxel origin ``origin``).

    Returns (newly removed voxels, the node's removed count after), with the node's counts
    set; the caller turns a node that became entirely removed into a sentinel.
    """
    children = _cut_children(pool.depth - level - 1, origin, k_lo, k_hi)
    level_pool = pool.levels[level]
    if level_pool.is_leaf_level:  # children are voxels: every one the box overlaps is inside it
        old = int(level_pool.mask[node])
        new = old
        for child, _, _ in children:
            new |= 1 << child
        level_pool.mask[node] = new
        removed = new.bit_count()
        level_pool.removed[node] = removed
        return removed - old.bit_count(), removed
    child_full = pool.node_voxels[level + 1]
    row = level_pool.slots[node].tolist()
    delta = 0
    for child, inside, child_origin in children:
        slot = row[child]
        if slot == REMOVED:
            continue
        if inside:
            before = 0 if slot == FREE else int(pool.levels[level + 1].removed[slot])
            if slot >= 0:
                pool.release_subtrees(level + 1, np.array([slot], dtype=np.int64))
            row[child] = REMOVED
            delta += child_full - before
            continue
        if slot == FREE:
            slot = row[child] = int(pool.alloc(level + 1, 1, removed=False)[0])
        child_delta, child_removed = _carve_below(pool, level + 1, slot, child_origin, k_lo, k_hi)
        delta += child_delta
        if child_removed == child_full:
            pool.release_subtrees(level + 1, np.array([slot], dtype=np.int64))
            row[child] = REMOVED
    level_pool.slots[node] = row
    below = pool.levels[level + 1].removed
    free = [child_full if s == FREE else 0 if s == REMOVED else child_full - int(below[s]) for s in row]
    cumulative, total = [], 0
    for f in free:
        cumulative.append(total)
        total += f
    level_pool.cumfree[node] = cumulative
    removed = pool.node_voxels[level] - total
    level_pool.removed[node] = removed
    return delta, removed
