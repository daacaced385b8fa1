"""Regions that can be carved out of (or restored into) a :class:`SampleSpaceTree`.

A region is a :class:`Region`: an object with two vectorised box tests, in tree coordinates,
and three optional members that let the tree skip work.

``contains(lo, hi) -> (n,) bool`` (required)
    The closed box ``[lo[i], hi[i]]`` lies entirely inside the region.  It must never be
    True wrongly: the sampler deletes such boxes for good, so a wrong True would hide free
    space from the planner.  It may be False wrongly (that only costs a finer split).
``intersects(lo, hi) -> (n,) bool`` (required)
    Conservative: may be True wrongly, never False for a box whose interior meets the region
    (a box that merely touches the region with its boundary may answer False: it cannot hold
    a voxel lying inside the region).  The tree only splits boxes for which this is True, so
    a wrong False would leave contained voxels uncarved, while a wrong True only costs time.
``axes`` (optional; default None, all axes)
    The axes the answers depend on.  Boxes that differ only on other axes get the same
    answers, so the tree evaluates each distinct projection once.
``bounds() -> (lo, hi) | None`` (optional; default None, unknown)
    The region's bounding box over ``axes`` (in that order); the tree then starts its
    descent at the deepest node that holds the whole box.  Ignored when ``axes`` is None.
``classify(lo, hi) -> (n,) int8`` (optional; default from ``contains`` and ``intersects``)
    0 = disjoint, 1 = ``intersects`` but not ``contains``, 2 = ``contains``, computed in one
    pass.  The tree asks only this.

A class that inherits from :class:`Region` gets the defaults of the optional members; one
that does not must provide all five (the protocol is structural, as for any
``typing.Protocol``).

``lo`` and ``hi`` have shape ``(n, d)``.  The planar regions here depend on two axes
(``axes``) and are extruded over every other axis.  Being convex in those axes, a box lies
inside them exactly when the four corners of its projection do, so ``contains`` is exact up
to a safety margin of about 1e-9 (relative), always on the conservative side.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

__all__ = ["BoxRegion", "DiscRegion", "RoundedRectangleRegion", "Region", "checked_answer"]

# Relative safety margin that keeps float rounding on the conservative side.
_MARGIN = 1e-9


class Region(Protocol):
    """A carvable region: ``contains`` and ``intersects``, and the optional members' defaults.

    See the module documentation for what each member must answer.
    """

    @abstractmethod
    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(n,) bool: box ``i`` lies entirely inside the region (never wrongly True)."""

    @abstractmethod
    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(n,) bool: box ``i`` may share volume with the region (never wrongly False)."""

    @property
    def axes(self) -> tuple[int, ...] | None:
        """The axes the answers depend on; None: all of them."""
        return None

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Bounding box over ``axes``, (lo, hi); None: unknown."""
        return None

    def classify(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """0: box disjoint from the region, 1: may touch it, 2: entirely inside; (n,) int8.

        This default asks ``contains`` and ``intersects``.  For single voxels, which cannot
        be split, only the 0 / 2 distinction matters.
        """
        n = lo.shape[0]
        inside = checked_answer(self.contains(lo, hi), n, "contains")
        status = inside.view(np.int8) * np.int8(2)
        status += checked_answer(self.intersects(lo, hi), n, "intersects") & ~inside
        return status


def checked_answer(answer: np.ndarray, n: int, what: str, dtype: type = np.bool_) -> np.ndarray:
    """A region test's answer, verified to be an (n,) array of ``dtype``.

    Raises
    ------
    ValueError
        Naming the test (``what``) and what it returned instead.
    """
    answer = np.asarray(answer)
    if answer.shape != (n,) or answer.dtype != dtype:
        raise ValueError(
            f"region.{what} must return a ({n},) {np.dtype(dtype)} array, got {answer.dtype} {answer.shape}"
        )
    return answer


def _as_axes(axes: tuple[int, int]) -> tuple[int, int]:
    axes = tuple(int(a) for a in axes)
    if len(axes) != 2 or axes[0] == axes[1] or min(axes) < 0:
        raise ValueError(f"axes must be two distinct non-negative axis indices, got {axes}")
    return axes  # type: ignore[return-value]


@dataclass(frozen=True)
class BoxRegion(Region):
    """Axis-aligned closed box ``[lo, hi]`` in all d axes (infinite bounds allowed).

    Wrapping on periodic axes is not handled here; :meth:`SampleSpaceTree.carve_box`
    splits a wrapping box into non-wrapping ones.

    Parameters
    ----------
    lo, hi : (d,) array of float
    """

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo, dtype=float).reshape(-1)
        hi = np.asarray(self.hi, dtype=float).reshape(-1)
        if lo.shape != hi.shape:
            raise ValueError(f"lo {lo.shape} and hi {hi.shape} must have the same shape")
        if np.isnan(lo).any() or np.isnan(hi).any():
            raise ValueError("box bounds must not be NaN")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def axes(self) -> tuple[int, ...]:
        """Axes on which the box is bounded; on the others it is the whole line."""
        bounded = np.isfinite(self.lo) | np.isfinite(self.hi)
        return tuple(int(a) for a in np.nonzero(bounded)[0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box itself over ``axes``."""
        axes = list(self.axes)
        return self.lo[axes], self.hi[axes]

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        if lo.shape[1] != self.lo.size:
            raise ValueError(f"BoxRegion has {self.lo.size} axes, boxes have {lo.shape[1]}")
        out = np.ones(lo.shape[0], dtype=bool)
        for a in self.axes:  # column by column: reductions along a short axis are slow
            out &= lo[:, a] >= self.lo[a]
            out &= hi[:, a] <= self.hi[a]
        return out

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        if lo.shape[1] != self.lo.size:
            raise ValueError(f"BoxRegion has {self.lo.size} axes, boxes have {lo.shape[1]}")
        out = np.ones(lo.shape[0], dtype=bool)
        # Strict: a box that only touches a face shares no volume, so it cannot hold a voxel
        # inside the region, and splitting it would cost a walk along the whole face.
        for a in self.axes:
            out &= lo[:, a] < self.hi[a]
            out &= hi[:, a] > self.lo[a]
        return out


@dataclass(frozen=True)
class DiscRegion(Region):
    """Closed disc of ``radius`` around ``center`` in ``axes``, extruded over other axes.

    Parameters
    ----------
    center : (2,) array of float
    radius : float, >= 0
    axes : (int, int)
        The two tree axes the disc lives in (default: x and y).
    """

    center: np.ndarray
    radius: float
    axes: tuple[int, int] = (0, 1)
    _margin_value: float = field(init=False, repr=False, compare=False, default=0.0)
    # classify() constants: the rows of the axes in a (d, n) array (a slice when adjacent, as
    # basic indexing copies nothing), the centre as a column, and the squared radii grown
    # and shrunk by the margin (-1 when the shrunk radius is not positive: nothing inside).
    _rows: object = field(init=False, repr=False, compare=False, default=None)
    _center_column: np.ndarray = field(init=False, repr=False, compare=False, default=None)
    _radii_squared: np.ndarray = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float).reshape(-1)
        if center.shape != (2,) or not np.isfinite(center).all():
            raise ValueError(f"center must be 2 finite numbers, got {self.center!r}")
        radius = float(self.radius)
        if not (np.isfinite(radius) and radius >= 0):
            raise ValueError(f"radius must be finite and >= 0, got {self.radius!r}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "axes", _as_axes(self.axes))
        margin = _MARGIN * max(1.0, float(np.abs(center).max()), radius)
        object.__setattr__(self, "_margin_value", margin)
        a, b = self.axes
        object.__setattr__(self, "_rows", slice(a, a + 2) if b == a + 1 else [a, b])
        object.__setattr__(self, "_center_column", center[:, None].copy())
        r_out, r_in = radius + margin, radius - margin
        object.__setattr__(self, "_radii_squared", np.array([[r_out * r_out], [r_in * r_in if r_in > 0 else -1.0]]))

    @property
    def _margin(self) -> float:
        return self._margin_value

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        a, b = self.axes
        cx, cy = float(self.center[0]), float(self.center[1])
        # The farthest corner of the projected box decides (the disc is convex); for an
        # ordered box (lo <= hi) the farthest offset is max(c - lo, hi - c).
        dx = np.maximum(cx - lo[:, a], hi[:, a] - cx)
        dy = np.maximum(cy - lo[:, b], hi[:, b] - cy)
        r = self.radius - self._margin
        if r <= 0:
            return np.zeros(lo.shape[0], dtype=bool)
        dx *= dx
        dy *= dy
        dx += dy
        return dx <= r * r

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        a, b = self.axes
        cx, cy = float(self.center[0]), float(self.center[1])
        # Distance from the centre to the nearest point of the projected box.
        dx = np.maximum(lo[:, a] - cx, cx - hi[:, a])
        np.maximum(dx, 0.0, out=dx)
        dy = np.maximum(lo[:, b] - cy, cy - hi[:, b])
        np.maximum(dy, 0.0, out=dy)
        r = self.radius + self._margin
        dx *= dx
        dy *= dy
        dx += dy
        return dx <= r * r

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box over ``axes``: (lo (2,), hi (2,))."""
        return self.center - self.radius, self.center + self.radius

    def classify(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """0: box disjoint from the disc, 1: may touch it, 2: entirely inside; (n,) int8.

        The same answers as ``contains`` / ``intersects`` with shared intermediate results
        (the tree's fast path).
        """
        # Both axes at once as (2, n) rows, and nearest / farthest squared offsets as one
        # (2, 2, n) array: numpy calls, not arithmetic, dominate for the few boxes a level of
        # the tree asks about.
        rows = self._rows
        n = lo.shape[0]
        offsets = np.empty((2, 2, n))
        np.subtract(lo.T[rows], self._center_column, out=offsets[0])  # u = lo - c
        np.subtract(self._center_column, hi.T[rows], out=offsets[1])  # v = c - hi
        square = np.empty((2, 2, n))
        # Nearest point of [lo, hi] to c: offset max(u, v, 0); farthest: max(-u, -v), whose
        # square is min(u, v) squared.
        np.maximum(offsets[0], offsets[1], out=square[0])
        np.maximum(square[0], 0.0, out=square[0])
        np.minimum(offsets[0], offsets[1], out=square[1])
        square *= square
        within = square[:, 0] + square[:, 1] <= self._radii_squared  # (2, n): touches, inside
        status = within[0].view(np.int8)
        status += within[1].view(np.int8)
        return status

    def contains_points(self, points: np.ndarray) -> np.ndarray:
        """Exact point membership (closed disc), for tests and plots. (n, d) -> (n,)."""
        a, b = self.axes
        dx = points[:, a] - self.center[0]
        dy = points[:, b] - self.center[1]
        return dx * dx + dy * dy <= self.radius * self.radius


@dataclass(frozen=True)
class RoundedRectangleRegion(Region):
    """A rotated rectangle grown by ``radius`` (Minkowski sum with a disc), extruded.

    This is the footprint swept by a disc of ``radius`` whose centre stays inside the
    rectangle, e.g. the base positions at which a round robot base touches a wall box.

    Parameters
    ----------
    center : (2,) array of float
        Rectangle centre in ``axes``.
    half_extents : (2,) array of float, >= 0
        Half side lengths along the rectangle's own axes.
    yaw : float
        Rotation of the rectangle (radians, counter-clockwise from the first axis).
    radius : float, >= 0
    axes : (int, int)
    """

    center: np.ndarray
    half_extents: np.ndarray
    yaw: float
    radius: float
    axes: tuple[int, int] = (0, 1)
    _rot: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        center = np.asarray(self.center, dtype=float).reshape(-1)
        half = np.asarray(self.half_extents, dtype=float).reshape(-1)
        if center.shape != (2,) or not np.isfinite(center).all():
            raise ValueError(f"center must be 2 finite numbers, got {self.center!r}")
        if half.shape != (2,) or not np.isfinite(half).all() or (half < 0).any():
            raise ValueError(f"half_extents must be 2 finite numbers >= 0, got {half!r}")
        radius = float(self.radius)
        if not (np.isfinite(radius) and radius >= 0):
            raise ValueError(f"radius must be finite and >= 0, got {self.radius!r}")
        yaw = float(self.yaw)
        if not np.isfinite(yaw):
            raise ValueError(f"yaw must be finite, got {self.yaw!r}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "half_extents", half)
        object.__setattr__(self, "radius", radius)
        object.__setattr__(self, "yaw", yaw)
        object.__setattr__(self, "axes", _as_axes(self.axes))
        c, s = np.cos(yaw), np.sin(yaw)
        object.__setattr__(self, "_rot", np.array([[c, -s], [s, c]]))

    @property
    def _margin(self) -> float:
        scale = max(1.0, float(np.abs(self.center).max()), float(self.half_extents.max()),
                    self.radius)
        return _MARGIN * scale

    def _outside_distance(self, x: np.ndarray, y: np.ndarray, grow: float) -> np.ndarray:
        """Distance from points to the rectangle whose half extents are grown by ``grow``."""
        dx, dy = x - self.center[0], y - self.center[1]
        c, s = self._rot[0, 0], self._rot[1, 0]
        u = c * dx + s * dy  # coordinates in the rectangle's frame
        v = -s * dx + c * dy
        eu = np.maximum(np.abs(u) - (self.half_extents[0] + grow), 0.0)
        ev = np.maximum(np.abs(v) - (self.half_extents[1] + grow), 0.0)
        return np.hypot(eu, ev)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Bounding box over ``axes``: (lo (2,), hi (2,))."""
        reach = np.abs(self._rot) @ self.half_extents + self.radius
        return self.center - reach, self.center + reach

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        a, b = self.axes
        m = self._margin
        inside = np.ones(lo.shape[0], dtype=bool)
        # Convex region: the projected box is inside iff its four corners are.
        for x in (lo[:, a], hi[:, a]):
            for y in (lo[:, b], hi[:, b]):
                # Shrinking the rectangle and the radius by the margin keeps rounding safe.
                inside &= self._outside_distance(x, y, -m) <= max(self.radius - m, 0.0)
        return inside

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        a, b = self.axes
        cx = 0.5 * (lo[:, a] + hi[:, a])
        cy = 0.5 * (lo[:, b] + hi[:, b])
        half_diagonal = 0.5 * np.hypot(hi[:, a] - lo[:, a], hi[:, b] - lo[:, b])
        # Any point of the box is within half_diagonal of its centre (triangle inequality).
        return self._outside_distance(cx, cy, 0.0) <= self.radius + half_diagonal + self._margin

    def contains_points(self, points: np.ndarray) -> np.ndarray:
        """Exact point membership (closed), for tests and plots. (n, d) -> (n,)."""
        a, b = self.axes
        return self._outside_distance(points[:, a], points[:, b], 0.0) <= self.radius
