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

#: How a motion is checked: ``discrete`` = OMPL's own, every state at the space's resolution;
#: ``certified`` = stretches proven free by clearance certificates, discrete where the clearance
#: is too low (:mod:`shrink_sampler.ompl_adapter.certified_motion_validator`).
MOTION_CHECKS = ("discrete", "certified")


@dataclass(frozen=True)
class PlannerOptions:
    """How each mission is planned.

    Attributes
    ----------
    iterations : int or None
        RRT* iteration budget per mission (the paper used 1000); None for no iteration budget
        (then ``time_budget_s`` must be set).
    time_budget_s : float or None
        CPU-time budget per mission in seconds (process time of ``solve``, which other load on
        the machine does not inflate); with ``iterations`` too, whichever ends first. Users
        compare planners at equal time, so equal-time studies set this.
    time_limit_s : float
        Wall-time cap per mission, a safety net on top of the budgets.
    goal_bias : float
        Probability of sampling the goal (the paper's 5 %).
    max_distance : float or None
        RRT*'s range: the longest extension, in OMPL's metric. None is OMPL's own default,
        0.2 x the space's maximum extent (4.36 for the 10 x 6 m floor). With k-nearest RRT*, a
        neighbour is only connected or rewired when it is closer than the range, and the new
        state sits exactly at the range whenever the sample is farther: a short range (1.5)
        makes RRT* almost never rewire, i.e. it plans like RRT (``docs/results.md``).
    planner : str
        One of ``PLANNERS``; RRTstar is the subject, the others check the sampler plugs in.
    longest_valid_segment : float
        Motion-check resolution, see :class:`StateSpaceOptions`.
    motion_check : str
        One of ``MOTION_CHECKS``. The default, ``certified``, was chosen by measurement at equal
        time (``docs/results.md``, "Choosing the defaults"): more missions solved, earlier
        first solutions and shorter paths than OMPL's discrete check, at identical soundness
        guarantees (stronger: no tunnelling between resolution states).
    """

    iterations: int | None = 1000
    time_limit_s: float = 120.0
    goal_bias: float = 0.05
    max_distance: float | None = None
    planner: str = "RRTstar"
    longest_valid_segment: float = 0.04
    time_budget_s: float | None = None
    motion_check: str = "certified"

    def __post_init__(self) -> None:
        if self.iterations is not None and (isinstance(self.iterations, bool)
                                            or not isinstance(self.iterations, (int, np.integer))
                                            or self.iterations < 1):
            raise ValueError(f"iterations must be a positive integer or None, got {self.iterations!r}")
        if self.time_budget_s is not None and not (self.time_budget_s > 0 and math.isfinite(self.time_budget_s)):
            raise ValueError(f"time_budget_s must be a positive number or None, got {self.time_budget_s}")
        if self.iterations is None and self.time_budget_s is None:
            raise ValueError("a mission needs a budget: set iterations, time_budget_s or both")
        if not (self.time_limit_s > 0 and math.isfinite(self.time_limit_s)):
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias must lie in [0, 1], got {self.goal_bias}")
        if self.max_distance is not None and not (self.max_distance > 0 and math.isfinite(self.max_distance)):
            raise ValueError(f"max_distance must be positive or None (OMPL's default), got {self.max_distance}")
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}, got {self.planner!r}")
        if self.motion_check not in MOTION_CHECKS:
            raise ValueError(f"motion_check must be one of {MOTION_CHECKS}, got {self.motion_check!r}")
