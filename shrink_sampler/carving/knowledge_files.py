"""Files of learned knowledge: several sample-space trees under one signature (pure numpy).

A base rule's knowledge is one tree, saved as a plain tree file (``SSTREE``, see
:mod:`shrink_sampler.tree.persistence`). The arm rules' is several trees, or a tree and the
boxes it knows, saved as one *knowledge file*: the magic ``b"SSKNOW\\r\\n"``, the uint32 format
version, the uint32 length of a UTF-8 JSON header ``{"signature": ..., "trees": [{"name": ...,
"joints": [...], "length": ...}], "boxes": [...]}`` (``boxes``, the ``arm`` rule's known boxes
as :meth:`KnownArmObstacles.to_json` writes them, may be absent: none), each tree's file bytes
in that order, and the sha256 of every byte before it. Each tree keeps its own checksums too.
All integers are little-endian.
"""

from __future__ import annotations

import hashlib
import json
import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shrink_sampler.atomic_files import atomic_write_bytes
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["KNOWLEDGE_MAGIC", "NamedTree", "is_knowledge_file", "save_trees", "load_trees"]

KNOWLEDGE_MAGIC = b"SSKNOW\r\n"
_FORMAT_VERSION = 1
_PREFIX = struct.Struct("<8sII")  # magic, format version, header length
_DIGEST_SIZE = 32


@dataclass(frozen=True)
class NamedTree:
    """One tree of a knowledge file: its name, the joints (``JOINT_NAMES``) its axes are, the tree."""

    name: str
    joints: tuple[str, ...]
    tree: SampleSpaceTree


def is_knowledge_file(path: str | os.PathLike) -> bool:
    """Whether ``path`` starts like a knowledge file (not a plain tree file)."""
    with open(path, "rb") as stream:
        return stream.read(len(KNOWLEDGE_MAGIC)) == KNOWLEDGE_MAGIC


def save_trees(path: str | os.PathLike, signature: str, trees: list[NamedTree],
               boxes: list[dict[str, Any]] | None = None) -> None:
    """Write the trees (and known boxes, JSON records) atomically as one knowledge file stamped with ``signature``."""
    blobs = [named.tree.to_bytes(signature) for named in trees]
    header: dict[str, Any] = {"signature": signature,
                              "trees": [{"name": named.name, "joints": list(named.joints), "length": len(blob)}
                                        for named, blob in zip(trees, blobs)]}
    if boxes is not None:
        header["boxes"] = boxes
    header_bytes = json.dumps(header, sort_keys=True).encode("utf-8")
    body = _PREFIX.pack(KNOWLEDGE_MAGIC, _FORMAT_VERSION, len(header_bytes)) + header_bytes + b"".join(blobs)
    atomic_write_bytes(path, body + hashlib.sha256(body).digest())


def load_trees(path: str | os.PathLike, expected_signature: str | None = None
               ) -> tuple[str, list[NamedTree], list[dict[str, Any]] | None]:
    """Read a knowledge file, verifying it; returns its signature, trees and known boxes (None: absent).

    Raises
    ------
    ValueError
        Naming the file and what is wrong: not a knowledge file, another version, truncated,
        corrupted, or (when ``expected_signature`` is given) saved for another signature.
    """
    data = Path(path).read_bytes()
    where = f"knowledge file {str(path)!r}"
    if len(data) < _PREFIX.size + _DIGEST_SIZE:
        raise ValueError(f"{where} is truncated ({len(data)} bytes)")
    magic, version, header_length = _PREFIX.unpack_from(data)
    if magic != KNOWLEDGE_MAGIC:
        raise ValueError(f"{where} is not a knowledge file (bad magic {magic!r})")
    if version != _FORMAT_VERSION:
        raise ValueError(f"{where} has format version {version}; this code reads {_FORMAT_VERSION}")
    body = data[:-_DIGEST_SIZE]
    if hashlib.sha256(body).digest() != data[-_DIGEST_SIZE:]:
        raise ValueError(f"{where} is corrupted or truncated (checksum mismatch)")
    header_end = _PREFIX.size + header_length
    try:
        header = json.loads(body[_PREFIX.size:header_end].decode("utf-8"))
        signature = str(header["signature"])
        entries = [(str(e["name"]), tuple(str(j) for j in e["joints"]), int(e["length"])) for e in header["trees"]]
        boxes = header.get("boxes")
        if boxes is not None and not (isinstance(boxes, list) and all(isinstance(b, dict) for b in boxes)):
            raise ValueError(f"boxes must be a list of records, got {type(boxes).__name__}")
    except (UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{where} has a corrupted header: {error}") from None
    if expected_signature is not None and signature != expected_signature:
        raise ValueError(f"{where} was saved for signature {signature!r}, not {expected_signature!r} "
                         "(another world, robot, resolution or carve rule)")
    trees, offset = [], header_end
    for name, joints, length in entries:
        blob = body[offset:offset + length]
        if len(blob) != length:
            raise ValueError(f"{where}: tree {name!r} is cut off")
        trees.append(NamedTree(name, joints, SampleSpaceTree.from_bytes(blob, signature, f"{where}, tree {name!r}")))
        offset += length
    if offset != len(body):
        raise ValueError(f"{where} has {len(body) - offset} bytes after its trees")
    return signature, trees, boxes
