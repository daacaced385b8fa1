"""pybullet, imported quietly, and the little every checker needs from it.

Every module of the package that talks to pybullet imports it from here, so its build-time
banner never reaches a ``--json`` document on stdout, and every checker reads pybullet's
closest-point tuples the same way.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator, Sequence

import numpy as np

__all__ = ["pybullet", "c_output_silenced", "closest_distance", "connect_direct", "contact_point_fields"]


def _flush_c_stdio() -> None:
    """Flush C's stdio buffers: printf output sits there, not yet in file descriptor 1."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to ask: nothing buffered we could reach
        pass


@contextlib.contextmanager
def c_output_silenced(*descriptors: int) -> Iterator[None]:
    """Discard what C code writes to the file ``descriptors`` (1, 2) for the duration of the block.

    pybullet prints its build time when imported (on stdout when that is a terminal, else on
    stderr) and ``argv[0]=`` on connect, with printf; on stdout they would corrupt the
    ``--json`` document, and they say nothing a user needs. printf to a pipe only fills C's
    buffer, which would reach the pipe after the descriptor is restored: C's buffers are
    flushed on both sides of the redirection.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    saved = {}
    try:
        for descriptor in descriptors:
            saved[descriptor] = os.dup(descriptor)
    except OSError:  # no real stdout or stderr (e.g. a closed descriptor): nothing to protect
        pass
    _flush_c_stdio()
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for descriptor in saved:
            os.dup2(devnull, descriptor)
        yield
    finally:
        _flush_c_stdio()
        for descriptor, copy in saved.items():
            os.dup2(copy, descriptor)
            os.close(copy)
        os.close(devnull)


# pybullet's banner is no warning or error: nothing on stderr is lost by silencing it too.
with c_output_silenced(1, 2):
    import pybullet


def contact_point_fields(points: Sequence[tuple]) -> dict[str, np.ndarray]:
    """A :class:`~shrink_sampler.collision.reports.CollisionReport`'s point fields from pybullet's
    closest-point tuples of (A = a robot link, B = what it touches): position on A (index 5), on B
    (6), signed distance (8)."""
    return {"points_on_obstacle": np.array([p[6] for p in points], dtype=float),
            "points_on_robot": np.array([p[5] for p in points], dtype=float),
            "distances": np.array([p[8] for p in points], dtype=float)}


def closest_distance(body_a: int, body_b: int, cap: float, client_id: int, **links: int) -> float:
    """The smallest signed distance ``getClosestPoints`` finds between two bodies (or the links
    ``linkIndexA`` / ``linkIndexB`` of them), ``cap`` when nothing lies within ``cap``."""
    best = float(cap)
    for point in pybullet.getClosestPoints(body_a, body_b, best, physicsClientId=client_id, **links):
        if point[8] < best:
            best = point[8]
    return best


def connect_direct() -> int:
    """Connect a private pybullet DIRECT client (never the global one) quietly; its client id.

    The id is what every pybullet function takes as ``physicsClientId``. The scene owns it
    rather than wrapping it in ``pybullet_utils.bullet_client.BulletClient``: that wrapper
    keeps the id only in a private attribute (``_client``), and its per-call
    ``functools.partial`` costs a few microseconds, which the collision check, called tens of
    thousands of times a mission, does not pay.
    """
    with c_output_silenced(1):
        client_id = pybullet.connect(pybullet.DIRECT)
    if client_id < 0:
        raise RuntimeError("pybullet could not start a DIRECT physics client")
    return client_id
