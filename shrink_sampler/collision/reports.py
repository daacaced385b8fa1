"""What the collision checker tells the sample space about one collision (pure data).

The checker (pybullet) produces these; the carving code (numpy) consumes them. Neither side
needs to know the other's library.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

#: Robot link whose collisions the 2-D base region can learn from.
BASE_LINK = "base_link"


@dataclass(frozen=True)
class ObstacleFootprint:
    """An obstacle box as seen from above, for carving its whole footprint.

    Attributes
    ----------
    center : (2,) float
        Box centre on the floor plane.
    half_extents : (2,) float
        Half the box's size along its own x and y axes.
    yaw : float
        Rotation of the box about the vertical axis.
    z_range : (2,) float
        Lowest and highest point of the box.
    """

    center: tuple[float, float]
    half_extents: tuple[float, float]
    yaw: float
    z_range: tuple[float, float]

    @classmethod
    def of_box(cls, box) -> ObstacleFootprint:
        """The footprint of a world box (anything with ``center``, ``size``, ``yaw``, ``z_min``, ``z_max``)."""
        return cls(center=(float(box.center[0]), float(box.center[1])),
                   half_extents=(0.5 * float(box.size[0]), 0.5 * float(box.size[1])), yaw=float(box.yaw),
                   z_range=(float(box.z_min), float(box.z_max)))


@dataclass(frozen=True)
class CollisionReport:
    """One robot link penetrating one obstacle (or another robot link) in one configuration.

    Attributes
    ----------
    configuration : (7,) float
        The configuration q that was checked.
    robot_link : str
        URDF name of the robot link in contact.
    obstacle : str
        Name of what was hit: ``"box:<index>"`` for the world's boxes (index into
        ``World.boxes``) or ``"self:<link>"`` for another link of the robot.
    points_on_obstacle : (k, 3) float
        Contact points on the obstacle's surface, world coordinates.
    points_on_robot : (k, 3) float
        The matching points on the robot link.
    distances : (k,) float
        Signed distances (negative: penetration depth).
    footprint : ObstacleFootprint or None
        The obstacle's box from pybullet's collision shape data; None for self-collisions.
    """

    configuration: np.ndarray
    robot_link: str
    obstacle: str
    points_on_obstacle: np.ndarray
    points_on_robot: np.ndarray
    distances: np.ndarray
    footprint: ObstacleFootprint | None = field(default=None)

    @property
    def is_self_collision(self) -> bool:
        return self.obstacle.startswith("self:")

    @property
    def is_base_collision(self) -> bool:
        return self.robot_link == BASE_LINK and not self.is_self_collision


@dataclass(frozen=True)
class RobotCollisionReport(CollisionReport):
    """A collision found by the checker for any robot (:mod:`shrink_sampler.collision.robot_checker`).

    ``configuration`` holds that checker's declared joint values (as many as it declares);
    ``obstacle`` is ``"body:<body id>:<link index>"`` for an obstacle and ``"self:<link name>"``
    for another link of the robot; ``footprint`` is None.

    Attributes
    ----------
    obstacle_body : int
        pybullet body id of what was hit (the robot's own id for a self-collision).
    obstacle_link : int
        pybullet link index within that body (-1: its base).
    obstacle_link_name : str
        That link's name (the URDF link name for a self-collision).
    convex : bool
        Every collision shape of both links is convex in pybullet (primitives, convex-hull
        meshes), so each point's depth is that of a pair of convex shapes.
    """

    obstacle_body: int = -1
    obstacle_link: int = -1
    obstacle_link_name: str = ""
    convex: bool = False

    @property
    def penetration_depth(self) -> float:
        """Deepest penetration among the points (metres, > 0 for a collision)."""
        return float(-np.min(self.distances))
