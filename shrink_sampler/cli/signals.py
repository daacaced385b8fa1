"""SIGINT and SIGTERM while a command runs: a stop request to poll, or an interruption.

``shrink-sampler`` holds a :class:`SignalStop` from the start of every command but ``bench``
(whose runner has its own handlers): a signal ends the command at once, wherever it is (world
generation, mission placement, tree loading), with one line saying what was kept. Planning is
the exception: inside :meth:`SignalStop.deferred`, once the planner has polled the stop request
(``stop()``, asked before each mission and at every RRT* iteration), the first signal is only
recorded, so that the planner ends its mission and the command keeps what it made.
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator, Sequence
from typing import Any


class Interruption(BaseException):
    """SIGINT or SIGTERM that ends a command at once (a BaseException, like KeyboardInterrupt,
    so that no ``except Exception`` swallows it)."""

    def __init__(self, signal_number: int, kept: Sequence[str]) -> None:
        super().__init__(signal.Signals(signal_number).name)
        self.signal_number = signal_number
        self.kept = list(kept)


class SignalStop:
    """SIGINT and SIGTERM while a command runs: a request to stop planning, or an interruption.

    Within :meth:`deferred` (planning, then saving and printing what it made), from the first
    time the work asks ``stop()`` on, the first signal is only recorded; the planner asks at
    every RRT* iteration and ends its mission, and the command then keeps what it can and
    reports it. Before that first poll (the world, the missions and the tree are still being
    made, and none of that code asks), elsewhere, or for a second signal, the signal raises
    :class:`Interruption` at once. ``kept`` lists, for the report, what the
    command has kept so far. Used as a context manager, which installs the handlers (in the
    main thread only; elsewhere signals keep their handlers and ``stop()`` stays False).
    """

    def __init__(self) -> None:
        self.signal_number: int | None = None
        self.kept: list[str] = []
        self._deferring = False
        self._polled = False
        self._previous: dict[int, Any] = {}

    def __call__(self) -> bool:
        """Whether a signal asked to stop; asked inside :meth:`deferred`, it also starts deferring."""
        self._polled = self._deferring
        return self.signal_number is not None

    def expect_poll(self) -> None:
        """Raise signals at once again until the next ``stop()`` (the next run's set-up begins)."""
        self._polled = False

    @property
    def exit_code(self) -> int:
        """128 + the signal's number, as shells report a process a signal ended."""
        return 128 + (self.signal_number or 0)

    @property
    def signal_name(self) -> str:
        return signal.Signals(self.signal_number).name if self.signal_number else ""

    def _on_signal(self, signal_number: int, _frame: Any) -> None:
        first = self.signal_number is None
        if first:
            self.signal_number = signal_number
        if not (first and self._deferring and self._polled):
            raise Interruption(signal_number, self.kept)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """A block in which, once ``stop()`` has been asked, the first signal is recorded, not raised."""
        self._deferring, self._polled = True, False
        try:
            yield
        finally:
            self._deferring = self._polled = False

    def __enter__(self) -> SignalStop:
        try:
            for number in (signal.SIGINT, signal.SIGTERM):
                self._previous[number] = signal.signal(number, self._on_signal)
        except ValueError:  # not the main thread: signals cannot be caught here
            pass
        return self

    def __exit__(self, *exc: Any) -> None:
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        self._previous.clear()


def interrupted_line(command: str, signal_name: str, where: str, kept: Sequence[str]) -> str:
    kept_text = ", ".join(kept) if kept else "nothing"
    return f"shrink-sampler {command}: interrupted by {signal_name}{where}; kept: {kept_text}"
