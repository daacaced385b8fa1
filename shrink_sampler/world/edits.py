"""Edits of a world between missions: remove, add or move a box or a gate, by its stable id.

Every box and gate of a :class:`~shrink_sampler.world.model.World` has an id
(:attr:`World.box_ids`, :attr:`World.gate_ids`): generated worlds name their boxes by kind and
ordinal (``"wall-12"``, ``"lintel-3"``, ``"perimeter-0"``) and their gates ``"gate-3"``. An
edit names what it changes by that id:

``RemoveObstacle(id)``
    A box is taken away. A gate is closed: it leaves :attr:`World.gates` and a wall box named
    ``"<gate id>-door"`` fills its opening from the floor to the lintel.
``AddBox(box, id=None)``
    A box is put into the world (``"box-<n>"``, the smallest unused ``n``, when no id is given).
``AddGate(gate, id=None)``
    An opening is cut: every ``"wall"`` box lying along the gate's wall (parallel, centreline
    through the gate's centre) is split into the pieces left and right of the opening
    (``"<id>-a"``, ``"<id>-b"``) and, when it reaches above the clear height, a lintel over it
    (``"<gate id>-lintel"``, ``"<gate id>-lintel-1"``, ...). A gate that cuts no wall is refused.
    Re-adding a gate with the id and geometry of one that was removed opens it again exactly.
``MoveObstacle(id, center, yaw=None)``
    A box gets a new centre (x, y, or x, y, z) and, optionally, a new yaw. A gate is closed
    at its old place and cut at the new one (same id, width, clear height and rooms).

:meth:`World.with_edits` applies a sequence, validating each step (unknown or duplicate ids,
geometry off the floor) with :class:`~shrink_sampler.errors.ConfigurationError` naming the
edit. The edited world remembers where it came from (:class:`EditOrigin`), and its signature
is :func:`edited_signature` of the original world's signature and every edit applied since, so
knowledge saved for any stage of a sequence of changes can be matched from the original
signature and the changes alone (:meth:`~shrink_sampler.world.changes.Changes.signature_before`).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.validation import require_fields
from shrink_sampler.world.fields import finite_float, float_tuple
from shrink_sampler.world.ids import check_id

if TYPE_CHECKING:
    from shrink_sampler.world.model import Box, Gate, World

__all__ = [
    "AddBox",
    "AddGate",
    "Edit",
    "EditOrigin",
    "MoveObstacle",
    "RemoveObstacle",
    "WorldDifference",
    "apply_edits",
    "edit_from_dict",
    "edited_signature",
    "world_difference",
]

#: Metres within which a gate's centre must lie on a wall's centreline, and below which a
#: piece left over by a cut is dropped (float noise of the generator's geometry).
_CUT_TOLERANCE = 1e-6


@dataclass(frozen=True)
class RemoveObstacle:
    """Take box ``id`` away, or close gate ``id``."""

    id: str

    def __post_init__(self) -> None:
        check_id(self.id, "id")

    def to_dict(self) -> dict[str, Any]:
        return {"action": "remove", "id": self.id}


@dataclass(frozen=True)
class AddBox:
    """Put ``box`` into the world under ``id`` (None: ``"box-<n>"``, the smallest unused n)."""

    box: Box
    id: str | None = None

    def __post_init__(self) -> None:
        from shrink_sampler.world.model import Box

        if not isinstance(self.box, Box):
            raise ConfigurationError(f"box must be a Box, got {type(self.box).__name__}")
        if self.id is not None:
            check_id(self.id, "id")

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"action": "add", "box": _box_dict(self.box)}
        if self.id is not None:
            data["id"] = self.id
        return data


@dataclass(frozen=True)
class AddGate:
    """Cut ``gate`` into the wall it lies on, under ``id`` (None: ``"gate-<n>"``)."""

    gate: Gate
    id: str | None = None

    def __post_init__(self) -> None:
        from shrink_sampler.world.model import Gate

        if not isinstance(self.gate, Gate):
            raise ConfigurationError(f"gate must be a Gate, got {type(self.gate).__name__}")
        if self.id is not None:
            check_id(self.id, "id")

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"action": "add", "gate": _gate_dict(self.gate)}
        if self.id is not None:
            data["id"] = self.id
        return data


@dataclass(frozen=True)
class MoveObstacle:
    """Give box or gate ``id`` a new centre ((x, y) or, boxes only, (x, y, z)) and optionally yaw."""

    id: str
    center: tuple[float, ...]
    yaw: float | None = None

    def __post_init__(self) -> None:
        check_id(self.id, "id")
        raw = list(self.center) if not isinstance(self.center, (str, bytes, Mapping)) else None
        if raw is None or len(raw) not in (2, 3):
            raise ConfigurationError(f"center must be 2 or 3 numbers, got {self.center!r}")
        try:
            object.__setattr__(self, "center", float_tuple(raw, len(raw), "center"))
            if self.yaw is not None:
                object.__setattr__(self, "yaw", finite_float(self.yaw, "yaw"))
        except ConfigurationError:
            raise
        except ValueError as error:
            raise ConfigurationError(str(error)) from None

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"action": "move", "id": self.id, "center": list(self.center)}
        if self.yaw is not None:
            data["yaw"] = self.yaw
        return data


Edit = RemoveObstacle | AddBox | AddGate | MoveObstacle
_EDIT_TYPES = (RemoveObstacle, AddBox, AddGate, MoveObstacle)


def _box_dict(box: Box) -> dict[str, Any]:
    return {"center": list(box.center), "size": list(box.size), "yaw": box.yaw, "kind": box.kind}


def _gate_dict(gate: Gate) -> dict[str, Any]:
    return {"rooms": list(gate.rooms), "center": list(gate.center), "width": gate.width,
            "lintel_height": gate.lintel_height, "yaw": gate.yaw}


def _fields(entry: Any, required: Sequence[str], optional: Sequence[str], where: str) -> None:
    require_fields(entry, required, where, optional)


def edit_from_dict(data: Any, where: str = "edit") -> Edit:
    """The edit a :meth:`to_dict` dict describes; ConfigurationError naming ``where`` and the field."""
    from shrink_sampler.world.model import Box, Gate

    if not isinstance(data, Mapping):
        raise ConfigurationError(f"{where} must be a JSON object, got {type(data).__name__}")
    action = data.get("action")
    try:
        if action == "remove":
            _fields(data, ("action", "id"), (), where)
            return RemoveObstacle(data["id"])
        if action == "move":
            _fields(data, ("action", "id", "center"), ("yaw",), where)
            return MoveObstacle(data["id"], data["center"], data.get("yaw"))
        if action == "add":
            if "gate" in data:
                _fields(data, ("action", "gate"), ("id",), where)
                _fields(data["gate"], ("rooms", "center", "width", "lintel_height", "yaw"), (), f"{where}.gate")
                try:
                    gate = Gate(**data["gate"])
                except ValueError as error:
                    raise ConfigurationError(f"gate.{error}") from None
                return AddGate(gate, data.get("id"))
            _fields(data, ("action", "box"), ("id",), where)
            _fields(data["box"], ("center", "size", "yaw", "kind"), (), f"{where}.box")
            try:
                box = Box(**data["box"])
            except ValueError as error:
                raise ConfigurationError(f"box.{error}") from None
            return AddBox(box, data.get("id"))
    except ConfigurationError as error:
        text = str(error)
        raise ConfigurationError(text if text.startswith(where) else f"{where}.{text}") from None
    raise ConfigurationError(f"{where}.action must be one of remove, add, move; got {action!r}")


def _edit_list(edits: Sequence[Edit] | Edit) -> tuple[Edit, ...]:
    if isinstance(edits, _EDIT_TYPES):
        edits = (edits,)
    result = tuple(edits)
    for k, edit in enumerate(result):
        if not isinstance(edit, _EDIT_TYPES):
            raise ConfigurationError(f"edits[{k}] must be RemoveObstacle, AddBox, AddGate or MoveObstacle, "
                                     f"got {type(edit).__name__}")
    return result


def edited_signature(base_signature: str, edits: Sequence[Edit]) -> str:
    """Signature of the world ``edits`` make of the world whose signature is ``base_signature``.

    SHA-256 of the canonical JSON of both; with no edits, ``base_signature`` itself. Two edit
    sequences that happen to build the same geometry get different signatures, which only
    ever refuses knowledge, never accepts knowledge for another world.
    """
    edits = _edit_list(edits)
    if not edits:
        return base_signature
    text = json.dumps({"base": base_signature, "edits": [edit.to_dict() for edit in edits]}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class EditOrigin:
    """Where an edited world came from: the original world's signature and every edit since."""

    signature: str
    edits: tuple[Edit, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.signature, str) or not self.signature:
            raise ConfigurationError(f"edited_from.signature must be a non-empty string, got {self.signature!r}")
        object.__setattr__(self, "edits", _edit_list(self.edits))

    def to_dict(self) -> dict[str, Any]:
        return {"signature": self.signature, "edits": [edit.to_dict() for edit in self.edits]}

    @classmethod
    def from_dict(cls, data: Any) -> EditOrigin:
        _fields(data, ("signature", "edits"), (), "edited_from")
        if not isinstance(data["edits"], list):
            raise ConfigurationError("edited_from.edits must be a list")
        return cls(data["signature"],
                   tuple(edit_from_dict(e, f"edited_from.edits[{k}]") for k, e in enumerate(data["edits"])))


# ---- applying edits ---------------------------------------------------------------------------


class _Draft:
    """The mutable lists a sequence of edits works on, turned into a World at the end."""

    def __init__(self, world: World) -> None:
        self.world = world
        self.boxes: list[Box] = list(world.boxes)
        self.box_ids: list[str] = list(world.box_ids)
        self.gates: list[Gate] = list(world.gates)
        self.gate_ids: list[str] = list(world.gate_ids)

    def taken(self, identifier: str) -> bool:
        return identifier in self.box_ids or identifier in self.gate_ids

    def fresh(self, prefix: str) -> str:
        n = 0
        while self.taken(f"{prefix}-{n}"):
            n += 1
        return f"{prefix}-{n}"

    def add_box(self, box: Box, identifier: str) -> None:
        if self.taken(identifier):
            raise ConfigurationError(f"id {identifier!r} is taken already")
        self.boxes.append(box)
        self.box_ids.append(identifier)

    def remove_box(self, identifier: str) -> Box:
        index = self.box_ids.index(identifier)
        self.box_ids.pop(index)
        return self.boxes.pop(index)

    def close_gate(self, identifier: str) -> Gate:
        from shrink_sampler.world.model import Box

        index = self.gate_ids.index(identifier)
        gate = self.gates.pop(index)
        self.gate_ids.pop(index)
        door = Box(center=(gate.center[0], gate.center[1], 0.5 * gate.lintel_height),
                   size=(gate.width, self.world.wall_thickness, gate.lintel_height), yaw=gate.yaw, kind="wall")
        self.add_box(door, f"{identifier}-door")
        return gate

    def cut_gate(self, gate: Gate, identifier: str) -> None:
        from shrink_sampler.world.model import Box

        if self.taken(identifier):
            raise ConfigurationError(f"id {identifier!r} is taken already")
        direction = np.array([math.cos(gate.yaw), math.sin(gate.yaw)])
        normal = np.array([-direction[1], direction[0]])
        centre = np.array(gate.center)
        g_low, g_high = -0.5 * gate.width, 0.5 * gate.width
        cut_any = False
        lintels = 0
        for box, box_id in list(zip(self.boxes, self.box_ids)):
            if box.kind != "wall":
                continue
            axis = np.array([math.cos(box.yaw), math.sin(box.yaw)])
            if abs(float(axis @ normal)) > 1e-9:  # not parallel to the gate's wall
                continue
            offset = np.array(box.center[:2]) - centre
            if abs(float(offset @ normal)) > _CUT_TOLERANCE:  # another wall
                continue
            middle = float(offset @ direction)
            b_low, b_high = middle - 0.5 * box.size[0], middle + 0.5 * box.size[0]
            low, high = max(b_low, g_low), min(b_high, g_high)
            if high - low <= _CUT_TOLERANCE:
                continue
            cut_any = True
            self.remove_box(box_id)

            def piece(start: float, end: float, z_low: float, z_high: float, kind: str, box: Box = box) -> Box:
                mid = centre + 0.5 * (start + end) * direction
                return Box(center=(float(mid[0]), float(mid[1]), 0.5 * (z_low + z_high)),
                           size=(end - start, box.size[1], z_high - z_low),
                           yaw=box.yaw, kind=kind)

            if low - b_low > _CUT_TOLERANCE:
                self.add_box(piece(b_low, low, box.z_min, box.z_max, "wall"), f"{box_id}-a")
            if b_high - high > _CUT_TOLERANCE:
                self.add_box(piece(high, b_high, box.z_min, box.z_max, "wall"), f"{box_id}-b")
            z_low = max(box.z_min, gate.lintel_height)
            if box.z_max - z_low > _CUT_TOLERANCE:
                name = f"{identifier}-lintel" + (f"-{lintels}" if lintels else "")
                self.add_box(piece(low, high, z_low, box.z_max, "lintel"), name)
                lintels += 1
        if not cut_any:
            raise ConfigurationError(f"gate {identifier!r} centred at {list(gate.center)} cuts no wall: its centre "
                                     f"must lie on the centreline of a 'wall' box parallel to it")
        self.gates.append(gate)
        self.gate_ids.append(identifier)

    def apply(self, edit: Edit) -> None:
        from shrink_sampler.world.model import Box, Gate

        if isinstance(edit, AddBox):
            self.add_box(edit.box, edit.id if edit.id is not None else self.fresh("box"))
            return
        if isinstance(edit, AddGate):
            self.cut_gate(edit.gate, edit.id if edit.id is not None else self.fresh("gate"))
            return
        if edit.id in self.box_ids:
            if isinstance(edit, RemoveObstacle):
                self.remove_box(edit.id)
                return
            box = self.remove_box(edit.id)
            z = edit.center[2] if len(edit.center) == 3 else box.center[2]
            moved = Box(center=(edit.center[0], edit.center[1], z), size=box.size,
                        yaw=box.yaw if edit.yaw is None else edit.yaw, kind=box.kind)
            self.add_box(moved, edit.id)
            return
        if edit.id in self.gate_ids:
            gate = self.close_gate(edit.id)
            if isinstance(edit, MoveObstacle):
                if len(edit.center) != 2:
                    raise ConfigurationError(f"a gate moves to a floor point (x, y), got {list(edit.center)}")
                moved = Gate(rooms=gate.rooms, center=edit.center, width=gate.width,
                             lintel_height=gate.lintel_height, yaw=gate.yaw if edit.yaw is None else edit.yaw)
                self.cut_gate(moved, edit.id)
            return
        raise ConfigurationError(f"no box or gate has the id {edit.id!r}")

    def build(self, origin: EditOrigin) -> World:
        from shrink_sampler.world.model import World

        w = self.world
        return World(seed=w.seed, width=w.width, length=w.length, wall_height=w.wall_height,
                     wall_thickness=w.wall_thickness, room_points=w.room_points, boxes=tuple(self.boxes),
                     gates=tuple(self.gates), box_ids=tuple(self.box_ids), gate_ids=tuple(self.gate_ids),
                     edited_from=origin)


def _describe(edit: Edit) -> str:
    if isinstance(edit, AddBox):
        return f"add box {edit.id or ''}".rstrip()
    if isinstance(edit, AddGate):
        return f"add gate {edit.id or ''}".rstrip()
    return f"{'remove' if isinstance(edit, RemoveObstacle) else 'move'} {edit.id}"


def apply_edits(world: World, edits: Sequence[Edit] | Edit) -> World:
    """The world after ``edits``, in order (what :meth:`World.with_edits` returns).

    Raises
    ------
    ConfigurationError
        Naming the edit (``edits[k] (remove wall-3)``) and what is wrong: an unknown or taken
        id, a gate that cuts no wall, geometry that leaves the floor.
    """
    edits = _edit_list(edits)
    if not edits:
        return world
    if world.edited_from is None:
        origin = EditOrigin(world.signature(), edits)
    else:
        origin = EditOrigin(world.edited_from.signature, world.edited_from.edits + edits)
    draft = _Draft(world)
    for k, edit in enumerate(edits):
        try:
            draft.apply(edit)
            # Built after every edit (a few hundred microseconds) so that an edit that puts
            # geometry off the floor is the one named.
            edited = draft.build(origin)
        except ValueError as error:
            raise ConfigurationError(f"edits[{k}] ({_describe(edit)}): {error}") from None
    return edited


@dataclass(frozen=True)
class WorldDifference:
    """What changed between two stages of a world, by id.

    A moved box appears in both ``removed_boxes`` (its old geometry is gone) and
    ``added_boxes``; so does a gate. Knowledge restores what ``removed_boxes`` justified and
    drops free-space certificates that ``added_boxes`` touch.
    """

    removed_boxes: tuple[str, ...]
    added_boxes: tuple[str, ...]
    removed_gates: tuple[str, ...]
    added_gates: tuple[str, ...]

    @property
    def empty(self) -> bool:
        return not (self.removed_boxes or self.added_boxes or self.removed_gates or self.added_gates)


def world_difference(before: World, after: World) -> WorldDifference:
    """The ids whose box or gate is gone from ``before`` or new in ``after`` (sorted)."""
    old_boxes = dict(zip(before.box_ids, before.boxes))
    new_boxes = dict(zip(after.box_ids, after.boxes))
    old_gates = dict(zip(before.gate_ids, before.gates))
    new_gates = dict(zip(after.gate_ids, after.gates))
    return WorldDifference(
        removed_boxes=tuple(sorted(i for i, b in old_boxes.items() if new_boxes.get(i) != b)),
        added_boxes=tuple(sorted(i for i, b in new_boxes.items() if old_boxes.get(i) != b)),
        removed_gates=tuple(sorted(i for i, g in old_gates.items() if new_gates.get(i) != g)),
        added_gates=tuple(sorted(i for i, g in new_gates.items() if old_gates.get(i) != g)),
    )
