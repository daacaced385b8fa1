"""The box a sample-space tree covers, cut into voxels: float points to integer voxel keys.

Voxels are half-open, ``[low + k * size, low + (k + 1) * size)`` on each axis, except that a
coordinate exactly equal to ``high`` belongs to the last voxel.  On periodic axes (angles)
coordinates outside ``[low, high]`` are wrapped by the period ``high - low`` first.  Integer
voxel keys ``(n, d)`` are kept apart from float coordinates, as in OctoMap.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shrink_sampler.tree import morton
from shrink_sampler.tree.node_pool import MAX_DIMENSIONS, MAX_TOTAL_BITS

__all__ = ["VoxelGrid", "flat_floats"]


class VoxelGrid:
    """``2**depth`` voxels per axis over the box ``[low, high]`` in ``d`` dimensions.

    Parameters
    ----------
    low, high : (d,) array of float
        Corners of the box; ``low < high`` on every axis, all finite; ``1 <= d <= 6``.
    depth : int
        ``depth >= 1`` and ``d * depth <= 62``.
    periodic : (d,) array of bool, optional
        Axes that wrap around.  Default: none.

    Attributes
    ----------
    d, depth : int
    low, high : (d,) float ndarray (read-only)
    periodic : (d,) bool ndarray (read-only)
    voxel_size : (d,) float ndarray (read-only)
    cells : int
        Voxels per axis, ``2**depth``.
    period : (d,) float ndarray
        ``high - low``.
    voxel_volume : float
    low_list, high_list, size_list : list of float
        ``low``, ``high`` and ``voxel_size`` as plain floats, for per-carve scalar code
        where numpy scalars cost more.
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
        for arr in (self.low, self.high, self.periodic):
            arr.setflags(write=False)
        self.cells = 1 << depth
        self.voxel_size = (high_arr - low_arr) / self.cells
        self.voxel_size.setflags(write=False)
        self.period = high_arr - low_arr
        self.voxel_volume = float(np.prod(self.voxel_size))
        self.low_list = low_arr.tolist()
        self.high_list = high_arr.tolist()
        self.size_list = self.voxel_size.tolist()
        self.any_periodic = bool(periodic_arr.any())
        self.periodic_list = periodic_arr.tolist()
        # Below these widths a box holds no whole voxel: a voxel's float width differs from
        # voxel_size by the rounding of its two corners, a few ulps of the largest coordinate.
        self.narrow_list = [size - 8 * math.ulp(max(abs(low), abs(high), abs(high - low)))
                            for low, high, size in zip(self.low_list, self.high_list, self.size_list)]
        self.period_list = self.period.tolist()

    def contained_key_range(self, lo: Sequence[float], hi: Sequence[float]) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
        """Inclusive integer key ranges of the voxels lying entirely inside the closed box ``[lo, hi]``.

        ``lo`` and ``hi`` are (d,) plain floats, not NaN, of a box that does not wrap (it may
        reach outside the tree or be infinite).  Voxel ``k`` of an axis is inside when
        ``low + k * size >= lo`` and ``low + (k + 1) * size <= hi`` with exactly the float
        operations of :meth:`voxel_bounds` (and of a region descent's cell boxes), so the
        voxels a descent finds inside a :class:`~shrink_sampler.tree.regions.BoxRegion` lie
        in this range.  Both corners are monotone in ``k``, so the answer is one interval
        per axis, found from an estimate and corrected by exact comparisons.

        Returns
        -------
        (k_lo, k_hi) : two tuples of d ints, ``0 <= k_lo[a] <= k_hi[a] < 2**depth``
            or None when no voxel lies inside.
        """
        top = self.cells - 1
        k_lo, k_hi = [], []
        for low, high, size, a_lo, a_hi in zip(self.low_list, self.high_list, self.size_list, lo, hi):
            if a_lo > high or a_hi < low or a_lo > a_hi:
                return None
            if a_lo <= low:
                first = 0
            else:
                # Clamped first so that the corrections below take a step or two, not billions.
                first = min(max(math.ceil((a_lo - low) / size), 0), self.cells)
                while first > 0 and low + (first - 1) * size >= a_lo:
                    first -= 1
                while first <= top and low + first * size < a_lo:
                    first += 1
            if a_hi == math.inf:
                last = top
            else:
                last = min(max(math.floor((a_hi - low) / size) - 1, -1), top)
                while last < top and low + (last + 2) * size <= a_hi:
                    last += 1
                while last >= 0 and low + (last + 1) * size > a_hi:
                    last -= 1
            if first > last:
                return None
            k_lo.append(first)
            k_hi.append(last)
        return tuple(k_lo), tuple(k_hi)

    def keys_of(self, points: np.ndarray, name: str = "points") -> np.ndarray:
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
                points = np.where(wrap, self.low + np.mod(points - self.low, self.period), points)
        outside = ((points < self.low) | (points > self.high)).any(axis=1)
        if outside.any():
            row = int(np.nonzero(outside)[0][0])
            raise ValueError(
                f"row {row} of {name}, {points[row].tolist()}, lies outside the box "
                f"[{self.low.tolist()}, {self.high.tolist()}]"
            )
        return self.keys_unchecked(points)

    def keys_unchecked(self, points: np.ndarray) -> np.ndarray:
        """keys_of() without validation, for points already inside the box."""
        keys = np.floor((points - self.low) / self.voxel_size).astype(np.int64)
        np.clip(keys, 0, self.cells - 1, out=keys)
        return keys

    def codes_of_keys(self, keys: np.ndarray, name: str = "keys") -> np.ndarray:
        """Morton codes (n,) uint64 of validated integer voxel keys (n, d)."""
        keys = np.asarray(keys)
        if keys.ndim != 2 or keys.shape[1] != self.d:
            raise ValueError(f"{name} must have shape (n, {self.d}), got {keys.shape}")
        if keys.size and not np.issubdtype(keys.dtype, np.integer):
            raise ValueError(f"{name} must be integer voxel coordinates, got dtype {keys.dtype}")
        bad = ((keys < 0) | (keys >= self.cells)).any(axis=1)
        if bad.any():
            row = int(np.nonzero(bad)[0][0])
            raise ValueError(
                f"row {row} of {name}, {keys[row].tolist()}, is outside [0, {self.cells})"
            )
        return morton._encode_unchecked(keys.astype(np.uint64), self.depth)

    def voxel_bounds(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float corners ``lo, hi`` (each (n, d)) of the voxels with integer coordinates ``keys``."""
        keys = np.asarray(keys, dtype=np.int64)
        return self.low + keys * self.voxel_size, self.low + (keys + 1) * self.voxel_size

    def check_box(self, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``lo, hi`` as validated (d,) float arrays (not NaN; infinite allowed)."""
        lo = np.asarray(lo, dtype=float).reshape(-1)
        hi = np.asarray(hi, dtype=float).reshape(-1)
        if lo.shape != (self.d,) or hi.shape != (self.d,):
            raise ValueError(f"lo and hi must have shape ({self.d},), got {lo.shape} and {hi.shape}")
        if np.isnan(lo).any() or np.isnan(hi).any():
            raise ValueError(f"box bounds must not be NaN: lo={lo.tolist()} hi={hi.tolist()}")
        return lo, hi

    def box_lists(self, lo: Sequence[float] | np.ndarray, hi: Sequence[float] | np.ndarray) -> tuple[list[float], list[float]]:
        """``lo, hi`` as validated lists of d plain floats (not NaN; infinite allowed).

        Accepts what :meth:`check_box` accepts and raises the same errors; flat sequences
        take a path without numpy calls, which cost more than the work on d numbers.
        """
        lo_list, hi_list = flat_floats(lo), flat_floats(hi)
        return self.checked_box_lists(lo, hi, lo_list, hi_list)

    def checked_box_lists(self, lo: object, hi: object, lo_list: list[float] | None,
                          hi_list: list[float] | None) -> tuple[list[float], list[float]]:
        """:meth:`box_lists` given ``flat_floats(lo)`` and ``flat_floats(hi)`` already."""
        if lo_list is None or hi_list is None or len(lo_list) != self.d or len(hi_list) != self.d \
                or any(v != v for v in lo_list) or any(v != v for v in hi_list):
            lo_arr, hi_arr = self.check_box(lo, hi)
            return lo_arr.tolist(), hi_arr.tolist()
        return lo_list, hi_list

    def wrapped_boxes(self, lo: np.ndarray, hi: np.ndarray, clip: bool) -> list[tuple[np.ndarray, np.ndarray]]:
        """Split a box into non-wrapping boxes inside the tree (periodic axes wrap).

        On a periodic axis ``lo > hi`` means the interval wraps through ``high``; an interval
        longer than the period covers the whole axis.  Non-periodic axes are clipped to the
        box when ``clip``.  Returns a (possibly empty) list of (lo, hi) pairs.
        """
        return [(np.array(b_lo, dtype=float), np.array(b_hi, dtype=float))
                for b_lo, b_hi in self.wrapped_box_lists([float(v) for v in lo], [float(v) for v in hi], clip)]

    def wrapped_box_lists(self, lo: list[float], hi: list[float], clip: bool) -> list[tuple[list[float], list[float]]]:
        """:meth:`wrapped_boxes` on lists of plain floats (the carve path, where numpy calls cost more)."""
        per_axis: list[list[tuple[float, float]]] = []
        for a in range(self.d):
            a_lo, a_hi = lo[a], hi[a]
            low, high = self.low_list[a], self.high_list[a]
            if self.periodic_list[a]:
                period = self.period_list[a]
                if a_lo == a_hi == math.inf or a_lo == a_hi == -math.inf or (a_hi < a_lo and math.isinf(a_hi - a_lo)):
                    raise ValueError(f"box bounds {a_lo} .. {a_hi} on periodic axis {a} give no interval")
                if a_hi < a_lo:
                    a_hi += period * math.ceil((a_lo - a_hi) / period)
                if a_hi - a_lo >= period:
                    per_axis.append([(low, high)])
                    continue
                start = low + (a_lo - low) % period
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
        boxes: list[tuple[list[float], list[float]]] = [([], [])]
        for intervals in per_axis:
            boxes = [(b_lo + [i_lo], b_hi + [i_hi]) for b_lo, b_hi in boxes for i_lo, i_hi in intervals]
        return boxes

def flat_floats(values: object) -> list[float] | None:
    """A flat list, tuple or 1-d array as plain floats; None for anything else."""
    if type(values) is np.ndarray:
        if values.ndim != 1:
            return None
        if values.dtype.char == "d":
            return values.tolist()  # plain floats already
        values = values.tolist()
    elif type(values) is not list and type(values) is not tuple:
        return None
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):  # nested or non-numeric items: check_box says what is wrong
        return None
