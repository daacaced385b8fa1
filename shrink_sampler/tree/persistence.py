"""The tree's file format (version 1): canonical breadth-first node tables, checksummed.

A tree file is a container of :mod:`shrink_sampler.tree.file_container` with the magic
``b"SSTREE\\r\\n"``: the uint32 format version, the uint32 length of a UTF-8 JSON header, the
header, the payload (each inner level's slot table as int32, then the last level's masks as
uint64, nodes in breadth-first order) and the sha256 of every byte before it; all integers
little-endian. The header declares ``payload_length``, checked against the file's size before
the payload is read.  Counts are not stored: they are recomputed
on load, and the loaded tree is verified.  ``docs/sample_space_tree.md`` has the full table.
"""

from __future__ import annotations

import hashlib
import os

import numpy as np

from shrink_sampler.atomic_files import atomic_write_bytes
from shrink_sampler.errors import FileFormatError
from shrink_sampler.tree.file_container import Container, decode_container, encode_container, read_container
from shrink_sampler.tree.invariants import check_invariants
from shrink_sampler.tree.node_pool import FREE, REMOVED, NodePool
from shrink_sampler.tree.voxel_grid import VoxelGrid

__all__ = ["MAGIC", "canonical_tables", "save", "load", "encode", "decode"]

#: The magic of a tree file (a :mod:`shrink_sampler.tree.file_container` container).
MAGIC = b"SSTREE\r\n"
_FORMAT_VERSION = 1


def canonical_tables(pool: NodePool) -> list[np.ndarray]:
    """Per-level tables in breadth-first order with child indices renumbered.

    Inner levels: (m, 2**d) int32 slot tables; last level: (m,) uint64 voxel masks.  Equal
    trees give equal tables, whatever rows their nodes occupy.
    """
    tables = []
    order = np.zeros(1, dtype=np.int64)
    for level_pool in pool.levels:
        if level_pool.is_leaf_level:
            tables.append(level_pool.mask[order].copy())
            break
        rows = level_pool.slots[order].copy()
        is_node = rows >= 0
        order = rows[is_node].astype(np.int64)  # row-major: the next level's BFS order
        rows[is_node] = np.arange(order.size, dtype=np.int32)
        tables.append(rows)
    return tables


def save(grid: VoxelGrid, pool: NodePool, path: str | os.PathLike, signature: str) -> None:
    """Write a tree atomically (temporary file in the same folder, fsync, rename)."""
    atomic_write_bytes(path, encode(grid, pool, signature))


def encode(grid: VoxelGrid, pool: NodePool, signature: str) -> bytes:
    """The bytes of a tree file (what :func:`save` writes)."""
    tables = canonical_tables(pool)
    chunks = []
    for table in tables:
        if table.dtype == np.uint64:
            chunks.append(table.astype("<u8").tobytes())
        else:
            chunks.append(table.astype("<i4").tobytes())
    payload = b"".join(chunks)
    header = {
        "d": grid.d,
        "depth": grid.depth,
        "low": [float(v) for v in grid.low],
        "high": [float(v) for v in grid.high],
        "periodic": [bool(v) for v in grid.periodic],
        "signature": signature,
        "level_nodes": [int(t.shape[0]) for t in tables],
        "payload_length": len(payload),
        "payload_sha256": hashlib.sha256(payload).hexdigest(),
    }
    return encode_container(MAGIC, _FORMAT_VERSION, header, payload)


def _declared_payload(header: dict, version: int) -> int:
    """The payload length the header declares, refused unless its node tables add up to it."""
    length = int(header["payload_length"])
    d, depth = int(header["d"]), int(header["depth"])
    level_nodes = [int(v) for v in header["level_nodes"]]
    if not (1 <= d <= 8 and 1 <= depth <= 64):
        raise ValueError(f"d={d}, depth={depth}")
    if len(level_nodes) != depth:
        raise ValueError(f"node table layout {level_nodes} has not depth={depth} levels")
    if any(not 0 <= count <= 2 ** (d * level) for level, count in enumerate(level_nodes)):
        raise ValueError(f"node counts {level_nodes} exceed the levels' capacities")
    tables = sum(level_nodes[:-1]) * 4 * 2**d + level_nodes[-1] * 8
    if tables != length:
        raise ValueError(f"payload_length {length} differs from the {tables} bytes of the node tables")
    return length


def load(path: str | os.PathLike, expected_signature: str | None) -> tuple[VoxelGrid, NodePool, str]:
    """Read a tree written by :func:`save`, verifying everything (see :func:`decode`).

    The header's declared sizes are checked against the file's before the payload is read.
    """
    container = read_container(path, MAGIC, (_FORMAT_VERSION,), "sample space tree file", _declared_payload)
    return _tree_of(container, expected_signature, f"sample space tree file {str(path)!r}")


def decode(data: bytes, expected_signature: str | None, where: str) -> tuple[VoxelGrid, NodePool, str]:
    """Read the bytes of a tree file, verifying everything; ``where`` names them in errors.

    Returns
    -------
    grid, pool, signature
        The tree's voxels, its nodes (counts recomputed) and the signature it was saved with.

    Raises
    ------
    FileFormatError
        On a wrong magic, unknown version, truncation, checksum mismatch, inconsistent
        content or, when ``expected_signature`` is given, another signature; the message says
        which.
    """
    return _tree_of(decode_container(data, MAGIC, (_FORMAT_VERSION,), where, _declared_payload),
                    expected_signature, where)


def _tree_of(container: Container, expected_signature: str | None, where: str) -> tuple[VoxelGrid, NodePool, str]:
    header, payload = container.header, container.payload
    if hashlib.sha256(payload).hexdigest() != header.get("payload_sha256"):
        raise FileFormatError(f"{where} is corrupted (payload checksum mismatch)")
    try:
        signature = str(header["signature"])
        grid = VoxelGrid(header["low"], header["high"], int(header["depth"]),
                         np.asarray(header["periodic"], dtype=bool))
        level_nodes = [int(v) for v in header["level_nodes"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise FileFormatError(f"{where} has an invalid header: {exc}") from None
    if grid.d != int(header.get("d", -1)):
        raise FileFormatError(f"{where} has an invalid header (d)")
    if expected_signature is not None and signature != expected_signature:
        raise FileFormatError(
            f"{where} was saved for signature {signature!r}, not {expected_signature!r} "
            "(another world or robot)"
        )
    pool = NodePool(grid.d, grid.depth)
    _read_payload(pool, payload, level_nodes, where)
    return grid, pool, signature


def _read_payload(pool: NodePool, payload: bytes, level_nodes: list[int], where: str) -> None:
    """Install the node tables of ``payload`` in a fresh pool, recount and verify it."""
    B = pool.branching
    if len(level_nodes) != pool.depth or level_nodes[0] != 1 or min(level_nodes) < 0:
        raise FileFormatError(f"{where} has an invalid node table layout {level_nodes}")
    offset = 0
    tables = []
    for level, count in enumerate(level_nodes):
        leaf = level == pool.depth - 1
        size = count * (8 if leaf else 4 * B)
        if offset + size > len(payload):
            raise FileFormatError(f"{where}: payload shorter than its node tables")
        if leaf:
            table = np.frombuffer(payload, dtype="<u8", count=count, offset=offset).astype(np.uint64)
            if (table & ~pool.full_mask).any():
                raise FileFormatError(f"{where}: voxel mask bits beyond {B} children")
        else:
            table = np.frombuffer(payload, dtype="<i4", count=count * B, offset=offset)
            table = table.astype(np.int32).reshape(count, B)
            if ((table < 0) & (table != FREE) & (table != REMOVED)).any():
                raise FileFormatError(f"{where}: invalid sentinel at level {level}")
            if not np.array_equal(table[table >= 0], np.arange(level_nodes[level + 1])):
                raise FileFormatError(f"{where}: inconsistent child references at level {level}")
        offset += size
        tables.append(table)
    if offset != len(payload):
        raise FileFormatError(f"{where}: payload length does not match its node tables")
    # Install the tables; the root allocated by NodePool() is row 0 of level 0.
    for level, table in enumerate(tables):
        level_pool = pool.levels[level]
        level_pool.reserve(table.shape[0])
        if level_pool.is_leaf_level:
            level_pool.mask[: table.shape[0]] = table
        else:
            level_pool.slots[: table.shape[0]] = table
        level_pool.size = table.shape[0]
        level_pool.n_free = 0
    pool.recount([np.arange(level_pool.size, dtype=np.int64) for level_pool in pool.levels])
    try:
        check_invariants(pool)
    except AssertionError as exc:
        raise FileFormatError(f"{where} holds an invalid tree: {exc}") from None
