"""The ``arm`` rule's known boxes: which configurations certainly put an arm link into one.

References: a dense walk along the link axes from the DH forward kinematics
(``test_cell_kinematics.reference_points``, 400 points a link), and an independent pybullet
check of the whole robot (``conftest.RobotWorldChecker``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import RobotWorldChecker
from scipy import stats
from test_cell_kinematics import reference_points, to_box_frame

from shrink_sampler.carving.arm_obstacles import ARM_REACH, KnownArmObstacles, _ReachIndex
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions, load_knowledge
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.cell_kinematics import AxisPoints
from shrink_sampler.robot.model import configuration_bounds

#: A knowledge file written by the retired ``arm-cells`` rule (world 41, nothing learnt).
RETIRED_FILE = Path(__file__).parent / "data" / "arm_cells_world41.sst"

MARGIN = 0.005
DENSE = AxisPoints.spaced(0.0025)


def world_boxes(world) -> dict[str, ObstacleFootprint]:
    return {f"box:{i}": ObstacleFootprint.of_box(box) for i, box in enumerate(world.boxes)}


def configurations_near_walls(world, n: int, seed: int) -> np.ndarray:
    """Uniform configurations, but with the base within the arm's reach of some box (where it matters)."""
    low, high = configuration_bounds(world.bounds)
    q = np.random.default_rng(seed).uniform(low, high, size=(4 * n, 7))
    near = np.zeros(len(q), dtype=bool)
    for box in world.boxes:
        near |= box.footprint_distance(q[:, :2]) < ARM_REACH
    return q[near][:n]


def dense_depth(q: np.ndarray, footprints: list[ObstacleFootprint]) -> np.ndarray:
    """(n,) deepest a dense axis point gets into any box (metres; negative: none is inside)."""
    points = reference_points(q, DENSE)  # (n, m, 3)
    depth = np.full(len(q), -np.inf)
    for f in footprints:
        center = np.array([f.center[0], f.center[1], 0.5 * (f.z_range[0] + f.z_range[1])])
        half = np.array([f.half_extents[0], f.half_extents[1], 0.5 * (f.z_range[1] - f.z_range[0])])
        local = to_box_frame(points, center, f.yaw)
        inside = np.min(half - np.abs(local), axis=2)  # (n, m): > 0 inside the box
        depth = np.maximum(depth, inside.max(axis=1))
    return depth


@pytest.fixture(scope="module")
def known41(world41):
    return KnownArmObstacles(MARGIN, world_boxes(world41))


@pytest.fixture(scope="module")
def near41(world41):
    return configurations_near_walls(world41, 6000, seed=71)


def test_a_certified_configuration_has_an_axis_point_inside_a_box_beyond_the_margin(known41, near41):
    hit = known41.collides(near41)
    assert 0.05 < hit.mean() < 0.9  # the test sees both answers
    depth = dense_depth(near41[hit], list(known41.footprints.values()))
    # Some point of the axis, not necessarily a dense one, is deeper than the margin: the dense
    # walk comes within 1.25 mm of it.
    assert depth.min() > MARGIN - 0.00125


@pytest.mark.slow
def test_every_axis_point_inside_a_box_beyond_the_margin_is_certified(known41, near41):
    # The axis is clipped to the shrunk box whole (no sample points), so any axis point more
    # than a millimetre beyond the margin makes the configuration certify.
    depth = dense_depth(near41, list(known41.footprints.values()))
    deep = depth > MARGIN + 0.001
    assert deep.sum() > 100
    assert known41.collides(near41[deep]).all()


def test_the_reach_index_lists_every_box_within_the_arms_reach(world41, known41, near41):
    low, high = configuration_bounds(world41.bounds)
    q = np.random.default_rng(72).uniform(low - 1.5, high + 1.5, size=(20_000, 7))  # outside the floor too
    known41.collides(q[:1])  # builds the index
    rows, boxes = known41._index.pairs(q)
    listed = np.zeros((len(q), len(world41.boxes)), dtype=bool)
    listed[rows, boxes] = True
    order = [int(name.split(":")[1]) for name in known41.footprints]
    within = np.stack([world41.boxes[i].footprint_distance(q[:, :2]) < ARM_REACH for i in order], axis=1)
    assert within.sum() > 10_000
    assert not (within & ~listed).any()
    assert listed.sum() < 3 * within.sum()  # and it does skip the others


def test_skipping_boxes_changes_no_answer(known41, near41, monkeypatch):
    pruned = known41.collides(near41)
    boxes = len(known41)

    def every_pair(index, q):
        return np.repeat(np.arange(len(q)), boxes), np.tile(np.arange(boxes), len(q))

    monkeypatch.setattr(_ReachIndex, "pairs", every_pair)
    np.testing.assert_array_equal(known41.collides(near41), pruned)


def test_certified_configurations_collide_in_an_independent_pybullet_check(world41, known41, near41):
    hit = near41[known41.collides(near41)][:1500]
    checker = RobotWorldChecker(world41)
    try:
        assert checker.collides(hit).all()
        rest = near41[~known41.collides(near41)][:1500]
        assert (~checker.collides(rest)).mean() > 0.2  # the check does find free ones
    finally:
        checker.close()


def test_only_the_wrist_roll_is_ignored(known41, near41):
    hit = near41[known41.collides(near41)][:200]
    rolled = hit.copy()
    rolled[:, 6] = np.random.default_rng(3).uniform(-np.pi, np.pi, len(hit))
    assert known41.collides(rolled).all()
    moved = hit.copy()
    moved[:, 0] += 2 * ARM_REACH + 12.0  # far outside the world: no box in reach
    assert not known41.collides(moved).any()


def _report(obstacle, footprint, link="forearm_link"):
    return CollisionReport(np.zeros(7), link, obstacle, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), footprint)


def test_learning_keeps_each_named_box_once_and_ignores_self_collisions(world41):
    boxes = world_boxes(world41)
    known = KnownArmObstacles(MARGIN)
    assert not known.collides(np.zeros((3, 7))).any() and known.mutation_count == 0
    first, second = list(boxes.items())[:2]
    assert known.learn([_report(*first), _report(*first, link="base_link"), _report("self:wrist_link", None)]) == 1
    assert known.mutation_count == 1 and len(known) == 1
    assert known.learn([_report(*first), _report(*second)]) == 1
    assert list(known.footprints) == [first[0], second[0]] and known.mutation_count == 2


def test_known_boxes_round_trip_through_json_and_bad_records_are_refused(known41, near41):
    again = KnownArmObstacles.from_json(known41.to_json(), MARGIN, "here")
    np.testing.assert_array_equal(again.collides(near41), known41.collides(near41))
    records = known41.to_json()
    records[0] = {**records[0], "yaw": float("nan")}
    with pytest.raises(ValueError, match="here has malformed known boxes"):
        KnownArmObstacles.from_json(records, MARGIN, "here")
    with pytest.raises(ValueError, match="here has malformed known boxes"):
        KnownArmObstacles.from_json([{"name": "box:0"}], MARGIN, "here")
    with pytest.raises(ValueError, match="safety_margin"):
        KnownArmObstacles(0.05)
    with pytest.raises(ValueError, match=r"shape \(n, >= 6\)"):
        known41.collides(np.zeros(6))


# -- the arm rule in the sampler's knowledge ---------------------------------------------------

ARM = ShrinkingSamplingOptions(carve="arm")


def knowing_every_box(world, seed: int) -> ShrinkingSampling:
    knowledge = ShrinkingSampling(world, ARM, rng=np.random.default_rng(seed))
    knowledge.on_collision([_report(name, footprint) for name, footprint in world_boxes(world).items()])
    return knowledge


def test_arm_rule_draws_are_uniform_over_what_the_base_tree_and_the_known_boxes_leave(world41, known41):
    knowledge = knowing_every_box(world41, 81)
    knowledge.tree.carve_box(np.array([2.5, 1.5]), knowledge.high[:2])
    n = 20_000
    draws = np.array([knowledge.draw() for _ in range(n)])
    assert not known41.collides(draws).any()
    assert not ((draws[:, 0] > 2.5) & (draws[:, 1] > 1.5)).any()
    reference = np.random.default_rng(82).uniform(knowledge.low, knowledge.high, size=(3 * n, 7))
    reference = reference[~((reference[:, 0] > 2.5) & (reference[:, 1] > 1.5)) & ~known41.collides(reference)]

    def cells(q):  # 5 x 3 x 3 x 3 bins over x, y, shoulder, elbow
        return (((np.digitize(q[:, 0], [-3, -1, 1, 3]) * 3 + np.digitize(q[:, 1], [-1, 1])) * 3
                 + np.digitize(q[:, 3], [-0.5, 0.5])) * 3 + np.digitize(q[:, 4], [-0.5, 0.5]))

    table = np.stack([np.bincount(cells(draws), minlength=135), np.bincount(cells(reference), minlength=135)])
    table = table[:, table.sum(axis=0) > 0]
    assert stats.chi2_contingency(table)[1] > 0.001
    assert stats.kstest(draws[:, 6], stats.uniform(-np.pi, 2 * np.pi).cdf).pvalue > 0.001


def test_a_box_learnt_after_a_batch_was_proposed_is_respected_and_so_are_near_and_gaussian_draws(world41, known41):
    knowledge = ShrinkingSampling(world41, ARM, rng=np.random.default_rng(83))
    knowledge.draw()  # a batch proposed while nothing was known
    knowledge.on_collision([_report(name, footprint) for name, footprint in world_boxes(world41).items()])
    draws = np.array([knowledge.draw() for _ in range(3000)])
    assert not known41.collides(draws).any()
    hit = configurations_near_walls(world41, 3000, seed=84)
    hit = hit[known41.collides(hit)][:50]
    near = np.array([knowledge.draw_near(q, 0.2) for q in hit])
    gaussian = np.array([knowledge.draw_gaussian(q, 0.1) for q in hit])
    assert not known41.collides(near).any() and not known41.collides(gaussian).any()


def test_carved_fraction_is_the_share_is_carved_finds_and_exceeds_the_base_share(world41):
    knowledge = knowing_every_box(world41, 85)
    knowledge.carve_known_obstacles()
    q = np.random.default_rng(86).uniform(knowledge.low, knowledge.high, size=(40_000, 7))
    carved = knowledge.is_carved(q)
    assert knowledge.carved_fraction == pytest.approx(carved.mean(), abs=0.02)
    assert knowledge.carved_fraction > knowledge.base_carved_fraction + 0.03
    metrics = knowledge.mission_metrics()
    assert metrics["known_boxes"] == len(world41.boxes) and metrics["carve_mode"] == "arm"


def test_arm_rule_knowledge_round_trips_and_wrong_files_are_refused(world41, tmp_path):
    knowledge = knowing_every_box(world41, 87)
    knowledge.carve_known_obstacles()
    path, base_path = tmp_path / "arm.sst", tmp_path / "base.sst"
    knowledge.save_tree(path)
    q = np.random.default_rng(88).uniform(knowledge.low, knowledge.high, size=(5000, 7))
    saved = load_knowledge(path)
    assert saved.carve == "arm" and [t.name for t in saved.trees] == ["base"] and len(saved.arm_obstacles) == len(
        world41.boxes)
    np.testing.assert_array_equal(saved.is_carved(q), knowledge.is_carved(q))
    fresh = ShrinkingSampling(world41, ARM, rng=np.random.default_rng(89))
    fresh.load_tree(path)
    np.testing.assert_array_equal(fresh.is_carved(q), knowledge.is_carved(q))
    assert fresh.arm_obstacles.mutation_count > 0
    ShrinkingSampling(world41, rng=np.random.default_rng(91)).save_tree(base_path)
    with pytest.raises(ValueError, match="saved with --carve arm-cells: the arm-cells carve rule was retired"):
        fresh.load_tree(RETIRED_FILE)
    with pytest.raises(ValueError, match="base-only.*--carve arm needs a knowledge file saved with --carve arm"):
        fresh.load_tree(base_path)
    np.testing.assert_array_equal(fresh.is_carved(q), knowledge.is_carved(q))  # left untouched
