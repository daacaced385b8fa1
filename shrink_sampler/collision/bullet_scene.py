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
import ctypes
import math
import os
import sys
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.model import JOINT_NAMES, ROBOT_LINK_NAMES, check_urdf, urdf_path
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


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers: printf output sits there, not yet in file descriptor 1."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered we could reach
        pass


@contextlib.contextmanager
def c_output_silenced(*descriptors: int) -> Iterator[None]:
    """Discard what C code writes to the file ``descriptors`` (1, 2) for the duration of the block.

    pybullet prints its build time when imported (on stdout when that is a terminal, else on
    stderr) and ``argv[0]=`` on connect, with printf; on stdout they would corrupt the
    ``--json`` document, and they say nothing a user needs. printf to a pipe only fills C's
    buffer, which would reach the pipe after the descriptor is restored: C's buffers are
    flushed on both sides of the redirection.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {}
    try:
        for descriptor in descriptors:
            saved[descriptor] = os.dup(descriptor)
    except OSError:  # no real stdout or stderr (e.g. a closed descriptor): nothing to protect
        pass
    _flush_c_stdio()
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for descriptor in saved:
            os.dup2(devnull, descriptor)
        yield
    finally:
        _flush_c_stdio()
        for descriptor, copy in saved.items():
            os.dup2(copy, descriptor)
            os.close(copy)
        os.close(devnull)


# pybullet's banner is no warning or error: nothing on stderr is lost by silencing it too.
with c_output_silenced(1, 2):
    import pybullet


def contact_point_fields(points: Sequence[tuple]) -> dict[str, np.ndarray]:
    """A :class:`CollisionReport`'s point fields from pybullet's closest-point tuples of (A = a
    robot link, B = what it touches): position on A (index 5), on B (6), signed distance (8)."""
    return {"points_on_obstacle": np.array([p[6] for p in points], dtype=float),
            "points_on_robot": np.array([p[5] for p in points], dtype=float),
            "distances": np.array([p[8] for p in points], dtype=float)}


def connect_direct() -> int:
    """Connect a private pybullet DIRECT client (never the global one) quietly; its client id.

    The id is what every pybullet function takes as ``physicsClientId``. The scene owns it
    rather than wrapping it in ``pybullet_utils.bullet_client.BulletClient``: that wrapper
    keeps the id only in a private attribute (``_client``), and its per-call
    ``functools.partial`` costs a few microseconds, which the collision check, called tens of
    thousands of times a mission, does not pay.
    """
    with c_output_silenced(1):
        client_id = pybullet.connect(pybullet.DIRECT)
    if client_id < 0:
        raise RuntimeError("pybullet could not start a DIRECT physics client")
    return client_id


@dataclass(frozen=True)
class CameraImage:
    """What :meth:`BulletScene.camera_image` saw.

    Attributes
    ----------
    rgb : (height, width, 3) uint8 array
    bodies : (height, width) int array
        The pybullet body id drawn in each pixel (``robot``, an id of ``robot_copies``, a box,
        ...), -1 where only the background is seen: how much of a robot is in view, e.g. to
        choose a camera that no wall hides it from.
    view_projection : (4, 4) float array
        World coordinates (homogeneous, metres) to the camera's clip coordinates.
    """

    rgb: np.ndarray
    bodies: np.ndarray
    view_projection: np.ndarray

    def pixels(self, points: Sequence[Sequence[float]] | np.ndarray) -> np.ndarray:
        """Where world points (n, 3) appear in the image: (n, 2) floats (column, row), from the top left."""
        xyz = np.asarray(points, dtype=float).reshape(-1, 3)
        clip = np.column_stack([xyz, np.ones(len(xyz))]) @ self.view_projection.T
        ndc = clip[:, :2] / clip[:, 3:4]
        height, width = self.bodies.shape
        return np.column_stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height])


def _checked_rgba(rgba: Sequence[float]) -> list[float]:
    colour = np.asarray(rgba, dtype=float)
    if colour.shape != (4,) or not ((colour >= 0.0) & (colour <= 1.0)).all():
        raise ValueError(f"a colour is 4 numbers (red, green, blue, alpha) in [0, 1], got {np.asarray(rgba).tolist()}")
    return colour.tolist()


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
        self._obstacles_body: int | None = None
        self._link_index = {name: j for j, name in self.link_names.items() if name in ROBOT_LINK_NAMES}
        self._link_slot = {self._link_index[name]: k for k, name in enumerate(ROBOT_LINK_NAMES)}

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

    def add_robot_copy(self, q: Sequence[float] | np.ndarray, rgba: Sequence[float] | None = None) -> int:
        """Add one more robot standing at configuration q, for pictures; returns its body id.

        The copy is only drawn: its collision filter is off, so :meth:`collisions` and
        :meth:`in_collision` answer exactly as without it. Its id is kept in ``robot_copies``.
        ``rgba`` paints every link of the copy in that colour (default: the URDF's colours).

        Raises
        ------
        ValueError
            When q is not 7 finite numbers in ``JOINT_NAMES`` order, or rgba not 4 numbers in [0, 1].
        """
        values = np.asarray(q, dtype=float)
        if values.shape != (len(JOINT_NAMES),) or not np.isfinite(values).all():
            raise ValueError(f"a robot copy needs a configuration of {len(JOINT_NAMES)} finite numbers "
                             f"({', '.join(JOINT_NAMES)}), got {np.asarray(q).tolist()}")
        colour = None if rgba is None else _checked_rgba(rgba)
        client_id = self._client_id
        body = pybullet.loadURDF(str(self.urdf), useFixedBase=True, physicsClientId=client_id)
        for link in range(-1, pybullet.getNumJoints(body, physicsClientId=client_id)):
            pybullet.setCollisionFilterGroupMask(body, link, 0, 0, physicsClientId=client_id)
            if colour is not None:
                pybullet.changeVisualShape(body, link, rgbaColor=colour, physicsClientId=client_id)
        # Same URDF as the scene's robot, so the same joint indices.
        pybullet.resetJointStatesMultiDof(body, self.joint_indices, targetValues=[[float(v)] for v in values],
                                          physicsClientId=client_id)
        self.robot_copies.append(body)
        return body

    def add_floor_line(self, points: Sequence[Sequence[float]] | np.ndarray, rgba: Sequence[float], *,
                       width: float = 0.05, height: float = 0.02) -> list[int]:
        """Draw a polyline on the floor, for pictures: one thin box per segment; their body ids.

        pybullet's software renderer draws no debug lines, so the line is made of boxes
        ``width`` wide and ``height`` tall lying on the floor. They have no collision shape:
        :meth:`collisions` answers exactly as without them.

        Parameters
        ----------
        points : (n, 2) array
            Floor points (x, y) in metres, n >= 2; repeated points are skipped.
        rgba : 4 numbers in [0, 1]

        Raises
        ------
        ValueError
            For points that are not (n >= 2, 2) finite numbers, a bad colour or size.
        """
        xy = np.asarray(points, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2 or not np.isfinite(xy).all():
            raise ValueError(f"a floor line needs (n >= 2, 2) finite points, got shape {xy.shape}")
        if not (width > 0 and height > 0 and math.isfinite(width) and math.isfinite(height)):
            raise ValueError(f"a floor line needs a positive width and height, got {width} and {height}")
        colour = _checked_rgba(rgba)
        client_id = self._client_id
        bodies = []
        for start, end in zip(xy[:-1], xy[1:]):
            length = float(np.hypot(*(end - start)))
            if length == 0.0:
                continue
            # Half a width longer at each end, so that consecutive segments meet without a notch.
            visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=[0.5 * (length + width), 0.5 * width,
                                                                                0.5 * height],
                                                rgbaColor=colour, physicsClientId=client_id)
            middle = 0.5 * (start + end)
            yaw = math.atan2(float(end[1] - start[1]), float(end[0] - start[0]))
            bodies.append(pybullet.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                basePosition=[float(middle[0]), float(middle[1]), 0.5 * height],
                baseOrientation=pybullet.getQuaternionFromEuler((0.0, 0.0, yaw)), physicsClientId=client_id))
        return bodies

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

    # -- clearances (the certified motion check's queries) ---------------------------------------

    def link_clearances(self, q, cap: float) -> np.ndarray:
        """Distance from each robot link to the nearest world box at q, at most ``cap``.

        Returns a (5,) float array in :data:`~shrink_sampler.robot.model.ROBOT_LINK_NAMES`
        order: pybullet's signed distance of each link's shape to the closest box (negative
        when they penetrate), or ``cap`` for a link farther than ``cap`` from every box. One
        ``getClosestPoints`` query of the whole robot against :attr:`obstacles_body`, which
        answers exactly as the boxes one by one (tested) at a fraction of the cost.
        """
        client_id = self._client_id
        self.set_configuration(q)
        out = np.full(len(self._link_slot), float(cap))
        slot = self._link_slot
        for point in pybullet.getClosestPoints(self.robot, self.obstacles_body, float(cap),
                                               physicsClientId=client_id):
            k = slot.get(point[3])
            if k is not None and point[8] < out[k]:
                out[k] = point[8]
        return out

    def link_pair_clearances(self, pairs: Sequence[tuple[str, str]], cap: float) -> np.ndarray:
        """Distance between the shapes of each pair of robot links at the current configuration.

        ``pairs`` names links of ``ROBOT_LINK_NAMES``; the configuration is the one the last
        :meth:`set_configuration` (or :meth:`link_clearances`) put the robot in. Returns a
        (len(pairs),) array, ``cap`` for a pair farther apart than ``cap``.
        """
        client_id = self._client_id
        robot = self.robot
        index = self._link_index
        out = np.full(len(pairs), float(cap))
        for k, (a, b) in enumerate(pairs):
            for point in pybullet.getClosestPoints(robot, robot, float(cap), index[a], index[b],
                                                   physicsClientId=client_id):
                if point[8] < out[k]:
                    out[k] = point[8]
        return out

    @property
    def obstacles_body(self) -> int:
        """Every world box again, as the links of one pybullet body, for :meth:`link_clearances`.

        Built on first use. Its collision filter is off, so ``performCollisionDetection`` (and
        so :meth:`collisions`) never sees it; ``getClosestPoints`` ignores filters.
        """
        if self._obstacles_body is None:
            client_id = self._client_id
            boxes = self.world.boxes
            shapes = [pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.5 * float(v) for v in box.size],
                                                    physicsClientId=client_id) for box in boxes]
            count = len(shapes)
            body = pybullet.createMultiBody(
                baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1, basePosition=[0.0, 0.0, 0.0],
                linkMasses=[0.0] * count, linkCollisionShapeIndices=shapes, linkVisualShapeIndices=[-1] * count,
                linkPositions=[[float(c) for c in box.center] for box in boxes],
                linkOrientations=[pybullet.getQuaternionFromEuler((0.0, 0.0, float(box.yaw))) for box in boxes],
                linkInertialFramePositions=[[0.0, 0.0, 0.0]] * count,
                linkInertialFrameOrientations=[[0.0, 0.0, 0.0, 1.0]] * count,
                linkParentIndices=[0] * count, linkJointTypes=[pybullet.JOINT_FIXED] * count,
                linkJointAxis=[[0.0, 0.0, 1.0]] * count, physicsClientId=client_id)
            for link in range(-1, count):
                pybullet.setCollisionFilterGroupMask(body, link, 0, 0, physicsClientId=client_id)
            self._obstacles_body = body
        return self._obstacles_body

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
            **contact_point_fields(points),
            footprint=footprint,
        )

    def render(self, width: int = 800, height: int = 600, *, target=None, distance: float | None = None,
               yaw: float = 20.0, pitch: float = -62.0) -> np.ndarray:
        """Picture of the scene from a virtual camera, (height, width, 3) uint8 RGB.

        Uses pybullet's software renderer, so it works without a display. The camera looks at
        ``target`` (default: the floor's centre) from ``distance`` metres (default: 0.9 x the
        floor's diagonal), turned by ``yaw`` and tilted by ``pitch`` degrees.
        """
        return self.camera_image(width, height, target=target, distance=distance, yaw=yaw, pitch=pitch).rgb

    def camera_image(self, width: int = 800, height: int = 600, *, target=None, distance: float | None = None,
                     yaw: float = 20.0, pitch: float = -62.0) -> CameraImage:
        """As :meth:`render`, with the body seen in each pixel and the camera that saw it."""
        xmin, xmax, ymin, ymax = self.world.bounds
        if target is None:
            target = (0.5 * (xmin + xmax), 0.5 * (ymin + ymax), 0.0)
        if distance is None:
            distance = 0.9 * math.hypot(xmax - xmin, ymax - ymin)
        view = pybullet.computeViewMatrixFromYawPitchRoll([float(v) for v in target], float(distance), float(yaw),
                                                          float(pitch), 0.0, 2)
        projection = pybullet.computeProjectionMatrixFOV(45.0, width / height, 0.05, 100.0)
        _, _, rgba, _, segmentation = pybullet.getCameraImage(width, height, view, projection,
                                                              renderer=pybullet.ER_TINY_RENDERER,
                                                              physicsClientId=self._client_id)
        # pybullet's matrices are column-major lists of 16.
        return CameraImage(rgb=np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3],
                           bodies=np.asarray(segmentation, dtype=np.int64).reshape(height, width),
                           view_projection=np.asarray(projection).reshape(4, 4).T @ np.asarray(view).reshape(4, 4).T)

    def close(self) -> None:
        """Disconnect the pybullet client (idempotent)."""
        self._disconnect()

    def __enter__(self) -> "BulletScene":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
