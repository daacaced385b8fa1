"""What the certified motion check measures: clearances and lever arms, for the rooms robot and for
any robot that :class:`~shrink_sampler.collision.robot_checker.RobotCollisionChecker` handles.

:class:`~shrink_sampler.ompl_adapter.certified_motion_validator.CertifiedMotionValidator` walks a
motion through one interface, :class:`MotionClearances`: per robot link (and per self-collision
pair of links) a clearance query with a cap, and a bound on how fast the link moves per unit of
each configuration value (its lever arms). Two implementations:

- :class:`RoomsClearances`: the mobile manipulator in the rooms (:class:`BulletScene`), with the
  lever arms of :mod:`shrink_sampler.robot.lever_arms` and its proof that only some self pairs
  can ever touch;
- :class:`RobotClearances`: any URDF robot (fixed or planar base; revolute, continuous and
  prismatic joints) in the user's pybullet client, with the lever arms that
  :class:`~shrink_sampler.robot.kinematic_chain.KinematicChain` reads from the URDF, and every
  self-collision pair the checker checks.

The generic one refuses non-convex shapes (pybullet measures a concave triangle mesh triangle
by triangle, with no bound proven here). pybullet grows each convex hull by its collision
margin (1 mm for URDF meshes): its distances are then at most the hulls' true ones, but the
grown hull's points may lie up to that margin farther from a joint's axis than the URDF mesh's
vertices that the lever arms bound. ``shape_allowance`` (1 cm, ten times that margin) is added to
every rotational lever arm to cover it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.real_layout import real_layout
from shrink_sampler.ompl_adapter.robot_validity_checker import RobotValidityChecker
from shrink_sampler.ompl_adapter.state_space import state_to_list
from shrink_sampler.ompl_adapter.validity_checker import PybulletValidityChecker
from shrink_sampler.robot.kinematic_chain import PLANAR_BASE_JOINTS, KinematicChain
from shrink_sampler.robot.lever_arms import LINK_LEVER_ARMS, SELF_COLLISION_PAIRS, pair_lever_arms
from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES, JOINT_NAMES

__all__ = ["MotionClearances", "RoomsClearances", "RobotClearances"]


class MotionClearances(Protocol):
    """What :class:`CertifiedMotionValidator` needs to know of a robot and its world.

    Attributes
    ----------
    link_levers : (L, n) float array
        Per robot link, per configuration value: metres that one unit of the value moves any
        point of the link, at most.
    pair_levers : (P, n) float array
        The same for the relative motion of each self-collision pair.
    periodic : (n,) bool array
        Configuration values that OMPL interpolates the short way round (SO(2) angles).
    translation : (int, int) or None
        The two configuration values of a planar base's x and y, if any: sliding the base by
        (dx, dy) moves every point by ``hypot(dx, dy)``, not ``|dx| + |dy|``, so the walk bounds
        the two together (their lever arms must be equal in every row: 1 for links, 0 for pairs).
    """

    link_levers: np.ndarray
    pair_levers: np.ndarray
    periodic: np.ndarray
    translation: tuple[int, int] | None

    def configuration(self, state) -> list[float]:
        """The n configuration values of an OMPL state."""

    def link_clearances(self, q, cap: float) -> np.ndarray:
        """(L,) distances of each link to the world at q, at most ``cap`` (negative: penetration)."""

    def some_link_clearances(self, q, links: Sequence[int], caps: Sequence[float]) -> list[float]:
        """The distances of some links (rows of ``link_levers``) to the world at q, each at most its
        cap; the robot is left at q."""

    def pair_clearances(self, cap: float) -> np.ndarray:
        """(P,) distances within each self pair, at the configuration of the last ``link_clearances``
        or ``set_configuration``."""

    def some_pair_clearances(self, pairs: Sequence[int], caps: Sequence[float]) -> list[float]:
        """The distances within some self pairs (rows of ``pair_levers``), each at most its cap
        (or more: a lower bound of the cap is all a cap promises), at the current configuration."""

    def set_configuration(self, q) -> None:
        """Put the robot at q (for ``pair_clearances`` after a cached ``link_clearances``)."""

    def check(self, q) -> bool:
        """The validity checker's verdict on q (its listeners hear of a collision)."""


class RoomsClearances:
    """The rooms robot: :meth:`BulletScene.link_clearances` and the lever arms proven for it.

    Parameters
    ----------
    scene : BulletScene
        The world and robot to measure (not owned).
    checker : PybulletValidityChecker
        Checks the states of low clearance, so its listeners hear of every collision found.
    """

    def __init__(self, scene: BulletScene, checker: PybulletValidityChecker) -> None:
        self._scene = scene
        self._checker = checker
        # The pairs not listed are proven apart over the joint limits (lever_arms.py).
        self._pairs = SELF_COLLISION_PAIRS if scene.options.self_collisions else ()
        self.link_levers = LINK_LEVER_ARMS
        self.pair_levers = (np.stack([pair_lever_arms(a, b) for a, b in self._pairs]) if self._pairs
                            else np.zeros((0, len(JOINT_NAMES))))
        self.periodic = np.isin(np.arange(len(JOINT_NAMES)), CONTINUOUS_JOINT_INDICES)
        self.translation = (JOINT_NAMES.index("base_x"), JOINT_NAMES.index("base_y"))

    def configuration(self, state) -> list[float]:
        return state_to_list(state)

    def link_clearances(self, q, cap: float) -> np.ndarray:
        return self._scene.link_clearances(q, cap)

    def some_link_clearances(self, q, links: Sequence[int], caps: Sequence[float]) -> list[float]:
        return self._scene.some_link_clearances(q, links, caps)

    def pair_clearances(self, cap: float) -> np.ndarray:
        return self._scene.link_pair_clearances(self._pairs, cap)

    def some_pair_clearances(self, pairs: Sequence[int], caps: Sequence[float]) -> list[float]:
        # One cap for the few pairs asked: each is its own query anyway.
        return self._scene.link_pair_clearances([self._pairs[k] for k in pairs], max(caps)).tolist()

    def set_configuration(self, q) -> None:
        self._scene.set_configuration(q)

    def check(self, q) -> bool:
        return self._checker.check_configuration(q)


class RobotClearances:
    """Any robot of the generic checker, with the lever arms its URDF gives.

    Parameters
    ----------
    space_information : ob.SpaceInformation
        Its state space, set up; the validity checker's mapping of reals to joints is used.
    validity : RobotValidityChecker
        The OMPL validity checker of the robot (states of low clearance go to its checker, so
        listeners hear of every collision found).
    chain : KinematicChain
        The same robot's chain, declared with the same joints in the same order (and the same
        planar base), e.g. ``KinematicChain.from_urdf(urdf, checker.joint_names, planar_base=...)``.
    shape_allowance : float
        Metres added to every rotational lever arm (module docstring).

    Raises
    ------
    ValueError
        When the chain does not declare the checker's joints, lacks geometry for a link the
        checker measures, or a shape is not convex.
    """

    def __init__(self, space_information: ob.SpaceInformation, validity: RobotValidityChecker,
                 chain: KinematicChain, shape_allowance: float = 0.01) -> None:
        checker = validity.checker
        planar = bool(checker.options.planar_base)
        expected = (list(PLANAR_BASE_JOINTS) if planar else []) + list(checker.joint_names)
        if list(chain.joint_names) != expected or chain.planar_base != planar:
            raise ValueError(f"the chain declares joints {list(chain.joint_names)} (planar base {chain.planar_base}); "
                             f"the checker's configuration is {expected} (planar base {planar})")
        if not (shape_allowance >= 0 and np.isfinite(shape_allowance)):
            raise ValueError(f"shape_allowance must be a finite number of metres >= 0, got {shape_allowance}")
        non_convex = checker.non_convex_links
        if non_convex:
            raise ValueError(f"certified motion checks need convex shapes; not convex: {non_convex}")
        names = [checker.link_names[link] for link in checker.geometry_links]
        missing = [name for name in names if name not in chain.geometry or not len(chain.geometry[name].points)]
        if missing:
            raise ValueError(f"the chain has no collision geometry for the links {missing}, which pybullet measures")
        self._validity = validity
        self._checker = checker
        rotational = np.array([chain.joints[name].kind in ("revolute", "continuous") or name == PLANAR_BASE_JOINTS[2]
                               for name in chain.joint_names])

        def allowed(levers: np.ndarray) -> np.ndarray:
            return levers + shape_allowance * ((levers > 0) & rotational)

        self.link_levers = np.stack([allowed(chain.lever_arms(name)) for name in names])
        pairs = [(checker.link_names[a], checker.link_names[b]) for a, b in checker.self_pairs]
        self.pair_levers = (np.stack([allowed(chain.pair_lever_arms(a, b)) for a, b in pairs]) if pairs
                            else np.zeros((0, chain.dimension)))
        layout = real_layout(space_information.getStateSpace())
        self.periodic = np.array([layout[i].periodic for i in validity.order], dtype=bool)
        self.translation = (0, 1) if planar else None

    def configuration(self, state) -> list[float]:
        return self._validity.configuration(state)

    def link_clearances(self, q, cap: float) -> np.ndarray:
        return self._checker.link_clearances(q, cap)

    def some_link_clearances(self, q, links: Sequence[int], caps: Sequence[float]) -> list[float]:
        return self._checker.some_link_clearances(q, links, caps)

    def pair_clearances(self, cap: float) -> np.ndarray:
        return self._checker.self_pair_clearances(cap)

    def some_pair_clearances(self, pairs: Sequence[int], caps: Sequence[float]) -> list[float]:
        return self._checker.some_self_pair_clearances(pairs, caps)

    def set_configuration(self, q) -> None:
        self._checker.set_configuration(q)

    def check(self, q: Sequence[float]) -> bool:
        return self._checker.is_valid(q)
