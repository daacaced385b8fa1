"""Where the arm's link axes can be over a whole box of configurations (pure numpy).

A *cell* is a closed box ``lo <= q <= hi`` over the six joints :data:`CELL_JOINT_NAMES`
(base x, y, yaw, shoulder, elbow, wrist pitch); the wrist roll moves only the hand, so every
point of the lower arm, forearm and wrist link is a function of these six alone. For sample
points on each link's axis (:class:`AxisPoints`) :func:`cell_point_bounds` gives, in the
frame of an upright box, intervals that hold each point's coordinates for *every*
configuration of a cell; :func:`axis_point_positions` gives them at one configuration
(:mod:`shrink_sampler.carving.arm_obstacles` builds its certificate on it).

The arm in closed form. From the DH table (``docs/robot.md``): frame 1 sits at the shoulder
``S = (x, y, L0 + L1)`` with ``x1 = left``, ``y1 = up``, ``z1 = heading``, where
``heading = (cos yaw, sin yaw, 0)`` and ``left = (-sin yaw, cos yaw, 0)``. The shoulder turns
about the heading, so the lower arm points along ``u = -sin(q4) left + cos(q4) up``; elbow
and wrist pitch turn about ``z2 = z3 = cos(q4) left + sin(q4) up``, perpendicular to both
``u`` and the heading. The arm is therefore a planar chain in the plane through ``S`` spanned
by the heading and ``u``: a point of the axes is ``S + a heading + b u`` with

- lower arm, ``0 <= t <= 1`` along it: ``(a, b) = (0, t L2)``;
- forearm: ``(t L3 sin q5, L2 + t L3 cos q5)``;
- wrist link: ``(L3 sin q5 + t L4 sin(q5 + q6), L2 + L3 cos q5 + t L4 cos(q5 + q6))``.

(``tests/test_cell_kinematics.py`` checks these against :func:`forward_kinematics` and the
link frames.)

Why the enclosures hold (the method is a second-order Taylor form, capped by a Lipschitz
bound: both standard centred forms of interval analysis). Let ``c`` be the cell's centre
and ``delta`` its half-widths, and ``g(q) = e . R^T (p(q) - o)`` one coordinate of a point
``p`` in the box frame (``R`` the box's rotation, ``e`` a unit axis: a linear functional of
norm 1).

1. The point moves rigidly with each joint before it in the chain: ``dp/dx``, ``dp/dy`` are
   the world's x and y axes; for a revolute joint ``r`` (yaw, shoulder, elbow, wrist pitch)
   ``dp/dq_r = w_r x (p - o_r)``, ``w_r`` its unit axis and ``o_r`` a point on that axis, of
   norm the distance of ``p`` to the axis, at most ``l_r`` = the length of the chain from the
   joint to the point (:meth:`AxisPoints.lever_bounds`).
2. Second derivatives with x or y vanish (translations do not turn the arm). For revolute
   ``i`` not after ``j``, ``d2p/dq_i dq_j = w_i x (w_j x (p - o_j))`` (differentiate item 1
   with ``dw_j/dq_i = w_i x w_j`` and ``do_j/dq_i = w_i x (o_j - o_i)``, then use the Jacobi
   identity), of norm at most ``l_j``: the bound of the later joint of the pair.
3. Taylor's theorem on the segment from ``c`` to ``q`` (inside the convex cell):
   ``|g(q) - g(c)| <= sum_i |dg/dq_i(c)| delta_i + 1/2 sum_{i,j} l_later(i,j) delta_i delta_j``.
4. The mean-value theorem with item 1:
   ``|g(q) - g(c)| <= |dg/dx| delta_x + |dg/dy| delta_y + sum_r l_r delta_r``.

The radius is the smaller of 3 and 4. Floating point: numpy has no directed rounding, so the
result is widened instead. Every quantity is below 1e3 in magnitude and comes out of fewer
than 200 IEEE operations of relative error 2**-53 (numpy's sin and cos are within a few
ulps), so the computed centre and radius are each within 1e-10 of the exact ones; every
radius gets :data:`ROUNDING_SLACK` (1e-9 m) added, and every half-width
:data:`HALF_WIDTH_SLACK` (1e-9, rad or m), so that configurations that a voxel look-up
assigns to the cell through rounding (within 1e-13 of its faces) are covered too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Final

import numpy as np
from numpy.typing import NDArray

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.robot.model import L0, L1, L2, L3, L4

__all__ = [
    "CELL_JOINT_NAMES",
    "CELL_DIMENSION",
    "ARM_AXIS_LINKS",
    "ROUNDING_SLACK",
    "HALF_WIDTH_SLACK",
    "AxisPoints",
    "cell_point_bounds",
    "axis_point_positions",
]

#: The joints a cell spans: everything that moves the lower arm, forearm and wrist link.
CELL_JOINT_NAMES: Final[tuple[str, ...]] = ("base_x", "base_y", "base_yaw", "shoulder", "elbow", "wrist_pitch")
CELL_DIMENSION: Final[int] = len(CELL_JOINT_NAMES)
#: The links of the planar chain after the shoulder, in order, with their axis lengths.
ARM_AXIS_LINKS: Final[tuple[tuple[str, float], ...]] = (
    ("lower_arm_link", L2), ("forearm_link", L3), ("wrist_link", L4),
)
#: Height of the shoulder above the floor.
_SHOULDER_HEIGHT: Final[float] = L0 + L1

ROUNDING_SLACK: Final[float] = 1e-9
HALF_WIDTH_SLACK: Final[float] = 1e-9


@dataclass(frozen=True)
class AxisPoints:
    """Sample points on the axes of the lower arm, forearm and wrist link.

    Attributes
    ----------
    links : tuple of str
        Link of each point (names of :data:`ARM_AXIS_LINKS`), grouped link by link.
    segment : (m,) int array
        Index of each point's link in :data:`ARM_AXIS_LINKS`.
    t : (m,) float array
        Where on its link's axis the point lies: 0 at the joint end, 1 at the far end.
    """

    links: tuple[str, ...]
    segment: NDArray[np.int64]
    t: NDArray[np.float64]

    @classmethod
    def spaced(cls, spacing: float) -> AxisPoints:
        """Points at most ``spacing`` metres apart along every link, both ends included."""
        if not (spacing > 0 and math.isfinite(spacing)):
            raise ConfigurationError(f"spacing must be a positive number of metres, got {spacing!r}")
        links, segments, ts = [], [], []
        for index, (link, length) in enumerate(ARM_AXIS_LINKS):
            count = max(int(math.ceil(length / spacing - 1e-9)), 1) + 1
            ts.extend(np.linspace(0.0, 1.0, count))
            segments.extend([index] * count)
            links.extend([link] * count)
        return cls(tuple(links), np.array(segments, dtype=np.int64), np.array(ts, dtype=float))

    @property
    def count(self) -> int:
        return len(self.links)

    @cached_property
    def chain_coefficients(self) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """``(b0, k5, k56)``, each (m, 1): ``a = k5 sin q5 + k56 sin(q5 + q6)`` and
        ``b = b0 + k5 cos q5 + k56 cos(q5 + q6)`` (see the module docstring)."""
        lengths = np.array([length for _, length in ARM_AXIS_LINKS])
        s, t = self.segment, self.t
        b0 = np.where(s == 0, t * lengths[0], lengths[0])
        k5 = np.where(s == 1, t * lengths[1], np.where(s == 2, lengths[1], 0.0))
        k56 = np.where(s == 2, t * lengths[2], 0.0)
        return b0[:, None], k5[:, None], k56[:, None]

    @cached_property
    def link_starts(self) -> NDArray[np.int64]:
        """Index of each link's first point (the points come link by link)."""
        links = np.array(self.links)
        return np.flatnonzero(np.r_[True, links[1:] != links[:-1]])

    @cached_property
    def moved_by_elbow(self) -> bool:
        return bool((self.segment >= 1).any())

    @cached_property
    def moved_by_wrist(self) -> bool:
        return bool((self.segment >= 2).any())

    def of_links(self, *links: str) -> AxisPoints:
        """The points on the given links only."""
        keep = np.isin(np.array(self.links), links)
        if not keep.any():
            raise ConfigurationError(f"no points on {links}; the links are {[name for name, _ in ARM_AXIS_LINKS]}")
        return AxisPoints(tuple(np.array(self.links)[keep]), self.segment[keep], self.t[keep])

    @cached_property
    def lever_bounds(self) -> NDArray[np.float64]:
        """``l_r`` per point (m, 4): the longest distance to the axes of yaw, shoulder, elbow,
        wrist pitch (0 where the joint does not move the point).

        Yaw and shoulder axes pass through the shoulder, the elbow axis through the elbow, the
        wrist pitch axis through the wrist; a point's distance to an axis is at most the
        length of the chain from that joint to the point.
        """
        lengths = np.array([length for _, length in ARM_AXIS_LINKS])
        before = np.concatenate([[0.0], np.cumsum(lengths)])  # chain length from the shoulder to each link's start
        along = before[self.segment] + self.t * lengths[self.segment]  # from the shoulder to the point
        bounds = np.zeros((self.count, 4))
        bounds[:, 0] = bounds[:, 1] = along
        for column, joint_link in ((2, 1), (3, 2)):  # elbow starts the forearm, the wrist pitch the wrist link
            moved = self.segment >= joint_link
            bounds[moved, column] = along[moved] - before[joint_link]
        return bounds


#: Points 6.25 cm apart: 9 on the lower arm, 5 on the forearm, 3 on the wrist link.
AXIS_POINTS: Final[AxisPoints] = AxisPoints.spaced(min(length for _, length in ARM_AXIS_LINKS) / 2)


def cell_point_bounds(lo: NDArray[np.float64], hi: NDArray[np.float64], box_center: NDArray[np.float64],
                      box_yaw: float | NDArray[np.float64], points: AxisPoints = AXIS_POINTS
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Intervals holding each axis point, in an upright box's frame, over whole cells.

    Parameters
    ----------
    lo, hi : (n, 6) float arrays
        Cells over :data:`CELL_JOINT_NAMES`, ``lo <= hi``.
    box_center : (3,) or (n, 3) float array
        The box frame's origin in the world (one box, or one per cell).
    box_yaw : float or (n,) float array
        The box frame's rotation about the vertical.
    points : AxisPoints

    Returns
    -------
    center, radius : (3, m, n) float arrays
        For every configuration q of cell i (any wrist roll), point j at q has box-frame
        coordinate k within ``center[k, j, i] +- radius[k, j, i]`` (module docstring).
    """
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    mid = 0.5 * (lo + hi)
    half = (np.maximum(hi - mid, mid - lo) + HALF_WIDTH_SLACK).T  # (6, n)
    x, y, yaw, q4, q5, q6 = mid.T
    box_center = np.asarray(box_center, dtype=float)
    box_x, box_y, box_z = box_center.T  # scalars or (n,)
    box_yaw = np.asarray(box_yaw, dtype=float)
    cos_b, sin_b = np.cos(box_yaw), np.sin(box_yaw)
    # Shoulder in the box frame, and the heading's angle there.
    dx, dy = x - box_x, y - box_y
    x0, y0 = cos_b * dx + sin_b * dy, cos_b * dy - sin_b * dx
    phi = yaw - box_yaw
    cp, sp = np.cos(phi), np.sin(phi)
    c4, s4 = np.cos(q4), np.sin(q4)
    c5, s5 = np.cos(q5), np.sin(q5)
    c56, s56 = np.cos(q5 + q6), np.sin(q5 + q6)

    b0, k5, k56 = points.chain_coefficients  # (m, 1) each
    a6, b6 = k56 * c56, -k56 * s56  # d(a, b)/dq6
    a = k5 * s5 - b6                 # (m, n)
    b = b0 + k5 * c5 + a6
    # Point = shoulder + a heading + b u; in heading/left/up components (h1, h2, z) = (a, -b s4, b c4).
    h2 = -b * s4
    center = np.empty((3,) + a.shape)
    px = center[0]
    np.add(x0, a * cp - h2 * sp, out=px)
    py = center[1]
    np.add(y0, a * sp + h2 * cp, out=py)
    np.add(_SHOULDER_HEIGHT - box_z, b * c4, out=center[2])

    hx, hy, hyaw, h4, h5, h6 = half
    # First-order term. Base translation: the box's axes seen from the world's x and y.
    rx = np.abs(cos_b) * hx + np.abs(sin_b) * hy  # (n,)
    ry = np.abs(sin_b) * hx + np.abs(cos_b) * hy
    # Yaw turns the horizontal part: d(px, py)/dyaw = (-(py - y0), px - x0).
    fx = np.abs(py - y0) * hyaw + rx
    fy = np.abs(px - x0) * hyaw + ry
    # Shoulder: d(h1, h2, z)/dq4 = (0, -b c4, -b s4).
    bc4 = b * c4
    fx += np.abs(bc4 * sp) * h4
    fy += np.abs(bc4 * cp) * h4
    fz = np.abs(b * s4) * h4
    # Elbow: d(a, b)/dq5 = (b - b0, -a); wrist pitch: (a6, b6). Skipped for points they do not move.
    for (da, db), joint_half, moves in (((b - b0, -a), h5, points.moved_by_elbow),
                                        ((a6, b6), h6, points.moved_by_wrist)):
        if not moves:
            continue
        dh2 = -db * s4
        fx += np.abs(da * cp - dh2 * sp) * joint_half
        fy += np.abs(da * sp + dh2 * cp) * joint_half
        fz += np.abs(db * c4) * joint_half

    lever = points.lever_bounds  # (m, 4): yaw, shoulder, elbow, wrist pitch
    revolute = half[2:6]  # (4, n), the same order
    rotation = lever @ revolute  # sum_r l_r delta_r, (m, n)
    # 1/2 sum_{i,j} l_later(i,j) delta_i delta_j: the pairs whose later joint is c weigh
    # delta_c (delta_c + 2 sum_{i<c} delta_i).
    earlier = np.cumsum(revolute, axis=0) - revolute
    second = lever @ (revolute * (0.5 * revolute + earlier))
    radius = np.empty_like(center)
    np.minimum(fx + second, rotation + rx, out=radius[0])
    np.minimum(fy + second, rotation + ry, out=radius[1])
    np.minimum(fz + second, rotation, out=radius[2])
    radius += ROUNDING_SLACK
    return center, radius


def axis_point_positions(q: NDArray[np.float64], points: AxisPoints = AXIS_POINTS) -> NDArray[np.float64]:
    """World positions (n, m, 3) of the axis points at configurations q (n, >= 6): the closed
    form of the module docstring at single configurations (no enclosure).

    Each coordinate comes out of fewer than 40 IEEE operations on quantities below 1e3, so it
    is within 1e-10 m of the exact one (:data:`ROUNDING_SLACK` covers it, as for the centres of
    :func:`cell_point_bounds`).
    """
    q = np.asarray(q, dtype=float)
    x, y, yaw, q4, q5, q6 = (q[:, k, None] for k in range(CELL_DIMENSION))  # (n, 1) each
    b0, k5, k56 = (c[:, 0] for c in points.chain_coefficients)  # (m,) each
    a = k5 * np.sin(q5) + k56 * np.sin(q5 + q6)  # (n, m): along the heading
    b = b0 + k5 * np.cos(q5) + k56 * np.cos(q5 + q6)  # along u
    cy, sy, c4, s4 = np.cos(yaw), np.sin(yaw), np.cos(q4), np.sin(q4)
    # u = -sin(q4) left + cos(q4) up, left = (-sin yaw, cos yaw, 0).
    positions = np.empty(a.shape + (3,))
    positions[..., 0] = x + a * cy + b * s4 * sy
    positions[..., 1] = y + a * sy - b * s4 * cy
    positions[..., 2] = _SHOULDER_HEIGHT + b * c4
    return positions
