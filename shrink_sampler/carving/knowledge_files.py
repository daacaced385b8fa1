"""Files of learned knowledge: several sample-space trees and a carve rule's state under one signature.

A base rule's knowledge is one tree, saved as a plain tree file (``SSTREE``, see
:mod:`shrink_sampler.tree.persistence`). A rule that keeps state of its own (the ``arm`` rule's
known boxes, or a user's rule) saves a *knowledge file*: a container of
:mod:`shrink_sampler.tree.file_container` with the magic ``b"SSKNOW\\r\\n"``, format version 1,
the JSON header ``{"signature": ..., "trees": [{"name": ..., "joints": [...], "length": ...}],
"state": {...}}`` and, as payload, each tree's file bytes in that order (each tree keeps its own
checksums too). ``state`` is the rule's :meth:`to_state`; files that hold ``boxes`` instead (the
``arm`` rule's known boxes as :meth:`KnownArmObstacles.to_json` writes them) read as the state
``{"boxes": ...}``. The declared tree lengths are checked against the file's size before the
payload is read.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from shrink_sampler.atomic_files import atomic_write_bytes
from shrink_sampler.errors import FileFormatError
from shrink_sampler.tree.file_container import encode_container, peek_magic, read_container
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["KNOWLEDGE_MAGIC", "NamedTree", "is_knowledge_file", "save_trees", "load_trees"]

KNOWLEDGE_MAGIC = b"SSKNOW\r\n"
_FORMAT_VERSION = 1


@dataclass(frozen=True)
class NamedTree:
    """One tree of a knowledge file: its name, the joints (``JOINT_NAMES``) its axes are, the tree."""

    name: str
    joints: tuple[str, ...]
    tree: SampleSpaceTree


def is_knowledge_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` starts like a knowledge file (not a plain tree file)."""
    return peek_magic(path) == KNOWLEDGE_MAGIC


def save_trees(path: str | os.PathLike, signature: str, trees: list[NamedTree],
               state: dict[str, Any] | None = None) -> None:
    """Write the trees (and a rule's state, JSON) atomically as one knowledge file stamped with ``signature``."""
    blobs = [named.tree.to_bytes(signature) for named in trees]
    header: dict[str, Any] = {"signature": signature,
                              "trees": [{"name": named.name, "joints": list(named.joints), "length": len(blob)}
                                        for named, blob in zip(trees, blobs)]}
    if state is not None:
        header["state"] = state
    atomic_write_bytes(path, encode_container(KNOWLEDGE_MAGIC, _FORMAT_VERSION, header, b"".join(blobs)))


def _declared_payload(header: dict[str, Any], version: int) -> int:
    lengths = [int(entry["length"]) for entry in header["trees"]]
    if any(length < 0 for length in lengths):
        raise ValueError(f"negative tree lengths {lengths}")
    return sum(lengths)


def load_trees(path: str | os.PathLike, expected_signature: str | None = None
               ) -> tuple[str, list[NamedTree], dict[str, Any] | None]:
    """Read a knowledge file, verifying it; returns its signature, trees and rule state (None: absent).

    Raises
    ------
    FileFormatError
        Naming the file and what is wrong: not a knowledge file, another version, truncated,
        corrupted, or (when ``expected_signature`` is given) saved for another signature.
    """
    where = f"knowledge file {str(path)!r}"
    container = read_container(path, KNOWLEDGE_MAGIC, (_FORMAT_VERSION,), "knowledge file", _declared_payload)
    header = container.header
    try:
        signature = str(header["signature"])
        entries = [(str(e["name"]), tuple(str(j) for j in e["joints"]), int(e["length"])) for e in header["trees"]]
        state = header.get("state")
        if state is None and "boxes" in header:
            state = {"boxes": header["boxes"]}
        if state is not None and not isinstance(state, dict):
            raise ValueError(f"state must be an object, got {type(state).__name__}")
        boxes = state.get("boxes") if state is not None else None
        if boxes is not None and not (isinstance(boxes, list) and all(isinstance(b, dict) for b in boxes)):
            raise ValueError(f"boxes must be a list of records, got {type(boxes).__name__}")
    except (KeyError, TypeError, ValueError) as error:
        raise FileFormatError(f"{where} has a corrupted header: {error}") from None
    if expected_signature is not None and signature != expected_signature:
        raise FileFormatError(f"{where} was saved for signature {signature!r}, not {expected_signature!r} "
                              "(another world, robot, resolution or carve rule)")
    trees, offset, payload = [], 0, container.payload
    for name, joints, length in entries:
        blob = payload[offset:offset + length]
        trees.append(NamedTree(name, joints, SampleSpaceTree.from_bytes(blob, signature, f"{where}, tree {name!r}")))
        offset += length
    return signature, trees, state
