"""Regions that can be carved out of (or restored into) a :class:`SampleSpaceTree`.

A region is a :class:`Region`: an object with two vectorised box tests, in tree coordinates,
and three optional members that let the tree skip work.

``contains(lo, hi) -> (n,) bool`` (required)
    The closed box ``[lo[i], hi[i]]`` lies entirely inside the region.  It must never be
    True wrongly: the sampler deletes such boxes for good, so a wrong True would hide free
    space from the planner.  It may be False wrongly (that only costs a finer split).
``intersects(lo, hi) -> (n,) bool`` (required)
    Conservative: may be True wrongly, never False for a box whose interior meets the region
    (a box that merely touches the region with its boundary may answer False: it cannot hold
    a voxel lying inside the region).  The tree only splits boxes for which this is True, so
    a wrong False would leave contained voxels uncarved, while a wrong True only costs time.
``axes`` (optional; default None, all axes)
    The axes the answers depend on.  Boxes that differ only on other axes get the same
    answers, so the tree evaluates each distinct projection once.
``bounds() -> (lo, hi) | None`` (optional; default None, unknown)
    The region's bounding box over ``axes`` (in that order); the tree then starts its
    descent at the deepest node that holds the whole box.  Ignored when ``axes`` is None.
``classify(lo, hi) -> (n,) int8`` (optional; default from ``contains`` and ``intersects``)
    0 = disjoint, 1 = ``intersects`` but not ``contains``, 2 = ``contains``, computed in one
    pass.  The tree asks only this.

A class that inherits from :class:`Region` gets the defaults of the optional members; one
that does not must provide all five (the protocol is structural, as for any
``typing.Protocol``).

``lo`` and ``hi`` have shape ``(n, d)``.  The tree itself knows only :class:`BoxRegion`; the
planar regions the base carver uses (:mod:`shrink_sampler.carving.base_regions`) and any
user's regions implement the same protocol.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["BoxRegion", "Region", "checked_answer"]

class Region(Protocol):
    """A carvable region: ``contains`` and ``intersects``, and the optional members' defaults.

    See the module documentation for what each member must answer.
    """

    @abstractmethod
    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(n,) bool: box ``i`` lies entirely inside the region (never wrongly True)."""

    @abstractmethod
    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """(n,) bool: box ``i`` may share volume with the region (never wrongly False)."""

    @property
    def axes(self) -> tuple[int, ...] | None:
        """The axes the answers depend on; None: all of them."""
        return None

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Bounding box over ``axes``, (lo, hi); None: unknown."""
        return None

    def classify(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """0: box disjoint from the region, 1: may touch it, 2: entirely inside; (n,) int8.

        This default asks ``contains`` and ``intersects``.  For single voxels, which cannot
        be split, only the 0 / 2 distinction matters.
        """
        n = lo.shape[0]
        inside = checked_answer(self.contains(lo, hi), n, "contains")
        status = inside.view(np.int8) * np.int8(2)
        status += checked_answer(self.intersects(lo, hi), n, "intersects") & ~inside
        return status


def checked_answer(answer: np.ndarray, n: int, what: str, dtype: type = np.bool_) -> np.ndarray:
    """A region test's answer, verified to be an (n,) array of ``dtype``.

    Raises
    ------
    ValueError
        Naming the test (``what``) and what it returned instead.
    """
    answer = np.asarray(answer)
    if answer.shape != (n,) or answer.dtype != dtype:
        raise ValueError(
            f"region.{what} must return a ({n},) {np.dtype(dtype)} array, got {answer.dtype} {answer.shape}"
        )
    return answer


@dataclass(frozen=True)
class BoxRegion(Region):
    """Axis-aligned closed box ``[lo, hi]`` in all d axes (infinite bounds allowed).

    Wrapping on periodic axes is not handled here; :meth:`SampleSpaceTree.carve_box`
    splits a wrapping box into non-wrapping ones.

    Parameters
    ----------
    lo, hi : (d,) array of float
    """

    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        lo = np.asarray(self.lo, dtype=float).reshape(-1)
        hi = np.asarray(self.hi, dtype=float).reshape(-1)
        if lo.shape != hi.shape:
            raise ValueError(f"lo {lo.shape} and hi {hi.shape} must have the same shape")
        if np.isnan(lo).any() or np.isnan(hi).any():
            raise ValueError("box bounds must not be NaN")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @property
    def axes(self) -> tuple[int, ...]:
        """Axes on which the box is bounded; on the others it is the whole line."""
        bounded = np.isfinite(self.lo) | np.isfinite(self.hi)
        return tuple(int(a) for a in np.nonzero(bounded)[0])

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The box itself over ``axes``."""
        axes = list(self.axes)
        return self.lo[axes], self.hi[axes]

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        if lo.shape[1] != self.lo.size:
            raise ValueError(f"BoxRegion has {self.lo.size} axes, boxes have {lo.shape[1]}")
        out = np.ones(lo.shape[0], dtype=bool)
        for a in self.axes:  # column by column: reductions along a short axis are slow
            out &= lo[:, a] >= self.lo[a]
            out &= hi[:, a] <= self.hi[a]
        return out

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        if lo.shape[1] != self.lo.size:
            raise ValueError(f"BoxRegion has {self.lo.size} axes, boxes have {lo.shape[1]}")
        out = np.ones(lo.shape[0], dtype=bool)
        # Strict: a box that only touches a face shares no volume, so it cannot hold a voxel
        # inside the region, and splitting it would cost a walk along the whole face.
        for a in self.axes:
            out &= lo[:, a] < self.hi[a]
            out &= hi[:, a] > self.lo[a]
        return out
