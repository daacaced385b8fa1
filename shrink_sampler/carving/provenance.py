"""Which obstacles justify each carved region, and how a tree forgets what a removed obstacle justified.

Every region carved into a :class:`~shrink_sampler.tree.sample_space_tree.SampleSpaceTree`
through a :class:`CarveProvenance` is recorded with its *justification*: the boxes (by their
stable world ids, :attr:`World.box_ids`) whose presence proves the region collides. A
justification is a set of alternatives, each a set of boxes that must all stand; the region
stays carved while some alternative stands entirely:

- one box, ``{"wall-3"}``: the footprint of the box a base collision hit, or a contact disc
  on that box (what the ``obstacle`` and ``contact`` rules carve, :func:`base_regions`);
- either of two boxes, ``any_of=("wall-3", "wall-4")``: a region each box proves on its own;
- all of several boxes, ``all_of=(...)``: a region that only their union proves.

:meth:`CarveProvenance.remove` takes a box away: the regions it was the last justification of
are *dead*. :meth:`CarveProvenance.forget_box` then frees in the tree (its ``restore_region``)
the voxels lying entirely inside a dead region (the voxels ``carve_region`` removed for it)
except those lying entirely inside a live region whose bounds meet a dead one's: what
restoring the dead regions and carving those live ones again would do, in one descent.
Afterwards the removed voxels are exactly the union, over the live regions, of the voxels
lying entirely inside each:

- sound: a removed voxel lies inside a live region, which a standing box justifies;
- complete: a voxel inside a live region is removed (it was not freed: if it lies in a dead
  region, its live region meets that dead one's bounds and was kept).

This holds when every carve of the tree goes through the provenance; a carve that does not
(e.g. a flood-filled pocket) is never restored by it unless it lies inside a dead region,
which can only free space, never carve any. Tests check it against a dense voxel reference
over random sequences of carves and removals (``tests/test_provenance.py``).

The live regions that may meet a dead one are found in a uniform grid over two axes of the
tree, so an edit costs what the removed box carved and its neighbours, not what the other
missions learnt (``benchmarks/bench_world_edits.py``). :meth:`CarveProvenance.to_json` and
:meth:`CarveProvenance.from_json` keep the record next to a saved tree. The base rules'
regions from collision reports, and a listener that carves them with provenance, are in
:mod:`shrink_sampler.carving.base_provenance`.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion, classify_discs
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.tree.regions import BoxRegion, Region, checked_answer
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["CarveProvenance", "Removal", "RestoreDifference", "region_from_json", "region_to_json"]

#: Grid cells per grid axis of the tree when no cell size is given.
_DEFAULT_CELLS_PER_AXIS = 32


@dataclass(frozen=True)
class Removal:
    """What taking a box away means for the carved regions (handles of :class:`CarveProvenance`).

    Attributes
    ----------
    box_id : str
    restore : tuple of int
        Regions only that box still justified: restore them.
    recarve : tuple of int
        Live regions whose bounds meet a restored region's: what the restore must leave
        carved (carve them again after restoring, or subtract them from the restore).
    """

    box_id: str
    restore: tuple[int, ...]
    recarve: tuple[int, ...]


class CarveProvenance:
    """The regions carved into one tree and the boxes that justify each.

    Parameters
    ----------
    tree : SampleSpaceTree
    grid_axes : sequence of int, optional
        The (one or two) tree axes of the grid that finds overlapping regions; default the
        first two (the base's x and y in the rooms' trees).
    cell_size : float or sequence of float, optional
        Grid cell side per grid axis; default 1/32 of the tree's extent.
    """

    def __init__(self, tree: SampleSpaceTree, grid_axes: Sequence[int] | None = None,
                 cell_size: float | Sequence[float] | None = None) -> None:
        self.tree = tree
        axes = tuple(range(min(2, tree.d))) if grid_axes is None else tuple(int(a) for a in grid_axes)
        if not 1 <= len(axes) <= 2 or len(set(axes)) != len(axes) or not all(0 <= a < tree.d for a in axes):
            raise ConfigurationError(f"grid_axes must be one or two distinct axes of the {tree.d}-D tree, got {axes}")
        self._axes = list(axes)
        extent = (tree.high - tree.low)[self._axes]
        cell = extent / _DEFAULT_CELLS_PER_AXIS if cell_size is None else np.broadcast_to(
            np.asarray(cell_size, dtype=float), (len(axes),)).copy()
        if not (np.isfinite(cell).all() and (cell > 0).all()):
            raise ConfigurationError(f"cell_size must be positive and finite, got {cell_size!r}")
        self._cell = cell
        self._origin = tree.low[self._axes]
        self._regions: dict[int, Region] = {}
        self._lo: dict[int, np.ndarray] = {}  # full-dimensional bounds, clipped to the tree
        self._hi: dict[int, np.ndarray] = {}
        self._alternatives: dict[int, list[frozenset[str]]] = {}
        self._by_box: dict[str, set[int]] = {}
        self._cells_of: dict[int, list[tuple[int, ...]]] = {}
        self._grid: dict[tuple[int, ...], set[int]] = {}
        self._next = 0

    # -- recording -----------------------------------------------------------------------------

    def __len__(self) -> int:
        """Regions recorded and alive."""
        return len(self._regions)

    @property
    def boxes(self) -> frozenset[str]:
        """Every box some live region names."""
        return frozenset(box for box, handles in self._by_box.items() if handles)

    def carve(self, region: Region, any_of: Iterable[str] = (), all_of: Iterable[str] = ()) -> tuple[int, int]:
        """Carve ``region`` into the tree and record its justification; (handle, voxels removed).

        ``any_of``: boxes each of which justifies the region alone; ``all_of``: boxes that
        justify it together. At least one of them must name a box.
        """
        handle = self.record(region, any_of, all_of)
        return handle, self.tree.carve_region(region)

    def record(self, region: Region, any_of: Iterable[str] = (), all_of: Iterable[str] = ()) -> int:
        """Record a region that is (or is about to be) carved; returns its handle."""
        alternatives = [frozenset((box,)) for box in _ids(any_of, "any_of")]
        together = frozenset(_ids(all_of, "all_of"))
        if together:
            alternatives.append(together)
        if not alternatives:
            raise ConfigurationError("a carved region needs a justification: name a box in any_of or all_of")
        handle = self._next
        self._next += 1
        lo, hi = self._full_bounds(region)
        self._regions[handle] = region
        self._lo[handle], self._hi[handle] = lo, hi
        self._alternatives[handle] = list(dict.fromkeys(alternatives))
        for alternative in alternatives:
            for box in alternative:
                self._by_box.setdefault(box, set()).add(handle)
        cells = self._cells(lo, hi)
        self._cells_of[handle] = cells
        for cell in cells:
            self._grid.setdefault(cell, set()).add(handle)
        return handle

    def justify(self, handle: int, box_id: str) -> None:
        """Let ``box_id`` alone justify the recorded region ``handle`` too."""
        if handle not in self._regions:
            raise KeyError(f"no live region has the handle {handle}")
        self._add_alternative(handle, frozenset(_ids((box_id,), "box_id")))

    def region(self, handle: int) -> Region:
        """The live region ``handle``."""
        return self._regions[handle]

    def handles_of(self, box_id: str) -> frozenset[int]:
        """The live regions whose justification names ``box_id``."""
        return frozenset(self._by_box.get(box_id, ()))

    # -- persistence ----------------------------------------------------------------------------

    def to_json(self) -> list[dict[str, Any]]:
        """The live regions and their justifications as JSON-ready records (exact floats)."""
        return [{"region": region_to_json(self._regions[h]),
                 "alternatives": [sorted(a) for a in self._alternatives[h]]} for h in sorted(self._regions)]

    @classmethod
    def from_json(cls, tree: SampleSpaceTree, records: Any, where: str = "provenance",
                  grid_axes: Sequence[int] | None = None) -> CarveProvenance:
        """The record :meth:`to_json` wrote, for ``tree`` (whose voxels it describes: nothing is
        carved); FileFormatError naming ``where`` and the record for malformed data."""
        provenance = cls(tree, grid_axes)
        if not isinstance(records, list):
            raise FileFormatError(f"{where} must be a list of records")
        for k, record in enumerate(records):
            try:
                alternatives = record["alternatives"]
                region = region_from_json(record["region"])
                if not isinstance(alternatives, list) or not all(isinstance(a, list) for a in alternatives):
                    raise ValueError("alternatives must be lists of box ids")
                handle = None
                for alternative in alternatives:
                    if handle is None:
                        handle = provenance.record(region, all_of=alternative)
                    else:
                        provenance._add_alternative(handle, frozenset(_ids(alternative, "alternative")))
                if handle is None:
                    raise ValueError("no justification")
            except (KeyError, TypeError, ValueError) as error:
                raise FileFormatError(f"{where}[{k}] is malformed: {error}") from None
        return provenance

    def _add_alternative(self, handle: int, alternative: frozenset[str]) -> None:
        if alternative and alternative not in self._alternatives[handle]:
            self._alternatives[handle].append(alternative)
            for box in alternative:
                self._by_box.setdefault(box, set()).add(handle)

    # -- removing -------------------------------------------------------------------------------

    def remove(self, box_id: str) -> Removal:
        """Take ``box_id`` away from every justification; the regions to restore and carve again.

        The dead regions are dropped from the record; the tree is not touched (see
        :meth:`forget_box`, which also applies the answer).
        """
        dead = []
        for handle in sorted(self._by_box.pop(box_id, ())):
            alternatives = [a for a in self._alternatives[handle] if box_id not in a]
            if alternatives:
                # The other boxes of the alternatives that fell no longer justify this region.
                still = set().union(*alternatives)
                for alternative in self._alternatives[handle]:
                    for box in alternative - still - {box_id}:
                        self._discard(box, handle)
                self._alternatives[handle] = alternatives
            else:
                dead.append(handle)
        candidates: set[int] = set()
        dead_bounds = []
        for handle in dead:
            dead_bounds.append((self._lo[handle], self._hi[handle]))
            for cell in self._cells_of[handle]:
                candidates |= self._grid[cell]
            self._drop(handle)
        others = sorted(candidates - set(dead))
        recarve = []
        if others and dead_bounds:
            # Closed boxes share a point (touching counts: carving a live region again is harmless).
            dead_lo, dead_hi = (np.array(b) for b in zip(*dead_bounds))  # (D, d) each
            other_lo = np.array([self._lo[h] for h in others])  # (C, d)
            other_hi = np.array([self._hi[h] for h in others])
            meet = ((other_lo[:, None] <= dead_hi[None]) & (dead_lo[None] <= other_hi[:, None])).all(axis=2)
            recarve = [h for h, hit in zip(others, meet.any(axis=1)) if hit]
        return Removal(box_id, tuple(dead), tuple(recarve))

    def forget_box(self, box_id: str) -> int:
        """Remove ``box_id`` and apply it to the tree; returns the voxels freed.

        Net effect: the voxels only ``box_id`` justified are free, every other carved voxel
        stays removed. One restore does it: of the region "inside a dead region and inside no
        overlapping live one" (:class:`RestoreDifference`), which frees the same voxels as
        restoring each dead region and carving each overlapping live region again, in one
        descent. The tree's ``grow_count`` increases when anything was freed, so the
        samplers' pre-drawn batches are drawn again.
        """
        dead_regions = [self._regions[h] for h in sorted(self._by_box.get(box_id, ()))
                        if all(box_id in a for a in self._alternatives[h])]
        removal = self.remove(box_id)
        if not dead_regions:
            return 0
        kept = [self._regions[h] for h in removal.recarve]
        return self.tree.restore_region(RestoreDifference(dead_regions, kept, self.tree.voxel_size))

    def _discard(self, box: str, handle: int) -> None:
        handles = self._by_box.get(box)
        if handles is not None:
            handles.discard(handle)
            if not handles:
                del self._by_box[box]

    def _drop(self, handle: int) -> None:
        for alternative in self._alternatives.pop(handle):
            for box in alternative:
                self._discard(box, handle)
        for cell in self._cells_of.pop(handle):
            members = self._grid[cell]
            members.discard(handle)
            if not members:
                del self._grid[cell]
        del self._regions[handle], self._lo[handle], self._hi[handle]

    # -- geometry --------------------------------------------------------------------------------

    def _full_bounds(self, region: Region) -> tuple[np.ndarray, np.ndarray]:
        """The region's bounding box over all tree axes, clipped to the tree (the whole tree on
        axes the region does not bound, or everywhere when it gives no bounds)."""
        lo, hi = self.tree.low.copy(), self.tree.high.copy()
        axes = getattr(region, "axes", None)
        bounds = region.bounds() if axes is not None else None
        if bounds is not None:
            axes = list(axes)
            region_lo, region_hi = (np.asarray(b, dtype=float).reshape(-1) for b in bounds)
            lo[axes] = np.maximum(lo[axes], region_lo)
            hi[axes] = np.minimum(hi[axes], region_hi)
        return lo, hi

    def _cells(self, lo: np.ndarray, hi: np.ndarray) -> list[tuple[int, ...]]:
        first = np.floor((lo[self._axes] - self._origin) / self._cell).astype(np.int64)
        last = np.floor((hi[self._axes] - self._origin) / self._cell).astype(np.int64)
        last = np.maximum(first, last)  # an empty (clipped away) region still gets one cell
        ranges = [range(int(a), int(b) + 1) for a, b in zip(first, last)]
        if len(ranges) == 1:
            return [(i,) for i in ranges[0]]
        return [(i, j) for i in ranges[0] for j in ranges[1]]


class RestoreDifference(Region):
    """The voxels inside some ``dead`` region and inside no ``kept`` one, as a region to restore.

    ``classify`` answers for the tree's boxes: 0 when every dead region is disjoint from the
    box or a kept region contains it; 1 (split) when a dead region meets it and it is not
    settled; 2 when a dead region contains it and no kept region meets it. At a single voxel
    (a box no larger than a voxel on the axes) only containment counts, so a voxel is freed
    exactly when a dead region contains it and no kept region does: the voxels the dead
    regions carved, less those the kept ones carved.

    Parameters
    ----------
    dead, kept : sequence of Region
    voxel_size : (d,) float array
        The tree's voxels, to tell single voxels from larger boxes.
    """

    def __init__(self, dead: Sequence[Region], kept: Sequence[Region], voxel_size: np.ndarray) -> None:
        self.dead, self.kept = list(dead), list(kept)
        declared = [getattr(r, "axes", None) for r in self.dead + self.kept]
        self._axes = None if any(a is None for a in declared) else tuple(sorted({a for ax in declared for a in ax}))
        self._voxel = np.asarray(voxel_size, dtype=float) * (1.0 + 1e-9)
        self._bounds_cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    @property
    def axes(self) -> tuple[int, ...] | None:
        return self._axes

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The dead regions' common bounding box over :attr:`axes` (None if one lacks bounds)."""
        if self._axes is None:
            return None
        lo = np.full(len(self._axes), np.inf)
        hi = np.full(len(self._axes), -np.inf)
        for region in self.dead:
            bounds = region.bounds()
            if bounds is None or tuple(region.axes) != self._axes:
                return None
            lo, hi = np.minimum(lo, bounds[0]), np.maximum(hi, bounds[1])
        return lo, hi

    def classify(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        d = lo.shape[1]
        # Each region is asked about the boxes that meet its bounding box alone: most boxes
        # meet few of many small regions (contact discs).
        status = _classify_near(self.dead, self._all_bounds(self.dead, d), lo, hi)
        if not self.kept:
            return status
        # Only boxes a dead region meets can change, and only by a kept region that meets them.
        rows = np.flatnonzero(status)
        if rows.size == 0:
            return status
        sub_lo, sub_hi = lo[rows], hi[rows]
        # Each kept region is asked about the boxes that meet its bounding box alone.
        kept = _classify_near(self.kept, self._all_bounds(self.kept, d), sub_lo, sub_hi)
        axes = range(lo.shape[1]) if self._axes is None else self._axes
        single = np.ones(rows.size, dtype=bool)
        for a in axes:
            single &= sub_hi[:, a] - sub_lo[:, a] <= self._voxel[a]
        sub = status[rows]
        sub[(kept == 1) & (sub == 2) & ~single] = 1
        sub[kept == 2] = 0
        status[rows] = sub
        return status

    def _all_bounds(self, regions: list[Region], d: int) -> tuple[np.ndarray, np.ndarray]:
        """Each region's bounding box over all d axes (infinite where unknown) as (m, d) arrays
        of lower and upper bounds, made once."""
        key = id(regions)
        if key not in self._bounds_cache:
            boxes = [_region_box(region, d) for region in regions]
            self._bounds_cache[key] = (np.array([b[0] for b in boxes]).reshape(-1, d),
                                       np.array([b[1] for b in boxes]).reshape(-1, d))
        return self._bounds_cache[key]

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return self.classify(lo, hi) == 2

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return self.classify(lo, hi) >= 1


def _region_box(region: Region, d: int) -> tuple[np.ndarray, np.ndarray]:
    box_lo, box_hi = np.full(d, -np.inf), np.full(d, np.inf)
    axes = getattr(region, "axes", None)
    bounds = region.bounds() if axes is not None else None
    if bounds is not None:
        box_lo[list(axes)], box_hi[list(axes)] = bounds
    return box_lo, box_hi


def _classify_near(regions: list[Region], boxes: tuple[np.ndarray, np.ndarray], lo: np.ndarray,
                   hi: np.ndarray) -> np.ndarray:
    """The largest of the regions' classify answers for every box (0 for a box that a region's
    bounding box does not meet: it is disjoint from that region).

    Which boxes meet which bounding box is one broadcast comparison over the axes some
    region bounds; each region is then asked about its own boxes only (discs that share their
    axes all at once, :func:`classify_discs`)."""
    n, d = lo.shape
    status = np.zeros(n, dtype=np.int8)
    if not regions:
        return status
    region_lo, region_hi = boxes  # (m, d) each
    near = np.ones((len(regions), n), dtype=bool)
    for a in range(d):
        if np.isfinite(region_lo[:, a]).any() or np.isfinite(region_hi[:, a]).any():
            near &= (lo[None, :, a] <= region_hi[:, a, None]) & (hi[None, :, a] >= region_lo[:, a, None])
    # Discs sharing their axes (contact discs) are asked together, in a few numpy calls.
    groups: dict[tuple[int, int], list[int]] = {}
    for i, region in enumerate(regions):
        if type(region) is DiscRegion:
            groups.setdefault(region.axes, []).append(i)
    batched = set()
    for members in groups.values():
        if len(members) < 2:
            continue
        which, at = np.nonzero(near[members])  # the (disc, box) pairs to ask about
        if at.size:
            answers = classify_discs([regions[i] for i in members], which, lo[at], hi[at])
            np.maximum.at(status, at, answers)
        batched.update(members)
    for i, (region, row) in enumerate(zip(regions, near)):
        if i in batched:
            continue
        at = np.flatnonzero(row)
        if at.size == n:
            np.maximum(status, checked_answer(region.classify(lo, hi), n, "classify", np.int8), out=status)
        elif at.size:
            answer = checked_answer(region.classify(lo[at], hi[at]), at.size, "classify", np.int8)
            status[at] = np.maximum(status[at], answer)
    return status


def _ids(values: Iterable[str], field: str) -> list[str]:
    if isinstance(values, str):
        values = (values,)
    result = list(values)
    for value in result:
        if not isinstance(value, str) or not value:
            raise ConfigurationError(f"{field} must name boxes by non-empty string ids, got {value!r}")
    return result


def _finite_or_none(values: np.ndarray) -> list[float | None]:
    return [float(v) if np.isfinite(v) else None for v in values]


def region_to_json(region: Region) -> dict[str, Any]:
    """A disc, rounded rectangle or box region as a JSON-ready dict (infinite bounds as null)."""
    if isinstance(region, DiscRegion):
        return {"kind": "disc", "center": region.center.tolist(), "radius": region.radius, "axes": list(region.axes)}
    if isinstance(region, RoundedRectangleRegion):
        return {"kind": "rounded_rectangle", "center": region.center.tolist(),
                "half_extents": region.half_extents.tolist(), "yaw": region.yaw, "radius": region.radius,
                "axes": list(region.axes)}
    if isinstance(region, BoxRegion):
        # A lower bound of None is -inf, an upper one +inf.
        return {"kind": "box", "lo": _finite_or_none(region.lo), "hi": _finite_or_none(region.hi)}
    raise ConfigurationError(f"a {type(region).__name__} cannot be saved with its provenance "
                             f"(discs, rounded rectangles and boxes can)")


def region_from_json(data: Any) -> Region:
    """The inverse of :func:`region_to_json`; ValueError for malformed data."""
    kind = data["kind"]
    if kind == "disc":
        return DiscRegion(center=data["center"], radius=data["radius"], axes=tuple(data["axes"]))
    if kind == "rounded_rectangle":
        return RoundedRectangleRegion(center=data["center"], half_extents=data["half_extents"], yaw=data["yaw"],
                                      radius=data["radius"], axes=tuple(data["axes"]))
    if kind == "box":
        lo = [-np.inf if v is None else v for v in data["lo"]]
        hi = [np.inf if v is None else v for v in data["hi"]]
        return BoxRegion(np.asarray(lo, dtype=float), np.asarray(hi, dtype=float))
    raise ValueError(f"unknown region kind {kind!r}")
