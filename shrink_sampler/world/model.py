"""The world as data: boxes, gates and the world that holds them, with exact JSON round trips.

A world is a rectangular floor ``x in [-width/2, width/2]``, ``y in [-length/2, length/2]``
split into rooms, the solid boxes standing on it (walls, lintels over gates, the perimeter)
and the gates that join the rooms. :mod:`shrink_sampler.world.voronoi_rooms` generates such
worlds; this module only holds, checks and serialises them. See ``docs/worlds.md`` for the
JSON schema.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import pathlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.robot.model import BASE_HEIGHT
from shrink_sampler.validation import require_fields
from shrink_sampler.world.fields import finite_float, float_tuple, integer, positive_float
from shrink_sampler.world.floor_geometry import rectangle_signed_distance
from shrink_sampler.world.ids import checked_ids, default_box_ids, default_gate_ids, entry_ids

if TYPE_CHECKING:
    from shrink_sampler.world.edits import Edit, EditOrigin

__all__ = [
    "BOX_KINDS",
    "Box",
    "Gate",
    "World",
    "WORLD_FORMAT",
    "WORLD_FORMAT_VERSION",
    "base_obstacle_boxes",
]

BOX_KINDS: tuple[str, ...] = ("wall", "lintel", "perimeter")
WORLD_FORMAT = "shrink-sampler-world"
WORLD_FORMAT_VERSION = 1
#: Metres by which boxes and gates may stick out where they should end exactly at the border
#: (float noise of the generator's geometry).
_FLOOR_TOLERANCE = 1e-6


def _on_floor(points: np.ndarray, width: float, length: float, reach: float) -> bool:
    """Whether floor points (n, 2) lie in the floor grown by ``reach`` metres on every side."""
    return bool((np.abs(points[:, 0]) <= 0.5 * width + reach).all()
                and (np.abs(points[:, 1]) <= 0.5 * length + reach).all())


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
    work (``np.asarray(box.center)`` gives a numpy array).
    """

    center: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float
    kind: str

    def __post_init__(self) -> None:
        center = float_tuple(self.center, 3, "center")
        size = float_tuple(self.size, 3, "size")
        for axis, extent in zip("xyz", size):
            if extent <= 0.0:
                raise ConfigurationError(f"size.{axis} must be positive, got {extent!r}")
        yaw = finite_float(self.yaw, "yaw")
        if self.kind not in BOX_KINDS:
            raise ConfigurationError(f"kind must be one of {BOX_KINDS}, got {self.kind!r}")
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
        return rectangle_signed_distance(
            points[..., 0], points[..., 1], self.center[:2], (0.5 * self.size[0], 0.5 * self.size[1]), self.yaw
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
            raise ConfigurationError(f"rooms must be a pair of room indices, got {self.rooms!r}")
        try:
            pair = list(self.rooms)
        except TypeError:
            raise ConfigurationError(f"rooms must be a pair of room indices, got {self.rooms!r}") from None
        if len(pair) != 2:
            raise ConfigurationError(f"rooms must be a pair of room indices, got {self.rooms!r}")
        first, second = (integer(room, f"rooms[{k}]") for k, room in enumerate(pair))
        if first == second:
            raise ConfigurationError(f"rooms must name two different rooms, got {self.rooms!r}")
        if min(first, second) < 0:
            raise ConfigurationError(f"rooms must be non-negative room indices, got {self.rooms!r}")
        object.__setattr__(self, "rooms", (min(first, second), max(first, second)))
        object.__setattr__(self, "center", float_tuple(self.center, 2, "center"))
        object.__setattr__(self, "width", positive_float(self.width, "width"))
        object.__setattr__(self, "lintel_height", positive_float(self.lintel_height, "lintel_height"))
        object.__setattr__(self, "yaw", finite_float(self.yaw, "yaw"))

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
        Every solid in the world (walls, lintels, perimeter); each footprint lies on the floor,
        grown by half a wall thickness (the perimeter walls are centred on its border).
    gates : sequence of Gate
        Every opening; each joins two rooms and lies on the floor.
    box_ids, gate_ids : sequence of str, optional
        The stable id of each box and gate, unique over both (what edits, collision
        provenance and drawings name them by). Default: :func:`default_box_ids` (kind and
        ordinal, ``"wall-12"``) and :func:`default_gate_ids` (``"gate-3"``).
    edited_from : EditOrigin, optional
        Set by :meth:`with_edits`: the original world's signature and the edits since.

    Raises
    ------
    ConfigurationError
        Naming the field that is wrong, e.g. a box or gate outside the floor.
    """

    seed: int
    width: float
    length: float
    wall_height: float
    wall_thickness: float
    room_points: tuple[tuple[float, float], ...]
    boxes: tuple[Box, ...]
    gates: tuple[Gate, ...]
    box_ids: tuple[str, ...] | None = None
    gate_ids: tuple[str, ...] | None = None
    edited_from: EditOrigin | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "seed", integer(self.seed, "seed"))
        width = positive_float(self.width, "width")
        length = positive_float(self.length, "length")
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "wall_height", positive_float(self.wall_height, "wall_height"))
        object.__setattr__(self, "wall_thickness", positive_float(self.wall_thickness, "wall_thickness"))

        if isinstance(self.room_points, np.ndarray):
            raw_points = self.room_points.tolist()
        else:
            raw_points = list(self.room_points)
        points = tuple(
            float_tuple(point, 2, f"room_points[{k}]") for k, point in enumerate(raw_points)
        )
        if len(points) < 1:
            raise ConfigurationError("room_points must hold at least one room point")
        for k, (x, y) in enumerate(points):
            if not (-0.5 * width <= x <= 0.5 * width and -0.5 * length <= y <= 0.5 * length):
                raise ConfigurationError(f"room_points[{k}] = {(x, y)} lies outside the floor")
        object.__setattr__(self, "room_points", points)

        # Perimeter walls are centred on the border: they reach half a wall thickness beyond it.
        reach = 0.5 * self.wall_thickness + _FLOOR_TOLERANCE
        boxes = tuple(self.boxes)
        for k, box in enumerate(boxes):
            if not isinstance(box, Box):
                raise ConfigurationError(f"boxes[{k}] must be a Box, got {type(box).__name__}")
            corners = box.footprint_corners()
            if not _on_floor(corners, width, length, reach):
                raise ConfigurationError(f"boxes[{k}] ({box.kind} centred at {list(box.center[:2])}) "
                                         f"reaches outside the {width:g} x {length:g} m floor and its "
                                         f"perimeter walls")
        object.__setattr__(self, "boxes", boxes)

        gates = tuple(self.gates)
        for k, gate in enumerate(gates):
            if not isinstance(gate, Gate):
                raise ConfigurationError(f"gates[{k}] must be a Gate, got {type(gate).__name__}")
            if gate.rooms[1] >= len(points):
                raise ConfigurationError(
                    f"gates[{k}].rooms = {gate.rooms} names a room beyond the {len(points)} rooms"
                )
            if not _on_floor(gate.endpoints(), width, length, _FLOOR_TOLERANCE):
                raise ConfigurationError(f"gates[{k}] (centred at {list(gate.center)}, {gate.width:g} m wide) reaches "
                                         f"outside the {width:g} x {length:g} m floor")
        object.__setattr__(self, "gates", gates)

        box_ids = default_box_ids(boxes) if self.box_ids is None else checked_ids(self.box_ids, len(boxes), "box_ids")
        gate_ids = (default_gate_ids(len(gates)) if self.gate_ids is None
                    else checked_ids(self.gate_ids, len(gates), "gate_ids"))
        seen: set[str] = set()
        for identifier in box_ids + gate_ids:
            if identifier in seen:
                raise ConfigurationError(f"id {identifier!r} names two boxes or gates; ids must be unique")
            seen.add(identifier)
        object.__setattr__(self, "box_ids", box_ids)
        object.__setattr__(self, "gate_ids", gate_ids)
        if self.edited_from is not None:
            from shrink_sampler.world.edits import EditOrigin

            if not isinstance(self.edited_from, EditOrigin):
                raise ConfigurationError(f"edited_from must be an EditOrigin, got {type(self.edited_from).__name__}")

    # ---- ids and edits ---------------------------------------------------------------------

    def box_index(self, box_id: str) -> int:
        """Index into :attr:`boxes` of the box with id ``box_id``; KeyError naming it when unknown."""
        if box_id not in self.box_ids:
            raise KeyError(f"no box has the id {box_id!r}")
        return self.box_ids.index(box_id)

    def box_by_id(self, box_id: str) -> Box:
        """The box with id ``box_id`` (KeyError when unknown)."""
        return self.boxes[self.box_index(box_id)]

    def gate_by_id(self, gate_id: str) -> Gate:
        """The gate with id ``gate_id`` (KeyError when unknown)."""
        if gate_id not in self.gate_ids:
            raise KeyError(f"no gate has the id {gate_id!r}")
        return self.gates[self.gate_ids.index(gate_id)]

    def with_edits(self, edits: Sequence[Edit] | Edit) -> World:
        """This world after ``edits`` (see :mod:`shrink_sampler.world.edits`); itself for none.

        Raises
        ------
        ConfigurationError
            Naming the edit that is wrong (an unknown or taken id, geometry off the floor).
        """
        from shrink_sampler.world.edits import apply_edits

        return apply_edits(self, edits)

    @property
    def original_signature(self) -> str:
        """Signature of the world before any edit (this world's own when it was never edited)."""
        return self.signature() if self.edited_from is None else self.edited_from.signature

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
                raise ConfigurationError(f"kind must be one of {BOX_KINDS}, got {kind!r}")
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
        """Plain JSON-ready dict (lists, floats, ints, strings); see docs/worlds.md.

        Every box and gate entry carries its ``id``; an edited world also its ``edited_from``.
        """
        data = self._geometry_dict()
        for entry, identifier in zip(data["boxes"], self.box_ids):
            entry["id"] = identifier
        for entry, identifier in zip(data["gates"], self.gate_ids):
            entry["id"] = identifier
        if self.edited_from is not None:
            data["edited_from"] = self.edited_from.to_dict()
        return data

    def _geometry_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without ids and origin: what the signature of an unedited world hashes."""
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
    def from_dict(cls, data: Mapping[str, Any]) -> World:
        """Rebuild a world from :meth:`to_dict` output, validating every field.

        Raises
        ------
        FileFormatError
            Naming the missing, unexpected or bad field (e.g. ``boxes[3].size``).
        """
        _require_fields(data, _WORLD_KEYS, "world data", optional=("edited_from",))
        if data["format"] != WORLD_FORMAT:
            raise FileFormatError(f"format must be {WORLD_FORMAT!r}, got {data['format']!r}")
        if data["version"] != WORLD_FORMAT_VERSION or isinstance(data["version"], bool):
            raise FileFormatError(f"version must be {WORLD_FORMAT_VERSION}, got {data['version']!r}")
        for key in ("room_points", "boxes", "gates"):
            if not isinstance(data[key], list):
                raise FileFormatError(f"{key} must be a list, got {type(data[key]).__name__}")

        boxes = []
        for k, entry in enumerate(data["boxes"]):
            boxes.append(_rebuild(Box, entry, ("center", "size", "yaw", "kind"), f"boxes[{k}]"))
        gates = []
        for k, entry in enumerate(data["gates"]):
            gates.append(
                _rebuild(Gate, entry, ("rooms", "center", "width", "lintel_height", "yaw"), f"gates[{k}]")
            )
        origin = None
        if "edited_from" in data:
            from shrink_sampler.world.edits import EditOrigin

            origin = EditOrigin.from_dict(data["edited_from"])
        return cls(
            seed=data["seed"],
            width=data["width"],
            length=data["length"],
            wall_height=data["wall_height"],
            wall_thickness=data["wall_thickness"],
            room_points=data["room_points"],
            boxes=tuple(boxes),
            gates=tuple(gates),
            box_ids=entry_ids(data["boxes"], "boxes"),
            gate_ids=entry_ids(data["gates"], "gates"),
            edited_from=origin,
        )

    def to_json(self, *, indent: int | None = None) -> str:
        """JSON text with sorted keys; compact unless ``indent`` is given. Exact round trip."""
        separators = (",", ":") if indent is None else (",", ": ")
        return json.dumps(self.to_dict(), sort_keys=True, separators=separators, indent=indent, allow_nan=False)

    @classmethod
    def from_json(cls, text: str) -> World:
        """Parse :meth:`to_json` output; FileFormatError for malformed JSON or a bad field."""
        try:
            data = json.loads(text)
        except (json.JSONDecodeError, TypeError) as error:
            raise FileFormatError(f"world JSON is malformed: {error}") from None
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
    def load(cls, path: str | os.PathLike[str]) -> World:
        """Read a world saved by :meth:`save`.

        Raises
        ------
        FileNotFoundError
            If there is no such file.
        FileFormatError
            If the file is not valid UTF-8 JSON or does not describe a valid world.
        """
        path = pathlib.Path(path)
        raw = path.read_bytes()
        try:
            return cls.from_json(raw.decode("utf-8"))
        except UnicodeDecodeError as error:
            raise FileFormatError(f"{path}: world file is not UTF-8 text: {error}") from None
        except ValueError as error:  # a bad field of the file: the file's fault, whatever raised it
            raise FileFormatError(f"{path}: {error}") from None

    def signature(self) -> str:
        """SHA-256 hex digest of the canonical (compact, sorted-key) JSON of the geometry.

        Equal worlds give equal signatures in any process; use it to refuse data (e.g. a saved
        tree) that was made for another world. The default ids are left out of what is hashed
        (ids chosen otherwise are in it). An edited world's signature is
        :func:`~shrink_sampler.world.edits.edited_signature` of the original world's signature
        and the edits, so it can be computed from those two alone.
        """
        if self.edited_from is not None:
            from shrink_sampler.world.edits import edited_signature

            return edited_signature(self.edited_from.signature, self.edited_from.edits)
        data = self._geometry_dict()
        if self.box_ids != default_box_ids(self.boxes) or self.gate_ids != default_gate_ids(len(self.gates)):
            data = self.to_dict()
        text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _require_fields(entry: Any, fields: Sequence[str], where: str, optional: Sequence[str] = ()) -> None:
    """Raise FileFormatError unless ``entry`` is a mapping with exactly ``fields`` (and maybe ``optional``)."""
    require_fields(entry, fields, where, optional, error=FileFormatError)


def _rebuild(kind: type, entry: Any, fields: Sequence[str], where: str) -> Any:
    """Construct ``kind`` from a dict with exactly ``fields``, prefixing errors with ``where``."""
    _require_fields(entry, fields, where, optional=("id",))
    try:
        return kind(**{name: entry[name] for name in fields})
    except ValueError as error:
        raise FileFormatError(f"{where}.{error}") from None


def base_obstacle_boxes(world: World, base_height: float = BASE_HEIGHT) -> tuple[Box, ...]:
    """The boxes the robot's base can hit: those reaching below the base's top.

    Parameters
    ----------
    world : World
    base_height : float
        Height of the base's top above the floor, metres (default: the robot model's
        ``BASE_HEIGHT``).

    Returns
    -------
    tuple of Box
        Walls and perimeter walls; lintels (whose underside is above the base) are left out.
    """
    base_height = positive_float(base_height, "base_height")
    return tuple(box for box in world.boxes if box.z_min < base_height)
