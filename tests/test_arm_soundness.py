"""Soundness probes after a planning run: every configuration inside a removed voxel collides.

The knowledge learns in a real RRT* run (obstacle rule); the probes are drawn uniformly from the
removed voxels of the base tree (read from the tree's file bytes, any wrist roll, the joints a
tree does not span uniform) and checked by :class:`conftest.RobotWorldChecker`, a pybullet
client of its own. The negative control draws beside the removed blocks, outside all carved
space (each block grown by twice its size on every side), where the same check must find
free configurations. The arm rule's known boxes hold no voxels: their probes are drawn by
rejection with the base where nothing was carved (``draw_known_box_hits``), so each must
collide through an arm link.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import RobotWorldChecker

from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.experiments.soundness_probes import draw_known_box_hits, draw_removed, removed_blocks
from shrink_sampler.planning.mission_planner import MissionPlanner
from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.planning.planner_options import PlannerOptions


def learn(world, scene, carve: str, seed: int) -> ShrinkingSampling:
    """Knowledge after two missions of 400 RRT* iterations at OMPL's default range."""
    knowledge = ShrinkingSampling(world, ShrinkingSamplingOptions(carve=carve), rng=np.random.default_rng(seed))
    planner = MissionPlanner(world, PlannerOptions(iterations=400), knowledge, scene=scene)
    configurations = mission_configurations(world, 2, np.random.default_rng([41, 1]),
                                            lambda q: not scene.in_collision(q))
    planner.plan_sequence(configurations, seed=5)
    knowledge.flush()
    return knowledge


@pytest.fixture(scope="module")
def learned(world41, scene41):
    return learn(world41, scene41, "obstacle", 51)


@pytest.fixture(scope="module")
def checker(world41):
    checker = RobotWorldChecker(world41)
    yield checker
    checker.close()


def trees_of(knowledge):
    return [("base", knowledge.tree, knowledge.tracked_dimensions)]


def probe(knowledge, checker, n, seed):
    rng = np.random.default_rng(seed)
    for name, tree, columns in trees_of(knowledge):
        if not removed_blocks(tree)[0].size:
            continue
        q = draw_removed(tree, columns, knowledge.low, knowledge.high, n, rng)
        assert knowledge.is_carved(q).all(), name
        colliding = checker.collides(q)
        free = np.count_nonzero(~colliding)
        assert colliding.all(), f"{name}: {free} of {n} probes are free, e.g. {q[~colliding][0]}"


def test_the_run_carved_base_space(learned):
    assert learned.tree.removed_voxels > 0


def test_removed_blocks_read_from_the_file_match_the_tree(learned):
    for _, tree, _ in trees_of(learned):
        levels, keys = removed_blocks(tree)
        assert int((1 << (tree.d * (tree.depth - levels))).sum()) == tree.removed_voxels
        probe_keys = keys << (tree.depth - levels)[:, None]  # each block's first voxel
        assert not tree.is_free_voxel(probe_keys).any()


@pytest.mark.slow
def test_probes_inside_removed_voxels_all_collide(learned, checker):
    probe(learned, checker, 10_000, seed=52)


def test_the_probe_finds_free_configurations_right_outside_the_carved_space(learned, checker):
    rng = np.random.default_rng(54)
    for name, tree, columns in trees_of(learned):
        if not removed_blocks(tree)[0].size:
            continue
        near = draw_removed(tree, columns, learned.low, learned.high, 20_000, rng, grow=2.0)
        near = near[~learned.is_carved(near)][:2000]
        assert len(near) > 500, name
        free = ~checker.collides(near)
        assert free.mean() > 0.05, f"{name}: only {free.mean():.1%} of {len(near)} uncarved neighbours are free"


# -- the arm rule: its known boxes hold no voxels, so probes are drawn by rejection ------------

@pytest.fixture(scope="module")
def learned_boxes(world41, scene41):
    return learn(world41, scene41, "arm", 55)


def test_the_run_made_boxes_known_and_they_carve_volume(learned_boxes):
    assert len(learned_boxes.arm_obstacles) >= 5
    assert learned_boxes.carved_fraction > learned_boxes.base_carved_fraction + 0.01


def test_probes_in_the_known_boxes_region_all_collide_and_the_control_finds_free_ones(learned_boxes, checker):
    q, misses = draw_known_box_hits(learned_boxes, 10_000, np.random.default_rng(56))
    assert learned_boxes.is_carved(q).all()
    assert learned_boxes.tree.is_free(q[:, learned_boxes.tracked_dimensions]).all()  # the arm, not the base
    colliding = checker.collides(q)
    assert colliding.all(), f"{np.count_nonzero(~colliding)} of {len(q)} probes are free, e.g. {q[~colliding][0]}"
    misses = misses[~learned_boxes.is_carved(misses)][:2000]
    assert len(misses) > 500
    assert (~checker.collides(misses)).mean() > 0.05


@pytest.mark.slow
def test_a_hundred_thousand_probes_in_the_known_boxes_region_all_collide(learned_boxes, checker):
    q, _ = draw_known_box_hits(learned_boxes, 100_000, np.random.default_rng(57))
    assert checker.collides(q).all()
