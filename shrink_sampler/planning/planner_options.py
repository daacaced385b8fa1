"""How each mission is planned: the planner and its settings.

Kept apart from :class:`~shrink_sampler.planning.mission_planner.MissionPlanner` (which needs
OMPL and pybullet) so that run specs, suites and reports can state and validate planner
settings without importing either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PLANNERS = ("RRTstar", "RRT", "RRTConnect")


@dataclass(frozen=True)
class PlannerOptions:
    """How each mission is planned.

    Attributes
    ----------
    iterations : int
        RRT* iteration budget per mission (the paper used 1000).
    time_limit_s : float
        Wall-time cap per mission, a safety net on top of the budget.
    goal_bias : float
        Probability of sampling the goal (the paper's 5 %).
    max_distance : float
        RRT*'s range: the longest extension, in OMPL's metric.
    planner : str
        One of ``PLANNERS``; RRTstar is the subject, the others check the sampler plugs in.
    longest_valid_segment : float
        Motion-check resolution, see :class:`StateSpaceOptions`.
    """

    iterations: int = 1000
    time_limit_s: float = 120.0
    goal_bias: float = 0.05
    max_distance: float = 1.5
    planner: str = "RRTstar"
    longest_valid_segment: float = 0.04

    def __post_init__(self) -> None:
        if not isinstance(self.iterations, (int, np.integer)) or self.iterations < 1:
            raise ValueError(f"iterations must be a positive integer, got {self.iterations!r}")
        if not (self.time_limit_s > 0 and math.isfinite(self.time_limit_s)):
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias must lie in [0, 1], got {self.goal_bias}")
        if not (self.max_distance > 0 and math.isfinite(self.max_distance)):
            raise ValueError(f"max_distance must be positive, got {self.max_distance}")
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}, got {self.planner!r}")
