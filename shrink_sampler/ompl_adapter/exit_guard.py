"""Surviving a libompl loaded twice: find the copies, and end the process before they crash.

This module must not import OMPL: it runs when OMPL may already be half broken.

When ``ompl.util`` is imported before :mod:`shrink_sampler.ompl_adapter.bindings` could
disable ``ompl.dll_loader``, the 1.7.0 wheel's two libompl copies are both mapped. Nothing can
unload one, and their static destructors, which run inside the C library's ``exit()`` after
Python has finished its own shutdown, destroy each other's objects (exit code 134 or 139).

The guard registers two C-level exit handlers that run before those destructors (exit
handlers run in reverse order of registration, and libompl registered its destructors when it
was loaded, before the guard): ``fflush(NULL)``, so that no C or C++ output still buffered is
lost, then ``_exit(status)`` with the status ``exit()`` was given. Python's own shutdown
(``atexit`` callbacks, flushing ``sys.stdout``) has completed by then; what is skipped are the
C/C++ static destructors and C exit handlers registered before the guard. Both handlers are C
functions of glibc called directly (``on_exit`` hands ``_exit`` the status; ``__cxa_atexit``
hands ``fflush`` its NULL argument), so no Python code runs after the interpreter is gone.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

_installed = False


def libompl_files() -> tuple[str, ...]:
    """Paths of the distinct libompl files mapped into this process (Linux); () when unknown."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return ()
    files = set()
    for line in maps.splitlines():
        fields = line.split(maxsplit=5)
        if len(fields) == 6 and os.path.basename(fields[5]).startswith("libompl"):
            files.add(fields[5].strip())
    return tuple(sorted(files))


def install() -> bool:
    """Register the exit guard once; False when this C library lacks ``on_exit`` (not glibc)."""
    global _installed
    if _installed:
        return True
    try:
        libc = ctypes.CDLL(None)
        on_exit, cxa_atexit = libc.on_exit, libc.__cxa_atexit
        exit_now, flush = libc._exit, libc.fflush
    except (OSError, AttributeError):
        return False
    on_exit.argtypes = [ctypes.c_void_p, ctypes.c_void_p]
    on_exit.restype = ctypes.c_int
    cxa_atexit.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
    cxa_atexit.restype = ctypes.c_int
    # Registered first, runs last: _exit(status) before libompl's static destructors.
    if on_exit(ctypes.cast(exit_now, ctypes.c_void_p), None) != 0:
        return False
    # Registered second, runs first: fflush(NULL) flushes every C stdio stream (std::cout too).
    cxa_atexit(ctypes.cast(flush, ctypes.c_void_p), None, None)
    _installed = True
    return True
