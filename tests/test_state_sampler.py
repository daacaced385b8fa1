"""The shrinking sampler inside OMPL: the adapter's conversions, allocation, planning with it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from conftest import BaseOnlyChecker, removed_configurations

from shrink_sampler.carving.base_regions import DiscRegion
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.seeding import mission_seed
from shrink_sampler.ompl_adapter.state_sampler import ShrinkingStateSampler, state_sampler_allocator
from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, array_to_state, make_state_space, state_to_array
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
from shrink_sampler.planning.missions import mission_configurations


def _plan(world, knowledge, planner_name="RRTstar", goals=2, iterations=300, seed=41):
    planner = MissionPlanner(world, PlannerOptions(iterations=iterations, planner=planner_name), knowledge)
    try:
        configurations = mission_configurations(world, goals, np.random.default_rng([seed, 1]),
                                                lambda q: not planner.scene.in_collision(q))
        return planner.plan_sequence(configurations, seed)
    finally:
        planner.close()


def _carved_twins(world, seed):
    """Two knowledges with the same seed and the same carves: one behind OMPL, one called directly."""
    discs = np.random.default_rng(99).uniform([-4, -2.5], [4, 2.5], size=(12, 2))
    twins = []
    for _ in range(2):
        knowledge = ShrinkingSampling(world, ShrinkingSamplingOptions(batch_size=64), rng=np.random.default_rng(seed))
        for center in discs:
            knowledge.tree.carve_region(DiscRegion(center=center, radius=0.5, axes=(0, 1)))
        twins.append(knowledge)
    return twins, discs


def test_the_sampler_hands_out_exactly_the_knowledges_draws(world41):
    (knowledge, twin), discs = _carved_twins(world41, 20)
    space = make_state_space(StateSpaceOptions(bounds=world41.bounds))
    allocate = state_sampler_allocator(knowledge)
    samplers = [allocate(space), allocate(space)]
    assert all(isinstance(s, ShrinkingStateSampler) for s in samplers) and knowledge.samplers_allocated == 2
    assert twin.samplers_allocated == 0
    state = ob.State(space)
    rng = np.random.default_rng(21)
    centers = rng.uniform(knowledge.low, np.nextafter(knowledge.high, -np.inf), size=(300, 7))
    centers[::3, 6] = 3.1  # the state's wrist roll wraps
    centers[::4, :2] = discs[np.arange(0, 300, 4) % len(discs)]  # inside carved space: the fallbacks
    distances = np.where(np.arange(300) % 4 == 0, 0.2, 0.4)
    deviations = np.where(np.arange(300) % 4 == 0, 0.05, np.where(np.arange(300) % 5 == 0, 2.0, 0.2))
    for i, q in enumerate(centers):
        sampler = samplers[i % 2]  # both share the one knowledge
        near = array_to_state(space, q)  # keep the owner alive while its raw state is used
        center = state_to_array(near)  # angles as the state holds them (wrapped)
        sampler.sampleUniform(state())
        np.testing.assert_array_equal(state_to_array(state), twin.draw())
        sampler.sampleUniformNear(state(), near(), distances[i])
        np.testing.assert_array_equal(state_to_array(state), twin.draw_near(center, distances[i]))
        sampler.sampleGaussian(state(), near(), deviations[i])
        np.testing.assert_array_equal(state_to_array(state), twin.draw_gaussian(center, deviations[i]))
    assert knowledge.samples_drawn == twin.samples_drawn >= 300 + 2 * 75  # every fallback drew uniformly
    # The adapter books its calls into the knowledge's sampler time (the twin was never timed).
    assert knowledge.sampler_time_s > 0 and twin.sampler_time_s == 0


@pytest.fixture(scope="module", params=["contact", "obstacle"])
def learned(request, world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve=request.param),
                                  rng=np.random.default_rng(1))
    results = _plan(world41, knowledge, goals=2, iterations=400)
    return knowledge, results


@pytest.mark.slow
def test_every_configuration_in_removed_voxels_collides(learned, world41):
    knowledge, results = learned
    assert knowledge.tree.free_fraction < 0.99, "planning should have carved something"
    removed = removed_configurations(knowledge, 10_000, np.random.default_rng(2))
    checker = BaseOnlyChecker(world41)
    try:
        collides = checker.collides(removed[:, :2])
    finally:
        checker.close()
    assert collides.all(), f"{(~collides).sum()} free configurations were carved, e.g. {removed[~collides][:3]}"


@pytest.mark.slow
def test_tree_survives_missions_and_only_shrinks(learned):
    knowledge, results = learned
    carved = [r.extra["carved_fraction"] for r in results]
    assert carved == sorted(carved) and carved[-1] > 0
    assert all(r.sampler == "shrink" for r in results)
    assert knowledge.samples_drawn > 0


@pytest.mark.slow
@pytest.mark.parametrize("carve", ["contact", "obstacle"])
def test_metrics_fields_match_independent_tallies(world41, carve):
    # A second collision listener tallies every collision the checker reports, mission by
    # mission, and the tree's free-voxel count is read around each mission.
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve=carve), rng=np.random.default_rng(1))
    total = knowledge.tree.total_voxels
    planner = MissionPlanner(world41, PlannerOptions(iterations=200), knowledge)
    try:
        configurations = mission_configurations(world41, 2, np.random.default_rng([41, 1]),
                                                lambda q: not planner.scene.in_collision(q))
        seen: list[list] = []
        planner.checker.add_collision_listener(lambda reports: seen[-1].append(reports))
        results, free_before, wall = [], [], []
        for k in range(2):
            seen.append([])
            free_before.append(knowledge.tree.free_voxels)
            began = time.perf_counter()
            results.append(planner.plan(configurations[k], configurations[k + 1], mission_seed(41, k)))
            wall.append(time.perf_counter() - began)
        free_after = knowledge.tree.free_voxels
    finally:
        planner.close()
    for k, (result, collisions) in enumerate(zip(results, seen)):
        d = result.to_dict()
        base = [[r for r in reports if r.is_base_collision] for reports in collisions]
        assert d["collisions"] == len(collisions) > 0
        assert d["base_collisions"] == sum(bool(b) for b in base)
        assert d["arm_collisions"] == sum(any(not r.is_self_collision and not r.is_base_collision for r in reports)
                                          for reports in collisions)
        end = free_before[k + 1] if k + 1 < len(free_before) else free_after
        assert d["voxels_carved"] == free_before[k] - end
        assert d["carved_fraction"] == pytest.approx(1.0 - end / total)
        # A carve removes voxels (or finds them removed); the base's contacts bound how many there were.
        assert d["carves"] > 0 or d["voxels_carved"] == 0
        if carve == "obstacle":
            assert d["carves"] <= len({r.obstacle for b in base for r in b})
        else:
            assert d["carves"] <= sum(len(r.points_on_obstacle) for b in base for r in b)
        # Drawing and carving are disjoint parts of the mission's wall time.
        assert d["sampler_time_s"] > 0 and d["carve_time_s"] > 0
        assert d["sampler_time_s"] + d["carve_time_s"] <= wall[k]
    assert sum(r.extra["voxels_carved"] for r in results) > 0


@pytest.mark.parametrize("planner_name", ["RRTstar", "RRT", "RRTConnect"])
def test_allocator_plugs_into_planners_and_every_mission_learns_into_one_tree(world41, planner_name):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(3))
    total = knowledge.tree.total_voxels
    results = _plan(world41, knowledge, planner_name=planner_name, goals=2, iterations=150)
    assert knowledge.samplers_allocated >= 2  # at least one per mission
    # Every iteration but the goal-bias ones (5 %) draws one sample from the allocated sampler.
    iterations = sum(r.iterations for r in results)
    assert iterations > 0 and knowledge.samples_drawn >= 0.8 * iterations
    # What the checker's collisions carved in each mission is exactly what the samplers' tree lost.
    carved = sum(r.extra["voxels_carved"] for r in results)
    assert carved > 0 and knowledge.tree.free_voxels == total - carved
    assert results[-1].extra["carved_fraction"] == pytest.approx(carved / total)


def test_tracking_yaw_too(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(tracked=("base_x", "base_y", "base_yaw"), depth=7),
                                  rng=np.random.default_rng(8))
    results = _plan(world41, knowledge, goals=1, iterations=200)
    assert knowledge.tree.d == 3 and bool(knowledge.tree.periodic[2])
    assert results[0].extra["carved_fraction"] > 0
