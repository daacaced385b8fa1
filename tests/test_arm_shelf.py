"""The arm-shelf scenario: its goals, its carving glue end to end, and run()'s summary."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from shrink_sampler.carving.penetration_certificate import PenetrationCertificate, boxes_within_bounds
from shrink_sampler.collision.scene_building import add_static_boxes, connect_client, load_robot
from shrink_sampler.scenarios import arm_shelf
from shrink_sampler.scenarios.arm_shelf import (
    FLANGE_LINK,
    JOINT_NAMES,
    ROBOT_URDF,
    ArmShelfOptions,
    ArmShelfScene,
    VoxelBlock,
    goal_configurations,
    goal_regions,
    run,
    shelf_boxes,
    voxel_aligned_box,
)
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree


@pytest.fixture(scope="module")
def scene():
    with ArmShelfScene() as s:
        yield s


@pytest.fixture(scope="module")
def fresh():
    """The same scene in a separate client: flange position and whole-robot collision."""
    client = connect_client()
    robot = load_robot(client, ROBOT_URDF)
    shelf = add_static_boxes(client, *shelf_boxes())
    links = range(-1, client.getNumJoints(robot))

    def place(q):
        for j, value in enumerate(q):
            client.resetJointState(robot, j, float(value))

    def flange(q):
        place(q)
        return np.array(client.getLinkState(robot, 6, computeForwardKinematics=True)[4])

    def collides(q):
        place(q)
        if any(p[8] < 0 for p in client.getClosestPoints(robot, shelf, 0.0)):
            return True
        return any(p[8] < 0 for a in links for b in links if b > a + 1
                   for p in client.getClosestPoints(robot, robot, 0.0, a, b))

    yield flange, collides
    client.disconnect()


def test_goals_reach_into_the_shelf_and_are_free(scene, fresh):
    flange, collides = fresh
    assert scene.checker.link_names[6] == FLANGE_LINK
    configurations = goal_configurations(scene, 4, np.random.default_rng([5, 1]))
    assert configurations.shape == (5, 7)
    np.testing.assert_array_equal(configurations[0], arm_shelf.HOME)
    (low, high), = goal_regions()
    for q in configurations:
        assert not collides(q)
        assert (q >= scene.chain.lower).all() and (q <= scene.chain.upper).all()
    for q in configurations[1:]:
        position = flange(q)
        assert (position >= low).all() and (position <= high).all()
    again = goal_configurations(scene, 4, np.random.default_rng([5, 1]))
    np.testing.assert_array_equal(configurations, again)


def test_carved_voxels_collide_whatever_the_untracked_joint(scene, fresh):
    """Certificate, bounds, voxel alignment and tree together: configurations in removed
    voxels, joint 7 drawn freely, all collide in a separate client."""
    _, collides = fresh
    tracked = list(range(6))
    chain = scene.chain
    depth = 7
    low, high = chain.lower[tracked], chain.upper[tracked]
    tree = SampleSpaceTree(low, high, depth)
    certificate = PenetrationCertificate(chain, tracked)
    rng = np.random.default_rng(9)
    carved_boxes = []
    while len(carved_boxes) < 25:
        for report in scene.checker.collisions(rng.uniform(chain.lower, chain.upper)):
            box = certificate.box(report)
            if box is None:
                continue
            for part in boxes_within_bounds(box[0][tracked], box[1][tracked], low, high):
                block = voxel_aligned_box(*part, low, high, depth)
                if block is not None:
                    assert (block.low >= part[0]).all() and (block.high <= part[1]).all()
                    assert tree.carve_region(block) > 0
                    carved_boxes.append((block.low, block.high))
    probes = 0
    for cells_low, cells_high in carved_boxes:
        points = rng.uniform(cells_low, cells_high, size=(40, 6))
        for point in points[~tree.is_free(points)]:
            q = np.append(point, rng.uniform(chain.lower[6], chain.upper[6]))
            assert collides(q), q.tolist()
            probes += 1
    assert probes > 500


def test_voxel_aligned_box_is_inside_on_the_grid_and_small():
    bounds_low, bounds_high = np.zeros(3), np.array([8.0, 8.0, 16.0])  # depth 3: voxels 1, 1, 2
    box_low, box_high = np.array([0.3, 1.2, 0.5]), np.array([7.9, 3.1, 9.0])
    # Axis 1 holds whole cells of one voxel only; at most 2 of them per axis, around the centre.
    block = voxel_aligned_box(box_low, box_high, bounds_low, bounds_high, 3, max_cells=2)
    np.testing.assert_allclose([block.low, block.high], [[3.0, 2.0, 2.0], [5.0, 3.0, 6.0]], atol=1e-12)
    # [0.5, 7.5] holds no whole cell of 4 voxels ([0, 4] and [4, 8] stick out), so cells of 2:
    # one of them (the default max_cells), at the centre.
    block = voxel_aligned_box(np.array([0.5, 0.5, 0.5]), np.array([7.5, 7.5, 15.5]), bounds_low, bounds_high, 3)
    np.testing.assert_allclose([block.low, block.high], [[4.0, 4.0, 8.0], [6.0, 6.0, 12.0]], atol=1e-12)
    # Thinner than a voxel on one axis: nothing to carve.
    assert voxel_aligned_box(box_low, np.array([0.9, 3.1, 9.0]), bounds_low, bounds_high, 3) is None


def test_voxel_block_carves_exactly_its_voxels():
    """Against a dense grid: the removed voxels are those whose centres lie in the block."""
    low, high = np.array([-1.0, 0.0, 2.0]), np.array([2.0, 1.0, 3.0])
    depth = 4
    tree = SampleSpaceTree(low, high, depth)
    voxel = (high - low) / 2**depth
    rng = np.random.default_rng(4)
    centres = low + (np.stack(np.meshgrid(*[np.arange(16)] * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5) * voxel
    removed = np.zeros(len(centres), dtype=bool)
    for _ in range(6):
        first = rng.integers(0, 14, 3)
        last = first + rng.integers(1, 3, 3)
        block = VoxelBlock(low + first * voxel, low + last * voxel, voxel)
        tree.carve_region(block)
        removed |= ((centres >= block.low) & (centres <= block.high)).all(axis=1)
    np.testing.assert_array_equal(~tree.is_free(centres), removed)


def test_run_summarises_paired_missions():
    results = {sampler: run(sampler, goals=2, seed=3, iterations=40) for sampler in ("uniform", "shrink")}
    uniform, shrink = results["uniform"], results["shrink"]
    json.loads(json.dumps(uniform))
    assert uniform["scenario"] == "arm-shelf" and uniform["tracked_joints"] == list(JOINT_NAMES[:6])
    assert [m["goal"] for m in uniform["missions"]] == [m["goal"] for m in shrink["missions"]]
    for result in results.values():
        assert [m["mission"] for m in result["missions"]] == [0, 1]
        for m in result["missions"]:
            assert m["iterations"] == 40 and 0 <= m["rejected_nodes"] <= 40
            assert m["collision_checks"] >= m["collisions"] >= m["rejected_nodes"]
            assert m["solved"] == (m["path_length"] is not None)
    assert all(m["carves"] == 0 and m["free_fraction"] == 1.0 for m in uniform["missions"])
    assert sum(m["certified_boxes"] for m in shrink["missions"]) > 0
    assert all(m["carves"] <= m["certified_boxes"] for m in shrink["missions"])  # one block per box here
    assert shrink["missions"][-1]["free_fraction"] <= 1.0


def test_bad_input_is_refused(scene):
    with pytest.raises(ValueError, match="sampler must be one of"):
        run("oracle", goals=1, iterations=1)
    with pytest.raises(ValueError, match="iterations must be a positive integer"):
        run("uniform", goals=1, iterations=0)
    with pytest.raises(ValueError, match="goals must be a positive integer"):
        goal_configurations(scene, 0, np.random.default_rng(0))
    with pytest.raises(ValueError, match="tracked must be distinct joint indices"):
        ArmShelfOptions(tracked=(0, 7))
    with pytest.raises(ValueError, match="max_distance must be a positive number"):
        ArmShelfOptions(max_distance=math.inf)
    with pytest.raises(ValueError, match="margin"):
        ArmShelfOptions(margin=-1.0)
