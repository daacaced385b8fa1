"""The drop-in sampler's first carves, kept as a short list of voxel boxes before the tree takes them.

A planner that finds its path in a few milliseconds (OMPL's 2-D demos) would spend most of
them carving its first obstacle into the tree (a region descent, about a millisecond) and
drawing the tree's first batch (a descent per batch, a few hundred microseconds).
:class:`ListedCarves` keeps the first few boxes instead, as the integer voxel ranges
``SampleSpaceTree.contained_keys`` gives (exactly the voxels the tree's ``carve_box`` removes),
and draws by rejection: uniform over the tracked box, rows whose voxel lies in a listed range
dropped (when drawn, and the rows left when a box is listed). That is uniform over the same
free voxels the tree would hold, and no row lies in a voxel carved before it is handed out.
The owner hands the boxes to the tree (``ShrinkingSampler.tree``) once there would be more
than :data:`LISTED_BOXES`, they would cover more than :data:`LISTED_SHARE` of the voxels, or
anything else reads the tree (near and Gaussian draws, saving, regions).
"""

from __future__ import annotations

import numpy as np

from shrink_sampler.tree import SampleSpaceTree

__all__ = ["ListedCarves", "LISTED_BOXES", "LISTED_SHARE", "FIRST_ROWS"]

#: Voxel boxes kept in the list at most (each row drawn is tested against every one).
LISTED_BOXES = 8
#: Share of the voxels the listed boxes may cover together (bounds the rejected rows).
LISTED_SHARE = 0.5
#: Rows of the first batch of uniform proposals (batches double up to the owner's batch size).
FIRST_ROWS = 16

KeyBox = tuple[tuple[int, ...], tuple[int, ...]]


class ListedCarves:
    """Carved voxel boxes of a tree with no carve of its own yet, and uniform draws around them.

    Parameters
    ----------
    tree : SampleSpaceTree
        With no periodic axis and nothing removed.
    rng : numpy.random.Generator
    batch_size : int
        The largest proposal batch.
    """

    def __init__(self, tree: SampleSpaceTree, rng: np.random.Generator, batch_size: int) -> None:
        self.tree = tree
        self.rng = rng
        self.batch_size = int(batch_size)
        self.boxes: list[KeyBox] = []
        #: The boxes as carve_box was given them (checked lists of floats), for the tree.
        self.given: list[tuple[list[float], list[float]]] = []
        self._origin, self._span, self._voxel = tree.low, tree.high - tree.low, tree.voxel_size
        self._top = 2**tree.depth - 1
        self._total = float(2**tree.depth) ** tree.d
        self._covered = 0  # sum of the listed boxes' voxels (an upper bound on their union)
        # Rows not handed out yet (from _next on), free of every listed box, and their voxel keys.
        self._rows: list[list[float]] = []
        self._keys = np.empty((0, tree.d), dtype=np.int64)
        self._next = 0
        self._rows_size = min(FIRST_ROWS, self.batch_size)

    def full_after(self, keys: KeyBox) -> bool:
        """Whether listing ``keys`` too would pass :data:`LISTED_BOXES` or :data:`LISTED_SHARE`."""
        return len(self.boxes) >= LISTED_BOXES or self._covered + _volume(keys) > LISTED_SHARE * self._total

    def add(self, keys: KeyBox, low: list[float], high: list[float]) -> int:
        """List a carve's voxel box; returns its voxels not listed before (what the tree would answer).

        The rows left that lie in it are dropped: what stays is i.i.d. uniform over what is free now.
        """
        new = _volume(keys) - _covered(keys, self.boxes)
        self.boxes.append(keys)
        self.given.append((low, high))
        self._covered += _volume(keys)
        rest = self._keys[self._next:]
        if rest.shape[0]:
            inside = ((rest >= keys[0]) & (rest <= keys[1])).all(axis=1)
            if inside.any():
                kept = np.flatnonzero(~inside) + self._next
                self._rows = [self._rows[i] for i in kept.tolist()]
                self._keys = self._keys[kept]
                self._next = 0
        return new

    def row(self) -> list[float]:
        """One row (k,) of plain floats, uniform over the voxels no listed box holds."""
        while self._next >= len(self._rows):
            self._fill()
        i = self._next
        self._next = i + 1
        return self._rows[i]

    def _fill(self) -> None:
        n = self._rows_size
        self._rows_size = min(2 * n, self.batch_size)
        # low + span * U[0, 1), as Generator.uniform draws (which is slow with array bounds).
        q = self._origin + self._span * self.rng.random((n, self._origin.size))
        # The tree's keys of points (VoxelGrid.keys_unchecked), in the same float operations.
        keys = np.floor((q - self._origin) / self._voxel).astype(np.int64)
        np.clip(keys, 0, self._top, out=keys)
        free = np.ones(n, dtype=bool)
        for k_lo, k_hi in self.boxes:
            free &= ~((keys >= k_lo) & (keys <= k_hi)).all(axis=1)
        self._rows, self._keys, self._next = q[free].tolist(), keys[free], 0


def _volume(keys: KeyBox) -> int:
    count = 1
    for a, b in zip(*keys):
        count *= b - a + 1
    return count


def _intersection(one: KeyBox, other: KeyBox) -> KeyBox | None:
    lo = tuple(max(a, b) for a, b in zip(one[0], other[0]))
    hi = tuple(min(a, b) for a, b in zip(one[1], other[1]))
    return None if any(a > b for a, b in zip(lo, hi)) else (lo, hi)


def _covered(keys: KeyBox, others: list[KeyBox]) -> int:
    """Voxels of ``keys`` inside the union of ``others`` (inclusion-exclusion, pruned on empty parts)."""
    if not others:
        return 0
    first, rest = others[0], others[1:]
    count = _covered(keys, rest)
    inside = _intersection(keys, first)
    if inside is not None:
        count += _volume(inside) - _covered(inside, rest)
    return count
