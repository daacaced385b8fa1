"""The one door through which shrink-sampler imports OMPL.

``ompl==1.7.0`` is pinned because it is the only release on PyPI whose Python bindings expose
``StateSpace.setStateSamplerAllocator`` and ``ob.StateSamplerAllocator``; the 2.0.x (nanobind)
bindings lack them, and their RRTstar never calls a Python override of
``allocDefaultStateSampler``, so a custom sampler cannot be plugged in there. Another OMPL is
detected here and told apart (:data:`OMPL_INSTALL`, :class:`OmplVersionWarning`).

The 1.7.0 wheel ships libompl twice: ``ompl.dll_loader`` loads the copy at the top of
site-packages with ``RTLD_GLOBAL``, while the extension modules link the copy under
``ompl.libs/``. Both copies run their static destructors at exit and the process dies with
SIGSEGV (exit code 139) or an abort (134), even after a bare ``import ompl.util``. The
extension modules find their own copy without help, so the loader is replaced by a no-op before
any OMPL submodule is imported. Every other module of this package imports OMPL from here,
never directly; users may import ``ompl`` themselves *after* this module.

Imported the other way round (``from ompl import base`` first), both copies are already loaded
and nothing can unload one; then :mod:`shrink_sampler.ompl_adapter.exit_guard` ends the
process right after Python's own shutdown, before the copies' destructors run, and
:class:`OmplImportOrderWarning` says so and how to avoid it.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import os
import sys
import warnings
from collections.abc import Iterator
from dataclasses import dataclass

from shrink_sampler.ompl_adapter import exit_guard

#: The OMPL release this package is built and tested against.
PINNED_OMPL = "1.7.0"


class OmplImportOrderWarning(RuntimeWarning):
    """OMPL was imported before this module, so the 1.7.0 wheel's libompl is loaded twice."""


class OmplVersionWarning(RuntimeWarning):
    """The installed OMPL is not the pinned 1.7.0 wheel."""


_ompl_loaded_before_us = ("ompl.util" in sys.modules
                          and not getattr(sys.modules.get("ompl"), "_shrink_sampler_patched", False))

import ompl  # noqa: E402


def _no_dll_loader(lib: str, path: str) -> None:
    """Stand-in for ``ompl.dll_loader``: the extension modules already link their libompl."""


ompl.dll_loader = _no_dll_loader
ompl._shrink_sampler_patched = True

from ompl import base as ob  # noqa: E402
from ompl import geometric as og  # noqa: E402
from ompl import util as ou  # noqa: E402


@contextlib.contextmanager
def quiet_ompl_logs() -> Iterator[None]:
    """OMPL's global log level at WARN inside the block, the level found before restored after.

    The package's own commands and bench runs plan inside this block (OMPL's Info lines, one per
    planner call, would bury their progress lines); importing the package changes nothing, so
    a program that uses OMPL keeps the log level it set, or the wheel's default.
    """
    if not hasattr(ou, "setLogLevel"):
        yield
        return
    previous = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    try:
        yield
    finally:
        ou.setLogLevel(previous)


@dataclass(frozen=True)
class OmplInstall:
    """What was found about the OMPL in use when this module was imported.

    Attributes
    ----------
    version : str
        From the package metadata (``ompl.__version__`` without it), or a note saying it
        is unknown.
    sampler_allocator : bool
        The bindings have ``StateSpace.setStateSamplerAllocator`` and
        ``ob.StateSamplerAllocator``: a Python sampler can be plugged into a space.
    libompl_files : tuple of str
        The libompl files mapped into the process (Linux; empty elsewhere).
    loaded_before_us : bool
        ``ompl.util`` had been imported before this module.
    exit_guard : bool
        libompl is mapped twice and the exit guard is installed.
    """

    version: str
    sampler_allocator: bool
    libompl_files: tuple[str, ...]
    loaded_before_us: bool
    exit_guard: bool

    @property
    def pinned(self) -> bool:
        return self.version == PINNED_OMPL


def _ompl_version() -> str:
    try:
        return importlib.metadata.version("ompl")
    except importlib.metadata.PackageNotFoundError:
        version = getattr(ompl, "__version__", None)
        return str(version) if version else "unknown (no package metadata: a source build?)"


def _inspect_ompl() -> OmplInstall:
    files = exit_guard.libompl_files()
    guarded = len(files) > 1 and exit_guard.install()
    return OmplInstall(
        version=_ompl_version(),
        sampler_allocator=hasattr(ob, "StateSamplerAllocator") and hasattr(ob.StateSpace, "setStateSamplerAllocator"),
        libompl_files=files,
        loaded_before_us=_ompl_loaded_before_us,
        exit_guard=guarded,
    )


#: The OMPL in use, inspected once at import.
OMPL_INSTALL = _inspect_ompl()

#: Where the import order is explained at length (the warning itself stays two lines).
_SEE_DOCS = "import shrink_sampler.ompl_adapter before ompl to avoid it (docs/usage.md, 'Import order')"


def _import_order_message() -> str | None:
    files = OMPL_INSTALL.libompl_files
    if len(files) > 1:
        if OMPL_INSTALL.exit_guard:
            return ("OMPL was imported before shrink_sampler, so libompl is loaded twice; an exit guard ends the "
                    "process after Python's shutdown instead of a crash at exit.\n  " + _SEE_DOCS.capitalize())
        return ("OMPL was imported before shrink_sampler, so libompl is loaded twice and no exit guard could be "
                "installed (no on_exit): the process will crash at exit.\n  " + _SEE_DOCS.capitalize())
    if OMPL_INSTALL.loaded_before_us and not files:  # no /proc/self/maps to tell whether it was loaded twice
        return ("OMPL was imported before shrink_sampler; with the OMPL 1.7.0 wheel the process may crash at exit."
                "\n  " + _SEE_DOCS.capitalize())
    return None


def _warn_at_importer(warning: Warning) -> None:
    """Warn at the first frame outside this package and the import machinery: the user's import."""
    package = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    frame = sys._getframe(1)
    while frame.f_back is not None and (frame.f_code.co_filename.startswith((package, "<frozen"))):
        frame = frame.f_back
    warnings.warn_explicit(warning, type(warning), frame.f_code.co_filename, frame.f_lineno,
                           module=frame.f_globals.get("__name__"),
                           registry=frame.f_globals.setdefault("__warningregistry__", {}))


if (_message := _import_order_message()) is not None:
    _warn_at_importer(OmplImportOrderWarning(_message))


def _version_message() -> str:
    head = f"OMPL {OMPL_INSTALL.version} is installed, not the pinned ompl=={PINNED_OMPL} wheel. "
    if OMPL_INSTALL.sampler_allocator:
        body = ("Its bindings have StateSpace.setStateSamplerAllocator, so ShrinkingSampler may work, but only "
                f"{PINNED_OMPL} is tested (which planners call a Python sampler, the exit-crash workaround). ")
    else:
        body = ("Its bindings lack StateSpace.setStateSamplerAllocator / ob.StateSamplerAllocator (as the 2.x "
                "nanobind bindings do), so no Python sampler can be plugged into a state space: "
                "ShrinkingSampler.allocator() and the shrink sampler of the command line do not work. What does: the "
                "sample-space tree, carving, the pybullet checker and planning with OMPL's own uniform sampler. ")
    return head + body + f"The tested setup: pip install ompl=={PINNED_OMPL} (CPython 3.10-3.12, x86_64 Linux)."


if not OMPL_INSTALL.pinned:
    _warn_at_importer(OmplVersionWarning(_version_message()))


def require_sampler_allocator() -> None:
    """Raise RuntimeError, saying what works instead, when OMPL cannot take a Python sampler."""
    if not OMPL_INSTALL.sampler_allocator:
        raise RuntimeError(_version_message())


__all__ = ["ob", "og", "ou", "ompl", "OMPL_INSTALL", "OmplImportOrderWarning", "OmplVersionWarning",
           "PINNED_OMPL", "quiet_ompl_logs", "require_sampler_allocator"]
