"""Any URDF robot as plain numpy data: its joint tree, forward kinematics and lever arms.

:meth:`KinematicChain.from_urdf` reads a URDF with yourdfpy (imported only there, meshes
through trimesh), so a chain built from data needs numpy alone. The chain knows:

- the *declared* joints, whose values make up a configuration, in the declared order
  (revolute, continuous or prismatic URDF joints, and optionally a planar base set from the
  state: three virtual joints x, y, yaw in front of the robot's root link, see
  :data:`PLANAR_BASE_JOINTS`); every other movable joint stays at a frozen value;
- each link's collision geometry as a cloud of points with radii (``points``, ``radii`` in the
  link frame): the geometry lies inside the convex hull of the balls ``B(points[k], radii[k])``.
  Boxes give their corners, spheres their centre, capsules their two end centres, meshes their
  vertices, cylinders 32 points per rim with the rim's sagitta as radius; every radius also
  carries ``shape_margin``, the collision margin by which pybullet inflates convex hulls
  (measured: 1.0 mm for the kuka_iiwa meshes, a hull's distances come out 1.0 mm short).

Lever arms (:meth:`KinematicChain.lever_arms`). Turning a revolute joint by an angle t moves a
point at distance r from the joint's axis by ``2 r sin(|t| / 2) <= r |t|``; sliding a prismatic
joint by s moves every point by exactly ``|s|``. So if ``lever[i]`` bounds, over all
configurations, the distance from joint i's axis to every point of link L (1 for a prismatic
joint), then changing the joints one after another from q to q' moves no point of L by more
than ``sum_i lever[i] * |q'_i - q_i|`` (triangle inequality over the one-joint steps; each step's
bound holds whatever the other joints are). The bound used for a revolute joint i with child
link C, on the chain of joints i = j1, j2, ..., jm down to L = child(jm):

- m = 1 (L = C): the largest distance of L's geometry from the axis, exact, since the axis is
  fixed in C's frame (distance to a line is convex, so its maximum over a hull of balls is
  at one of the balls);
- m > 1: the distance of j2's origin from the axis (also fixed in C's frame), plus the lengths
  of the joint origins j3..jm, plus the travel ``max(|lower|, |upper|)`` of every prismatic
  joint among j2..jm, plus L's radius (its geometry's farthest point from L's frame). The
  origin of each next frame is the previous one plus a rotated origin (and a slide), so this
  bounds the distance of every point of L from the origin of j1's frame minus what lies along
  the axis for the first step.

The virtual planar yaw joint's child is the root link placed by the base pose (height and
tilt), unknown here, so its first offset counts in full length. Bounds hold for configurations
within the declared joint limits (:attr:`lower`, :attr:`upper`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shrink_sampler.errors import ConfigurationError, FileFormatError

__all__ = ["ChainJoint", "KinematicChain", "LinkGeometry", "PLANAR_BASE_JOINTS", "PLANAR_BASE_LINKS",
           "DEFAULT_SHAPE_MARGIN"]

#: Names of the virtual joints of a planar base set from the state (world x, world y, yaw).
PLANAR_BASE_JOINTS: tuple[str, str, str] = ("planar_base_x", "planar_base_y", "planar_base_yaw")
#: Geometry-less links between those virtual joints (the yaw joint's child is the root link).
PLANAR_BASE_LINKS: tuple[str, str, str] = ("planar_base_world", "planar_base_x_link", "planar_base_y_link")
#: Metres added to every geometry radius: pybullet's hull margin (1.0 mm measured) and headroom.
DEFAULT_SHAPE_MARGIN = 0.002
#: Points per cylinder rim; the rim's sagitta r (1 - cos(pi / n)) is added to their radius.
_RIM_POINTS = 32
_MOVABLE = ("revolute", "continuous", "prismatic")
_KINDS = (*_MOVABLE, "fixed")


@dataclass(frozen=True)
class ChainJoint:
    """One joint of the tree, as in the URDF.

    Attributes
    ----------
    name, kind : str
        ``kind`` is one of revolute, continuous, prismatic, fixed.
    parent, child : str
        Link names.
    origin : (4, 4) float
        The joint frame in the parent link's frame at joint value 0; it is also the child
        link's frame at value 0.
    axis : (3,) float
        Unit axis in the joint frame.
    lower, upper : float
        Limits; -inf and inf for continuous and fixed joints.
    """

    name: str
    kind: str
    parent: str
    child: str
    origin: NDArray[np.float64]
    axis: NDArray[np.float64] = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    lower: float = -math.inf
    upper: float = math.inf

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ConfigurationError(f"joint {self.name!r} has type {self.kind!r}; supported: {_KINDS}")
        origin = np.array(self.origin, dtype=float)
        if origin.shape != (4, 4) or not np.isfinite(origin).all():
            raise ConfigurationError(f"joint {self.name!r} origin must be a finite 4x4 matrix, got {origin.shape}")
        axis = np.array(self.axis, dtype=float).reshape(-1)
        norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else 0.0
        if self.kind != "fixed" and not (norm > 0 and math.isfinite(norm)):
            raise ConfigurationError(f"joint {self.name!r} axis must be a non-zero 3-vector, got {self.axis!r}")
        if self.kind in ("revolute", "prismatic") and not (self.lower <= self.upper):
            raise ConfigurationError(f"joint {self.name!r} limits need lower <= upper, got {self.lower}, {self.upper}")
        object.__setattr__(self, "origin", origin)
        object.__setattr__(self, "axis", axis / norm if norm > 0 else np.array([0.0, 0.0, 1.0]))

    @property
    def travel(self) -> float:
        """Largest distance a prismatic joint moves its child from the joint origin (0 otherwise)."""
        return max(abs(self.lower), abs(self.upper)) if self.kind == "prismatic" else 0.0


@dataclass(frozen=True)
class LinkGeometry:
    """A link's collision geometry lies in the convex hull of the balls B(points[k], radii[k]).

    Attributes
    ----------
    points : (k, 3) float
        In the link frame.
    radii : (k,) float
    """

    points: NDArray[np.float64]
    radii: NDArray[np.float64]

    def __post_init__(self) -> None:
        points = np.array(self.points, dtype=float).reshape(-1, 3)
        radii = np.array(self.radii, dtype=float).reshape(-1)
        if radii.shape != (len(points),) or not (np.isfinite(points).all() and np.isfinite(radii).all()):
            raise ConfigurationError(f"geometry needs finite points (k, 3) and radii (k,), got "
                                     f"{points.shape}, {radii.shape}")
        if (radii < 0).any():
            raise ConfigurationError("geometry radii must be >= 0")
        object.__setattr__(self, "points", points)
        object.__setattr__(self, "radii", radii)

    @property
    def radius(self) -> float:
        """Farthest point of the geometry from the link frame's origin (0 without geometry)."""
        if not len(self.points):
            return 0.0
        return float(np.max(np.linalg.norm(self.points, axis=1) + self.radii))

    def distance_from_axis(self, axis: NDArray[np.float64]) -> float:
        """Farthest point of the geometry from the line through the origin along unit ``axis``."""
        if not len(self.points):
            return 0.0
        along = self.points @ axis
        across = np.sqrt(np.maximum(np.sum(self.points**2, axis=1) - along**2, 0.0))
        return float(np.max(across + self.radii))


class KinematicChain:
    """A robot's joint tree with its declared joints, link geometry and lever arms.

    Parameters
    ----------
    joints : sequence of ChainJoint
        Every joint of the URDF (a tree: each link is the child of at most one joint).
    geometry : mapping of link name to LinkGeometry
        Links without an entry have no collision geometry.
    joint_names : sequence of str
        The declared joints, in configuration order; with ``planar_base`` the three
        :data:`PLANAR_BASE_JOINTS` come first and must not be listed here.
    planar_base : bool
        Whether the state also sets the base's world x, y and yaw.
    frozen : mapping of joint name to float, optional
        Values of movable joints that are not declared (default 0).
    """

    def __init__(self, joints: Sequence[ChainJoint], geometry: Mapping[str, LinkGeometry],
                 joint_names: Sequence[str], *, planar_base: bool = False,
                 frozen: Mapping[str, float] | None = None) -> None:
        joints = list(joints)
        by_child: dict[str, ChainJoint] = {}
        for joint in joints:
            if joint.child in by_child:
                raise ConfigurationError(f"link {joint.child!r} is the child of two joints")
            by_child[joint.child] = joint
        links = {j.parent for j in joints} | {j.child for j in joints} | set(geometry)
        roots = sorted(links - set(by_child))
        if len(roots) != 1:
            raise ConfigurationError(f"the joints must form one tree with one root link, found roots {roots}")
        root = roots[0]
        if planar_base:
            virtual = [
                ChainJoint(PLANAR_BASE_JOINTS[0], "prismatic", PLANAR_BASE_LINKS[0], PLANAR_BASE_LINKS[1],
                           np.eye(4), np.array([1.0, 0.0, 0.0])),
                ChainJoint(PLANAR_BASE_JOINTS[1], "prismatic", PLANAR_BASE_LINKS[1], PLANAR_BASE_LINKS[2],
                           np.eye(4), np.array([0.0, 1.0, 0.0])),
                ChainJoint(PLANAR_BASE_JOINTS[2], "continuous", PLANAR_BASE_LINKS[2], root, np.eye(4)),
            ]
            for joint in virtual:
                by_child[joint.child] = joint
            joints = virtual + joints
            root = PLANAR_BASE_LINKS[0]
        by_name = {j.name: j for j in joints}
        declared = (list(PLANAR_BASE_JOINTS) if planar_base else []) + list(joint_names)
        if not declared:
            raise ConfigurationError("a chain needs at least one declared joint")
        if len(set(declared)) != len(declared):
            raise ConfigurationError(f"declared joints repeat: {declared}")
        for name in declared:
            if name not in by_name:
                raise ConfigurationError(f"declared joint {name!r} is not in the URDF; it has {sorted(by_name)}")
            if by_name[name].kind not in _MOVABLE:
                raise ConfigurationError(f"declared joint {name!r} is {by_name[name].kind}, not one of {_MOVABLE}")
        frozen = dict(frozen or {})
        for name in frozen:
            if name not in by_name or name in declared:
                raise ConfigurationError(f"frozen joint {name!r} is not an undeclared joint of the URDF")

        self.planar_base = bool(planar_base)
        self.root = root
        self.joints: dict[str, ChainJoint] = by_name
        self.joint_names: tuple[str, ...] = tuple(declared)
        self.geometry: dict[str, LinkGeometry] = dict(geometry)
        self.frozen = frozen
        self._by_child = by_child
        self._index = {name: i for i, name in enumerate(self.joint_names)}
        #: Joint limits in declared order; -inf/inf for continuous joints and the planar x, y.
        self.lower = np.array([self.joints[n].lower for n in self.joint_names])
        self.upper = np.array([self.joints[n].upper for n in self.joint_names])
        #: Declared joints that are angles without limits (they wrap).
        self.periodic = np.array([self.joints[n].kind == "continuous" for n in self.joint_names])
        # Links in an order where every parent precedes its children (for forward kinematics).
        children: dict[str, list[str]] = {}
        for joint in by_child.values():
            children.setdefault(joint.parent, []).append(joint.child)
        order, stack = [], [root]
        while stack:
            link = stack.pop()
            order.append(link)
            stack.extend(sorted(children.get(link, [])))
        self.link_names: tuple[str, ...] = tuple(order)
        self._levers: dict[str, NDArray[np.float64]] = {}

    # -- construction from a URDF -------------------------------------------------------------

    @classmethod
    def from_urdf(cls, path: str | Path, joint_names: Sequence[str] | None = None, *, planar_base: bool = False,
                  frozen: Mapping[str, float] | None = None,
                  shape_margin: float = DEFAULT_SHAPE_MARGIN) -> KinematicChain:
        """Read a URDF: its joints, and every link's collision geometry (meshes via trimesh).

        Parameters
        ----------
        path : path of the URDF
        joint_names : sequence of str, optional
            Declared joints; default every revolute, continuous and prismatic joint in file order.
        planar_base, frozen :
            As in the constructor.
        shape_margin : float
            Metres added to every geometry radius (see the module docstring).
        """
        import yourdfpy  # only here: a chain built from data needs numpy alone

        path = Path(path)
        if not path.is_file():
            raise ConfigurationError(f"URDF {path} does not exist")
        if not (shape_margin >= 0 and math.isfinite(shape_margin)):
            raise ConfigurationError(f"shape_margin must be a finite number >= 0, got {shape_margin}")
        try:
            urdf = yourdfpy.URDF.load(str(path), build_scene_graph=False, build_collision_scene_graph=False,
                                      load_meshes=False, load_collision_meshes=False)
        except Exception as error:  # yourdfpy raises many kinds; all mean the same to the caller
            raise FileFormatError(f"yourdfpy could not read the URDF {path}: {error}") from None
        joints = []
        for joint in urdf.robot.joints:
            kind = joint.type
            if kind not in _KINDS:
                raise FileFormatError(f"joint {joint.name!r} of {path} has type {kind!r}; supported: {_KINDS}")
            origin = np.eye(4) if joint.origin is None else joint.origin
            axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else joint.axis  # URDF's default axis
            lower, upper = -math.inf, math.inf
            if kind in ("revolute", "prismatic"):
                if joint.limit is None or joint.limit.lower is None or joint.limit.upper is None:
                    raise FileFormatError(f"joint {joint.name!r} of {path} is {kind} without lower and upper limits")
                lower, upper = float(joint.limit.lower), float(joint.limit.upper)
            joints.append(ChainJoint(joint.name, kind, joint.parent, joint.child, origin, axis, lower, upper))
        if joint_names is None:
            joint_names = [j.name for j in joints if j.kind in _MOVABLE]
        geometry = {}
        for link in urdf.robot.links:
            pieces = [_collision_points(c, path, shape_margin) for c in link.collisions]
            if pieces:
                geometry[link.name] = LinkGeometry(np.concatenate([p for p, _ in pieces]),
                                                   np.concatenate([r for _, r in pieces]))
        return cls(joints, geometry, joint_names, planar_base=planar_base, frozen=frozen)

    # -- structure ----------------------------------------------------------------------------

    @property
    def dimension(self) -> int:
        return len(self.joint_names)

    def path_to(self, link: str) -> list[ChainJoint]:
        """The joints from the root down to ``link``, root first."""
        if link not in self._by_child and link != self.root:
            raise ConfigurationError(f"link {link!r} is not in the robot; it has {list(self.link_names)}")
        path = []
        while link in self._by_child:
            joint = self._by_child[link]
            path.append(joint)
            link = joint.parent
        return path[::-1]

    def moving_joints(self, link: str) -> tuple[int, ...]:
        """Declared joints (indices into :attr:`joint_names`) whose value moves ``link``."""
        return tuple(self._index[j.name] for j in self.path_to(link) if j.name in self._index)

    # -- lever arms ---------------------------------------------------------------------------

    def lever_arms(self, link: str) -> NDArray[np.float64]:
        """Per declared joint, a bound on how far one unit of it moves any point of ``link``.

        Zero for joints that do not move the link; see the module docstring for the bound.
        Returns a read-only (n,) array.
        """
        cached = self._levers.get(link)
        if cached is not None:
            return cached
        levers = np.zeros(self.dimension)
        path = self.path_to(link)
        geometry = self.geometry.get(link, LinkGeometry(np.empty((0, 3)), np.empty(0)))
        for k, joint in enumerate(path):
            index = self._index.get(joint.name)
            if index is None:
                continue
            if joint.kind == "prismatic":
                levers[index] = 1.0
                continue
            below = path[k + 1:]
            first_offset_in_child_frame = joint.name != PLANAR_BASE_JOINTS[2]
            if not below:
                levers[index] = (geometry.distance_from_axis(joint.axis) if first_offset_in_child_frame
                                 else geometry.radius)
                continue
            offset = below[0].origin[:3, 3]
            if first_offset_in_child_frame:
                offset = offset - (offset @ joint.axis) * joint.axis
            reach = float(np.linalg.norm(offset)) + below[0].travel
            reach += sum(float(np.linalg.norm(j.origin[:3, 3])) + j.travel for j in below[1:])
            levers[index] = reach + geometry.radius
        levers.setflags(write=False)
        self._levers[link] = levers
        return levers

    def pair_lever_arms(self, link_a: str, link_b: str) -> NDArray[np.float64]:
        """Lever arms of the relative motion of two links of the robot (self-collision).

        A joint that moves both links moves them rigidly together, so it cannot change whether
        they intersect: its entry is 0. Every other joint moves one of them, by at most its
        lever arm for that link.
        """
        a, b = self.lever_arms(link_a), self.lever_arms(link_b)
        both = np.zeros(self.dimension, dtype=bool)
        both[list(set(self.moving_joints(link_a)) & set(self.moving_joints(link_b)))] = True
        return np.where(both, 0.0, a + b)

    # -- forward kinematics -------------------------------------------------------------------

    def link_frames(self, q: ArrayLike, base_pose: ArrayLike | None = None) -> dict[str, NDArray[np.float64]]:
        """World frame of every link at configurations q.

        Parameters
        ----------
        q : (n,) or (m, n) float
            Declared joint values.
        base_pose : (4, 4) float, optional
            Pose of the root link (fixed base), or with a planar base the pose applied before
            the planar x, y, yaw (its height and tilt); identity by default.

        Returns
        -------
        dict of link name to (4, 4) or (m, 4, 4) arrays, like q's batch shape.
        """
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        if q.ndim not in (1, 2) or q.shape[-1] != self.dimension:
            raise ConfigurationError(f"configurations need {self.dimension} values ({list(self.joint_names)}), "
                                     f"got {q.shape}")
        q = q.reshape(-1, self.dimension)
        m = len(q)
        base = np.eye(4) if base_pose is None else np.asarray(base_pose, dtype=float)
        frames: dict[str, NDArray[np.float64]] = {}
        if self.planar_base:
            frames[self.root] = np.broadcast_to(np.eye(4), (m, 4, 4)).copy()
        else:
            frames[self.root] = np.broadcast_to(base, (m, 4, 4)).copy()
        for link in self.link_names[1:]:
            joint = self._by_child[link]
            parent = frames[joint.parent]
            index = self._index.get(joint.name)
            value = q[:, index] if index is not None else np.full(m, float(self.frozen.get(joint.name, 0.0)))
            local = joint.origin @ _joint_motion(joint, value)
            if self.planar_base and joint.name == PLANAR_BASE_JOINTS[2]:
                local = local @ base
            frames[link] = parent @ local
        if single:
            return {name: frame[0] for name, frame in frames.items()}
        return frames


def _joint_motion(joint: ChainJoint, value: NDArray[np.float64]) -> NDArray[np.float64]:
    """(m, 4, 4) transforms of a joint at values (m,)."""
    m = len(value)
    motion = np.broadcast_to(np.eye(4), (m, 4, 4)).copy()
    if joint.kind == "prismatic":
        motion[:, :3, 3] = value[:, None] * joint.axis
    elif joint.kind in ("revolute", "continuous"):
        x, y, z = joint.axis
        k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        s, c = np.sin(value)[:, None, None], np.cos(value)[:, None, None]
        motion[:, :3, :3] = np.eye(3) + s * k + (1.0 - c) * (k @ k)  # Rodrigues
    return motion


def _collision_points(collision, urdf: Path, shape_margin: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Points and radii (in the link frame) whose balls' hull holds one URDF collision element."""
    geometry = collision.geometry
    if geometry.box is not None:
        half = 0.5 * np.asarray(geometry.box.size, dtype=float)
        points = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
        radii = np.zeros(len(points))
    elif geometry.sphere is not None:
        points, radii = np.zeros((1, 3)), np.array([float(geometry.sphere.radius)])
    elif getattr(geometry, "capsule", None) is not None:  # not in every yourdfpy
        half = 0.5 * float(geometry.capsule.length)
        points = np.array([[0.0, 0.0, -half], [0.0, 0.0, half]])
        radii = np.full(2, float(geometry.capsule.radius))
    elif geometry.cylinder is not None:
        r, half = float(geometry.cylinder.radius), 0.5 * float(geometry.cylinder.length)
        angles = np.arange(_RIM_POINTS) * (2.0 * math.pi / _RIM_POINTS)
        rim = np.stack([r * np.cos(angles), r * np.sin(angles), np.zeros(_RIM_POINTS)], axis=1)
        points = np.concatenate([rim + [0.0, 0.0, -half], rim + [0.0, 0.0, half]])
        radii = np.full(len(points), r * (1.0 - math.cos(math.pi / _RIM_POINTS)))
    elif geometry.mesh is not None:
        points = _mesh_vertices(geometry.mesh.filename, urdf)
        scale = 1.0 if geometry.mesh.scale is None else np.asarray(geometry.mesh.scale, dtype=float)
        points = points * scale
        radii = np.zeros(len(points))
    else:
        raise FileFormatError(f"a collision element of {urdf} has no geometry yourdfpy understands")
    origin = np.eye(4) if collision.origin is None else np.asarray(collision.origin, dtype=float)
    points = points @ origin[:3, :3].T + origin[:3, 3]
    return points, radii + shape_margin


def _mesh_vertices(filename: str, urdf: Path) -> NDArray[np.float64]:
    import trimesh

    resolved = _resolve_mesh(filename, urdf)
    mesh = trimesh.load(str(resolved), force="mesh")
    vertices = np.asarray(mesh.vertices, dtype=float)
    if not len(vertices):
        raise FileFormatError(f"mesh {resolved} has no vertices")
    return vertices


def _resolve_mesh(filename: str, urdf: Path) -> Path:
    """The mesh file as pybullet finds it: ``package://`` and ``file://`` stripped, then
    relative to the URDF's folder or one of its parents (with or without a package name)."""
    relative = filename.split("://", 1)[1] if "://" in filename else filename
    candidates = [Path(relative)] if Path(relative).is_absolute() else []
    parts = Path(relative).parts
    for folder in (urdf.parent, *urdf.parent.parents):
        candidates.append(folder / relative)
        if filename.startswith("package://") and len(parts) > 1:
            candidates.append(folder / Path(*parts[1:]))  # package://<package>/<path>
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise FileFormatError(f"mesh {filename!r} of {urdf} not found")
