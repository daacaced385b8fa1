"""The sampler core: a tree (and carve rules), and uniform draws from what they leave.

Both faces of the shrinking sampler draw through :class:`SamplerCore`: the rooms pipeline's
:class:`~shrink_sampler.carving.knowledge.ShrinkingSampling` (configurations (7,), the tracked
joints from the tree, the rest uniform) and the drop-in
:class:`~shrink_sampler.ompl_adapter.drop_in_sampler.ShrinkingSampler` (the tracked reals of any
OMPL space, every axis tracked). The draw protocol, ``draw()``, ``draw_near(center, distance)``
and ``draw_gaussian(mean, std)``, and its fallbacks are written once, in :class:`DrawChain`; the
ceiling samplers implement the same chain.

How the core draws. Without a rejecting rule, the tracked coordinates come from the tree's
buffered sampler and the others from batches of plain uniform draws. With one (``rule.rejects``),
proposals (tree times uniform) are handed out through one
:class:`~shrink_sampler.tree.buffered_sampler.BufferedDraws`, less those a rule holds:
rejection from i.i.d. proposals uniform over (tree-free x the other joints' box) leaves draws
uniform over what every region leaves. Either way a row drawn before a carve is re-checked
before it is handed out (no sample lies in space carved before it was handed out).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shrink_sampler.robot.model import wrap_angle
from shrink_sampler.tree.buffered_sampler import BufferedDraws
from shrink_sampler.tree.sample_space_tree import NoFreeSpaceError, SampleSpaceTree

__all__ = ["DrawChain", "SamplerCore", "GAUSSIAN_TRIES", "NEAR_TRIES", "NEAR_BATCH"]

#: Normal draws tried before a Gaussian draw gives up on landing in free space and falls back
#: to ``draw_near(mean, 3 * std)`` (:meth:`DrawChain.draw_gaussian`).
GAUSSIAN_TRIES = 100
#: Rounds of :data:`NEAR_BATCH` proposals before a rejecting ``draw_near`` falls back.
NEAR_TRIES = 8
NEAR_BATCH = 16


class DrawChain:
    """The draw protocol and its fallbacks, written once.

    ``draw_gaussian`` tries :meth:`_try_gaussian` and falls back to ``draw_near(mean, 3 * std)``;
    ``draw_near`` tries :meth:`_try_near` and falls back to a copy of :meth:`draw`. Subclasses
    implement ``draw`` and the two tries (None: nothing free was found).
    """

    def draw(self) -> np.ndarray:
        raise NotImplementedError

    def _try_near(self, center: np.ndarray, distance: float) -> np.ndarray | None:
        raise NotImplementedError

    def _try_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray | None:
        raise NotImplementedError

    def draw_near(self, center: np.ndarray, distance: float) -> np.ndarray:
        """One free configuration uniform in the box of half-width ``distance`` around ``center``;
        a uniform draw when that box yields none."""
        q = self._try_near(center, distance)
        return q if q is not None else self.draw().copy()

    def draw_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray:
        """One free configuration normal around ``mean`` (standard deviation ``std`` per coordinate);
        ``draw_near(mean, 3 * std)`` when :data:`GAUSSIAN_TRIES` draws all fell in carved space."""
        q = self._try_gaussian(mean, std)
        return q if q is not None else self.draw_near(mean, 3.0 * std)


class _RuleRegion:
    """A carve rule seen as a region of the buffered draws (free = not carved by the rule)."""

    def __init__(self, rule) -> None:
        self.rule = rule

    @property
    def mutation_count(self) -> int:
        return self.rule.mutation_count

    @property
    def grow_count(self) -> int:
        return getattr(self.rule, "grow_count", 0)

    @property
    def change_log(self):
        """The rule's :class:`~shrink_sampler.tree.buffered_sampler.ChangeLog`, if it keeps one."""
        return getattr(self.rule, "change_log", None)

    def is_free(self, q: np.ndarray) -> np.ndarray:
        return ~np.asarray(self.rule.is_carved(q), dtype=bool)


class SamplerCore(DrawChain):
    """A tree over some coordinates of a box, carve rules, and uniform draws from what they leave.

    Parameters
    ----------
    tree : SampleSpaceTree
        Over the ``tracked`` coordinates (its bounds are theirs).
    low, high : (D,) float arrays
        The box of every coordinate.
    tracked : (k,) int array
        The coordinates the tree spans, in its axis order.
    angles : sequence of int
        Coordinates that wrap on [-pi, pi) (draws near and Gaussian wrap them; the rest clip).
    rng : numpy.random.Generator
        The only source of randomness of every draw.
    batch_size : int
    rules : sequence of carve rules
        Those whose ``rejects`` is true reject draws their ``is_carved`` holds.
    """

    def __init__(self, tree: SampleSpaceTree, low: np.ndarray, high: np.ndarray, tracked: np.ndarray,
                 angles: Sequence[int], rng: np.random.Generator, batch_size: int, rules: Sequence = ()) -> None:
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        self.dimension = self.low.size
        self.tracked = np.asarray(tracked, dtype=np.intp)
        self.angles = tuple(int(a) for a in angles)
        self.rng = rng
        self.batch_size = int(batch_size)
        self.rules = list(rules)
        self.samples_drawn = 0
        #: An :class:`~shrink_sampler.carving.experience.ExperienceDraws` mixing draws near earlier
        #: solutions into :meth:`draw` (None: draws are uniform over what is left, and only that).
        self.experience = None
        self.use_tree(tree)

    def use_tree(self, tree: SampleSpaceTree) -> None:
        """Draw from ``tree`` from now on (and re-bind the buffers to it and to the rules)."""
        self.tree = tree
        self._tracked_sampler = tree.sampler(self.rng, self.batch_size)
        self._untracked = np.empty((0, self.dimension))
        self._next = 0
        self._rejecting = [_RuleRegion(rule) for rule in self.rules if rule.rejects]
        self._free_draws = (BufferedDraws(self._propose, [(tree, self.tracked)] + [(r, None) for r in self._rejecting],
                                          self.batch_size, proposed_free=1)
                            if self._rejecting else None)

    @property
    def rejecting(self) -> bool:
        """Whether a rule rejects draws (then draws are proposals of the tree, less what it holds)."""
        return self._free_draws is not None

    # -- membership ----------------------------------------------------------------------------

    def free_of_rules(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: configurations q (n, D) no rejecting rule holds."""
        free = np.ones(q.shape[0], dtype=bool)
        for region in self._rejecting:
            free &= region.is_free(q)
        return free

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: configurations q (n, D) the tree or a rule has carved."""
        carved = ~self.tree.is_free(q[:, self.tracked])
        for region in self._rejecting:
            carved |= ~region.is_free(q)
        return carved

    # -- the draws -----------------------------------------------------------------------------

    def draw(self) -> np.ndarray:
        """One configuration (D,), uniform over what the tree and the rules leave.

        With :attr:`experience` set, a mixture: near an earlier solution with its share, this
        uniform draw otherwise (see :mod:`shrink_sampler.carving.experience`).

        Raises NoFreeSpaceError when nothing is free.
        """
        self.samples_drawn += 1
        if self.experience is not None:
            return self.experience.draw(self._draw_uniform)
        return self._draw_uniform()

    def _draw_uniform(self) -> np.ndarray:
        """One configuration (D,), uniform over what the tree and the rules leave."""
        if self._free_draws is not None:
            return self._free_draws.draw()
        if self.tracked.size == self.dimension:
            return self._tracked_sampler.draw()
        if self._next >= len(self._untracked):
            self._untracked = self.rng.uniform(self.low, self.high, size=(self.batch_size, self.dimension))
            self._next = 0
        q = self._untracked[self._next]
        self._next += 1
        q[self.tracked] = self._tracked_sampler.draw()
        return q

    def _propose(self, n: int) -> np.ndarray:
        """n configurations (n, D) uniform over the tree's free part times the other coordinates."""
        q = self.rng.uniform(self.low, self.high, size=(n, self.dimension))
        q[:, self.tracked] = self.tree.sample(n, self.rng)
        return q

    def sample_near(self, center: np.ndarray, half_width, n: int) -> np.ndarray | None:
        """n tree samples (n, k) uniform over the free part of the box ``center +- half_width``
        of tracked coordinates (clipped, wrapped on periodic axes); None when it holds no free voxel."""
        try:
            return self.tree.sample_near(center, half_width, n, self.rng)
        except NoFreeSpaceError:
            return None

    def _try_near(self, center: np.ndarray, distance: float) -> np.ndarray | None:
        tracked = self.tracked
        if self._free_draws is not None:
            for _ in range(NEAR_TRIES):
                q = self._uniform_boxes(center, distance, NEAR_BATCH)
                near = self.sample_near(center[tracked], distance, NEAR_BATCH)
                if near is None:
                    return None
                q[:, tracked] = near
                free = np.flatnonzero(self.free_of_rules(q))
                if free.size:
                    return q[free[0]]
            return None
        q = self._uniform_box(center, distance)
        near = self.sample_near(center[tracked], distance, 1)
        if near is None:
            return None
        q[tracked] = near[0]
        return q

    def _try_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray | None:
        draws = mean + self.rng.normal(0.0, std, size=(GAUSSIAN_TRIES, self.dimension))
        draws = self.into_bounds(draws)
        free = self.tree.is_free(draws[:, self.tracked])
        if self._rejecting:
            free &= self.free_of_rules(draws)
        free = np.flatnonzero(free)
        return draws[free[0]] if len(free) else None

    # -- boxes ---------------------------------------------------------------------------------

    def into_bounds(self, q: np.ndarray) -> np.ndarray:
        """Wrap angles into [-pi, pi) and clip the other coordinates of q (n, D) to the bounds."""
        q = np.array(q, dtype=float)
        for d in self.angles:
            q[..., d] = wrap_angle(q[..., d])
        # The voxel grid is half-open, so the upper bound itself is stepped just inside.
        return np.clip(q, self.low, np.nextafter(self.high, -np.inf))

    def _uniform_box(self, center: np.ndarray, distance: float) -> np.ndarray:
        """Uniform in the box around center (D,), wrapped on angles, clipped elsewhere."""
        low = np.maximum(center - distance, self.low)
        high = np.minimum(center + distance, self.high)
        q = self.rng.uniform(low, high)
        for d in self.angles:
            q[d] = center[d] + self.rng.uniform(-min(distance, math.pi), min(distance, math.pi))
        return self.into_bounds(q[None, :])[0]

    def _uniform_boxes(self, center: np.ndarray, distance: float, n: int) -> np.ndarray:
        """n configurations (n, D) as :meth:`_uniform_box` draws one."""
        low = np.maximum(center - distance, self.low)
        high = np.minimum(center + distance, self.high)
        angles = list(self.angles)
        low[angles] = center[angles] - min(distance, math.pi)
        high[angles] = center[angles] + min(distance, math.pi)
        return self.into_bounds(self.rng.uniform(low, high, size=(n, self.dimension)))

