"""How each mission is planned: the planner and its settings.

Kept apart from :class:`~shrink_sampler.planning.mission_planner.MissionPlanner` (which needs
OMPL and pybullet) so that run specs, suites and reports can state and validate planner
settings without importing either.
"""

from __future__ import annotations

from dataclasses import dataclass

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.validation import require_bool, require_choice, require_integer, require_number

#: OMPL's geometric planners a mission can be planned with. RRTstar is the subject; the others
#: are what a user compares it with.
PLANNERS = ("RRTstar", "RRT", "RRTConnect", "LazyPRMstar", "PRMstar", "InformedRRTstar", "BITstar")

#: The planner ``demo`` recommends for successive missions in one world: of the planner and
#: sampler pairings of ``scenarios/first_solution.json`` the fastest to first solutions, with
#: the shrinking sampler (README, "What it buys").
RECOMMENDED_PLANNER = "LazyPRMstar"

#: Planners whose roadmap is kept across the missions of one run (``clearQuery`` between
#: missions): what they learn of C-free carries over as the sampler's knowledge does.
ROADMAP_PLANNERS = ("LazyPRMstar", "PRMstar")

#: Planners that sample informed sets. On the compound SE2 x R^3 x SO2 space OMPL's direct
#: path-length informed sampler refuses to start ("PathLengthDirectInfSampler only supports
#: RealVector, SE2, SE3, Dubins, and ReedsShepp"), so they plan under a path-length objective
#: whose informed sets are rejection-sampled (:mod:`shrink_sampler.planning.ompl_planners`):
#: OMPL's rejection sampler draws from the space's state sampler (the custom one, when the space
#: has one) until a draw lies in the informed set, so with the shrinking sampler their draws are
#: uniform over the informed set less the carved space.
INFORMED_PLANNERS = ("InformedRRTstar", "BITstar")

#: Planners that do not optimise: they end every mission at their first solution.
FIRST_SOLUTION_PLANNERS = ("RRT", "RRTConnect")

#: Planners with RRT*'s loop, for which ``rejected_nodes = iterations - (vertices - 1)`` holds
#: (one new state per iteration at most, nothing pruned).
TREE_COUNTING_PLANNERS = ("RRTstar", "RRT")

#: Planners that take a goal bias (``setGoalBias``).
GOAL_BIAS_PLANNERS = ("RRTstar", "RRT", "InformedRRTstar")

#: Planners that take a range (``setRange``).
RANGE_PLANNERS = ("RRTstar", "RRT", "RRTConnect", "LazyPRMstar", "InformedRRTstar")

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
        One of ``PLANNERS``; RRTstar is the subject, the others are what a user compares it with
        (``ROADMAP_PLANNERS`` keep their roadmap across missions, ``INFORMED_PLANNERS`` sample
        informed sets by rejection). The range applies to ``RANGE_PLANNERS``, the goal bias to
        ``GOAL_BIAS_PLANNERS``.
    longest_valid_segment : float
        Motion-check resolution, see :class:`StateSpaceOptions`.
    motion_check : str
        One of ``MOTION_CHECKS``. The default, ``certified``, was chosen by measurement at equal
        time (``docs/results.md``, "Choosing the defaults"): more missions solved, earlier
        first solutions and shorter paths than OMPL's discrete check, at identical soundness
        guarantees (stronger: no tunnelling between resolution states).
    stop_at_first_solution : bool
        End each mission at its first exact solution: the objective's cost threshold is
        infinite, so any path satisfies it and every OMPL planner stops there. The budgets still
        cap a mission that finds none.
    """

    iterations: int | None = 1000
    time_limit_s: float = 120.0
    goal_bias: float = 0.05
    max_distance: float | None = None
    planner: str = "RRTstar"
    longest_valid_segment: float = 0.04
    time_budget_s: float | None = None
    motion_check: str = "certified"
    stop_at_first_solution: bool = False

    def __post_init__(self) -> None:
        if self.iterations is not None:
            require_integer("iterations", self.iterations, minimum=1)
        if self.time_budget_s is not None:
            require_number("time_budget_s", self.time_budget_s, positive=True)
        if self.iterations is None and self.time_budget_s is None:
            raise ConfigurationError("a mission needs a budget: set iterations, time_budget_s or both")
        require_number("time_limit_s", self.time_limit_s, positive=True)
        require_number("goal_bias", self.goal_bias, minimum=0.0, maximum=1.0)
        if self.max_distance is not None:
            require_number("max_distance", self.max_distance, positive=True)
        require_choice("planner", self.planner, PLANNERS)
        require_choice("motion_check", self.motion_check, MOTION_CHECKS)
        require_bool("stop_at_first_solution", self.stop_at_first_solution)

