"""The planners a user compares with: each calls the sampler where it should, the roadmaps are
kept across missions, missions stop at the first solution when asked, and the time split adds up."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from shrink_sampler.carving.knowledge import ShrinkingSampling
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.experiments.suite import suite_from_dict
from shrink_sampler.planning import cpu_split
from shrink_sampler.planning.mission_planner import MissionPlanner
from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.planning.planner_options import PLANNERS, PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run

#: A small world whose three missions every planner here solves within a few thousand iterations.
TASK = TaskSpec("planners", 4, 3, 3)


@pytest.fixture(scope="module")
def world():
    return TASK.build_world()


@pytest.fixture(scope="module")
def configurations(world):
    planner = MissionPlanner(world, PlannerOptions())
    try:
        return mission_configurations(world, TASK.goals, TASK.mission_rng(),
                                      lambda q: not planner.scene.in_collision(q))
    finally:
        planner.close()


def _knowledge(world) -> ShrinkingSampling:
    return ShrinkingSampling(world, rng=np.random.default_rng(5))


@pytest.mark.parametrize("name", ["RRTstar", "RRTConnect"])
def test_tree_planners_draw_once_per_iteration_from_the_sampler(world, configurations, name):
    """Without goal bias RRT* samples exactly once an iteration; RRTConnect does too."""
    knowledge = _knowledge(world)
    planner = MissionPlanner(world, PlannerOptions(iterations=40, planner=name, goal_bias=0.0), knowledge)
    try:
        result = planner.plan(configurations[0], configurations[1], seed=3)
    finally:
        planner.close()
    assert knowledge.samplers_allocated >= 1
    assert result.iterations > 0 and knowledge.samples_drawn == result.iterations


def test_lazy_prm_star_draws_one_milestone_per_roadmap_iteration(world, configurations):
    knowledge = _knowledge(world)
    planner = MissionPlanner(world, PlannerOptions(iterations=60, planner="LazyPRMstar"), knowledge)
    try:
        result = planner.plan(configurations[0], configurations[1], seed=3)
        assert knowledge.samplers_allocated >= 1
        assert knowledge.samples_drawn == result.iterations > 0
        # Milestones drawn, less those lazy checking found in collision, and the start and goal.
        assert 2 < result.extra["vertices"] <= result.iterations + 2
    finally:
        planner.close()


def test_prm_star_samples_its_milestones_from_the_sampler(world, configurations):
    knowledge = _knowledge(world)
    planner = MissionPlanner(world, PlannerOptions(iterations=15, planner="PRMstar"), knowledge)
    try:
        result = planner.plan(configurations[0], configurations[1], seed=3)
    finally:
        planner.close()
    assert knowledge.samplers_allocated >= 1 and knowledge.samples_drawn >= result.extra["vertices"] - 2 > 0


@pytest.mark.parametrize("name", ["InformedRRTstar", "BITstar"])
def test_informed_planners_draw_their_informed_sets_from_the_sampler(world, configurations, name):
    """Rejection-sampled informed sets: the draws come from the space's sampler (the shrinking one
    here), one per sample before the first solution (goal-bias iterations draw none), one or more
    after it."""
    knowledge = _knowledge(world)
    planner = MissionPlanner(world, PlannerOptions(iterations=300, planner=name), knowledge)
    try:
        result = planner.plan(configurations[0], configurations[1], seed=0)
    finally:
        planner.close()
    assert result.solved and result.first_solution_iteration < result.iterations == 300
    assert knowledge.samplers_allocated >= 1 and knowledge.samples_drawn > 0.8 * result.iterations
    # The rejection-informed objective is path length: its cost of the final path is the path's length.
    assert result.extra["cost_trace_s"][-1][1] == pytest.approx(result.path_length, rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["LazyPRMstar", "PRMstar"])
def test_roadmap_is_kept_across_missions(name):
    """The second mission starts from the first one's roadmap (``clearQuery``, not ``clear``)."""
    budget = 40 if name == "LazyPRMstar" else 8
    result = execute_run(RunSpec(TASK, 0, "shrink", budget, planner=name))
    missions = [m.to_dict() for m in result.missions]
    assert len(missions) == TASK.goals and missions[0]["roadmap_vertices_at_start"] == 0
    assert result.missions[1].extra["vertices"] == missions[1]["vertices"]
    for before, after in itertools.pairwise(missions):
        # The roadmap grows by this mission's milestones and its new start and goal.
        assert after["roadmap_vertices_at_start"] == before["vertices"] > 0
        assert after["vertices"] > after["roadmap_vertices_at_start"]


def test_tree_planners_start_every_mission_afresh(world, configurations):
    planner = MissionPlanner(world, PlannerOptions(iterations=30))
    try:
        planner.plan(configurations[0], configurations[1], seed=3)
        first = planner.planner
        result = planner.plan(configurations[1], configurations[2], seed=4)
        assert planner.planner is not first and "roadmap_vertices_at_start" not in result.extra
        assert result.extra["vertices"] <= result.iterations + 1
    finally:
        planner.close()


def _stopped_and_unstopped(world, configurations, name: str, iterations: int, seed: int):
    """Mission 1 planned with ``name`` stopped at its first solution, and the same mission not stopped."""
    results = {}
    for first in (True, False):
        planner = MissionPlanner(world, PlannerOptions(iterations=iterations, planner=name, stop_at_first_solution=first))
        try:
            results[first] = planner.plan(configurations[0], configurations[1], seed=seed)
        finally:
            planner.close()
    return results[True], results[False]


@pytest.mark.parametrize("name", ["RRTstar", "InformedRRTstar", "BITstar"])
def test_a_mission_stops_at_its_first_solution(world, configurations, name):
    """Stopped and unstopped missions of one seed find the same first solution; only the unstopped
    one goes on to its budget."""
    stopped, unstopped = _stopped_and_unstopped(world, configurations, name, 200, 0)
    assert stopped.solved and unstopped.solved
    assert stopped.first_solution_iteration == unstopped.first_solution_iteration == stopped.iterations
    assert unstopped.iterations == 200
    assert stopped.first_solution_cpu_s <= stopped.planning_cpu_s


@pytest.mark.parametrize("name", ["RRTConnect", "LazyPRMstar"])
def test_non_optimising_and_roadmap_planners_stop_at_their_first_solution(world, configurations, name):
    """RRTConnect always stops at its first solution; LazyPRM* only with the infinite threshold
    (without it, it keeps improving to the budget)."""
    stopped, unstopped = _stopped_and_unstopped(world, configurations, name, 400, 3)
    assert stopped.solved and unstopped.solved and stopped.iterations < 400
    # Neither reports its solution through OMPL's callback: it is the last iteration of the stopped mission.
    assert stopped.first_solution_iteration == stopped.iterations
    assert stopped.first_solution_cpu_s == stopped.planning_cpu_s
    assert unstopped.first_solution_iteration <= unstopped.iterations
    if name == "LazyPRMstar":
        assert unstopped.iterations > stopped.iterations
    else:
        assert unstopped.iterations == stopped.iterations


def test_the_split_covers_the_wrapped_calls_and_is_removed_at_close(world, configurations):
    knowledge = _knowledge(world)
    planner = MissionPlanner(world, PlannerOptions(iterations=80, stop_at_first_solution=False), knowledge)
    scene, checker = planner.scene, planner.checker
    assert "collisions" in vars(scene) and "check_configuration" in vars(checker)
    try:
        result = planner.plan(configurations[0], configurations[1], seed=3)
    finally:
        planner.close()
    assert "collisions" not in vars(scene) and "check_configuration" not in vars(checker)
    split = result.extra["time_split_s"]
    assert set(split) == set(cpu_split.SHARES) | {"total"}
    # Every state check is one wrapped checker call and one wrapped pybullet query (at least).
    assert result.extra["time_split_calls"] >= 2 * result.collision_checks > 0
    assert split["pybullet"] > 0 and split["sampler"] == knowledge.sampler_time_s
    assert (split["carving"] > 0) == (result.collisions > 0)
    assert sum(split[k] for k in cpu_split.SHARES) == pytest.approx(split["total"], rel=1e-6)
    if result.extra["time_split_first_s"] is not None:
        assert result.extra["time_split_first_s"]["total"] <= split["total"]


def test_time_split_charges_each_part_its_own_time(monkeypatch):
    """A fake clock: nested calls with known durations give exact exclusive seconds."""
    now = [0.0]
    monkeypatch.setattr(cpu_split.time, "perf_counter", lambda: now[0])

    class Part:
        def query(self):
            now[0] += 3.0

        def check(self):
            now[0] += 1.0
            self.query()
            now[0] += 0.5

        def motion(self):
            now[0] += 2.0
            self.check()
            self.query()

    part = Part()
    split = cpu_split.TimeSplit()
    split.wrap(part, ("query",), "pybullet")
    split.wrap(part, ("check",), "validity_checker")
    split.wrap(part, ("motion",), "motion_validator")
    split.start()
    now[0] += 10.0  # OMPL's own work
    part.motion()
    part.check()
    seconds = split.split(sampler_s=4.0, carving_s=0.25)
    assert seconds == {"pybullet": 9.0, "motion_validator": 2.0, "validity_checker": 2.75, "sampler": 4.0,
                       "carving": 0.25, "ompl": 6.0, "total": 24.0}
    assert split.calls == 6
    split.unwrap()
    assert "query" not in vars(part)


def test_run_keys_of_the_default_planner_are_unchanged_and_old_specs_still_match():
    spec = RunSpec(TASK, 2, "shrink")
    assert spec.key == "planners_seed2_shrink"
    assert RunSpec(TASK, 2, "shrink", planner="LazyPRMstar", stop_at_first_solution=True).key == \
        "planners_seed2_shrink-LazyPRMstar-first"
    assert RunSpec(TASK, 2, "uniform", planner="BITstar").key == "planners_seed2_uniform-BITstar"
    written = spec.to_dict()
    older = {k: v for k, v in written.items() if k != "stop_at_first_solution"}  # before the field existed
    assert spec.same_run(older) and RunSpec.from_dict(older) == spec
    assert not RunSpec(TASK, 2, "shrink", stop_at_first_solution=True).same_run(older)
    with pytest.raises(ConfigurationError, match="stop_at_first_solution"):
        RunSpec(TASK, 2, "shrink", stop_at_first_solution=1)


def test_suite_planners_and_first_solution_modes():
    data = {"tasks": [{"id": "a", "rooms": 4, "goals": 2, "world_seed": 3}], "seeds": [0, 1], "iterations": None,
            "time_budgets_s": [1.0], "planners": ["RRTstar", "LazyPRMstar", "BITstar"],
            "stop_at_first_solution": [True, False]}
    suite = suite_from_dict(data)
    runs = suite.runs()
    assert len(runs) == 2 * 2 * 3 * 2 and len({r.key for r in runs}) == len(runs)  # seeds, modes, planners, pair
    assert {r.stop_at_first_solution for r in runs} == {True, False}
    plain = suite_from_dict({k: v for k, v in data.items() if k not in ("planners", "stop_at_first_solution")})
    assert {(r.planner, r.stop_at_first_solution) for r in plain.runs()} == {("RRTstar", False)}
    for change, field in (({"planners": ["PRM"]}, "planners"), ({"planners": []}, "planners"),
                          ({"stop_at_first_solution": [True, True]}, "stop_at_first_solution"),
                          ({"stop_at_first_solution": "yes"}, "stop_at_first_solution")):
        with pytest.raises(ValueError, match=field):
            suite_from_dict({**data, **change})


def test_cli_passes_planner_and_first_solution_on():
    from shrink_sampler.cli import build_parser, plan_run_spec

    args = build_parser().parse_args(["plan", "--seed", "3", "--planner", "LazyPRMstar", "--first-solution"])
    spec = plan_run_spec(args, args.sampler)
    assert spec.planner == "LazyPRMstar" and spec.stop_at_first_solution
    assert set(build_parser()._subparsers._group_actions[0].choices["plan"]._option_string_actions["--planner"]
               .choices) == set(PLANNERS)
    assert not plan_run_spec(build_parser().parse_args(["plan", "--seed", "3"]), "uniform").stop_at_first_solution


def _mission(index: int, first_cpu: float | None, length: float | None, trace=()) -> dict:
    split = {"pybullet": 2.0, "motion_validator": 1.0, "validity_checker": 0.5, "sampler": 0.25, "carving": 0.25,
             "ompl": 1.0, "total": 5.0}
    return {"mission": index, "solved": first_cpu is not None, "first_solution_cpu_s": first_cpu,
            "path_length": length, "planning_cpu_s": 1.0, "cost_trace_s": [list(p) for p in trace],
            "time_split_first_s": split if first_cpu is not None else None, "time_split_s": split,
            "time_split_calls": 50}


def _comparison_documents():
    """Two missions per run: RRT* uniform, RRT* shrink (twice as fast), RRTConnect uniform (one unsolved)."""
    from shrink_sampler.experiments.suite import suite_from_dict

    suite = suite_from_dict({"tasks": [{"id": "a", "rooms": 4, "goals": 2, "world_seed": 3}], "seeds": [0],
                             "iterations": None, "time_budgets_s": [1.0], "planners": ["RRTstar", "RRTConnect"],
                             "stop_at_first_solution": [True, False]})
    firsts = {("RRTstar", "uniform"): [0.4, 0.9], ("RRTstar", "shrink"): [0.2, 0.45],
              ("RRTConnect", "uniform"): [0.1, None], ("RRTConnect", "shrink"): [0.1, 0.3]}
    documents = []
    for spec in suite.runs():
        values = firsts[(spec.planner, spec.sampler)]
        missions = [_mission(k, v, None if v is None else 10.0 + k, [(v, 12.0 + k), (0.95, 10.0 + k)] if v else [])
                    for k, v in enumerate(values)]
        documents.append({"spec": spec.to_dict(), "missions": missions})
    return suite, documents


def test_geometric_mean_and_paired_ratios_of_the_planner_table():
    from shrink_sampler.experiments.planner_comparison import geometric_mean_ci, planner_rows

    estimate = geometric_mean_ci([1.0, 4.0, 0.0, float("nan")])  # zero and nan dropped
    assert estimate.value == pytest.approx(2.0) and estimate.n == 2 and 1.0 <= estimate.ci[0] <= estimate.ci[1] <= 4.0
    suite, documents = _comparison_documents()
    rows = {(r.planner, r.sampler): r for r in planner_rows(suite, documents)}
    assert next(iter(rows)) == ("RRTstar", "uniform")
    base, shrink, connect = rows[("RRTstar", "uniform")], rows[("RRTstar", "shrink")], rows[("RRTConnect", "uniform")]
    assert base.first_cpu.value == pytest.approx(np.sqrt(0.4 * 0.9)) and base.solved == 2
    assert shrink.first_cpu_ratio.value == pytest.approx(0.5) and shrink.first_cpu_ratio.n == 2
    assert connect.solved == 1 and connect.first_cpu_ratio.value == pytest.approx(0.25) and connect.first_cpu_ratio.n == 1
    assert base.path_length.value == pytest.approx(10.5) and shrink.path_length_ratio.value == pytest.approx(1.0)


def test_mission_index_rows_and_shares():
    from shrink_sampler.experiments.planner_comparison import mission_index_rows

    suite, documents = _comparison_documents()
    rows = [r for r in mission_index_rows(suite, documents) if r.planner == "RRTstar" and r.first_solution]
    assert [(r.sampler, r.mission) for r in rows] == [("uniform", 1), ("uniform", 2), ("shrink", 1), ("shrink", 2)]
    assert rows[2].first_cpu_ratio.value == pytest.approx(0.5) and rows[0].first_cpu_ratio.value is None
    assert rows[0].shares_first == {"pybullet": 0.4, "motion_validator": 0.2, "validity_checker": 0.1,
                                    "sampler": 0.05, "carving": 0.05, "ompl": 0.2}
    assert rows[0].calls_per_second == pytest.approx(50.0)  # 50 calls in 1 CPU s per mission


def test_best_cost_over_time_and_the_report_section(tmp_path):
    from shrink_sampler.experiments.planner_comparison import (
        COST_PLOT,
        best_cost_at,
        planner_comparison_section,
    )

    costs = best_cost_at([[0.5, 12.0], [0.8, 10.0]], np.array([0.0, 0.5, 0.7, 0.8, 1.0]))
    np.testing.assert_array_equal(costs, [np.inf, 12.0, 12.0, 10.0, 10.0])
    suite, documents = _comparison_documents()
    section = planner_comparison_section(suite, documents, tmp_path)
    assert "## Against OMPL's planners" in section.markdown and "| RRTConnect | uniform | 1/2 |" in section.markdown
    assert section.images == {"planners_cost": f"images/{COST_PLOT}"}
    assert (tmp_path / "images" / COST_PLOT).read_bytes()[:4] == b"\x89PNG"
    single = suite_from_dict({"tasks": [{"id": "a", "rooms": 4, "goals": 2, "world_seed": 3}], "seeds": [0]})
    assert planner_comparison_section(single, [], tmp_path) is None


def test_the_recommended_planner_is_the_fastest_of_the_committed_first_solution_report():
    """demo's recommendation against the measurement it comes from: of the rows of the report's
    table "against OMPL's planners", the pairing with the lowest geometric-mean ratio to RRT*
    on uniform sampling that solved every first-solution mission is (RECOMMENDED_PLANNER, shrink)."""
    import re
    from pathlib import Path

    from shrink_sampler.planning.planner_options import PLANNERS, RECOMMENDED_PLANNER

    text = (Path(__file__).parents[1] / "docs" / "first_solution" / "results.md").read_text(encoding="utf-8")
    rows = []
    for line in text.splitlines():
        cells = [c.strip() for c in line.strip("|").split("|")]
        if len(cells) == 8 and cells[0] in PLANNERS:
            solved, total = map(int, cells[2].split("/"))
            rows.append((float(re.match(r"[\d.]+", cells[4]).group()), solved == total, cells[0], cells[1]))
    assert len(rows) >= 6
    best = min(r for r in rows if r[1])
    assert (best[2], best[3]) == (RECOMMENDED_PLANNER, "shrink")
