"""OMPL's view of the pybullet scene: a StateValidityChecker that reports its collisions.

Every collision found is handed, as :class:`CollisionReport` objects, to the listeners
registered with :meth:`PybulletValidityChecker.add_collision_listener`; the shrinking sampler's
knowledge is one such listener. The checker itself keeps only counters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.collision.reports import CollisionReport
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.state_space import state_to_list

CollisionListener = Callable[[list[CollisionReport]], None]


@dataclass
class CollisionCounters:
    """How many configurations were checked and what kind of collision each one had.

    A configuration counts once in ``collisions`` however many links touch; it counts in
    ``base_collisions`` when the base touches a world box, in ``arm_collisions`` when any other
    link touches a world box, and in ``self_collisions`` when two robot links touch, so one
    configuration can count in several of these.
    """

    checks: int = 0
    collisions: int = 0
    base_collisions: int = 0
    arm_collisions: int = 0
    self_collisions: int = 0

    def copy(self) -> CollisionCounters:
        return CollisionCounters(**{f.name: getattr(self, f.name) for f in fields(self)})

    def since(self, earlier: CollisionCounters) -> CollisionCounters:
        """Counts accumulated after the snapshot ``earlier``."""
        return CollisionCounters(**{f.name: getattr(self, f.name) - getattr(earlier, f.name) for f in fields(self)})


class PybulletValidityChecker(ob.StateValidityChecker):
    """``isValid(state)`` is True when the robot at ``state`` touches nothing.

    Parameters
    ----------
    space_information : ob.SpaceInformation
    scene : BulletScene
        The world and robot; the checker does not own it (close it yourself).
    """

    def __init__(self, space_information: ob.SpaceInformation, scene: BulletScene) -> None:
        super().__init__(space_information)
        self.scene = scene
        self.counters = CollisionCounters()
        self.last_reports: list[CollisionReport] = []
        self._listeners: list[CollisionListener] = []

    def add_collision_listener(self, listener: CollisionListener) -> None:
        """Call ``listener(reports)`` after every check that found a collision."""
        self._listeners.append(listener)

    def remove_collision_listener(self, listener: CollisionListener) -> None:
        self._listeners.remove(listener)

    def isValid(self, state) -> bool:  # noqa: N802 (OMPL's name)
        return self.check_configuration(state_to_list(state))

    def check_configuration(self, q) -> bool:
        """Same as :meth:`isValid` for a configuration of 7 numbers (array or list)."""
        reports = self.scene.collisions(q)
        counters = self.counters
        counters.checks += 1
        self.last_reports = reports
        if not reports:
            return True
        counters.collisions += 1
        if any(r.is_base_collision for r in reports):
            counters.base_collisions += 1
        if any(not r.is_self_collision and not r.is_base_collision for r in reports):
            counters.arm_collisions += 1
        if any(r.is_self_collision for r in reports):
            counters.self_collisions += 1
        for listener in self._listeners:
            listener(reports)
        return False
