"""Missions with OMPL's RRT*: metrics, determinism, chaining, errors."""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions, mission_seed
from shrink_sampler.robot.model import ARM_JOINT_LIMITS


@pytest.fixture(scope="module")
def planner(world41):
    planner = MissionPlanner(world41, PlannerOptions(iterations=300))
    yield planner
    planner.close()


@pytest.fixture(scope="module")
def configurations(world41, planner):
    return mission_configurations(world41, 2, np.random.default_rng([41, 1]),
                                  lambda q: not planner.scene.in_collision(q))


def test_mission_configurations_follow_the_rules(world41, planner, configurations):
    points = np.asarray(world41.room_points)
    start = configurations[0]
    assert np.all(start[2:] == 0.0)
    assert np.min(np.linalg.norm(points - start[:2], axis=1)) == 0.0
    rooms = [int(np.argmin(np.linalg.norm(points - q[:2], axis=1))) for q in configurations]
    assert all(a != b for a, b in zip(rooms, rooms[1:]))
    limits = np.asarray(ARM_JOINT_LIMITS)
    for q in configurations[1:]:
        assert np.all((q[3:6] >= limits[:, 0]) & (q[3:6] <= limits[:, 1]))
        assert -np.pi <= q[2] < np.pi and -np.pi <= q[6] < np.pi
        assert not planner.scene.in_collision(q)
    again = mission_configurations(world41, 2, np.random.default_rng([41, 1]),
                                   lambda q: not planner.scene.in_collision(q))
    np.testing.assert_array_equal(again, configurations)


def test_metrics_are_consistent(planner, configurations):
    result = planner.plan(configurations[0], configurations[1], seed=1)
    assert result.iterations == 300
    assert 0 <= result.rejected_nodes <= result.iterations
    # Every rejected iteration failed at least one collision check.
    assert result.rejected_nodes <= result.collisions <= result.collision_checks
    assert result.collisions >= result.base_collisions
    assert result.planning_time_s > 0
    if result.solved:
        path = result.path_array()
        np.testing.assert_allclose(path[0], configurations[0], atol=1e-9)
        np.testing.assert_allclose(path[-1], configurations[1], atol=1e-9)
        assert 1 <= result.first_solution_iteration <= result.iterations
        steps = np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1).sum()
        assert result.path_length >= steps - 1e-9  # the metric adds yaw and arm terms
    else:
        assert result.first_solution_iteration is None and result.path_length is None


def test_same_seed_same_mission(world41, configurations):
    results = []
    for _ in range(2):
        planner = MissionPlanner(world41, PlannerOptions(iterations=150))
        try:
            results.append(planner.plan(configurations[0], configurations[1], seed=7).to_dict())
        finally:
            planner.close()
    for key in ("planning_time_s", "planning_cpu_s", "first_solution_time_s"):
        for r in results:
            r.pop(key)
    assert results[0] == results[1]


def test_sequence_chains_goals_and_seeds_per_mission(planner, configurations):
    results = planner.plan_sequence(configurations, seed=3)
    assert [r.mission for r in results][-2:] == [results[-2].mission, results[-2].mission + 1]
    np.testing.assert_allclose(results[0].goal, configurations[1])
    np.testing.assert_allclose(results[1].start, configurations[1])
    assert mission_seed(3, 0) != mission_seed(3, 1)


def test_start_in_collision_is_named(world41, planner, configurations):
    wall = next(b for b in world41.boxes if b.kind == "wall" and b.size[0] > 0.5)
    bad = np.zeros(7)
    bad[:2] = wall.center[:2]
    with pytest.raises(ValueError, match="start configuration .* in collision .*base_link hits box"):
        planner.plan(bad, configurations[1], seed=1)
    with pytest.raises(ValueError, match="goal configuration"):
        planner.plan(configurations[0], bad, seed=1)


def test_out_of_bounds_start_is_named(planner, configurations):
    bad = configurations[0].copy()
    bad[1] = 7.0
    with pytest.raises(ValueError, match="base_y"):
        planner.plan(bad, configurations[1], seed=1)


@pytest.mark.parametrize("kwargs,match", [
    ({"iterations": 0}, "iterations"), ({"goal_bias": 1.5}, "goal_bias"),
    ({"planner": "PRM"}, "planner"), ({"max_distance": -1.0}, "max_distance"),
])
def test_bad_planner_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlannerOptions(**kwargs)


def test_bad_goal_count(world41, planner):
    with pytest.raises(ValueError, match="goals"):
        mission_configurations(world41, 0, np.random.default_rng(0), lambda q: True)
