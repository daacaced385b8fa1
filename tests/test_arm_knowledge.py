"""The arm carve rule in the sampler's knowledge: draws, is_carved, carved volume and files.

The reference for the draws is rejection sampling with a predicate written out by hand: the
trees are carved with voxel-aligned boxes, so the carved set is known exactly without them.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from scipy import stats

from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions, load_knowledge
from shrink_sampler.world import generate_world

ARM = ShrinkingSamplingOptions(carve="arm-cells")


def carve_known_boxes(knowledge: ShrinkingSampling) -> None:
    """Voxel-aligned boxes in all three trees (base depth 9, arm depths 8 and 6 by default)."""
    low, high = knowledge.low, knowledge.high
    # Base: x > 2.5, y > 1.5 (voxel edges of the 512-cell axes).
    knowledge.tree.carve_box(np.array([2.5, 1.5]), high[:2])
    four, six = knowledge.arm_trees
    # Four joints: x < 0 and shoulder > 0.
    four.carve_box(np.r_[low[:3], 0.0], np.r_[0.0, high[1:4]])
    # Six joints: x > 0 and elbow in [pi/4, pi/2].
    six.carve_box(np.r_[0.0, low[1:4], np.pi / 4, low[5]], np.r_[high[:4], np.pi / 2, high[5]])


def carved_by_hand(q: np.ndarray) -> np.ndarray:
    x, y, shoulder, elbow = q[:, 0], q[:, 1], q[:, 3], q[:, 4]
    return ((x > 2.5) & (y > 1.5)) | ((x < 0) & (shoulder > 0)) | ((x > 0) & (elbow > np.pi / 4))


def uniform_configurations(knowledge: ShrinkingSampling, n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(knowledge.low, knowledge.high, size=(n, 7))


@pytest.fixture
def carved(world41) -> ShrinkingSampling:
    knowledge = ShrinkingSampling(world41, ARM, rng=np.random.default_rng(31))
    carve_known_boxes(knowledge)
    return knowledge


def test_draws_are_uniform_over_what_every_tree_leaves(carved):
    n = 30_000
    draws = np.array([carved.draw() for _ in range(n)])
    assert not carved_by_hand(draws).any()
    rng = np.random.default_rng(32)
    reference = uniform_configurations(carved, 4 * n, rng)
    reference = reference[~carved_by_hand(reference)]

    def cells(q):  # 4 x 3 x 2 x 3 bins over x, y, shoulder, elbow
        edges = [np.digitize(q[:, 0], [-2.5, 0, 2.5]), np.digitize(q[:, 1], [-1.5, 1.5]),
                 np.digitize(q[:, 3], [0.0]), np.digitize(q[:, 4], [-0.5, np.pi / 4])]
        return ((edges[0] * 3 + edges[1]) * 2 + edges[2]) * 3 + edges[3]

    observed = np.bincount(cells(draws), minlength=72)
    expected = np.bincount(cells(reference), minlength=72)
    used = expected > 0
    assert observed[~used].sum() == 0
    table = np.stack([observed[used], expected[used]])
    assert stats.chi2_contingency(table)[1] > 0.001
    # Joints no tree spans stay uniform; yaw and wrist pitch are spanned but not carved here.
    for d in (2, 5, 6):
        low, high = carved.low[d], carved.high[d]
        assert stats.kstest(draws[:, d], stats.uniform(low, high - low).cdf).pvalue > 0.001


def test_no_draw_lands_in_arm_space_carved_before_it_was_handed_out(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve="arm-cells", batch_size=4096),
                                  rng=np.random.default_rng(33))
    knowledge.draw()  # a batch proposed before the carve
    four = knowledge.arm_trees[0]
    assert four.carve_box(np.r_[knowledge.low[:3], 0.0], np.r_[0.0, knowledge.high[1:4]]) > 0
    later = np.array([knowledge.draw() for _ in range(3000)])
    assert not ((later[:, 0] < 0) & (later[:, 3] > 0)).any()


def test_draw_near_and_gaussian_respect_the_arm_trees(carved):
    center = np.array([-0.3, 0.0, 0.0, 0.2, -0.2, 0.0, 3.0])  # inside the four-joint carve
    near = np.array([carved.draw_near(center, 0.5) for _ in range(500)])
    gaussian = np.array([carved.draw_gaussian(center, 0.2) for _ in range(500)])
    for draws in (near, gaussian):
        assert not carved_by_hand(draws).any()
    inside_box = np.abs(near[:, [0, 1, 3, 4, 5]] - center[[0, 1, 3, 4, 5]]) <= 0.5 + 1e-12
    assert inside_box.all()  # the carved part of the box pushed no draw out of it
    # The free part of the box is uniform in a coordinate the carve does not cut.
    assert stats.kstest(near[:, 5], stats.uniform(-0.5, 1.0).cdf).pvalue > 0.001


def test_draw_near_a_fully_carved_box_falls_back_to_all_free_space(carved):
    center = np.array([-2.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])  # x < 0, shoulder > 0: all carved
    draws = np.array([carved.draw_near(center, 0.3) for _ in range(50)])
    assert not carved_by_hand(draws).any()
    assert np.abs(draws[:, 0] - center[0]).max() > 0.3


def test_is_carved_matches_the_carved_boxes(carved, world41):
    q = uniform_configurations(carved, 20_000, np.random.default_rng(34))
    np.testing.assert_array_equal(carved.is_carved(q), carved_by_hand(q))
    base_only = ShrinkingSampling(world41, rng=np.random.default_rng(35))
    base_only.tree.carve_box(np.array([2.5, 1.5]), base_only.high[:2])
    np.testing.assert_array_equal(base_only.is_carved(q), (q[:, 0] > 2.5) & (q[:, 1] > 1.5))
    with pytest.raises(ValueError, match="shape"):
        carved.is_carved(q[0])


def test_carved_fraction_is_the_volume_share_never_drawn(carved):
    q = uniform_configurations(carved, 200_000, np.random.default_rng(36))
    by_hand = carved_by_hand(q).mean()  # independent Monte Carlo, standard error ~0.001
    assert abs(carved.carved_fraction - by_hand) < 0.02
    assert carved.base_carved_fraction == pytest.approx(0.25 * 0.25)


def test_arm_collisions_carve_the_arm_trees_and_show_in_the_metrics(world41, scene41):
    knowledge = ShrinkingSampling(world41, ARM, rng=np.random.default_rng(37))
    rng = np.random.default_rng(38)
    hits = 0
    while hits < 100:
        reports = scene41.collisions(rng.uniform(knowledge.low, knowledge.high))
        if any(r.robot_link == "lower_arm_link" for r in reports):
            hits += 1
            knowledge.on_collision(reports)
    metrics = knowledge.mission_metrics()  # flushes the queue
    four = metrics["arm_trees"][0]
    assert four["links"] == ["lower_arm_link"] and four["searches"] > 0 and four["voxels_removed"] > 0
    assert metrics["carved_fraction"] >= metrics["base_carved_fraction"]
    assert metrics["carve_mode"] == "arm-cells"


def test_arm_knowledge_round_trips_through_one_file(carved, world41, tmp_path):
    path = tmp_path / "arm.sst"
    carved.save_tree(path)
    fresh = ShrinkingSampling(world41, ARM, rng=np.random.default_rng(39))
    fresh.load_tree(path)
    assert fresh.tree == carved.tree
    assert all(a == b for a, b in zip(fresh.arm_trees, carved.arm_trees))
    draws = np.array([fresh.draw() for _ in range(2000)])
    assert not carved_by_hand(draws).any()


def test_files_of_the_wrong_rule_or_world_are_refused(carved, world41, tmp_path):
    arm_file, base_file = tmp_path / "arm.sst", tmp_path / "base.sst"
    carved.save_tree(arm_file)
    base = ShrinkingSampling(world41, rng=np.random.default_rng(40))
    base.save_tree(base_file)
    arm = ShrinkingSampling(world41, ARM, rng=np.random.default_rng(41))
    before = arm.arm_trees
    with pytest.raises(ValueError, match="base-only.*--carve arm"):
        arm.load_tree(base_file)
    assert arm.arm_trees is before
    with pytest.raises(ValueError, match="knowledge file of an arm carve rule"):
        base.load_tree(arm_file)
    other_world = ShrinkingSampling(generate_world(42), ARM, rng=np.random.default_rng(42))
    with pytest.raises(ValueError, match=r"saved for world seed 41 \(6 rooms\), this is world seed 42"):
        other_world.load_tree(arm_file)
    damaged = tmp_path / "damaged.sst"
    damaged.write_bytes(arm_file.read_bytes()[:-40])
    with pytest.raises(ValueError, match="corrupted|truncated"):
        arm.load_tree(damaged)
    assert "carve=arm-cells;" in carved.signature() and "arm=4x8,6x6" in carved.signature()


def test_load_knowledge_says_what_is_carved_for_every_rule(carved, world41, tmp_path):
    q = uniform_configurations(carved, 5000, np.random.default_rng(43))
    arm_file = tmp_path / "arm.sst"
    carved.save_tree(arm_file)
    saved = load_knowledge(arm_file)
    assert saved.carve == "arm-cells"
    np.testing.assert_array_equal(saved.is_carved(q), carved_by_hand(q))
    for rule in ("contact", "obstacle"):
        base = ShrinkingSampling(world41, ShrinkingSamplingOptions(carve=rule), rng=np.random.default_rng(44))
        base.tree.carve_box(np.array([-5.0, -3.0]), np.array([0.0, 0.0]))
        path = tmp_path / f"{rule}.sst"
        base.save_tree(path)
        saved = load_knowledge(path)
        assert saved.carve == rule
        np.testing.assert_array_equal(saved.is_carved(q), (q[:, 0] < 0) & (q[:, 1] < 0))
    not_knowledge = tmp_path / "plain.sst"
    carved.tree.save(not_knowledge, signature="someone else's")
    with pytest.raises(ValueError, match="not one a shrinking sampler saved"):
        load_knowledge(not_knowledge)


def test_load_knowledge_is_exported_lazily_from_the_package(tmp_path, carved):
    path = tmp_path / "arm.sst"
    carved.save_tree(path)
    code = textwrap.dedent(f"""
        import sys
        import numpy as np
        import shrink_sampler
        heavy = sorted(m for m in sys.modules if m.split(".")[0] in ("ompl", "pybullet", "scipy")
                       or m.startswith("shrink_sampler.carving"))
        assert not heavy, heavy
        saved = shrink_sampler.load_knowledge({str(path)!r})
        q = np.zeros((2, 7))
        q[1, 0], q[1, 3] = -1.0, 1.0
        print(saved.is_carved(q).tolist())
        assert not any(m.split(".")[0] in ("ompl", "pybullet") for m in sys.modules)
    """)
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=environment,
                            timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "[False, True]"


def test_bad_arm_rule_options():
    with pytest.raises(ValueError, match="carve mode"):
        ShrinkingSamplingOptions(carve="arms")
    with pytest.raises(ValueError, match="at least one arm tree"):
        ShrinkingSamplingOptions(carve="arm-cells", arm_trees=())
    with pytest.raises(ValueError, match="distinct"):
        ShrinkingSamplingOptions(carve="arm-cells", arm_trees=ARM.arm_trees[:1] * 2)
