"""Small helpers to build a pybullet scene as a user would: robots from URDFs, static boxes.

The scenarios use them to play the user of :class:`~shrink_sampler.collision.robot_checker.RobotCollisionChecker`;
nothing else in the package depends on them.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pybullet_data

from shrink_sampler.collision.pybullet_client import c_output_silenced, pybullet
from shrink_sampler.errors import ConfigurationError, FileFormatError

if TYPE_CHECKING:  # importing it loads pybullet, whose banner pybullet_client silences
    from pybullet_utils import bullet_client

__all__ = ["connect_client", "pybullet_data_path", "load_robot", "add_static_boxes", "inverse_kinematics"]


def connect_client() -> bullet_client.BulletClient:
    """A private DIRECT client as users usually hold one (a ``BulletClient``), connected quietly."""
    from pybullet_utils import bullet_client

    with c_output_silenced(1):
        return bullet_client.BulletClient(connection_mode=pybullet.DIRECT)


def pybullet_data_path() -> Path:
    """The folder of the URDFs shipped with pybullet (``pybullet_data``)."""
    return Path(pybullet_data.getDataPath())


def load_robot(client: bullet_client.BulletClient, urdf: str | Path, position: Sequence[float] = (0.0, 0.0, 0.0),
               yaw: float = 0.0, fixed_base: bool = True) -> int:
    """Load a URDF robot; returns its body id. Relative paths are taken in ``pybullet_data``."""
    path = Path(urdf)
    if not path.is_absolute():
        path = pybullet_data_path() / path
    if not path.is_file():
        raise ConfigurationError(f"robot URDF {path} does not exist")
    orientation = pybullet.getQuaternionFromEuler((0.0, 0.0, float(yaw)))
    try:
        return client.loadURDF(str(path), [float(v) for v in position], orientation, useFixedBase=bool(fixed_base))
    except pybullet.error as error:
        raise FileFormatError(f"pybullet could not load the robot URDF {path}: {error}") from None


def add_static_boxes(client: bullet_client.BulletClient, centers: np.ndarray, half_extents: np.ndarray,
                     rgba: Sequence[float] = (0.75, 0.6, 0.45, 1.0)) -> int:
    """All boxes as the links of one static body (one body: one broad-phase box per link).

    Parameters
    ----------
    centers, half_extents : (k, 3) float
        Axis-aligned boxes in world coordinates; k >= 1, half extents > 0.

    Returns
    -------
    int
        The body id; link -1 is box 0, link i is box i + 1.
    """
    centers = np.asarray(centers, dtype=float).reshape(-1, 3)
    half_extents = np.asarray(half_extents, dtype=float).reshape(-1, 3)
    if len(centers) == 0 or centers.shape != half_extents.shape:
        raise ConfigurationError(f"need k >= 1 centres and half extents of shape (k, 3), got {centers.shape}, "
                                 f"{half_extents.shape}")
    if not (np.isfinite(centers).all() and np.isfinite(half_extents).all() and (half_extents > 0).all()):
        raise ConfigurationError("box centres must be finite and half extents finite and positive")
    shapes = [client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=h.tolist()) for h in half_extents]
    visuals = [client.createVisualShape(pybullet.GEOM_BOX, halfExtents=h.tolist(), rgbaColor=list(rgba))
               for h in half_extents]
    rest = len(centers) - 1
    identity = [0.0, 0.0, 0.0, 1.0]
    return client.createMultiBody(
        baseMass=0.0, baseCollisionShapeIndex=shapes[0], baseVisualShapeIndex=visuals[0],
        basePosition=centers[0].tolist(),
        linkMasses=[0.0] * rest, linkCollisionShapeIndices=shapes[1:], linkVisualShapeIndices=visuals[1:],
        linkPositions=(centers[1:] - centers[0]).tolist(), linkOrientations=[identity] * rest,
        linkInertialFramePositions=[[0.0, 0.0, 0.0]] * rest, linkInertialFrameOrientations=[identity] * rest,
        linkParentIndices=[0] * rest, linkJointTypes=[pybullet.JOINT_FIXED] * rest,
        linkJointAxis=[[0.0, 0.0, 1.0]] * rest)


def inverse_kinematics(client: bullet_client.BulletClient, robot: int, link: int, position: Sequence[float],
                       euler: Sequence[float], rest: Sequence[float], lower: Sequence[float],
                       upper: Sequence[float], iterations: int = 200) -> np.ndarray:
    """pybullet's damped least-squares IK for one link's pose, from ``rest`` within the limits.

    The pose is the link frame's world ``position`` and its orientation as pybullet's Euler
    angles (roll, pitch, yaw about the fixed x, y, z axes).

    ``rest``, ``lower`` and ``upper`` have one value per movable joint (URDF order). pybullet
    starts from the robot's current joints, so they are set to ``rest`` first (the answer then
    depends on the arguments alone) and left there. Returns the movable joints' values; the
    caller checks how close the link gets (IK may not converge).
    """
    lower, upper, rest = (np.asarray(v, dtype=float) for v in (lower, upper, rest))
    movable = [j for j in range(client.getNumJoints(robot)) if client.getJointInfo(robot, j)[2] != pybullet.JOINT_FIXED]
    if not (len(rest) == len(lower) == len(upper) == len(movable)):
        raise ConfigurationError(f"rest, lower and upper need one value per movable joint ({len(movable)}), got "
                                 f"{len(rest)}, {len(lower)}, {len(upper)}")
    for joint, value in zip(movable, rest.tolist()):
        client.resetJointState(robot, joint, value)
    solution = client.calculateInverseKinematics(
        robot, int(link), [float(v) for v in position], pybullet.getQuaternionFromEuler([float(v) for v in euler]),
        lowerLimits=lower.tolist(), upperLimits=upper.tolist(), jointRanges=(upper - lower).tolist(),
        restPoses=rest.tolist(), maxNumIterations=int(iterations), residualThreshold=1e-5)
    return np.asarray(solution, dtype=float)
