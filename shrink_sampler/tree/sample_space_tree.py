"""A sparse 2**d-ary occupancy tree over a box, for sampling uniformly from free space.

The box ``[low, high]`` in ``d`` dimensions is cut into ``2**depth`` voxels per axis.  A voxel
is either *free* or *removed* (certainly in collision).  Nodes of the tree hold how many
voxels below them are removed; a child that is entirely free or entirely removed is not
stored but marked by a sentinel in its parent's slot, so memory grows with the boundary of
what was carved, not with its volume (the sparse occupancy tree of the shrinking-sampler
paper, section III).

:class:`SampleSpaceTree` is the facade over the parts, one module each (as OctoMap splits
keys, node storage, updates and IO):

- :mod:`~shrink_sampler.tree.voxel_grid`: the box, voxels, float points to integer keys;
- :mod:`~shrink_sampler.tree.morton`: Z-order (Morton) codes of keys;
- :mod:`~shrink_sampler.tree.node_pool`: node storage per level, allocation, recounts;
- :mod:`~shrink_sampler.tree.voxel_codes`: look-up and update of voxels by Morton code;
- :mod:`~shrink_sampler.tree.region_descent`: carving and restoring regions;
- :mod:`~shrink_sampler.tree.fill`: flood fill of enclosed free pockets;
- :mod:`~shrink_sampler.tree.sampling`: uniform samples, globally and near a point;
- :mod:`~shrink_sampler.tree.buffered_sampler`: one sample at a time from batches;
- :mod:`~shrink_sampler.tree.invariants`: structural checks;
- :mod:`~shrink_sampler.tree.persistence`: the file format;
- :mod:`~shrink_sampler.tree.bits`: popcount, select and row tricks.

See ``docs/sample_space_tree.md`` for the representation, the file format and benchmarks.
None of these modules imports ompl or pybullet.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Sequence

import numpy as np

from shrink_sampler.tree import memory_budget, morton, persistence, sampling
from shrink_sampler.tree.buffered_sampler import BufferedSampler, ChangeLog
from shrink_sampler.tree.fill import enclosed_component
from shrink_sampler.tree.invariants import check_invariants
from shrink_sampler.tree.node_pool import FREE, REMOVED, NodePool
from shrink_sampler.tree.region_descent import RegionDescent
from shrink_sampler.tree.regions import BoxRegion, Region
from shrink_sampler.tree.sampling import NoFreeSpaceError
from shrink_sampler.tree.voxel_codes import SMALL_KEY_BOX, apply_codes, carve_key_box, free_of_codes, key_box_has_free
from shrink_sampler.tree.voxel_grid import VoxelGrid, flat_floats

__all__ = ["SampleSpaceTree", "BufferedSampler", "NoFreeSpaceError", "FREE", "REMOVED"]

#: Boxes (as given, and as key ranges) that :meth:`SampleSpaceTree.carve_box` remembers as
#: carved, so that carving one again returns at once; the oldest is forgotten first.
CARVED_BOX_MEMO = 4096


class SampleSpaceTree:
    """Sparse occupancy tree over a box, sampling uniformly from its free voxels.

    Parameters
    ----------
    low, high : (d,) array of float
        Corners of the box; ``low < high`` on every axis, all finite; ``1 <= d <= 6``.
    depth : int
        ``2**depth`` voxels per axis; ``depth >= 1`` and ``d * depth <= 62``.
    periodic : (d,) array of bool, optional
        Axes that wrap around (angles).  Default: none.

    Attributes
    ----------
    d : int
    depth : int
    low, high : (d,) float ndarray
    periodic : (d,) bool ndarray
    voxel_size : (d,) float ndarray
    mutation_count : int
        Increases whenever a call changed the set of free voxels.
    grow_count : int
        Increases whenever a call made voxels free again (restore_*).
    signature : str
        Caller-supplied identity of the world / robot; written by :meth:`save`.

    Notes
    -----
    Every mutator returns the number of voxels whose state it changed.  Arrays follow the
    convention ``(n, d)``.
    """

    def __init__(
        self,
        low: Sequence[float] | np.ndarray,
        high: Sequence[float] | np.ndarray,
        depth: int,
        periodic: Sequence[bool] | np.ndarray | None = None,
    ) -> None:
        grid = VoxelGrid(low, high, depth, periodic)
        memory_budget.check_depth(grid.d, grid.depth)  # before any node array: refuses depths no carve could take
        self._attach(grid, NodePool(grid.d, grid.depth), signature="")

    def _attach(self, grid: VoxelGrid, pool: NodePool, signature: str) -> None:
        """Set up the tree over ``grid`` with the nodes ``pool`` (from __init__ or load)."""
        self._grid = grid
        self._pool = pool
        self._descent = RegionDescent(grid, pool)
        self.signature = signature
        self.mutation_count = 0
        # Counts mutations that added free space: pre-drawn samples stay valid only without.
        self.grow_count = 0
        # Where the carves removed voxels: buffered draws re-check only rows inside.
        self.change_log = ChangeLog()
        self._forget_carved_boxes()

    def _forget_carved_boxes(self) -> None:
        # Boxes known to hold no free voxel: carving only removes, so they stay that way
        # until a restore; keys are the boxes as given and their voxel key ranges.
        self._carved_boxes: OrderedDict[tuple, None] = OrderedDict()
        self._carved_keys: OrderedDict[tuple, None] = OrderedDict()

    # ------------------------------------------------------------------ the box
    @property
    def d(self) -> int:
        return self._grid.d

    @property
    def depth(self) -> int:
        return self._grid.depth

    @property
    def low(self) -> np.ndarray:
        return self._grid.low

    @property
    def high(self) -> np.ndarray:
        return self._grid.high

    @property
    def periodic(self) -> np.ndarray:
        return self._grid.periodic

    @property
    def voxel_size(self) -> np.ndarray:
        return self._grid.voxel_size

    @property
    def narrow_widths(self) -> list[float]:
        """Per axis, a width below which a box holds no whole voxel (``carve_box`` returns 0 at once)."""
        return self._grid.narrow_list

    def contained_keys(self, lo: list[float], hi: list[float]) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
        """Inclusive integer key ranges of the voxels inside the closed box ``[lo, hi]`` (plain floats,
        not NaN, not wrapping): those ``carve_box(lo, hi)`` removes; None when no voxel is inside."""
        return self._grid.contained_key_range(lo, hi)

    def voxel_keys(self, points: np.ndarray) -> np.ndarray:
        """Integer voxel coordinates of points.

        Parameters
        ----------
        points : (n, d) array of float

        Returns
        -------
        keys : (n, d) int64 in ``[0, 2**depth)``
        """
        return self._grid.keys_of(points)

    def voxel_bounds(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float corners ``lo, hi`` (each (n, d)) of the voxels with integer coordinates ``keys``."""
        return self._grid.voxel_bounds(keys)

    # ------------------------------------------------------------------ queries
    def is_free(self, points: np.ndarray) -> np.ndarray:
        """Whether each point lies in a free voxel.

        Parameters
        ----------
        points : (n, d) array of float
            Inside ``[low, high]`` (wrapped on periodic axes).

        Returns
        -------
        free : (n,) bool

        Raises
        ------
        ValueError
            If a row is NaN/inf or outside the box on a non-periodic axis (the message names
            the row).
        """
        keys = self._grid.keys_of(points)
        return free_of_codes(self._pool, morton._encode_unchecked(keys.astype(np.uint64), self._grid.depth))

    def is_free_voxel(self, keys: np.ndarray) -> np.ndarray:
        """Whether voxels with integer coordinates ``keys`` (n, d) are free; (n,) bool."""
        return free_of_codes(self._pool, self._grid.codes_of_keys(keys))

    @property
    def total_voxels(self) -> int:
        return self._pool.node_voxels[0]

    @property
    def removed_voxels(self) -> int:
        return self._pool.removed_voxels

    @property
    def free_voxels(self) -> int:
        return self.total_voxels - self.removed_voxels

    @property
    def total_volume(self) -> float:
        """Volume of the whole box."""
        return float(np.prod(self.high - self.low))

    @property
    def free_volume(self) -> float:
        """Volume of the free voxels."""
        return self.free_voxels * self._grid.voxel_volume

    @property
    def free_fraction(self) -> float:
        """Free voxels / all voxels (exact ratio of integers)."""
        return self.free_voxels / self.total_voxels

    @property
    def node_count(self) -> int:
        """Stored nodes, the root included."""
        return self._pool.node_count

    @property
    def nbytes(self) -> int:
        """Bytes held by the node arrays (allocated capacity, not just used rows)."""
        return self._pool.nbytes

    # ------------------------------------------------------------------ carving
    def _finish_mutation(self, before: int, carve: bool) -> int:
        changed = abs(self.removed_voxels - before)
        if changed:
            self.mutation_count += 1
            if not carve:
                self.grow_count += 1
                self._forget_carved_boxes()
        return changed

    def _apply_codes(self, codes: np.ndarray, carve: bool) -> int:
        """Set the voxels with Morton codes ``codes`` removed (carve) or free (restore)."""
        before = self.removed_voxels
        apply_codes(self._pool, codes, carve)
        changed = self._finish_mutation(before, carve)
        if changed and carve:
            self.change_log.record(None)
        return changed

    def carve_voxels(self, keys: np.ndarray) -> int:
        """Remove voxels given by integer coordinates.

        Parameters
        ----------
        keys : (n, d) array of int in ``[0, 2**depth)``; duplicates allowed, n may be 0.

        Returns
        -------
        int
            Number of voxels newly removed.
        """
        return self._apply_codes(self._grid.codes_of_keys(keys), carve=True)

    def restore_voxels(self, keys: np.ndarray) -> int:
        """Make voxels free again (inverse of :meth:`carve_voxels`); returns how many were freed."""
        return self._apply_codes(self._grid.codes_of_keys(keys), carve=False)

    def _apply_region(self, region: Region, carve: bool) -> int:
        before = self.removed_voxels
        self._descent.apply(region, carve)
        changed = self._finish_mutation(before, carve)
        if changed and carve:
            self.change_log.record(self._changed_box(region))
        return changed

    def _changed_box(self, region: Region) -> tuple[np.ndarray, np.ndarray] | None:
        """A box (lo, hi) over all axes holding every voxel ``region`` can remove; None: unknown.

        Periodic axes are left whole (a region's bounds there may wrap).
        """
        bounds = region.bounds() if callable(getattr(region, "bounds", None)) else None
        if bounds is None:
            return None
        axes = getattr(region, "axes", None)
        axes = range(self.d) if axes is None else [int(a) for a in axes]
        lo, hi = np.full(self.d, -np.inf), np.full(self.d, np.inf)
        b_lo, b_hi = np.asarray(bounds[0], dtype=float).reshape(-1), np.asarray(bounds[1], dtype=float).reshape(-1)
        for k, axis in enumerate(axes):
            if not self._grid.periodic[axis]:
                lo[axis], hi[axis] = b_lo[k], b_hi[k]
        return lo, hi

    def carve_region(self, region: Region) -> int:
        """Remove every voxel that lies entirely inside a region.

        Parameters
        ----------
        region : Region
            Vectorised ``contains(lo, hi)`` and ``intersects(lo, hi)`` box tests and the
            optional ``axes``, ``bounds`` and ``classify`` (see
            :mod:`shrink_sampler.tree.regions`).  The cost grows with the region's boundary;
            a region that declares no ``axes`` or whose ``intersects`` is always True visits
            far more nodes.

        Returns
        -------
        int
            Number of voxels newly removed.
        """
        return self._apply_region(region, carve=True)

    def restore_region(self, region: Region) -> int:
        """Make every voxel entirely inside ``region`` free again; returns how many were freed."""
        return self._apply_region(region, carve=False)

    def _apply_box(self, lo: np.ndarray, hi: np.ndarray, carve: bool) -> int:
        grid = self._grid
        lo_list, hi_list = flat_floats(lo), flat_floats(hi)
        if lo_list is not None and hi_list is not None and len(lo_list) == len(hi_list) == grid.d:
            # Only checked boxes are remembered (and NaN equals nothing), so a hit needs no check.
            if carve and (tuple(lo_list), tuple(hi_list)) in self._carved_boxes:
                return 0  # carved before, and only a restore can free its voxels again
            # Narrower than a voxel on an axis (and not wrapping there): no voxel lies inside.
            # NaN fails every comparison and goes on to the checks below.
            for a_lo, a_hi, narrow in zip(lo_list, hi_list, grid.narrow_list):
                if 0.0 <= a_hi - a_lo < narrow:
                    return 0
        lo_list, hi_list = grid.checked_box_lists(lo, hi, lo_list, hi_list)
        given = (tuple(lo_list), tuple(hi_list))
        if grid.any_periodic:
            pieces = grid.wrapped_box_lists(lo_list, hi_list, clip=False)
        else:
            if any(a > b for a, b in zip(lo_list, hi_list)):
                grid.wrapped_box_lists(lo_list, hi_list, clip=False)  # raises, naming the axis
            pieces = [(lo_list, hi_list)]
        before_count = self.mutation_count
        changed = 0
        whole_voxels = False
        for b_lo, b_hi in pieces:
            keys = grid.contained_key_range(b_lo, b_hi)
            if keys is None:
                continue  # no voxel lies entirely inside: nothing to remove or free
            whole_voxels = True
            if carve:
                if keys in self._carved_keys:
                    continue
                if self._small_key_box(keys):
                    before = self.removed_voxels
                    carve_key_box(self._pool, *keys)
                    removed = self._finish_mutation(before, carve)
                    if removed:  # every voxel removed lies in the piece (periodic axes left whole)
                        self.change_log.record((np.where(grid.periodic, -np.inf, b_lo),
                                                np.where(grid.periodic, np.inf, b_hi)))
                    changed += removed
                elif key_box_has_free(self._pool, *keys) is not False:
                    memory_budget.check_carve(grid, np.array(b_lo), np.array(b_hi))  # before it allocates
                    changed += self._apply_region(self._key_box_region(b_lo, b_hi, keys), carve)
                _remember(self._carved_keys, keys)
            else:
                memory_budget.check_carve(grid, np.array(b_lo), np.array(b_hi))  # before it allocates
                changed += self._apply_region(self._key_box_region(b_lo, b_hi, keys), carve)
        self.mutation_count = before_count + (1 if changed else 0)
        if carve and whole_voxels:
            # (Boxes holding no whole voxel are rejected as fast as they are looked up, and
            # would push out boxes worth remembering.)
            _remember(self._carved_boxes, given)
        return changed

    def _small_key_box(self, keys: tuple[tuple[int, ...], tuple[int, ...]]) -> bool:
        """Whether the scalar carve serves these voxels: few of them, and every voxel of the grid
        has a positive float width (then a region descent would reach exactly these voxels)."""
        count = 1
        for k_lo, k_hi in zip(*keys):
            count *= k_hi - k_lo + 1
        return count <= SMALL_KEY_BOX and min(self._grid.narrow_list) > 0.0

    def _key_box_region(self, lo: list[float], hi: list[float], keys: tuple[tuple[int, ...], tuple[int, ...]]) -> BoxRegion:
        """The box as a region, unbounded on the axes where it holds every voxel.

        Such an axis changes no answer (every voxel is inside on it, so is every cell), and a
        region that does not depend on it is tested once per cell of the other axes instead
        of once per block along it: a box over a whole periodic yaw costs what its x-y
        footprint does.
        """
        top = self._grid.cells - 1
        lo = [-np.inf if k_lo == 0 and k_hi == top else v for v, k_lo, k_hi in zip(lo, *keys)]
        hi = [np.inf if k_lo == 0 and k_hi == top else v for v, k_lo, k_hi in zip(hi, *keys)]
        return BoxRegion(np.array(lo), np.array(hi))

    def carve_box(self, lo: np.ndarray, hi: np.ndarray) -> int:
        """Remove every voxel lying entirely inside the closed box ``[lo, hi]``.

        A box that holds no whole voxel, one carved before (the same numbers, or the same
        voxels), and one whose voxels are all removed already return 0 in microseconds,
        without walking the tree, so a caller may carve what it hits on every hit.

        Parameters
        ----------
        lo, hi : (d,) array of float
            May reach outside the tree.  On periodic axes the box wraps: ``lo > hi`` or an
            interval crossing ``high`` continues from ``low``.  On other axes ``lo > hi`` is a
            ValueError.

        Returns
        -------
        int
            Number of voxels newly removed.
        """
        return self._apply_box(lo, hi, carve=True)

    def restore_box(self, lo: np.ndarray, hi: np.ndarray) -> int:
        """Make every voxel entirely inside ``[lo, hi]`` free again; returns how many were freed."""
        return self._apply_box(lo, hi, carve=False)

    def fill_enclosed(self, point: np.ndarray, max_voxels: int) -> int:
        """Remove the free component containing ``point`` if it has at most ``max_voxels`` voxels.

        Voxels are neighbours when they share a face (2*d neighbours, wrapping on periodic
        axes).  The flood fill stops as soon as the component grows beyond ``max_voxels`` and
        then changes nothing, so a leaky boundary cannot eat the free space; its cost is
        bounded by ``O(max_voxels * d * depth)``.

        Parameters
        ----------
        point : (d,) array of float
        max_voxels : int >= 0

        Returns
        -------
        int
            Voxels removed: the component size, or 0 if it was too big or ``point`` is not free.
        """
        codes = enclosed_component(self._grid, self._pool, point, max_voxels)
        if codes.size == 0:
            return 0
        return self._apply_codes(codes, carve=True)

    # ------------------------------------------------------------------ sampling
    def sample(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Points drawn independently and exactly uniformly from the free volume.

        Descends from the root choosing children in proportion to their free voxel counts
        (one integer rank per sample), then draws uniformly inside the voxel reached.

        Parameters
        ----------
        n : int >= 0
        rng : numpy.random.Generator

        Returns
        -------
        points : (n, d) float ndarray

        Raises
        ------
        NoFreeSpaceError
            If no voxel is free.
        """
        return sampling.sample(self._grid, self._pool, n, rng)

    def sample_near(
        self,
        center: np.ndarray,
        distance: float | np.ndarray,
        n: int,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """Points uniform over the free part of the box ``[center - distance, center + distance]``.

        On non-periodic axes the box is clipped to the tree; on periodic axes it wraps (and
        covers the whole axis once ``2 * distance`` reaches the period).  The neighbourhood is
        not voxel-aligned: partly covered free voxels count with the covered volume only, so
        the result is exactly uniform over (free voxels) intersected with the box.

        Parameters
        ----------
        center : (d,) array of float
        distance : float or (d,) array of float, > 0 (inf allowed)
        n : int >= 0
        rng : numpy.random.Generator

        Returns
        -------
        points : (n, d) float ndarray

        Raises
        ------
        NoFreeSpaceError
            If the neighbourhood holds no free volume.
        """
        return sampling.sample_near(self._grid, self._pool, center, distance, n, rng)

    def sampler(self, rng: np.random.Generator, batch_size: int = 1024) -> BufferedSampler:
        """A :class:`BufferedSampler` handing out one sample at a time from batches."""
        return BufferedSampler(self, rng, batch_size)

    # ------------------------------------------------------------------ invariants
    def check_invariants(self) -> None:
        """Verify the tree structure; raise AssertionError describing the first violation.

        Checks that every stored node is reachable exactly once from the root, that the free
        stacks hold exactly the unreachable rows, that every count (removed voxels, cumulative
        free voxels per child) equals a recount from the children, and that no stored node
        except the root is entirely free or entirely removed.
        """
        check_invariants(self._pool)

    # ------------------------------------------------------------------ persistence
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, SampleSpaceTree):
            return NotImplemented
        if (self.d, self.depth) != (other.d, other.depth):
            return False
        if not (np.array_equal(self.low, other.low) and np.array_equal(self.high, other.high)
                and np.array_equal(self.periodic, other.periodic)):
            return False
        return all(np.array_equal(a, b) for a, b in zip(persistence.canonical_tables(self._pool),
                                                         persistence.canonical_tables(other._pool)))

    __hash__ = None  # type: ignore[assignment]

    def save(self, path: str | os.PathLike, signature: str | None = None) -> None:
        """Write the tree atomically (temporary file in the same folder, fsync, rename).

        Parameters
        ----------
        path : path-like
        signature : str, optional
            Identity of the world / robot the tree belongs to (default: ``self.signature``);
            :meth:`load` can refuse a file whose signature differs.
        """
        signature = self.signature if signature is None else str(signature)
        persistence.save(self._grid, self._pool, path, signature)

    def to_bytes(self, signature: str | None = None) -> bytes:
        """The bytes :meth:`save` writes, for containers that hold several trees."""
        return persistence.encode(self._grid, self._pool, self.signature if signature is None else str(signature))

    @classmethod
    def from_bytes(cls, data: bytes, expected_signature: str | None = None,
                   where: str = "sample space tree") -> SampleSpaceTree:
        """Inverse of :meth:`to_bytes`, verified as :meth:`load` verifies a file; ``where``
        names the data in error messages."""
        grid, pool, signature = persistence.decode(data, expected_signature, where)
        tree = cls.__new__(cls)
        tree._attach(grid, pool, signature)
        return tree

    @classmethod
    def load(cls, path: str | os.PathLike, expected_signature: str | None = None) -> SampleSpaceTree:
        """Read a tree written by :meth:`save`, verifying everything.

        Parameters
        ----------
        path : path-like
        expected_signature : str, optional
            If given, a file with another signature is refused.

        Raises
        ------
        ValueError
            On a wrong magic, unknown version, truncation, checksum mismatch, inconsistent
            content or signature mismatch; the message says which.
        """
        grid, pool, signature = persistence.load(path, expected_signature)
        tree = cls.__new__(cls)
        tree._attach(grid, pool, signature)
        return tree

    def __repr__(self) -> str:
        return (
            f"SampleSpaceTree(d={self.d}, depth={self.depth}, low={self.low.tolist()}, "
            f"high={self.high.tolist()}, periodic={self.periodic.tolist()}, "
            f"free_fraction={self.free_fraction:.6g}, nodes={self.node_count})"
        )


def _remember(memo: OrderedDict[tuple, None], key: tuple) -> None:
    memo[key] = None
    if len(memo) > CARVED_BOX_MEMO:
        # The oldest goes; a plain dict's first item is found past the slots of those
        # deleted before it, an OrderedDict's in O(1).
        memo.popitem(last=False)
