"""Changes files: for some missions (0-based indices), the world edits applied before each.

The format (``"shrink-sampler-changes"``, version 1)::

    {"format": "shrink-sampler-changes", "version": 1,
     "changes": [{"mission": 1, "edits": [{"action": "remove", "id": "wall-3"},
                                          {"action": "move", "id": "gate-0", "center": [1.0, 0.5]}]},
                 {"mission": 3, "edits": [{"action": "add", "id": "crate",
                                           "box": {"center": [0, 0, 0.4], "size": [0.5, 0.5, 0.8],
                                                   "yaw": 0.0, "kind": "wall"}}]}]}

Missions are listed in increasing order, each once; an edit is the ``to_dict`` of one of the
edits of :mod:`shrink_sampler.world.edits`. :func:`load_changes` validates the file (and,
given the world, that every edit applies in turn) and names the field, mission and edit that
is wrong.
"""

from __future__ import annotations

import json
import os
import pathlib
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.world.edits import Edit, _edit_list, _fields, apply_edits, edit_from_dict, edited_signature
from shrink_sampler.world.fields import integer

if TYPE_CHECKING:
    from shrink_sampler.world.model import World

__all__ = ["CHANGES_FORMAT", "CHANGES_FORMAT_VERSION", "Changes", "load_changes"]

CHANGES_FORMAT = "shrink-sampler-changes"
CHANGES_FORMAT_VERSION = 1


@dataclass(frozen=True)
class Changes:
    """For some mission indices (0-based), the edits applied before that mission.

    Attributes
    ----------
    steps : tuple of (int, tuple of Edit)
        Strictly increasing mission indices, each with its edits (at least one).
    """

    steps: tuple[tuple[int, tuple[Edit, ...]], ...]

    def __post_init__(self) -> None:
        steps = []
        last = -1
        for k, step in enumerate(self.steps):
            mission, edits = step
            mission = _mission_index(mission, f"changes[{k}].mission")
            if mission <= last:
                raise ConfigurationError(f"changes[{k}].mission = {mission} must be greater than the one before "
                                         f"({last}): list each mission once, in order")
            edits = _edit_list(edits)
            if not edits:
                raise ConfigurationError(f"changes[{k}].edits (mission {mission}) is empty")
            steps.append((mission, edits))
            last = mission
        object.__setattr__(self, "steps", tuple(steps))

    @property
    def missions(self) -> tuple[int, ...]:
        """Mission indices before which the world changes."""
        return tuple(mission for mission, _ in self.steps)

    def edits_before(self, mission: int) -> tuple[Edit, ...]:
        """The edits applied just before ``mission`` (empty when the world stays)."""
        return next((edits for m, edits in self.steps if m == mission), ())

    def edits_through(self, mission: int) -> tuple[Edit, ...]:
        """Every edit applied before ``mission`` starts, in order (those of earlier missions too)."""
        return tuple(edit for m, edits in self.steps if m <= mission for edit in edits)

    def world_before(self, world: World, mission: int) -> World:
        """The world ``mission`` is planned in, from the world of mission 0 before any change."""
        return apply_edits(world, self.edits_through(mission))

    def signature_before(self, base_signature: str, mission: int) -> str:
        """:meth:`World.signature` of :meth:`world_before` from the original signature alone."""
        return edited_signature(base_signature, self.edits_through(mission))

    def stage_of(self, signature: str, base_signature: str) -> int | None:
        """The first mission whose world has ``signature`` (knowledge saved then fits it), None if none.

        Mission 0 when it is the original world's (or that of the edits before mission 0);
        a knowledge file stamped with the world of mission m loads for mission m and, with
        the edits from there on applied to it, for every later one.
        """
        candidates = [0] + [m for m in self.missions if m > 0]
        for mission in candidates:
            if self.signature_before(base_signature, mission) == signature:
                return mission
        return None

    def validate_for(self, world: World) -> None:
        """Apply every step to ``world``; ConfigurationError naming the step, mission and edit."""
        current = world
        for k, (mission, edits) in enumerate(self.steps):
            try:
                current = apply_edits(current, edits)
            except ConfigurationError as error:
                raise ConfigurationError(f"changes[{k}] (mission {mission}): {error}") from None

    def to_dict(self) -> dict[str, Any]:
        return {"format": CHANGES_FORMAT, "version": CHANGES_FORMAT_VERSION,
                "changes": [{"mission": m, "edits": [e.to_dict() for e in edits]} for m, edits in self.steps]}

    @classmethod
    def from_dict(cls, data: Any) -> Changes:
        """Validate a changes document; ConfigurationError names the field, mission and index."""
        _fields(data, ("format", "version", "changes"), (), "changes file")
        if data["format"] != CHANGES_FORMAT:
            raise FileFormatError(f"format must be {CHANGES_FORMAT!r}, got {data['format']!r}")
        if data["version"] != CHANGES_FORMAT_VERSION or isinstance(data["version"], bool):
            raise FileFormatError(f"version must be {CHANGES_FORMAT_VERSION}, got {data['version']!r}")
        if not isinstance(data["changes"], list):
            raise ConfigurationError(f"changes must be a list, got {type(data['changes']).__name__}")
        steps = []
        for k, entry in enumerate(data["changes"]):
            _fields(entry, ("mission", "edits"), (), f"changes[{k}]")
            mission = _mission_index(entry["mission"], f"changes[{k}].mission")
            if not isinstance(entry["edits"], list):
                raise ConfigurationError(f"changes[{k}].edits (mission {mission}) must be a list")
            edits = tuple(edit_from_dict(e, f"changes[{k}].edits[{j}] (mission {mission})")
                          for j, e in enumerate(entry["edits"]))
            steps.append((mission, edits))
        return cls(tuple(steps))

    def save(self, path: str | os.PathLike[str]) -> pathlib.Path:
        """Write the changes as indented JSON, atomically."""
        from shrink_sampler.atomic_files import atomic_write_text

        return atomic_write_text(pathlib.Path(path), json.dumps(self.to_dict(), indent=1, allow_nan=False) + "\n")


def _mission_index(value: Any, field: str) -> int:
    try:
        mission = integer(value, field)
    except ValueError as error:
        raise ConfigurationError(str(error)) from None
    if mission < 0:
        raise ConfigurationError(f"{field} must be a mission index >= 0, got {mission}")
    return mission


def load_changes(path: str | os.PathLike[str], world: World | None = None) -> Changes:
    """Read a changes file; with ``world``, also check that every edit applies in turn.

    Raises
    ------
    FileNotFoundError
        If there is no such file.
    FileFormatError
        If it is not UTF-8 JSON or not a changes file.
    ConfigurationError
        Naming the path, the field, the mission and the edit that is wrong.
    """
    path = pathlib.Path(path)
    raw = path.read_bytes()
    try:
        data = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise FileFormatError(f"{path}: a changes file is UTF-8 JSON: {error}") from None
    try:
        changes = Changes.from_dict(data)
        if world is not None:
            changes.validate_for(world)
    except FileFormatError as error:
        raise FileFormatError(f"{path}: {error}") from None
    except ConfigurationError as error:
        raise ConfigurationError(f"{path}: {error}") from None
    return changes
