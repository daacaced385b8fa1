"""One free sample at a time, handed out from pre-sampled batches of a tree."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the tree module imports this one
    from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["BufferedSampler"]


class BufferedSampler:
    """One uniform free sample at a time, drawn from pre-sampled batches.

    A sample handed out never lies in a voxel carved before it was handed out.  After a
    carve, samples are re-checked with :meth:`SampleSpaceTree.is_free` before they are handed
    out, in chunks of ``check_size`` (rejecting the now-removed ones keeps the others uniform
    over the smaller free set; checking lazily keeps a carve between draws cheap).  After a
    restore (the free set grew) the batch is discarded and redrawn.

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
        if int(batch_size) < 1 or int(check_size) < 1:
            raise ValueError(f"batch_size and check_size must be >= 1, got {batch_size}, {check_size}")
        self.tree = tree
        self.rng = rng
        self.batch_size = int(batch_size)
        self.check_size = int(check_size)
        self._rows: list[np.ndarray] = []  # remaining samples, next one last
        self._fresh = 0  # how many rows at the end of _rows are valid for the current tree
        self._mutations = tree.mutation_count
        self._grows = tree.grow_count

    def draw(self) -> np.ndarray:
        """One sample, shape (d,), a fresh array.  Raises NoFreeSpaceError when nothing is free."""
        tree = self.tree
        if self._mutations != tree.mutation_count:
            if self._grows != tree.grow_count:
                self._rows = []  # restored space must become reachable: start afresh
            self._fresh = 0
            self._mutations = tree.mutation_count
            self._grows = tree.grow_count
        rows = self._rows
        while self._fresh == 0:
            if not rows:
                # Rows of a fresh batch are disjoint views, so handing them out is like a copy.
                rows = self._rows = list(tree.sample(self.batch_size, self.rng)[::-1])
                self._fresh = len(rows)
                break
            chunk = np.array(rows[-self.check_size :])
            del rows[-self.check_size :]
            keep = chunk[tree.is_free(chunk)]
            rows.extend(keep)
            self._fresh = len(keep)
        self._fresh -= 1
        return rows.pop()

    __call__ = draw
