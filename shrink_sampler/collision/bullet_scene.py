"""The world and the robot in a private pybullet DIRECT client, checked one configuration at a time.

The checking is one use of :class:`~shrink_sampler.collision.robot_checker.RobotCollisionChecker`
(the checker for any URDF robot): the scene loads the world's boxes and the packaged robot
into a client of its own, declares the robot's joints in ``JOINT_NAMES`` order, and turns the
checker's reports into the rooms' own (``"box:<index>"`` and the box's footprint, which the
base carver needs).

Collision rule (the checker's): a configuration collides when a robot link penetrates a world
box (signed distance < 0) or two robot links that are not neighbours in the chain penetrate
each other. The floor is not a collision body, so standing on it never counts. Links joined
only through geometry-less dummy links (the planar base joints) count as neighbours.

Broad phase: the checker's ``"contacts"`` one (``performCollisionDetection``, cheaper on a free
configuration than the link boxes; docs/performance.md has the timings), which is sound here
because the scene loads the robot with ``URDF_USE_SELF_COLLISION`` and every robot link with
geometry has mass; each suspect pair is then measured from scratch with ``getClosestPoints``,
so a result never depends on what was asked before.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shrink_sampler.collision.pybullet_client import closest_distance, connect_direct, pybullet
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.robot.model import JOINT_NAMES, ROBOT_LINK_NAMES, check_urdf, urdf_path
from shrink_sampler.world import World
from shrink_sampler.world.edits import WorldDifference, world_difference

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
        raise ConfigurationError(f"a colour is 4 numbers (red, green, blue, alpha) in [0, 1], got "
                                 f"{np.asarray(rgba).tolist()}")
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
            raise FileFormatError(f"pybullet could not load the robot URDF {urdf}: {error}") from None
        joints = {pybullet.getJointInfo(self.robot, j, physicsClientId=self._client_id)[1].decode()
                  for j in range(pybullet.getNumJoints(self.robot, physicsClientId=self._client_id))}
        missing = [name for name in JOINT_NAMES if name not in joints]
        if missing:
            raise FileFormatError(f"robot URDF lacks the joints {missing}")
        #: The generic checker doing the work, over the world's boxes only (robot copies and
        #: :attr:`obstacles_body` are never obstacles).
        self.checker = RobotCollisionChecker(self._client_id, self.robot, JOINT_NAMES, RobotCheckerOptions(
            obstacles=tuple(self.box_body_ids), self_collisions=self.options.self_collisions,
            broad_phase="contacts", sole_mover=True))
        self.link_names: dict[int, str] = self.checker.link_names
        self.joint_indices: list[int] = self.checker.joint_indices
        self.geometry_links: list[int] = self.checker.geometry_links
        self.neighbour_pairs: frozenset[tuple[int, int]] = self.checker.neighbour_pairs
        self.robot_copies: list[int] = []
        self._obstacles_body: int | None = None
        self._link_index = {name: j for j, name in self.link_names.items() if name in ROBOT_LINK_NAMES}
        self._link_slot = {self._link_index[name]: k for k, name in enumerate(ROBOT_LINK_NAMES)}
        self._link_ids = [self._link_index[name] for name in ROBOT_LINK_NAMES]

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
        self._read_footprint(body)
        return body

    def _read_footprint(self, body: int) -> None:
        """Store the footprint of box ``body`` (none for a tilted box)."""
        client_id = self._client_id
        self._footprints.pop(body, None)
        # The footprint comes from pybullet's own shape data, so carving sees exactly the
        # geometry that collision checking sees.
        shape = pybullet.getCollisionShapeData(body, -1, physicsClientId=client_id)[0]
        dims = shape[3]
        position, orientation = pybullet.getBasePositionAndOrientation(body, physicsClientId=client_id)
        roll, pitch, yaw = pybullet.getEulerFromQuaternion(orientation)
        if abs(roll) > 1e-9 or abs(pitch) > 1e-9:
            return  # a tilted box has no rectangular footprint to carve
        self._footprints[body] = ObstacleFootprint(
            center=(position[0], position[1]),
            half_extents=(0.5 * dims[0], 0.5 * dims[1]),
            yaw=yaw,
            z_range=(position[2] - 0.5 * dims[2], position[2] + 0.5 * dims[2]),
        )

    # -- world edits --------------------------------------------------------------------------

    def follow_world(self, world: World) -> WorldDifference:
        """Make the scene hold ``world``'s boxes: an edited stage of :attr:`world` (same floor).

        Boxes are matched by id (:func:`~shrink_sampler.world.edits.world_difference`): a box
        that is gone loses its body, a new one gets one, and a box that only moved (same size
        and kind) keeps its body, put in place by ``resetBasePositionAndOrientation``. The
        checker re-reads its obstacles and the clearance body :attr:`obstacles_body` is built
        again on its next use, so every answer is that of a scene built from ``world``
        (tested). Reports name boxes ``box:<index>`` by their index in the new ``world``.

        Returns
        -------
        WorldDifference
            The ids removed and added (a moved box is in both), for the caches that must
            follow: the certified motion validator's clearances, the arm rule's known boxes.
        """
        if not isinstance(world, World):
            raise ConfigurationError(f"world must be a World, got {type(world).__name__}")
        old = self.world
        if (world.width, world.length) != (old.width, old.length):
            raise ConfigurationError(f"an edited world keeps its floor ({old.width:g} x {old.length:g} m), "
                             f"got {world.width:g} x {world.length:g} m")
        difference = world_difference(old, world)
        if difference.empty and world.box_ids == old.box_ids:
            self.world = world
            return difference
        client_id = self._client_id
        bodies = dict(zip(old.box_ids, self.box_body_ids))
        removed, added = set(difference.removed_boxes), set(difference.added_boxes)
        for box_id in removed:
            old_box = old.box_by_id(box_id)
            if box_id in added and self._same_shape(old_box, world.box_by_id(box_id)):
                new_box = world.box_by_id(box_id)
                pybullet.resetBasePositionAndOrientation(
                    bodies[box_id], [float(c) for c in new_box.center],
                    pybullet.getQuaternionFromEuler((0.0, 0.0, float(new_box.yaw))), physicsClientId=client_id)
                self._read_footprint(bodies[box_id])
                added.discard(box_id)
                continue
            body = bodies.pop(box_id)
            pybullet.removeBody(body, physicsClientId=client_id)
            self._footprints.pop(body, None)
        for box_id in sorted(added):
            bodies[box_id] = self._add_box(world.box_by_id(box_id))
        self.world = world
        self.box_body_ids = [bodies[box_id] for box_id in world.box_ids]
        self._body_to_box = {body: index for index, body in enumerate(self.box_body_ids)}
        self.checker.obstacle_bodies = tuple(self.box_body_ids)
        self.checker.refresh_obstacles()
        if self._obstacles_body is not None:
            pybullet.removeBody(self._obstacles_body, physicsClientId=client_id)
            self._obstacles_body = None
        return difference

    @staticmethod
    def _same_shape(first, second) -> bool:
        return first.size == second.size and first.kind == second.kind

    def _add_visual_floor(self) -> None:
        xmin, xmax, ymin, ymax = self.world.bounds
        half = [0.5 * (xmax - xmin) + 0.5, 0.5 * (ymax - ymin) + 0.5, 0.005]
        visual = pybullet.createVisualShape(pybullet.GEOM_BOX, halfExtents=half, rgbaColor=(0.93, 0.93, 0.9, 1.0),
                                            physicsClientId=self._client_id)
        pybullet.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=visual,
                                 basePosition=[0.5 * (xmin + xmax), 0.5 * (ymin + ymax), -0.005],
                                 physicsClientId=self._client_id)

    # -- queries ------------------------------------------------------------------------------

    def set_configuration(self, q) -> None:
        """Put the robot at q, 7 numbers in ``JOINT_NAMES`` order (no validation: the hot path)."""
        self.checker.set_configuration(q)

    def add_robot_copy(self, q: Sequence[float] | np.ndarray, rgba: Sequence[float] | None = None) -> int:
        """Add one more robot standing at configuration q, for pictures; returns its body id.

        The copy is only drawn: its collision filter is off, so :meth:`collisions` and
        :meth:`in_collision` answer exactly as without it. Its id is kept in ``robot_copies``.
        ``rgba`` paints every link of the copy in that colour (default: the URDF's colours).

        Raises
        ------
        ConfigurationError
            When q is not 7 finite numbers in ``JOINT_NAMES`` order, or rgba not 4 numbers in [0, 1].
        """
        values = np.asarray(q, dtype=float)
        if values.shape != (len(JOINT_NAMES),) or not np.isfinite(values).all():
            raise ConfigurationError(f"a robot copy needs a configuration of {len(JOINT_NAMES)} finite numbers "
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
        ConfigurationError
            For points that are not (n >= 2, 2) finite numbers, a bad colour or size.
        """
        xy = np.asarray(points, dtype=float)
        if xy.ndim != 2 or xy.shape[1] != 2 or len(xy) < 2 or not np.isfinite(xy).all():
            raise ConfigurationError(f"a floor line needs (n >= 2, 2) finite points, got shape {xy.shape}")
        if not (width > 0 and height > 0 and math.isfinite(width) and math.isfinite(height)):
            raise ConfigurationError(f"a floor line needs a positive width and height, got {width} and {height}")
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

        Returns an empty list for a collision-free configuration; otherwise the reports in
        (box, robot link) order, self-collisions last (the robot's body id follows the boxes').
        """
        reports = self.checker.collisions(q)
        return [self._rooms_report(report) for report in reports] if reports else reports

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
        slot = self._link_slot
        out = [float(cap)] * len(slot)  # a list: numpy scalars are slow in this loop
        for point in pybullet.getClosestPoints(self.robot, self.obstacles_body, float(cap),
                                               physicsClientId=client_id):
            k = slot.get(point[3])
            if k is not None and point[8] < out[k]:
                out[k] = point[8]
        return np.array(out)

    def some_link_clearances(self, q, links: Sequence[int], caps: Sequence[float]) -> list[float]:
        """:meth:`link_clearances` of some links only, each with a cap of its own.

        ``links`` index :data:`~shrink_sampler.robot.model.ROBOT_LINK_NAMES`; returns their
        distances in that order. One ``getClosestPoints`` query per link: each costs a few
        microseconds more than its share of the whole robot's query, so asking two links of
        five costs about half of asking them all.
        """
        client_id, robot, body, ids = self._client_id, self.robot, self.obstacles_body, self._link_ids
        self.set_configuration(q)
        return [closest_distance(robot, body, cap, client_id, linkIndexA=ids[k]) for k, cap in zip(links, caps)]

    def link_pair_clearances(self, pairs: Sequence[tuple[str, str]], cap: float) -> np.ndarray:
        """Distance between the shapes of each pair of robot links at the current configuration.

        ``pairs`` names links of ``ROBOT_LINK_NAMES``; the configuration is the one the last
        :meth:`set_configuration` (or :meth:`link_clearances`) put the robot in. Returns a
        (len(pairs),) array, ``cap`` for a pair farther apart than ``cap``.
        """
        client_id, robot, index = self._client_id, self.robot, self._link_index
        return np.array([closest_distance(robot, robot, cap, client_id, linkIndexA=index[a], linkIndexB=index[b])
                         for a, b in pairs], dtype=float)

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

    def _rooms_report(self, report) -> CollisionReport:
        """The checker's report with the rooms' names: ``box:<index>`` and the box's footprint."""
        if report.obstacle_body == self.robot:
            obstacle, footprint = report.obstacle, None
        else:
            obstacle = f"box:{self._body_to_box[report.obstacle_body]}"
            footprint = self._footprints.get(report.obstacle_body)
        return CollisionReport(configuration=report.configuration, robot_link=report.robot_link, obstacle=obstacle,
                               points_on_obstacle=report.points_on_obstacle, points_on_robot=report.points_on_robot,
                               distances=report.distances, footprint=footprint)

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

    def __enter__(self) -> BulletScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
