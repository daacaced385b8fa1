"""Stable ids of a world's boxes and gates: what edits, collision provenance and drawings name them by.

A generated world names its boxes by kind and ordinal among that kind (``"wall-12"``,
``"lintel-3"``, ``"perimeter-0"``) and its gates ``"gate-0"``, ``"gate-1"``, ...; edits keep
the ids of what they leave alone and name what they add (see :mod:`shrink_sampler.world.edits`).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from typing import Any

from shrink_sampler.errors import ConfigurationError

__all__ = ["check_id", "checked_ids", "default_box_ids", "default_gate_ids", "entry_ids"]

#: What an id may look like: short, printable, no spaces (it is shown in JSON and on drawings).
_ID_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def check_id(value: Any, field: str) -> str:
    """``value`` itself when it is a valid box or gate id; ConfigurationError naming ``field``."""
    if not isinstance(value, str) or not _ID_PATTERN.match(value):
        raise ConfigurationError(f"{field} must be an id of letters, digits, '_', '.' and '-' (at most 64, "
                                 f"starting with a letter or digit), got {value!r}")
    return value


def default_box_ids(boxes: Sequence[Any]) -> tuple[str, ...]:
    """The ids of a generated world's boxes: kind and ordinal among that kind (``"wall-12"``)."""
    counts: dict[str, int] = {}
    ids = []
    for box in boxes:
        ids.append(f"{box.kind}-{counts.get(box.kind, 0)}")
        counts[box.kind] = counts.get(box.kind, 0) + 1
    return tuple(ids)


def default_gate_ids(count: int) -> tuple[str, ...]:
    """The ids of a generated world's gates: ``"gate-0"``, ``"gate-1"``, ..."""
    return tuple(f"gate-{k}" for k in range(count))


def checked_ids(ids: Any, count: int, field: str) -> tuple[str, ...]:
    """``ids`` as a tuple of ``count`` valid ids (uniqueness is the world's check)."""
    ids = tuple(ids)
    if len(ids) != count:
        raise ConfigurationError(f"{field} must hold one id per entry ({count}), got {len(ids)}")
    for k, identifier in enumerate(ids):
        check_id(identifier, f"{field}[{k}]")
    return ids


def entry_ids(entries: list, where: str) -> tuple[str, ...] | None:
    """The ``id`` of every entry, None when no entry has one (files written without ids)."""
    having = [isinstance(entry, Mapping) and "id" in entry for entry in entries]
    if not any(having):
        return None
    if not all(having):
        raise ConfigurationError(f"{where}[{having.index(False)}] has no id, but other entries of {where} do")
    return tuple(entry["id"] for entry in entries)
