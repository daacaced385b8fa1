"""The one binary container of the package's files: magic, version, JSON header, payload, checksum.

All integers are little-endian. A file is an 8-byte magic, the uint32 format version, the uint32
length of a UTF-8 JSON header (an object), the header, the payload and the sha256 of every byte
before it. The header declares the payload's length (how, is the format's business: a field, or
a sum of fields), so a reader checks the file's size against the declaration *before* it reads
the payload: a damaged or foreign file of any size is refused after reading its first bytes.

Sample space trees (``SSTREE``, :mod:`shrink_sampler.tree.persistence`) and knowledge files
(``SSKNOW``, :mod:`shrink_sampler.carving.knowledge_files`) are both such containers.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, BinaryIO

from shrink_sampler.errors import FileFormatError

__all__ = ["Container", "encode_container", "read_container", "decode_container", "peek_magic"]

_PREFIX = struct.Struct("<8sII")  # magic, format version, header length
_DIGEST_SIZE = 32
#: Headers are small JSON objects (a signature, bounds, counts, known boxes): a declared length
#: beyond this is damage, refused before it is read.
MAX_HEADER_BYTES = 64 * 2**20
_CHUNK = 2**20


@dataclass(frozen=True)
class Container:
    """What a container file holds: its format version, header object and payload bytes."""

    version: int
    header: dict[str, Any]
    payload: bytes


def encode_container(magic: bytes, version: int, header: dict[str, Any], payload: bytes) -> bytes:
    """The bytes of a container file (header written with sorted keys)."""
    if len(magic) != 8:
        raise ValueError(f"a container magic has 8 bytes, got {magic!r}")
    header_bytes = json.dumps(header, sort_keys=True).encode("utf-8")
    body = _PREFIX.pack(magic, version, len(header_bytes)) + header_bytes + payload
    return body + hashlib.sha256(body).digest()


def peek_magic(path: str | os.PathLike) -> bytes:
    """The first 8 bytes of ``path`` (fewer when it is shorter)."""
    with open(path, "rb") as stream:
        return stream.read(8)


def read_container(path: str | os.PathLike, magic: bytes, versions: Iterable[int], what: str,
                   payload_length: Callable[[dict[str, Any], int], int]) -> Container:
    """Read a container file from disk, verifying it; see :func:`decode_container`."""
    where = f"{what} {str(path)!r}"
    with open(path, "rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        return _read(stream, size, magic, tuple(versions), where, payload_length)


def decode_container(data: bytes, magic: bytes, versions: Iterable[int], where: str,
                     payload_length: Callable[[dict[str, Any], int], int]) -> Container:
    """Read a container from bytes, verifying it.

    Parameters
    ----------
    magic, versions
        What the format is: its magic and the versions this code reads.
    where
        Names the data in error messages (e.g. ``sample space tree file 't.sst'``).
    payload_length
        ``payload_length(header, version)``: the payload length the header declares; raises
        KeyError, TypeError or ValueError on a header that declares none.

    Raises
    ------
    FileFormatError
        On another magic, an unknown version, a header that is not a JSON object, a size that
        differs from the declared one (truncated, trailing bytes) or a checksum mismatch; the
        message names ``where`` and what is wrong.
    """
    return _read(io.BytesIO(data), len(data), magic, tuple(versions), where, payload_length)


def _read(stream: BinaryIO, size: int, magic: bytes, versions: tuple[int, ...], where: str,
          payload_length: Callable[[dict[str, Any], int], int]) -> Container:
    prefix = stream.read(_PREFIX.size)
    if len(prefix) < _PREFIX.size:
        raise FileFormatError(f"{where} is truncated ({size} bytes)")
    found, version, header_length = _PREFIX.unpack(prefix)
    if found != magic:
        raise FileFormatError(f"{where} is not a {_kind(where)} (bad magic {found!r})")
    if version not in versions:
        raise FileFormatError(f"{where} has format version {version}; this code reads "
                              f"{' and '.join(map(str, versions))}")
    if header_length > MAX_HEADER_BYTES or _PREFIX.size + header_length + _DIGEST_SIZE > size:
        raise FileFormatError(f"{where} is truncated or damaged (header of {header_length} bytes "
                              f"in a file of {size})")
    header_bytes = stream.read(header_length)
    try:
        header = json.loads(header_bytes.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise FileFormatError(f"{where} has a corrupted header: {error}") from None
    if not isinstance(header, dict):
        raise FileFormatError(f"{where} has a corrupted header (not an object)")
    try:
        length = int(payload_length(header, version))
    except (KeyError, TypeError, ValueError) as error:
        raise FileFormatError(f"{where} has an invalid header: {error}") from None
    expected = _PREFIX.size + header_length + length + _DIGEST_SIZE
    if length < 0 or size < expected:
        raise FileFormatError(f"{where} is truncated: {size} of {expected} bytes")
    if size > expected:
        raise FileFormatError(f"{where} has {size - expected} trailing bytes")
    digest = hashlib.sha256(prefix)
    digest.update(header_bytes)
    chunks = []
    remaining = length
    while remaining:
        chunk = stream.read(min(remaining, _CHUNK))
        if not chunk:
            raise FileFormatError(f"{where} is truncated (payload cut off)")
        digest.update(chunk)
        chunks.append(chunk)
        remaining -= len(chunk)
    if digest.digest() != stream.read(_DIGEST_SIZE):
        raise FileFormatError(f"{where} is corrupted (checksum mismatch)")
    return Container(version, header, b"".join(chunks))


def _kind(where: str) -> str:
    """'sample space tree file' of "sample space tree file 'x'" (the words before the name)."""
    return where.split(" '")[0].split(', ')[0] if " '" in where else "file of this kind"
