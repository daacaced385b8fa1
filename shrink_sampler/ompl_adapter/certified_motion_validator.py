"""A motion check that proves stretches of a motion free with clearance queries, link by link.

OMPL's ``DiscreteMotionValidator`` checks the states of a motion one by one at the space's
resolution (0.04 in its metric). :class:`CertifiedMotionValidator` asks pybullet instead how
far each robot link is from the world at a state, and from that distance concludes that a
whole stretch of the motion around the state is free (a *certificate*), then asks again where
the stretch ends. Where the clearance is too small to cover one resolution step it checks the
states of that stretch one by one as OMPL does (with the validity checker, so the shrinking
sampler still learns every collision found).

The walk. A motion s1 -> s2 is ``q(t) = q1 + t * delta``, t in [0, 1], ``delta`` the
difference with angles taken the short way round (OMPL's SO(2) interpolation). The walk's
queries compute q(t) from q1 and delta; the states it checks one by one are OMPL's own
(``interpolate``), so they are the ones OMPL's discrete check would test. Link L moves at speed
``v_L = hypot(delta_x, delta_y) + sum_i lever[L, i] |delta_i|`` metres per unit of t at most (the
sum over the other values; a robot without a planar base has no hypot term), a pair of links
relative to each other at ``v_P`` (a planar slide moves both alike: no hypot term).
The robot and its world come in as :class:`~shrink_sampler.ompl_adapter.motion_clearances.MotionClearances`:
for the rooms robot (:class:`~shrink_sampler.ompl_adapter.motion_clearances.RoomsClearances`) the
lever arms of :data:`~shrink_sampler.robot.lever_arms.LINK_LEVER_ARMS` and the self pairs that can
touch (the others are proven apart); for any robot of the generic checker
(:class:`~shrink_sampler.ompl_adapter.motion_clearances.RobotClearances`) those its URDF gives,
and every self pair it checks.

Each moving link and each moving pair (an *entity* e, with clearance D_e and speed v_e) has a
certificate of its own: a clearance measured at t certifies e on ``[t - r_e, t + r_e]`` with
``r_e = (D_e - margin) / v_e``. The walk keeps, per entity, how far beyond the common free
prefix [0, covered] it is certified, and at the next query point asks only the entities whose
certificates end before the stretch ahead (one ``getClosestPoints`` per link, or one for the
whole robot when most links are asked). The base, slow under most motions, is asked once or
twice a motion; the hand, fast, at every step. Without a ``lastValid`` argument the end state
comes first, as in OMPL (a rejected extension usually fails there): it is checked by the
validity checker (a collision costs one check, a fraction of a clearance query) unless the cache
knows it, then measured, and its certificates cover each entity's last stretch. Where an asked
entity's certificate would not cover one resolution step (``r_e < 1 / n`` with n OMPL's
``validSegmentCount``), or its clearance is below the margin, the state is checked by the validity
checker instead and the walk moves on to the next resolution state.

Soundness: every configuration on a certified stretch is free (not only sampled ones).
Let a query at t report D_L >= margin + r v_L for every link (the same for pairs), and let
|t' - t| <= r.

1. *Points move less than the clearance.* Going from q(t) to q(t') joint by joint, no point of
   link L moves more than ``sum_i lever[L, i] |t' - t| |delta_i| = |t' - t| v_L <= D_L - margin``
   (proof of the lever-arm bound in :mod:`~shrink_sampler.robot.lever_arms`, and for any URDF
   in :mod:`~shrink_sampler.robot.kinematic_chain`; a planar base's x and y move together as one
   step, a slide by ``|t' - t| (delta_x, delta_y)`` that moves every point by exactly
   ``|t' - t| hypot(delta_x, delta_y)``, their lever arms being 1 for every link and 0 for every
   pair, which the validator checks; the bound is on the URDF shapes, and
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
5. *Cover.* A configuration collides only where some entity does (a link with the world, or
   a pair with itself; still entities stay as at s1, 4). The walk returns True only when [0, 1]
   is the union of gaps between consecutive resolution states whose states the checker found
   free and of stretches on which every moving entity is certified, each by certificates of its
   own (measured at different t, joined end to end, the last one possibly the end state's). So on a
   valid motion every resolution state OMPL would check is either certified free or checked
   exactly as OMPL checks it: whenever the discrete check says invalid, so does this one. On
   the certified stretches it is stronger: no configuration of them collides, where the
   discrete check can tunnel between two resolution states.

The endpoint cache. RRT* checks many motions that share an end: every rewiring motion starts
at the new state, and every motion ends at a vertex of the tree (or at the new state). A
query's clearances depend only on the configuration, so the validator keeps those of the
motions' end states (s1 and s2 as OMPL passes them, measured there and not at an interpolated
t = 0 or 1) in a bounded least-recently-used table, keyed by the configuration's values:
together with the sampler's carved space the knowledge is three-valued (certainly colliding,
certainly free around a cached state, unknown). A value measured with cap c is exact below c
and a lower bound at c, so it serves any query with a cap up to c; a query with a larger cap
measures again. The world is static for the validator's life (it belongs to one scene); build
a new validator, or call :meth:`CertifiedMotionValidator.clear_cache`, when the world changes.

What the sampler knows. A validator built with ``known_collision`` (a plain callable,
configurations (n, d) -> (n,) bool, True only where the robot certainly collides: the shrinking
sampler's ``is_carved``) asks it, once the end state is found free, about ``known_interior``
states evenly spaced along q(t) in one call, and rejects the motion at once when it knows one
of them (no clearance query; sound, since a known state collides). A colliding end state is
still found by the validity checker, whose listeners (the sampler) hear of it, so the rejected
iterations' split into new states and motions stays exact. It asks only without a
``lastValid`` argument (a free prefix needs the walk) and only while ``consult_knowledge`` is
set (:class:`~shrink_sampler.ompl_adapter.motion_validator.InstrumentedMotionValidator` sets it
for RRT*'s extensions only). It pays when the call is cheap next to the walks it saves: the
shrinking sampler's ``is_carved`` costs 0.2-0.4 ms a call whatever the batch, and on
``plan --seed 41 --goals 2 --iterations 1000`` it caught 85 of 1,712 extensions with a free end
state, about 10 clearance queries saved per catch, a net loss; so ``known_interior`` is 0 (never
ask) by default (``benchmarks/bench_glue.py --known-interior 8`` measures it). The walk
itself lives in :mod:`~shrink_sampler.ompl_adapter.certified_walk`.

The free-space memory. With ``free_space_memory`` set, every clearance of the whole robot the
walk measures is also kept by place
(:class:`~shrink_sampler.ompl_adapter.free_space_memory.FreeSpaceMemory`, for the validator's
life, so across a run's missions): at a configuration q that is no cached end state, a kept
certificate (q', D) bounds each entity's clearance below by ``D_e - B_e(q, q')``, B_e the
lever-arm bound of 1 from q' to q, with the same margin rule. An entity whose bound reaches the
cap the walk would ask needs no query; an end state whose moving entities all keep the margin
needs no check. It changes only how a stretch is certified, never what is valid. It is off by
default: on ``plan --goals 5`` it answered about 4 % of the clearances asked, too few to pay
for its lookups (docs/performance.md, "Free-space memory").

:class:`CertifiedMotionStatistics` reports the share of accepted motion length that was
certified (the rest was checked discretely) and how many queries the cache answered.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.certified_walk import EndpointCache, Levers, MotionWalk
from shrink_sampler.ompl_adapter.free_space_memory import FreeSpaceMemory
from shrink_sampler.ompl_adapter.motion_clearances import MotionClearances
from shrink_sampler.validation import require_bool, require_integer, require_number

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
    known_interior : int
        States along a motion asked of ``known_collision`` (if given) before the walk, in one
        call; 0 never asks (module docstring: with today's ``is_carved`` asking costs more than
        it saves).
    free_space_memory : bool
        Keep every whole-robot clearance measured as a certificate by place
        (:class:`~shrink_sampler.ompl_adapter.free_space_memory.FreeSpaceMemory`, module
        docstring), for the rest of the validator's life.
    memory_cell : float
        Side of the memory's grid cells on the base's (x, y), metres.
    memory_per_cell : int
        Certificates the memory keeps per cell, the oldest out first.
    """

    margin: float = 0.005
    max_cap: float = 1.0
    cache_size: int = 20000
    known_interior: int = 0
    free_space_memory: bool = False
    memory_cell: float = 0.5
    memory_per_cell: int = 16

    def __post_init__(self) -> None:
        require_number("margin (metres)", self.margin, positive=True)
        if not (self.max_cap > self.margin and math.isfinite(self.max_cap)):
            raise ConfigurationError(f"max_cap must be a finite number of metres above the margin {self.margin}, "
                                     f"got {self.max_cap}")
        require_integer("cache_size", self.cache_size, minimum=0)
        require_integer("known_interior", self.known_interior, minimum=0)
        require_bool("free_space_memory", self.free_space_memory)
        require_number("memory_cell (metres)", self.memory_cell, positive=True)
        require_integer("memory_per_cell", self.memory_per_cell, minimum=1)


@dataclass
class CertifiedMotionStatistics:
    """What the certified checks cost and covered.

    Attributes
    ----------
    motions : int
        Calls of ``checkMotion``.
    clearance_queries : int
        States whose links' clearances were measured all at once (one robot-vs-world
        ``getClosestPoints`` each).
    link_queries : int
        Clearances of single links measured (one ``getClosestPoints`` each): where the other
        links' certificates still cover the stretch ahead, only the links they do not are asked.
    pair_queries : int
        Clearances of pairs of robot links asked for (each at most one ``getClosestPoints``
        call; the generic checker skips pairs whose boxes are far apart).
    state_checks : int
        States handed to the validity checker (low clearance).
    cache_hits : int
        Clearance queries of end states answered by the cache (not counted in ``clearance_queries``).
    known_rejections : int
        Motions rejected by ``known_collision`` alone, with no pybullet query.
    memory_lookups : int
        Numpy lookups of the free-space memory (those its cells' best values allowed).
    memory_answers : int
        Link and pair clearances the memory answered instead of pybullet.
    memory_state_checks : int
        End states the memory proved free, not handed to the validity checker.
    accepted_length, certified_length : float
        OMPL-metric length of the motions found valid, and the part of it on certified stretches.
    """

    motions: int = 0
    clearance_queries: int = 0
    link_queries: int = 0
    pair_queries: int = 0
    state_checks: int = 0
    cache_hits: int = 0
    known_rejections: int = 0
    memory_lookups: int = 0
    memory_answers: int = 0
    memory_state_checks: int = 0
    accepted_length: float = 0.0
    certified_length: float = 0.0

    @property
    def pybullet_queries(self) -> int:
        """Clearance, link and pair queries plus state checks (each at least one pybullet query)."""
        return self.clearance_queries + self.link_queries + self.pair_queries + self.state_checks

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
    known_collision : callable ((n, d) array) -> (n,) bool, optional
        True only for configurations that certainly collide (a shrinking sampler's ``is_carved``);
        a motion with a free end state and a known state among ``options.known_interior`` along
        it is rejected without a clearance query (only where OMPL asks no free prefix: a free
        prefix needs the walk). None (uniform sampling) walks every motion.
    """

    def __init__(self, space_information: ob.SpaceInformation, clearances: MotionClearances,
                 options: CertifiedMotionOptions | None = None,
                 known_collision: Callable[[np.ndarray], np.ndarray] | None = None) -> None:
        super().__init__(space_information)
        self.known_collision = known_collision
        #: Whether the next motions consult ``known_collision`` (a caller that knows which motions
        #: are likely to fail, such as RRT*'s extension, can turn it off for the others).
        self.consult_knowledge = True
        self.options = options or CertifiedMotionOptions()
        self._space = space_information.getStateSpace()
        if clearances.translation is not None:
            i, j = clearances.translation
            for name, levers in (("link", clearances.link_levers), ("pair", clearances.pair_levers)):
                if not np.array_equal(levers[:, i], levers[:, j]):
                    raise ConfigurationError(f"the planar translation's two {name} lever arm columns {i} and {j} "
                                             f"differ: {levers[:, i].tolist()} and {levers[:, j].tolist()}")
        self.clearances = clearances
        self._levers = Levers(clearances)
        self._scratch_state = ob.State(self._space)
        self._scratch = self._scratch_state()  # the raw state pointer, as OMPL passes states
        self.statistics = CertifiedMotionStatistics()
        #: Whether the last rejected motion failed at its end state (checked first).
        self.end_state_collided = False
        #: The configurations of the last motion's s1 and s2 (lists, as ``clearances.configuration`` gives).
        self.last_configurations: tuple[list[float], list[float]] | None = None
        #: Whether the last rejected motion was rejected by ``known_collision`` alone.
        self.known_rejection = False
        #: End states' clearances (configuration values -> cap, link and pair clearances).
        self._cache = EndpointCache(self.options.cache_size)
        #: Clearance certificates by place (``options.free_space_memory``), or None.
        self.memory = (FreeSpaceMemory(clearances.link_levers, clearances.pair_levers, clearances.periodic,
                                       clearances.translation, self.options.memory_cell,
                                       self.options.memory_per_cell)
                       if self.options.free_space_memory else None)

    def reset(self) -> None:
        """Zero the statistics (the cache stays: the world has not changed)."""
        self.statistics = CertifiedMotionStatistics()

    def clear_cache(self) -> None:
        """Forget every cached clearance and remembered certificate (after the world changed)."""
        self._cache.clear()
        if self.memory is not None:
            self.memory.clear()

    def forget_near(self, center, radius: float) -> int:
        """Forget the cached end states and certificates a box put near ``center`` may touch; returns how many.

        After a box is added or moved to within ``radius`` of the floor point ``center`` (the
        robot's horizontal reach from its base axis plus the box's half-diagonal), a cached
        clearance at q may be too large only if the base (q[0], q[1]) stands within
        ``radius`` plus that entry's cap of ``center``: elsewhere every link stays farther than
        the cap from the box, and a value measured with cap c is exact only below c anyway.
        Removing a box only grows clearances, so the cached values stay lower bounds (sound)
        and need no call. The free-space memory drops its certificates by the same rule, with
        each certificate's largest link clearance for the cap; the count includes them.
        """
        cx, cy, radius = float(center[0]), float(center[1]), float(radius)
        # Keys are the configurations' values; entry[0] is the cap the clearance was measured with.
        dropped = self._cache.forget_where(lambda key, entry: math.hypot(key[0] - cx, key[1] - cy) < radius + entry[0])
        if self.memory is not None:  # the same rule, with each certificate's largest link clearance
            dropped += self.memory.forget_near(cx, cy, radius)
        return dropped

    def checkMotion(self, s1, s2, *last_valid) -> bool:  # noqa: N802 (OMPL's name)
        valid, reached = self._walk(s1, s2, end_first=not last_valid)
        if not valid and last_valid:
            pair = last_valid[0]
            pair.second = reached
            if pair.first is not None:
                self._space.interpolate(s1, s2, reached, pair.first)
        return valid

    def _walk(self, s1, s2, end_first: bool) -> tuple[bool, float]:
        """(valid, t): t is where the free prefix [0, t] that the walk established ends."""
        self.statistics.motions += 1
        walk = MotionWalk(self._space, self.clearances, self.options.margin, self.options.max_cap, self._cache,
                          self.statistics, s1, s2, self._scratch, self._levers, self.memory)
        valid, reached = walk.run(end_first, self.known_collision if self.consult_knowledge else None,
                                  self.options.known_interior)
        self.end_state_collided = walk.end_state_collided
        self.last_configurations = (walk.q1, walk.q2)
        self.known_rejection = walk.known_rejection
        if valid:
            return self._accepted(s1, s2, walk.discrete)
        return valid, reached

    def _accepted(self, s1, s2, discrete: float) -> tuple[bool, float]:
        """Count a valid motion, ``discrete`` of whose parameter range was checked state by state."""
        length = float(self._space.distance(s1, s2))
        self.statistics.accepted_length += length
        self.statistics.certified_length += length * max(0.0, 1.0 - discrete)
        return True, 1.0
