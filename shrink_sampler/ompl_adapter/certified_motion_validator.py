"""A motion check that proves stretches of a motion free with one clearance query each.

OMPL's ``DiscreteMotionValidator`` checks the states of a motion one by one at the space's
resolution (0.04 in its metric). :class:`CertifiedMotionValidator` asks pybullet instead how
far each robot link is from the world at a state, and from that distance concludes that a
whole stretch of the motion around the state is free (a *certificate*), then asks again where
the stretch ends. Where the clearance is too small to cover one resolution step it checks the
states of that stretch one by one as OMPL does (with the validity checker, so the shrinking
sampler still learns every collision found).

The walk. A motion s1 -> s2 is ``q(t) = q1 + t * delta``, t in [0, 1], ``delta`` the
difference with angles taken the short way round (OMPL's SO(2) interpolation; OMPL computes
the states, this module only reads them). Link L moves at speed ``v_L = sum_i lever[L, i]
|delta_i|`` metres per unit of t at most, a pair of links relative to each other at ``v_P``.
The robot and its world come in as :class:`~shrink_sampler.ompl_adapter.motion_clearances.MotionClearances`:
for the rooms robot (:class:`~shrink_sampler.ompl_adapter.motion_clearances.RoomsClearances`) the
lever arms of :data:`~shrink_sampler.robot.lever_arms.LINK_LEVER_ARMS` and the self pairs that can
touch (the others are proven apart); for any robot of the generic checker
(:class:`~shrink_sampler.ompl_adapter.motion_clearances.RobotClearances`) those its URDF gives,
and every self pair it checks. A query at t measures every link's clearance D_L to the world
and D_P of the self pairs, and certifies ``[t - r, t + r]`` with
``r = min(min_L (D_L - margin) / v_L, min_P (D_P - margin) / v_P)``. Below a floor, one
resolution step (``r < 1 / n`` with n OMPL's ``validSegmentCount``), or when a clearance is below
the margin, the state is checked by the validity checker instead and the walk moves to the
next resolution state. Without a ``lastValid`` argument the end state is queried first, as
OMPL does (a rejected extension usually fails there).

Soundness: every configuration on a certified stretch is free (not only sampled ones).
Let a query at t report D_L >= margin + r v_L for every link (the same for pairs), and let
|t' - t| <= r.

1. *Points move less than the clearance.* Going from q(t) to q(t') joint by joint, no point of
   link L moves more than ``sum_i lever[L, i] |t' - t| |delta_i| = |t' - t| v_L <= D_L - margin``
   (proof of the lever-arm bound in :mod:`~shrink_sampler.robot.lever_arms`, and for any URDF
   in :mod:`~shrink_sampler.robot.kinematic_chain`; the bound is on the URDF shapes, and
   pybullet's shapes lie inside them, see 3, or within the generic ``shape_allowance`` of them
   for grown hulls). So every point of L at q(t')
   is within D_L - margin of a point of L at q(t), whose distance to every box is at least the
   true distance D*_L of the two shapes: L at q(t') keeps a distance of at least
   ``D*_L - (D_L - margin)`` from every box. Two links of a pair: a joint moving both moves
   them rigidly together, every other joint moves one of them, so their points come closer by
   at most ``|t' - t| v_P``.
2. *pybullet's distance is the true one up to eps.* For convex shapes (the rooms' boxes and
   cylinders; the generic clearances refuse anything else) ``getClosestPoints`` is exact up to
   GJK's tolerance: measured below 1e-8 m for faces (``tests/test_certified_motion_validator.py``),
   so D*_L >= D_L - eps and the moved link stays at least ``margin - eps > 0`` away. A hull
   grown by its margin is measured from its grown surface: its distances are smaller, never larger.
3. *Shape margins.* pybullet keeps each box's and cylinder's 1 mm collision margin inside the
   declared shape, rounding its edges: its shapes lie inside the URDF's (so the lever arms
   bound their points too), and its distances exceed the URDF shapes' by at most
   ``2 (sqrt 3 - 1) 1 mm = 1.5 mm`` (corner to corner; measured: 1.46 mm box-box, 0.83 mm
   cylinder rim to box edge). The default margin, 5 mm as for the base carver, covers that
   and eps, so certified configurations are free for the URDF's shapes as well as for
   pybullet's, and float rounding of the interpolated states (1e-15 m) with room to spare.
4. *Links that do not move.* A link with v_L = 0 (no value of the motion moves it; the same
   for a pair with v_P = 0) is where it is at s1 for the whole motion, and s1 is valid (the
   contract of ``checkMotion``: OMPL's discrete check never checks s1 either), so its
   clearance bounds nothing and is not asked to exceed the margin (a fixed base standing on
   its table would otherwise force every state to a discrete check).
5. *Cover.* The walk returns True only when [0, 1] is the union of certified stretches and
   gaps between consecutive resolution states whose states the checker found free. So on a
   valid motion every resolution state OMPL would check is either certified free or checked
   exactly as OMPL checks it: whenever the discrete check says invalid, so does this one. On
   the certified stretches it is stronger: no configuration of them collides, where the
   discrete check can tunnel between two resolution states.

The endpoint cache. RRT* checks many motions that share an end: every rewiring motion starts
at the new state, and every motion ends at a vertex of the tree (or at the new state). A
query's clearances depend only on the configuration, so the validator keeps those of the
motions' end states (s1 and s2 as OMPL passes them, measured there and not at an interpolated
t = 0 or 1) in a bounded least-recently-used table, keyed by the configuration's exact bits:
together with the sampler's carved space the knowledge is three-valued (certainly colliding,
certainly free around a cached state, unknown). A value measured with cap c is exact below c
and a lower bound at c, so it serves any query with a cap up to c; a query with a larger cap
measures again. The world is static for the validator's life (it belongs to one scene); build
a new validator, or call :meth:`CertifiedMotionValidator.clear_cache`, when the world changes.

:class:`CertifiedMotionStatistics` reports the share of accepted motion length that was
certified (the rest was checked discretely) and how many queries the cache answered.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass, fields

import numpy as np

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.motion_clearances import MotionClearances
from shrink_sampler.robot.model import wrap_angle

__all__ = ["CertifiedMotionOptions", "CertifiedMotionStatistics", "CertifiedMotionValidator"]


@dataclass(frozen=True)
class CertifiedMotionOptions:
    """Options of :class:`CertifiedMotionValidator`.

    Attributes
    ----------
    margin : float
        Metres of every clearance kept back (module docstring, 3); > 0.
    max_cap : float
        Largest clearance asked of pybullet, metres: its query costs more the farther it
        looks (about 25 us at 0.1 m, 90 us at 3 m), and a motion rarely needs more.
    cache_size : int
        End states whose clearances are kept (module docstring); 0 keeps none.
    """

    margin: float = 0.005
    max_cap: float = 1.0
    cache_size: int = 20000

    def __post_init__(self) -> None:
        if not (self.margin > 0 and math.isfinite(self.margin)):
            raise ValueError(f"margin must be a positive number of metres, got {self.margin}")
        if not (self.max_cap > self.margin and math.isfinite(self.max_cap)):
            raise ValueError(f"max_cap must be a finite number of metres above the margin {self.margin}, "
                             f"got {self.max_cap}")
        if isinstance(self.cache_size, bool) or not isinstance(self.cache_size, int) or self.cache_size < 0:
            raise ValueError(f"cache_size must be an integer >= 0, got {self.cache_size!r}")


@dataclass
class CertifiedMotionStatistics:
    """What the certified checks cost and covered.

    Attributes
    ----------
    motions : int
        Calls of ``checkMotion``.
    clearance_queries : int
        States whose clearance was measured (one robot-vs-world ``getClosestPoints`` each).
    pair_queries : int
        Clearances of pairs of robot links asked for (each at most one ``getClosestPoints``
        call; the generic checker skips pairs whose boxes are far apart).
    state_checks : int
        States handed to the validity checker (low clearance).
    cache_hits : int
        Clearance queries of end states answered by the cache (not counted in ``clearance_queries``).
    accepted_length, certified_length : float
        OMPL-metric length of the motions found valid, and the part of it on certified stretches.
    """

    motions: int = 0
    clearance_queries: int = 0
    pair_queries: int = 0
    state_checks: int = 0
    cache_hits: int = 0
    accepted_length: float = 0.0
    certified_length: float = 0.0

    @property
    def pybullet_queries(self) -> int:
        """Clearance and pair queries plus state checks (each at least one pybullet query)."""
        return self.clearance_queries + self.pair_queries + self.state_checks

    @property
    def certified_share(self) -> float:
        """Certified part of the accepted motion length (nan before any accepted motion)."""
        return self.certified_length / self.accepted_length if self.accepted_length > 0 else math.nan

    def to_dict(self) -> dict[str, float]:
        out: dict[str, float] = {f.name: getattr(self, f.name) for f in fields(self)}
        out["pybullet_queries"] = self.pybullet_queries
        out["certified_share"] = self.certified_share
        return out


class CertifiedMotionValidator(ob.MotionValidator):
    """An ``ob.MotionValidator`` walking each motion by clearance certificates (module docstring).

    Parameters
    ----------
    space_information : ob.SpaceInformation
        Set this validator on it with ``setMotionValidator`` (then call ``setup`` again).
    clearances : MotionClearances
        The robot and world to measure: ``RoomsClearances(scene, checker)`` for the rooms robot,
        ``RobotClearances(si, validity_checker, chain)`` for any robot of the generic checker.
        States of low clearance go to its ``check``, so the checker's listeners hear of every
        collision found.
    options : CertifiedMotionOptions, optional
    """

    def __init__(self, space_information: ob.SpaceInformation, clearances: MotionClearances,
                 options: CertifiedMotionOptions | None = None) -> None:
        super().__init__(space_information)
        self.options = options or CertifiedMotionOptions()
        self._space = space_information.getStateSpace()
        self.clearances = clearances
        self._scratch_state = ob.State(self._space)
        self._scratch = self._scratch_state()  # the raw state pointer, as OMPL passes states
        self.statistics = CertifiedMotionStatistics()
        #: Whether the last rejected motion failed at its end state (checked first).
        self.end_state_collided = False
        #: configuration bits -> (cap, link clearances, pair clearances or None), oldest first.
        self._cache: OrderedDict[bytes, tuple[float, np.ndarray, np.ndarray | None]] = OrderedDict()

    def reset(self) -> None:
        """Zero the statistics (the cache stays: the world has not changed)."""
        self.statistics = CertifiedMotionStatistics()

    def clear_cache(self) -> None:
        """Forget every cached clearance (after the world changed)."""
        self._cache.clear()

    def checkMotion(self, s1, s2, *last_valid) -> bool:  # noqa: N802 (OMPL's name)
        valid, reached = self._walk(s1, s2, end_first=not last_valid)
        if not valid and last_valid:
            pair = last_valid[0]
            pair.second = reached
            if pair.first is not None:
                self._space.interpolate(s1, s2, reached, pair.first)
        return valid

    # -- the walk -----------------------------------------------------------------------------

    def _walk(self, s1, s2, end_first: bool) -> tuple[bool, float]:
        """(valid, t): t is where the free prefix [0, t] that the walk established ends."""
        stats = self.statistics
        stats.motions += 1
        self.end_state_collided = False
        model = self.clearances
        q1 = np.array(model.configuration(s1))
        delta = np.array(model.configuration(s2)) - q1
        delta[model.periodic] = wrap_angle(delta[model.periodic])
        speed = np.abs(delta)
        link_speed = model.link_levers @ speed
        pair_speed = model.pair_levers @ speed
        top_speed = float(max(link_speed.max(), pair_speed.max(initial=0.0)))
        link_moving, pair_moving = _moving(link_speed), _moving(pair_speed)
        n = max(int(self._space.validSegmentCount(s1, s2)), 1)
        step = 1.0 / n
        margin = self.options.margin

        cache, cache_size = self._cache, self.options.cache_size

        def radius(t: float, reach: float, end=None) -> float:
            """Certified half-width around q(t), or -1 for a state to check discretely.

            ``end``: the OMPL state at t (s1 or s2), measured itself and cached.
            """
            if end is None:
                self._space.interpolate(s1, s2, t, self._scratch)
                q = model.configuration(self._scratch)
            else:
                q = model.configuration(end)
            cap = min(self.options.max_cap, margin + top_speed * reach)
            key = np.asarray(q, dtype=float).tobytes() if end is not None and cache_size else None
            entry = cache.get(key) if key is not None else None
            if entry is not None and entry[0] >= cap:
                cache.move_to_end(key)
                stats.cache_hits += 1
                links, pairs, placed = entry[1], entry[2], False
            else:
                stats.clearance_queries += 1
                links, pairs, placed = model.link_clearances(q, cap), None, True
                entry = (cap, links, None)
            r = _half_width(links, link_moving, margin)
            if len(pair_speed) and r >= step:
                if pairs is None:
                    if not placed:
                        model.set_configuration(q)
                    stats.pair_queries += len(pair_speed)
                    pairs = model.pair_clearances(entry[0])
                    entry = (entry[0], links, pairs)
                r = min(r, _half_width(pairs, pair_moving, margin))
            if key is not None:
                cache[key] = entry
                cache.move_to_end(key)
                if len(cache) > cache_size:
                    cache.popitem(last=False)
            if r >= step:
                return r
            stats.state_checks += 1
            return -1.0 if model.check(q) else math.nan

        end_low = 1.0
        end_checked = False
        if end_first:
            r = radius(1.0, 1.0, s2)
            if math.isnan(r):
                self.end_state_collided = True
                return False, 0.0
            end_low, end_checked = (1.0 - r, False) if r > 0 else (1.0, True)
        r = radius(0.0, end_low, s1)
        # s1 is valid by OMPL's contract; a low-clearance start only means walking discretely.
        covered, guess = (r, r) if r > 0 else (0.0, 0.0)
        discrete = 0.0
        pending: list[tuple[float, float]] = []
        while covered < end_low:
            if guess >= step:
                t = min(covered + guess, end_low)
            else:  # the next resolution state not yet covered
                k = math.floor(covered * n) + 1
                if k / n <= covered:  # covered * n rounded down past a whole number
                    k += 1
                t = min(k / n, 1.0)
                if t == 1.0 and end_checked:
                    discrete += 1.0 - covered
                    break
            r = radius(t, max(t - covered, end_low - t), s2 if t == 1.0 else None)
            if math.isnan(r):
                return False, covered
            if r < 0:
                if guess < step:  # t is a resolution state: the gap before it holds none
                    discrete += t - covered
                    covered = t
                guess = 0.0
            elif t - r <= covered:
                covered, guess = t + r, r
            else:
                pending.append((t - r, t + r))
                guess = min(r, 0.5 * guess)
            pending.sort()
            while pending and pending[0][0] <= covered:
                covered = max(covered, pending.pop(0)[1])
        length = float(self._space.distance(s1, s2))
        stats.accepted_length += length
        stats.certified_length += length * max(0.0, 1.0 - discrete)
        return True, 1.0


def _moving(speed: np.ndarray) -> list[tuple[int, float]]:
    """(index, speed) of the entries that move (speed > 0), for :func:`_half_width`."""
    return [(i, v) for i, v in enumerate(speed.tolist()) if v > 0]


def _half_width(clearance: np.ndarray, moving: list[tuple[int, float]], margin: float) -> float:
    """min over moving entries of (clearance - margin) / speed; -inf when one of them is below the margin.

    An entry that does not move (speed 0: no value of the motion moves that link, or that pair
    relative to each other) keeps the distance it has at s1, which is valid: it bounds nothing.
    A loop over Python floats, not numpy: the arrays hold 3-8 entries and this runs for every
    certificate, where numpy's per-call overhead was a fifth of the planner's CPU time (the
    same IEEE divisions and minimum, so the same answers).
    """
    values = clearance.tolist()
    best = math.inf
    for i, speed in moving:
        spare = values[i] - margin
        if spare < 0:
            return -math.inf
        width = spare / speed
        if width < best:
            best = width
    return best
