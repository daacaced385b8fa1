"""The one door through which shrink-sampler imports OMPL.

``ompl==1.7.0`` is pinned because it is the only release on PyPI whose Python bindings expose
``StateSpace.setStateSamplerAllocator`` and ``ob.StateSamplerAllocator``; the 2.0.x (nanobind)
bindings lack them, and their RRTstar never calls a Python override of
``allocDefaultStateSampler``, so a custom sampler cannot be plugged in there.

The 1.7.0 wheel ships libompl twice: ``ompl.dll_loader`` loads the copy at the top of
site-packages with ``RTLD_GLOBAL``, while the extension modules link the copy under
``ompl.libs/``. Both copies run their static destructors at exit and the process dies with
SIGSEGV (exit code 139), even after a bare ``import ompl.util``. The extension modules find
their own copy without help, so the loader is replaced by a no-op before any OMPL submodule is
imported. Every other module of this package imports OMPL from here, never directly.
"""

from __future__ import annotations

import sys

if "ompl.util" in sys.modules and not getattr(sys.modules["ompl"], "_shrink_sampler_patched", False):
    # Someone imported OMPL before us: the second libompl is already loaded and nothing we do
    # now can prevent the crash at exit. Say so instead of failing mysteriously later.
    import warnings

    warnings.warn(
        "ompl.util was imported before shrink_sampler.ompl_adapter.bindings; the OMPL 1.7.0 wheel may "
        "crash at interpreter exit (double libompl). Import shrink_sampler first.",
        RuntimeWarning,
        stacklevel=2,
    )

import ompl  # noqa: E402


def _no_dll_loader(lib: str, path: str) -> None:
    """Stand-in for ``ompl.dll_loader``: the extension modules already link their libompl."""


ompl.dll_loader = _no_dll_loader
ompl._shrink_sampler_patched = True

from ompl import base as ob  # noqa: E402
from ompl import geometric as og  # noqa: E402
from ompl import util as ou  # noqa: E402

ou.setLogLevel(ou.LogLevel.LOG_WARN)

__all__ = ["ob", "og", "ou", "ompl"]
