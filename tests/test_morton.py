"""Vectorised Morton encoder/decoder against naive bit-by-bit references written here."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shrink_sampler.tree import morton


def encode_naive(keys: np.ndarray, bits: int) -> np.ndarray:
    """Bit i of axis a goes to bit i * d + a of the code, one bit at a time."""
    keys = np.asarray(keys)
    n, d = keys.shape
    out = np.zeros(n, dtype=np.uint64)
    for row in range(n):
        code = 0
        for i in range(bits):
            for a in range(d):
                code |= ((int(keys[row, a]) >> i) & 1) << (i * d + a)
        out[row] = code
    return out


def decode_naive(codes: np.ndarray, d: int, bits: int) -> np.ndarray:
    """Bit i * d + a of the code goes back to bit i of axis a, one bit at a time."""
    codes = np.asarray(codes)
    out = np.zeros((codes.size, d), dtype=np.int64)
    for row in range(codes.size):
        code = int(codes[row])
        for i in range(bits):
            for a in range(d):
                out[row, a] |= ((code >> (i * d + a)) & 1) << i
    return out


@pytest.mark.parametrize("d,bits", [(1, 1), (1, 20), (1, 64), (2, 8), (2, 31), (3, 8), (3, 21),
                                    (4, 7), (4, 16), (5, 12), (6, 10), (7, 9), (8, 8)])
def test_encode_decode_match_naive(d, bits):
    rng = np.random.default_rng(d * 100 + bits)
    top = (1 << bits) - 1
    keys = rng.integers(0, top, size=(300, d), dtype=np.uint64, endpoint=True).astype(np.uint64)
    keys[0] = 0
    keys[1] = top  # extremes
    codes = morton._encode_unchecked(keys, bits)
    assert np.array_equal(codes, encode_naive(keys, bits))
    back = morton._decode_unchecked(codes, d, bits)
    assert np.array_equal(back, keys)
    if bits < 64:  # int64 round trip through the public API
        k64 = keys.astype(np.int64)
        assert np.array_equal(morton.encode(k64, bits), codes)
        assert np.array_equal(morton.decode(codes, d, bits), k64)
        assert np.array_equal(decode_naive(codes, d, bits), k64)


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6).flatmap(
    lambda d: st.tuples(st.just(d), st.integers(0, 62 // d)).flatmap(
        lambda db: st.tuples(
            st.just(db[0]), st.just(db[1]),
            st.lists(st.lists(st.integers(0, (1 << db[1]) - 1), min_size=db[0], max_size=db[0]),
                     min_size=1, max_size=20)))))
def test_round_trip_property(args):
    d, bits, rows = args
    keys = np.array(rows, dtype=np.int64).reshape(-1, d)
    codes = morton.encode(keys, bits)
    assert np.array_equal(codes, encode_naive(keys, bits))
    assert np.array_equal(morton.decode(codes, d, bits), keys)


def test_z_order_groups_children_and_levels():
    # Bit a of the lowest d-bit group is axis a: child c of the root's last level.
    keys = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1], [2, 0, 0]])
    assert morton.encode(keys, 2).tolist() == [0, 1, 2, 4, 7, 8]


def test_sorted_codes_are_z_order_in_2d():
    keys = np.array([[x, y] for y in range(4) for x in range(4)])
    codes = morton.encode(keys, 2)
    order = keys[np.argsort(codes)]
    assert order[:4].tolist() == [[0, 0], [1, 0], [0, 1], [1, 1]]


def test_errors():
    with pytest.raises(ValueError, match="outside"):
        morton.encode(np.array([[0, 4]]), 2)
    with pytest.raises(ValueError, match="outside"):
        morton.encode(np.array([[-1, 0]]), 2)
    with pytest.raises(ValueError, match="does not fit"):
        morton.encode(np.zeros((1, 3), dtype=np.int64), 22)
    with pytest.raises(ValueError, match="shape"):
        morton.encode(np.zeros(3, dtype=np.int64), 2)
    with pytest.raises(ValueError, match="integers"):
        morton.encode(np.zeros((1, 2)), 2)
    with pytest.raises(ValueError, match="fit"):
        morton.decode(np.array([16], dtype=np.uint64), 2, 2)
    assert morton.encode(np.zeros((0, 3), dtype=np.int64), 4).shape == (0,)
    assert morton.decode(np.zeros(0, dtype=np.uint64), 3, 4).shape == (0, 3)
