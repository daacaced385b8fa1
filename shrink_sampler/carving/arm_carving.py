"""From arm collisions to carved cells of arm trees (pure numpy: no ompl, no pybullet).

The lower arm, forearm and wrist link depend on six joints, :data:`CELL_JOINT_NAMES`
(base x, y, yaw, shoulder, elbow, wrist pitch); the wrist roll turns only the hand. Each link
depends on a prefix of them (:data:`JOINTS_MOVING`): the lower arm on the first four, the
forearm on five, the wrist link on all six. The ``arm-cells`` carve rule keeps *arm trees*, each a
:class:`SampleSpaceTree` over the first ``d`` of these joints (yaw periodic), and removes
from each cells that certainly collide for every value of the joints it does not span (the
wrist roll always). A link's collisions are learnt in the smallest tree whose joints move it
(:func:`arm_tree_links`), so the lower arm's in four dimensions, where a cell that certifies
holds real volume. The base's collisions go on being carved in the planar base tree
(:mod:`shrink_sampler.carving.base_carving`), never extruded into these.

Why this method (rather than interval arithmetic on the DH matrices): the arm is a planar
chain in a plane the shoulder tilts (:mod:`shrink_sampler.robot.cell_kinematics`), so a
second-order Taylor form with exact Jacobians at the cell's centre gives enclosures that
shrink quadratically to the linearisation (about 0.9 of the radius is reached by some corner
in the tests), where naive interval products of rotation matrices grow with the wrapping
effect. Boxes need no distance computation: a crossing witness uses only comparisons.

Soundness
---------
**Certificate.** Let ``B`` be an upright box (half extents ``h``), ``m`` the safety margin
and ``h' = h - m`` (if some ``h'_l <= 0`` nothing below can hold), and let
:func:`~shrink_sampler.robot.cell_kinematics.cell_point_bounds` give, for a cell ``C``,
intervals ``[c - r, c + r]`` that hold every sample point of the links' axes, in ``B``'s
frame, for every configuration in ``C`` with any value of the joints it leaves free (its
module proves they do). For one link, one box axis ``k`` and a point ``i`` of that link let

- ``low_i = min(h'_l - |c_il| - r_il for l != k, h'_k - c_ik - r_ik)`` and
- ``high_i = min(h'_l - |c_il| - r_il for l != k, h'_k + c_ik - r_ik)``.

``C`` is *certified* when, for some link and axis ``k``, ``max_i low_i > 0`` and
``max_j high_j > 0`` (:func:`box_crossing_score` is the largest ``min(max low, max high)``).

*Claim: every configuration of a certified cell puts that link into the box by a depth of
more than m.* Fix ``q`` in ``C`` and the points ``i``, ``j`` (maybe equal) with
``low_i > 0``, ``high_j > 0``. At ``q`` both points lie in their intervals, so both lie in the
prism ``P_k = {u : |u_l| < h'_l for l != k}``, with ``u_k(p_i) < h'_k`` and
``u_k(p_j) > -h'_k``. The segment from ``p_i`` to ``p_j`` is part of the link's axis and lies
in the convex ``P_k``. Along it ``u_k`` runs continuously from ``u_k(p_i)`` to ``u_k(p_j)``:
if ``u_k(p_i) > -h'_k``, ``p_i`` itself has ``|u_k| < h'_k``; else, if ``u_k(p_j) < h'_k``, so
does ``p_j``; otherwise ``u_k`` goes from at most ``-h'_k`` to at least ``h'_k`` and passes 0.
So a point ``s`` of the axis has ``|u_l(s)| < h'_l`` on all three axes: it lies inside ``B``,
more than ``m`` from its boundary. The axis lies inside the link's solid cylinder, so the
link overlaps ``B``, and moving the link by less than ``m`` keeps ``s`` inside ``B``: the
penetration depth exceeds ``m`` and the signed distance the collision checker reports is
negative. The margin (default 5 mm, as for the base) covers bullet's rounded box edges
(measured: 0.4 mm at a corner) and its contact tolerances. A point inside the box
(``i = j``) and an axis crossing a thin wall (``p_i`` and ``p_j`` on either side of it) are
both cases of the claim; since any two points of a link span part of its axis, short
sub-segments certify lintels that whole links only graze.

**Carving.** The search tests cells that are aligned with the tree (a level-``L`` cell is a
node's box at level ``L``, spanning the voxels of its keys exactly as the tree computes
them) and carves the certified ones, voxel by voxel or through :class:`CertifiedCells`, whose
``contains`` is True only for a box inside a certified cell (decided on integer keys). The
tree removes only voxels entirely inside a region, so every removed voxel lies in a
certified cell: **a configuration whose first d coordinates lie in a removed voxel of a
d-joint arm tree collides, whatever its other joints.** Soundness depends on nothing else:
which cells are tried, in which order and how many only decide how much is learnt.

Learning from one collision (:meth:`ArmCarver.carve`)
-----------------------------------------------------
Coarse first, finer where the certificate fails, within a budget of cells tested: the first
wave tests the ``2**d`` cells of level ``depth - levels + 1`` around the grid vertex nearest
the colliding configuration; each further wave splits, one level finer, the uncertified
cells of the previous wave with the best :func:`box_crossing_score` (the closest to
certified) into their ``2**d`` children, as many as the budget leaves for the wave. Reports
queue up and are searched together, ``batch`` at a time, so that numpy works on long arrays;
a report whose configuration already lies in carved space is skipped (it can teach only what
is known).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.cell_kinematics import (
    AXIS_POINTS,
    CELL_DIMENSION,
    CELL_JOINT_NAMES,
    cell_point_bounds,
)
from shrink_sampler.robot.model import ARM_JOINT_INDICES, ARM_JOINT_LIMITS, link_group
from shrink_sampler.tree.regions import Region
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = [
    "ArmCarvingOptions",
    "ArmCarvingStatistics",
    "ArmCarver",
    "CertifiedCells",
    "box_crossing_score",
    "MIN_ARM_TREE_DIMENSION",
    "MAX_ARM_TREE_DEPTH",
    "MAX_ARM_SAFETY_MARGIN",
    "JOINTS_MOVING",
    "arm_tree_links",
]

#: How many of the cell joints (from the first) move each arm link's axis.
JOINTS_MOVING: dict[str, int] = {"lower_arm_link": 4, "forearm_link": 5, "wrist_link": 6}
#: The lower arm, the first arm link, moves with the first four cell joints.
MIN_ARM_TREE_DIMENSION = min(JOINTS_MOVING.values())
#: Every arm certificate demands a depth below half a wall's thickness (walls are 0.1 m), or
#: no link could ever be certified inside one.
MAX_ARM_SAFETY_MARGIN = 0.05
#: Keys of up to 10 bits per axis pack into one int64 (:class:`CertifiedCells`).
MAX_ARM_TREE_DEPTH = 10


def _corner_offsets(d: int) -> np.ndarray:
    """Every offset in {0, 1}**d, (2**d, d): a cell's children, or the cells around a vertex."""
    return ((np.arange(1 << d)[:, None] >> np.arange(d)) & 1).astype(np.int64)


@dataclass(frozen=True)
class ArmCarvingOptions:
    """One arm tree and how arm collisions are searched in it.

    Attributes
    ----------
    dimension : int
        The tree spans the first ``dimension`` of :data:`CELL_JOINT_NAMES`; it learns the
        collisions of the links those joints move (:data:`JOINTS_MOVING`) and that no smaller
        tree of the knowledge learns.
    depth : int
        Tree depth: ``2**depth`` voxels per axis (at most :data:`MAX_ARM_TREE_DEPTH`).
    budget : int
        Cells tested per collision searched, beyond the first wave's ``2**dimension``.
    levels : int
        Tree levels a search spans, the finest being ``depth`` (at most ``depth``).
    batch : int
        Collisions queued before they are searched together (1: at once).
    """

    dimension: int
    depth: int
    budget: int
    levels: int
    batch: int = 32

    def __post_init__(self) -> None:
        for name, least, most in (("dimension", MIN_ARM_TREE_DIMENSION, CELL_DIMENSION),
                                  ("depth", 1, MAX_ARM_TREE_DEPTH), ("budget", 0, None), ("levels", 1, self.depth),
                                  ("batch", 1, None)):
            value = getattr(self, name)
            if (isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least
                    or (most is not None and isinstance(most, int) and value > most)):
                bounds = f">= {least}" if most is None else f"in [{least}, {most}]"
                raise ValueError(f"arm tree {name} must be an integer {bounds}, got {value!r}")

    @property
    def joints(self) -> tuple[str, ...]:
        """The joints (``JOINT_NAMES``) the tree's axes are, in order."""
        return CELL_JOINT_NAMES[: self.dimension]


@dataclass
class ArmCarvingStatistics:
    """Running totals of one :class:`ArmCarver`."""

    reports: int = 0
    skipped: int = 0
    searches: int = 0
    cells_tested: int = 0
    cells_certified: int = 0
    voxels_removed: int = 0

    def copy(self) -> "ArmCarvingStatistics":
        return ArmCarvingStatistics(self.reports, self.skipped, self.searches, self.cells_tested,
                                    self.cells_certified, self.voxels_removed)


def box_crossing_score(center: np.ndarray, radius: np.ndarray, half_extents: np.ndarray,
                       link_starts: np.ndarray) -> np.ndarray:
    """The certificate of the module docstring for each cell: certified where the score is > 0.

    Parameters
    ----------
    center, radius : (3, m, n) float arrays
        Enclosures of the axis points in the box's frame (``cell_point_bounds``).
    half_extents : (3,) or (3, n) float array
        The box's half extents minus the safety margin (``h'``; where one is not positive,
        nothing certifies).
    link_starts : (links,) int array
        Index of each link's first point along axis 1 (points grouped link by link).

    Returns
    -------
    (n,) float array
        ``max over links and axes k of min(max_i low_i, max_j high_j)``; higher is closer to
        (or deeper inside) certainty.
    """
    h = np.asarray(half_extents, dtype=float).reshape(3, 1, -1)
    slack = h - np.abs(center) - radius  # (3, m, n): > 0 where the interval is inside the slab
    score = np.full(center.shape[2], -np.inf)
    for k in range(3):
        l1, l2 = [a for a in range(3) if a != k]
        prism = np.minimum(slack[l1], slack[l2])
        low = np.minimum(prism, h[k] - center[k] - radius[k])
        high = np.minimum(prism, h[k] + center[k] - radius[k])
        best_low = np.maximum.reduceat(low, link_starts, axis=0)  # (links, n)
        best_high = np.maximum.reduceat(high, link_starts, axis=0)
        score = np.maximum(score, np.minimum(best_low, best_high).max(axis=0))
    return score


class CertifiedCells(Region):
    """The union of tree-aligned cells, each given by its level and integer key.

    ``contains`` is True exactly for the tree's own node and voxel boxes that lie inside one
    of the cells, decided on integer keys recovered from the box corners (which the tree
    computes as ``low + k * voxel_size``, so rounding recovers ``k`` exactly).

    Parameters
    ----------
    tree : SampleSpaceTree
        The tree the boxes come from.
    levels : (c,) int array
        Level of each cell (``depth``: a single voxel).
    keys : (c, d) int array
        Key of each cell at its level, in ``[0, 2**level)``.
    """

    def __init__(self, tree: SampleSpaceTree, levels: np.ndarray, keys: np.ndarray) -> None:
        if tree.depth > MAX_ARM_TREE_DEPTH:
            raise ValueError(f"cells of a tree of depth {tree.depth} do not pack into int64 keys "
                             f"(at most depth {MAX_ARM_TREE_DEPTH})")
        self._low = np.asarray(tree.low, dtype=float)
        self._voxel = np.asarray(tree.voxel_size, dtype=float)
        self._depth = int(tree.depth)
        self._d = int(tree.d)
        levels = np.asarray(levels, dtype=np.int64).reshape(-1)
        keys = np.asarray(keys, dtype=np.int64).reshape(-1, self._d)
        if levels.size != keys.shape[0]:
            raise ValueError(f"{levels.size} levels for {keys.shape[0]} keys")
        if levels.size and (levels.min() < 0 or levels.max() > self._depth):
            raise ValueError(f"cell levels must lie in [0, {self._depth}], got {levels.min()}..{levels.max()}")
        if keys.size and ((keys < 0).any() or (keys >= (1 << levels)[:, None]).any()):
            raise ValueError("cell keys must lie in [0, 2**level) on every axis")
        self._cells = {int(level): keys[levels == level] for level in np.unique(levels)}
        self._codes: dict[tuple[int, int], np.ndarray] = {}
        full = np.concatenate([(keys << (self._depth - levels)[:, None]),
                               ((keys + 1) << (self._depth - levels)[:, None])]) if keys.size else None
        self._bounds = None
        if full is not None:
            first, last = full[: keys.shape[0]].min(axis=0), full[keys.shape[0]:].max(axis=0)
            self._bounds = (self._low + first * self._voxel, self._low + last * self._voxel)

    @property
    def axes(self) -> tuple[int, ...]:
        return tuple(range(self._d))

    def bounds(self) -> tuple[np.ndarray, np.ndarray] | None:
        return self._bounds

    def _pack(self, keys: np.ndarray) -> np.ndarray:
        """One int64 per key row (``depth`` <= 10 bits per axis)."""
        code = keys[:, 0].copy()
        for a in range(1, self._d):
            code |= keys[:, a] << (10 * a)
        return code

    def _codes_at(self, cell_level: int, box_level: int) -> np.ndarray:
        """Sorted packed keys at ``box_level`` of the cells of ``cell_level`` (their ancestors when
        ``box_level`` is coarser)."""
        cached = self._codes.get((cell_level, box_level))
        if cached is None:
            keys = self._cells[cell_level] >> max(cell_level - box_level, 0)
            cached = self._codes[(cell_level, box_level)] = np.unique(self._pack(keys))
        return cached

    @staticmethod
    def _member(codes: np.ndarray, sorted_codes: np.ndarray) -> np.ndarray:
        at = np.minimum(np.searchsorted(sorted_codes, codes), sorted_codes.size - 1)
        return sorted_codes[at] == codes

    def classify(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        n = lo.shape[0]
        status = np.zeros(n, dtype=np.int8)
        if not self._cells or n == 0:
            return status
        origin = np.rint((lo - self._low) / self._voxel).astype(np.int64)  # voxel keys of the low corners
        width = np.rint((hi[:, 0] - lo[:, 0]) / self._voxel[0]).astype(np.int64)
        box_level = self._depth - np.round(np.log2(np.maximum(width, 1))).astype(np.int64)
        for level in np.unique(box_level).tolist():
            rows = np.flatnonzero(box_level == level)
            keys = origin[rows] >> (self._depth - level)
            inside = touching = None
            for cell_level in self._cells:
                if cell_level <= level:  # the box is the cell or lies in it?
                    hit = self._member(self._pack(keys >> (level - cell_level)), self._codes_at(cell_level, cell_level))
                    inside = hit if inside is None else inside | hit
                else:  # a finer cell may lie in the box
                    hit = self._member(self._pack(keys), self._codes_at(cell_level, level))
                    touching = hit if touching is None else touching | hit
            answer = np.zeros(keys.shape[0], dtype=np.int8)
            if touching is not None:
                answer[touching] = 1
            if inside is not None:
                answer[inside] = 2
            status[rows] = answer
        return status

    def contains(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return self.classify(lo, hi) == 2

    def intersects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        return self.classify(lo, hi) >= 1


@dataclass
class _Wave:
    """The cells one wave of the search tests: their level, keys and the search each serves."""

    level: int
    keys: np.ndarray
    owner: np.ndarray


class ArmCarver:
    """Carves the cells that arm collisions certify into a tree over the first joints of a cell.

    Parameters
    ----------
    tree : SampleSpaceTree
        Over the first ``tree.d`` joints of :data:`CELL_JOINT_NAMES` (axis ``a`` is ``q[a]``),
        ``MIN_ARM_TREE_DIMENSION <= tree.d <= 6``. A cell of a tree over fewer than six joints
        stands for all values of the others (within their limits): the lower arm depends on
        (x, y, yaw, shoulder) only, so a four-joint tree learns its collisions in four
        dimensions, while the forearm and wrist link certify there only where every elbow
        and wrist pitch collides.
    links : tuple of str
        The arm links whose collisions this tree learns (others' reports are ignored); its
        certificates use the axis points of these links only.
    options : ArmCarvingOptions
        Must describe ``tree`` (dimension, depth).
    safety_margin : float
        Metres of depth inside a box that a certificate demands (m in the module docstring).
    """

    def __init__(self, tree: SampleSpaceTree, links: tuple[str, ...], options: ArmCarvingOptions,
                 safety_margin: float = 0.005) -> None:
        if (tree.d, tree.depth) != (options.dimension, options.depth):
            raise ValueError(f"the tree has {tree.d} axes and depth {tree.depth}, the options say "
                             f"{options.dimension} and {options.depth}")
        if not (0.0 <= safety_margin < MAX_ARM_SAFETY_MARGIN):
            raise ValueError(f"safety_margin must lie in [0, {MAX_ARM_SAFETY_MARGIN}) m (walls are 0.1 m thick), "
                             f"got {safety_margin}")
        for link in links:
            if link_group(link) != "arm" or JOINTS_MOVING[link] > tree.d:
                raise ValueError(f"a tree over {', '.join(CELL_JOINT_NAMES[:tree.d])} cannot learn {link!r} "
                                 f"(arm links and the joints that move them: {JOINTS_MOVING})")
        self.tree = tree
        self.links = tuple(links)
        self.options = options
        self.safety_margin = float(safety_margin)
        self.points = AXIS_POINTS.of_links(*links)
        self.statistics = ArmCarvingStatistics()
        self._link_starts = self.points.link_starts
        self._offsets = _corner_offsets(tree.d)
        # The joints a cell of this tree leaves free (arm joints: d >= 4) span their limits.
        free = ARM_JOINT_LIMITS[[ARM_JOINT_INDICES.index(j) for j in range(tree.d, CELL_DIMENSION)]]
        self._free_low, self._free_high = free[:, 0], free[:, 1]
        self._pending: list[tuple[np.ndarray, ObstacleFootprint]] = []

    @property
    def pending(self) -> int:
        """Collisions queued and not searched yet."""
        return len(self._pending)

    def carve(self, reports: list[CollisionReport]) -> int:
        """Queue the arm-link collisions with world boxes among ``reports`` (those of one
        configuration); searches the queue once it holds ``batch``. Returns voxels removed."""
        seen: set[str] = set()
        for report in reports:
            if report.is_self_collision or report.footprint is None or report.robot_link not in self.links:
                continue
            self.statistics.reports += 1
            if report.obstacle in seen:  # several links in one box: one search
                continue
            seen.add(report.obstacle)
            self._pending.append((np.asarray(report.configuration, dtype=float)[: self.tree.d], report.footprint))
        if len(self._pending) >= self.options.batch:
            return self.flush()
        return 0

    def flush(self) -> int:
        """Search every queued collision now and carve what is certified; returns voxels removed."""
        if not self._pending:
            return 0
        pending, self._pending = self._pending, []
        configurations = np.array([q for q, _ in pending])
        tree = self.tree
        # A collision listener must not raise: configurations beyond the tree (which a planner
        # over the same bounds never checks) are skipped like those already carved.
        inside = (((configurations >= tree.low) & (configurations <= tree.high)) | tree.periodic).all(axis=1)
        inside &= np.isfinite(configurations).all(axis=1)
        new = inside.copy()
        new[inside] = tree.is_free(configurations[inside])
        self.statistics.skipped += int((~new).sum())
        pending = [item for item, keep in zip(pending, new) if keep]
        if not pending:
            return 0
        self.statistics.searches += len(pending)
        levels, keys = self._search(np.array([q for q, _ in pending]), [f for _, f in pending])
        if levels.size == 0:
            return 0
        return self.carve_cells(levels, keys)

    def carve_cells(self, levels: np.ndarray, keys: np.ndarray) -> int:
        """Carve tree-aligned cells (levels (c,), keys (c, d)); returns voxels newly removed.

        :meth:`flush` carves what it certified through here; anything else passed here must
        be known to collide (tests use it to set up trees). Single voxels are carved as such,
        which costs far less than a region descent to scattered voxels; coarser cells as one
        :class:`CertifiedCells` region.
        """
        levels = np.asarray(levels, dtype=np.int64)
        keys = np.asarray(keys, dtype=np.int64).reshape(-1, self.tree.d)
        voxels = levels == self.tree.depth
        removed = self.tree.carve_voxels(keys[voxels])
        if not voxels.all():
            removed += self.tree.carve_region(CertifiedCells(self.tree, levels[~voxels], keys[~voxels]))
        self.statistics.voxels_removed += removed
        return removed

    def certify(self, lo: np.ndarray, hi: np.ndarray, footprint: ObstacleFootprint, *,
                optimistic: bool = False) -> np.ndarray:
        """The certificate's score (n,) of cells ``lo``, ``hi`` (n, d) against one box; > 0: certified.

        ``optimistic`` counts the enclosures' radii in the cell's favour instead: a score that
        every certified sub-cell's needs to be positive (for pruning searches).
        """
        lo, hi = np.atleast_2d(lo), np.atleast_2d(hi)
        center, yaw, half = box_frames([footprint], self.safety_margin)
        every = [0] * lo.shape[0]
        return self._scores(lo, hi, center[every], yaw[every], half[every], -1.0 if optimistic else 1.0)

    # -- the search ----------------------------------------------------------------------------

    def _scores(self, lo: np.ndarray, hi: np.ndarray, centers: np.ndarray, yaws: np.ndarray,
                halves: np.ndarray, radius_sign: float = 1.0) -> np.ndarray:
        n = lo.shape[0]
        if self.tree.d < CELL_DIMENSION:
            lo = np.hstack([lo, np.broadcast_to(self._free_low, (n, self._free_low.size))])
            hi = np.hstack([hi, np.broadcast_to(self._free_high, (n, self._free_high.size))])
        center, radius = cell_point_bounds(lo, hi, centers, yaws, self.points)
        if radius_sign < 0:
            radius = -radius
        return box_crossing_score(center, radius, halves.T, self._link_starts)

    def _cell_bounds(self, level: int, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Float corners of level-``level`` cells: the low corner of their first voxel and
        the high corner of their last, as the tree computes voxels."""
        shift = self.tree.depth - level
        lo, _ = self.tree.voxel_bounds(keys << shift)
        _, hi = self.tree.voxel_bounds(((keys + 1) << shift) - 1)
        return lo, hi

    def _search(self, configurations: np.ndarray, footprints: list[ObstacleFootprint]) -> tuple[np.ndarray, np.ndarray]:
        """Certified cells around each configuration (s, d), each against its own box."""
        tree, options, d = self.tree, self.options, self.tree.d
        s = configurations.shape[0]
        centers, yaws, halves = box_frames(footprints, self.safety_margin)
        first_level = max(tree.depth - options.levels + 1, 1)
        cells = 1 << first_level
        # The 2**d cells around the level's grid vertex nearest each configuration.
        vertex = np.rint((configurations - tree.low) / (tree.high - tree.low) * cells).astype(np.int64)
        keys = (vertex[:, None, :] - 1 + self._offsets[None, :, :]).reshape(-1, d)
        owner = np.repeat(np.arange(s), self._offsets.shape[0])
        wave = self._inside_tree(_Wave(first_level, keys, owner), cells)
        found_levels, found_keys = [], []
        left = np.full(s, options.budget + self._offsets.shape[0], dtype=np.int64)
        while wave.keys.shape[0]:
            lo, hi = self._cell_bounds(wave.level, wave.keys)
            score = self._scores(lo, hi, centers[wave.owner], yaws[wave.owner], halves[wave.owner])
            self.statistics.cells_tested += wave.keys.shape[0]
            np.subtract.at(left, wave.owner, 1)
            good = score > 0
            self.statistics.cells_certified += int(good.sum())
            found_levels.append(np.full(int(good.sum()), wave.level, dtype=np.int64))
            found_keys.append(wave.keys[good])
            if wave.level >= tree.depth:
                break
            wave = self._next_wave(wave, score, good, left, tree.depth - wave.level)
        return np.concatenate(found_levels), np.concatenate(found_keys)

    def _next_wave(self, wave: _Wave, score: np.ndarray, good: np.ndarray, left: np.ndarray,
                   waves_left: int) -> _Wave:
        """Children of the best uncertified cells of each search, within its share of the budget."""
        children = self._offsets.shape[0]
        splits = (left // waves_left) // children  # cells split per search in this wave
        candidates = np.flatnonzero(~good)
        # Best score first within each search; keep the first `splits[owner]` of each.
        order = candidates[np.lexsort((-score[candidates], wave.owner[candidates]))]
        owner = wave.owner[order]
        rank = np.arange(order.size) - np.searchsorted(owner, owner)
        chosen = order[rank < splits[owner]]
        keys = ((wave.keys[chosen] << 1)[:, None, :] + self._offsets[None, :, :]).reshape(-1, self.tree.d)
        return _Wave(wave.level + 1, keys, np.repeat(wave.owner[chosen], children))

    def _inside_tree(self, wave: _Wave, cells: int) -> _Wave:
        """Wrap keys on periodic axes and drop cells outside the tree on the others."""
        keys = wave.keys.copy()
        keys[:, self.tree.periodic] %= cells
        inside = ((keys >= 0) & (keys < cells)).all(axis=1)
        return _Wave(wave.level, keys[inside], wave.owner[inside])


def box_frames(footprints: list[ObstacleFootprint], margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (s, 3), yaws (s,) and half extents shrunk by the margin (s, 3) of upright boxes."""
    centers = np.array([(f.center[0], f.center[1], 0.5 * (f.z_range[0] + f.z_range[1])) for f in footprints])
    yaws = np.array([f.yaw for f in footprints], dtype=float)
    halves = np.array([(f.half_extents[0], f.half_extents[1], 0.5 * (f.z_range[1] - f.z_range[0]))
                       for f in footprints]) - margin
    return centers, yaws, halves


def arm_tree_links(dimensions: tuple[int, ...]) -> list[tuple[str, ...]]:
    """Which arm links each tree learns: a link goes to the smallest tree whose joints move it.

    Parameters
    ----------
    dimensions : tuple of int
        The trees' dimensions, distinct.

    Returns
    -------
    list of tuple of str
        Per tree, in the order given, its links (maybe none); a link no tree spans is left out.
    """
    if len(set(dimensions)) != len(dimensions):
        raise ValueError(f"arm trees must have distinct dimensions, got {list(dimensions)}")
    links: list[list[str]] = [[] for _ in dimensions]
    for link, needed in JOINTS_MOVING.items():
        fitting = [k for k, d in enumerate(dimensions) if d >= needed]
        if fitting:
            links[min(fitting, key=lambda k: dimensions[k])].append(link)
    return [tuple(group) for group in links]
