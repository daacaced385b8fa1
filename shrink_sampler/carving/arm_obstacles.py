"""The boxes collisions have revealed, and the configurations that certainly put an arm link into one (pure numpy).

The ``arm`` carve rule's knowledge of the arm. Every collision report names the box that was
hit, whichever link hit it; in a static world that box is there for good. Rather than
certifying cells of configuration space around each hit (cells would have to be centimetres and
hundredths of a radian wide to certify, so they could learn only a sliver of volume), this rule
removes, for every box it knows, the box's *whole* arm obstacle region as far as
the certificate below reaches, and decides membership per configuration when a draw is
tested: the removed set is ``{q : some known box certifies q}``, over (base x, y, yaw,
shoulder, elbow, wrist pitch), for every wrist roll.

Soundness
---------
*Claim:* a configuration that :meth:`KnownArmObstacles.collides` reports puts the lower arm,
forearm or wrist link into a known box by more than the safety margin m, for every wrist
roll, so the checker reports a collision. For each link it tests, it computes the two ends
of the link's axis with :func:`axis_point_positions` (the closed form every arm certificate
uses, checked against the DH chain in ``tests/test_cell_kinematics.py``; each coordinate within
1e-10 m of the exact one) and turns them into the box's frame: ``a``, ``b``, each within
``2e-10`` m of the exact ends ``a*``, ``b*``. It clips the segment to the box shrunk by the
margin, ``|u_k| < h'_k = h_k - m`` (Liang and Barsky's slab method), takes the middle ``t`` of
the clipped interval as a candidate, and *verifies* it: the computed point ``s = a + t (b - a)``
must satisfy ``|s_k| < h'_k - 2e-9`` on all three axes (:data:`_END_SLACK`). The exact point
``s* = a* + t (b* - a*)`` is within ``2e-10`` of ``a + t (b - a)`` (a convex combination of the
ends' errors), which is within 1e-14 of the computed ``s``; so ``|s*_k| < h'_k``: ``s*`` lies
inside the box, more than ``m`` from its boundary. It lies on the link's axis
(``0 <= t <= 1``), which lies inside the link's solid cylinder, so the link overlaps the box
and moving it by less than ``m`` keeps that point inside: the penetration exceeds the margin
(5 mm by default, which covers bullet's rounded box edges, 0.4 mm at a corner, and its contact
tolerances). The wrist roll turns only the hand, which is not looked at. The clipping only
proposes; the verification decides, so the clipping's own rounding can cost a certificate but
never make a wrong one. Which boxes are tested decides only how much is removed: the boxes
come from the reports' footprints (pybullet's own collision shapes of what was hit), and the
pairs skipped are those whose footprint lies farther from the base's axis than the arm
reaches (no arm point can be in them).

Why per configuration rather than cells of a tree: one configuration against one box costs about
a microsecond in numpy batches, the removed set is exact (no cell has to fit
inside it), and it needs no memory beyond the boxes (``docs/performance.md`` has the
measurements).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.cell_kinematics import (
    ARM_AXIS_LINKS,
    CELL_DIMENSION,
    ROUNDING_SLACK,
    AxisPoints,
    axis_point_positions,
)
from shrink_sampler.tree.buffered_sampler import ChangeLog

__all__ = ["KnownArmObstacles", "ARM_REACH", "MAX_ARM_SAFETY_MARGIN", "box_frames"]

#: The longest horizontal distance from the base's axis (through the shoulder) to a point
#: of the lower arm, forearm or wrist link's axis.
ARM_REACH = sum(length for _, length in ARM_AXIS_LINKS)
#: The two ends of each link's axis, link by link.
LINK_ENDS = AxisPoints(tuple(link for link, _ in ARM_AXIS_LINKS for _ in range(2)),
                       np.repeat(np.arange(len(ARM_AXIS_LINKS)), 2), np.tile([0.0, 1.0], len(ARM_AXIS_LINKS)))
#: Configuration-box pairs certified at once (bounds the temporaries: about 1 kB a pair).
_PAIR_CHUNK = 16_384
#: How far inside the shrunk box a computed point must be: the ends' rounding (each within
#: 1e-10 m, :func:`axis_point_positions`), the frame change and the interpolation, with room.
_END_SLACK = 2 * ROUNDING_SLACK

#: Every arm certificate demands a depth below half a wall's thickness (walls are 0.1 m), or
#: no link could ever be certified inside one.
MAX_ARM_SAFETY_MARGIN = 0.05


def box_frames(footprints: list[ObstacleFootprint], margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres (s, 3), yaws (s,) and half extents shrunk by the margin (s, 3) of upright boxes."""
    centers = np.array([(f.center[0], f.center[1], 0.5 * (f.z_range[0] + f.z_range[1])) for f in footprints])
    yaws = np.array([f.yaw for f in footprints], dtype=float)
    halves = np.array([(f.half_extents[0], f.half_extents[1], 0.5 * (f.z_range[1] - f.z_range[0]))
                       for f in footprints]) - margin
    return centers, yaws, halves


class KnownArmObstacles:
    """Boxes learnt from collision reports; which configurations certainly collide through the arm.

    A region in the sense of the trees' membership tests (``is_free`` over the first six
    joints, ``mutation_count``, ``grow_count``), so the draws treat it like another tree.

    Parameters
    ----------
    safety_margin : float
        The depth inside a box the certificate demands (metres, below :data:`MAX_ARM_SAFETY_MARGIN`).
    footprints : dict of str to ObstacleFootprint, optional
        Boxes known already, by the name the reports give them (``"box:<index>"``).
    """

    def __init__(self, safety_margin: float, footprints: dict[str, ObstacleFootprint] | None = None) -> None:
        if not (0.0 <= safety_margin < MAX_ARM_SAFETY_MARGIN):
            raise ValueError(f"safety_margin must be in [0, {MAX_ARM_SAFETY_MARGIN}) m for arm certificates, "
                             f"got {safety_margin!r}")
        self.safety_margin = float(safety_margin)
        self.footprints: dict[str, ObstacleFootprint] = {}
        self.mutation_count = 0
        self.grow_count = 0  # grows when a world edit makes it forget boxes
        # Which base positions each new box can concern: buffered draws re-check only those.
        self.change_log = ChangeLog()
        self._index: _ReachIndex | None = None  # rebuilt lazily after boxes were added
        for name, footprint in (footprints or {}).items():
            self._add(name, footprint)

    @property
    def d(self) -> int:
        return CELL_DIMENSION

    def __len__(self) -> int:
        return len(self.footprints)

    def learn(self, reports: list[CollisionReport]) -> int:
        """Remember the box of every report that names one; returns how many were new."""
        new = 0
        for report in reports:
            if report.footprint is not None and not report.is_self_collision and report.obstacle not in self.footprints:
                self._add(report.obstacle, report.footprint)
                new += 1
        return new

    def _add(self, name: str, footprint: ObstacleFootprint) -> None:
        if not isinstance(footprint, ObstacleFootprint):
            raise ValueError(f"box {name!r} must be an ObstacleFootprint, got {type(footprint).__name__}")
        self.footprints[name] = footprint
        self._index = None
        self.mutation_count += 1
        # No arm axis point is farther than ARM_REACH from the base's axis, and no point of the
        # footprint farther than its half-diagonal from its centre.
        reach = ARM_REACH + math.hypot(*footprint.half_extents) + 1e-6
        center = np.asarray(footprint.center, dtype=float)
        self.change_log.record((center - reach, center + reach))  # over base x and y, the first columns

    def follow_renames(self, names: dict[str, str | None]) -> int:
        """Follow a world edit: rename known boxes (``"box:<old index>"`` to ``"box:<new index>"``),
        forgetting those mapped to None (removed or moved) and keeping unlisted ones; returns
        how many were forgotten. Forgetting only grows what is free (``grow_count``)."""
        kept, forgotten = {}, 0
        for name, footprint in self.footprints.items():
            new = names.get(name, name)
            if new is None:
                forgotten += 1
            else:
                kept[new] = footprint
        if forgotten or kept.keys() != self.footprints.keys():
            self.footprints = kept
            self._index = None  # the reach grid is rebuilt on the next query
            self.mutation_count += 1
            self.grow_count += 1 if forgotten else 0
        return forgotten

    def collides(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: configurations (n, >= 6) that certainly put an arm link into a known box.

        Only the first six columns are read (:data:`CELL_JOINT_NAMES` order); the wrist roll
        and anything after it never matter.
        """
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] < CELL_DIMENSION:
            raise ValueError(f"configurations must have shape (n, >= {CELL_DIMENSION}), got shape {q.shape}")
        hit = np.zeros(q.shape[0], dtype=bool)
        if not self.footprints or q.shape[0] == 0:
            return hit
        if self._index is None:
            self._index = _ReachIndex(list(self.footprints.values()), self.safety_margin)
        index = self._index
        rows, boxes = index.pairs(q)
        if rows.size == 0:
            return hit
        ends = axis_point_positions(q[:, :CELL_DIMENSION], LINK_ENDS)  # (n, 6, 3), world frame
        for start in range(0, rows.size, _PAIR_CHUNK):
            r, k = rows[start:start + _PAIR_CHUNK], boxes[start:start + _PAIR_CHUNK]
            center = index.centers[k]
            dx = ends[r, :, 0] - center[:, 0:1]  # (p, 6) each
            dy = ends[r, :, 1] - center[:, 1:2]
            c, s_ = index.cos[k][:, None], index.sin[k][:, None]
            local = (c * dx + s_ * dy, c * dy - s_ * dx, ends[r, :, 2] - center[:, 2:3])
            hit[r[_some_axis_inside(local, index.halves[k])]] = True
        return hit

    def is_free(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: not :meth:`collides` (the trees' membership test)."""
        return ~self.collides(q)

    # -- persistence ---------------------------------------------------------------------------

    def to_json(self) -> list[dict[str, Any]]:
        """The known boxes as JSON-ready records (floats round-trip exactly)."""
        return [{"name": name, "center": list(f.center), "half_extents": list(f.half_extents), "yaw": f.yaw,
                 "z_range": list(f.z_range)} for name, f in self.footprints.items()]

    @classmethod
    def from_json(cls, records: list[dict[str, Any]], safety_margin: float, where: str) -> KnownArmObstacles:
        """The inverse of :meth:`to_json`; ``where`` names the source in errors."""
        footprints = {}
        try:
            for record in records:
                numbers = [*record["center"], *record["half_extents"], record["yaw"], *record["z_range"]]
                if len(numbers) != 7 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in numbers):
                    raise ValueError(f"box {record.get('name')!r} has malformed numbers {numbers!r}")
                footprints[str(record["name"])] = ObstacleFootprint(
                    center=(float(numbers[0]), float(numbers[1])), half_extents=(float(numbers[2]), float(numbers[3])),
                    yaw=float(numbers[4]), z_range=(float(numbers[5]), float(numbers[6])))
        except (KeyError, TypeError, ValueError) as error:
            raise ValueError(f"{where} has malformed known boxes: {error}") from None
        return cls(safety_margin, footprints)


class _ReachIndex:
    """The known boxes in arrays, and a floor grid saying which boxes each cell's bases may reach.

    A cell lists a box when the footprint lies within ``ARM_REACH`` plus the cell's
    half-diagonal of the cell's centre, so every box within reach of a base in the cell is
    listed (a base outside the grid reaches none).
    """

    CELL = 0.25  # metres

    def __init__(self, footprints: list[ObstacleFootprint], margin: float) -> None:
        self.centers, yaws, self.halves = box_frames(footprints, margin)
        self.cos, self.sin = np.cos(yaws), np.sin(yaws)
        half_xy = np.array([f.half_extents for f in footprints], dtype=float)
        reach = np.hypot(half_xy[:, 0], half_xy[:, 1]) + ARM_REACH
        self.low = (self.centers[:, :2] - reach[:, None]).min(axis=0)
        high = (self.centers[:, :2] + reach[:, None]).max(axis=0)
        self.shape = np.maximum(np.ceil((high - self.low) / self.CELL).astype(np.int64), 1)
        ix, iy = np.meshgrid(np.arange(self.shape[0]), np.arange(self.shape[1]), indexing="ij")
        cell_centers = self.low + (np.stack([ix.ravel(), iy.ravel()], axis=1) + 0.5) * self.CELL  # (cells, 2)
        dx = cell_centers[:, None, 0] - self.centers[None, :, 0]
        dy = cell_centers[:, None, 1] - self.centers[None, :, 1]
        out_x = np.maximum(np.abs(self.cos * dx + self.sin * dy) - half_xy[:, 0], 0.0)
        out_y = np.maximum(np.abs(self.cos * dy - self.sin * dx) - half_xy[:, 1], 0.0)
        listed = np.hypot(out_x, out_y) < ARM_REACH + self.CELL / math.sqrt(2.0) + 1e-9
        self.counts = listed.sum(axis=1)
        self.starts = np.cumsum(self.counts) - self.counts
        self.boxes = np.nonzero(listed)[1]  # row-major: each cell's boxes in turn

    def pairs(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, boxes): every configuration of q (n, >= 2) with every box its base may reach."""
        cell = np.floor((q[:, :2] - self.low) / self.CELL).astype(np.int64)
        inside = ((cell >= 0) & (cell < self.shape)).all(axis=1)
        flat = np.where(inside, cell[:, 0] * self.shape[1] + cell[:, 1], 0)
        counts = np.where(inside, self.counts[flat], 0)
        rows = np.repeat(np.arange(q.shape[0]), counts)
        first = np.repeat(self.starts[flat] - (np.cumsum(counts) - counts), counts)
        return rows, self.boxes[first + np.arange(rows.size)]


def _some_axis_inside(ends: tuple[np.ndarray, np.ndarray, np.ndarray], half: np.ndarray) -> np.ndarray:
    """(p,) bool: some link's axis has a verified point inside its box (module docstring).

    ``ends``: the box-frame x, y, z (p, 2 * links) of the link ends (:data:`LINK_ENDS` order)
    of each pair; ``half`` (p, 3): the box's half extents less the margin. One coordinate at a
    time, as (p, links) arrays: numpy reduces tiny trailing axes slowly.
    """
    starts = [e[:, 0::2] for e in ends]
    steps = [e[:, 1::2] - a for e, a in zip(ends, starts)]
    enter = np.zeros(starts[0].shape)
    leave = np.ones(starts[0].shape)
    possible = np.ones(starts[0].shape, dtype=bool)
    for a, d, h in zip(starts, steps, half.T):
        h = h[:, None]
        parallel = d == 0.0
        inverse = 1.0 / np.where(parallel, 1.0, d)
        t1, t2 = (-h - a) * inverse, (h - a) * inverse
        np.maximum(enter, np.where(parallel, -np.inf, np.minimum(t1, t2)), out=enter)
        np.minimum(leave, np.where(parallel, np.inf, np.maximum(t1, t2)), out=leave)
        possible &= ~parallel | (np.abs(a) < h)  # a segment parallel to a slab lies in it or not at all
    verified = possible & (enter < leave)
    t = 0.5 * (enter + leave)
    for a, d, h in zip(starts, steps, half.T):
        verified &= np.abs(a + t * d) < h[:, None] - _END_SLACK
    return verified.any(axis=1)
