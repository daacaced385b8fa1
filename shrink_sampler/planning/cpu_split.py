"""Where a mission's time goes: pybullet, the motion validator, the validity checker, the
sampler, carving, and OMPL (the rest).

:class:`TimeSplit` wraps a few Python entry points of one :class:`MissionPlanner` (the scene's
collision and clearance queries, the validity checker's ``check_configuration``, the motion
validator's check) in timers that charge elapsed time to whatever was running, so each share is
*exclusive*: pybullet queries made by the motion validator count as pybullet, not as the
validator, and the validator's share is its own Python walk. The sampler's and carving's seconds
are the strategy's own counters (``sampler_time_s`` and ``carve_time_s``, timed around every
draw and every collision listener call): the draws run between the wrapped calls (charged to
OMPL by the timers, so moved out of it), and carving runs inside the validity checker's
listener call (moved out of the checker's share). OMPL is the remainder: C++ planning, nearest
neighbours, Boost.Python's glue and the callbacks' Python code that is not wrapped (the
termination condition, state conversions in ``isValid``).

The clock is ``time.perf_counter`` (a fraction of a microsecond a call, against several for
the per-thread CPU clocks), so the seconds are elapsed time of the single planning thread; the
shares are what compares. A window's total is the elapsed time of ``solve`` up to its end.
The overhead is two clock reads and a few list operations per wrapped call; ``calls`` counts
them so that it can be stated (see ``benchmarks/first_solution_split.py``).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

#: Exclusive shares, in the order they are reported.
SHARES = ("pybullet", "motion_validator", "validity_checker", "sampler", "carving", "ompl")

_OMPL, _PYBULLET, _MOTION, _CHECKER = 0, 1, 2, 3
_WRAPPED = {"pybullet": _PYBULLET, "motion_validator": _MOTION, "validity_checker": _CHECKER}


class TimeSplit:
    """Exclusive timers over wrapped methods; one window at a time (:meth:`start`, :meth:`split`)."""

    def __init__(self) -> None:
        self._seconds = [0.0, 0.0, 0.0, 0.0]
        self._stack = [_OMPL]
        self._mark = [time.perf_counter()]
        self._calls = [0]
        self._began = self._mark[0]
        self._restore: list[tuple[Any, str]] = []

    @property
    def calls(self) -> int:
        """Wrapped calls since :meth:`start`."""
        return self._calls[0]

    def wrap(self, owner: Any, names: tuple[str, ...], share: str) -> None:
        """Time ``owner.<name>`` for each name ``owner`` has as ``share`` (an instance attribute
        shadows the method, so only Python callers that look the method up on ``owner`` are timed)."""
        category = _WRAPPED[share]
        for name in names:
            if not hasattr(owner, name):
                continue
            setattr(owner, name, self._timed(getattr(owner, name), category))
            self._restore.append((owner, name))

    def unwrap(self) -> None:
        """Remove every wrapper (the methods are the class's again)."""
        for owner, name in reversed(self._restore):
            owner.__dict__.pop(name, None)
        self._restore.clear()

    def _timed(self, method: Callable[..., Any], category: int) -> Callable[..., Any]:
        seconds, stack, mark, calls, clock = self._seconds, self._stack, self._mark, self._calls, time.perf_counter

        def timed(*args: Any, **kwargs: Any) -> Any:
            now = clock()
            seconds[stack[-1]] += now - mark[0]
            stack.append(category)
            mark[0] = now
            calls[0] += 1
            try:
                return method(*args, **kwargs)
            finally:
                now = clock()
                seconds[stack.pop()] += now - mark[0]
                mark[0] = now

        return timed

    def start(self) -> None:
        """Zero the timers: a new window begins now (at the start of ``solve``)."""
        now = time.perf_counter()
        self._seconds[:] = [0.0, 0.0, 0.0, 0.0]
        self._stack[:] = [_OMPL]
        self._mark[0] = now
        self._calls[0] = 0
        self._began = now

    def split(self, sampler_s: float = 0.0, carving_s: float = 0.0) -> dict[str, float]:
        """Seconds of each of ``SHARES`` since :meth:`start`, and ``total``; the timers keep running.

        ``sampler_s`` and ``carving_s`` are the strategy's counters for the same window.
        """
        now = time.perf_counter()
        seconds = list(self._seconds)
        seconds[self._stack[-1]] += now - self._mark[0]
        return {
            "pybullet": seconds[_PYBULLET],
            "motion_validator": seconds[_MOTION],
            "validity_checker": max(seconds[_CHECKER] - carving_s, 0.0),
            "sampler": sampler_s,
            "carving": carving_s,
            "ompl": max(seconds[_OMPL] - sampler_s, 0.0),
            "total": now - self._began,
        }
