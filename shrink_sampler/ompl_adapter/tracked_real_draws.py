"""The drop-in sampler's bridge: OMPL states filled by the space's default sampler, tracked reals
from the tree (:mod:`shrink_sampler.ompl_adapter.drop_in_sampler` documents the draws)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from shrink_sampler.carving.sampler_core import GAUSSIAN_TRIES
from shrink_sampler.ompl_adapter.bindings import ob, ou

if TYPE_CHECKING:
    from shrink_sampler.ompl_adapter.drop_in_sampler import ShrinkingSampler

__all__ = ["TrackedRealDraws"]


class TrackedRealDraws:
    """The drop-in bridge of :class:`ShrinkingStateSampler`: the space's default sampler fills
    the state, then the tracked reals are drawn from the owner's core (module docstring).
    """

    def __init__(self, space: ob.StateSpace, owner: ShrinkingSampler) -> None:
        self._space = space
        self._owner = owner
        self._default = space.allocDefaultStateSampler()
        self._reals = ou.vectorDouble()
        self._tracked = owner.tracked
        # A RealVector state is written in place; when all its reals are tracked, the tree
        # draw replaces the whole default draw, which is then not made.
        self._in_place = space.getType() == ob.STATE_SPACE_REAL_VECTOR
        self._whole = self._in_place and len(owner._layout) == len(self._tracked)

    def _tracked_values(self, state) -> np.ndarray:
        reals = self._reals
        self._space.copyToReals(reals, state)
        return np.array([reals[i] for i in self._tracked])

    def _write(self, state, values) -> None:
        if self._in_place:
            for index, value in zip(self._tracked, values):
                state[index] = value
            return
        reals = self._reals
        self._space.copyToReals(reals, state)
        for index, value in zip(self._tracked, values):
            reals[index] = value
        self._space.copyFromReals(state, reals)

    def sample_uniform(self, state) -> None:
        owner = self._owner
        owner.samples_drawn += 1
        if owner._nothing_carved():
            self._default.sampleUniform(state)
            return
        values = owner._uniform_row()
        if self._whole:
            for index, value in zip(self._tracked, values):
                state[index] = value
            return
        self._default.sampleUniform(state)
        self._write(state, values)

    def sample_near(self, state, near, distance: float) -> None:
        owner = self._owner
        self._default.sampleUniformNear(state, near, distance)
        owner.samples_drawn += 1
        if owner._nothing_carved() or not distance > 0:
            return
        _ = owner.tree  # the tree takes the listed carves: near draws come from it
        values = owner.core.sample_near(self._tracked_values(near), distance * owner._near_scale, 1)
        if values is None:
            return  # nothing free within the distance: keep the default draw (the checker rejects it)
        self._write(state, values[0].tolist())

    def sample_gaussian(self, state, mean, std: float) -> None:
        owner = self._owner
        self._default.sampleGaussian(state, mean, std)
        owner.samples_drawn += 1
        if owner._nothing_carved():
            return
        tree = owner.tree  # every carve in the tree
        core = owner.core
        if tree.is_free(self._tracked_values(state)[None, :])[0]:
            return
        center = self._tracked_values(mean)
        sigma = float(std) * owner._near_scale
        gaussian = np.isfinite(sigma)
        shape = (GAUSSIAN_TRIES, center.size)
        rng = core.rng
        draws = np.where(gaussian, center + rng.standard_normal(shape) * np.where(gaussian, sigma, 0.0),
                         rng.uniform(owner.low, owner.high, shape))
        period = owner.high - owner.low
        draws = np.where(owner.periodic, owner.low + np.mod(draws - owner.low, period),
                         np.clip(draws, owner.low, owner.high))
        free = np.flatnonzero(tree.is_free(draws))
        if free.size:
            self._write(state, draws[free[0]].tolist())
