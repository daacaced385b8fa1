"""Drawing points exactly uniformly from the free voxels of a tree, or of a box around a point.

A sample draws one integer rank in ``[0, free voxels)`` and descends from the root, choosing
the child whose exclusive prefix sum of free voxels (``cumfree``) brackets the rank; the rank
left over in an entirely free block is the voxel's Morton suffix, and in a last-level node it
selects the r-th zero bit of the mask.  The point is then uniform inside the voxel reached.
"""

from __future__ import annotations

import numpy as np

from shrink_sampler.tree import morton
from shrink_sampler.tree.bits import count_true_per_row, popcount, select_table
from shrink_sampler.tree.node_pool import FREE, NodePool
from shrink_sampler.tree.voxel_grid import VoxelGrid

__all__ = ["NoFreeSpaceError", "sample", "sample_near"]

#: Up to this d the r-th zero bit of a mask is read from a table of 2**(2**d + d) entries.
_SELECT_TABLE_MAX_D = 3


class NoFreeSpaceError(RuntimeError):
    """Raised when sampling from a tree (or a neighbourhood) that has no free volume."""


def _descend(pool: NodePool, level0: np.ndarray, node0: np.ndarray, code0: np.ndarray, rank: np.ndarray) -> np.ndarray:
    """Full-depth Morton codes of the ``rank``-th free voxel below given start nodes.

    Parameters
    ----------
    level0, node0, code0 : (n,) int / int / uint64
        Start level, node index at that level and its Morton prefix.
    rank : (n,) int64
        In ``[0, free voxels below the start node)``.
    """
    d, depth, B = pool.d, pool.depth, pool.branching
    select = select_table(d) if d <= _SELECT_TABLE_MAX_D else None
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
        level_pool = pool.levels[level]
        if level_pool.is_leaf_level:
            free_bits = ~level_pool.mask[node] & pool.full_mask
            if select is not None:
                # Table of "position of the r-th set bit" for every bit pattern.
                child = select[(free_bits << np.uint64(d)) + r.astype(np.uint64)]
            else:
                # Select the r-th free (zero) bit of the voxel mask by halving d times.
                child = np.zeros(active.size, dtype=np.uint64)
                for bit in range(d - 1, -1, -1):
                    half = np.uint64(1 << bit)
                    lower = (free_bits >> child) & np.uint64((1 << (1 << bit)) - 1)
                    count = popcount(lower)
                    right = count <= r
                    r = r - np.where(right, count, 0)
                    child += np.where(right, half, np.uint64(0))
            out[active] = (code << branch) | child
            break
        # Exclusive prefix sums are non-decreasing, so "<= r" holds on a prefix of the
        # row; its length minus one is the child holding the r-th free voxel.
        rows = level_pool.cumfree.take(node, axis=0)
        child = count_true_per_row(rows <= r[:, None]) - 1
        r = r - rows.reshape(-1).take(np.arange(0, child.size * B, B) + child)
        base = node * B
        code = (code << branch) | child.astype(np.uint64)
        slot = level_pool.slots.reshape(-1).take(base + child)
        done = slot == FREE
        if done.any():
            # The rank inside an entirely free block is the voxel's Morton suffix.
            shift = np.uint64(d * (depth - level - 1))
            out[active[done]] = (code[done] << shift) | r[done].astype(np.uint64)
            deeper = ~done
            active, code, r, slot = active[deeper], code[deeper], r[deeper], slot[deeper]
        node = slot.astype(np.int64)
    return out


def _points_in_voxels(grid: VoxelGrid, codes: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Uniform points inside the voxels with Morton codes ``codes``; (n, d)."""
    keys = morton._decode_unchecked(codes, grid.d, grid.depth).astype(np.int64)
    points = grid.low + (keys + rng.random(keys.shape)) * grid.voxel_size
    np.clip(points, grid.low, grid.high, out=points)
    # Rounding may put a point on the far face of its voxel; use the centre there so that
    # is_free() of a handed-out sample always looks at the voxel it was drawn from.
    off = (grid.keys_unchecked(points) != keys).any(axis=1)
    if off.any():
        points[off] = grid.low + (keys[off] + 0.5) * grid.voxel_size
    return points


def sample(grid: VoxelGrid, pool: NodePool, n: int, rng: np.random.Generator) -> np.ndarray:
    """The body of :meth:`SampleSpaceTree.sample`, documented there (``grid``, ``pool``: the tree's
    voxels and nodes)."""
    n = int(n)
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    free = pool.node_voxels[0] - pool.removed_voxels
    if free == 0:
        raise NoFreeSpaceError("the sample space tree has no free voxel left to sample")
    rank = rng.integers(0, free, size=n, dtype=np.int64)
    zeros = np.zeros(n, dtype=np.int64)
    codes = _descend(pool, zeros, zeros, np.zeros(n, dtype=np.uint64), rank)
    return _points_in_voxels(grid, codes, rng)


def _neighbourhood_pieces(grid: VoxelGrid, pool: NodePool, q_lo: np.ndarray, q_hi: np.ndarray) -> tuple[tuple, tuple]:
    """Split the free part of the (non-wrapping) box [q_lo, q_hi] into sampleable pieces.

    Returns ``(box_lo, box_hi, box_key_lo, box_key_hi)`` for free blocks clipped to the
    box and ``(level, node, code, free_voxels)`` for stored nodes entirely inside it.
    """
    box_lo, box_hi, key_lo, key_hi = [], [], [], []
    sub_level, sub_node, sub_code, sub_free = [], [], [], []
    nodes = np.zeros(1, dtype=np.int64)
    codes = np.zeros(1, dtype=np.uint64)
    origins = np.zeros((1, grid.d), dtype=np.int64)
    branch = np.uint64(grid.d)
    for level in range(grid.depth):
        if nodes.size == 0:
            break
        level_pool = pool.levels[level]
        side = 1 << (grid.depth - level - 1)
        corner = (origins[:, None, :] + pool.child_offsets[None] * side).reshape(-1, grid.d)
        child_code = ((codes[:, None] << branch) | np.arange(pool.branching, dtype=np.uint64)).reshape(-1)
        if level_pool.is_leaf_level:
            flat = ((level_pool.mask[nodes][:, None] >> pool.child_bits_index[None, :]) & np.uint64(1)).astype(bool).reshape(-1)
        else:
            flat = level_pool.slots.take(nodes, axis=0).reshape(-1)
        lo = grid.low + corner * grid.voxel_size
        hi = grid.low + (corner + side) * grid.voxel_size
        c_lo, c_hi = np.maximum(lo, q_lo), np.minimum(hi, q_hi)
        overlap = (c_hi > c_lo).all(axis=1)
        if level_pool.is_leaf_level:
            free_block = overlap & ~flat
        else:
            free_block = overlap & (flat == FREE)
        box_lo.append(c_lo[free_block])
        box_hi.append(c_hi[free_block])
        key_lo.append(corner[free_block])
        key_hi.append(corner[free_block] + side)
        if level_pool.is_leaf_level:
            break
        stored = overlap & (flat >= 0)
        whole = stored & ((lo >= q_lo) & (hi <= q_hi)).all(axis=1)
        if whole.any():
            child = flat[whole].astype(np.int64)
            sub_level.append(np.full(child.size, level + 1, dtype=np.int64))
            sub_node.append(child)
            sub_code.append(child_code[whole])
            sub_free.append(pool.node_voxels[level + 1] - pool.levels[level + 1].removed[child])
        split = stored & ~whole
        nodes, codes, origins = flat[split].astype(np.int64), child_code[split], corner[split]

    def cat(parts, shape_tail=(), dtype=float):
        return np.concatenate(parts) if parts else np.empty((0,) + shape_tail, dtype=dtype)

    return (
        (cat(box_lo, (grid.d,)), cat(box_hi, (grid.d,)), cat(key_lo, (grid.d,), np.int64), cat(key_hi, (grid.d,), np.int64)),
        (cat(sub_level, dtype=np.int64), cat(sub_node, dtype=np.int64), cat(sub_code, dtype=np.uint64), cat(sub_free, dtype=np.int64)),
    )


def sample_near(
    grid: VoxelGrid,
    pool: NodePool,
    center: np.ndarray,
    distance: float | np.ndarray,
    n: int,
    rng: np.random.Generator,
) -> np.ndarray:
    """The body of :meth:`SampleSpaceTree.sample_near`, documented there (``grid``, ``pool``: the tree's
    voxels and nodes)."""
    center = np.asarray(center, dtype=float).reshape(-1)
    if center.shape != (grid.d,) or not np.isfinite(center).all():
        raise ValueError(f"center must be {grid.d} finite numbers, got {center.tolist()}")
    distance = np.broadcast_to(np.asarray(distance, dtype=float), (grid.d,))
    if np.isnan(distance).any() or (distance <= 0).any():
        raise ValueError(f"distance must be > 0 on every axis, got {distance.tolist()}")
    n = int(n)
    if n < 0:
        raise ValueError(f"n must be >= 0, got {n}")
    with np.errstate(invalid="ignore"):
        q_lo = np.where(np.isinf(distance), -np.inf, center - distance)
        q_hi = np.where(np.isinf(distance), np.inf, center + distance)
    q_lo = np.where(grid.periodic & np.isinf(distance), grid.low, q_lo)
    q_hi = np.where(grid.periodic & np.isinf(distance), grid.high, q_hi)
    blocks, subtrees = [], []
    for b_lo, b_hi in grid.wrapped_boxes(q_lo, q_hi, clip=True):
        block, sub = _neighbourhood_pieces(grid, pool, b_lo, b_hi)
        blocks.append(block)
        subtrees.append(sub)
    if not blocks:
        raise NoFreeSpaceError(f"the neighbourhood of {center.tolist()} lies outside the tree")
    b_lo, b_hi, k_lo, k_hi = (np.concatenate(parts) for parts in zip(*blocks))
    s_level, s_node, s_code, s_free = (np.concatenate(parts) for parts in zip(*subtrees))
    weights = np.concatenate([np.prod(b_hi - b_lo, axis=1), s_free * grid.voxel_volume])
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
    points = np.empty((n, grid.d))
    in_block = piece < b_lo.shape[0]
    if in_block.any():
        i = piece[in_block]
        p = b_lo[i] + rng.random((i.size, grid.d)) * (b_hi[i] - b_lo[i])
        np.clip(p, grid.low, grid.high, out=p)
        keys = grid.keys_unchecked(p)
        off = ((keys < k_lo[i]) | (keys >= k_hi[i])).any(axis=1)
        if off.any():  # rounding onto a neighbouring voxel: fall back to the piece centre
            p[off] = 0.5 * (b_lo[i][off] + b_hi[i][off])
        points[in_block] = p
    in_sub = ~in_block
    if in_sub.any():
        j = piece[in_sub] - b_lo.shape[0]
        rank = (rng.random(j.size) * s_free[j]).astype(np.int64)
        rank = np.minimum(rank, s_free[j] - 1)
        codes = _descend(pool, s_level[j], s_node[j], s_code[j], rank)
        points[in_sub] = _points_in_voxels(grid, codes, rng)
    return points
