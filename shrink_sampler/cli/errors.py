"""How the command line ends on an error: the user's mistakes (exit 2) apart from the package's bugs (exit 1).

A user's mistake is a :class:`~shrink_sampler.errors.ShrinkSamplerError` (a bad option, suite or
file) or an ``OSError`` about a path the user named (or a file inside a folder they named): one
line on stderr, exit status 2. Anything else is a bug of the package: a line saying so, then the
traceback to report.
"""

from __future__ import annotations

import argparse
import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

from shrink_sampler.errors import ShrinkSamplerError

#: Exit status of a refused command (as argparse uses for bad arguments).
EXIT_USAGE = 2
#: Exit status of a bug of the package (and of a bench with failed runs).
EXIT_BUG = 1

BUG_HEADER = ("shrink-sampler {command}: internal error, a bug of shrink-sampler rather than a mistake of yours; "
              "please report it with the traceback below:")


def is_users_error(error: BaseException, args: argparse.Namespace) -> bool:
    """Whether ``error`` is the user's (exit 2) rather than a bug (exit 1); see the module docstring."""
    if isinstance(error, ShrinkSamplerError):
        return True
    if not isinstance(error, OSError):
        return False
    named = [Path(value) for value in vars(args).values() if isinstance(value, Path)]
    return any(_within(filename, given) for filename in (error.filename, error.filename2) if filename is not None
               for given in named)


def _within(filename: str | bytes | int, given: Path) -> bool:
    if isinstance(filename, int):  # a file descriptor
        return False
    path = Path(os.fsdecode(filename)).absolute()
    given = given.absolute()
    return path == given or given in path.parents


@contextlib.contextmanager
def removed_if_left_empty(folder: Path | None) -> Iterator[None]:
    """On leaving, remove ``folder`` and the parents made for it if the command left them empty.

    A refused or interrupted command then leaves no empty ``--out`` folder behind; a folder that
    existed before is never removed.
    """
    made: list[Path] = []
    if folder is not None:
        path = Path(folder).absolute()
        while not os.path.lexists(path) and path != path.parent:
            made.append(path)  # deepest first
            path = path.parent
    try:
        yield
    finally:
        for path in made:
            try:
                path.rmdir()
            except OSError:  # not empty (the command wrote there), or never made
                if path.exists():
                    break
