"""The shrinking sampler as an OMPL plug-in: the package's one ``ob.StateSampler`` subclass.

:class:`ShrinkingStateSampler` forwards OMPL's three calls to a *bridge* (:class:`StateDraws`),
which draws from the sampler core and writes the OMPL state:

- :class:`ConfigurationDraws`, the rooms robot: what is drawn, and how, is
  :class:`shrink_sampler.carving.knowledge.ShrinkingSampling`'s business; the bridge converts
  OMPL states to arrays (7,) and back, and times each call into the knowledge's
  ``sampler_time_s`` (conversions included: they are part of what sampling costs the planner);
- ``TrackedRealDraws`` (:mod:`shrink_sampler.ompl_adapter.drop_in_sampler`), any OMPL space:
  the space's default sampler fills the state and the tracked reals are overwritten.

Plug the rooms knowledge in with::

    space.setStateSamplerAllocator(ob.StateSamplerAllocator(state_sampler_allocator(knowledge)))
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.state_space import state_to_array, write_array_to_state

__all__ = ["ShrinkingStateSampler", "StateDraws", "ConfigurationDraws", "SamplingKnowledge",
           "state_sampler_allocator"]


class StateDraws(Protocol):
    """What :class:`ShrinkingStateSampler` forwards OMPL's calls to (states are OMPL states)."""

    def sample_uniform(self, state) -> None:
        """Fill ``state`` uniformly from the free space."""

    def sample_near(self, state, near, distance: float) -> None:
        """Fill ``state`` uniformly from the free space within ``distance`` of ``near``."""

    def sample_gaussian(self, state, mean, std: float) -> None:
        """Fill ``state`` normally around ``mean``, out of carved space."""


class ShrinkingStateSampler(ob.StateSampler):
    """OMPL state sampler forwarding every draw to a :class:`StateDraws` bridge.

    The draws are documented at the bridges: ``ShrinkingSampling.draw``, ``draw_near`` and
    ``draw_gaussian`` for the rooms robot, the drop-in module's docstring for any space.
    """

    def __init__(self, space: ob.StateSpace, draws: StateDraws | None) -> None:
        super().__init__(space)
        self.draws = draws  # None: set right after (a bridge that allocates OMPL samplers itself)

    def sampleUniform(self, state) -> None:  # noqa: N802 (OMPL's name)
        self.draws.sample_uniform(state)

    def sampleUniformNear(self, state, near, distance: float) -> None:  # noqa: N802
        self.draws.sample_near(state, near, distance)

    def sampleGaussian(self, state, mean, stdDev: float) -> None:  # noqa: N802
        self.draws.sample_gaussian(state, mean, stdDev)


class SamplingKnowledge(Protocol):
    """What the rooms bridge needs of the knowledge it draws from (``ShrinkingSampling`` is one).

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


class ConfigurationDraws:
    """The rooms robot's bridge: configurations (7,) of a :class:`SamplingKnowledge`, timed."""

    def __init__(self, knowledge: SamplingKnowledge) -> None:
        self.knowledge = knowledge

    def sample_uniform(self, state) -> None:
        """Uniform over free tracked space times the untracked dimensions' bounds."""
        knowledge = self.knowledge
        began = time.perf_counter()
        write_array_to_state(knowledge.draw(), state)
        knowledge.sampler_time_s += time.perf_counter() - began

    def sample_near(self, state, near, distance: float) -> None:
        """Uniform over the free part of the box of half-width ``distance`` around ``near``."""
        knowledge = self.knowledge
        began = time.perf_counter()
        write_array_to_state(knowledge.draw_near(state_to_array(near), distance), state)
        knowledge.sampler_time_s += time.perf_counter() - began

    def sample_gaussian(self, state, mean, std: float) -> None:
        """Normal around ``mean`` with standard deviation ``std``, redrawn out of carved space."""
        knowledge = self.knowledge
        began = time.perf_counter()
        write_array_to_state(knowledge.draw_gaussian(state_to_array(mean), std), state)
        knowledge.sampler_time_s += time.perf_counter() - began


def state_sampler_allocator(knowledge: SamplingKnowledge) -> Callable[[ob.StateSpace], ShrinkingStateSampler]:
    """The state sampler allocator for ``knowledge``: a plain callable, as in OMPL's Python demos.

    Wrap it in ``ob.StateSamplerAllocator`` for ``space.setStateSamplerAllocator``. Every call
    makes a new :class:`ShrinkingStateSampler` on the same knowledge and counts it in
    ``knowledge.samplers_allocated``.
    """
    draws = ConfigurationDraws(knowledge)

    def allocate(space: ob.StateSpace) -> ShrinkingStateSampler:
        knowledge.samplers_allocated += 1
        return ShrinkingStateSampler(space, draws)

    return allocate
