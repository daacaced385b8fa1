"""One free sample at a time, handed out from pre-drawn batches and checked against what changed.

:class:`BufferedDraws` is the package's one buffered-draw component: the sampler core's draws
(the base tree alone, or the base tree's proposals rejected by further regions) and the
drop-in sampler's tracked draws all go through it. :class:`BufferedSampler` is its face for a
single tree.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the tree module imports this one
    from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["BufferedDraws", "BufferedSampler", "ChangeLog", "EMPTY_BATCHES"]

#: Proposal batches in a row without one free row before a draw gives up.
EMPTY_BATCHES = 64


class ChangeLog:
    """The bounding boxes of a tree's last carves, so that buffered draws re-check only inside them.

    ``serial`` counts the carves recorded; :meth:`since` answers the boxes after a serial, or
    None when one of them is unknown or forgotten (then everything must be re-checked).
    """

    #: Carves remembered.
    LENGTH = 64

    def __init__(self) -> None:
        self.serial = 0
        self._entries: list[tuple[int, tuple[np.ndarray, np.ndarray] | None]] = []

    def record(self, box: tuple[np.ndarray, np.ndarray] | None) -> None:
        """Note one carve whose removed voxels all lie in ``box`` (lo, hi), or anywhere (None)."""
        self.serial += 1
        self._entries.append((self.serial, box))
        if len(self._entries) > 2 * self.LENGTH:
            del self._entries[:-self.LENGTH]

    def since(self, serial: int) -> list[tuple[np.ndarray, np.ndarray]] | None:
        """The boxes of the carves after ``serial``; None when one is unknown or forgotten."""
        if serial == self.serial:
            return []
        if serial > self.serial:
            return None  # another log's serial
        wanted = self.serial - serial
        if wanted > len(self._entries):
            return None  # forgotten
        newer = [box for _, box in self._entries[-wanted:]]
        return None if any(box is None for box in newer) else newer


class BufferedDraws:
    """Rows free in every region, handed out one at a time from proposal batches.

    ``propose(n)`` gives n rows (n, D), i.i.d. uniform over the free part of the first
    ``proposed_free`` regions times a box; rows another region holds are dropped, which leaves
    the rest uniform over what every region leaves. A region is any object with a vectorised
    ``is_free(points)`` over its ``columns`` of a row, and ``mutation_count`` / ``grow_count``
    counters (:class:`SampleSpaceTree` is one); a region's ``change_log`` (:class:`ChangeLog`)
    tells which boxes a change touched, over all its columns or the leading ones.

    Soundness: no row is handed out from space carved before it is handed out. After a carve
    the remaining rows that lie inside the carve's bounding box are marked suspect (one
    vectorised box test; every voxel a carve removes lies inside its region's bounds, so the
    others cannot have been carved; after a change without bounds every row is suspect).
    Suspect rows are re-checked with ``is_free`` lazily, in chunks of ``check_size``, just
    before they are handed out. Rows dropped are exactly those a full re-check would drop, so
    the handed-out sequence does not depend on the chunking, and dropping carved rows of a
    uniform batch leaves it uniform over the new free set. After a restore (the free set grew)
    the batch is discarded and redrawn.

    Parameters
    ----------
    propose : callable
        ``propose(n) -> (n, D)`` array of fresh rows.
    regions : sequence of (region, columns)
        ``columns`` index a row's coordinates for that region (None: all of them).
    batch_size, check_size : int >= 1
    proposed_free : int
        How many leading regions the proposals are free in by construction (not checked on a
        fresh batch).
    """

    def __init__(self, propose: Callable[[int], np.ndarray], regions: Sequence[tuple[Any, np.ndarray | None]],
                 batch_size: int = 1024, check_size: int = 128, proposed_free: int = 1) -> None:
        if int(batch_size) < 1 or int(check_size) < 1:
            raise ValueError(f"batch_size and check_size must be >= 1, got {batch_size}, {check_size}")
        self._propose = propose
        self._regions = list(regions)
        self._proposed_free = int(proposed_free)
        self.batch_size = int(batch_size)
        self.check_size = int(check_size)
        self._batch = np.empty((0, 0))
        self._next = 0  # next row to hand out
        # Per region, which rows of the batch may have been carved since they were checked.
        self._suspect = [np.zeros(0, dtype=bool) for _ in self._regions]
        self._any = np.zeros(0, dtype=bool)  # suspect in some region
        self._suspects = False  # whether any row is suspect (the fast path per draw)
        self._clear_until = 0  # rows [_next, _clear_until) are not suspect
        self._seen = [self._counters(region) for region, _ in self._regions]
        self._mutations = self._mutation_total()

    @staticmethod
    def _counters(region) -> tuple[int, int, int]:
        log = getattr(region, "change_log", None)
        return (region.mutation_count, getattr(region, "grow_count", 0), log.serial if log is not None else -1)

    def _mutation_total(self) -> int:
        # Counts only grow, so their sum changes exactly when one does: the cheap test per draw.
        total = 0
        for region, _ in self._regions:
            total += region.mutation_count
        return total

    def _note_changes(self) -> None:
        """Mark the remaining rows the regions' changes since the last look may have carved."""
        for k, (region, columns) in enumerate(self._regions):
            now, then = self._counters(region), self._seen[k]
            if now == then:
                continue
            self._seen[k] = now
            if now[1] != then[1]:
                self._set_batch(self._batch[:0])  # restored space must become reachable: start afresh
                continue
            rest = self._batch[self._next:]
            if not rest.shape[0]:
                continue
            # A change the log did not record (its serial stood still) is unknown: all suspect.
            logged = now[2] >= 0 and now[2] != then[2]
            boxes = region.change_log.since(then[2]) if logged else None
            suspect = self._suspect[k][self._next:]
            if boxes is None:
                suspect[:] = True
            else:
                points = rest if columns is None else rest[:, columns]
                for lo, hi in boxes:  # a box may bound only the leading columns
                    lead = points[:, :lo.size]
                    suspect |= ((lead >= lo) & (lead <= hi)).all(axis=1)
            self._any[self._next:] |= suspect
            self._suspects = self._suspects or bool(suspect.any())
        self._clear_until = self._next

    def _set_batch(self, batch: np.ndarray) -> None:
        self._batch, self._next = batch, 0
        self._suspect = [np.zeros(batch.shape[0], dtype=bool) for _ in self._regions]
        self._any = np.zeros(batch.shape[0], dtype=bool)
        self._suspects = False
        self._clear_until = batch.shape[0]

    def _recheck(self) -> None:
        """Re-check the suspect rows of the next chunk, dropping the carved ones (order kept)."""
        start, stop = self._next, min(self._next + self.check_size, self._batch.shape[0])
        chunk = self._batch[start:stop]
        free = np.ones(stop - start, dtype=bool)
        for k, (region, columns) in enumerate(self._regions):
            suspect = self._suspect[k][start:stop] & free
            if suspect.any():
                points = chunk[suspect] if columns is None else chunk[suspect][:, columns]
                free[suspect] = region.is_free(points)
        # Every row kept is checked now: no flag of the chunk holds any more.
        for suspect in self._suspect:
            suspect[start:stop] = False
        self._any[start:stop] = False
        if not free.all():
            kept = chunk[free]
            # Kept rows move to the end of the chunk, in order; the rows before stay unused.
            begin = stop - kept.shape[0]
            self._batch[begin:stop] = kept
            self._next = begin
        self._clear_until = stop

    def draw(self) -> np.ndarray:
        """One row (D,). Raises NoFreeSpaceError when nothing is free."""
        if self._mutation_total() != self._mutations:
            self._mutations = self._mutation_total()
            self._note_changes()
        empty = 0
        while True:
            if self._next >= self._batch.shape[0]:
                batch = self._propose(self.batch_size)
                if len(self._regions) > self._proposed_free:
                    free = np.ones(batch.shape[0], dtype=bool)
                    for region, columns in self._regions[self._proposed_free:]:
                        free &= region.is_free(batch if columns is None else batch[:, columns])
                    batch = batch[free]
                self._set_batch(batch)
                empty = empty + 1 if not batch.shape[0] else 0
                if empty >= EMPTY_BATCHES:
                    from shrink_sampler.tree.sample_space_tree import NoFreeSpaceError

                    raise NoFreeSpaceError(f"{EMPTY_BATCHES} batches of {self.batch_size} proposals held no "
                                           "row free in every region")
                continue
            if self._suspects and self._next >= self._clear_until:
                # Hand out the rows up to the next suspect one unchecked; re-check from it.
                window = self._any[self._next:self._next + self.check_size]
                hits = np.flatnonzero(window)
                if hits.size and hits[0] == 0:
                    self._recheck()
                    continue
                self._clear_until = self._next + (int(hits[0]) if hits.size else window.size)
            break
        row = self._batch[self._next]
        self._next += 1
        return row

    __call__ = draw

    def peek(self, n: int) -> np.ndarray:
        """Copies of the next n rows of the batch, not yet re-checked (for tests and diagnostics)."""
        return self._batch[self._next:self._next + int(n)].copy()


class BufferedSampler(BufferedDraws):
    """One uniform free sample of a tree at a time, drawn from pre-sampled batches.

    A sample handed out never lies in a voxel carved before it was handed out (see
    :class:`BufferedDraws`). Each sample is a row of a batch no one else holds.

    Parameters
    ----------
    tree : SampleSpaceTree
    rng : numpy.random.Generator
    batch_size : int >= 1
        Samples drawn per refill.
    check_size : int >= 1
        Samples re-checked at a time after a carve.
    """

    def __init__(self, tree: SampleSpaceTree, rng: np.random.Generator, batch_size: int = 1024,
                 check_size: int = 128) -> None:
        self.tree = tree
        self.rng = rng
        super().__init__(lambda n: tree.sample(n, rng), [(tree, None)], batch_size, check_size, proposed_free=1)
