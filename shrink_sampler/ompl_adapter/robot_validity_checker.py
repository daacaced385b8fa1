"""OMPL's side of the checker for any robot: a StateValidityChecker over any state space.

A state's reals (``space.copyToReals`` order) are mapped to the checker's declared joint order,
and :meth:`RobotCollisionChecker.is_valid` decides (its listeners hear every collision).
"""

from __future__ import annotations

from collections.abc import Sequence

from shrink_sampler.collision.robot_checker import RobotCollisionChecker
from shrink_sampler.ompl_adapter.bindings import ob, ou

__all__ = ["RobotValidityChecker"]


class RobotValidityChecker(ob.StateValidityChecker):
    """``isValid(state)`` is True when the robot at ``state`` touches nothing.

    Parameters
    ----------
    space_information : ob.SpaceInformation
        Its state space must be set up (``copyToReals`` needs its layout).
    checker : RobotCollisionChecker
    reals : sequence of int, optional
        For each declared joint of ``checker`` (in its order), the position of its value in the
        state's reals; default the identity (the reals are the joints, in order).
    """

    def __init__(self, space_information: ob.SpaceInformation, checker: RobotCollisionChecker,
                 reals: Sequence[int] | None = None) -> None:
        super().__init__(space_information)
        self.checker = checker
        self.space = space_information.getStateSpace()
        self._reals = ou.vectorDouble()
        probe = self.space.allocState()
        self.space.copyToReals(self._reals, probe)
        self.space.freeState(probe)
        count = len(self._reals)
        order = list(range(checker.dimension)) if reals is None else [int(i) for i in reals]
        if len(order) != checker.dimension:
            raise ValueError(f"reals must name {checker.dimension} positions (one per declared joint), got {len(order)}")
        bad = [i for i in order if not 0 <= i < count]
        if bad:
            raise ValueError(f"reals {bad} are outside the state's {count} reals")
        self.order = order

    def configuration(self, state) -> list[float]:
        """The declared joint values of an OMPL state."""
        self.space.copyToReals(self._reals, state)
        reals = self._reals
        return [reals[i] for i in self.order]

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL's name)
        return self.checker.is_valid(self.configuration(state))
