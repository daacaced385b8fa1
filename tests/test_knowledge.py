"""The shrinking sampler's numpy core, without OMPL: draws, carving, persistence, the oracle."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import BaseOnlyChecker, removed_configurations
from scipy import stats

from shrink_sampler.carving.base_regions import DiscRegion
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.collision.reports import BASE_LINK, CollisionReport
from shrink_sampler.robot.model import BASE_RADIUS
from shrink_sampler.world import generate_world


def _wrapped_difference(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return (a - b + np.pi) % (2 * np.pi) - np.pi


@pytest.mark.slow
def test_importing_and_using_the_knowledge_loads_neither_ompl_nor_pybullet():
    code = textwrap.dedent("""
        import sys
        import numpy as np
        from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
        from shrink_sampler.world import WorldOptions, generate_world
        knowledge = ShrinkingSampling.oracle(generate_world(3, WorldOptions(rooms=3)), ShrinkingSamplingOptions(depth=5),
                                             rng=np.random.default_rng(0))
        q = knowledge.draw()
        knowledge.draw_near(q, 0.5)
        knowledge.draw_gaussian(q, 0.1)
        loaded = sorted(m for m in sys.modules if m.split(".")[0] in ("ompl", "pybullet"))
        assert not loaded, loaded
    """)
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]


def test_draws_are_uniform_over_the_free_part(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(depth=6), rng=np.random.default_rng(4))
    rng = np.random.default_rng(5)
    for center in rng.uniform([-4, -2.5], [4, 2.5], size=(25, 2)):
        knowledge.tree.carve_region(DiscRegion(center=center, radius=0.6, axes=(0, 1)))
    n = 40_000
    samples = np.array([knowledge.draw() for _ in range(n)])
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
    assert knowledge.samples_drawn == n


def test_no_sample_lands_in_a_voxel_carved_before_it_was_handed_out(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(batch_size=4096), rng=np.random.default_rng(6))
    first = knowledge.draw().copy()  # fills a batch
    region = DiscRegion(center=first[:2], radius=1.5, axes=(0, 1))
    assert knowledge.tree.carve_region(region) > 0
    later = np.array([knowledge.draw() for _ in range(3000)])
    assert knowledge.tree.is_free(later[:, :2]).all()
    # Independent of the tree: only voxels entirely inside the disc were removed, so no draw
    # lies deeper inside it than one voxel diagonal.
    diagonal = np.linalg.norm((knowledge.tree.high - knowledge.tree.low) / 2 ** knowledge.options.depth)
    assert np.linalg.norm(later[:, :2] - first[:2], axis=1).min() > 1.5 - diagonal


@pytest.mark.slow
@pytest.mark.parametrize("center,distance", [
    ((0.0, 0.0, 0.5, 0.1, -0.2, 0.3, 3.0), 0.5),      # wrist roll's box wraps past pi
    ((-5.0, 2.9, -3.0, 1.5, -1.5, 0.0, 0.0), 0.7),    # clipped at the floor's corner and the arm's limits
])
def test_draw_near_stays_free_and_in_its_box(world41, center, distance):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(7))
    center = np.array(center)
    knowledge.tree.carve_region(DiscRegion(center=center[:2] + 0.1, radius=0.3, axes=(0, 1)))
    draws = np.array([knowledge.draw_near(center, distance) for _ in range(2000)])
    assert knowledge.tree.is_free(draws[:, :2]).all()
    assert np.linalg.norm(draws[:, :2] - center[:2] - 0.1, axis=1).min() > 0.3 - 0.03  # one voxel diagonal
    periodic = [2, 6]
    bounded = [0, 1, 3, 4, 5]
    low = np.maximum(center - distance, knowledge.low)
    high = np.minimum(center + distance, knowledge.high)
    assert np.all(draws[:, bounded] >= low[bounded]) and np.all(draws[:, bounded] <= high[bounded])
    assert np.all(np.abs(_wrapped_difference(draws[:, periodic], center[periodic])) <= distance + 1e-9)
    assert np.all(np.abs(draws[:, periodic]) <= np.pi)
    # An untracked joint is uniform over its part of the box.
    assert stats.kstest(draws[:, 4], stats.uniform(low[4], high[4] - low[4]).cdf).pvalue > 0.001


def test_draw_gaussian_stays_free_and_is_normal_around_the_mean(world41):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(8))
    mean = np.array([1.0, -1.0, 0.2, 0.3, -0.4, 0.5, -3.1])
    std = 0.1
    # Carved space right beside the mean: a share of the raw draws has to be redrawn.
    knowledge.tree.carve_region(DiscRegion(center=mean[:2] + (0.12, 0.0), radius=0.1, axes=(0, 1)))
    draws = np.array([knowledge.draw_gaussian(mean, std) for _ in range(2000)])
    assert knowledge.tree.is_free(draws[:, :2]).all()
    assert np.all(draws >= knowledge.low) and np.all(draws < knowledge.high)
    # Redrawing looks at the tracked coordinates only, so the others stay exactly normal.
    for d in (3, 4, 5):
        assert stats.kstest(draws[:, d], stats.norm(mean[d], std).cdf).pvalue > 0.001
    roll = _wrapped_difference(draws[:, 6], mean[6])
    assert stats.kstest(roll, stats.norm(0.0, std).cdf).pvalue > 0.001


def test_draws_near_a_fully_carved_neighbourhood_fall_back_to_all_free_space(world41):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(14))
    center = np.array([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    knowledge.tree.carve_region(DiscRegion(center=center[:2], radius=1.0, axes=(0, 1)))
    near = np.array([knowledge.draw_near(center, 0.3) for _ in range(50)])
    gaussian = np.array([knowledge.draw_gaussian(center, 0.05) for _ in range(50)])  # then near with 0.15
    for draws in (near, gaussian):
        assert knowledge.tree.is_free(draws[:, :2]).all()
        assert np.linalg.norm(draws[:, :2] - center[:2], axis=1).min() > 0.9
        # The fallback is a uniform draw: the other joints leave the neighbourhood too.
        assert np.abs(draws[:, 3:6]).max() > 0.5


def test_draw_near_and_gaussian_refuse_what_is_not_a_configuration(world41):
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(19))
    with pytest.raises(ValueError, match="center"):
        knowledge.draw_near(np.zeros(2), 0.5)
    with pytest.raises(ValueError, match="mean"):
        knowledge.draw_gaussian(np.zeros((1, 7)), 0.5)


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
    with pytest.raises(ValueError, match=r"saved for world seed 41 \(6 rooms\), this is world seed 42 \(6 rooms\)"):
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


def _voxels_inside_disc(knowledge: ShrinkingSampling, center: np.ndarray, radius: float) -> int:
    """Brute force over the whole voxel grid: voxels whose four corners all lie in the disc."""
    tree = knowledge.tree
    cells = 2 ** knowledge.options.depth
    edges = [np.linspace(tree.low[a], tree.high[a], cells + 1) for a in (0, 1)]
    far_x = np.maximum(np.abs(edges[0][:-1] - center[0]), np.abs(edges[0][1:] - center[0]))
    far_y = np.maximum(np.abs(edges[1][:-1] - center[1]), np.abs(edges[1][1:] - center[1]))
    return int((far_x[:, None] ** 2 + far_y[None, :] ** 2 <= radius ** 2).sum())


def test_after_load_tree_draws_and_carves_use_the_loaded_tree(world41, tmp_path):
    contact_rule = ShrinkingSamplingOptions(carve="contact")  # the disc carve checked below is its
    saved = ShrinkingSampling(world41, contact_rule, rng=np.random.default_rng(17))
    saved.tree.carve_region(DiscRegion(center=(0.0, 0.0), radius=2.0, axes=(0, 1)))
    path = tmp_path / "tree.sst"
    saved.save_tree(path)

    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve="contact", batch_size=4096),
                                  rng=np.random.default_rng(18))
    knowledge.draw()  # a batch drawn from the empty tree, which loading must not hand out
    replaced = knowledge.tree
    knowledge.load_tree(path)
    diagonal = np.linalg.norm((knowledge.tree.high - knowledge.tree.low) / 2 ** knowledge.options.depth)

    # Draws respect the loaded tree's carved disc (a fifth of the floor), all three kinds.
    origin = np.zeros(7)
    draws = np.concatenate([
        np.array([knowledge.draw() for _ in range(3000)]),
        np.array([knowledge.draw_near(np.array([1.9, 0, 0, 0, 0, 0, 0]), 0.5) for _ in range(300)]),
        np.array([knowledge.draw_gaussian(origin, 0.3) for _ in range(300)]),
    ])
    assert np.linalg.norm(draws[:, :2], axis=1).min() > 2.0 - diagonal

    # A carve through the knowledge (the validity checker's listener) lands in the loaded tree.
    contact = np.array([[3.0, 1.5, 0.25]])
    report = CollisionReport(configuration=np.array([3.0, 1.3, 0, 0, 0, 0, 0]), robot_link=BASE_LINK,
                             obstacle="box:0", points_on_obstacle=contact, points_on_robot=contact,
                             distances=np.array([-0.001]))
    free_before = knowledge.tree.free_voxels
    knowledge.on_collision([report])
    removed = knowledge.mission_metrics()["voxels_carved"]
    radius = BASE_RADIUS - knowledge.options.safety_margin
    assert (_voxels_inside_disc(knowledge, contact[0], radius - 1e-6) <= removed
            <= _voxels_inside_disc(knowledge, contact[0], radius + 1e-6))
    assert removed > 0 and knowledge.tree.free_voxels == free_before - removed
    assert replaced.free_voxels == replaced.total_voxels  # the tree it replaced is left alone
    later = np.array([knowledge.draw() for _ in range(3000)])
    assert np.linalg.norm(later[:, :2] - contact[0, :2], axis=1).min() > radius - diagonal
    assert np.linalg.norm(later[:, :2], axis=1).min() > 2.0 - diagonal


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
    removed = removed_configurations(oracle, 5000, rng)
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


def test_tree_saved_for_another_robot_is_refused(world41, tmp_path, monkeypatch):
    import shrink_sampler.carving.knowledge as module

    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(15))
    path = tmp_path / "tree.sst"
    knowledge.save_tree(path)
    monkeypatch.setattr(module, "robot_signature", lambda: "another robot")
    with pytest.raises(ValueError, match="saved for another robot"):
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


@pytest.mark.parametrize(("saved_for", "loaded_for", "message"), [
    ((41, {}), (42, {}), r"saved for world seed 41 \(6 rooms\), this is world seed 42 \(6 rooms\)$"),
    ((41, {}), (41, {"rooms": 5}), r"saved for world seed 41 \(6 rooms\), this is world seed 41 \(5 rooms\)$"),
    ((41, {}), (41, {"width": 11.0}),
     r"saved for another world seed 41 \(6 rooms\): another floor, walls or gates \(world signature [0-9a-f]{12}"),
])
def test_a_tree_for_another_world_names_both_worlds(tmp_path, saved_for, loaded_for, message):
    from shrink_sampler.world import WorldOptions

    def knowledge(seed, options):
        return ShrinkingSampling(generate_world(seed, WorldOptions(**options)), rng=np.random.default_rng(1))

    path = tmp_path / "tree.sst"
    knowledge(*saved_for).save_tree(path)
    with pytest.raises(ValueError, match=message):
        knowledge(*loaded_for).load_tree(path)


def test_a_tree_for_another_carve_rule_names_both_rules(world41, tmp_path):
    path = tmp_path / "tree.sst"
    ShrinkingSampling(world41, ShrinkingSamplingOptions(carve="contact"), rng=np.random.default_rng(1)).save_tree(path)
    with pytest.raises(ValueError, match="saved for carve=contact, this sampler has carve=obstacle$"):
        ShrinkingSampling(world41, rng=np.random.default_rng(1)).load_tree(path)


def test_a_tree_saved_before_seeds_were_stamped_still_loads_and_is_still_refused_elsewhere(world41, tmp_path):
    """Files whose signature holds no world seed or room count: the world's hash decides alone."""
    knowledge = ShrinkingSampling(world41, rng=np.random.default_rng(2))
    knowledge.tree.carve_region(DiscRegion(center=(1.0, 1.0), radius=0.5, axes=(0, 1)))
    old_style = ";".join(part for part in knowledge.signature().split(";")
                         if not part.startswith(("world_seed=", "rooms=")))
    assert "world_seed" not in old_style and old_style.startswith(f"world={world41.signature()};robot=")
    path = tmp_path / "old.sst"
    knowledge.tree.save(path, signature=old_style)
    fresh = ShrinkingSampling(world41, rng=np.random.default_rng(2))
    fresh.load_tree(path)
    assert fresh.tree == knowledge.tree
    with pytest.raises(ValueError, match=r"saved for another world \(world signature [0-9a-f]{12}"):
        ShrinkingSampling(generate_world(42), rng=np.random.default_rng(2)).load_tree(path)


def test_a_tree_without_any_signature_is_refused(world41, tmp_path):
    path = tmp_path / "bare.sst"
    ShrinkingSampling(world41, rng=np.random.default_rng(3)).tree.save(path)
    with pytest.raises(ValueError, match="saved for something else"):
        ShrinkingSampling(world41, rng=np.random.default_rng(3)).load_tree(path)
