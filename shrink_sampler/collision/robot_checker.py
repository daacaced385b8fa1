"""Collision checking for any URDF robot in a pybullet scene that the user built and owns.

The user loads the robot and the obstacles (URDFs, boxes, meshes) into their own pybullet
client and hands over the client, the robot's body id and the joint order of their
configurations. :class:`RobotCollisionChecker` sets those joints (and, with a planar base, the
base's x, y and yaw), and reports what penetrates what.

Collision rule: a configuration collides when a robot link penetrates an obstacle link
(signed distance < 0 from ``getClosestPoints``), or, with self-collisions on, two robot links
that are neither neighbours nor an allowed pair penetrate each other. Neighbours are parent
and child links, counting links without collision geometry as transparent (as in
:mod:`shrink_sampler.collision.bullet_scene`).

How: a broad phase picks the candidate pairs, and only those are measured with
``getClosestPoints``, which starts from scratch every time; its answer is final, so a result
never depends on earlier queries. Two broad phases (``RobotCheckerOptions.broad_phase``):

- ``"aabb"`` (default, works in every scene): the axis-aligned boxes of the robot's links
  (``getAABB``, current after every joint reset) against those of the obstacle links (read
  once: obstacles are static; call :meth:`RobotCollisionChecker.refresh_obstacles` after moving
  one) and against each other.
- ``"contacts"``: pybullet's own ``performCollisionDetection``, whose contact points name the
  pairs (faster on free configurations: five ``getAABB`` calls cost more than one collision
  pass). Its persistent manifolds may keep a stale point, which the final
  ``getClosestPoints`` discards; but pybullet generates no contacts between two static
  (mass 0) bodies, and none between links of one body unless it was loaded with
  ``URDF_USE_SELF_COLLISION`` (setting a collision filter pair does not switch it on: tried).
  So this broad phase refuses a robot with a massless link that has collision geometry, and
  with self-collisions on it needs the robot loaded with that flag, which pybullet cannot be
  asked about: the caller vouches for it. The rooms scene
  (:mod:`shrink_sampler.collision.bullet_scene`) loads its robot so and uses it.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from shrink_sampler.collision.pybullet_client import (
    c_output_silenced,
    closest_distance,
    contact_point_fields,
    pybullet,
)
from shrink_sampler.collision.reports import RobotCollisionReport
from shrink_sampler.errors import ConfigurationError

if TYPE_CHECKING:  # importing it loads pybullet, whose banner pybullet_client silences
    from pybullet_utils import bullet_client

__all__ = ["RobotCheckerOptions", "RobotCollisionChecker", "CollisionListener", "BROAD_PHASES"]

CollisionListener = Callable[[list[RobotCollisionReport]], None]

#: The broad phases of :class:`RobotCheckerOptions` (module docstring).
BROAD_PHASES = ("aabb", "contacts")

#: Shape types that bullet always handles as one convex shape (a plane is a half-space).
_CONVEX_TYPES = frozenset({pybullet.GEOM_SPHERE, pybullet.GEOM_BOX, pybullet.GEOM_CYLINDER,
                           pybullet.GEOM_CAPSULE, pybullet.GEOM_PLANE})


#: Configurations within the joint limits at which a pair must touch to be named by the warning.
_TOUCH_PROBES = 8


class TouchingLinksWarning(UserWarning):
    """Links of the robot touch as it was loaded: they likely need ``allowed_pairs``."""


@dataclass(frozen=True)
class RobotCheckerOptions:
    """Options of :class:`RobotCollisionChecker`.

    Attributes
    ----------
    obstacles : tuple of int or None
        Body ids of the obstacles; None means every other body in the client (at construction).
    self_collisions : bool
        Whether robot links may collide with each other.
    allowed_pairs : tuple of (str, str)
        Robot link names that may touch (never checked against each other), beside neighbours.
    planar_base : bool
        The first three configuration values set the base: world x and y of the root link's
        frame, and its yaw about the vertical, from the orientation it had at construction
        (its height and tilt are kept).
    broad_phase : {"aabb", "contacts"}
        How candidate pairs are found (module docstring): ``"aabb"`` works in every scene;
        ``"contacts"`` is faster and needs every robot link with collision geometry to have
        mass, and, with ``self_collisions``, the robot loaded with ``URDF_USE_SELF_COLLISION``.
    sole_mover : bool
        Only this checker ever moves the robot (a client of the caller's own, as
        :class:`~shrink_sampler.collision.bullet_scene.BulletScene` has): then a query at the
        configuration the robot already stands in skips pybullet's joint reset (the walk of a
        certified motion check measures and checks many states twice).
    """

    obstacles: tuple[int, ...] | None = None
    self_collisions: bool = True
    allowed_pairs: tuple[tuple[str, str], ...] = ()
    planar_base: bool = False
    broad_phase: str = "aabb"
    sole_mover: bool = False

    def __post_init__(self) -> None:
        if self.obstacles is not None:
            object.__setattr__(self, "obstacles", tuple(int(b) for b in self.obstacles))
        pairs = tuple(tuple(pair) for pair in self.allowed_pairs)
        if any(len(pair) != 2 or not all(isinstance(n, str) for n in pair) for pair in pairs):
            raise ConfigurationError(f"allowed_pairs must be pairs of link names, got {self.allowed_pairs!r}")
        object.__setattr__(self, "allowed_pairs", pairs)
        if self.broad_phase not in BROAD_PHASES:
            raise ConfigurationError(f"broad_phase must be one of {BROAD_PHASES}, got {self.broad_phase!r}")


class RobotCollisionChecker:
    """Collisions of one robot body in a user's pybullet client, one configuration at a time.

    Parameters
    ----------
    client : int or BulletClient
        The user's pybullet client; the checker never disconnects it.
    robot : int
        Body id of the robot.
    joint_names : sequence of str
        URDF joint names (revolute, continuous or prismatic) in configuration order. With
        ``planar_base`` a configuration is (x, y, yaw, *these joints*).
    options : RobotCheckerOptions, optional

    Attributes
    ----------
    checks, collisions_found : int
        Configurations checked by :meth:`is_valid`, and how many of them collided.
    """

    def __init__(self, client: int | bullet_client.BulletClient, robot: int, joint_names: Sequence[str],
                 options: RobotCheckerOptions | None = None) -> None:
        self.options = options or RobotCheckerOptions()
        self._placed: list[float] | None = None  # where the robot stands, with ``sole_mover``
        # A BulletClient keeps its id only in a private attribute.
        self.client_id = int(getattr(client, "_client", client))
        cid = self.client_id
        if not pybullet.isConnected(physicsClientId=cid):
            raise ConfigurationError(f"pybullet client {cid} is not connected")
        bodies = [pybullet.getBodyUniqueId(i, physicsClientId=cid)
                  for i in range(pybullet.getNumBodies(physicsClientId=cid))]
        if robot not in bodies:
            raise ConfigurationError(f"robot body {robot} is not in pybullet client {cid}; its bodies are {bodies}")
        self.robot = int(robot)
        self._map_links()
        self._map_joints(list(joint_names))
        self.dimension = len(self.joint_indices) + (3 if self.options.planar_base else 0)
        if self.options.planar_base:
            self._capture_base()
        obstacles = self.options.obstacles
        if obstacles is None:
            obstacles = tuple(b for b in bodies if b != self.robot)
        unknown = [b for b in obstacles if b not in bodies or b == self.robot]
        if unknown:
            raise ConfigurationError(f"obstacle bodies {unknown} are not other bodies of client {cid} "
                                     f"(bodies {bodies}, robot {self.robot})")
        self.obstacle_bodies = tuple(obstacles)
        self.refresh_obstacles()
        self._self_pairs()
        if self.options.broad_phase == "contacts":
            self._prepare_contacts()
        self.checks = 0
        self.collisions_found = 0
        self._listeners: list[CollisionListener] = []
        self._warn_of_links_touching_as_loaded()

    # -- construction -------------------------------------------------------------------------

    def _warn_of_links_touching_as_loaded(self) -> None:
        """Warn, naming the ``allowed_pairs`` to pass, of robot links that touch wherever the joints are.

        Links that touch at every one of a few configurations drawn within the joint limits (a
        gripper's fingers, say) would make nearly every configuration collide, and no plan be
        found. Drawn from a fixed seed: the same robot always gets the same answer.
        """
        if not self.options.self_collisions or self.options.planar_base or not self.joint_indices:
            return
        infos = [self._joint_info[name] for name in self.joint_names]
        low = np.array([info[8] if info[8] <= info[9] else -np.pi for info in infos])
        high = np.array([info[9] if info[8] <= info[9] else np.pi for info in infos])
        rng = np.random.default_rng(0)
        always: set[tuple[str, str]] | None = None
        for _ in range(_TOUCH_PROBES):
            touching = {tuple(sorted((report.robot_link, report.obstacle_link_name)))
                        for report in self.collisions(rng.uniform(low, high)) if report.obstacle.startswith("self:")}
            always = touching if always is None else always & touching
            if not always:
                return
        pairs = sorted(always)
        warnings.warn(TouchingLinksWarning(
            f"robot links {', '.join(f'{a} and {b}' for a, b in pairs)} touch at every configuration tried, so "
            f"nearly every configuration will collide; if they may touch, pass "
            f"RobotCheckerOptions(allowed_pairs={tuple(pairs)!r})"), stacklevel=3)

    def _map_links(self) -> None:
        cid, robot = self.client_id, self.robot
        self.link_names: dict[int, str] = {-1: pybullet.getBodyInfo(robot, physicsClientId=cid)[0].decode()}
        self._parent: dict[int, int] = {}
        self._joint_info = {}
        for j in range(pybullet.getNumJoints(robot, physicsClientId=cid)):
            info = pybullet.getJointInfo(robot, j, physicsClientId=cid)
            self.link_names[j] = info[12].decode()
            self._parent[j] = info[16]
            self._joint_info[info[1].decode()] = info
        self.link_index = {name: index for index, name in self.link_names.items()}
        self.geometry_links = [link for link in self.link_names if self._shapes(robot, link)]
        self._geometry_slot = {link: k for k, link in enumerate(self.geometry_links)}
        self._convex = {link: self._is_convex(robot, link) for link in self.geometry_links}

    def _map_joints(self, names: list[str]) -> None:
        if len(set(names)) != len(names):
            raise ConfigurationError(f"joint names repeat: {names}")
        indices = []
        for name in names:
            info = self._joint_info.get(name)
            if info is None:
                raise ConfigurationError(f"robot has no joint {name!r}; its joints are {sorted(self._joint_info)}")
            if info[2] not in (pybullet.JOINT_REVOLUTE, pybullet.JOINT_PRISMATIC):
                raise ConfigurationError(f"joint {name!r} is not revolute, continuous or prismatic "
                                         f"(pybullet type {info[2]})")
            indices.append(info[0])
        self.joint_names = tuple(names)
        self.joint_indices = indices

    def _capture_base(self) -> None:
        """Remember the root frame's height and orientation, and the root's inertial offset.

        pybullet places a body by its base's inertial frame; the state gives the URDF root
        frame, which sits at the inverse of the inertial offset from it.
        """
        cid, robot = self.client_id, self.robot
        position, orientation = pybullet.getBasePositionAndOrientation(robot, physicsClientId=cid)
        inertial_position, inertial_orientation = pybullet.getDynamicsInfo(robot, -1, physicsClientId=cid)[3:5]
        to_root = pybullet.invertTransform(inertial_position, inertial_orientation)
        root_position, root_orientation = pybullet.multiplyTransforms(position, orientation, *to_root)
        self._base_height = float(root_position[2])
        self._base_orientation = root_orientation
        self._inertial = (inertial_position, inertial_orientation)
        rotation = np.array(pybullet.getMatrixFromQuaternion(root_orientation)).reshape(3, 3)
        #: The root frame at x = y = yaw = 0: what ``KinematicChain.link_frames`` calls base_pose.
        self.base_pose = np.eye(4)
        self.base_pose[:3, :3] = rotation
        self.base_pose[2, 3] = self._base_height

    def _shapes(self, body: int, link: int) -> tuple:
        return pybullet.getCollisionShapeData(body, link, physicsClientId=self.client_id)

    def _is_convex(self, body: int, link: int) -> bool:
        """Every shape of the link is convex. A mesh is a convex hull unless it is a concave
        triangle mesh, for which pybullet's getMeshData returns no vertices (it also prints a
        '?' on stdout, hence the silencing)."""
        for index, shape in enumerate(self._shapes(body, link)):
            kind = shape[2]
            if kind in _CONVEX_TYPES:
                continue
            if kind != pybullet.GEOM_MESH:
                return False
            with c_output_silenced(1):
                vertices = pybullet.getMeshData(body, link, collisionShapeIndex=index,
                                                physicsClientId=self.client_id)[0]
            if vertices <= 0:
                return False
        return True

    def refresh_obstacles(self) -> None:
        """Re-read the obstacles' links and boxes (call after moving or changing an obstacle)."""
        cid = self.client_id
        links, names, convex, lows, highs = [], [], [], [], []
        for body in self.obstacle_bodies:
            for link in range(-1, pybullet.getNumJoints(body, physicsClientId=cid)):
                if not self._shapes(body, link):
                    continue
                low, high = pybullet.getAABB(body, link, physicsClientId=cid)
                links.append((body, link))
                names.append(pybullet.getBodyInfo(body, physicsClientId=cid)[0].decode() if link == -1
                             else pybullet.getJointInfo(body, link, physicsClientId=cid)[12].decode())
                convex.append(self._is_convex(body, link))
                lows.append(low)
                highs.append(high)
        self._obstacle_links = links
        self._obstacle_column = {pair: column for column, pair in enumerate(links)}
        self._obstacle_names = names
        self._obstacle_convex = convex
        self._obstacle_low = np.array(lows, dtype=float).reshape(-1, 3)
        self._obstacle_high = np.array(highs, dtype=float).reshape(-1, 3)

    def _self_pairs(self) -> None:
        geometry = set(self.geometry_links)
        neighbours = set()
        for link in self.geometry_links:
            if link == -1:
                continue  # the base has no parent
            parent = self._parent.get(link, -1)
            while parent != -1 and parent not in geometry:
                parent = self._parent.get(parent, -1)
            if parent in geometry:
                neighbours.add((min(link, parent), max(link, parent)))
        allowed = set()
        for a, b in self.options.allowed_pairs:
            for name in (a, b):
                if name not in self.link_index:
                    raise ConfigurationError(f"allowed pair names link {name!r}; the robot's links are "
                                             f"{sorted(self.link_index)}")
            i, j = self.link_index[a], self.link_index[b]
            allowed.add((min(i, j), max(i, j)))
        self.neighbour_pairs = frozenset(neighbours)
        pairs = []
        if self.options.self_collisions:
            links = sorted(self.geometry_links)
            pairs = [(a, b) for k, a in enumerate(links) for b in links[k + 1:]
                     if (a, b) not in neighbours and (a, b) not in allowed]
        self.self_pairs = tuple(pairs)
        position = {link: k for k, link in enumerate(self.geometry_links)}
        self._pair_rows = np.array([[position[a], position[b]] for a, b in pairs], dtype=int).reshape(-1, 2)

    def _prepare_contacts(self) -> None:
        """Check that pybullet generates the contacts the ``"contacts"`` broad phase relies on;
        switch off the self pairs that are never checked, so pybullet does not compute them."""
        cid, robot = self.client_id, self.robot
        static = [self.link_names[link] for link in self.geometry_links
                  if pybullet.getDynamicsInfo(robot, link, physicsClientId=cid)[0] <= 0.0]
        if static:
            raise ConfigurationError(f"broad_phase 'contacts' needs mass on every robot link with collision geometry "
                                     f"(pybullet generates no contacts between static bodies); massless: {static}. "
                                     f"Use broad_phase='aabb'")
        checked = set(self.self_pairs)
        links = sorted(self.geometry_links)
        for k, a in enumerate(links):
            for b in links[k + 1:]:
                if (a, b) not in checked:
                    pybullet.setCollisionFilterPair(robot, robot, a, b, 0, physicsClientId=cid)
        self._self_pair_set = frozenset(checked)

    # -- queries ------------------------------------------------------------------------------

    def set_configuration(self, q) -> None:
        """Put the robot at q (declared order; no validation: the hot path)."""
        q = [float(v) for v in q]
        if self.options.sole_mover:
            if q == self._placed:
                return
            self._placed = q
        cid = self.client_id
        if self.options.planar_base:
            x, y, yaw = q[0], q[1], q[2]
            turn = pybullet.getQuaternionFromEuler((0.0, 0.0, yaw))
            _, orientation = pybullet.multiplyTransforms((0, 0, 0), turn, (0, 0, 0), self._base_orientation)
            position, orientation = pybullet.multiplyTransforms((x, y, self._base_height), orientation, *self._inertial)
            pybullet.resetBasePositionAndOrientation(self.robot, position, orientation, physicsClientId=cid)
            q = q[3:]
        if self.joint_indices:
            pybullet.resetJointStatesMultiDof(self.robot, self.joint_indices, targetValues=[[v] for v in q],
                                              physicsClientId=cid)

    def collisions(self, q) -> list[RobotCollisionReport]:
        """Every penetrating (robot link, obstacle link or robot link) pair at q; [] when free.

        With the ``"contacts"`` broad phase the reports come in (other body id, robot link,
        other link) order; with ``"aabb"``, obstacles in (robot link, obstacle) order, then self pairs.
        """
        self.set_configuration(q)
        if self.options.broad_phase == "contacts":
            return self._contact_collisions(q)
        return self._aabb_collisions(q)

    def _measured(self, q, link: int, body: int, other_link: int) -> RobotCollisionReport | None:
        """The final, from-scratch answer for one candidate pair: its report, or None when apart."""
        cid, robot = self.client_id, self.robot
        points = [p for p in pybullet.getClosestPoints(robot, body, 0.0, link, other_link, physicsClientId=cid)
                  if p[8] < 0.0]
        if not points:
            return None
        if body == robot:
            name = self.link_names[other_link]
            return self._report(q, link, points, robot, other_link, f"self:{name}", name,
                                self._convex[link] and self._convex[other_link])
        column = self._obstacle_column[(body, other_link)]
        return self._report(q, link, points, body, other_link, f"body:{body}:{other_link}",
                            self._obstacle_names[column], self._convex[link] and self._obstacle_convex[column])

    def _contact_collisions(self, q) -> list[RobotCollisionReport]:
        cid, robot = self.client_id, self.robot
        pybullet.performCollisionDetection(physicsClientId=cid)
        contacts = pybullet.getContactPoints(bodyA=robot, physicsClientId=cid)
        if not contacts:
            return []
        obstacles, self_pairs = self._obstacle_column, self._self_pair_set
        # A contact point: (flag, body A = robot, body B, link A, link B, ..., distance at 8).
        # Self contacts come twice (A-B and B-A); the pair set keeps the (low, high) one.
        suspects = sorted({(c[2], c[3], c[4]) for c in contacts if c[8] < 0.0
                           and (((c[3], c[4]) in self_pairs) if c[2] == robot else ((c[2], c[4]) in obstacles))})
        reports = [self._measured(q, link, body, other_link) for body, link, other_link in suspects]
        return [report for report in reports if report is not None]

    def _aabb_collisions(self, q) -> list[RobotCollisionReport]:
        cid, robot = self.client_id, self.robot
        boxes = [pybullet.getAABB(robot, link, physicsClientId=cid) for link in self.geometry_links]
        low = np.array([b[0] for b in boxes])
        high = np.array([b[1] for b in boxes])
        candidates = []
        if len(self._obstacle_links):
            overlap = ((low[:, None, :] <= self._obstacle_high[None])
                       & (self._obstacle_low[None] <= high[:, None, :])).all(-1)
            candidates += [(self.geometry_links[row], *self._obstacle_links[column])
                           for row, column in zip(*np.nonzero(overlap))]
        if len(self._pair_rows):
            a, b = self._pair_rows[:, 0], self._pair_rows[:, 1]
            overlap = ((low[a] <= high[b]) & (low[b] <= high[a])).all(-1)
            candidates += [(self.self_pairs[k][0], robot, self.self_pairs[k][1]) for k in np.nonzero(overlap)[0]]
        reports = [self._measured(q, link, body, other_link) for link, body, other_link in candidates]
        return [report for report in reports if report is not None]

    # -- clearances (the certified motion check's queries) ---------------------------------------

    @property
    def non_convex_links(self) -> list[str]:
        """Robot links and obstacle links with a shape pybullet does not handle as convex."""
        return ([self.link_names[link] for link in self.geometry_links if not self._convex[link]]
                + [name for name, convex in zip(self._obstacle_names, self._obstacle_convex) if not convex])

    def link_clearances(self, q, cap: float) -> np.ndarray:
        """Distance from each robot link to the nearest obstacle link at q, at most ``cap``.

        Returns a (len(geometry_links),) array in :attr:`geometry_links` order: pybullet's signed
        distance of the link's shapes to the closest obstacle shape (negative when they
        penetrate), or ``cap`` for a link farther than ``cap`` from every obstacle. One
        ``getClosestPoints`` query of the whole robot per obstacle body.
        """
        cid, robot = self.client_id, self.robot
        self.set_configuration(q)
        out = np.full(len(self.geometry_links), float(cap))
        slot, obstacles = self._geometry_slot, self._obstacle_column
        for body in self.obstacle_bodies:
            for point in pybullet.getClosestPoints(robot, body, float(cap), physicsClientId=cid):
                k = slot.get(point[3])
                if k is not None and (body, point[4]) in obstacles and point[8] < out[k]:
                    out[k] = point[8]
        return out

    def some_link_clearances(self, q, links: Sequence[int], caps: Sequence[float]) -> list[float]:
        """:meth:`link_clearances` of some links only (positions in :attr:`geometry_links`), each
        with a cap of its own: one ``getClosestPoints`` query per link and obstacle body."""
        cid, robot = self.client_id, self.robot
        self.set_configuration(q)
        obstacles = self._obstacle_column
        out = []
        for k, cap in zip(links, caps):
            link, best = self.geometry_links[k], float(cap)
            for body in self.obstacle_bodies:
                for point in pybullet.getClosestPoints(robot, body, float(cap), linkIndexA=link, physicsClientId=cid):
                    if (body, point[4]) in obstacles and point[8] < best:
                        best = point[8]
            out.append(best)
        return out

    def some_self_pair_clearances(self, pairs: Sequence[int], caps: Sequence[float]) -> list[float]:
        """:meth:`self_pair_clearances` of some pairs only (positions in :attr:`self_pairs`), each
        with a cap of its own, at the current configuration."""
        cid, robot = self.client_id, self.robot
        return [closest_distance(robot, robot, cap, cid, linkIndexA=self.self_pairs[k][0],
                                 linkIndexB=self.self_pairs[k][1]) for k, cap in zip(pairs, caps)]

    def self_pair_clearances(self, cap: float) -> np.ndarray:
        """Distance between the links of each of :attr:`self_pairs` at the current configuration
        (the one the last query put the robot in), at most ``cap``; a (len(self_pairs),) array.

        A pair whose axis-aligned boxes (``getAABB``, which contain the shapes) are at least
        ``cap`` apart is not measured: its distance is at least that gap, so it gets ``cap``.
        Measuring a pair of convex-hull meshes costs tens of microseconds; its boxes, a few.
        """
        cid, robot = self.client_id, self.robot
        out = np.full(len(self.self_pairs), float(cap))
        if not len(self._pair_rows):
            return out
        boxes = [pybullet.getAABB(robot, link, physicsClientId=cid) for link in self.geometry_links]
        low = np.array([b[0] for b in boxes])
        high = np.array([b[1] for b in boxes])
        a, b = self._pair_rows[:, 0], self._pair_rows[:, 1]
        gap = np.maximum(0.0, np.maximum(low[b] - high[a], low[a] - high[b]))
        for k in np.nonzero(np.sqrt((gap * gap).sum(axis=1)) < cap)[0]:
            link_a, link_b = self.self_pairs[k]
            out[k] = closest_distance(robot, robot, cap, cid, linkIndexA=link_a, linkIndexB=link_b)
        return out

    def in_collision(self, q) -> bool:
        """True when q collides (no listeners, no counters)."""
        return bool(self.collisions(q))

    def is_valid(self, q) -> bool:
        """True when q is collision-free; otherwise counts it and hands its reports to every listener."""
        reports = self.collisions(q)
        self.checks += 1
        if not reports:
            return True
        self.collisions_found += 1
        for listener in self._listeners:
            listener(reports)
        return False

    def add_collision_listener(self, listener: CollisionListener) -> None:
        """Call ``listener(reports)`` after every :meth:`is_valid` that found a collision."""
        self._listeners.append(listener)

    def remove_collision_listener(self, listener: CollisionListener) -> None:
        self._listeners.remove(listener)

    def _report(self, q, link: int, points: list, body: int, obstacle_link: int, obstacle: str,
                obstacle_link_name: str, convex: bool) -> RobotCollisionReport:
        return RobotCollisionReport(
            configuration=np.array(q, dtype=float),
            robot_link=self.link_names[link],
            obstacle=obstacle,
            **contact_point_fields(points),
            obstacle_body=body,
            obstacle_link=obstacle_link,
            obstacle_link_name=obstacle_link_name,
            convex=convex,
        )
