"""The planar regions of base carving: discs and rounded rectangles in two tree axes.

Both depend on two axes (``axes``) and are extruded over every other axis. Being convex in
those axes, a box lies inside them exactly when the four corners of its projection do, so
``contains`` is exact up to a safety margin of about 1e-9 (relative), always on the
conservative side. They implement :class:`shrink_sampler.tree.regions.Region`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from shrink_sampler.tree.regions import Region
from shrink_sampler.world.floor_geometry import rectangle_distance

__all__ = ["DiscRegion", "RoundedRectangleRegion", "classify_discs"]

# Relative safety margin that keeps float rounding on the conservative side.
_MARGIN = 1e-9


def _as_axes(axes: tuple[int, int]) -> tuple[int, int]:
    axes = tuple(int(a) for a in axes)
    if len(axes) != 2 or axes[0] == axes[1] or min(axes) < 0:
        raise ValueError(f"axes must be two distinct non-negative axis indices, got {axes}")
    return axes  # type: ignore[return-value]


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


def classify_discs(discs: list[DiscRegion], which: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """:meth:`DiscRegion.classify` of disc ``discs[which[k]]`` for box k, for every k: (P,) int8.

    The same float operations in the same order as the method, over (disc, box) pairs (the
    discs must share their ``axes``), so each answer is bit for bit the method's: a restore
    that asks about a hundred contact discs makes a few numpy calls, not a few hundred.
    """
    if any(d.axes != discs[0].axes for d in discs):
        raise ValueError("classify_discs needs discs in the same axes")
    rows = discs[0]._rows
    centers = np.array([d._center_column[:, 0] for d in discs]).T[:, which]  # (2, P)
    radii = np.array([d._radii_squared[:, 0] for d in discs]).T[:, which]  # (2, P): touches, inside
    n = lo.shape[0]
    offsets = np.empty((2, 2, n))
    np.subtract(lo.T[rows], centers, out=offsets[0])  # u = lo - c
    np.subtract(centers, hi.T[rows], out=offsets[1])  # v = c - hi
    square = np.empty((2, 2, n))
    np.maximum(offsets[0], offsets[1], out=square[0])
    np.maximum(square[0], 0.0, out=square[0])
    np.minimum(offsets[0], offsets[1], out=square[1])
    square *= square
    within = square[:, 0] + square[:, 1] <= radii  # (2, P): touches, inside
    status = within[0].view(np.int8)
    status += within[1].view(np.int8)
    return status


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
        return rectangle_distance(x, y, self.center, self.half_extents + grow, self.yaw)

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
