"""Z-order (Morton) keys for integer voxel coordinates in d dimensions.

A Morton code interleaves the bits of the d coordinates: bit ``i`` of axis ``a`` lands at
bit ``i * d + a`` of the code.  Sorting voxels by their code therefore groups them by the
tree node that holds them at every level, and the ``d`` bits of level ``l`` (counted from the
root of a tree of depth ``D``) are ``(code >> (d * (D - 1 - l))) & (2**d - 1)``, i.e. the child
slot of the voxel in its level-``l`` node.  Bit ``a`` of a child slot is the offset of the
child along axis ``a``.

The encoder and decoder work on whole arrays with small lookup tables (the tests check them
against bit-by-bit references of their own).
"""

from __future__ import annotations

from functools import cache

import numpy as np

__all__ = ["encode", "decode", "MAX_CODE_BITS"]

#: Codes are uint64, so ``d * bits`` must not exceed this.
MAX_CODE_BITS = 64

# Bits of one axis spread per table lookup when encoding (table of 2**8 entries).
_ENCODE_CHUNK_BITS = 8


def _validate(d: int, bits: int) -> None:
    if not (isinstance(d, (int, np.integer)) and d >= 1):
        raise ValueError(f"d must be a positive integer, got {d!r}")
    if not (isinstance(bits, (int, np.integer)) and bits >= 0):
        raise ValueError(f"bits must be a non-negative integer, got {bits!r}")
    if d * bits > MAX_CODE_BITS:
        raise ValueError(
            f"d * bits = {d * bits} does not fit in a {MAX_CODE_BITS}-bit Morton code"
        )


@cache
def _spread_table(d: int) -> np.ndarray:
    """SPREAD[v] = v with its bit j moved to bit j * d, for v < 2**_ENCODE_CHUNK_BITS."""
    values = np.arange(1 << _ENCODE_CHUNK_BITS, dtype=np.uint64)
    spread = np.zeros_like(values)
    for j in range(_ENCODE_CHUNK_BITS):
        if j * d < 64:
            spread |= ((values >> np.uint64(j)) & np.uint64(1)) << np.uint64(j * d)
    return spread


@cache
def _decode_chunk(d: int) -> tuple[int, np.ndarray]:
    """Bits per axis k and table T[c, a] = axis-a bits of the (d*k)-bit code chunk c."""
    k = max(1, 12 // d)  # table of at most 4096 rows (2**(d*k))
    codes = np.arange(1 << (d * k), dtype=np.uint64)
    table = np.zeros((codes.size, d), dtype=np.uint64)
    for a in range(d):
        for j in range(k):
            table[:, a] |= ((codes >> np.uint64(j * d + a)) & np.uint64(1)) << np.uint64(j)
    return k, table


def encode(keys: np.ndarray, bits: int) -> np.ndarray:
    """Morton codes of integer voxel coordinates.

    Parameters
    ----------
    keys : (n, d) array of int
        Voxel coordinates, each in ``[0, 2**bits)``.
    bits : int
        Bits per axis; ``d * bits <= 64``.

    Returns
    -------
    codes : (n,) uint64

    Raises
    ------
    ValueError
        If ``keys`` is not 2-D, or a coordinate is negative or ``>= 2**bits``.
    """
    keys = np.asarray(keys)
    if keys.ndim != 2:
        raise ValueError(f"keys must have shape (n, d), got {keys.shape}")
    d = keys.shape[1]
    _validate(d, bits)
    if keys.size and not np.issubdtype(keys.dtype, np.integer):
        raise ValueError(f"keys must be integers, got dtype {keys.dtype}")
    if keys.size:
        if keys.min() < 0 or (bits < 64 and int(keys.max()) >= (1 << bits)):
            bad = np.nonzero(((keys < 0) | (keys >= (1 << bits))).any(axis=1))[0][0]
            raise ValueError(
                f"row {bad} of keys, {keys[bad].tolist()}, is outside [0, 2**{bits})"
            )
    return _encode_unchecked(keys.astype(np.uint64, copy=False), bits)


def _encode_unchecked(keys: np.ndarray, bits: int) -> np.ndarray:
    """encode() without validation; ``keys`` is (n, d) uint64 already in range."""
    n, d = keys.shape
    spread = _spread_table(d)
    codes = np.zeros(n, dtype=np.uint64)
    chunk_mask = np.uint64((1 << _ENCODE_CHUNK_BITS) - 1)
    for start in range(0, bits, _ENCODE_CHUNK_BITS):
        for a in range(d):
            part = (keys[:, a] >> np.uint64(start)) & chunk_mask
            codes |= spread[part] << np.uint64(start * d + a)
    return codes


def decode(codes: np.ndarray, d: int, bits: int) -> np.ndarray:
    """Integer voxel coordinates of Morton codes (inverse of :func:`encode`).

    Parameters
    ----------
    codes : (n,) array of uint64
    d : int
        Number of axes.
    bits : int
        Bits per axis; ``d * bits <= 64``.

    Returns
    -------
    keys : (n, d) int64
    """
    _validate(d, bits)
    codes = np.asarray(codes)
    if codes.ndim != 1:
        raise ValueError(f"codes must have shape (n,), got {codes.shape}")
    if codes.size and not np.issubdtype(codes.dtype, np.integer):
        raise ValueError(f"codes must be integers, got dtype {codes.dtype}")
    codes = codes.astype(np.uint64, copy=False)
    if d * bits < 64 and codes.size and int(codes.max()) >= (1 << (d * bits)):
        raise ValueError(f"a code does not fit in {d * bits} bits")
    return _decode_unchecked(codes, d, bits).astype(np.int64)


def _decode_unchecked(codes: np.ndarray, d: int, bits: int) -> np.ndarray:
    """decode() without validation, returning (n, d) uint64."""
    k, table = _decode_chunk(d)
    keys = np.zeros((codes.size, d), dtype=np.uint64)
    chunk_mask = np.uint64((1 << (d * k)) - 1)
    for j, start in enumerate(range(0, bits, k)):
        part = (codes >> np.uint64(start * d)) & chunk_mask
        # np.take along axis 0 is much faster than fancy indexing of rows.
        keys |= np.take(table, part, axis=0) << np.uint64(j * k)
    if bits % k:
        # The last chunk may have read bits beyond `bits` only if codes had them; mask off.
        keys &= np.uint64((1 << bits) - 1) if bits < 64 else np.uint64(0xFFFFFFFFFFFFFFFF)
    return keys
