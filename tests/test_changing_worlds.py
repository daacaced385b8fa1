"""Worlds that change between missions: knowledge follows the edits, end to end.

The world of seed 41 (6 rooms); mission 1 learns with the ``obstacle`` rule, then wall-5 is
removed before mission 2. References are independent of the code under test: a fresh tree
carved with the remaining known boxes' footprints (the dense reference of what must stay
carved), a separate pybullet scene built from the edited world (every probe in what stays
carved must collide there), and the free-volume share of the freed voxels (what uniform draws
must hit).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from shrink_sampler.carving.base_provenance import base_regions, infer_footprint_provenance
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run
from shrink_sampler.robot.model import configuration_bounds
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world.changes import Changes

REMOVED = "wall-5"
ITERATIONS = 300


def _changes(edits: list[dict], mission: int = 1) -> Changes:
    return Changes.from_dict({"format": "shrink-sampler-changes", "version": 1,
                              "changes": [{"mission": mission, "edits": edits}]})


REMOVE = _changes([{"action": "remove", "id": REMOVED}])


def _footprint_regions(world, box_ids, knowledge):
    """The obstacle rule's regions of ``box_ids`` in ``world`` (the reference carves them)."""
    regions = []
    for box_id in box_ids:
        report = CollisionReport(configuration=np.zeros(7), robot_link="base_link", obstacle="box:0",
                                 points_on_obstacle=np.zeros((0, 3)), points_on_robot=np.zeros((0, 3)),
                                 distances=np.zeros(0), footprint=ObstacleFootprint.of_box(world.box_by_id(box_id)))
        regions += base_regions(report, knowledge.carver.options, knowledge.carver.axes)
    return regions


def _voxel_centres(tree: SampleSpaceTree) -> np.ndarray:
    n = 2 ** tree.depth
    axes = [tree.low[a] + (np.arange(n) + 0.5) * (tree.high[a] - tree.low[a]) / n for a in range(tree.d)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, tree.d)


@pytest.fixture(scope="module")
def learnt():
    """Mission 1 of the run (the same in every run of these changes), and its knowledge."""
    run = execute_run(RunSpec(TaskSpec("world41", 6, 1, 41), 0, "shrink", ITERATIONS))
    knowledge = run.strategy
    assert REMOVED in knowledge.carver.provenance.boxes  # mission 1 ran into wall-5
    return run, knowledge


@pytest.fixture(scope="module")
def changed(learnt):
    """The knowledge after wall-5 is removed: (before tree, knowledge, edited world, freed voxels)."""
    run, knowledge = learnt
    before = SampleSpaceTree.from_bytes(knowledge.tree.to_bytes())
    known = sorted(knowledge.carver.provenance.boxes)
    edited = run.world.with_edits(REMOVE.edits_before(1))
    freed = knowledge.follow_world(edited)
    return before, knowledge, edited, freed, known


def test_removal_frees_exactly_the_exclusive_share(learnt, changed):
    run, _ = learnt
    before, knowledge, edited, freed, known = changed
    reference = SampleSpaceTree(before.low, before.high, before.depth, periodic=list(before.periodic))
    for region in _footprint_regions(edited, [b for b in known if b != REMOVED], knowledge):
        reference.carve_region(region)
    centres = _voxel_centres(before)
    assert freed > 0
    assert freed == before.removed_voxels - knowledge.tree.removed_voxels
    assert np.array_equal(knowledge.tree.is_free(centres), reference.is_free(centres))
    # The carved fraction falls by the freed voxels' share of the volume.
    assert knowledge.carved_fraction == pytest.approx(
        1.0 - before.free_fraction - freed / before.total_voxels, abs=1e-12)
    # The record rebuilt from the tree alone frees the same voxels.
    copy = SampleSpaceTree.from_bytes(before.to_bytes())
    inferred = infer_footprint_provenance(copy, run.world, knowledge.carver.axes, knowledge.carver.options)
    assert inferred.forget_box(REMOVED) == freed


def _carved_probes(knowledge, rng, n):
    low, high = configuration_bounds(knowledge.world.bounds)
    found = []
    while sum(len(f) for f in found) < n:
        q = rng.uniform(low, high, (50_000, 7))
        found.append(q[knowledge.is_carved(q)])
    return np.concatenate(found)[:n]


def _all_collide(world, probes):
    from shrink_sampler.collision.bullet_scene import BulletScene

    with BulletScene(world) as scene:  # built from the edited world, not followed
        return sum(not scene.in_collision(q) for q in probes)


def test_what_stays_carved_collides_in_the_changed_world(changed):
    _, knowledge, edited, _, _ = changed
    probes = _carved_probes(knowledge, np.random.default_rng(5), 20_000)
    assert _all_collide(edited, probes) == 0


@pytest.mark.slow
def test_what_stays_carved_collides_in_the_changed_world_100k(changed):
    _, knowledge, edited, _, _ = changed
    probes = _carved_probes(knowledge, np.random.default_rng(6), 100_000)
    assert _all_collide(edited, probes) == 0


def test_draws_reach_the_freed_space(changed):
    before, knowledge, _, freed, _ = changed
    draws = np.array([knowledge.draw() for _ in range(6000)])
    xy = draws[:, list(knowledge.tracked_dimensions)]
    assert knowledge.tree.is_free(xy).all()
    in_freed = ~before.is_free(xy)
    share = freed / knowledge.tree.free_voxels  # uniform over free voxels of equal volume
    n = len(draws)
    sigma = np.sqrt(share * (1 - share) / n)
    assert in_freed.sum() > 0
    assert abs(in_freed.mean() - share) < 4.5 * sigma, (in_freed.mean(), share)


def test_free_draws_near_the_removed_box_match_rejection_sampling_of_the_changed_world(learnt, changed):
    """Chi-square homogeneity over 5 x 5 bins of the base plane around wall-5's former footprint:
    the sampler's draws that are free in the changed world (a separate pybullet scene) against
    uniform configurations free there (rejection sampling). Uniform over what is left contains
    every free configuration, so given "free" both are uniform over the changed world's free
    space; knowledge that kept the removed box carved leaves its bins (nearly) empty, which the
    same test refuses (checked on the draws with the formerly carved ones dropped)."""
    from scipy.stats import chi2_contingency

    from shrink_sampler.collision.bullet_scene import BulletScene

    run, _ = learnt
    before, knowledge, edited, _, _ = changed
    corners = run.world.box_by_id(REMOVED).footprint_corners()
    axes = list(knowledge.tracked_dimensions)
    low, high = configuration_bounds(knowledge.world.bounds)
    lo = np.maximum(corners.min(axis=0) - 0.4, low[axes])  # the window, inside the floor
    hi = np.minimum(corners.max(axis=0) + 0.4, high[axes])
    rng = np.random.default_rng(11)
    draws = np.array([knowledge.draw() for _ in range(60_000)])
    draws = draws[np.all((draws[:, axes] >= lo) & (draws[:, axes] <= hi), axis=1)]
    reference = rng.uniform(low, high, (len(draws), 7))
    reference[:, axes] = rng.uniform(lo, hi, (len(draws), 2))
    with BulletScene(edited) as scene:
        draws = draws[[not scene.in_collision(q) for q in draws]]
        reference = reference[[not scene.in_collision(q) for q in reference]]

    def histogram(q):
        return np.histogram2d(q[:, axes[0]], q[:, axes[1]], bins=5, range=[[lo[0], hi[0]], [lo[1], hi[1]]])[0].ravel()

    def p_value(a, b):
        table = np.array([histogram(a), histogram(b)])
        return chi2_contingency(table[:, table.sum(axis=0) > 0]).pvalue

    assert len(draws) > 1500 and len(reference) > 1500
    formerly_carved = ~before.is_free(draws[:, axes])
    assert formerly_carved.mean() > 0.05  # the freed space is a real part of the window
    assert p_value(draws, reference) > 1e-3
    assert p_value(draws[~formerly_carved], reference) < 1e-6


def _run(changes, on_change="follow", goals=2, sampler="shrink"):
    return execute_run(RunSpec(TaskSpec("world41", 6, goals, 41), 0, sampler, ITERATIONS, changes=changes,
                               on_change=on_change))


@pytest.fixture(scope="module")
def followed_and_forgotten():
    return _run(REMOVE, "follow"), _run(REMOVE, "forget")


def test_missions_report_their_world(followed_and_forgotten):
    followed, _ = followed_and_forgotten
    first, second = (m.to_dict() for m in followed.missions)
    assert first["edits_applied"] == [] and second["edits_applied"] == [REMOVED]
    assert first["world_signature"] == followed.world.signature()
    assert second["world_signature"] == followed.world.with_edits(REMOVE.edits_before(1)).signature()


def test_updated_knowledge_starts_mission_2_with_what_still_holds(followed_and_forgotten):
    followed, forgotten = followed_and_forgotten
    # Mission 1 is the same run in both; mission 2 differs only in what the sampler knows.
    assert followed.missions[0].rejected_nodes == forgotten.missions[0].rejected_nodes
    kept, fresh = followed.missions[1], forgotten.missions[1]
    assert kept.extra["carved_trace"][0][1] > fresh.extra["carved_trace"][0][1] == 0.0
    assert kept.extra["carved_fraction"] > fresh.extra["carved_fraction"]


@pytest.mark.slow
def test_updated_knowledge_rejects_no_more_than_knowledge_thrown_away_over_seeds():
    """Mission 2's rejected nodes summed over run seeds 0-3 (single seeds go either way: the
    mission's own randomness is of the same size as the difference)."""
    kept = fresh = 0
    for seed in range(4):
        for mode in ("follow", "forget"):
            run = execute_run(RunSpec(TaskSpec("world41", 6, 2, 41), seed, "shrink", ITERATIONS, changes=REMOVE,
                                      on_change=mode))
            if mode == "follow":
                kept += run.missions[1].rejected_nodes
            else:
                fresh += run.missions[1].rejected_nodes
    assert kept <= fresh, (kept, fresh)


def test_goal_in_an_added_box_makes_the_mission_unsolvable():
    world = TaskSpec("world41", 6, 2, 41).build_world()
    spec = RunSpec(TaskSpec("world41", 6, 2, 41), 0, "shrink", 50)
    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.planning.missions import mission_configurations

    with BulletScene(world) as scene:
        goals = mission_configurations(world, 2, spec.task.mission_rng(), lambda q: not scene.in_collision(q))
    x, y = goals[2][:2]
    crate = _changes([{"action": "add", "id": "crate", "box": {"center": [float(x), float(y), 0.4],
                                                               "size": [0.3, 0.3, 0.8], "yaw": 0.0,
                                                               "kind": "wall"}}])
    run = execute_run(RunSpec(spec.task, 0, "shrink", 50, changes=crate))
    second = run.missions[1].to_dict()
    assert not second["solved"] and "goal configuration collides" in second["unsolvable"]
    assert second["edits_applied"] == ["crate"]


def test_run_spec_with_and_without_changes():
    task = TaskSpec("world41", 6, 2, 41)
    plain = RunSpec(task, 0, "shrink")
    assert plain.key == "world41_seed0_shrink" and "changes" not in plain.to_dict()
    with_changes = RunSpec(task, 0, "shrink", changes=REMOVE, on_change="forget")
    assert with_changes.key.startswith("world41_seed0_shrink-changes") and with_changes.key.endswith("-forget")
    assert RunSpec.from_dict(json.loads(json.dumps(with_changes.to_dict()))) == with_changes
    assert RunSpec.from_dict(plain.to_dict()) == plain
    with pytest.raises(ConfigurationError, match="cannot follow"):
        RunSpec(task, 0, "valid-oracle", changes=REMOVE)
    with pytest.raises(ConfigurationError, match="needs changes"):
        RunSpec(task, 0, "shrink", on_change="forget")


def test_knowledge_saved_in_a_stage_loads_with_the_changes(changed, tmp_path):
    _, knowledge, edited, _, _ = changed
    path = tmp_path / "stage1.tree"
    knowledge.save_tree(path)  # saved in the world after the removal
    world = TaskSpec("world41", 6, 2, 41).build_world()
    fresh = ShrinkingSampling(world, rng=np.random.default_rng(0))
    with pytest.raises(FileFormatError, match="saved for"):
        fresh.load_tree(path)
    fresh.load_tree(path, changes=REMOVE)
    # Loaded into the original world: wall-5 stands again (it is learnt anew), nothing else moved.
    assert fresh.tree.removed_voxels == knowledge.tree.removed_voxels
    fresh.follow_world(edited)
    assert fresh.tree.removed_voxels == knowledge.tree.removed_voxels
    contact = ShrinkingSampling(world, ShrinkingSamplingOptions(carve="contact"), rng=np.random.default_rng(0))
    with pytest.raises(ConfigurationError, match="contact"):
        contact.load_tree(path, changes=REMOVE)


def test_cli_plan_with_changes(tmp_path, capsys, changed, followed_and_forgotten):
    from shrink_sampler.cli import main

    before, knowledge, edited, freed, _ = changed
    followed, forgotten = followed_and_forgotten
    path = tmp_path / "changes.json"
    REMOVE.save(path)
    assert main(["plan", "--seed", "41", "--goals", "2", "--iterations", str(ITERATIONS), "--sampler", "shrink",
                 "--changes", str(path), "--json", "--probes", "3000"]) == 0
    document = json.loads(capsys.readouterr().out)
    first, second = document["missions"]
    # What stays carved after the change, checked in a separate scene of the edited world.
    probes = document["probes"]
    assert probes["world_signature"] == edited.signature()
    assert probes["probes"] == 3000 and probes["free"] == 0 and probes["control_free"] > 0
    assert first["edits_applied"] == [] and second["edits_applied"] == [REMOVED]
    assert second["world_signature"] == edited.signature()
    # Mission 2 starts from mission 1's knowledge less wall-5's exclusive share (the fixture's
    # mission 1 is the same run): its carved-fraction trace begins at the restored value.
    assert first["carved_fraction"] == pytest.approx(1.0 - before.free_fraction, abs=1e-12)
    assert second["carved_trace"][0][1] == pytest.approx(
        1.0 - before.free_fraction - freed / before.total_voxels, abs=1e-12)
    # The CLI's run is the API's run with the knowledge following the edit, not the one forgetting.
    assert second["carved_fraction"] == followed.missions[1].extra["carved_fraction"]
    assert second["carved_fraction"] != forgotten.missions[1].extra["carved_fraction"]


def test_cli_refuses_probes_without_knowledge(capsys):
    from shrink_sampler.cli import main

    assert main(["plan", "--seed", "41", "--goals", "1", "--probes", "10"]) == 2
    assert "--probes needs --sampler" in capsys.readouterr().err


def test_cli_refuses_a_bad_changes_file(tmp_path, capsys):
    from shrink_sampler.cli import main

    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"format": "shrink-sampler-changes", "version": 1,
                                "changes": [{"mission": 1, "edits": [{"action": "remove", "id": "wall-99"}]}]}))
    assert main(["plan", "--seed", "41", "--goals", "2", "--sampler", "shrink", "--changes", str(path)]) == 2
    err = capsys.readouterr().err
    assert "changes[0]" in err and "wall-99" in err
    assert main(["plan", "--seed", "41", "--sampler", "shrink", "--on-change", "forget"]) == 2
    assert "needs --changes" in capsys.readouterr().err


def test_arm_rule_forgets_removed_boxes_and_stays_sound():
    run = execute_run(RunSpec(TaskSpec("world41", 6, 1, 41), 0, "shrink", ITERATIONS, carve="arm"))
    knowledge, world = run.strategy, run.world
    known = {world.box_ids[int(name[4:])] for name in knowledge.arm_obstacles.footprints}
    removed = sorted(known - {"perimeter-0", "perimeter-1", "perimeter-2", "perimeter-3"})[0]
    grow = knowledge.rule.grow_count
    edited = world.with_edits(_changes([{"action": "remove", "id": removed}]).edits_before(1))
    knowledge.follow_world(edited)
    names = {edited.box_ids[int(name[4:])] for name in knowledge.arm_obstacles.footprints}
    assert names == known - {removed}  # the rest renamed to their indices in the edited world
    assert knowledge.rule.grow_count > grow  # buffered draws start afresh
    probes = _carved_probes(knowledge, np.random.default_rng(7), 5000)
    assert _all_collide(edited, probes) == 0
    draws = np.array([knowledge.draw() for _ in range(500)])
    assert not knowledge.is_carved(draws).any()


def test_a_rule_that_cannot_follow_is_refused():
    from shrink_sampler.carving.carve_rules import CARVE_RULES, BaseRule, register_carve_rule

    class Own(BaseRule):
        rejects = True

        def __init__(self, context):
            super().__init__(context, "obstacle")

    register_carve_rule("own-region-test", Own)
    try:
        world = TaskSpec("world41", 6, 2, 41).build_world()
        knowledge = ShrinkingSampling(world, ShrinkingSamplingOptions(carve="own-region-test"),
                                      rng=np.random.default_rng(0))
        with pytest.raises(ConfigurationError, match="follow_world"):
            knowledge.follow_world(world.with_edits(REMOVE.edits_before(1)))
    finally:
        del CARVE_RULES["own-region-test"]


def test_changing_rooms_scenario(capsys):
    from shrink_sampler.cli import main
    from shrink_sampler.scenarios.rooms import changing_rooms, run

    world = TaskSpec("world41", 6, 3, 41).build_world()
    changes = changing_rooms(world)
    changes.validate_for(world)
    closed, door = changes.steps[0][1][0].id, changes.steps[2][1][0].id
    final = changes.world_before(world, 2)
    assert closed in final.gate_ids and door in final.box_ids
    opening = world.gates[world.gate_ids.index(closed)]
    assert np.allclose(final.box_by_id(door).center[:2], opening.center)
    document = run(sampler="shrink", goals=3, iterations=60, changing=True)
    assert [bool(m["edits_applied"]) for m in document["missions"]] == [True, True, True]
    assert document["missions"][2]["edits_applied"] == [door]
    assert main(["scenario", "arm-shelf", "--changing"]) == 2
    assert "rooms scenario" in capsys.readouterr().err


def test_changing_worlds_suite():
    from pathlib import Path

    from shrink_sampler.experiments.suite import load_suite, suite_from_dict

    suite = load_suite(Path(__file__).parent.parent / "scenarios" / "changing_worlds.json")
    runs = suite.runs()
    per_task_seed = {(r.task.id, r.seed) for r in runs}
    assert len(runs) == 3 * len(per_task_seed)  # uniform, shrink following, shrink forgetting
    assert {(r.sampler, r.on_change) for r in runs} == {("uniform", "follow"), ("shrink", "follow"),
                                                        ("shrink", "forget")}
    assert all(r.changes is not None for r in runs) and len({r.key for r in runs}) == len(runs)
    data = json.loads((Path(__file__).parent.parent / "scenarios" / "changing_worlds.json").read_text())
    data["tasks"][0]["changes"]["changes"][0]["mission"] = -1
    with pytest.raises(ConfigurationError, match=r"tasks\[0\]\.changes"):
        suite_from_dict(data)
    data = json.loads((Path(__file__).parent.parent / "scenarios" / "changing_worlds.json").read_text())
    data["samplers"] = ["uniform", "shrink", "valid-oracle"]
    with pytest.raises(ConfigurationError, match="cannot follow"):
        suite_from_dict(data)


def _random_edit(world, rng):
    """One random edit of ``world``: remove, move or add a box, or close a gate."""
    from shrink_sampler.world import Box
    from shrink_sampler.world.edits import AddBox, MoveObstacle, RemoveObstacle

    walls = [i for i in world.box_ids if i.startswith("wall")]
    kind = rng.integers(4)
    if kind == 0 and walls:
        return RemoveObstacle(str(rng.choice(walls)))
    if kind == 1 and walls:
        box = world.box_by_id(str(rng.choice(walls)))
        return MoveObstacle(world.box_ids[world.boxes.index(box)],
                            center=(box.center[0] + rng.uniform(-0.5, 0.5), box.center[1] + rng.uniform(-0.5, 0.5)))
    if kind == 2 and world.gate_ids:
        return RemoveObstacle(str(rng.choice(world.gate_ids)))
    xmin, xmax, ymin, ymax = world.bounds
    return AddBox(Box(center=(rng.uniform(xmin + 1, xmax - 1), rng.uniform(ymin + 1, ymax - 1), 0.4),
                      size=(rng.uniform(0.2, 0.8), rng.uniform(0.2, 0.8), 0.8), yaw=float(rng.uniform(-3, 3)),
                      kind="wall"))


@pytest.mark.parametrize("seed", range(4))
def test_random_edit_sequences_keep_the_oracle_exact(seed):
    """After any sequence of edits, the oracle's followed tree is the oracle of the edited world
    (every carved voxel justified by a box that stands, nothing lost)."""
    rng = np.random.default_rng(seed)
    world = TaskSpec("world41", 6, 2, 41).build_world()
    options = ShrinkingSamplingOptions(depth=8)
    knowledge = ShrinkingSampling.oracle(world, options, rng=np.random.default_rng(0))
    applied = 0
    while applied < 5:
        try:
            edited = world.with_edits(_random_edit(world, rng))
        except ConfigurationError:
            continue  # off the floor or a taken id: draw another
        knowledge.follow_world(edited)
        world, applied = edited, applied + 1
        reference = ShrinkingSampling.oracle(world, options, rng=np.random.default_rng(0))
        centres = _voxel_centres(reference.tree)
        assert np.array_equal(knowledge.tree.is_free(centres), reference.tree.is_free(centres)), applied


def _change_documents():
    """Synthetic runs of a suite whose one task loses wall-5 before mission 2 (3 seeds, 3 goals).

    Rejected nodes and CPU s to the first solution per seed and mission, chosen by hand:
    uniform [[100, 90, 80]], follow [[60, 40, 30]], forget [[60, 50, 36]] for every seed but
    with seed s adding s to each value; follow's mission 2 of seed 2 is unsolved.
    """
    from shrink_sampler.experiments.suite import suite_from_dict

    suite = suite_from_dict({
        "name": "change-synthetic", "iterations": 100, "seeds": [0, 1, 2], "samplers": ["uniform", "shrink"],
        "on_change": ["follow", "forget"],
        "tasks": [{"id": "t1", "rooms": 4, "goals": 3, "world_seed": 100, "changes": REMOVE.to_dict()}]})
    task = suite.tasks[0]
    values = {"uniform": [100, 90, 80], "follow": [60, 40, 30], "forget": [60, 50, 36]}
    cpu = {"uniform": [1.0, 1.0, 1.0], "follow": [0.5, 0.25, 0.2], "forget": [0.5, 1.0, 0.4]}
    docs = []
    for seed in suite.seeds:
        for arm, (sampler, mode) in {"uniform": ("uniform", "follow"), "follow": ("shrink", "follow"),
                                     "forget": ("shrink", "forget")}.items():
            spec = RunSpec(task, seed, sampler, 100, suite.time_limit_s, changes=REMOVE, on_change=mode)
            missions = []
            for k in range(3):
                solved = not (arm == "follow" and seed == 2 and k == 1)
                carved = 0.0 if k == 0 or (arm == "forget" and k == 1) else 0.1 * k
                missions.append({"mission": k, "rejected_nodes": values[arm][k] + seed, "solved": solved,
                                 "first_solution_cpu_s": cpu[arm][k] if solved else None, "planning_cpu_s": 2.0,
                                 "carved_trace": [[0, carved]], "edits_applied": [REMOVED] if k == 1 else []})
            docs.append({"spec": spec.to_dict(), "key": spec.key, "missions": missions})
    return suite, docs


def test_the_report_compares_follow_forget_and_uniform_per_mission_after_a_change():
    from shrink_sampler.experiments.changing_worlds_report import change_rows, changing_worlds_section
    from shrink_sampler.experiments.run_index import RunIndex

    suite, docs = _change_documents()
    index = RunIndex(suite, docs)
    rows = change_rows(index)
    assert [(r.task, r.mission) for r in rows] == [("t1", 1), ("t1", 2), ("t1", 3),
                                                   ("just after a change (pooled)", 0),
                                                   ("every mission from the first change on (pooled)", 0)]
    first, second, third, just_after, from_first = rows
    assert first.edits == "" and second.edits == "remove wall-5" and third.edits == ""
    # Mission 2: rejected medians over seeds 0-2 (values + seed), solved counts, the carved start.
    assert {a: c.rejected_median for a, c in second.cells.items()} == {"uniform": 91, "follow": 41, "forget": 51}
    assert {a: c.solved for a, c in second.cells.items()} == {"uniform": 3, "follow": 2, "forget": 3}
    assert second.cells["follow"].start_carved_median == pytest.approx(0.1)
    assert second.cells["forget"].start_carved_median == 0.0
    # Follow vs forget, paired by seed: (40 + s - 50 - s) / (50 + s): -20, -19.6, -19.2 %.
    assert second.follow_vs_forget_rejected.median == pytest.approx(100 * -10 / 51)
    # CPU ratios over missions both solved (seeds 0, 1): 0.25 / 1.0 each.
    assert second.follow_vs_forget_cpu.value == pytest.approx(0.25) and second.follow_vs_forget_cpu.n == 2
    assert first.follow_vs_forget_rejected.median == 0.0  # before the change: the same run
    # Pooled "just after a change" holds mission 2 only; "from the first change on" missions 2 and 3.
    assert just_after.cells["uniform"].missions == 3 and from_first.cells["uniform"].missions == 6
    assert from_first.follow_vs_forget_cpu.value == pytest.approx((0.25 ** 2 * 0.5 ** 3) ** (1 / 5))
    markdown = changing_worlds_section(index)
    assert "| t1 | 2 | remove wall-5 | 3/3 | 2/3 | 3/3 | 91 | 41 | 51 |" in markdown
    # A static world has no such section; the report's other tables pair follow with uniform.
    static = RunIndex(suite.__class__(**{**suite.__dict__, "task_changes": {}}), [])
    assert changing_worlds_section(static) is None
    from shrink_sampler.experiments.run_index import Arm, primary_condition

    follow = Arm("shrink", suite.reported_carve)
    pairs = list(index.pairs(primary_condition(suite), suite.tasks[0], follow))
    assert [(seed, [m["rejected_nodes"] for m in a]) for seed, a, _ in pairs] == [
        (s, [60 + s, 40 + s, 30 + s]) for s in suite.seeds]
