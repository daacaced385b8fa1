"""The ceiling samplers: what they hand out (against independent pybullet checks), their fallbacks,
and how the planner keeps their own checks off its books."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from conftest import random_configurations

from shrink_sampler.carving.knowledge import GAUSSIAN_TRIES
from shrink_sampler.cli import main
from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.collision.reports import CollisionReport
from shrink_sampler.experiments.run_files import load_run, run_document, run_path
from shrink_sampler.planning.ceiling_samplers import (
    CEILING_RULES,
    CeilingSampling,
    CeilingSamplingOptions,
    NoAcceptableStateError,
)
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.planning.runs import SAMPLERS, TREE_SAMPLERS, RunSpec, TaskSpec, execute_run, sampling_strategy
from shrink_sampler.robot.model import JOINT_NAMES, configuration_bounds, urdf_path
from shrink_sampler.world import Box, World, WorldOptions, generate_world

#: A range at or above the space's maximum extent (21.8 on the 10 x 6 m floor): RRT* never
#: clips, so each new state is the sample itself (or the goal).
NO_CLIPPING = 25.0


class BaseAndArmLinksReference:
    """Independent check of what arm-oracle must reject: the base, lower arm, forearm and wrist
    links (named here, not through the package's link groups) against every world box.

    Its own pybullet client, the URDF loaded without self-collision, fresh closest-point queries
    per (link, box) pair; none of the package's scene code.
    """

    LINKS = ("base_link", "lower_arm_link", "forearm_link", "wrist_link")

    def __init__(self, world: World) -> None:
        import pybullet
        from pybullet_utils import bullet_client

        self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.robot = self.client.loadURDF(str(urdf_path()), useFixedBase=True)
        joints, links = {}, {}
        for j in range(self.client.getNumJoints(self.robot)):
            info = self.client.getJointInfo(self.robot, j)
            joints[info[1].decode()] = j
            links[info[12].decode()] = j
        self.joints = [joints[name] for name in JOINT_NAMES]
        self.links = [links[name] for name in self.LINKS]
        self.boxes = []
        for box in world.boxes:
            shape = self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[s / 2 for s in box.size])
            self.boxes.append(self.client.createMultiBody(
                0.0, shape, basePosition=box.center, baseOrientation=self.client.getQuaternionFromEuler((0, 0, box.yaw))))

    def collides(self, q: np.ndarray) -> bool:
        for joint, value in zip(self.joints, q):
            self.client.resetJointState(self.robot, joint, float(value))
        return any(p[8] < 0.0 for link in self.links for box in self.boxes
                   for p in self.client.getClosestPoints(self.robot, box, 0.0, linkIndexA=link))

    def close(self) -> None:
        self.client.disconnect()


@pytest.fixture(scope="module")
def reference41(world41):
    reference = BaseAndArmLinksReference(world41)
    yield reference
    reference.close()


@pytest.fixture(scope="module")
def fresh_scene41(world41):
    """A full scene (self-collisions on) of the test's own, not the ceiling's."""
    scene = BulletScene(world41)
    yield scene
    scene.close()


def _ceiling(world, name, seed=0, options=None) -> CeilingSampling:
    return CeilingSampling(world, name, options, rng=np.random.default_rng(seed))


def _handed_out(ceiling: CeilingSampling, rng: np.random.Generator, n: int = 600) -> np.ndarray:
    """States the ceiling hands out through all three draws, as a planner would ask for them."""
    low, high = configuration_bounds(ceiling.world.bounds)
    centers = rng.uniform(low, high, size=(n // 6, 7))
    states = [ceiling.draw() for _ in range(n - 2 * len(centers))]
    states += [ceiling.draw_near(c, 0.4) for c in centers]
    states += [ceiling.draw_gaussian(c, 0.2) for c in centers]
    return np.array(states)


def test_valid_oracle_hands_out_only_states_a_separate_scene_finds_valid(world41, fresh_scene41):
    ceiling = _ceiling(world41, "valid-oracle")
    states = _handed_out(ceiling, np.random.default_rng(1))
    assert not any(fresh_scene41.in_collision(q) for q in states)
    assert ceiling.ceiling_rejections > 0  # it did reject something: the world is not empty
    ceiling.close()


def test_valid_oracle_accepts_exactly_the_collision_free_states(world41, fresh_scene41):
    ceiling = _ceiling(world41, "valid-oracle")
    states = random_configurations(np.random.default_rng(2), 1500, world41.bounds)
    accepted = np.array([ceiling.accepts(q) for q in states])
    expected = np.array([not fresh_scene41.in_collision(q) for q in states])
    np.testing.assert_array_equal(accepted, expected)
    assert 0 < accepted.sum() < len(states)
    assert ceiling.ceiling_checks == len(states) and ceiling.ceiling_rejections == int((~accepted).sum())
    ceiling.close()


def test_arm_oracle_accepts_exactly_the_states_without_base_or_arm_link_box_contact(world41, reference41):
    ceiling = _ceiling(world41, "arm-oracle")
    states = random_configurations(np.random.default_rng(3), 1500, world41.bounds)
    accepted = np.array([ceiling.accepts(q) for q in states])
    np.testing.assert_array_equal(accepted, [not reference41.collides(q) for q in states])
    assert 0 < accepted.sum() < len(states)
    ceiling.close()


def test_arm_oracle_hands_out_no_base_or_arm_contact_but_does_hand_out_hand_collisions(
        world41, reference41, fresh_scene41):
    ceiling = _ceiling(world41, "arm-oracle")
    states = _handed_out(ceiling, np.random.default_rng(4), 1200)
    assert not any(reference41.collides(q) for q in states)
    # Negative control: it is not secretly valid-oracle. Some states it hands out collide, and
    # only by the hand touching a box (within the joint limits no two links of this robot
    # reach each other: no self-collision in 20 000 uniform states, nor on a grid of arm poses).
    colliding = [reports for reports in (fresh_scene41.collisions(q) for q in states) if reports]
    assert colliding
    assert {"self" if r.is_self_collision else r.robot_link for reports in colliding for r in reports} == {"hand_link"}
    ceiling.close()


def _report(robot_link: str, obstacle: str) -> CollisionReport:
    return CollisionReport(configuration=np.zeros(7), robot_link=robot_link, obstacle=obstacle,
                           points_on_obstacle=np.zeros((1, 3)), points_on_robot=np.zeros((1, 3)),
                           distances=np.array([-0.01]))


@pytest.mark.parametrize("reports, arm_oracle_rejects", [
    ([], False),
    ([_report("hand_link", "box:3")], False),
    ([_report("hand_link", "self:base_link")], False),
    ([_report("base_link", "self:wrist_link")], False),  # a self-collision, whichever link reports it
    ([_report("wrist_link", "box:0")], True),
    ([_report("hand_link", "box:1"), _report("base_link", "box:2")], True),
])
def test_the_rules_on_every_kind_of_report(reports, arm_oracle_rejects):
    """Self-collisions cannot be produced with this robot's geometry (see above), so the rules
    are checked on reports too: arm-oracle rejects base and arm links on boxes only."""
    assert CEILING_RULES["arm-oracle"].rejects(reports) == arm_oracle_rejects
    assert CEILING_RULES["valid-oracle"].rejects(reports) == bool(reports)


def test_draw_near_stays_in_its_box_and_falls_back_to_draw_when_the_box_is_all_rejected(world41):
    ceiling = _ceiling(world41, "valid-oracle", options=CeilingSamplingOptions(near_tries=7))
    center = next(q for q in random_configurations(np.random.default_rng(5), 100, world41.bounds)
                  if ceiling.accepts(q))
    for _ in range(50):
        q = ceiling.draw_near(center, 0.3)
        gap = np.abs(q - center)
        gap[[2, 6]] = np.abs((q[[2, 6]] - center[[2, 6]] + math.pi) % (2 * math.pi) - math.pi)
        assert np.all(gap <= 0.3 + 1e-9)
    # The base inside a wall (a box that reaches the floor): every state of a tiny box around it
    # collides, so after near_tries rejections the draw is uniform over all accepted states.
    wall = next(box for box in world41.boxes if box.kind == "wall" and box.z_min <= 0.0)
    inside = np.zeros(7)
    inside[:2] = wall.center[:2]
    ceiling.begin_mission()
    q = ceiling.draw_near(inside, 1e-6)
    assert ceiling.ceiling_rejections >= 7 and ceiling.ceiling_checks == ceiling.ceiling_rejections + 1
    assert np.linalg.norm(q[:2] - inside[:2]) > 1e-3 and ceiling.accepts(q)
    ceiling.begin_mission()
    ceiling.draw_gaussian(inside, 1e-7)
    assert ceiling.ceiling_rejections >= GAUSSIAN_TRIES + 7  # Gaussian, then near, then uniform
    ceiling.close()


def test_a_world_without_acceptable_states_is_a_clear_error():
    # One box over the whole floor (as far as World allows): the base collides wherever it stands.
    world = World(seed=0, width=2.0, length=2.0, wall_height=2.0, wall_thickness=0.1, room_points=[(0.0, 0.0)],
                  boxes=[Box(center=(0.0, 0.0, 1.0), size=(2.0, 2.0, 2.0), yaw=0.0, kind="wall")], gates=[])
    for name in CEILING_RULES:
        ceiling = _ceiling(world, name, options=CeilingSamplingOptions(max_draws=40))
        with pytest.raises(NoAcceptableStateError, match=f"{name} sampler rejected 40 uniform draws in a row"):
            ceiling.draw()
        assert ceiling.ceiling_checks == 40
        ceiling.close()


@pytest.mark.parametrize("make, needle", [
    (lambda w: CeilingSampling(w, "oracle", rng=np.random.default_rng(0)), "ceiling"),
    (lambda w: CeilingSampling(w, "arm-oracle", rng=0), "rng"),
    (lambda w: CeilingSamplingOptions(max_draws=0), "max_draws"),
    (lambda w: CeilingSamplingOptions(near_tries=1.5), "near_tries"),
])
def test_bad_ceiling_arguments_are_refused(world41, make, needle):
    with pytest.raises(ValueError, match=needle):
        make(world41)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_every_sampler_name_builds_its_strategy(world41, sampler):
    strategy = sampling_strategy(RunSpec(TaskSpec("w", 6, 1, 41), 0, sampler, 10, 10.0, "contact"), world41)
    assert (strategy is None) == (sampler == "uniform")
    if strategy is not None:
        assert strategy.name == sampler
        assert isinstance(strategy, CeilingSampling) == (sampler not in TREE_SAMPLERS)


# -- planning with them -----------------------------------------------------------------------

WORLD100 = dict(world_seed=100, rooms=4)


@pytest.fixture(scope="module")
def world100():
    return generate_world(WORLD100["world_seed"], WorldOptions(rooms=WORLD100["rooms"]))


@pytest.fixture(scope="module")
def mission100(world100):
    with BulletScene(world100) as scene:
        return mission_configurations(world100, 1, np.random.default_rng([100, 1]), lambda q: not scene.in_collision(q))


@pytest.fixture(scope="module")
def paired_no_clipping(world100, mission100):
    """Mission 1 of world 100 with uniform and both ceilings, paired on two OMPL seeds, no clipping."""
    results = {}
    for sampler in ("uniform", "arm-oracle", "valid-oracle"):
        for seed in (1, 2):
            strategy = None if sampler == "uniform" else _ceiling(world100, sampler, seed)
            planner = MissionPlanner(world100, PlannerOptions(iterations=120, max_distance=NO_CLIPPING), strategy)
            assert planner.planner_range >= planner.space.getMaximumExtent()
            results[sampler, seed] = planner.plan(mission100[0], mission100[1], seed)
            planner.close()
            if strategy is not None:
                strategy.close()
    return results


def test_valid_oracles_new_states_never_collide_without_clipping(paired_no_clipping):
    """Without clipping the new state is the sample (or the valid goal), so only motions fail."""
    for seed in (1, 2):
        valid = paired_no_clipping["valid-oracle", seed]
        assert valid.rejected_invalid_state == 0
        assert valid.rejected_nodes == valid.rejected_failed_motion
        assert paired_no_clipping["uniform", seed].rejected_invalid_state > 0  # the control can fail


def test_ceilings_reject_fewer_nodes_than_uniform(paired_no_clipping):
    for seed in (1, 2):
        uniform = paired_no_clipping["uniform", seed].rejected_nodes
        for ceiling in ("arm-oracle", "valid-oracle"):
            result = paired_no_clipping[ceiling, seed]
            assert result.iterations == 120 and result.sampler == ceiling
            assert result.rejected_nodes < uniform
            assert result.extra["ceiling_checks"] > 0


class CountingScene:
    """Hands every query to a scene and counts it; optionally advances a fake clock first."""

    def __init__(self, scene, clock: list[float] | None = None, tick: float = 0.0) -> None:
        self.scene, self.clock, self.tick, self.calls = scene, clock, tick, 0

    def collisions(self, q):
        self.calls += 1
        if self.clock is not None:
            self.clock[0] += self.tick
        return self.scene.collisions(q)

    def in_collision(self, q):
        return bool(self.collisions(q))


def test_the_ceilings_checks_are_neither_planner_checks_nor_planning_time(world100, mission100, monkeypatch):
    """With clocks that advance only inside the ceiling's own checks, planning took no time at all."""
    tick = 2.0 ** -10  # exact in binary, so sums of ticks are exact
    clock = [1000.0]
    ceiling = _ceiling(world100, "valid-oracle")
    ceiling_scene = ceiling.scene
    ceiling.scene = CountingScene(ceiling_scene, clock, tick)
    planner_scene = BulletScene(world100)
    counting = CountingScene(planner_scene)
    # Discrete motion checks: every planner query is then a state check the counting scene sees.
    planner = MissionPlanner(world100, PlannerOptions(iterations=60, motion_check="discrete"), ceiling, scene=counting)
    monkeypatch.setattr(time, "process_time", lambda: clock[0])
    monkeypatch.setattr(time, "perf_counter", lambda: clock[0])
    try:
        result = planner.plan(mission100[0], mission100[1], 3)
    finally:
        monkeypatch.undo()
        planner.close()
        planner_scene.close()
        ceiling_scene.close()
    checks = ceiling.scene.calls
    assert checks > 60 * 0.9  # about one check per non-goal-bias iteration, more for rejections
    assert result.extra["ceiling_checks"] == checks
    assert result.collision_checks == counting.calls - 2  # all but the start and goal checks of plan()
    assert result.extra["ceiling_cpu_s"] == result.extra["ceiling_time_s"] == checks * tick
    assert result.planning_cpu_s == 0.0 and result.planning_time_s == 0.0
    assert result.extra["sampler_time_s"] == 0.0
    if result.first_solution_cpu_s is not None:
        assert result.first_solution_cpu_s == result.first_solution_time_s == 0.0


def test_ceilings_refuse_a_time_budget(world100):
    with _ceiling(world100, "arm-oracle") as ceiling:
        with pytest.raises(ValueError, match="arm-oracle sampler runs on iteration budgets only"):
            MissionPlanner(world100, PlannerOptions(iterations=100, time_budget_s=2.0), ceiling)


def test_a_ceiling_run_follows_the_seed_convention_and_its_run_file_loads(world100, tmp_path):
    """execute_run builds the ceiling from the run's sampler generator; its file needs no carved region."""
    spec = RunSpec(TaskSpec("w", 4, 1, 100), 3, "arm-oracle", 40, 60.0, "contact")
    result = execute_run(spec)
    with _ceiling(world100, "arm-oracle", [100, 3, 2]) as ceiling:
        planner = MissionPlanner(world100, PlannerOptions(iterations=40, time_limit_s=60.0), ceiling)
        expected = planner.plan_sequence(result.configurations, spec.ompl_seed)
        planner.close()
    drop = lambda m: {k: v for k, v in m.to_dict().items() if not k.endswith("_s")}  # noqa: E731
    assert [drop(m) for m in result.missions] == [drop(m) for m in expected]
    document = run_document(result)
    assert document["carved_mask"] is None
    assert document["missions"][0]["ceiling_checks"] > 0 and "ceiling_cpu_s" in document["missions"][0]
    path = run_path(tmp_path, spec)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(document))
    assert load_run(path, spec) is not None


def test_plan_json_carries_the_ceiling_fields(capsys):
    assert main(["plan", "--seed", "100", "--rooms", "4", "--goals", "1", "--iterations", "30",
                 "--sampler", "valid-oracle", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    mission = document["missions"][0]
    assert document["sampler"] == mission["sampler"] == document["spec"]["sampler"] == "valid-oracle"
    assert mission["ceiling_checks"] >= mission["ceiling_rejections"] >= 0 and mission["ceiling_checks"] > 0
    assert mission["ceiling_cpu_s"] >= 0.0 and mission["ceiling_time_s"] >= 0.0


@pytest.mark.parametrize("option", ["--save-tree", "--load-tree"])
def test_ceilings_have_no_tree_to_save_or_load(tmp_path, option, capsys):
    assert main(["plan", "--seed", "100", "--rooms", "4", "--goals", "1", "--iterations", "5",
                 "--sampler", "valid-oracle", option, str(tmp_path / "t.sst")]) == 2
    assert "valid-oracle sampler" in capsys.readouterr().err
