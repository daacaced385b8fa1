"""Writing files so that a reader never sees half of one: temporary file, fsync, rename.

The file gets the mode an ordinary ``open(path, "w")`` would give it (0666 less the umask; an
existing file keeps its mode), not the 0600 of the temporary file, and every error names the
path the caller gave, never the temporary file.

Paths that are not regular files are written as ``cp`` writes them: a symbolic link is
followed and its target is written atomically (the link stays a link), and an existing node
that is not a regular file (character or block device, FIFO) is opened and written in place,
since replacing it would turn ``/dev/null`` or a pipe into a plain file.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

from shrink_sampler.errors import ConfigurationError


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], None]) -> Path:
    """Call ``write(handle)`` on a temporary file beside ``path``, then rename it to ``path``.

    The temporary file lives in the same folder, so the final ``os.replace`` is atomic; on any
    error it is removed and ``path`` is left as it was. A symbolic link ``path`` has its
    target written so (the link is kept); an existing device or FIFO is written directly.

    Returns
    -------
    pathlib.Path
        ``path`` as given.
    """
    given = Path(path)
    path = resolved_target(given)
    if is_special_file(path):
        _write_in_place(path, given, write)
        return given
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
            raise _naming(error, given) from None
        raise
    return given


def resolved_target(path: str | os.PathLike) -> Path:
    """``path`` with its symbolic links followed (a dangling link names the file it would create)."""
    path = Path(path)
    return Path(os.path.realpath(path)) if path.is_symlink() else path


def is_special_file(path: str | os.PathLike) -> bool:
    """True for an existing node that is neither a regular file nor a folder (device, FIFO, socket)."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return not (stat.S_ISREG(mode) or stat.S_ISDIR(mode))


def _write_in_place(path: Path, given: Path, write: Callable[[BinaryIO], None]) -> None:
    """Write to a device or FIFO directly (no truncation, no rename: it has no contents to replace)."""
    try:
        descriptor = os.open(path, os.O_WRONLY | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        raise _naming(error, given) from None
    with os.fdopen(descriptor, "wb") as stream:
        write(stream)
        stream.flush()


def check_writable(path: str | os.PathLike, what: str = "output file") -> Path:
    """Refuse, before any long work, a file path that could not be written later.

    The folder may be missing (it is created then, as the writers here do) but must be
    creatable and writable; ``path`` itself must not be a folder.

    A symbolic link is judged by its target; an existing device or FIFO must be open for
    writing to this process.

    Raises
    ------
    ConfigurationError
        Naming ``what`` and the path as given.
    """
    path = Path(path)
    target = resolved_target(path)
    if target.is_dir():
        raise ConfigurationError(f"{what} {path} is a folder, not a file")
    if is_special_file(target):
        if not os.access(target, os.W_OK):
            raise ConfigurationError(f"{what} {path} cannot be written: permission denied")
        return path
    folder = target.parent if str(target.parent) else Path(".")
    _make_writable_folder(folder, lambda reason: f"{what} {path} cannot be written: its folder {folder} {reason}")
    return path


def check_writable_folder(folder: str | os.PathLike, what: str = "output folder") -> Path:
    """Create ``folder`` if needed and refuse it unless files can be created in it.

    Raises
    ------
    ConfigurationError
        Naming ``what`` and the folder as given.
    """
    folder = Path(folder)
    _make_writable_folder(folder, lambda reason: f"{what} {folder} {reason}")
    return folder


def _make_writable_folder(folder: Path, message: Callable[[str], str]) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigurationError(message(f"cannot be created ({_reason(error)})")) from None
    if not folder.is_dir():
        raise ConfigurationError(message("is not a folder"))
    try:
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as error:
        raise ConfigurationError(message(f"does not take new files ({_reason(error)})")) from None


def _reason(error: OSError) -> str:
    return (error.strerror or str(error)).lower()


def file_mode(path: str | os.PathLike) -> int:
    """The mode a file written at ``path`` gets here: its own if it exists, else 0666 less the umask.

    For writers that build a file under another name themselves (SQLite) and rename it.
    """
    return _mode_for(resolved_target(path))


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
