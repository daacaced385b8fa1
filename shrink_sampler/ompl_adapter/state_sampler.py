"""The shrinking sampler as an OMPL plug-in: a thin ``ob.StateSampler`` over the numpy knowledge.

What is drawn, and how, is :class:`shrink_sampler.carving.knowledge.ShrinkingSampling`'s
business; this module only converts OMPL states to arrays and back, and times each call into
the knowledge's ``sampler_time_s`` (conversions included: they are part of what sampling costs
the planner). Plug it in with::

    space.setStateSamplerAllocator(ob.StateSamplerAllocator(state_sampler_allocator(knowledge)))
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.state_space import state_to_array, write_array_to_state


class SamplingKnowledge(Protocol):
    """What the sampler needs of the knowledge it draws from (``ShrinkingSampling`` is one).

    Configurations are arrays (7,) in ``JOINT_NAMES`` order; the two counters are kept here
    for the knowledge's metrics.
    """

    sampler_time_s: float
    samplers_allocated: int

    def draw(self) -> np.ndarray:
        """One configuration, uniform over the free space."""

    def draw_near(self, center: np.ndarray, distance: float) -> np.ndarray:
        """One free configuration in the box of half-width ``distance`` around ``center``."""

    def draw_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray:
        """One free configuration, normal around ``mean``."""


class ShrinkingStateSampler(ob.StateSampler):
    """OMPL state sampler drawing from a :class:`SamplingKnowledge`'s free space.

    Made by :func:`state_sampler_allocator`; every instance made for one knowledge shares its
    tree. The draws are documented at ``ShrinkingSampling.draw``, ``draw_near`` and
    ``draw_gaussian``.
    """

    def __init__(self, space: ob.StateSpace, knowledge: SamplingKnowledge) -> None:
        super().__init__(space)
        self.knowledge = knowledge

    def sampleUniform(self, state) -> None:  # noqa: N802 (OMPL's name)
        """Uniform over free tracked space times the untracked dimensions' bounds."""
        knowledge = self.knowledge
        began = time.perf_counter()
        write_array_to_state(knowledge.draw(), state)
        knowledge.sampler_time_s += time.perf_counter() - began

    def sampleUniformNear(self, state, near, distance: float) -> None:  # noqa: N802
        """Uniform over the free part of the box of half-width ``distance`` around ``near``."""
        knowledge = self.knowledge
        began = time.perf_counter()
        write_array_to_state(knowledge.draw_near(state_to_array(near), distance), state)
        knowledge.sampler_time_s += time.perf_counter() - began

    def sampleGaussian(self, state, mean, stdDev: float) -> None:  # noqa: N802
        """Normal around ``mean`` with standard deviation ``stdDev``, redrawn out of carved space."""
        knowledge = self.knowledge
        began = time.perf_counter()
        write_array_to_state(knowledge.draw_gaussian(state_to_array(mean), stdDev), state)
        knowledge.sampler_time_s += time.perf_counter() - began


def state_sampler_allocator(knowledge: SamplingKnowledge) -> Callable[[ob.StateSpace], ShrinkingStateSampler]:
    """The state sampler allocator for ``knowledge``: a plain callable, as in OMPL's Python demos.

    Wrap it in ``ob.StateSamplerAllocator`` for ``space.setStateSamplerAllocator``. Every call
    makes a new :class:`ShrinkingStateSampler` on the same knowledge and counts it in
    ``knowledge.samplers_allocated``.
    """

    def allocate(space: ob.StateSpace) -> ShrinkingStateSampler:
        knowledge.samplers_allocated += 1
        return ShrinkingStateSampler(space, knowledge)

    return allocate
