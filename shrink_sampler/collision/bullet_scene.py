"""The world and the robot in a private pybullet DIRECT client, checked one configuration at a time.

Collision rule: a configuration collides when a robot link penetrates a world box
(signed distance < 0) or two robot links that are not neighbours in the chain penetrate each
other. The floor is not a collision body, so standing on it never counts. Links joined only
through geometry-less dummy links (the planar base joints) count as neighbours.

Why two passes: ``performCollisionDetection`` reuses bullet's persistent contact manifolds, so
a point cached from an earlier, nearby query can survive into the next one. It is the cheap
broad test (about 30 us). Only when it reports a penetration are the suspect pairs measured
again with ``getClosestPoints``, which starts from scratch; that second answer is final. A
result therefore never depends on what was asked before.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet

from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.model import JOINT_NAMES, check_urdf, urdf_path
from shrink_sampler.world import World

_WALL_RGBA = {"wall": (0.75, 0.72, 0.65, 1.0), "perimeter": (0.55, 0.55, 0.6, 1.0),
              "lintel": (0.85, 0.45, 0.3, 1.0)}


@dataclass(frozen=True)
class BulletSceneOptions:
    """Options of :class:`BulletScene`.

    Attributes
    ----------
    urdf : Path or None
        Robot description; None means the packaged ``mobile_manipulator.urdf``.
    self_collisions : bool
        Whether non-neighbouring robot links may collide with each other.
    visual_floor : bool
        Add a floor that is only drawn, never collided with (for renders).
    """

    urdf: Path | None = None
    self_collisions: bool = True
    visual_floor: bool = False


@contextlib.contextmanager
def _c_stdout_silenced() -> Iterator[None]:
    """Discard what C code prints to stdout for the duration of the block.

    pybullet's connect prints ``argv[0]=`` with printf; on stdout it would corrupt the
    ``--json`` document, and it says nothing a user needs.
    """
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no real stdout (e.g. a closed descriptor): nothing to protect
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def connect_direct() -> int:
    """Connect a private pybullet DIRECT client (never the global one) quietly; its client id.

    The id is what every pybullet function takes as ``physicsClientId``. The scene owns it
    rather than wrapping it in ``pybullet_utils.bullet_client.BulletClient``: that wrapper
    keeps the id only in a private attribute (``_client``), and its per-call
    ``functools.partial`` costs a few microseconds, which the collision check, called tens of
    thousands of times a mission, does not pay.
    """
    with _c_stdout_silenced():
        client_id = pybullet.connect(pybullet.DIRECT)
    if client_id < 0:
        raise RuntimeError("pybullet could not start a DIRECT physics client")
    return client_id


def _disconnect(client_id: int) -> None:
    try:
        pybullet.disconnect(physicsClientId=client_id)
    except pybullet.error:  # already gone
        pass


class BulletScene:
    """A world's boxes and the robot in a pybullet DIRECT client of their own.

    Parameters
    ----------
    world : World
        The boxes to load, each as a static body.
    options : BulletSceneOptions, optional
    """

    def __init__(self, world: World, options: BulletSceneOptions | None = None) -> None:
        self.world = world
        self.options = options or BulletSceneOptions()
        urdf = Path(self.options.urdf) if self.options.urdf is not None else urdf_path()
        check_urdf(urdf)
        self.urdf = urdf  # pybullet's own message for a broken file is "Cannot load URDF file."
        self._client_id = connect_direct()
        # Disconnects on close(), or when the scene is collected (also half-built, after an
        # error below), or at interpreter exit, whichever comes first.
        self._disconnect = weakref.finalize(self, _disconnect, self._client_id)
        self.box_body_ids: list[int] = []
        self._body_to_box: dict[int, int] = {}
        self._footprints: dict[int, ObstacleFootprint] = {}
        for index, box in enumerate(world.boxes):
            body = self._add_box(box)
            self.box_body_ids.append(body)
            self._body_to_box[body] = index
        if self.options.visual_floor:
            self._add_visual_floor()

        flags = pybullet.URDF_USE_SELF_COLLISION if self.options.self_collisions else 0
        try:
            self.robot = pybullet.loadURDF(str(urdf), useFixedBase=True, flags=flags,
                                           physicsClientId=self._client_id)
        except pybullet.error as error:
            raise ValueError(f"pybullet could not load the robot URDF {urdf}: {error}") from None
        self._map_robot_joints()
        self._filter_neighbour_links()
        self.robot_copies: list[int] = []

    @property
    def client_id(self) -> int:
        """The scene's pybullet client: pass it as ``physicsClientId`` to query the scene directly."""
        return self._client_id

    # -- construction -------------------------------------------------------------------------

    def _add_box(self, box) -> int:
        client_id = self._client_id
        half = [0.5 * float(s) for s in box.size]
        orientation = pybullet.getQuaternionFromEuler((0.0, 0.0, float(box.yaw)))
        collision = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half, physicsClientId=client_id)
        visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half,
                                            rgbaColor=_WALL_RGBA.get(box.kind, (0.7, 0.7, 0.7, 1)),
                                            physicsClientId=client_id)
        body = pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=collision,
                                        baseVisualShapeIndex=visual,
                                        basePosition=[float(c) for c in box.center],
                                        baseOrientation=orientation, physicsClientId=client_id)
        # The footprint comes from pybullet's own shape data, so carving sees exactly the
        # geometry that collision checking sees.
        shape = pybullet.getCollisionShapeData(body, -1, physicsClientId=client_id)[0]
        dims = shape[3]
        position, orientation = pybullet.getBasePositionAndOrientation(body, physicsClientId=client_id)
        roll, pitch, yaw = pybullet.getEulerFromQuaternion(orientation)
        if abs(roll) > 1e-9 or abs(pitch) > 1e-9:
            return body  # a tilted box has no rectangular footprint to carve
        self._footprints[body] = ObstacleFootprint(
            center=(position[0], position[1]),
            half_extents=(0.5 * dims[0], 0.5 * dims[1]),
            yaw=yaw,
            z_range=(position[2] - 0.5 * dims[2], position[2] + 0.5 * dims[2]),
        )
        return body

    def _add_visual_floor(self) -> None:
        xmin, xmax, ymin, ymax = self.world.bounds
        half = [0.5 * (xmax - xmin) + 0.5, 0.5 * (ymax - ymin) + 0.5, 0.005]
        visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=(0.93, 0.93, 0.9, 1.0),
                                            physicsClientId=self._client_id)
        pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                                 basePosition=[0.5 * (xmin + xmax), 0.5 * (ymin + ymax), -0.005],
                                 physicsClientId=self._client_id)

    def _map_robot_joints(self) -> None:
        client_id = self._client_id
        by_name: dict[str, int] = {}
        self.link_names: dict[int, str] = {-1: pybullet.getBodyInfo(self.robot, physicsClientId=client_id)[0].decode()}
        self._parent_of: dict[int, int] = {}
        for j in range(pybullet.getNumJoints(self.robot, physicsClientId=client_id)):
            info = pybullet.getJointInfo(self.robot, j, physicsClientId=client_id)
            by_name[info[1].decode()] = j
            self.link_names[j] = info[12].decode()
            self._parent_of[j] = info[16]
        missing = [name for name in JOINT_NAMES if name not in by_name]
        if missing:
            raise ValueError(f"robot URDF lacks the joints {missing}")
        self.joint_indices = [by_name[name] for name in JOINT_NAMES]

    def _has_geometry(self, link: int) -> bool:
        return len(pybullet.getCollisionShapeData(self.robot, link, physicsClientId=self._client_id)) > 0

    def _filter_neighbour_links(self) -> None:
        """Switch off self-collision between links that are neighbours through dummy links."""
        self.geometry_links = [link for link in self.link_names if self._has_geometry(link)]
        self.neighbour_pairs: set[tuple[int, int]] = set()
        for link in self.geometry_links:
            parent = self._parent_of.get(link, -1)
            while parent != -1 and not self._has_geometry(parent):
                parent = self._parent_of.get(parent, -1)
            if parent in self.geometry_links or (parent == -1 and self._has_geometry(-1)):
                self.neighbour_pairs.add((min(link, parent), max(link, parent)))
        for a, b in self.neighbour_pairs:
            pybullet.setCollisionFilterPair(self.robot, self.robot, a, b, 0, physicsClientId=self._client_id)

    # -- queries ------------------------------------------------------------------------------

    def set_configuration(self, q) -> None:
        """Put the robot at q, 7 numbers in ``JOINT_NAMES`` order (no validation: the hot path)."""
        pybullet.resetJointStatesMultiDof(self.robot, self.joint_indices,
                                          targetValues=[[float(v)] for v in q],
                                          physicsClientId=self._client_id)

    def add_robot_copy(self, q: Sequence[float] | np.ndarray) -> int:
        """Add one more robot standing at configuration q, for pictures; returns its body id.

        The copy is only drawn: its collision filter is off, so :meth:`collisions` and
        :meth:`in_collision` answer exactly as without it. Its id is kept in ``robot_copies``.

        Raises
        ------
        ValueError
            When q is not 7 finite numbers in ``JOINT_NAMES`` order.
        """
        values = np.asarray(q, dtype=float)
        if values.shape != (len(JOINT_NAMES),) or not np.isfinite(values).all():
            raise ValueError(f"a robot copy needs a configuration of {len(JOINT_NAMES)} finite numbers "
                             f"({', '.join(JOINT_NAMES)}), got {np.asarray(q).tolist()}")
        client_id = self._client_id
        body = pybullet.loadURDF(str(self.urdf), useFixedBase=True, physicsClientId=client_id)
        for link in range(-1, pybullet.getNumJoints(body, physicsClientId=client_id)):
            pybullet.setCollisionFilterGroupMask(body, link, 0, 0, physicsClientId=client_id)
        # Same URDF as the scene's robot, so the same joint indices.
        pybullet.resetJointStatesMultiDof(body, self.joint_indices, targetValues=[[float(v)] for v in values],
                                          physicsClientId=client_id)
        self.robot_copies.append(body)
        return body

    def collisions(self, q) -> list[CollisionReport]:
        """Every penetrating (robot link, obstacle) pair at configuration q (7 numbers).

        Returns an empty list for a collision-free configuration.
        """
        client_id = self._client_id
        robot = self.robot
        self.set_configuration(q)
        pybullet.performCollisionDetection(physicsClientId=client_id)
        contacts = pybullet.getContactPoints(bodyA=robot, physicsClientId=client_id)
        if not contacts:
            return []
        suspects = {(c[1], c[2], c[3], c[4]) for c in contacts if c[8] < 0.0}
        if not suspects:
            return []
        reports = []
        for body_a, body_b, link_a, link_b in sorted(suspects):
            # Self contacts are listed twice (A-B and B-A); keep one.
            if body_b == robot and link_b < link_a:
                continue
            points = [p for p in pybullet.getClosestPoints(body_a, body_b, 0.0, link_a, link_b,
                                                           physicsClientId=client_id) if p[8] < 0.0]
            if points:
                reports.append(self._report(q, body_b, link_a, link_b, points))
        return reports

    def in_collision(self, q: np.ndarray) -> bool:
        """True when q (7,) collides; cheaper than :meth:`collisions` on free configurations."""
        return bool(self.collisions(q))

    def _report(self, q, body_b, link_a, link_b, points) -> CollisionReport:
        if body_b == self.robot:
            obstacle = f"self:{self.link_names[link_b]}"
            footprint = None
        else:
            obstacle = f"box:{self._body_to_box[body_b]}"
            footprint = self._footprints.get(body_b)
        return CollisionReport(
            configuration=np.array(q, dtype=float),
            robot_link=self.link_names[link_a],
            obstacle=obstacle,
            points_on_obstacle=np.array([p[6] for p in points], dtype=float),
            points_on_robot=np.array([p[5] for p in points], dtype=float),
            distances=np.array([p[8] for p in points], dtype=float),
            footprint=footprint,
        )

    def render(self, width: int = 800, height: int = 600, *, target=None, distance: float | None = None,
               yaw: float = 20.0, pitch: float = -62.0) -> np.ndarray:
        """Picture of the scene from a virtual camera, (height, width, 3) uint8 RGB.

        Uses pybullet's software renderer, so it works without a display.
        """
        xmin, xmax, ymin, ymax = self.world.bounds
        if target is None:
            target = (0.5 * (xmin + xmax), 0.5 * (ymin + ymax), 0.0)
        if distance is None:
            distance = 0.9 * math.hypot(xmax - xmin, ymax - ymin)
        view = pybullet.computeViewMatrixFromYawPitchRoll(target, distance, yaw, pitch, 0.0, 2)
        projection = pybullet.computeProjectionMatrixFOV(45.0, width / height, 0.05, 100.0)
        _, _, rgba, _, _ = pybullet.getCameraImage(width, height, view, projection,
                                                   renderer=pybullet.ER_TINY_RENDERER, physicsClientId=self._client_id)
        return np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        self._disconnect()

    def __enter__(self) -> "BulletScene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
