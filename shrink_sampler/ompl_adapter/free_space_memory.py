"""Clearance certificates kept by place: a measured configuration's clearances bound those around it.

The certified walk (:mod:`~shrink_sampler.ompl_adapter.certified_walk`) measures, at a
configuration q', each robot link's clearance D_L to the world and each self pair's D_P. The
same lever-arm bound that turns a clearance into a stretch of motion turns it into a ball of
configurations: going from q' to any q joint by joint moves no point of link L by more than

    B_L(q, q') = hypot(dx, dy) + sum_i lever[L, i] |q_i - q'_i|

(the sum over the values other than a planar base's x and y; angles the short way round;
proof in :mod:`~shrink_sampler.robot.lever_arms`, and for any URDF in
:mod:`~shrink_sampler.robot.kinematic_chain`), and the two links of a pair come closer by at most
``B_P`` with the pair's lever arms (a joint moving both moves them rigidly: lever 0; a planar
slide moves both alike: no hypot term). So at q link L is at least ``D_L - B_L(q, q')`` from
every box and pair P at least ``D_P - B_P(q, q')`` apart, up to the tolerance of the one
pybullet measurement at q' (the walk's margin covers it, as for its own certificates; the bound
adds no measurement, so no tolerance accumulates). A measured value with cap c is a lower
bound of the true clearance whatever c, so the cap does not enter the bound.

Each bound is one entity's lower bound from one certificate; the best of several certificates,
entity by entity, is again a lower bound. :meth:`FreeSpaceMemory.bounds` returns those best
bounds at q, which the walk uses as it would use a measurement (a link or pair with a bound at
least the cap it would have asked pybullet for needs no query).

Where certificates are kept: a hash grid on the planar base's (x, y) (one bucket for a robot
without one), ``per_cell`` certificates per cell in a ring (the oldest out first), as numpy
arrays, so a lookup is a handful of numpy calls over at most ``per_cell`` rows. The base stays
on the floor, so the memory holds at most ``per_cell`` times the cells the floor covers (the
rooms' 10 x 6 m floor, 0.5 m cells, 16 per cell: 3,840 certificates, about 0.5 MB). A certificate
is looked up only from its own cell: which certificates are looked at decides how often a
bound helps, never whether it holds.

World edits: a box added (or moved to) within ``radius`` of a floor point can shrink the
clearances at q' only if q''s base stands within ``radius`` plus q''s largest link clearance
of it (elsewhere every link is farther than its clearance from the box); those certificates
are dropped by :meth:`FreeSpaceMemory.forget_near`. Removing a box only grows clearances: the
kept values stay lower bounds.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shrink_sampler.errors import ConfigurationError

__all__ = ["FreeSpaceMemory"]

_TURN = 2.0 * math.pi


class _Cell:
    """``size`` certificates in a ring: configurations (k, n), clearances (k, E), -inf where empty."""

    __slots__ = ("configurations", "clearances", "count", "next", "best")

    def __init__(self, size: int, dimension: int, entities: int) -> None:
        self.configurations = np.zeros((size, dimension))
        self.clearances = np.full((size, entities), -math.inf)
        self.count = 0
        self.next = 0
        #: Per entity, the largest clearance ever kept here: no bound from this cell exceeds it.
        self.best = [-math.inf] * entities


class FreeSpaceMemory:
    """Clearance certificates of measured configurations, by place (module docstring).

    Parameters
    ----------
    link_levers : (L, n) array
        Per link, per configuration value: metres one unit of the value moves any point of the link.
    pair_levers : (P, n) array
        The same for the relative motion of each self pair.
    periodic : (n,) bool array
        Values compared the short way round (SO(2) angles).
    translation : (int, int) or None
        A planar base's x and y (their lever arm columns equal in every row): the grid's axes.
    cell : float
        Grid cell side, metres (> 0).
    per_cell : int
        Certificates kept per cell (>= 1).
    """

    def __init__(self, link_levers: np.ndarray, pair_levers: np.ndarray, periodic: np.ndarray,
                 translation: tuple[int, int] | None, cell: float = 0.5, per_cell: int = 16) -> None:
        if not (isinstance(cell, (int, float)) and math.isfinite(cell) and cell > 0):
            raise ConfigurationError(f"the free-space memory's cell must be a positive number of metres, got {cell!r}")
        if isinstance(per_cell, bool) or not isinstance(per_cell, int) or per_cell < 1:
            raise ConfigurationError(f"the free-space memory's per_cell must be an integer >= 1, got {per_cell!r}")
        link_levers = np.asarray(link_levers, dtype=float)
        pair_levers = np.asarray(pair_levers, dtype=float).reshape(-1, link_levers.shape[1])
        levers = np.vstack([link_levers, pair_levers])
        if translation is not None:
            i, j = translation
            # hypot(dx, dy) goes in column i (times the shared lever: 1 for links, 0 for pairs).
            levers[:, j] = 0.0
        self._levers_t = np.ascontiguousarray(levers.T)  # (n, E): distances (k, n) @ -> (k, E)
        self.links = link_levers.shape[0]
        self.entities = levers.shape[0]
        self.dimension = link_levers.shape[1]
        periodic = np.asarray(periodic, dtype=bool)
        # 2 pi for the angles compared the short way round, inf (never the smaller) for the others.
        self._turns = np.where(periodic, _TURN, math.inf) if periodic.any() else None
        self._translation = translation
        self.cell = float(cell)
        self.per_cell = per_cell
        self._cells: dict[tuple[int, int], _Cell] = {}

    def __len__(self) -> int:
        """Certificates kept (those dropped by :meth:`forget_near` not counted)."""
        return sum(int(np.isfinite(cell.clearances[:cell.count]).any(axis=1).sum()) for cell in self._cells.values())

    def _key(self, q: Sequence[float]) -> tuple[int, int]:
        if self._translation is None:
            return (0, 0)
        i, j = self._translation
        size = self.cell
        return (math.floor(q[i] / size), math.floor(q[j] / size))

    def add(self, q: Sequence[float], links: Sequence[float], pairs: Sequence[float] | None = None) -> None:
        """Keep the certificate of q: its ``links`` clearances (L), and its ``pairs`` (P) if measured.

        Link values may be -inf for links not measured; they then bound nothing.
        """
        key = self._key(q)
        cell = self._cells.get(key)
        if cell is None:
            cell = self._cells[key] = _Cell(self.per_cell, self.dimension, self.entities)
        slot = cell.next
        cell.configurations[slot] = q
        row = cell.clearances[slot]
        row[:self.links] = links
        if pairs is not None and self.entities > self.links:
            row[self.links:] = pairs
        else:
            row[self.links:] = -math.inf
        best = cell.best
        for e, value in enumerate(row.tolist()):
            if value > best[e]:
                best[e] = value
        cell.next = (slot + 1) % self.per_cell
        if cell.count < self.per_cell:
            cell.count += 1

    def best_in_cell(self, q: Sequence[float]) -> list[float] | None:
        """Per entity, no bound at q exceeds this (None: nothing kept where q stands)."""
        cell = self._cells.get(self._key(q))
        return cell.best if cell is not None else None

    def bounds(self, q: Sequence[float]) -> np.ndarray | None:
        """(E,) lower bounds of every entity's clearance at q (links, then pairs), the best of the
        certificates kept in q's cell; -inf where none bounds it. None when the cell is empty."""
        cell = self._cells.get(self._key(q))
        if cell is None:
            return None
        count = cell.count
        d = cell.configurations[:count] - np.asarray(q, dtype=float)
        np.abs(d, out=d)
        if self._turns is not None:
            # The short way round: r = |d| mod 2 pi, then min(r, 2 pi - r). The walk's interior
            # points are not wrapped (q1 + t delta may pass pi), so |d| may exceed 2 pi.
            turns = self._turns
            np.remainder(d, turns, out=d)  # x mod inf is x (x >= 0): the other values stay
            np.minimum(d, turns - d, out=d)
        if self._translation is not None:
            i, j = self._translation
            d[:, i] = np.hypot(d[:, i], d[:, j])
        return np.maximum.reduce(cell.clearances[:count] - d @ self._levers_t, axis=0)

    def forget_near(self, cx: float, cy: float, radius: float) -> int:
        """Drop the certificates whose base stands within ``radius`` plus their largest link
        clearance of (cx, cy) (module docstring); every one without a planar base. Returns how many."""
        dropped = 0
        for cell in self._cells.values():
            count = cell.count
            if not count:
                continue
            values = cell.clearances[:count]
            live = np.isfinite(values).any(axis=1)
            if self._translation is None:
                stale = live
            else:
                i, j = self._translation
                reach = values[:, :self.links].max(axis=1)
                q = cell.configurations[:count]
                stale = live & (np.hypot(q[:, i] - cx, q[:, j] - cy) < radius + reach)
            if stale.any():
                values[stale] = -math.inf
                dropped += int(stale.sum())
                cell.best = values.max(axis=0).tolist()
        return dropped

    def certificates(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """(configuration, clearances) of every live certificate (for tests and inspection)."""
        out = []
        for cell in self._cells.values():
            for k in range(cell.count):
                values = cell.clearances[k]
                if np.isfinite(values).any():
                    out.append((cell.configurations[k].copy(), values.copy()))
        return out

    def clear(self) -> None:
        self._cells.clear()
