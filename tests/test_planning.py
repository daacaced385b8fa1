"""Missions with OMPL's RRT*: metrics, determinism, chaining, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.seeding import mission_seed
from shrink_sampler.ompl_adapter.state_space import state_to_array
from shrink_sampler.planning.mission_planner import MissionInterrupted, MissionPlanner, PlannerOptions
from shrink_sampler.planning.missions import mission_configurations, mission_number
from shrink_sampler.robot.model import ARM_JOINT_LIMITS

#: The missions below (one solved in 300 iterations through several states, one unsolved) were
#: picked at this range; at OMPL's default range the first is one straight motion.
RANGE = 1.5


@pytest.fixture(scope="module")
def planner(world41):
    planner = MissionPlanner(world41, PlannerOptions(iterations=300, max_distance=RANGE))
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


class RecordingScene:
    """Hands every collision query to a real scene and keeps each answer, in order."""

    def __init__(self, scene) -> None:
        self.scene = scene
        self.answers: list[list] = []

    def collisions(self, q):
        reports = self.scene.collisions(q)
        self.answers.append(reports)
        return reports


def _ompl_distance(a: np.ndarray, b: np.ndarray) -> float:
    """OMPL's metric on SE2 x R^3 x SO2, written out: SE2 = R^2 + 0.5 * SO2, subspace weights 1."""
    def angle(u: float, v: float) -> float:
        return abs((u - v + math.pi) % (2 * math.pi) - math.pi)

    return (math.hypot(a[0] - b[0], a[1] - b[1]) + 0.5 * angle(a[2], b[2])
            + float(np.linalg.norm(a[3:6] - b[3:6])) + angle(a[6], b[6]))


def _deterministic(result) -> dict:
    """A mission's fields without the clock's and the mission index."""
    return {k: v for k, v in result.to_dict().items() if not k.endswith("_s") and k != "mission"}


@pytest.fixture(scope="module")
def next_door(world41, configurations):
    """A mission RRT* solves within 300 iterations (seed 2): from the start's room (3) to the
    room next door (5), arm leaning forward below every lintel."""
    start = configurations[0]
    points = np.asarray(world41.room_points)
    assert int(np.argmin(np.linalg.norm(points - start[:2], axis=1))) == 3 and (3, 5) in world41.adjacency
    goal = np.zeros(7)
    goal[:2] = points[5]
    goal[3] = 1.2
    return start, goal


@pytest.mark.slow
def test_metrics_of_a_solved_mission_match_what_happened(world41, scene41, next_door, monkeypatch):
    start, goal = next_door
    recording = RecordingScene(scene41)
    # Discrete motion checks: every query of the planner is then a state check the recording sees.
    planner = MissionPlanner(world41, PlannerOptions(iterations=300, max_distance=RANGE, motion_check="discrete"),
                             scene=recording)
    try:
        result = planner.plan(start, goal, seed=2)
        data = ob.PlannerData(planner.space_information)
        planner.planner.getPlannerData(data)  # the OMPL planner of the mission
        vertices = [state_to_array(data.getVertex(i).getState()) for i in range(data.numVertices())]
    finally:
        planner.close()

    assert result.solved
    assert result.iterations == 300  # RRT* keeps improving until the budget is spent
    assert 1 <= result.first_solution_iteration <= result.iterations
    path = np.asarray(result.path, dtype=float)
    assert len(path) >= 3
    np.testing.assert_allclose(path[0], start, atol=1e-9)
    np.testing.assert_allclose(path[-1], goal, atol=1e-9)
    assert result.path_length == pytest.approx(sum(_ompl_distance(a, b) for a, b in zip(path, path[1:])),
                                               rel=1e-9)
    assert all(scene41.collisions(q) == [] for q in path)

    # The counters against every answer the scene gave (the first two: start and goal).
    during = recording.answers[2:]
    assert recording.answers[:2] == [[], []]
    assert result.collision_checks == len(during)
    assert result.collisions == sum(1 for reports in during if reports)
    on_boxes = [[r for r in reports if r.obstacle.startswith("box:")] for reports in during]
    assert result.base_collisions == sum(any(r.robot_link == "base_link" for r in hits) for hits in on_boxes)
    assert result.arm_collisions == sum(any(r.robot_link != "base_link" for r in hits) for hits in on_boxes)
    assert result.self_collisions == sum(any(r.obstacle.startswith("self:") for r in reports) for reports in during)
    assert result.base_collisions > 0 and result.collisions < result.collision_checks

    # Rejected nodes against RRT*'s own tree: every iteration that did not add a vertex.
    assert len(vertices) > 1 and all(scene41.collisions(q) == [] for q in vertices)
    assert result.rejected_nodes == result.iterations - (len(vertices) - 1)
    assert 0 < result.rejected_nodes <= result.collisions


def test_unsolved_mission_has_no_path_metrics(planner, configurations):
    # Across the map in 300 iterations: not solved with this seed.
    result = planner.plan(configurations[0], configurations[1], seed=1)
    assert not result.solved
    assert result.first_solution_iteration is None and result.path_length is None
    assert result.path == []
    assert result.iterations == 300 and 0 < result.rejected_nodes <= result.collisions


def test_same_seed_same_mission(world41, configurations):
    results = []
    for _ in range(2):
        planner = MissionPlanner(world41, PlannerOptions(iterations=150, max_distance=RANGE))
        try:
            results.append(planner.plan(configurations[0], configurations[1], seed=7).to_dict())
        finally:
            planner.close()
    timings = [k for k in results[0] if k.endswith("_s")]
    assert {"planning_time_s", "planning_cpu_s", "time_split_s"} <= set(timings)
    assert [{k: v for k, v in r.items() if k not in timings} for r in results] == \
        [{k: v for k, v in results[0].items() if k not in timings}] * 2


@pytest.mark.slow
def test_sequence_chains_goals_and_seeds_per_mission(world41, planner, configurations):
    first = planner.missions_planned
    results = planner.plan_sequence(configurations, seed=3)
    assert [r.mission for r in results] == [first, first + 1]
    for k, result in enumerate(results):
        np.testing.assert_allclose(result.start, configurations[k])
        np.testing.assert_allclose(result.goal, configurations[k + 1])
    # Mission 1 alone, in a fresh planner seeded with mission_seed(3, 1), is the same mission.
    fresh = MissionPlanner(world41, PlannerOptions(iterations=300, max_distance=RANGE))
    try:
        alone = fresh.plan(configurations[1], configurations[2], seed=mission_seed(3, 1))
    finally:
        fresh.close()
    assert _deterministic(alone) == _deterministic(results[1])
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


class StopAfter:
    """A stop request that turns true at its ``calls``-th question (the planner asks per iteration)."""

    def __init__(self, calls: int) -> None:
        self.calls = calls
        self.asked = 0

    def __call__(self) -> bool:
        self.asked += 1
        return self.asked >= self.calls


def test_a_stop_request_ends_the_mission_and_keeps_the_finished_ones(world41, configurations):
    uninterrupted = MissionPlanner(world41, PlannerOptions(iterations=300, max_distance=RANGE))
    try:
        reference = uninterrupted.plan_sequence(configurations[:2], seed=3)
    finally:
        uninterrupted.close()
    planner = MissionPlanner(world41, PlannerOptions(iterations=300, max_distance=RANGE))
    try:
        # Mission 1 asks once before it starts and at each of its 301 termination checks
        # (300 iterations and the one that ends the loop); mission 2 stops at its 50th.
        stop = StopAfter(1 + 301 + 1 + 50)
        results = planner.plan_sequence(configurations, seed=3, stop_requested=stop)
        assert stop.asked == stop.calls  # asked every iteration, and no more once it said stop
        assert len(results) == 1 and planner.missions_planned == 1
        assert _deterministic(results[0]) == _deterministic(reference[0])
        with pytest.raises(MissionInterrupted, match="mission 2 was stopped at iteration 49"):
            planner.plan(configurations[1], configurations[2], seed=mission_seed(3, 1),
                         stop_requested=StopAfter(50))
        assert planner.plan_sequence(configurations, seed=3, stop_requested=lambda: True) == []
    finally:
        planner.close()


def test_mission_numbers_count_from_one():
    assert [mission_number(k) for k in range(3)] == [1, 2, 3]
