"""The walk of one motion by clearance certificates, in parts that can be tested one by one.

:class:`~shrink_sampler.ompl_adapter.certified_motion_validator.CertifiedMotionValidator` states
the method and its proof; this module carries it out. :class:`EndpointCache` keeps the
clearances of motions' end states; :class:`MotionWalk` walks one motion s1 -> s2:

- :meth:`MotionWalk.radii`: certified half-widths (in t) from clearances;
- :meth:`MotionWalk.at_end` / :meth:`MotionWalk.inside`: the clearance queries at an end state
  (through the cache) and at an interior configuration (only the entities asked);
- :meth:`MotionWalk.check_end_first`: the end state checked before the walk (RRT*'s rejected
  extensions usually fail there), then what a sampler knows of the states along the motion
  (:meth:`MotionWalk.known_to_collide`), and the end state's certificates setting each
  entity's target;
- :meth:`MotionWalk.start`: the certificates of s1 and the first common free prefix;
- :meth:`MotionWalk.next_point`, :meth:`MotionWalk.caps_for`, :meth:`MotionWalk.absorb`,
  :meth:`MotionWalk.join`: one step of the walk (where to ask next, how far to look, how the
  new certificates extend each entity's free stretch, and the common prefix they make);
- :meth:`MotionWalk.run`: the walk to its verdict;
- :meth:`MotionWalk.remembered`, :meth:`MotionWalk.proven_free`: what a
  :class:`~shrink_sampler.ompl_adapter.free_space_memory.FreeSpaceMemory` (if given) answers
  instead of a query or a check.

The state of the walk: ``free[e]`` (entity e is certified on [covered, free[e]]), ``target[e]``
(from there on the end state's certificate covers it), ``pending[e]`` (its certificates not
yet joined to free[e]); entities whose free[e] reached target[e] leave ``active``. Plain
Python floats and lists throughout: this runs for every certificate of every motion, where
numpy's per-call cost on a handful of values exceeds the arithmetic.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from operator import mul
from typing import Any

import numpy as np

from shrink_sampler.ompl_adapter.free_space_memory import FreeSpaceMemory
from shrink_sampler.ompl_adapter.motion_clearances import MotionClearances
from shrink_sampler.robot.model import wrap_angle

__all__ = ["CacheEntry", "EndpointCache", "Levers", "MotionWalk"]

_TURN = 2.0 * math.pi

#: (cap, link clearances, pair clearances or None) of one end state.
CacheEntry = tuple[float, list[float], "list[float] | None"]


class EndpointCache:
    """Clearances of end states, least recently used first out, keyed by the configuration's values.

    A value measured with cap c is exact below c and a lower bound at c, so it serves any query
    with a cap up to c (:meth:`MotionWalk.at_end` decides). ``size`` 0 keeps nothing.
    """

    def __init__(self, size: int) -> None:
        self.size = size
        self._entries: OrderedDict[tuple[float, ...], CacheEntry] = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def __bool__(self) -> bool:
        return bool(self._entries)

    def key(self, q: Sequence[float]) -> tuple[float, ...] | None:
        """q's values as a tuple (equal floats, one key), or None when nothing is kept."""
        return tuple(q) if self.size else None

    def peek(self, key: tuple[float, ...] | None) -> CacheEntry | None:
        """The entry of ``key`` without marking it used."""
        return self._entries.get(key) if key is not None else None

    def touch(self, key: tuple[float, ...]) -> None:
        """Mark ``key`` as the most recently used."""
        self._entries.move_to_end(key)

    def put(self, key: tuple[float, ...] | None, entry: CacheEntry) -> None:
        """Keep ``entry`` as the most recent, dropping the oldest beyond ``size``."""
        if key is None:
            return
        entries = self._entries
        entries[key] = entry
        entries.move_to_end(key)
        if len(entries) > self.size:
            entries.popitem(last=False)

    def items(self):
        """(key, entry) pairs, least recently used first."""
        return self._entries.items()

    def clear(self) -> None:
        self._entries.clear()

    def forget_where(self, stale: Callable[[tuple[float, ...], CacheEntry], bool]) -> int:
        """Drop the entries for which ``stale(key, entry)`` holds; returns how many."""
        keys = [key for key, entry in self._entries.items() if stale(key, entry)]
        for key in keys:
            del self._entries[key]
        return len(keys)


class Levers:
    """A :class:`MotionClearances`' lever arms as Python lists: a motion's speeds in plain floats.

    Each speed is a sum of seven products, summed left to right; numpy's matrix product of the
    same numbers may differ in the last bit, well inside the margin's allowance for rounding.
    """

    def __init__(self, model: MotionClearances) -> None:
        self.links: list[list[float]] = np.asarray(model.link_levers, dtype=float).tolist()
        self.pairs: list[list[float]] = np.asarray(model.pair_levers, dtype=float).tolist()
        self.periodic: list[int] = np.flatnonzero(model.periodic).tolist()
        self.translation = model.translation


class MotionWalk:
    """One motion s1 -> s2 walked by certificates (module docstring).

    Parameters
    ----------
    space : ob.StateSpace
        For ``validSegmentCount`` and ``interpolate`` (the states checked one by one are OMPL's).
    model : MotionClearances
    margin, max_cap : float
        As in :class:`~shrink_sampler.ompl_adapter.certified_motion_validator.CertifiedMotionOptions`.
    cache : EndpointCache
    statistics : CertifiedMotionStatistics
        Counted into as the walk asks pybullet.
    s1, s2 : OMPL states (raw pointers, as OMPL passes them)
    scratch : OMPL state
        Where resolution states are interpolated.
    levers : Levers, optional
        ``Levers(model)``, made once per validator rather than per motion.
    memory : FreeSpaceMemory, optional
        Certificates by place: a link or pair whose remembered bound reaches the cap a query
        would ask needs no query, an end state whose moving entities all keep the margin no
        check; every clearance of the whole robot measured is kept in it. None: none kept.
    """

    def __init__(self, space: Any, model: MotionClearances, margin: float, max_cap: float, cache: EndpointCache,
                 statistics: Any, s1: Any, s2: Any, scratch: Any, levers: Levers | None = None,
                 memory: FreeSpaceMemory | None = None) -> None:
        self.space, self.model, self.margin, self.max_cap = space, model, margin, max_cap
        self.cache, self.statistics, self.memory = cache, statistics, memory
        self.s1, self.s2, self.scratch = s1, s2, scratch
        q1 = self.q1 = model.configuration(s1)
        q2 = self.q2 = model.configuration(s2)
        levers = levers if levers is not None else Levers(model)
        delta = [b - a for a, b in zip(q1, q2)]
        for i in levers.periodic:  # the short way round, as OMPL's SO(2) interpolates
            delta[i] = (delta[i] + math.pi) % _TURN - math.pi
        speed = [abs(d) for d in delta]
        if levers.translation is not None:  # one planar slide, not two
            i, j = levers.translation
            speed[i], speed[j] = math.hypot(delta[i], delta[j]), 0.0
        # The entities: the moving links, then the moving pairs (a still one stays as at s1).
        self.links = [(k, v) for k, v in enumerate([sum(map(mul, row, speed)) for row in levers.links]) if v > 0]
        self.pairs = [(k, v) for k, v in enumerate([sum(map(mul, row, speed)) for row in levers.pairs]) if v > 0]
        self.speeds = [v for _, v in self.links] + [v for _, v in self.pairs]
        #: Each entity's column in the memory's bounds (links, then pairs).
        self.columns = [k for k, _ in self.links] + [len(levers.links) + k for k, _ in self.pairs]
        self.count, self.first_pair = len(self.speeds), len(self.links)
        self.n = max(int(space.validSegmentCount(s1, s2)), 1)
        self.step = 1.0 / self.n
        #: Links asked at once (one whole-robot query) from this many on.
        self.whole = max(1, math.ceil(0.75 * len(model.link_levers)))
        self.line = list(zip(q1, delta))
        self.target = [1.0] * self.count
        self.pending: list[list[tuple[float, float]]] = [[] for _ in range(self.count)]
        self.end_checked = False
        #: Whether the walk rejected the motion at its end state.
        self.end_state_collided = False
        #: Whether the rejection came from ``known_collision`` (no pybullet query, no reports).
        self.known_rejection = False
        self.free: list[float] = []
        self.active: list[int] = []
        self.covered = 0.0
        self.guess = 0.0
        #: Parameter range checked state by state (not certified).
        self.discrete = 0.0

    # -- queries --------------------------------------------------------------------------------

    def radii(self, clearances: Sequence[float], entities) -> list[float]:
        """Certified half-widths (in t) of the entities, -inf for one nearer than the margin."""
        margin, speeds = self.margin, self.speeds
        return [(d - margin) / speeds[e] if d >= margin else -math.inf for d, e in zip(clearances, entities)]

    def at_end(self, q: Sequence[float], caps: Sequence[float]) -> list[float]:
        """Every entity's half-width at an end state q, its link clearances through the cache.

        Pairs are asked only when every link certifies a resolution step (otherwise the state
        goes to the checker anyway) and then join the cached entry. Without a cached entry the
        memory answers when its bounds reach every moving entity's cap (such bounds are not
        cached: they are lower bounds, not values exact below a cap).
        """
        model, stats, cache, first_pair = self.model, self.statistics, self.cache, self.first_pair
        cap = max(caps[:first_pair], default=self.margin)
        key = cache.key(q)
        entry = cache.peek(key)
        if entry is not None and entry[0] >= cap:
            cache.touch(key)
            stats.cache_hits += 1
            placed = False
        else:
            remembered = self.remembered(q, range(first_pair), caps, every=True)
            if remembered is not None:
                stats.memory_answers += first_pair
                return self._remembered_end(q, caps, remembered)
            stats.clearance_queries += 1
            entry, placed = (cap, model.link_clearances(q, cap).tolist(), None), True
        found = self.radii([entry[1][k] for k, _ in self.links], range(first_pair))
        if self.pairs and min(found, default=math.inf) >= self.step:
            if entry[2] is None:
                if not placed:
                    model.set_configuration(q)
                stats.pair_queries += len(model.pair_levers)
                entry = (entry[0], entry[1], model.pair_clearances(entry[0]).tolist())
                placed = True
            found += self.radii([entry[2][k] for k, _ in self.pairs], range(first_pair, self.count))
        else:
            found += [-math.inf] * len(self.pairs)
        cache.put(key, entry)
        if placed and self.memory is not None:
            self.memory.add(q, entry[1], entry[2])
        return found

    def _remembered_end(self, q: Sequence[float], caps: Sequence[float], bounds: list[float]) -> list[float]:
        """:meth:`at_end` from the memory's ``bounds`` at q (every moving link's reaches its cap)."""
        first_pair, columns = self.first_pair, self.columns
        found = self.radii([bounds[columns[e]] for e in range(first_pair)], range(first_pair))
        if not self.pairs:
            return found
        if min(found, default=math.inf) < self.step:
            return found + [-math.inf] * len(self.pairs)
        pair_entities = range(first_pair, self.count)
        if all(bounds[columns[e]] >= caps[e] for e in pair_entities):
            self.statistics.memory_answers += len(self.pairs)
            return found + self.radii([bounds[columns[e]] for e in pair_entities], pair_entities)
        model = self.model
        model.set_configuration(q)
        self.statistics.pair_queries += len(model.pair_levers)
        measured = model.pair_clearances(max(caps[:first_pair], default=self.margin)).tolist()
        return found + self.radii([measured[k] for k, _ in self.pairs], pair_entities)

    def remembered(self, q: Sequence[float], entities, caps: Sequence[float], every: bool) -> list[float] | None:
        """The memory's bounds at q (by memory column), or None when they cannot serve: with
        ``every``, unless each of ``entities`` reaches its cap; otherwise unless one may.

        The cell's best values are compared first: a lookup that cannot serve costs a few
        comparisons instead of the numpy work.
        """
        memory = self.memory
        if memory is None:
            return None
        best = memory.best_in_cell(q)
        if best is None:
            return None
        columns = self.columns
        if every:
            if not all(best[columns[e]] >= caps[e] for e in entities):
                return None
        elif not any(best[columns[e]] >= caps[e] for e in entities):
            return None
        stats = self.statistics
        stats.memory_lookups += 1
        bounds = memory.bounds(q).tolist()
        if every and not all(bounds[columns[e]] >= caps[e] for e in entities):
            return None
        return bounds

    def proven_free(self, q: Sequence[float]) -> bool:
        """Whether the memory proves q free: every moving entity's bound keeps the margin (the
        still ones are as at the valid s1)."""
        if self.memory is None:
            return False
        margin = self.margin
        bounds = self.remembered(q, range(self.count), [margin] * self.count, every=True)
        if bounds is None:
            return False
        self.statistics.memory_state_checks += 1
        return True

    def inside(self, q: Sequence[float], need: list[int], caps: Sequence[float]) -> list[float]:
        """The half-widths of the entities ``need`` (links first) at an interior configuration q.

        Entities whose remembered bound reaches their cap are answered by the memory; the others
        are measured (all links at once, kept in the memory, when most are asked)."""
        served: dict[int, float] = {}
        if self.memory is not None:
            bounds = self.remembered(q, need, caps, every=False)
            if bounds is not None:
                columns = self.columns
                for e in need:
                    value = bounds[columns[e]]
                    if value >= caps[e]:
                        served[e] = value
                if served:
                    self.statistics.memory_answers += len(served)
                    if len(served) == len(need):
                        return self.radii([served[e] for e in need], need)
                    measured = self._measure(q, [e for e in need if e not in served], caps)
                    found = [served[e] if e in served else measured.pop(0) for e in need]
                    return self.radii(found, need)
        return self.radii(self._measure(q, need, caps), need)

    def _measure(self, q: Sequence[float], need: list[int], caps: Sequence[float]) -> list[float]:
        """The clearances of the entities ``need`` (links first) at q, from pybullet."""
        model, stats, first_pair, links = self.model, self.statistics, self.first_pair, self.links
        asked = [e for e in need if e < first_pair]
        if len(asked) >= self.whole:
            stats.clearance_queries += 1
            measured = model.link_clearances(q, max(caps[e] for e in asked)).tolist()
            found = [measured[links[e][0]] for e in asked]
            if self.memory is not None:
                self.memory.add(q, measured)
        elif asked:
            stats.link_queries += len(asked)
            found = model.some_link_clearances(q, [links[e][0] for e in asked], [caps[e] for e in asked])
        else:
            found = []
            model.set_configuration(q)
        if len(asked) < len(need):
            others = need[len(asked):]
            stats.pair_queries += len(others)
            pairs = self.pairs
            found += model.some_pair_clearances([pairs[e - first_pair][0] for e in others], [caps[e] for e in others])
        return found

    def point(self, t: float) -> list[float]:
        """q(t) = q1 + t delta."""
        return [a + t * d for a, d in self.line]

    # -- the walk's parts ------------------------------------------------------------------------

    def known_to_collide(self, known_collision: Callable[[np.ndarray], np.ndarray], interior: int) -> bool:
        """Whether ``known_collision`` says the motion certainly collides at one of ``interior``
        states evenly spaced along it (q1 + t delta, angles wrapped), asked in one call.

        Sound when the callable answers True only for configurations that certainly collide
        (a sampler's carved space): then so does the motion, and the walk need not ask pybullet.
        A motion of one resolution step has no interior state to ask about.
        """
        count = min(interior, self.n - 1)
        if count <= 0:
            return False
        line = self.line
        points = np.array([[a + (j / (count + 1)) * d for a, d in line] for j in range(1, count + 1)], dtype=float)
        periodic = self.model.periodic
        points[:, periodic] = wrap_angle(points[:, periodic])  # the knowledge's own range
        return bool(known_collision(points).any())

    def check_end_first(self, known_collision: Callable[[np.ndarray], np.ndarray] | None = None,
                        interior: int = 0) -> bool:
        """Check the end state before walking; False when it collides.

        A new state of RRT* often collides: one check tells that for a fraction of a clearance
        query's cost (and the checker's listeners, a learning sampler, hear of it). A cached end
        (a tree vertex) is known free already. With the end free, ``known_collision`` is asked
        about ``interior`` states along the motion (:meth:`known_to_collide`) before the end
        state's clearances are measured. Sets ``target``: from ``target[e]`` on, the end state's
        certificate covers entity e.
        """
        stats, model, margin, max_cap = self.statistics, self.model, self.margin, self.max_cap
        q2 = self.q2
        caps = [min(max_cap, margin + v) for v in self.speeds]
        entry = self.cache.peek(self.cache.key(q2))
        end_checked = entry is None or entry[0] < max(caps[:self.first_pair], default=margin)
        proven = end_checked and self.proven_free(q2)
        if proven:
            end_checked = False
        if end_checked:
            stats.state_checks += 1
            if not model.check(q2):
                self.end_state_collided = True
                return False
        if known_collision is not None and self.known_to_collide(known_collision, interior):
            stats.known_rejections += 1
            self.known_rejection = True
            return False
        found = self.at_end(q2, caps)
        if min(found) < self.step and not end_checked and not proven:
            stats.state_checks += 1
            if not model.check(q2):
                self.end_state_collided = True
                return False
        self.end_checked = min(found) < self.step
        self.target = [1.0 - r if 0.0 < r < 1.0 else (0.0 if r >= 1.0 else 1.0) for r in found]
        return True

    def start(self) -> None:
        """Certificates at s1 (valid by OMPL's contract; a low clearance only means walking discretely)."""
        margin, max_cap, target = self.margin, self.max_cap, self.target
        found = self.at_end(self.q1, [min(max_cap, margin + v * target[e]) for e, v in enumerate(self.speeds)])
        free = self.free = [r if r > 0.0 else 0.0 for r in found]
        self.active = [e for e in range(self.count) if free[e] < target[e]]
        self.covered = min([free[e] for e in self.active], default=1.0)
        self.guess = self.covered

    def next_point(self) -> tuple[float, bool] | None:
        """Where to ask next: (t, on the resolution grid), or None when the walk is done.

        Off the grid: ``guess`` beyond the covered prefix, never past an active entity's target.
        On the grid (the last step found a low clearance): the next resolution state not yet
        covered; None when that is the end state and it was checked already.
        """
        covered, guess, n = self.covered, self.guess, self.n
        if guess >= self.step:
            t = covered + guess
            target = self.target
            for e in self.active:
                if target[e] < t:
                    t = target[e]
            return t, False
        k = math.floor(covered * n) + 1
        if k / n <= covered:  # covered * n rounded down past a whole number
            k += 1
        t = k / n if k < n else 1.0
        if t == 1.0 and self.end_checked:
            return None
        return t, True

    def caps_for(self, t: float, need: list[int]) -> list[float]:
        """How far to look for each needed entity at t: far enough to join both ways, at most ``max_cap``."""
        margin, max_cap, speeds, target, free = self.margin, self.max_cap, self.speeds, self.target, self.free
        caps = [0.0] * self.count
        for e in need:
            ahead = target[e] - t
            behind = t - free[e]
            cap = margin + speeds[e] * (ahead if ahead > behind else behind)
            caps[e] = cap if cap < max_cap else max_cap
        return caps

    def absorb(self, t: float, need: list[int], found: list[float]) -> tuple[bool, float]:
        """Add the certificates measured at t; (whether one left a gap, the smallest half-width)."""
        free, pending = self.free, self.pending
        gap = False
        smallest = math.inf
        for e, r in zip(need, found):
            if r < smallest:
                smallest = r
            if r <= 0.0:
                continue
            if t - r <= free[e]:
                if t + r > free[e]:
                    free[e] = t + r
            else:
                pending[e].append((t - r, t + r))
                gap = True
        return gap, smallest

    def check_state(self, t: float, on_grid: bool) -> bool:
        """The checker's verdict on q(t): OMPL's interpolated state on the grid, q1 + t delta off it."""
        self.statistics.state_checks += 1
        if on_grid:
            self.space.interpolate(self.s1, self.s2, t, self.scratch)
            checked = self.model.configuration(self.scratch)
        else:
            checked = self.point(t)
        return self.model.check(checked)

    def join(self) -> None:
        """Join pending certificates to each entity's free stretch; drop finished entities; raise ``covered``."""
        free, pending, target = self.free, self.pending, self.target
        still = []
        covered_now = 1.0
        for e in self.active:
            waiting = pending[e]
            if waiting:
                waiting.sort()
                while waiting and waiting[0][0] <= free[e]:
                    end = waiting.pop(0)[1]
                    if end > free[e]:
                        free[e] = end
            if free[e] < target[e]:
                still.append(e)
                if free[e] < covered_now:
                    covered_now = free[e]
        self.active = still
        if covered_now > self.covered:
            self.covered = covered_now

    def run(self, end_first: bool, known_collision: Callable[[np.ndarray], np.ndarray] | None = None,
            interior: int = 0) -> tuple[bool, float]:
        """(valid, t): t is where the free prefix [0, t] that the walk established ends.

        With ``end_first`` (no free prefix asked for) and ``known_collision``, a motion whose end
        state is free is tested against what that callable knows before it is walked
        (:meth:`check_end_first`, :meth:`known_to_collide`).
        """
        if not self.count:  # nothing moves: the motion stays at the valid s1
            return True, 1.0
        if end_first and not self.check_end_first(known_collision, interior):
            return False, 0.0
        self.start()
        step = self.step
        while self.covered < 1.0:
            where = self.next_point()
            if where is None:
                self.discrete += 1.0 - self.covered
                break
            t, on_grid = where
            guess = self.guess
            horizon = t + (guess if guess > step else step)
            free = self.free
            need = [e for e in self.active if free[e] < horizon]
            caps = self.caps_for(t, need)
            if t == 1.0:
                every = self.at_end(self.q2, caps)
                found = [every[e] for e in need]
            else:
                found = self.inside(self.point(t), need, caps)
            gap, smallest = self.absorb(t, need, found)
            if smallest < step:
                # An entity too near to certify a resolution step: check q(t) as OMPL would.
                if not self.check_state(t, on_grid):
                    return False, self.covered
                if on_grid:  # t is a resolution state: the gap before it holds none
                    self.discrete += t - self.covered
                    self.covered = t
                    for e in self.active:
                        if free[e] < t:
                            free[e] = t
                self.guess = 0.0
            else:
                self.guess = (smallest if smallest < 0.5 * guess else 0.5 * guess) if gap else smallest
            self.join()
        return True, 1.0
