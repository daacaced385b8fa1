"""RRT* really is RRT*: it rewires at the default range, and the instrumented counts are right.

The reference for ``rewires`` is independent of the motion validator: OMPL's own planner data,
read after every iteration, and the parent of every vertex compared with the iteration before.
"""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.ompl_adapter.bindings import ob, og, ou
from shrink_sampler.ompl_adapter.seeding import seed_ompl
from shrink_sampler.ompl_adapter.state_space import array_to_state, state_to_list
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.world import generate_world


@pytest.fixture(scope="module")
def world():
    return generate_world(41)


def _configurations(world, planner, goals=1):
    return mission_configurations(world, goals, np.random.default_rng([41, 1]),
                                  lambda q: not planner.scene.in_collision(q))


def _parents(planner) -> dict[tuple[float, ...], tuple[float, ...] | None]:
    """Vertex -> parent vertex, both as state tuples, from OMPL's planner data."""
    data = ob.PlannerData(planner.getSpaceInformation())
    planner.getPlannerData(data)
    keys = [tuple(state_to_list(data.getVertex(i).getState())) for i in range(data.numVertices())]
    parents: dict[tuple[float, ...], tuple[float, ...] | None] = {key: None for key in keys}
    for i in range(data.numVertices()):
        edges = ou.vectorUint()
        data.getEdges(i, edges)
        for child in edges:
            parents[keys[child]] = keys[i]
    return parents


def test_rewires_equal_parent_changes_in_ompl_planner_data(world):
    mission_planner = MissionPlanner(world, PlannerOptions(iterations=120))
    try:
        start, goal = _configurations(world, mission_planner)
        si = mission_planner.space_information
        validator = mission_planner.motion_validator
        validator.reset()
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(array_to_state(mission_planner.space, start),
                                   array_to_state(mission_planner.space, goal))
        planner = og.RRTstar(si)
        planner.setRange(mission_planner.planner_range)
        planner.setGoalBias(0.05)
        planner.setProblemDefinition(pdef)
        planner.setup()
        seed_ompl(11)
        previous: dict = {}
        changes = [0]
        iteration = [0]

        def should_stop() -> bool:
            # Called once at the top of every loop pass: compare with the tree one pass ago.
            nonlocal previous
            current = _parents(planner)
            changes[0] += sum(1 for key, parent in previous.items() if current.get(key, parent) != parent)
            previous = current
            validator.begin_iteration()
            iteration[0] += 1
            return iteration[0] > 120

        planner.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(should_stop)))
        assert changes[0] > 0
        assert validator.counters.rewires == changes[0]
        assert validator.counters.rewire_checks >= validator.counters.rewires
    finally:
        mission_planner.close()


@pytest.mark.slow
def test_standard_mission_with_default_options_rewires(world):
    """Default options (OMPL's default range) must give RRT*, not RRT."""
    planner = MissionPlanner(world)
    try:
        result = planner.plan(*_configurations(world, planner), seed=3)
    finally:
        planner.close()
    assert result.range == pytest.approx(0.2 * planner.space.getMaximumExtent())
    assert result.rewires > 0
    assert result.parent_checks > 0


def test_rejected_iterations_split_into_state_and_motion_failures(world):
    planner = MissionPlanner(world, PlannerOptions(iterations=200))
    try:
        result = planner.plan(*_configurations(world, planner), seed=5)
    finally:
        planner.close()
    assert result.rejected_invalid_state + result.rejected_failed_motion == result.rejected_nodes
    assert sum(result.rejected_state_groups.values()) == result.rejected_invalid_state
    assert set(result.rejected_state_groups) <= {"base", "arm", "hand", "base+arm", "base+hand", "arm+hand",
                                                 "base+arm+hand"}


def test_short_range_plans_like_rrt(world):
    """At range 1.5 the new state sits at the range from its nearest vertex, so no other
    neighbour is closer than the range: no parent or rewire check ever happens (why the
    default range is OMPL's own)."""
    planner = MissionPlanner(world, PlannerOptions(iterations=150, max_distance=1.5))
    try:
        result = planner.plan(*_configurations(world, planner), seed=5)
    finally:
        planner.close()
    assert result.rewires == 0
    assert result.motion_checks == result.iterations


def test_cpu_time_budget_ends_the_mission(world):
    planner = MissionPlanner(world, PlannerOptions(iterations=None, time_budget_s=0.3))
    try:
        result = planner.plan(*_configurations(world, planner), seed=5)
    finally:
        planner.close()
    assert result.planning_cpu_s >= 0.3
    assert 0 < result.iterations < 10**6


def test_iteration_budget_ends_first_when_smaller(world):
    planner = MissionPlanner(world, PlannerOptions(iterations=40, time_budget_s=60.0))
    try:
        result = planner.plan(*_configurations(world, planner), seed=5)
    finally:
        planner.close()
    assert result.iterations == 40


def test_a_mission_needs_a_budget():
    with pytest.raises(ValueError, match="needs a budget"):
        PlannerOptions(iterations=None)
    with pytest.raises(ValueError, match="time_budget_s"):
        PlannerOptions(time_budget_s=-1.0)


@pytest.mark.parametrize("planner_name", ["RRTstar", "RRT"])
def test_start_equal_to_goal_is_solved_at_once(world, planner_name):
    planner = MissionPlanner(world, PlannerOptions(iterations=50, planner=planner_name))
    try:
        start, _ = _configurations(world, planner)
        result = planner.plan(start, start, seed=5)
    finally:
        planner.close()
    assert result.solved
    assert result.path_length == pytest.approx(0.0, abs=1e-12)
    assert result.iterations == 0 and result.rejected_nodes == 0
    assert result.first_solution_iteration == 0
    np.testing.assert_allclose(result.path[0], start)
    np.testing.assert_allclose(result.path[-1], start)
