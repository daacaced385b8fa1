"""The shrinking sampler inside OMPL: allocation, sharing, soundness, uniformity, persistence."""

from __future__ import annotations

import numpy as np
import pybullet
import pytest
from pybullet_utils import bullet_client
from scipy import stats

from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
from shrink_sampler.tree.regions import DiscRegion
from shrink_sampler.robot.model import BASE_HEIGHT, BASE_RADIUS
from shrink_sampler.ompl_adapter.shrinking_sampler import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.ompl_adapter.state_space import state_to_array
from shrink_sampler.world.generator import generate_world


class BaseOnlyChecker:
    """An independent check of the base alone: a bare cylinder against the world's boxes.

    Its own pybullet client, no robot URDF, fresh closest-point queries, boxes preselected
    by their footprint distance in numpy.
    """

    def __init__(self, world):
        self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.world = world
        shape = self.client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=BASE_RADIUS, height=BASE_HEIGHT)
        self.cylinder = self.client.createMultiBody(1.0, shape, basePosition=[0, 0, BASE_HEIGHT / 2])
        self.boxes = []
        for box in world.boxes:
            half = [s / 2 for s in box.size]
            body = self.client.createMultiBody(0.0, self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half),
                                               basePosition=box.center,
                                               baseOrientation=self.client.getQuaternionFromEuler((0, 0, box.yaw)))
            self.boxes.append((box, body))

    def collides(self, xy: np.ndarray) -> np.ndarray:
        result = np.zeros(len(xy), dtype=bool)
        near = [(body, box.footprint_distance(xy) < BASE_RADIUS + 0.01) for box, body in self.boxes
                if box.z_min < BASE_HEIGHT]
        for i, (x, y) in enumerate(xy):
            self.client.resetBasePositionAndOrientation(self.cylinder, [x, y, BASE_HEIGHT / 2], [0, 0, 0, 1])
            for body, close in near:
                if close[i] and any(p[8] < 0 for p in self.client.getClosestPoints(self.cylinder, body, 0.0)):
                    result[i] = True
                    break
        return result

    def close(self):
        self.client.disconnect()


def _plan(world, knowledge, planner_name="RRTstar", goals=2, iterations=300, seed=41):
    planner = MissionPlanner(world, PlannerOptions(iterations=iterations, planner=planner_name), knowledge)
    try:
        configurations = mission_configurations(world, goals, np.random.default_rng([seed, 1]),
                                                lambda q: not planner.scene.in_collision(q))
        return planner.plan_sequence(configurations, seed)
    finally:
        planner.close()


@pytest.fixture(scope="module", params=["contact", "obstacle"])
def learned(request, world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve=request.param),
                                  rng=np.random.default_rng(1))
    results = _plan(world41, knowledge, goals=2, iterations=400)
    return knowledge, results


def _removed_configurations(knowledge, n, rng):
    """n configurations (n, 7) uniform over the removed voxels times the untracked box."""
    tracked = knowledge.tracked_dimensions
    found = []
    while sum(len(f) for f in found) < n:
        q = rng.uniform(knowledge.low, knowledge.high, size=(200_000, 7))
        found.append(q[~knowledge.tree.is_free(q[:, tracked])])
    return np.concatenate(found)[:n]


def test_every_configuration_in_removed_voxels_collides(learned, world41):
    knowledge, results = learned
    assert knowledge.tree.free_fraction < 0.99, "planning should have carved something"
    removed = _removed_configurations(knowledge, 10_000, np.random.default_rng(2))
    checker = BaseOnlyChecker(world41)
    try:
        collides = checker.collides(removed[:, :2])
    finally:
        checker.close()
    assert collides.all(), f"{(~collides).sum()} free configurations were carved, e.g. {removed[~collides][:3]}"


def test_tree_survives_missions_and_only_shrinks(learned):
    knowledge, results = learned
    carved = [r.extra["carved_fraction"] for r in results]
    assert carved == sorted(carved) and carved[-1] > 0
    assert all(r.sampler == "shrink" for r in results)
    assert knowledge.samples_drawn > 0


def test_metrics_fields(learned):
    _, results = learned
    for r in results:
        d = r.to_dict()
        for key in ("carved_fraction", "carves", "sampler_time_s", "carve_time_s", "base_collisions",
                    "arm_collisions"):
            assert key in d
        assert d["sampler_time_s"] >= 0 and d["carve_time_s"] >= 0


@pytest.mark.parametrize("planner_name", ["RRTstar", "RRT", "RRTConnect"])
def test_allocator_plugs_into_planners_and_shares_one_tree(world41, planner_name):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(3))
    tree = knowledge.tree
    _plan(world41, knowledge, planner_name=planner_name, goals=2, iterations=150)
    assert knowledge.samplers_allocated >= 2  # at least one per mission
    assert knowledge.samples_drawn >= 100
    # Every mission carved into the tree held before planning, and a sampler allocated now
    # draws from it: a sampler with a tree of its own would land in the carved part.
    assert tree.free_fraction < 0.99
    from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, make_state_space

    space = make_state_space(StateSpaceOptions(bounds=world41.bounds))
    sampler = knowledge.allocate(space)
    state = ob.State(space)
    drawn = np.empty((2000, 7))
    for i in range(len(drawn)):
        sampler.sampleUniform(state())
        drawn[i] = state_to_array(state)
    assert tree.is_free(drawn[:, knowledge.tracked_dimensions]).all()


def test_sampler_is_uniform_over_the_free_part(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(depth=6), rng=np.random.default_rng(4))
    rng = np.random.default_rng(5)
    for center in rng.uniform([-4, -2.5], [4, 2.5], size=(25, 2)):
        knowledge.tree.carve_region(DiscRegion(center=center, radius=0.6, axes=(0, 1)))
    from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, make_state_space

    space = make_state_space(StateSpaceOptions(bounds=world41.bounds))
    sampler = knowledge.allocate(space)
    state = ob.State(space)
    n = 40_000
    samples = np.empty((n, 7))
    for i in range(n):
        sampler.sampleUniform(state())
        samples[i] = state_to_array(state)
    tree = knowledge.tree
    assert tree.is_free(samples[:, :2]).all()
    # Chi-square over 8 x 8 coarse bins against the exact free volume of each bin.
    bins = 8
    keys = np.stack(np.meshgrid(np.arange(64), np.arange(64), indexing="ij"), -1).reshape(-1, 2)
    free = tree.is_free_voxel(keys)
    expected = np.zeros((bins, bins))
    np.add.at(expected, (keys[:, 0] // 8, keys[:, 1] // 8), free)
    expected *= n / expected.sum()
    cells = np.floor((samples[:, :2] - tree.low) / (tree.high - tree.low) * bins).astype(int)
    observed = np.zeros((bins, bins))
    np.add.at(observed, (cells[:, 0], cells[:, 1]), 1)
    mask = expected >= 5
    assert observed[~mask].sum() <= 5
    _, p = stats.chisquare(observed[mask], expected[mask] * observed[mask].sum() / expected[mask].sum())
    assert p > 0.001
    # Untracked joints stay uniform within their limits.
    for d, (lo, hi) in zip(range(2, 7), zip(knowledge.low[2:], knowledge.high[2:])):
        assert stats.kstest(samples[:, d], stats.uniform(lo, hi - lo).cdf).pvalue > 0.001


def test_no_sample_lands_in_a_voxel_carved_before_it_was_handed_out(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(batch_size=4096), rng=np.random.default_rng(6))
    first = knowledge.draw().copy()  # fills a batch
    region = DiscRegion(center=first[:2], radius=1.5, axes=(0, 1))
    assert knowledge.tree.carve_region(region) > 0
    later = np.array([knowledge.draw().copy() for _ in range(3000)])
    assert knowledge.tree.is_free(later[:, :2]).all()


def test_sample_near_and_gaussian_stay_free_and_close(world41):
    from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, array_to_state, make_state_space

    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(7))
    center = np.array([0.0, 0.0, 0.5, 0.1, -0.2, 0.3, 3.0])
    knowledge.tree.carve_region(DiscRegion(center=center[:2], radius=0.3, axes=(0, 1)))
    space = make_state_space(StateSpaceOptions(bounds=world41.bounds))
    sampler = knowledge.allocate(space)
    near = array_to_state(space, center)
    state = ob.State(space)
    for _ in range(200):
        sampler.sampleUniformNear(state(), near(), 0.5)
        q = state_to_array(state)
        assert knowledge.tree.is_free(q[None, :2])[0]
        assert np.all(np.abs(q[:2] - center[:2]) <= 0.5 + 1e-9)
        assert abs((q[6] - center[6] + np.pi) % (2 * np.pi) - np.pi) <= 0.5 + 1e-9  # wraps past pi
        sampler.sampleGaussian(state(), near(), 0.2)
        q = state_to_array(state)
        assert knowledge.tree.is_free(q[None, :2])[0]
        assert np.all(q[3:6] >= knowledge.low[3:6]) and np.all(q[3:6] <= knowledge.high[3:6])


def test_tracking_yaw_too(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(tracked=("base_x", "base_y", "base_yaw"), depth=7),
                                  rng=np.random.default_rng(8))
    results = _plan(world41, knowledge, goals=1, iterations=200)
    assert knowledge.tree.d == 3 and bool(knowledge.tree.periodic[2])
    assert results[0].extra["carved_fraction"] > 0


@pytest.mark.parametrize("kwargs,match", [
    ({"tracked": ("base_x", "base_z")}, "base_z"),
    ({"tracked": ("base_x", "elbow")}, "base_y"),
    ({"carve": "everything"}, "carve mode"),
    ({"batch_size": 0}, "batch_size"),
])
def test_bad_options(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ShrinkingSamplingOptions(**kwargs)


def test_save_and_load_tree(world41, tmp_path):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(9))
    knowledge.tree.carve_region(DiscRegion(center=(1.0, 1.0), radius=0.5, axes=(0, 1)))
    path = tmp_path / "tree.sst"
    knowledge.save_tree(path)
    fresh = ShrinkingSampling(world41, rng=np.random.default_rng(9))
    fresh.load_tree(path)
    assert fresh.tree.free_voxels == knowledge.tree.free_voxels

    other_world = ShrinkingSampling(generate_world(42), rng=np.random.default_rng(9))
    before = other_world.tree
    with pytest.raises(ValueError, match="signature"):
        other_world.load_tree(path)
    assert other_world.tree is before
    finer = ShrinkingSampling(world41, ShrinkingSamplingOptions(depth=8), rng=np.random.default_rng(9))
    with pytest.raises(ValueError):
        finer.load_tree(path)
    damaged = tmp_path / "damaged.sst"
    damaged.write_bytes(path.read_bytes()[:-20])
    with pytest.raises(ValueError):
        fresh.load_tree(damaged)
    assert fresh.tree.free_voxels == knowledge.tree.free_voxels


def test_tree_with_no_free_space_is_refused(world41, tmp_path):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(depth=4), rng=np.random.default_rng(10))
    knowledge.tree.carve_box(knowledge.tree.low, knowledge.tree.high)
    path = tmp_path / "full.sst"
    knowledge.save_tree(path)
    fresh = ShrinkingSampling(world41, ShrinkingSamplingOptions(depth=4), rng=np.random.default_rng(10))
    with pytest.raises(ValueError, match="no free space"):
        fresh.load_tree(path)


def test_oracle_carves_the_whole_base_obstacle_region_soundly(world41):
    oracle = ShrinkingSampling.oracle(world41, rng=np.random.default_rng(12))
    assert oracle.name == "oracle"
    rng = np.random.default_rng(13)
    removed = _removed_configurations(oracle, 5000, rng)
    checker = BaseOnlyChecker(world41)
    try:
        assert checker.collides(removed[:, :2]).all()
        # And it is nearly complete: free-looking samples rarely collide (only within the
        # margin and voxel boundary band).
        free = rng.uniform(oracle.low, oracle.high, size=(20_000, 7))
        free = free[oracle.tree.is_free(free[:, :2])][:3000]
        assert checker.collides(free[:, :2]).mean() < 0.05
    finally:
        checker.close()


def test_sample_near_a_fully_carved_neighbourhood_falls_back_to_all_free_space(world41):
    from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, array_to_state, make_state_space

    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(14))
    center = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    knowledge.tree.carve_region(DiscRegion(center=center[:2], radius=1.0, axes=(0, 1)))
    space = make_state_space(StateSpaceOptions(bounds=world41.bounds))
    sampler = knowledge.allocate(space)
    state = ob.State(space)
    near = array_to_state(space, center)  # keep the owner alive while its raw state is used
    sampler.sampleUniformNear(state(), near(), 0.3)
    q = state_to_array(state)
    assert knowledge.tree.is_free(q[None, :2])[0]
    assert np.linalg.norm(q[:2] - center[:2]) > 0.9


def test_tree_saved_for_another_robot_is_refused(world41, tmp_path, monkeypatch):
    import shrink_sampler.ompl_adapter.shrinking_sampler as module

    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(15))
    path = tmp_path / "tree.sst"
    knowledge.save_tree(path)
    monkeypatch.setattr(module, "robot_signature", lambda: "another robot")
    with pytest.raises(ValueError, match="signature"):
        ShrinkingSampling(world41, rng=np.random.default_rng(15)).load_tree(path)


def test_carved_base_mask_matches_the_tree(world41):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(16))
    knowledge.tree.carve_region(DiscRegion(center=(1.0, 1.0), radius=0.5, axes=(0, 1)))
    mask = knowledge.carved_base_mask(100)
    assert mask.shape == (60, 100)
    ys, xs = np.nonzero(mask)
    centres = np.stack([-5 + (xs + 0.5) * 0.1, -3 + (ys + 0.5) * 0.1], axis=1)
    assert np.all(np.linalg.norm(centres - 1.0, axis=1) <= 0.5)
    assert mask[int((1.0 + 3) / 0.1), int((1.0 + 5) / 0.1)]
    assert mask.sum() > 0.8 * np.pi * 0.25 / 0.01
    with pytest.raises(ValueError, match="resolution"):
        knowledge.carved_base_mask(0)
