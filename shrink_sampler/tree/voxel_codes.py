"""Voxels addressed by Morton code: whether they are free, and carving or restoring sets of them.

The ``d`` bits of level ``l`` of a code are the voxel's child slot in its level-``l`` node
(see :mod:`shrink_sampler.tree.morton`), so both walk down one gather per level.
"""

from __future__ import annotations

import numpy as np

from shrink_sampler.tree.node_pool import FREE, REMOVED, NodePool

__all__ = ["free_of_codes", "apply_codes"]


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
