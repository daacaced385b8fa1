"""Verification of a tree's structure against a recount from scratch (tests and ``load``)."""

from __future__ import annotations

import numpy as np

from shrink_sampler.tree.bits import popcount
from shrink_sampler.tree.node_pool import FREE, REMOVED, NodePool

__all__ = ["check_invariants"]


def check_invariants(pool: NodePool) -> None:
    """Verify the tree structure; raise AssertionError describing the first violation.

    Checks that every stored node is reachable exactly once from the root, that the free
    stacks hold exactly the unreachable rows, that every count (removed voxels, cumulative
    free voxels per child) equals a recount from the children, and that no stored node
    except the root is entirely free or entirely removed.
    """
    reach = np.zeros(1, dtype=np.int64)
    for level, level_pool in enumerate(pool.levels):
        full = pool.node_voxels[level]
        stack = level_pool.free_stack[: level_pool.n_free]
        if (reach.size and (reach.min() < 0 or reach.max() >= level_pool.size)) or (
            stack.size and (stack.min() < 0 or stack.max() >= level_pool.size)
        ):
            raise AssertionError(f"level {level}: a node index is out of range")
        # Every row is either reachable exactly once or on the free stack exactly once.
        uses = np.bincount(np.concatenate([reach, stack]), minlength=level_pool.size)
        if level_pool.size and (uses != 1).any():
            row = int(np.nonzero(uses != 1)[0][0])
            raise AssertionError(
                f"level {level}: row {row} is referenced or freed {uses[row]} times, not once"
            )
        if level_pool.is_leaf_level:
            masks = level_pool.mask[reach]
            if (masks & ~pool.full_mask).any():
                raise AssertionError(f"level {level}: mask bits beyond the {pool.branching} children")
            recount = popcount(masks)
            children = np.empty(0, dtype=np.int64)
        else:
            rows = level_pool.slots[reach]
            if ((rows < 0) & (rows != FREE) & (rows != REMOVED)).any():
                raise AssertionError(f"level {level}: invalid sentinel")
            is_node = rows >= 0
            child_full = pool.node_voxels[level + 1]
            nxt = pool.levels[level + 1]
            if is_node.any() and rows[is_node].max() >= nxt.size:
                raise AssertionError(f"level {level}: child index out of range")
            child_removed = nxt.removed[np.where(is_node, rows, 0)]
            removed = np.where(is_node, child_removed, np.where(rows == REMOVED, child_full, 0))
            free = child_full - removed
            if not np.array_equal(np.cumsum(free, axis=1) - free, level_pool.cumfree[reach]):
                raise AssertionError(f"level {level}: cumulative free counts differ from a recount")
            recount = removed.sum(axis=1)
            children = rows[is_node].astype(np.int64)
        if not np.array_equal(recount, level_pool.removed[reach]):
            raise AssertionError(f"level {level}: removed counts differ from a recount")
        if level > 0:
            counts = level_pool.removed[reach]
            if ((counts == 0) | (counts == full)).any():
                raise AssertionError(
                    f"level {level}: a stored node is entirely free or entirely removed"
                )
        reach = children
