"""Bit and row tricks the tree's numpy code is built on: popcount, select, row counts, row views.

numpy has no fast reduction along a short axis and no "position of the r-th set bit", so
these helpers read small rows and bit patterns as single integers or table lookups.
"""

from __future__ import annotations

from functools import cache

import numpy as np

__all__ = ["popcount", "select_table", "count_true_per_row", "as_rows"]

_BYTE_POPCOUNT = np.array([bin(v).count("1") for v in range(256)], dtype=np.int64)


def popcount(words: np.ndarray) -> np.ndarray:
    """Set bits of each uint64; (n,) -> (n,) int64."""
    if hasattr(np, "bitwise_count"):  # numpy >= 2.0
        return np.bitwise_count(words).astype(np.int64)
    as_bytes = words.astype(np.uint64).view(np.uint8).reshape(-1, 8)
    return _BYTE_POPCOUNT[as_bytes].sum(axis=1, dtype=np.int64)


@cache
def select_table(d: int) -> np.ndarray:
    """T[(pattern << d) + r] = position of the r-th set bit of a 2**d-bit pattern."""
    B = 1 << d
    table = np.zeros((1 << B) << d, dtype=np.uint64)
    for pattern in range(1 << B):
        ones = [c for c in range(B) if pattern >> c & 1]
        for rank, c in enumerate(ones):
            table[(pattern << d) + rank] = c
    return table


def count_true_per_row(flags: np.ndarray) -> np.ndarray:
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


def as_rows(table: np.ndarray) -> np.ndarray:
    """A C-contiguous (m, k) array as (m,) items of k values each (a view)."""
    return table.view(_row_dtype(table.shape[1] * table.itemsize)).reshape(-1)


@cache
def _row_dtype(nbytes: int) -> np.dtype:
    # Cached: building a dtype from a tuple goes through Python code and costs microseconds.
    return np.dtype((np.void, nbytes))
