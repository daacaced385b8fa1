"""A sound certificate for any robot: boxes of joint space around a deep collision that collide too.

Pure numpy: it reads :class:`~shrink_sampler.collision.reports.RobotCollisionReport` objects and a
:class:`~shrink_sampler.robot.kinematic_chain.KinematicChain`, and returns boxes ``(low, high)``
in the chain's joint coordinates (declared order) for a sampler to carve.

The rule. A report says that link L, at configuration q0, penetrates O (an obstacle link, or
another robot link) by depth d (``-min(distances)``), and that every shape of both is convex.
With lever arms ``lever`` (:meth:`KinematicChain.lever_arms`, or :meth:`~KinematicChain.pair_lever_arms`
for two robot links) and a budget ``b = d - margin > 0``, the box

    |q_i - q0_i| <= h_i for every joint i with lever_i > 0, with sum_i lever_i h_i = b,

(any value for joints with lever 0, all within the joint limits, angle differences wrapped) is
certainly in collision. It is returned only when every joint with lever_i > 0 is tracked by
the sampler; otherwise the untracked joint, drawn freely, could move L anywhere, and nothing is
returned. The split gives every joint the same share, ``h_i = b / (k lever_i)`` over the k joints
that move the pair: among all boxes within the budget it has the largest volume (AM-GM); an
angle's half-width is capped at pi, which already covers the whole circle.

Proof. pybullet's shapes are convex and closed (a hull or primitive grown by its collision
margin; a plane is a half-space), and the reported depth of a convex pair is its penetration
depth PD(A, B) = inf{|t| : (A + t) and B are disjoint} (exactly for boxes and spheres; from
inside the Minkowski difference, so never above it, for GJK/EPA pairs; measured in the tests).

1. *Moving the shapes by less than their depth keeps them intersecting.* Let every point of A
   move by at most dA and every point of B by at most dB under rigid motions, dA + dB < PD(A, B).
   If the moved sets A', B' were disjoint, as convex sets (A' compact) they would have a
   separating plane: a unit n and c with n.a' > c >= n.b' for all a' in A', b' in B'. Then for
   every a in A, n.a >= n.a' - dA > c - dA, and for every b in B, n.b <= n.b' + dB <= c + dB,
   so A translated by (dA + dB) n lies strictly on the far side of the plane n.x = c + dB, away
   from B: a separating translation of length dA + dB < PD(A, B), a contradiction. Applied
   with an extra translation t, the same argument gives PD(A', B') >= PD(A, B) - dA - dB.
2. *The box moves L by at most b.* By the lever-arm bound (module docstring of
   :mod:`~shrink_sampler.robot.kinematic_chain`), going from q0 to q joint by joint moves no point
   of L by more than sum_i lever_i |q_i - q0_i| <= sum_i lever_i h_i = b, with the joints that do
   not move L contributing nothing. For two robot links the relative motion is what counts:
   seen from their lowest common ancestor link, joints above it move neither, and each other
   joint moves one of the two, by at most its lever arm for that link (so dA + dB <= b).
3. So every configuration q in the box has PD >= d - b = margin (up to pybullet's depth error):
   L still penetrates O by at least the margin, whatever the other links do. The margin (default
   5 mm, as for the rooms' base carver) absorbs pybullet's depth and detection tolerances and
   float rounding; the tests measure them far below it.

Reports of non-convex pairs (a concave triangle mesh, a heightfield), of depth <= margin, or
whose pair an untracked joint moves, certify nothing.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shrink_sampler.collision.reports import RobotCollisionReport
from shrink_sampler.robot.kinematic_chain import KinematicChain

__all__ = ["PenetrationCertificate", "PenetrationCertificateOptions", "CertificateStatistics", "motion_bound",
           "equal_share_half_widths", "boxes_within_bounds"]

Box = tuple[NDArray[np.float64], NDArray[np.float64]]


def motion_bound(lever_arms: ArrayLike, displacement: ArrayLike, periodic: ArrayLike | None = None) -> float:
    """How far any point of a link can move when the joints change by ``displacement``.

    ``sum_i lever_i |displacement_i|`` (see :mod:`shrink_sampler.robot.kinematic_chain`); on periodic
    joints the displacement is wrapped into [-pi, pi] first. The same bound certifies free
    space: a link at clearance D stays free while this bound is below D.
    """
    lever = np.asarray(lever_arms, dtype=float)
    delta = np.abs(np.asarray(displacement, dtype=float))
    if periodic is not None:
        wrapped = np.abs((delta + math.pi) % (2.0 * math.pi) - math.pi)
        delta = np.where(np.asarray(periodic, dtype=bool), wrapped, delta)
    return float(np.sum(lever * delta))


def equal_share_half_widths(lever_arms: ArrayLike, budget: float) -> NDArray[np.float64]:
    """Half-widths h with ``sum lever_i h_i = budget``, every joint that moves the link taking an
    equal share (the largest box volume); infinite where ``lever_i == 0``."""
    lever = np.asarray(lever_arms, dtype=float)
    moving = lever > 0
    h = np.full(lever.shape, math.inf)
    if moving.any():
        h[moving] = budget / (np.count_nonzero(moving) * lever[moving])
    return h


def boxes_within_bounds(low: ArrayLike, high: ArrayLike, bounds_low: ArrayLike, bounds_high: ArrayLike,
                        periodic: ArrayLike | None = None) -> list[Box]:
    """The part of the box ``[low, high]`` inside ``[bounds_low, bounds_high]``, as boxes.

    Periodic axes (bounds one period apart) wrap: an interval crossing a bound continues from
    the other one, so it may become two boxes; an interval of a period or more covers the axis.
    Returns [] when the box misses the bounds.
    """
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    bounds_low, bounds_high = np.asarray(bounds_low, dtype=float), np.asarray(bounds_high, dtype=float)
    periodic = np.zeros(low.shape, dtype=bool) if periodic is None else np.asarray(periodic, dtype=bool)
    per_axis: list[list[tuple[float, float]]] = []
    for a in range(len(low)):
        lo, hi, b_lo, b_hi = float(low[a]), float(high[a]), float(bounds_low[a]), float(bounds_high[a])
        if periodic[a]:
            period = b_hi - b_lo
            if hi - lo >= period:
                per_axis.append([(b_lo, b_hi)])
                continue
            start = b_lo + (lo - b_lo) % period
            end = start + (hi - lo)
            per_axis.append([(start, end)] if end <= b_hi else [(start, b_hi), (b_lo, end - period)])
        else:
            lo, hi = max(lo, b_lo), min(hi, b_hi)
            if hi < lo:
                return []
            per_axis.append([(lo, hi)])
    boxes: list[tuple[list[float], list[float]]] = [([], [])]
    for intervals in per_axis:
        boxes = [(b_lo + [i_lo], b_hi + [i_hi]) for b_lo, b_hi in boxes for i_lo, i_hi in intervals]
    return [(np.array(b_lo), np.array(b_hi)) for b_lo, b_hi in boxes]


@dataclass(frozen=True)
class PenetrationCertificateOptions:
    """Options of :class:`PenetrationCertificate`.

    Attributes
    ----------
    margin : float
        Metres of the depth kept back (see the module docstring); > 0.
    self_collisions : bool
        Whether collisions between two robot links certify boxes too.
    """

    margin: float = 0.005
    self_collisions: bool = True

    def __post_init__(self) -> None:
        if not (self.margin > 0 and math.isfinite(self.margin)):
            raise ValueError(f"margin must be a positive number of metres, got {self.margin}")


@dataclass
class CertificateStatistics:
    """What became of the reports a :class:`PenetrationCertificate` was given."""

    certified: int = 0
    not_convex: int = 0
    too_shallow: int = 0
    untracked: int = 0
    self_skipped: int = 0

    def copy(self) -> CertificateStatistics:
        return CertificateStatistics(**{f.name: getattr(self, f.name) for f in fields(self)})


class PenetrationCertificate:
    """Turns collision reports into boxes of joint space that certainly collide.

    Parameters
    ----------
    chain : KinematicChain
        The robot, with the same declared joints (and planar base) as the checker's reports.
    tracked : sequence of int, optional
        Declared joints (indices into ``chain.joint_names``) that the sampler tracks; default all.
    options : PenetrationCertificateOptions, optional
    """

    def __init__(self, chain: KinematicChain, tracked: Sequence[int] | None = None,
                 options: PenetrationCertificateOptions | None = None) -> None:
        self.chain = chain
        self.options = options or PenetrationCertificateOptions()
        n = chain.dimension
        tracked = range(n) if tracked is None else tracked
        self.tracked = np.zeros(n, dtype=bool)
        for index in tracked:
            if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not 0 <= index < n:
                raise ValueError(f"tracked joint {index!r} is not an index into the {n} declared joints")
            self.tracked[int(index)] = True
        self.statistics = CertificateStatistics()

    def lever_arms(self, report: RobotCollisionReport) -> NDArray[np.float64]:
        """Lever arms of the report's pair: of its link, or of the two robot links' relative motion."""
        if report.is_self_collision:
            return self.chain.pair_lever_arms(report.robot_link, report.obstacle_link_name)
        return self.chain.lever_arms(report.robot_link)

    def box(self, report: RobotCollisionReport) -> Box | None:
        """The certified box ``(low, high)`` around the report's configuration, or None.

        Joints that do not move the pair span their limits (-inf/inf for continuous joints);
        every other bound is the configuration plus or minus its half-width, clipped to the
        limits (angles may cross +-pi: the interval wraps). See the module docstring.
        """
        q0 = np.asarray(report.configuration, dtype=float)
        if q0.shape != (self.chain.dimension,):
            raise ValueError(f"report configuration has shape {q0.shape}; the chain declares "
                             f"{self.chain.dimension} joints {list(self.chain.joint_names)}")
        statistics = self.statistics
        if report.is_self_collision and not self.options.self_collisions:
            statistics.self_skipped += 1
            return None
        if not report.convex:
            statistics.not_convex += 1
            return None
        budget = report.penetration_depth - self.options.margin
        if not budget > 0:
            statistics.too_shallow += 1
            return None
        lever = self.lever_arms(report)
        moving = lever > 0
        if (moving & ~self.tracked).any():
            statistics.untracked += 1
            return None
        h = equal_share_half_widths(lever, budget)
        h[self.chain.periodic] = np.minimum(h[self.chain.periodic], math.pi)
        low = np.where(moving, np.maximum(q0 - h, self.chain.lower), self.chain.lower)
        high = np.where(moving, np.minimum(q0 + h, self.chain.upper), self.chain.upper)
        statistics.certified += 1
        return low, high

    def boxes(self, reports: Iterable[RobotCollisionReport]) -> list[Box]:
        """The boxes of every report that certifies one."""
        return [box for box in map(self.box, reports) if box is not None]
