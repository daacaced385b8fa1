"""OMPL's planners and objectives for the missions: how each ``PlannerOptions.planner`` is built.

Every planner plans for path length (OMPL's metric on SE2 x R^3 x SO2). Two objectives express it:

- ``ob.PathLengthOptimizationObjective`` (OMPL's default) for every planner that does not sample
  informed sets;
- :class:`RejectionInformedPathLength` for InformedRRTstar and BIT*: OMPL's path-length objective
  allocates ``PathLengthDirectInfSampler``, which refuses this compound space at setup
  ("only supports RealVector, SE2, SE3, Dubins, and ReedsShepp"), and a Python-made informed
  sampler cannot be handed back to C++ (no converter for ``InformedSamplerPtr``). OMPL's
  state-cost integral objective with its default unit state cost and no interpolation costs a
  motion ``(1 + 1) / 2 * distance`` = its length, so it is the same objective, and its informed
  sampler is OMPL's ``RejectionInfSampler`` (the base class's default). Its motion-cost
  heuristic is the distance (admissible: it is the cost of the straight motion, the cheapest
  between two states) and its cost-to-go the distance to the goal, so the informed set is the
  prolate hyperspheroid of direct sampling, reached by rejection. ``RejectionInfSampler`` draws
  from the space's state sampler, so a custom sampler (the shrinking one) is used: draws are
  uniform over the informed set less what that sampler never proposes.

With ``stop_at_first_solution`` the objective's cost threshold is infinite: any path satisfies
it, so every planner returns at its first exact solution.
"""

from __future__ import annotations

import math

from shrink_sampler.ompl_adapter.bindings import ob, og
from shrink_sampler.planning.planner_options import (
    GOAL_BIAS_PLANNERS,
    INFORMED_PLANNERS,
    RANGE_PLANNERS,
    PlannerOptions,
)


class RejectionInformedPathLength(ob.StateCostIntegralObjective):
    """Path length, with informed sets sampled by rejection (see the module docstring).

    The heuristic crosses into Python once per call; only the informed planners ask for it.
    """

    def __init__(self, space_information: ob.SpaceInformation) -> None:
        super().__init__(space_information, False)
        self._space_information = space_information
        self.setCostToGoHeuristic(ob.CostToGoHeuristic(ob.goalRegionCostToGo))

    def motionCostHeuristic(self, s1, s2) -> ob.Cost:  # noqa: N802 (OMPL's name)
        return ob.Cost(self._space_information.distance(s1, s2))


def make_objective(space_information: ob.SpaceInformation, options: PlannerOptions) -> ob.OptimizationObjective:
    """The path-length objective of ``options.planner``, with an infinite cost threshold when the
    mission stops at its first solution (else OMPL's default: never satisfied, plan to the budget)."""
    if options.planner in INFORMED_PLANNERS:
        objective = RejectionInformedPathLength(space_information)
    else:
        objective = ob.PathLengthOptimizationObjective(space_information)
    if options.stop_at_first_solution:
        objective.setCostThreshold(ob.Cost(math.inf))
    return objective


def make_planner(space_information: ob.SpaceInformation, options: PlannerOptions, planner_range: float) -> ob.Planner:
    """A new ``og.<options.planner>`` with the range and goal bias where the planner takes them."""
    name = options.planner
    planner = getattr(og, name)(space_information)
    if name in RANGE_PLANNERS:
        planner.setRange(planner_range)
    if name in GOAL_BIAS_PLANNERS:
        planner.setGoalBias(options.goal_bias)
    return planner
