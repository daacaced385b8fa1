"""Arm carving: certificates against an independent pybullet check, the carved cells against brute force."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import RobotWorldChecker

from shrink_sampler.carving.arm_carving import (
    ArmCarver,
    ArmCarvingOptions,
    CertifiedCells,
    arm_tree_links,
    box_crossing_score,
)
from shrink_sampler.collision.reports import ObstacleFootprint
from shrink_sampler.robot.model import configuration_bounds
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree


def arm_tree(world, dimension: int, depth: int) -> SampleSpaceTree:
    low, high = configuration_bounds(world.bounds)
    return SampleSpaceTree(low[:dimension], high[:dimension], depth, periodic=[i == 2 for i in range(dimension)])


@pytest.fixture(scope="module")
def checker(world41):
    checker = RobotWorldChecker(world41)
    yield checker
    checker.close()


@pytest.fixture(scope="module")
def arm_hits(world41, scene41):
    """(configuration, report) of arm-link collisions with boxes, found by random sampling."""
    rng = np.random.default_rng(21)
    low, high = configuration_bounds(world41.bounds)
    hits = {"lower_arm_link": [], "forearm_link": [], "wrist_link": []}
    while min(len(v) for v in hits.values()) < 40:
        q = rng.uniform(low, high)
        for report in scene41.collisions(q):
            if report.robot_link in hits and not report.is_self_collision:
                hits[report.robot_link].append(report)
    return hits


def test_cells_certified_around_arm_collisions_collide_everywhere(world41, arm_hits, checker):
    # Cells of several sizes around real collisions; the certified ones are probed inside with
    # the independent checker (any wrist roll). Both links' trees, and both outcomes must occur.
    rng = np.random.default_rng(22)
    certified = tested = 0
    for dimension, links in ((4, ("lower_arm_link",)), (6, ("forearm_link", "wrist_link"))):
        carver = ArmCarver(arm_tree(world41, dimension, 7), links, ArmCarvingOptions(dimension, 7, 64, 3))
        low, high = carver.tree.low, carver.tree.high
        for link in links:
            for report in arm_hits[link]:
                q = report.configuration[:dimension]
                for scale in (0.002, 0.01, 0.03):
                    center = np.clip(q + rng.normal(0, scale, dimension) * (high - low), low, high)
                    half = scale * (high - low) * rng.uniform(0.2, 1.0, dimension)
                    lo, hi = np.maximum(center - half, low), np.minimum(center + half, high)
                    tested += 1
                    if carver.certify(lo, hi, report.footprint)[0] <= 0:
                        continue
                    certified += 1
                    inside = rng.uniform(*configuration_bounds(world41.bounds), size=(60, 7))
                    inside[:, :dimension] = rng.uniform(lo, hi, (60, dimension))
                    assert checker.collides(inside).all(), (link, lo, hi)
    assert 0.05 * tested < certified < tested  # the test sees both answers


def test_a_lower_arm_through_a_wall_is_certified(world41):
    # A hand-built case: the base 0.3 m in front of a long wall, the lower arm tilted straight
    # at it through the wall's middle height.
    wall = max((b for b in world41.boxes if b.kind == "wall"), key=lambda b: b.size[0])
    normal = np.array([-np.sin(wall.yaw), np.cos(wall.yaw)])
    base = np.array(wall.center[:2]) - 0.3 * normal
    # The shoulder tilts the lower arm towards -left = (sin yaw, -cos yaw); point that at the wall.
    yaw = np.arctan2(normal[0], -normal[1])
    q = np.array([base[0], base[1], yaw, np.pi / 2 - 0.05])
    footprint = ObstacleFootprint.of_box(wall)
    carver = ArmCarver(arm_tree(world41, 4, 8), ("lower_arm_link",), ArmCarvingOptions(4, 8, 64, 3))
    assert carver.certify(q - 0.01, q + 0.01, footprint)[0] > 0
    moved_away = q.copy()
    moved_away[:2] -= 0.5 * normal  # 0.8 m from the wall: out of the lower arm's reach
    assert carver.certify(moved_away - 0.01, moved_away + 0.01, footprint)[0] < 0


def test_box_crossing_score_on_hand_made_enclosures():
    half = np.array([1.0, 0.05, 1.0])
    starts = np.array([0])
    # Two points of one link straddling the thin axis y, well inside in x and z: a crossing.
    center = np.zeros((3, 2, 1))
    center[1, :, 0] = [-0.3, 0.3]
    radius = np.full((3, 2, 1), 0.1)
    assert box_crossing_score(center, radius, half, starts)[0] > 0
    # The same with x outside the face: the segment passes beside the box.
    center[0] = 1.2
    assert box_crossing_score(center, radius, half, starts)[0] < 0
    # Both on one side of the wall: no crossing.
    center[0], center[1, :, 0] = 0.0, [0.2, 0.3]
    assert box_crossing_score(center, radius, half, starts)[0] < 0
    # Straddling, but each on a link of its own: no segment joins them.
    center[1, :, 0] = [-0.3, 0.3]
    assert box_crossing_score(center, radius, half, np.array([0, 1]))[0] < 0


def test_certified_cells_remove_exactly_their_voxels():
    # Brute force: a 4-d tree of 8**4 voxels, random aligned cells at every level, the removed
    # set compared with a dense grid marked cell by cell.
    rng = np.random.default_rng(23)
    tree = SampleSpaceTree(np.zeros(4), np.ones(4), 3)
    dense = np.zeros((8,) * 4, dtype=bool)
    levels = rng.integers(1, 4, size=30)
    keys = np.array([rng.integers(0, 1 << level, size=4) for level in levels])
    for level, key in zip(levels, keys):
        side = 1 << (3 - level)
        dense[tuple(slice(k * side, (k + 1) * side) for k in key)] = True
    region = CertifiedCells(tree, levels, keys)
    removed = tree.carve_region(region)
    tree.check_invariants()
    all_keys = np.stack(np.meshgrid(*[np.arange(8)] * 4, indexing="ij"), -1).reshape(-1, 4)
    assert removed == dense.sum()
    np.testing.assert_array_equal(~tree.is_free_voxel(all_keys), dense[tuple(all_keys.T)])


def test_certified_cells_refuse_bad_cells():
    tree = SampleSpaceTree(np.zeros(4), np.ones(4), 3)
    with pytest.raises(ValueError, match="levels"):
        CertifiedCells(tree, np.array([1, 2]), np.zeros((1, 4), dtype=int))
    with pytest.raises(ValueError, match="keys"):
        CertifiedCells(tree, np.array([1]), np.array([[0, 0, 2, 0]]))


def test_one_collision_teaches_a_region_within_its_budget(world41, arm_hits):
    options = ArmCarvingOptions(dimension=4, depth=8, budget=200, levels=4, batch=8)
    carver = ArmCarver(arm_tree(world41, 4, 8), ("lower_arm_link",), options)
    reports = arm_hits["lower_arm_link"][:8]
    for report in reports[:-1]:
        assert carver.carve([report]) == 0  # queued
    assert carver.pending == 7
    removed = carver.carve([reports[-1]])  # the eighth fills the batch
    assert carver.pending == 0
    stats = carver.statistics
    assert stats.searches == 8 and stats.cells_tested <= 8 * (options.budget + 16)
    assert removed > 0 and removed == stats.voxels_removed
    # Coarse first: more than one voxel per certified cell on average.
    assert removed > stats.cells_certified
    # A hit inside what is now carved is skipped, not searched again.
    carved = [r for r in reports if not carver.tree.is_free(r.configuration[None, :4])[0]]
    if carved:
        carver.carve([carved[0]])
        carver.flush()
        assert carver.statistics.skipped >= 1
    # Reports of links this tree does not learn are ignored.
    carver.carve(arm_hits["wrist_link"][:3])
    assert carver.pending == 0 and carver.statistics.reports == stats.reports


def test_arm_tree_links():
    assert arm_tree_links((4, 6)) == [("lower_arm_link",), ("forearm_link", "wrist_link")]
    assert arm_tree_links((6, 4)) == [("forearm_link", "wrist_link"), ("lower_arm_link",)]
    assert arm_tree_links((6,)) == [("lower_arm_link", "forearm_link", "wrist_link")]
    assert arm_tree_links((4, 5)) == [("lower_arm_link",), ("forearm_link",)]
    with pytest.raises(ValueError, match="distinct"):
        arm_tree_links((4, 4))


@pytest.mark.parametrize("kwargs,match", [
    (dict(dimension=3, depth=7, budget=10, levels=2), "dimension"),
    (dict(dimension=7, depth=7, budget=10, levels=2), "dimension"),
    (dict(dimension=6, depth=11, budget=10, levels=2), "depth"),
    (dict(dimension=6, depth=7, budget=-1, levels=2), "budget"),
    (dict(dimension=6, depth=7, budget=10, levels=8), "levels"),
    (dict(dimension=6, depth=7, budget=10, levels=2, batch=0), "batch"),
])
def test_bad_arm_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ArmCarvingOptions(**kwargs)


def test_a_carver_refuses_a_tree_or_link_that_does_not_fit(world41):
    with pytest.raises(ValueError, match="depth"):
        ArmCarver(arm_tree(world41, 4, 7), ("lower_arm_link",), ArmCarvingOptions(4, 8, 10, 2))
    with pytest.raises(ValueError, match="forearm_link"):
        ArmCarver(arm_tree(world41, 4, 8), ("forearm_link",), ArmCarvingOptions(4, 8, 10, 2))
    with pytest.raises(ValueError, match="safety_margin"):
        ArmCarver(arm_tree(world41, 4, 8), ("lower_arm_link",), ArmCarvingOptions(4, 8, 10, 2), safety_margin=0.06)


def test_a_collision_beyond_the_tree_is_skipped_not_raised(world41, arm_hits):
    carver = ArmCarver(arm_tree(world41, 4, 8), ("lower_arm_link",), ArmCarvingOptions(4, 8, 16, 2, batch=1))
    report = arm_hits["lower_arm_link"][0]
    outside = dataclasses.replace(report, configuration=report.configuration + np.r_[20.0, np.zeros(6)])
    assert carver.carve([outside]) == 0
    assert carver.statistics.skipped == 1 and carver.statistics.searches == 0


def test_an_optimistic_score_is_positive_wherever_a_sub_cell_certifies(world41, arm_hits):
    # Searches may prune cells whose optimistic score is not positive: no sub-cell of theirs
    # can certify. Checked on parents around real hits and all their children.
    rng = np.random.default_rng(24)
    carver = ArmCarver(arm_tree(world41, 4, 8), ("lower_arm_link",), ArmCarvingOptions(4, 8, 16, 2))
    low, high = carver.tree.low, carver.tree.high
    corners = ((np.arange(16)[:, None] >> np.arange(4)) & 1)
    certified_children = 0
    for report in arm_hits["lower_arm_link"]:
        center = np.clip(report.configuration[:4] + rng.normal(0, 0.01, 4) * (high - low), low, high)
        half = 0.02 * (high - low)
        lo, hi = np.maximum(center - half, low), np.minimum(center + half, high)
        mid = 0.5 * (lo + hi)
        child_lo = np.where(corners, mid, lo)
        child_hi = np.where(corners, hi, mid)
        children = carver.certify(child_lo, child_hi, report.footprint)
        optimistic = carver.certify(lo, hi, report.footprint, optimistic=True)[0]
        assert optimistic >= carver.certify(lo, hi, report.footprint)[0]
        if (children > 0).any():
            certified_children += 1
            assert optimistic > 0
    assert certified_children > 0
