"""OMPL's discrete motion check, instrumented to say what each check was for in RRT*'s iteration.

OMPL keeps no count of RRT*'s rewires, and a rejected iteration looks the same from outside
whether its new state collided or the motion towards it did. This validator delegates every
check to ``ob.DiscreteMotionValidator`` (so answers are OMPL's own, bit for bit) and classifies
it by its place in the iteration, following ``RRTstar::solve`` in OMPL 1.7.0:

1. the first motion check of an iteration is the extension, nearest vertex -> new state; if it
   fails the iteration is rejected: its new state collided when the checker's first state check
   of that motion (``DiscreteMotionValidator`` checks the end state first) was a collision,
   otherwise a state on the way collided;
2. checks that *end* at the new state choose its parent among the neighbours;
3. checks that *start* at the new state are rewiring attempts. RRT* calls one only when the new
   state would lower the neighbour's cost, and with ``delayCC`` on (OMPL's default) the only
   neighbour whose validity is already known is the chosen parent, which is never rewired; so
   every successful check that starts at the new state changes one vertex's parent: a rewire.

The planner marks iteration boundaries through :meth:`begin_iteration` (its termination
condition is evaluated exactly once at the top of every loop pass). For RRT the counts of rule
2 and 3 stay 0; for planners with other loops (RRTConnect, PRM) only ``motion_checks`` means
anything.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

from shrink_sampler.collision.reports import CollisionReport
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionValidator
from shrink_sampler.ompl_adapter.state_space import state_to_list
from shrink_sampler.robot.model import link_group


@dataclass
class MotionCheckCounters:
    """What the motion checks of one mission were, see the module docstring.

    Attributes
    ----------
    motion_checks : int
        Every call of ``checkMotion``.
    extensions_rejected_state, extensions_rejected_motion : int
        Rejected extensions whose new state collided, or whose new state was free but a state
        on the way to it collided.
    parent_checks : int
        Checks of a neighbour -> new state motion while choosing the parent.
    rewire_checks, rewires : int
        Checks of a new state -> neighbour motion, and how many of them succeeded (each moved
        one existing vertex under the new state).
    rejected_state_groups : Counter
        For the rejected extensions whose new state collided: the robot link groups in contact
        (:func:`shrink_sampler.robot.model.link_group`), e.g. ``"arm"`` or ``"base+arm"``. A new
        state that the certified validator's ``known_collision`` rejected was never checked and
        counts in ``extensions_rejected_state`` only.
    """

    motion_checks: int = 0
    extensions_rejected_state: int = 0
    extensions_rejected_motion: int = 0
    parent_checks: int = 0
    rewire_checks: int = 0
    rewires: int = 0
    rejected_state_groups: Counter = field(default_factory=Counter)

    def to_dict(self) -> dict[str, int | dict[str, int]]:
        """The fields of :class:`~shrink_sampler.planning.mission_planner.MissionResult` they fill."""
        return {"motion_checks": self.motion_checks, "rewires": self.rewires, "rewire_checks": self.rewire_checks,
                "parent_checks": self.parent_checks, "rejected_invalid_state": self.extensions_rejected_state,
                "rejected_failed_motion": self.extensions_rejected_motion,
                "rejected_state_groups": dict(sorted(self.rejected_state_groups.items()))}


class InstrumentedMotionValidator(ob.MotionValidator):
    """``ob.DiscreteMotionValidator`` with the counts of :class:`MotionCheckCounters`.

    Parameters
    ----------
    space_information : ob.SpaceInformation
        Set this validator on it with ``setMotionValidator`` (then call ``setup`` again).
    state_checks : callable () -> int
        How many state checks the validity checker has made so far.
    last_reports : callable () -> list of CollisionReport
        The reports of the checker's last state check.
    certified : CertifiedMotionValidator or None
        Check motions with it instead of ``ob.DiscreteMotionValidator``; its
        ``end_state_collided`` then tells a rejected new state from a rejected motion, and it
        consults its ``known_collision`` on the extensions only (``consult_knowledge``).
    """

    def __init__(self, space_information: ob.SpaceInformation, state_checks: Callable[[], int],
                 last_reports: Callable[[], list[CollisionReport]],
                 certified: CertifiedMotionValidator | None = None) -> None:
        super().__init__(space_information)
        self._discrete = certified if certified is not None else ob.DiscreteMotionValidator(space_information)
        self._certified = certified
        self._state_checks = state_checks
        self._last_reports = last_reports
        self.counters = MotionCheckCounters()
        self._first_of_iteration = True
        self._new_state: list[float] | None = None

    def begin_iteration(self) -> None:
        """The planner starts a new loop pass: its next motion check is the extension."""
        self._first_of_iteration = True
        self._new_state = None

    def reset(self) -> None:
        """Zero the counters (a new mission), the certified validator's statistics too."""
        self.counters = MotionCheckCounters()
        if self._certified is not None:
            self._certified.reset()
        self.begin_iteration()

    def checkMotion(self, s1, s2, *last_valid) -> bool:  # noqa: N802 (OMPL's name)
        counters = self.counters
        counters.motion_checks += 1
        if self._certified is not None:
            self._certified.consult_knowledge = self._first_of_iteration
        if self._first_of_iteration:
            self._first_of_iteration = False
            checks_before = self._state_checks()
            valid = self._check(s1, s2, last_valid)
            if valid:
                self._new_state = self._configurations(s1, s2)[1]
            elif (self._certified.end_state_collided if self._certified is not None
                  else self._state_checks() - checks_before == 1):
                counters.extensions_rejected_state += 1
                # A state the knowledge rejected was not checked: no reports, no link groups.
                if self._certified is None or not self._certified.known_rejection:
                    groups = sorted({link_group(r.robot_link) for r in self._last_reports()},
                                    key=("base", "arm", "hand").index)
                    counters.rejected_state_groups["+".join(groups)] += 1
            else:
                counters.extensions_rejected_motion += 1
            return valid
        valid = self._check(s1, s2, last_valid)
        new_state = self._new_state
        if new_state is not None:
            q1, q2 = self._configurations(s1, s2)
            if q1 == new_state:
                counters.rewire_checks += 1
                counters.rewires += bool(valid)
            elif q2 == new_state:
                counters.parent_checks += 1
        return valid

    def _configurations(self, s1, s2) -> tuple[list[float], list[float]]:
        """The lists of s1 and s2 (the certified walk has made them already)."""
        if self._certified is not None and self._certified.last_configurations is not None:
            return self._certified.last_configurations
        return state_to_list(s1), state_to_list(s2)

    def _check(self, s1, s2, last_valid) -> bool:
        if last_valid:
            return self._discrete.checkMotion(s1, s2, last_valid[0])
        return self._discrete.checkMotion(s1, s2)
