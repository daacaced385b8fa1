"""A shrinking sample space for any OMPL state space: the drop-in sampler allocator.

    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=8, rng=np.random.default_rng(0))
    space.setStateSamplerAllocator(sampler.allocator())
    sampler.carve_box(low, high)   # in tracked coordinates: every state inside certainly collides

The caller's validity checker decides what certainly collides and carves it; the sampler
removes every voxel of a :class:`SampleSpaceTree` over the *tracked* reals that lies entirely
inside, and the samplers OMPL allocates draw from what remains.

Tracked reals are positions in the ``space.copyToReals`` list (see
:mod:`shrink_sampler.ompl_adapter.real_layout`): RealVector coordinates (SE(2) and SE(3)
positions included) and SO(2) angles, which wrap in the tree. Every other real is drawn by the
space's own default sampler, so any OMPL space works:

``sampleUniform``
    The default sampler fills the state, then the tracked reals are overwritten by a sample
    of the tree: uniform over (free tracked space) x (the rest), as the default sampler is
    uniform over (all tracked space) x (the rest).
``sampleUniformNear(state, near, distance)``
    The default sampler draws near ``near``; the tracked reals are redrawn uniformly from the
    free part of the box ``near +- distance * s`` (``s``: the share OMPL's compound sampler
    gives that subspace, see :attr:`RealCoordinate.near_scale`), which is where the default
    sampler draws them. When that box holds no free volume the default draw is kept: it lies
    within the distance, as the contract says, and the validity checker rejects it.
``sampleGaussian(state, mean, stdDev)``
    The default sampler's draw is kept when its tracked reals are free; otherwise they are
    redrawn as ``mean + N(0, (stdDev * s)^2)`` (wrapped on angles, clipped to the bounds like
    OMPL's ``enforceBounds``) up to ``GAUSSIAN_TRIES`` times, then the default draw is kept.
    The result is the default Gaussian conditioned on free tracked space whenever that
    succeeds.

While nothing is carved, all three hand out the default sampler's draw unchanged (same law).
The tracked reals are written back with ``copyToReals`` / ``copyFromReals``, except in a
``RealVectorStateSpace``, whose coordinates are written in place (``state[i] = value``); when
every real of such a space is tracked, ``sampleUniform`` after a carve does not call the
default sampler at all (the tree draw replaces all of it). Where a validity check costs a
microsecond (OMPL's 2-D demos) these crossings are most of what the sampler costs a planner.
"""

from __future__ import annotations

import math
import os
import warnings
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from shrink_sampler.carving.penetration_certificate import boxes_within_bounds
from shrink_sampler.carving.sampler_core import GAUSSIAN_TRIES, SamplerCore
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.ompl_adapter.bindings import ob, require_sampler_allocator
from shrink_sampler.ompl_adapter.listed_carves import ListedCarves
from shrink_sampler.ompl_adapter.real_layout import RealCoordinate, real_layout
from shrink_sampler.ompl_adapter.sampler_check import INSTEAD, SamplerCheck, SamplerNotUsedWarning, check_planner
from shrink_sampler.ompl_adapter.state_sampler import ShrinkingStateSampler
from shrink_sampler.ompl_adapter.tracked_boxes import projected_box, refuse_box, too_small_message
from shrink_sampler.ompl_adapter.tracked_real_draws import TrackedRealDraws
from shrink_sampler.tree import SampleSpaceTree
from shrink_sampler.tree.voxel_blocks import VoxelBlock, voxel_aligned_box
from shrink_sampler.tree.voxel_grid import flat_floats

#: The box helpers for carving certified boxes (``docs/usage.md``) are public here too:
#: ``boxes_within_bounds`` (a box's part inside the bounds, wrapped on angles, as boxes) and
#: ``voxel_aligned_box`` (a box as a ``VoxelBlock`` of whole grid cells, for ``carve_region``).
__all__ = ["ShrinkingSampler", "ShrinkingSamplerOptions", "TrackedRealDraws", "CarveTooSmallWarning", "GAUSSIAN_TRIES",
           "boxes_within_bounds", "voxel_aligned_box", "VoxelBlock"]

#: Carves reported while OMPL has never allocated a sampler before :class:`SamplerNotUsedWarning`
#: is given: a planner that uses the sampler allocates it before its first collision check of
#: a sample, while carving a few known obstacles before planning must not warn.
WARN_AFTER_CARVES = 50

#: Carves kept waiting at most while no OMPL sampler is allocated (beyond, they are applied).
MAX_DEFERRED = 100_000

#: Boxes :meth:`ShrinkingSampler.carve_box` answers without checking them again (carved before,
#: or holding no whole cell), as given; the oldest are forgotten beyond this.
KNOWN_BOXES = 4096
_CARVED, _SMALL = "carved", "small"

#: Separates the caller's signature from the tracked indices in a saved tree's signature.
_TRACKED_TAG = "|tracked="


class CarveTooSmallWarning(UserWarning):
    """A carved box held no whole cell of the tree, so it removed nothing (given once per sampler)."""


@dataclass(frozen=True)
class ShrinkingSamplerOptions:
    """Options of :class:`ShrinkingSampler` (checked here; the space-dependent checks are there).

    Attributes
    ----------
    tracked : tuple of int
        Positions in the space's ``copyToReals`` list drawn from the tree; distinct, at least
        one (the tree bounds how many: 6, and ``len(tracked) * depth <= 62``).
    depth : int
        2**depth voxels per tracked axis.
    batch_size : int
        Tree samples drawn at once (numpy is fast per batch, slow per call).
    """

    tracked: tuple[int, ...] = (0, 1)
    depth: int = 8
    batch_size: int = 1024

    def __post_init__(self) -> None:
        tracked = tuple(self.tracked)
        if not tracked:
            raise ConfigurationError("tracked must name at least one real")
        for index in tracked:
            if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
                raise ConfigurationError(f"tracked indices must be integers (positions in copyToReals), got {index!r}")
        tracked = tuple(int(i) for i in tracked)
        if len(set(tracked)) != len(tracked):
            raise ConfigurationError(f"tracked indices repeat: {list(tracked)}")
        object.__setattr__(self, "tracked", tracked)
        if isinstance(self.depth, bool) or not isinstance(self.depth, (int, np.integer)) or self.depth < 1:
            raise ConfigurationError(f"depth must be a positive integer, got {self.depth!r}")
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, (int, np.integer)) \
                or self.batch_size < 1:
            raise ConfigurationError(f"batch_size must be a positive integer, got {self.batch_size!r}")


class ShrinkingSampler:
    """Certainly-colliding parts of a space's tracked reals, and the OMPL sampler allocator using them.

    Parameters
    ----------
    space : ob.StateSpace
        Any OMPL state space, set up (``space.setup()``), whose tracked reals are bounded.
    tracked : sequence of int
        Positions in ``space.copyToReals`` order that the tree tracks (RealVector or SO(2)
        reals only).
    depth : int
        2**depth voxels per tracked axis.
    rng : numpy.random.Generator
        The only source of randomness of the tree draws (untracked reals come from OMPL's own
        RNG through the default sampler).
    batch_size : int

    Attributes
    ----------
    space, options
    rng : numpy.random.Generator
        Read-only: the stream given at construction (the draws hold it).
    coordinates : tuple of RealCoordinate
        The tracked reals, in ``tracked`` order (the tree's axes).
    core : SamplerCore
        The tree and the draws (:mod:`shrink_sampler.carving.sampler_core`); its tree holds
        the listed carves only once :attr:`tree` was read.
    tree : SampleSpaceTree
        Replaced by :meth:`load` and :meth:`reset`; never hold on to it across those.
    samplers_allocated, samples_drawn, carves : int
        Counted since the sampler was made (:meth:`reset` keeps them).

    Raises
    ------
    ValueError
        Naming the tracked index and the subspace when an index is outside the layout, a
        quaternion real or another untrackable real, or unbounded.
    """

    def __init__(self, space: ob.StateSpace, tracked: Sequence[int] = (0, 1), depth: int = 8, *,
                 rng: np.random.Generator, batch_size: int = 1024) -> None:
        if not isinstance(rng, np.random.Generator):
            raise ConfigurationError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.options = ShrinkingSamplerOptions(tuple(tracked), depth, batch_size)
        self.space = space
        self._rng = rng
        layout = real_layout(space)
        self._layout = layout
        self.coordinates = tuple(_trackable(layout, index, space.getName()) for index in self.options.tracked)
        self.low = np.array([c.low for c in self.coordinates])
        self.high = np.array([c.high for c in self.coordinates])
        self.periodic = np.array([c.periodic for c in self.coordinates])
        # Per tracked axis, the factor OMPL's default sampler applies to near distances and
        # Gaussian deviations; inf where it draws that subspace uniformly instead (zero share).
        scale = np.array([c.near_scale for c in self.coordinates])
        self._near_scale = np.where(scale > 0, scale, np.inf)
        # Per axis as plain floats (carve_box's checks run on every hit of a validity checker).
        self._axes = [(lo, hi, (hi - lo) / 2**depth, bool(p))
                      for lo, hi, p in zip(self.low.tolist(), self.high.tolist(), self.periodic.tolist())]
        try:
            self._reset_tree()
        except ValueError as error:  # the tree's own limits on dimensions and depth
            raise ConfigurationError(f"tracked reals {list(self.tracked)} at depth {depth}: {error}") from None
        self.samplers_allocated = 0
        self.samples_drawn = 0
        self.carves = 0
        self._at_previous_check = (0, 0)
        self._warned_unused = False
        self.small_boxes = 0  # carve_box calls whose box held no whole cell (see CarveTooSmallWarning)
        self._warned_small = False
        # Every sampler handed to OMPL (and the allocator) is referenced here as well, so none
        # is freed while OMPL may still call it, whatever order C++ and Python tear down in.
        self._samplers: list[ShrinkingStateSampler] = []
        self._allocator: ob.StateSamplerAllocator | None = None

    @property
    def tracked(self) -> tuple[int, ...]:
        return self.options.tracked

    @property
    def rng(self) -> np.random.Generator:
        """The generator of every tree draw (read-only: the draws hold it from the start)."""
        return self._rng

    @property
    def tree(self) -> SampleSpaceTree:
        """The tree, with every listed and deferred carve applied (see :meth:`carve_box`)."""
        if self._listed is not None:
            self._end_listing()
        if self._deferred:
            self._apply_deferred()
        return self.core.tree

    def _end_listing(self) -> None:
        # The tree takes the listed boxes, and every carve from now on: whoever reads the tree
        # may change it, and the list's draws hold only for a tree with no carve of its own.
        listed, self._listed = self._listed, None
        for low, high in listed.given:
            self.core.tree.carve_box(low, high)

    def _nothing_carved(self) -> bool:
        listed = self._listed
        if listed is not None:
            return not listed.boxes
        return not self.core.tree.removed_voxels

    def _deferring(self) -> bool:
        # Past the carves after which an unused sampler is warned about, no OMPL sampler will
        # read the tree soon: carves wait until one is allocated or the tree is read.
        return not self.samplers_allocated and self.carves > WARN_AFTER_CARVES

    def _apply_deferred(self) -> None:
        if self._listed is not None:
            self._end_listing()
        deferred, self._deferred = self._deferred, []
        tree = self.core.tree
        for kind, *what in deferred:
            if kind == "box":
                tree.carve_box(*what)
            else:
                tree.carve_region(*what)

    # -- the OMPL side -------------------------------------------------------------------------

    def allocator(self) -> ob.StateSamplerAllocator:
        """The allocator to pass to ``space.setStateSamplerAllocator`` (the same object every call).

        Raises
        ------
        RuntimeError
            When the installed OMPL cannot plug a Python sampler into a space (not the
            pinned 1.7.0 wheel; the message says what works).
        """
        require_sampler_allocator()
        if self._allocator is None:
            self._allocator = ob.StateSamplerAllocator(self._allocate)
        return self._allocator

    def _allocate(self, space: ob.StateSpace) -> ShrinkingStateSampler:
        if space.getName() != self.space.getName():
            raise ConfigurationError(
                f"this ShrinkingSampler was made for state space {self.space.getName()!r}, but OMPL "
                f"asked its allocator for a sampler of {space.getName()!r}; make one ShrinkingSampler "
                f"per space")
        if self._deferred:
            self._apply_deferred()
        # The default sampler (inside the bridge) first: each OMPL sampler seeds its RNG from
        # OMPL's seed sequence when made, so the default one takes the seed OMPL's own sampler
        # would have taken, and while nothing is carved the draws are those of uniform sampling.
        sampler = ShrinkingStateSampler(space, TrackedRealDraws(space, self))
        self._samplers.append(sampler)
        self.samplers_allocated += 1
        return sampler

    def check(self, planner: ob.Planner) -> SamplerCheck:
        """After a solve: did ``planner`` use this sampler since the previous check, and if not, why?

        Allocation happens inside ``solve``, so ask after it. Counts are those since the
        previous call (or since the sampler was made).
        """
        allocated_before, drawn_before = self._at_previous_check
        self._at_previous_check = (self.samplers_allocated, self.samples_drawn)
        return check_planner(planner, self.space.getName(), self.samplers_allocated - allocated_before,
                             self.samples_drawn - drawn_before)

    # -- carving -------------------------------------------------------------------------------

    def carve_box(self, low: np.ndarray | list[float], high: np.ndarray | list[float]) -> int:
        """Remove the closed box ``[low, high]`` of tracked coordinates: every state inside collides.

        Only voxels lying entirely inside are removed (partly covered ones stay free). A box
        reaching past the bounds is clipped (an obstacle may cross the border); one lying
        entirely outside them is refused, as it is almost surely in other coordinates. On
        periodic (SO(2)) axes ``low > high`` wraps through +-pi; infinite bounds mean the whole
        axis. A box over *every* real of the layout (e.g. a certificate's box over all joints) is
        projected onto the tracked reals when it spans each untracked real's whole range, and
        refused, naming the slice, when it does not. A box holding no whole cell removes nothing:
        it is counted in ``small_boxes`` and warned about once (:class:`CarveTooSmallWarning`,
        with the cell size and the depth that would resolve it).

        While OMPL has allocated no sampler and more than ``WARN_AFTER_CARVES`` carves came
        (a planner that draws its samples elsewhere, e.g. an informed one), carves wait in a
        list, return 0 and cost almost nothing; they are applied when a sampler is allocated or
        the tree is read (``tree``, ``free_fraction``, ``save``).

        On a space with no tracked angle, the first carves (up to ``LISTED_BOXES`` of them
        covering at most ``LISTED_SHARE`` of the cells) are kept as lists of the cells they
        remove, and ``sampleUniform`` draws around them by rejection: the same cells are free
        as in the tree, at a few microseconds per carve instead of a tree descent. The tree
        takes them once the list is full or the tree is read (also by near and Gaussian draws;
        :mod:`shrink_sampler.ompl_adapter.listed_carves`).

        Returns
        -------
        int
            Voxels newly removed. The last ``KNOWN_BOXES`` boxes given (as given: the same
            numbers in a tuple, list or array) are remembered, and a box given before returns
            0 in about a microsecond, without being checked again; a box narrower than a cell
            returns 0 after its checks, without reaching the tree. A validity checker may
            carve what it hits on every hit.

        Raises
        ------
        ValueError
            Naming the axis: wrong shape, NaN, ``low > high`` on a non-periodic axis, or a box
            outside the bounds.
        """
        try:
            given = (tuple(low), tuple(high))
            known = self._known_boxes.get(given)
        except TypeError:  # unhashable items: the checks below say what is wrong
            given = known = None
        if known is _CARVED and self.core.tree.grow_count != self._known_grow:
            self._known_boxes.clear()  # space was freed again (a restore): carved boxes may not be
            self._known_grow = self.core.tree.grow_count
            known = None
        if known is not None:  # checked when first given; reset and load forget it
            self._note_carve()
            if known is _SMALL:
                self.small_boxes += 1
            return 0
        low, high = self._checked_box(low, high)
        self._note_carve()
        # The tree's own test for a box holding no voxel (narrower than one on an axis): it
        # would return 0 at once, so it is not asked.
        for a_lo, a_hi, narrow in zip(low, high, self._narrow):
            if 0.0 <= a_hi - a_lo < narrow:
                self._too_small(low, high)
                self._remember(given, _SMALL)
                return 0
        kind = _CARVED
        if not self._holds_a_voxel(low, high):
            self._too_small(low, high)
            kind = _SMALL
        if self._deferring() and len(self._deferred) < MAX_DEFERRED:
            self._deferred.append(("box", low, high))
            self._remember(given, kind)
            return 0
        listed = self._listed
        if listed is not None:
            keys = self.core.tree.contained_keys(low, high)
            if keys is None:
                self._remember(given, kind)
                return 0
            if not listed.full_after(keys):
                removed = listed.add(keys, low, high)
                self._remember(given, kind)
                return removed
        removed = self.tree.carve_box(low, high)
        self._remember(given, kind)
        return removed

    def _remember(self, given: tuple | None, kind: str) -> None:
        if given is None:
            return
        known = self._known_boxes
        known[given] = kind
        if len(known) > KNOWN_BOXES:
            known.popitem(last=False)

    def carve_region(self, region: object) -> int:
        """Remove every voxel lying entirely inside ``region`` (over the tracked coordinates).

        ``region`` follows the protocol of :mod:`shrink_sampler.tree.regions`: vectorised
        ``contains(lo, hi)`` and ``intersects(lo, hi)`` over boxes of ``len(tracked)``
        coordinates, optionally ``axes`` and ``classify``. Returns the voxels newly removed.
        """
        if not (callable(getattr(region, "contains", None)) or callable(region)):
            raise ConfigurationError(
                f"a region needs contains(lo, hi) and intersects(lo, hi) over the {len(self.tracked)} "
                f"tracked coordinates (see shrink_sampler.tree.regions), got {type(region).__name__}")
        axes = getattr(region, "axes", None)
        if axes is not None and any(not 0 <= int(a) < len(self.tracked) for a in axes):
            raise ConfigurationError(
                f"region axes {tuple(axes)} are outside the {len(self.tracked)} tracked coordinates "
                f"(tree axis k is tracked index {list(self.tracked)}[k])")
        self._note_carve()
        if self._deferring() and len(self._deferred) < MAX_DEFERRED:
            self._deferred.append(("region", region))
            return 0
        return self.tree.carve_region(region)

    def _holds_a_voxel(self, low: list[float], high: list[float]) -> bool:
        """Whether the box (clipped to the bounds) holds one whole voxel on every axis."""
        for (a_low, a_high, voxel, periodic), lo, hi in zip(self._axes, low, high):
            if periodic and (lo > hi or hi - lo >= a_high - a_low):
                continue  # wraps: spans the period's edge, which a voxel edge is
            lo, hi = max(lo, a_low), min(hi, a_high)
            if math.floor((hi - a_low) / voxel) - math.ceil((lo - a_low) / voxel) < 1:
                return False
        return True

    def _too_small(self, low: list[float], high: list[float]) -> None:
        """Count a box that cannot remove a voxel; warn the first time, with the depth that would."""
        self.small_boxes += 1
        if self._warned_small:
            return
        self._warned_small = True
        warnings.warn(CarveTooSmallWarning(too_small_message(self.coordinates, self.options.depth, low, high)),
                      stacklevel=3)

    @property
    def free_fraction(self) -> float:
        """Share of the tracked box not carved."""
        return float(self.tree.free_fraction)

    def _checked_box(self, low, high) -> tuple[list[float], list[float]]:
        k = len(self._axes)
        # Plain floats, and the axis named only in an error: a checker may carve on every hit.
        if type(low) is tuple and type(high) is tuple:
            try:
                low_list, high_list = [float(v) for v in low], [float(v) for v in high]
            except (TypeError, ValueError):  # nested or non-numeric items: named below
                low_list = high_list = None
        else:
            low_list, high_list = flat_floats(low), flat_floats(high)
        if low_list is None or high_list is None or len(low_list) != k or len(high_list) != k:
            low_array = np.asarray(low, dtype=float).reshape(-1)
            high_array = np.asarray(high, dtype=float).reshape(-1)
            if low_array.shape == high_array.shape == (len(self._layout),) and len(self._layout) != k:
                low_array, high_array = projected_box(self._layout, self.tracked, low_array, high_array)
            if low_array.shape != (k,) or high_array.shape != (k,):
                raise ConfigurationError(
                    f"a box has {k} low and {k} high values (one per tracked index {list(self.tracked)}), "
                    f"got {low_array.size} and {high_array.size}")
            low_list, high_list = low_array.tolist(), high_array.tolist()
        for (a_low, a_high, _, periodic), low_a, high_a in zip(self._axes, low_list, high_list):
            if low_a != low_a or high_a != high_a or (not periodic and (
                    low_a > high_a or high_a < a_low or low_a > a_high)):  # NaN, or not a box inside
                refuse_box(self.coordinates, low_list, high_list)
        return low_list, high_list

    def _note_carve(self) -> None:
        self.carves += 1
        if self.samplers_allocated or self._warned_unused or self.carves < WARN_AFTER_CARVES:
            return
        self._warned_unused = True
        warnings.warn(SamplerNotUsedWarning(
            f"{self.carves} collisions were carved but OMPL never allocated this ShrinkingSampler, so no sample "
            f"avoids them. Either the planner draws its samples elsewhere (informed planners: InformedRRTstar, "
            f"SORRTstar, BIT*, ABIT*, AIT*, EIT*, or RRTstar with setInformedSampling(True)) - {INSTEAD} - or the "
            f"allocator is not set: call space.setStateSamplerAllocator(sampler.allocator()) before solving. "
            f"sampler.check(planner) tells after a solve. (Carving known obstacles before planning also counts; "
            f"ignore this warning then.)"), stacklevel=3)

    # -- persistence ---------------------------------------------------------------------------

    def save(self, path: str | os.PathLike, *, signature: str) -> None:
        """Write the tree atomically, stamped with ``signature`` (what it is valid for: your world, robot, ...)."""
        if not isinstance(signature, str):
            raise ConfigurationError(f"signature must be a string, got {type(signature).__name__}")
        self.tree.save(path, signature=f"{signature}{_TRACKED_TAG}{','.join(map(str, self.tracked))}")

    def load(self, path: str | os.PathLike, *, signature: str) -> None:
        """Replace the tree by one saved with the same ``signature`` over the same tracked reals.

        Raises
        ------
        FileFormatError
            When the file is damaged, was saved with another signature (both are named), for
            other tracked indices, bounds, periodicity or depth, or has no free space left.
            The current tree is then left untouched.
        """
        if not isinstance(signature, str):
            raise ConfigurationError(f"signature must be a string, got {type(signature).__name__}")
        tree = SampleSpaceTree.load(path)
        saved, tag, saved_tracked = tree.signature.rpartition(_TRACKED_TAG)
        if not tag:
            raise FileFormatError(
                f"{path} was not written by ShrinkingSampler.save (its signature is {tree.signature!r})")
        if saved != signature:
            raise FileFormatError(f"{path} was saved with signature {saved!r}, not {signature!r}")
        tracked = ",".join(map(str, self.tracked))
        if saved_tracked != tracked:
            raise FileFormatError(f"{path} tracks reals [{saved_tracked}], this sampler tracks [{tracked}]")
        if not (np.array_equal(tree.low, self.low) and np.array_equal(tree.high, self.high)
                and np.array_equal(tree.periodic, self.periodic) and tree.depth == self.options.depth):
            raise FileFormatError(
                f"{path} covers {tree.low.tolist()}..{tree.high.tolist()} (periodic "
                f"{tree.periodic.tolist()}) at depth {tree.depth}, this sampler "
                f"{self.low.tolist()}..{self.high.tolist()} (periodic {self.periodic.tolist()}) at depth "
                f"{self.options.depth}")
        if tree.free_volume <= 0:
            raise FileFormatError(f"{path} has no free space left")
        self._use_tree(tree)

    def reset(self) -> None:
        """Forget every carve: the next samples are uniform again (e.g. between benchmark runs)."""
        self._reset_tree()

    def _reset_tree(self) -> None:
        self._use_tree(SampleSpaceTree(self.low, self.high, self.options.depth, periodic=self.periodic))

    def _use_tree(self, tree: SampleSpaceTree) -> None:
        self._deferred: list[tuple] = []  # carves waiting for a sampler (see carve_box)
        self._known_boxes: OrderedDict[tuple, str] = OrderedDict()  # see KNOWN_BOXES
        self._known_grow = tree.grow_count
        self._narrow = tree.narrow_widths
        # The first carves wait in a list (see listed_carves) while the tree has none of its own.
        self._listed = (ListedCarves(tree, self._rng, self.options.batch_size)
                        if not tree.removed_voxels and not tree.periodic.any() else None)
        if getattr(self, "core", None) is None:
            angles = [axis for axis, periodic in enumerate(self.periodic) if periodic]
            self.core = SamplerCore(tree, self.low, self.high, np.arange(len(self.tracked)), angles, self._rng,
                                    self.options.batch_size)
        else:
            self.core.use_tree(tree)

    def draw_tracked(self) -> np.ndarray:
        """One draw (k,) of the tracked reals, uniform over the free voxels (what ``sampleUniform`` writes)."""
        return np.array(self._uniform_row())

    def _uniform_row(self) -> list[float]:
        """One draw of the tracked reals as plain floats: around the listed carves, else from the tree.

        The tree's draws come through the core's buffered draws, which after a carve re-check
        only the rows inside the carve's bounds (``BufferedDraws``).
        """
        if self._deferred:
            self._apply_deferred()  # (ends the list too)
        if self._listed is not None:
            return self._listed.row()
        return self.core.draw().tolist()

    def __repr__(self) -> str:
        return (f"ShrinkingSampler(space={self.space.getName()!r}, tracked={list(self.tracked)}, "
                f"depth={self.options.depth}, free_fraction={self.free_fraction:.4f}, "
                f"samplers_allocated={self.samplers_allocated})")


def _trackable(layout: tuple[RealCoordinate, ...], index: int, space_name: str) -> RealCoordinate:
    if not 0 <= index < len(layout):
        listing = ", ".join(f"{c.index}: {c.path} ({c.kind})" for c in layout)
        raise ConfigurationError(f"tracked index {index} is outside the layout of {space_name!r}: copyToReals lists "
                                 f"{len(layout)} reals ({listing})")
    coordinate = layout[index]
    if coordinate.kind == "quaternion":
        raise ConfigurationError(
            f"tracked index {index} is a quaternion real of {coordinate.path}: a box of quaternion "
            f"components is no box of rotations, so it cannot be tracked; track positions instead")
    if not coordinate.trackable:
        raise ConfigurationError(
            f"tracked index {index} ({coordinate.path}) is neither a RealVector coordinate nor an SO(2) "
            f"angle; only those can be tracked (the others are drawn by the space's default sampler)")
    if not (math.isfinite(coordinate.low) and math.isfinite(coordinate.high)):
        raise ConfigurationError(f"tracked index {index} ({coordinate.path}) is unbounded: [{coordinate.low}, "
                                 f"{coordinate.high}]; give its RealVectorBounds finite values")
    return coordinate
