"""Seeding OMPL: its global RNG, and the seed of each mission of a run.

OMPL draws from one process-wide RNG; planners made after :func:`seed_ompl` are deterministic.
"""

from __future__ import annotations

import numpy as np

from shrink_sampler.ompl_adapter.bindings import ou


def seed_ompl(seed: int) -> None:
    """Seed OMPL's global RNG so that planners made afterwards are deterministic.

    OMPL logs an error when reseeding after its first random number, yet reseeds all the
    same (checked: equal seeds give equal paths in one process); the message is only noise.
    """
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
    finally:
        ou.setLogLevel(level)


def mission_seed(seed: int, mission: int) -> int:
    """OMPL seed of mission ``mission`` in a run seeded with ``seed`` (stable across versions)."""
    return int(np.random.SeedSequence([int(seed), 7919, int(mission)]).generate_state(1)[0])
