"""Random Voronoi worlds for the mobile manipulator: pure data that round-trips through JSON.

A world is a rectangular floor ``x in [-width/2, width/2]``, ``y in [-length/2, length/2]``
split into rooms, the cells of a bounded Voronoi tessellation of one random point per room.
Every interior cell edge carries a wall; four perimeter walls are centred on the border. A gate
(an opening under a lintel) is cut into every interior edge that can hold one the robot's base
fits through, and the generator verifies on an occupancy grid that the base really fits through
each gate before it reports the gate in :attr:`World.adjacency`.

This module imports neither OMPL, pybullet nor matplotlib: it is the data that the planner, the
pybullet scene and the drawings all read. See ``docs/worlds.md`` for the algorithm, every option
and the JSON schema.
"""

from __future__ import annotations

import hashlib
import json
import math
import numbers
import os
import pathlib
from collections import deque
from dataclasses import dataclass
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy import ndimage
from scipy.spatial import Voronoi

from shrink_sampler.atomic_files import atomic_write_text

__all__ = [
    "BOX_KINDS",
    "Box",
    "Gate",
    "World",
    "WORLD_FORMAT",
    "WORLD_FORMAT_VERSION",
    "base_obstacle_boxes",
    "generate_world",
]

BOX_KINDS: tuple[str, ...] = ("wall", "lintel", "perimeter")
WORLD_FORMAT = "shrink-sampler-world"
WORLD_FORMAT_VERSION = 1

# Voronoi vertices computed from mirrored points land on the border only up to rounding; closer
# than this they are put exactly on it so that no wall ends a hair short of (or past) the border.
_BORDER_SNAP = 1e-9
# Two wall ends closer than this are the same junction (Qhull may split a degenerate vertex).
_JUNCTION_TOLERANCE = 1e-6


# --------------------------------------------------------------------------------------------
# Validation helpers: every one raises ValueError naming the field it was given.
# --------------------------------------------------------------------------------------------


def _finite_float(value: Any, field: str) -> float:
    # bool is an int subclass; a True width is a bug at the caller, not 1.0 m.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{field} must be a real number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise ValueError(f"{field} must be finite, got {result!r}")
    return result


def _positive_float(value: Any, field: str) -> float:
    result = _finite_float(value, field)
    if result <= 0.0:
        raise ValueError(f"{field} must be positive, got {result!r}")
    return result


def _non_negative_float(value: Any, field: str) -> float:
    result = _finite_float(value, field)
    if result < 0.0:
        raise ValueError(f"{field} must be non-negative, got {result!r}")
    return result


def _integer(value: Any, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ValueError(f"{field} must be an integer, got {value!r}")
    return int(value)


def _float_tuple(value: Any, length: int, field: str) -> tuple[float, ...]:
    if isinstance(value, (str, bytes, Mapping)):
        raise ValueError(f"{field} must be a sequence of {length} numbers, got {value!r}")
    try:
        items = value.tolist() if isinstance(value, np.ndarray) else list(value)
    except TypeError:
        raise ValueError(f"{field} must be a sequence of {length} numbers, got {value!r}") from None
    if len(items) != length:
        raise ValueError(f"{field} must have {length} entries, got {len(items)}")
    return tuple(_finite_float(item, f"{field}[{k}]") for k, item in enumerate(items))


# --------------------------------------------------------------------------------------------
# The data
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """A solid box standing in the world: a wall piece, a lintel or a perimeter wall.

    Parameters
    ----------
    center : sequence of 3 floats
        Centre of the box in the world frame (x, y, z), metres.
    size : sequence of 3 floats
        Full extents (along the box's own x, y, z axes), metres, all positive. For walls the
        box's x axis runs along the wall, y across it (the thickness), z up.
    yaw : float
        Rotation about the vertical axis, radians.
    kind : {"wall", "lintel", "perimeter"}
        ``"wall"`` for interior wall pieces, ``"lintel"`` for the part of a wall left above a
        gate, ``"perimeter"`` for the four border walls.

    Arrays and lists are accepted and stored as tuples of floats so that equality and hashing
    work; use :meth:`center_array` / :meth:`size_array` for numpy.
    """

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    kind: str

    def __post_init__(self) -> None:
        center = _float_tuple(self.center, 3, "center")
        size = _float_tuple(self.size, 3, "size")
        for axis, extent in zip("xyz", size):
            if extent <= 0.0:
                raise ValueError(f"size.{axis} must be positive, got {extent!r}")
        yaw = _finite_float(self.yaw, "yaw")
        if self.kind not in BOX_KINDS:
            raise ValueError(f"kind must be one of {BOX_KINDS}, got {self.kind!r}")
        object.__setattr__(self, "center", center)
        object.__setattr__(self, "size", size)
        object.__setattr__(self, "yaw", yaw)

    @property
    def z_min(self) -> float:
        """Height of the box's underside above the floor, metres."""
        return self.center[2] - 0.5 * self.size[2]

    @property
    def z_max(self) -> float:
        """Height of the box's top above the floor, metres."""
        return self.center[2] + 0.5 * self.size[2]

    def center_array(self) -> np.ndarray:
        """Centre as a numpy array, shape (3,)."""
        return np.array(self.center, dtype=float)

    def size_array(self) -> np.ndarray:
        """Full extents as a numpy array, shape (3,)."""
        return np.array(self.size, dtype=float)

    def footprint_corners(self) -> np.ndarray:
        """Corners of the box's footprint on the floor, counter-clockwise, shape (4, 2)."""
        half_x, half_y = 0.5 * self.size[0], 0.5 * self.size[1]
        local = np.array([[-half_x, -half_y], [half_x, -half_y], [half_x, half_y], [-half_x, half_y]])
        cos_yaw, sin_yaw = math.cos(self.yaw), math.sin(self.yaw)
        rotation = np.array([[cos_yaw, -sin_yaw], [sin_yaw, cos_yaw]])
        return local @ rotation.T + np.array(self.center[:2])

    def footprint_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance from floor points to the box's footprint (negative inside).

        Parameters
        ----------
        points : ndarray, shape (m, 2) or (2,)
            Points on the floor, metres.

        Returns
        -------
        ndarray, shape (m,) (or a float array of shape () for a single point)
        """
        points = np.asarray(points, dtype=float)
        return _rectangle_signed_distance(
            points, np.array(self.center[:2]), 0.5 * np.array(self.size[:2]), self.yaw
        )


@dataclass(frozen=True)
class Gate:
    """An opening in an interior wall the base can drive through, under a lintel.

    Parameters
    ----------
    rooms : (int, int)
        The two rooms joined by the gate, indices into :attr:`World.room_points`, stored in
        increasing order.
    center : sequence of 2 floats
        Centre of the opening on the wall's centreline (x, y), metres.
    width : float
        Width of the opening along the wall, metres.
    lintel_height : float
        Height of the lintel's underside above the floor, metres (the clear height).
    yaw : float
        Direction of the wall the gate is cut into, radians (same as its wall pieces).
    """

    rooms: tuple[int, int]
    center: tuple[float, float]
    width: float
    lintel_height: float
    yaw: float

    def __post_init__(self) -> None:
        if isinstance(self.rooms, (str, bytes, Mapping)):
            raise ValueError(f"rooms must be a pair of room indices, got {self.rooms!r}")
        try:
            pair = list(self.rooms)
        except TypeError:
            raise ValueError(f"rooms must be a pair of room indices, got {self.rooms!r}") from None
        if len(pair) != 2:
            raise ValueError(f"rooms must be a pair of room indices, got {self.rooms!r}")
        first, second = (_integer(room, f"rooms[{k}]") for k, room in enumerate(pair))
        if first == second:
            raise ValueError(f"rooms must name two different rooms, got {self.rooms!r}")
        if min(first, second) < 0:
            raise ValueError(f"rooms must be non-negative room indices, got {self.rooms!r}")
        object.__setattr__(self, "rooms", (min(first, second), max(first, second)))
        object.__setattr__(self, "center", _float_tuple(self.center, 2, "center"))
        object.__setattr__(self, "width", _positive_float(self.width, "width"))
        object.__setattr__(self, "lintel_height", _positive_float(self.lintel_height, "lintel_height"))
        object.__setattr__(self, "yaw", _finite_float(self.yaw, "yaw"))

    def endpoints(self) -> np.ndarray:
        """The two ends of the opening on the wall's centreline, shape (2, 2)."""
        direction = np.array([math.cos(self.yaw), math.sin(self.yaw)])
        center = np.array(self.center)
        return np.stack([center - 0.5 * self.width * direction, center + 0.5 * self.width * direction])


_WORLD_KEYS = (
    "format",
    "version",
    "seed",
    "width",
    "length",
    "wall_height",
    "wall_thickness",
    "room_points",
    "boxes",
    "gates",
)


@dataclass(frozen=True)
class World:
    """A generated world: the floor, its rooms, the boxes standing on it and the gates.

    Parameters
    ----------
    seed : int
        Seed the world was generated from (kept for the record; the data is self-contained).
    width, length : float
        Floor extents along x and y, metres; the floor is centred on the origin.
    wall_height, wall_thickness : float
        Height and thickness of every wall, metres.
    room_points : sequence of (x, y), shape (n, 2)
        The generating point of each room; room ``k`` is the Voronoi cell of point ``k``.
    boxes : sequence of Box
        Every solid in the world (walls, lintels, perimeter).
    gates : sequence of Gate
        Every opening; each joins two rooms.
    """

    seed: int
    width: float
    length: float
    wall_height: float
    wall_thickness: float
    room_points: tuple[tuple[float, float], ...]
    boxes: tuple[Box, ...]
    gates: tuple[Gate, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", _integer(self.seed, "seed"))
        width = _positive_float(self.width, "width")
        length = _positive_float(self.length, "length")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "wall_height", _positive_float(self.wall_height, "wall_height"))
        object.__setattr__(self, "wall_thickness", _positive_float(self.wall_thickness, "wall_thickness"))

        if isinstance(self.room_points, np.ndarray):
            raw_points = self.room_points.tolist()
        else:
            raw_points = list(self.room_points)
        points = tuple(
            _float_tuple(point, 2, f"room_points[{k}]") for k, point in enumerate(raw_points)
        )
        if len(points) < 1:
            raise ValueError("room_points must hold at least one room point")
        for k, (x, y) in enumerate(points):
            if not (-0.5 * width <= x <= 0.5 * width and -0.5 * length <= y <= 0.5 * length):
                raise ValueError(f"room_points[{k}] = {(x, y)} lies outside the floor")
        object.__setattr__(self, "room_points", points)

        boxes = tuple(self.boxes)
        for k, box in enumerate(boxes):
            if not isinstance(box, Box):
                raise ValueError(f"boxes[{k}] must be a Box, got {type(box).__name__}")
        object.__setattr__(self, "boxes", boxes)

        gates = tuple(self.gates)
        for k, gate in enumerate(gates):
            if not isinstance(gate, Gate):
                raise ValueError(f"gates[{k}] must be a Gate, got {type(gate).__name__}")
            if gate.rooms[1] >= len(points):
                raise ValueError(
                    f"gates[{k}].rooms = {gate.rooms} names a room beyond the {len(points)} rooms"
                )
        object.__setattr__(self, "gates", gates)

    # ---- derived views ---------------------------------------------------------------------

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Floor bounds ``(xmin, xmax, ymin, ymax)``, metres."""
        return (-0.5 * self.width, 0.5 * self.width, -0.5 * self.length, 0.5 * self.length)

    @property
    def room_count(self) -> int:
        """Number of rooms."""
        return len(self.room_points)

    @property
    def adjacency(self) -> tuple[tuple[int, int], ...]:
        """Room pairs ``(a, b)`` with ``a < b`` joined by at least one gate, sorted."""
        return tuple(sorted({gate.rooms for gate in self.gates}))

    def neighbours(self) -> dict[int, tuple[int, ...]]:
        """Rooms reachable in one step through a gate, for every room (sorted tuples)."""
        neighbour_sets: dict[int, set[int]] = {room: set() for room in range(self.room_count)}
        for first, second in self.adjacency:
            neighbour_sets[first].add(second)
            neighbour_sets[second].add(first)
        return {room: tuple(sorted(rooms)) for room, rooms in neighbour_sets.items()}

    def room_points_array(self) -> np.ndarray:
        """Room generating points, shape (n, 2)."""
        return np.array(self.room_points, dtype=float).reshape(-1, 2)

    def boxes_of_kind(self, *kinds: str) -> tuple[Box, ...]:
        """The boxes whose kind is one of ``kinds`` (all boxes if none given)."""
        for kind in kinds:
            if kind not in BOX_KINDS:
                raise ValueError(f"kind must be one of {BOX_KINDS}, got {kind!r}")
        return tuple(box for box in self.boxes if not kinds or box.kind in kinds)

    def box_arrays(self, *kinds: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Boxes (optionally only some kinds) as arrays.

        Returns
        -------
        centers : ndarray, shape (m, 3)
        sizes : ndarray, shape (m, 3)
            Full extents.
        yaws : ndarray, shape (m,)
        """
        selected = self.boxes_of_kind(*kinds)
        centers = np.array([box.center for box in selected], dtype=float).reshape(-1, 3)
        sizes = np.array([box.size for box in selected], dtype=float).reshape(-1, 3)
        yaws = np.array([box.yaw for box in selected], dtype=float).reshape(-1)
        return centers, sizes, yaws

    def room_of(self, points: np.ndarray) -> np.ndarray:
        """Room index of floor points (nearest generating point), shape (m,) for (m, 2) input."""
        points = np.asarray(points, dtype=float)
        single = points.ndim == 1
        points = points.reshape(-1, 2)
        squared = ((points[:, None, :] - self.room_points_array()[None, :, :]) ** 2).sum(axis=-1)
        rooms = np.argmin(squared, axis=1)
        return rooms[0] if single else rooms

    # ---- serialisation ---------------------------------------------------------------------

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict (lists, floats, ints, strings); see docs/worlds.md."""
        return {
            "format": WORLD_FORMAT,
            "version": WORLD_FORMAT_VERSION,
            "seed": self.seed,
            "width": self.width,
            "length": self.length,
            "wall_height": self.wall_height,
            "wall_thickness": self.wall_thickness,
            "room_points": [list(point) for point in self.room_points],
            "boxes": [
                {"center": list(box.center), "size": list(box.size), "yaw": box.yaw, "kind": box.kind}
                for box in self.boxes
            ],
            "gates": [
                {
                    "rooms": list(gate.rooms),
                    "center": list(gate.center),
                    "width": gate.width,
                    "lintel_height": gate.lintel_height,
                    "yaw": gate.yaw,
                }
                for gate in self.gates
            ],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "World":
        """Rebuild a world from :meth:`to_dict` output, validating every field.

        Raises
        ------
        ValueError
            Naming the missing, unexpected or bad field (e.g. ``boxes[3].size``).
        """
        _require_fields(data, _WORLD_KEYS, "world data")
        if data["format"] != WORLD_FORMAT:
            raise ValueError(f"format must be {WORLD_FORMAT!r}, got {data['format']!r}")
        if data["version"] != WORLD_FORMAT_VERSION or isinstance(data["version"], bool):
            raise ValueError(f"version must be {WORLD_FORMAT_VERSION}, got {data['version']!r}")
        for key in ("room_points", "boxes", "gates"):
            if not isinstance(data[key], list):
                raise ValueError(f"{key} must be a list, got {type(data[key]).__name__}")

        boxes = []
        for k, entry in enumerate(data["boxes"]):
            boxes.append(_rebuild(Box, entry, ("center", "size", "yaw", "kind"), f"boxes[{k}]"))
        gates = []
        for k, entry in enumerate(data["gates"]):
            gates.append(
                _rebuild(Gate, entry, ("rooms", "center", "width", "lintel_height", "yaw"), f"gates[{k}]")
            )
        return cls(
            seed=data["seed"],
            width=data["width"],
            length=data["length"],
            wall_height=data["wall_height"],
            wall_thickness=data["wall_thickness"],
            room_points=data["room_points"],
            boxes=tuple(boxes),
            gates=tuple(gates),
        )

    def to_json(self, *, indent: int | None = None) -> str:
        """JSON text with sorted keys; compact unless ``indent`` is given. Exact round trip."""
        separators = (",", ":") if indent is None else (",", ": ")
        return json.dumps(self.to_dict(), sort_keys=True, separators=separators, indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> "World":
        """Parse :meth:`to_json` output; ValueError for malformed JSON or a bad field."""
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, TypeError) as error:
            raise ValueError(f"world JSON is malformed: {error}") from None
        return cls.from_dict(data)

    def save(self, path: str | os.PathLike[str]) -> pathlib.Path:
        """Write the world as indented JSON, atomically (temp file in the same folder + replace).

        Returns
        -------
        pathlib.Path
            The path written.
        """
        path = pathlib.Path(path)
        return atomic_write_text(path, self.to_json(indent=1) + "\n")

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> "World":
        """Read a world saved by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            If there is no such file.
        ValueError
            If the file is not valid UTF-8 JSON or does not describe a valid world.
        """
        path = pathlib.Path(path)
        raw = path.read_bytes()
        try:
            return cls.from_json(raw.decode("utf-8"))
        except UnicodeDecodeError as error:
            raise ValueError(f"{path}: world file is not UTF-8 text: {error}") from None
        except ValueError as error:
            raise ValueError(f"{path}: {error}") from None

    def signature(self) -> str:
        """SHA-256 hex digest of the canonical (compact, sorted-key) JSON.

        Equal worlds give equal signatures in any process; use it to refuse data (e.g. a saved
        tree) that was made for another world.
        """
        return hashlib.sha256(self.to_json().encode("utf-8")).hexdigest()


def _require_fields(entry: Any, fields: Sequence[str], where: str) -> None:
    """Raise ValueError unless ``entry`` is a mapping with exactly ``fields``."""
    if not isinstance(entry, Mapping):
        raise ValueError(f"{where} must be a JSON object, got {type(entry).__name__}")
    missing = [name for name in fields if name not in entry]
    if missing:
        raise ValueError(f"{where} is missing field(s): {', '.join(missing)}")
    unexpected = sorted(str(name) for name in entry if name not in fields)
    if unexpected:
        raise ValueError(f"{where} has unexpected field(s): {', '.join(unexpected)}")


def _rebuild(kind: type, entry: Any, fields: Sequence[str], where: str) -> Any:
    """Construct ``kind`` from a dict with exactly ``fields``, prefixing errors with ``where``."""
    _require_fields(entry, fields, where)
    try:
        return kind(**{name: entry[name] for name in fields})
    except ValueError as error:
        raise ValueError(f"{where}.{error}") from None


def base_obstacle_boxes(world: World, base_height: float = 0.5) -> tuple[Box, ...]:
    """The boxes the robot's base can hit: those reaching below the base's top.

    Parameters
    ----------
    world : World
    base_height : float
        Height of the base's top above the floor, metres (0.5 for our robot).

    Returns
    -------
    tuple of Box
        Walls and perimeter walls; lintels (whose underside is above the base) are left out.
    """
    base_height = _positive_float(base_height, "base_height")
    return tuple(box for box in world.boxes if box.z_min < base_height)


# --------------------------------------------------------------------------------------------
# Geometry on the floor
# --------------------------------------------------------------------------------------------


def _rectangle_signed_distance(
    points: np.ndarray, center: np.ndarray, half_extents: np.ndarray, yaw: float
) -> np.ndarray:
    """Signed distance from points (..., 2) to a rotated rectangle (negative inside)."""
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    offset = points - center
    # Rotate into the rectangle's frame, where it is axis-aligned and centred.
    local_x = np.abs(offset[..., 0] * cos_yaw + offset[..., 1] * sin_yaw) - half_extents[0]
    local_y = np.abs(-offset[..., 0] * sin_yaw + offset[..., 1] * cos_yaw) - half_extents[1]
    outside = np.hypot(np.maximum(local_x, 0.0), np.maximum(local_y, 0.0))
    inside = np.minimum(np.maximum(local_x, local_y), 0.0)
    return outside + inside


def _blocked_grid(
    boxes: Iterable[Box], bounds: tuple[float, float, float, float], resolution: float, inflation: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid cells (cell centres) closer than ``inflation`` to any box footprint.

    Returns
    -------
    blocked : ndarray of bool, shape (ny, nx)
    xs : ndarray, shape (nx,)
        Cell-centre x coordinates.
    ys : ndarray, shape (ny,)
        Cell-centre y coordinates.
    """
    xmin, xmax, ymin, ymax = bounds
    nx = max(1, int(math.ceil((xmax - xmin) / resolution - 1e-9)))
    ny = max(1, int(math.ceil((ymax - ymin) / resolution - 1e-9)))
    xs = xmin + (np.arange(nx) + 0.5) * resolution
    ys = ymin + (np.arange(ny) + 0.5) * resolution
    blocked = np.zeros((ny, nx), dtype=bool)
    for box in boxes:
        # Only the window the inflated footprint can reach is evaluated: walls are thin and long.
        corners = box.footprint_corners()
        low = corners.min(axis=0) - inflation
        high = corners.max(axis=0) + inflation
        i0 = max(0, int(math.floor((low[0] - xmin) / resolution)))
        i1 = min(nx, int(math.ceil((high[0] - xmin) / resolution)) + 1)
        j0 = max(0, int(math.floor((low[1] - ymin) / resolution)))
        j1 = min(ny, int(math.ceil((high[1] - ymin) / resolution)) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        grid_x, grid_y = np.meshgrid(xs[i0:i1], ys[j0:j1])
        distance = box.footprint_distance(np.stack([grid_x, grid_y], axis=-1))
        blocked[j0:j1, i0:i1] |= distance < inflation
    return blocked, xs, ys


# --------------------------------------------------------------------------------------------
# Generation
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Edge:
    """An interior Voronoi edge between rooms ``rooms`` from ``start`` to ``end`` (both (2,))."""

    rooms: tuple[int, int]
    start: np.ndarray
    end: np.ndarray

    @property
    def length(self) -> float:
        return float(np.hypot(*(self.end - self.start)))

    @property
    def direction(self) -> np.ndarray:
        return (self.end - self.start) / self.length


@dataclass(frozen=True)
class _GateCut:
    """Where a gate is cut into an edge: distances from the edge start along it."""

    opening_start: float
    opening_end: float
    lintel_height: float


def _interior_edges(points: np.ndarray, bounds: tuple[float, float, float, float]) -> list[_Edge]:
    """Edges between the bounded Voronoi cells of ``points`` (n, 2), sorted by room pair."""
    xmin, xmax, ymin, ymax = bounds
    x, y = points[:, 0], points[:, 1]
    # Reflecting the points across each border makes the border the bisector between every
    # point and its mirror image, so inside the floor the original cells are cut exactly by it.
    mirrored = np.concatenate(
        [
            points,
            np.column_stack([2 * xmin - x, y]),
            np.column_stack([2 * xmax - x, y]),
            np.column_stack([x, 2 * ymin - y]),
            np.column_stack([x, 2 * ymax - y]),
        ]
    )
    diagram = Voronoi(mirrored)
    count = len(points)
    edges = []
    for (first, second), vertex_ids in zip(diagram.ridge_points, diagram.ridge_vertices):
        if first >= count or second >= count:
            continue  # a border piece (point and its mirror) or entirely outside the floor
        if -1 in vertex_ids:
            raise RuntimeError("unbounded ridge between two original points; mirroring failed")
        ends = diagram.vertices[vertex_ids].copy()
        ends[:, 0] = np.clip(ends[:, 0], xmin, xmax)
        ends[:, 1] = np.clip(ends[:, 1], ymin, ymax)
        for limit, axis in ((xmin, 0), (xmax, 0), (ymin, 1), (ymax, 1)):
            near = np.abs(ends[:, axis] - limit) < _BORDER_SNAP
            ends[near, axis] = limit
        pair = (int(min(first, second)), int(max(first, second)))
        edges.append(_Edge(pair, ends[0], ends[1]))
    edges.sort(key=lambda edge: edge.rooms)
    return edges


def _on_border(point: np.ndarray, bounds: tuple[float, float, float, float]) -> list[np.ndarray]:
    """Unit directions of the perimeter wall(s) through ``point`` (empty if not on the border)."""
    xmin, xmax, ymin, ymax = bounds
    directions = []
    if abs(point[0] - xmin) < _JUNCTION_TOLERANCE or abs(point[0] - xmax) < _JUNCTION_TOLERANCE:
        directions += [np.array([0.0, 1.0]), np.array([0.0, -1.0])]
    if abs(point[1] - ymin) < _JUNCTION_TOLERANCE or abs(point[1] - ymax) < _JUNCTION_TOLERANCE:
        directions += [np.array([1.0, 0.0]), np.array([-1.0, 0.0])]
    return directions


def _junction_margin(
    edges: Sequence[_Edge],
    edge_index: int,
    at_start: bool,
    bounds: tuple[float, float, float, float],
    half_thickness: float,
    passage_radius: float,
    end_margin: float,
) -> float:
    """Distance to keep a gate from one end of an edge so the walls meeting there leave room.

    A wall meeting ours at a sharp angle ``theta`` narrows the approach to a gate near the
    junction: a base of radius ``passage_radius`` crossing our wall at distance ``s`` from the
    junction stays ``s sin(theta)`` from that wall's centreline, so it needs
    ``s >= (passage_radius + half_thickness) / sin(theta)`` while also staying
    ``passage_radius`` clear of the end of our own wall piece.
    """
    edge = edges[edge_index]
    corner = edge.start if at_start else edge.end
    inward = edge.direction if at_start else -edge.direction
    other_directions = list(_on_border(corner, bounds))
    for other_index, other in enumerate(edges):
        if other_index == edge_index:
            continue
        for other_corner, other_far in ((other.start, other.end), (other.end, other.start)):
            if np.hypot(*(other_corner - corner)) < _JUNCTION_TOLERANCE:
                other_directions.append((other_far - other_corner) / other.length)
    margin = end_margin
    for direction in other_directions:
        cos_angle = float(np.clip(np.dot(inward, direction), -1.0, 1.0))
        if cos_angle <= 0.0:
            continue  # the other wall turns away (angle >= 90 degrees): it cannot narrow the gate
        sin_angle = math.sqrt(max(1.0 - cos_angle**2, 1e-12))
        margin = max(margin, (passage_radius + half_thickness) / sin_angle - passage_radius)
    return margin


def _wall_box(start: np.ndarray, end: np.ndarray, thickness: float, z_low: float, z_high: float, kind: str) -> Box:
    """A box along the segment ``start``-``end`` (both (2,)) between heights z_low and z_high."""
    along = end - start
    middle = 0.5 * (start + end)
    return Box(
        center=(float(middle[0]), float(middle[1]), 0.5 * (z_low + z_high)),
        size=(float(np.hypot(*along)), thickness, z_high - z_low),
        yaw=math.atan2(float(along[1]), float(along[0])),
        kind=kind,
    )


def _perimeter_boxes(width: float, length: float, thickness: float, height: float) -> list[Box]:
    """Four walls centred on the border; the long ones cover the corners."""
    half_w, half_l = 0.5 * width, 0.5 * length
    centre_z = 0.5 * height
    return [
        Box((0.0, -half_l, centre_z), (width + thickness, thickness, height), 0.0, "perimeter"),
        Box((0.0, half_l, centre_z), (width + thickness, thickness, height), 0.0, "perimeter"),
        Box((-half_w, 0.0, centre_z), (thickness, length - thickness, height), 0.0, "perimeter"),
        Box((half_w, 0.0, centre_z), (thickness, length - thickness, height), 0.0, "perimeter"),
    ]


def _build_boxes_and_gates(
    edges: Sequence[_Edge],
    cuts: Mapping[int, _GateCut],
    width: float,
    length: float,
    thickness: float,
    height: float,
) -> tuple[list[Box], list[Gate]]:
    boxes = _perimeter_boxes(width, length, thickness, height)
    gates = []
    for edge_index, edge in enumerate(edges):
        cut = cuts.get(edge_index)
        if cut is None:
            boxes.append(_wall_box(edge.start, edge.end, thickness, 0.0, height, "wall"))
            continue
        direction = edge.direction
        opening_start = edge.start + cut.opening_start * direction
        opening_end = edge.start + cut.opening_end * direction
        boxes.append(_wall_box(edge.start, opening_start, thickness, 0.0, height, "wall"))
        boxes.append(_wall_box(opening_end, edge.end, thickness, 0.0, height, "wall"))
        boxes.append(_wall_box(opening_start, opening_end, thickness, cut.lintel_height, height, "lintel"))
        centre = 0.5 * (opening_start + opening_end)
        gates.append(
            Gate(
                rooms=edge.rooms,
                center=(float(centre[0]), float(centre[1])),
                width=cut.opening_end - cut.opening_start,
                lintel_height=cut.lintel_height,
                yaw=math.atan2(float(direction[1]), float(direction[0])),
            )
        )
    return boxes, gates


def _impassable_gates(
    boxes: Sequence[Box],
    gates: Sequence[Gate],
    room_points: np.ndarray,
    bounds: tuple[float, float, float, float],
    passage_radius: float,
    base_height: float,
    resolution: float,
) -> list[int]:
    """Indices of gates through which a disc of ``passage_radius`` cannot go room to room.

    The disc's centre may only visit grid cells whose centre is at least
    ``passage_radius + resolution / 2`` from every box below ``base_height``: a 4-connected
    step is ``resolution`` long, so every point of it is then at least ``passage_radius`` away
    and the discrete path is a real one. A gate is passable if the generating points of its two
    rooms are connected within those two rooms' cells.
    """
    obstacles = [box for box in boxes if box.z_min < base_height]
    blocked, xs, ys = _blocked_grid(obstacles, bounds, resolution, passage_radius + 0.5 * resolution)
    grid_x, grid_y = np.meshgrid(xs, ys)
    # Nearest room point per cell, one room at a time: an (cells, rooms) array is much slower.
    room_of_cell = np.zeros(blocked.shape, dtype=np.intp)
    nearest = np.full(blocked.shape, np.inf)
    for room, (x, y) in enumerate(room_points):
        squared = (grid_x - x) ** 2 + (grid_y - y) ** 2
        closer = squared < nearest
        room_of_cell[closer] = room
        nearest[closer] = squared[closer]
    seed_cells = [
        (
            min(len(ys) - 1, int((y - bounds[2]) / resolution)),
            min(len(xs) - 1, int((x - bounds[0]) / resolution)),
        )
        for x, y in room_points
    ]
    failing = []
    for gate_index, gate in enumerate(gates):
        first, second = gate.rooms
        region = ~blocked & ((room_of_cell == first) | (room_of_cell == second))
        rows = np.flatnonzero(region.any(axis=1))
        columns = np.flatnonzero(region.any(axis=0))
        if rows.size == 0:
            failing.append(gate_index)
            continue
        row0, column0 = rows[0], columns[0]
        labels, _ = ndimage.label(region[row0 : rows[-1] + 1, column0 : columns[-1] + 1])
        (row_a, column_a), (row_b, column_b) = seed_cells[first], seed_cells[second]
        label_first = labels[row_a - row0, column_a - column0] if region[row_a, column_a] else 0
        label_second = labels[row_b - row0, column_b - column0] if region[row_b, column_b] else -1
        if label_first == 0 or label_first != label_second:
            failing.append(gate_index)
    return failing


def _connected(room_count: int, adjacency: Iterable[tuple[int, int]]) -> bool:
    neighbours: dict[int, list[int]] = {room: [] for room in range(room_count)}
    for first, second in adjacency:
        neighbours[first].append(second)
        neighbours[second].append(first)
    seen = {0}
    queue = deque([0])
    while queue:
        for other in neighbours[queue.popleft()]:
            if other not in seen:
                seen.add(other)
                queue.append(other)
    return len(seen) == room_count


def _draw_room_points(
    rng: np.random.Generator,
    rooms: int,
    bounds: tuple[float, float, float, float],
    border_gap: float,
    min_separation: float,
    candidates_per_room: int,
) -> np.ndarray | None:
    """Draw room points one by one, redrawing any too close to the border or another point.

    Returns the points (rooms, 2), or None if ``candidates_per_room * rooms`` draws did not
    place them all.
    """
    xmin, xmax, ymin, ymax = bounds
    low = np.array([xmin + border_gap, ymin + border_gap])
    high = np.array([xmax - border_gap, ymax - border_gap])
    placed: list[np.ndarray] = []
    for _ in range(candidates_per_room * rooms):
        candidate = rng.uniform(low, high)
        if all(np.hypot(*(candidate - other)) >= min_separation for other in placed):
            placed.append(candidate)
            if len(placed) == rooms:
                return np.array(placed)
    return None


def generate_world(
    seed: int,
    rooms: int = 6,
    width: float = 10.0,
    length: float = 6.0,
    *,
    wall_height: float = 2.0,
    wall_thickness: float = 0.1,
    clearance: float = 0.4,
    gate_min_width: float = 0.6,
    gate_width_fraction: float = 0.8,
    gate_end_margin: float = 0.1,
    lintel_height_range: tuple[float, float] = (0.9, 1.75),
    base_radius: float = 0.2,
    base_height: float = 0.5,
    passage_clearance: float = 0.05,
    min_wall_length: float = 0.1,
    check_resolution: float = 0.02,
    max_attempts: int = 100,
) -> World:
    """Generate a random Voronoi world in which every room is reachable from every other.

    Parameters
    ----------
    seed : int
        Non-negative seed of the ``numpy.random.default_rng`` that draws everything.
    rooms : int
        Number of rooms (>= 2).
    width, length : float
        Floor extents along x and y, metres; x in [-width/2, width/2], y in [-length/2, length/2].
    wall_height, wall_thickness : float
        Of every wall, metres.
    clearance : float
        Least distance from each room point to every wall face, metres (0.4: the upright robot,
        base radius 0.2, stands at a room point with 0.2 to spare).
    gate_min_width : float
        Narrowest gate, metres.
    gate_width_fraction : float
        A gate is at most this fraction of (edge length - 2 * gate_end_margin) wide.
    gate_end_margin : float
        Least distance from a gate to either end of its edge, metres; more where another wall
        meets the edge at a sharp angle.
    lintel_height_range : (float, float)
        Lintel underside heights are uniform in this range, metres.
    base_radius, base_height : float
        The robot's base cylinder, metres; lintels must clear the base.
    passage_clearance : float
        A gate counts only if a disc of radius ``base_radius + passage_clearance`` can go
        through it from one room point to the other.
    min_wall_length : float
        Draws with an interior Voronoi edge shorter than this are redrawn (no wall slivers).
    check_resolution : float
        Cell size of the occupancy grid used to verify the gates, metres.
    max_attempts : int
        Number of complete redraws of the room points before giving up.

    Returns
    -------
    World

    Raises
    ------
    ValueError
        For a bad argument (naming it), or if no valid world was found in ``max_attempts``
        draws ("world too small for N rooms").
    """
    seed = _integer(seed, "seed")
    if seed < 0:
        raise ValueError(f"seed must be non-negative, got {seed}")
    rooms = _integer(rooms, "rooms")
    if rooms < 2:
        raise ValueError(f"rooms must be at least 2, got {rooms}")
    width = _positive_float(width, "width")
    length = _positive_float(length, "length")
    wall_height = _positive_float(wall_height, "wall_height")
    wall_thickness = _positive_float(wall_thickness, "wall_thickness")
    clearance = _non_negative_float(clearance, "clearance")
    gate_min_width = _positive_float(gate_min_width, "gate_min_width")
    gate_width_fraction = _positive_float(gate_width_fraction, "gate_width_fraction")
    if gate_width_fraction > 1.0:
        raise ValueError(f"gate_width_fraction must be at most 1, got {gate_width_fraction}")
    gate_end_margin = _positive_float(gate_end_margin, "gate_end_margin")
    lintel_low, lintel_high = _float_tuple(lintel_height_range, 2, "lintel_height_range")
    base_radius = _positive_float(base_radius, "base_radius")
    base_height = _positive_float(base_height, "base_height")
    passage_clearance = _non_negative_float(passage_clearance, "passage_clearance")
    min_wall_length = _positive_float(min_wall_length, "min_wall_length")
    check_resolution = _positive_float(check_resolution, "check_resolution")
    max_attempts = _integer(max_attempts, "max_attempts")
    if max_attempts < 1:
        raise ValueError(f"max_attempts must be at least 1, got {max_attempts}")
    if not base_height < lintel_low <= lintel_high < wall_height:
        raise ValueError(
            "lintel_height_range must satisfy base_height < low <= high < wall_height, got "
            f"{(lintel_low, lintel_high)} with base_height={base_height}, wall_height={wall_height}"
        )
    passage_radius = base_radius + passage_clearance
    if gate_min_width <= 2.0 * passage_radius:
        raise ValueError(
            f"gate_min_width ({gate_min_width}) must exceed 2 * (base_radius + passage_clearance) "
            f"= {2.0 * passage_radius}, or no gate would let the base through"
        )
    if clearance < passage_radius + check_resolution:
        # The gate check starts its flood fill at the room points: they must be free cells.
        raise ValueError(
            f"clearance ({clearance}) must be at least base_radius + passage_clearance + "
            f"check_resolution = {passage_radius + check_resolution}"
        )

    half_thickness = 0.5 * wall_thickness
    bounds = (-0.5 * width, 0.5 * width, -0.5 * length, 0.5 * length)
    # A room point `clearance` from every wall face: the perimeter walls are centred on the
    # border, and a point is |p - q| / 2 from the bisector with its nearest neighbour q, which
    # is the closest of its cell's edges.
    border_gap = clearance + half_thickness
    min_separation = 2.0 * (clearance + half_thickness)
    too_small = (
        f"world too small for {rooms} rooms: a {width} x {length} m floor cannot hold {rooms} room "
        f"points {clearance} m clear of every wall"
    )
    if width <= 2.0 * border_gap or length <= 2.0 * border_gap:
        raise ValueError(too_small)
    # Discs of radius min_separation / 2 around the points are disjoint and lie in the floor
    # shrunk by border_gap and grown back by that radius; more discs than fit is hopeless.
    disc_radius = 0.5 * min_separation
    usable_area = (width - 2.0 * border_gap + 2.0 * disc_radius) * (length - 2.0 * border_gap + 2.0 * disc_radius)
    if rooms * math.pi * disc_radius**2 > usable_area:
        raise ValueError(too_small)

    rng = np.random.default_rng(seed)
    for _ in range(max_attempts):
        points = _draw_room_points(rng, rooms, bounds, border_gap, min_separation, candidates_per_room=50)
        if points is None:
            continue
        edges = _interior_edges(points, bounds)
        if any(edge.length < min_wall_length for edge in edges):
            continue

        cuts: dict[int, _GateCut] = {}
        for edge_index, edge in enumerate(edges):
            margin_start = _junction_margin(
                edges, edge_index, True, bounds, half_thickness, passage_radius, gate_end_margin
            )
            margin_end = _junction_margin(
                edges, edge_index, False, bounds, half_thickness, passage_radius, gate_end_margin
            )
            widest = min(
                gate_width_fraction * (edge.length - 2.0 * gate_end_margin),
                edge.length - margin_start - margin_end,
            )
            if widest < gate_min_width:
                continue  # edge too short for a gate
            gate_width = rng.uniform(gate_min_width, widest)
            opening_start = rng.uniform(margin_start, edge.length - margin_end - gate_width)
            lintel_height = rng.uniform(lintel_low, lintel_high)
            cuts[edge_index] = _GateCut(opening_start, opening_start + gate_width, lintel_height)

        # Drop gates the base cannot actually pass (walls may still crowd them) until the rest
        # all pass; dropping restores a whole wall, which can only block more, hence the loop.
        while True:
            boxes, gates = _build_boxes_and_gates(edges, cuts, width, length, wall_thickness, wall_height)
            failing = _impassable_gates(
                boxes, gates, points, bounds, passage_radius, base_height, check_resolution
            )
            if not failing:
                break
            cut_edges = sorted(cuts)
            for gate_index in failing:
                del cuts[cut_edges[gate_index]]

        if not _connected(rooms, (gate.rooms for gate in gates)):
            continue
        return World(
            seed=seed,
            width=width,
            length=length,
            wall_height=wall_height,
            wall_thickness=wall_thickness,
            room_points=tuple((float(x), float(y)) for x, y in points),
            boxes=tuple(boxes),
            gates=tuple(gates),
        )
    raise ValueError(f"{too_small} (no valid draw in {max_attempts} attempts)")
