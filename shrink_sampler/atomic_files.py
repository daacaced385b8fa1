"""Writing files so that a reader never sees half of one: temporary file, fsync, rename.

The file gets the mode an ordinary ``open(path, "w")`` would give it (0666 less the umask; an
existing file keeps its mode), not the 0600 of the temporary file, and every error names the
path the caller gave, never the temporary file.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary file lives in the same folder, so the final ``os.replace`` is atomic; on any
    error it is removed and ``path`` is left as it was.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    try:
        handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent or ".")
    except OSError as error:
        raise _naming(error, path) from None
    try:
        with os.fdopen(handle, "wb") as stream:
            os.fchmod(stream.fileno(), _mode_for(path))
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temporary, path)
    except BaseException as error:
        try:
            os.unlink(temporary)
        except FileNotFoundError:
            pass
        if isinstance(error, OSError) and error.filename == temporary:
            raise _naming(error, path) from None
        raise
    return path


def check_writable(path: str | os.PathLike, what: str = "output file") -> Path:
    """Refuse, before any long work, a file path that could not be written later.

    The folder may be missing (it is created then, as the writers here do) but must be
    creatable and writable; ``path`` itself must not be a folder.

    Raises
    ------
    ValueError
        Naming ``what`` and the path as given.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{what} {path} is a folder, not a file")
    check_writable_folder(path.parent if str(path.parent) else Path("."), what=f"folder of {what} {path}")
    return path


def check_writable_folder(folder: str | os.PathLike, what: str = "output folder") -> Path:
    """Create ``folder`` if needed and refuse it unless files can be created in it.

    Raises
    ------
    ValueError
        Naming ``what`` and the folder as given.
    """
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"{what} {folder} cannot be created: {error.strerror or error}") from None
    if not folder.is_dir():
        raise ValueError(f"{what} {folder} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ValueError(f"{what} {folder} is not writable: {error.strerror or error}") from None
    return folder


def _mode_for(path: Path) -> int:
    """The mode ``path`` has, or the one a new file gets: 0666 less the process umask."""
    try:
        return path.stat().st_mode & 0o7777
    except OSError:
        return 0o666 & ~_umask()


def _umask() -> int:
    # Linux reports the umask without changing it; elsewhere set-and-restore is the only way.
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _naming(error: OSError, path: Path) -> OSError:
    """The same error about the caller's path instead of the temporary file."""
    return type(error)(error.errno, error.strerror, str(path))


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically."""
    return atomic_write(path, lambda stream: stream.write(data))


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))
