"""Benchmark suites: validation, paired runs, workers, resume, the CLI and the report tables."""

from __future__ import annotations

import copy
import json
import shutil
from pathlib import Path

import pytest

from shrink_sampler.carving.knowledge import ShrinkingSamplingOptions
from shrink_sampler.cli import main
from shrink_sampler.experiments.benchmark_log import read_benchmark_log
from shrink_sampler.experiments.results_report import BEGIN_MARK
from shrink_sampler.experiments.run_files import load_run, run_path
from shrink_sampler.experiments.runner import EngineOptions, run_suite
from shrink_sampler.experiments.suite import load_suite, suite_from_dict
from shrink_sampler.planning.runs import RunSpec, TaskSpec

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

TINY = {
    "name": "tiny", "iterations": 60, "time_limit_s": 30, "carves": ["contact"], "seeds": [0, 1],
    "samplers": ["uniform", "shrink", "oracle"],
    "tasks": [{"id": "t1", "rooms": 4, "goals": 2, "world_seed": 100},
              {"id": "t2", "rooms": 5, "goals": 1, "world_seed": 102}],
}


def deterministic(document: dict) -> dict:
    """A run document without what depends on the clock or the host (timings all end in "_s")."""
    kept = {k: v for k, v in document.items() if k not in {"wall_time_s", "finished_at", "host"}}
    kept["missions"] = [{k: v for k, v in m.items() if not k.endswith("_s")} for m in document["missions"]]
    return kept


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    """The tiny suite run once in this process and once on a 2-worker local Dask cluster."""
    root = tmp_path_factory.mktemp("bench")
    suite_path = root / "tiny.json"
    suite_path.write_text(json.dumps(TINY))
    suite = load_suite(suite_path)
    messages: list[str] = []
    one = run_suite(suite, root / "one", progress=messages.append)
    two = run_suite(suite, root / "two", EngineOptions(workers=2))
    return {"root": root, "suite": suite, "suite_path": suite_path, "one": one, "two": two, "messages": messages}


# -- suite files -------------------------------------------------------------------------------


@pytest.mark.parametrize("change, field", [
    (lambda d: d.pop("tasks"), "tasks"),
    (lambda d: d["tasks"][1].update(rooms=1), r"tasks\[1\]\.rooms"),
    (lambda d: d["tasks"][0].update(goals="3"), r"tasks\[0\]\.goals"),
    (lambda d: d["tasks"][0].update(id="a b"), r"tasks\[0\]\.id"),
    (lambda d: d["tasks"][1].update(id="t1"), "ids repeat"),
    (lambda d: d["tasks"][0].update(colour="red"), "unknown field"),
    (lambda d: d.update(seeds=[0, 0]), "seeds repeat"),
    (lambda d: d.update(seeds=[-1]), r"seeds\[0\]"),
    (lambda d: d.update(iterations=0), "iterations"),
    (lambda d: d.update(time_limit_s=float("inf")), "time_limit_s"),
    (lambda d: d.update(carves=["melt"]), "carves"),
    (lambda d: d.update(carves=[]), "carves"),
    (lambda d: d.update(carves=["contact", "contact"]), "carves repeat"),
    (lambda d: d.update(carve="contact"), "unknown field"),
    (lambda d: d.update(samplers=["uniform", "oracle"]), "samplers"),
    (lambda d: d.update(samplers=["uniform", "shrink", "gauss"]), "samplers"),
    (lambda d: d.update(sampler_seeds={"oracle": [5]}), r"sampler_seeds\.oracle"),
    (lambda d: d.update(sampler_seeds={"uniform": [0]}), r"sampler_seeds\.uniform"),
    (lambda d: d.update(sampler_seeds={"oracle": []}), r"sampler_seeds\.oracle"),
    (lambda d: d.update(sampler_seeds=[0]), "sampler_seeds"),
    (lambda d: d.update(ranges=[0.5, "far"]), r"ranges\[1\]"),
    (lambda d: d.update(ranges=[-1]), r"ranges\[0\]"),
    (lambda d: d.update(ranges=["default", "default"]), "ranges repeat"),
    (lambda d: d.update(ranges=[1.5, 1.5]), "ranges repeat"),
    (lambda d: d.update(time_budgets_s=[0]), r"time_budgets_s\[0\]"),
    (lambda d: d.update(time_budgets_s=[4, 4.0]), "time_budgets_s repeat"),
    (lambda d: d.update(iterations=None), "time_budgets_s"),
    (lambda d: d.update(iterations=None, time_budgets_s=[1.0]), "iteration budgets only"),
    (lambda d: d.update(world={"width": -1}), r"world\.width"),
])
def test_bad_suites_name_the_field(change, field):
    data = copy.deepcopy(TINY)
    change(data)
    with pytest.raises(ValueError, match=field):
        suite_from_dict(data)


def test_unreadable_suite_files(tmp_path):
    with pytest.raises(ValueError, match="cannot read suite"):
        load_suite(tmp_path / "absent.json")
    (tmp_path / "bad.json").write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        load_suite(tmp_path / "bad.json")


def test_bundled_suites_meet_the_issue():
    suite = load_suite(SCENARIOS / "bench_suite.json")
    assert len(suite.tasks) >= 14 and len(suite.seeds) >= 5 and suite.iterations == 1000
    assert min(t.rooms for t in suite.tasks) == 4 and max(t.rooms for t in suite.tasks) == 12
    assert min(t.goals for t in suite.tasks) == 2 and max(t.goals for t in suite.tasks) == 5
    assert [t.rooms for t in suite.tasks] == sorted(t.rooms for t in suite.tasks)  # growing complexity
    runs = suite.runs()
    for sampler in ("uniform", "shrink"):
        assert sum(r.sampler == sampler for r in runs) == len(suite.tasks) * len(suite.seeds)
    assert set(suite.samplers) >= {"uniform", "shrink", "oracle", "valid-oracle"} and suite.ranges == (None,)


def test_bundled_study_suites_meet_the_issue():
    from shrink_sampler.planning.mission_planner import MissionPlanner

    planner = MissionPlanner(TaskSpec("w", 4, 1, 100).build_world())
    try:
        extent = float(planner.space.getMaximumExtent())
    finally:
        planner.close()
    full = load_suite(SCENARIOS / "bench_suite.json")
    ranges = load_suite(SCENARIOS / "range_study.json")
    assert {0.5, 1.5, None} <= set(ranges.ranges) and max(r for r in ranges.ranges if r) >= extent  # no clipping
    assert set(ranges.samplers) == {"uniform", "shrink", "oracle", "arm-oracle", "valid-oracle"}
    assert set(ranges.carves) == {"contact", "obstacle"} and set(ranges.tasks) < set(full.tasks)
    timed = load_suite(SCENARIOS / "equal_time.json")
    assert timed.iterations is None and timed.time_budgets_s and set(timed.samplers) == {"uniform", "shrink"}
    assert timed.motion_checks == ("discrete", "certified")  # the baseline checks discretely
    gap = load_suite(SCENARIOS / "arm_gap.json")  # issue 12's gap, on the range study's tasks
    assert set(gap.carves) == {"obstacle", "arm"} and {"oracle", "arm-oracle"} <= set(gap.samplers)
    assert gap.tasks == ranges.tasks and gap.seeds == ranges.seeds and gap.ranges == (None,)
    arm_timed = load_suite(SCENARIOS / "arm_equal_time.json")  # whether arm becomes the default
    assert set(arm_timed.carves) == {"obstacle", "arm"} and arm_timed.time_budgets_s == timed.time_budgets_s
    assert arm_timed.tasks == timed.tasks and arm_timed.seeds == timed.seeds and len(arm_timed.runs()) == 105
    paper = load_suite(SCENARIOS / "paper_setting.json")
    assert paper.ranges[0] >= extent and paper.tasks == full.tasks and paper.seeds == full.seeds
    quick = load_suite(SCENARIOS / "bench_quick.json")
    assert len(quick.ranges) >= 2 and quick.time_budgets_s and len(quick.runs()) <= 40  # tests run it


def test_pairs_share_world_and_ompl_seed():
    suite = suite_from_dict(TINY)
    runs = suite.runs()
    assert [r.sampler for r in runs[:6]] == ["uniform", "shrink"] * 3  # pairs first, oracle last
    assert all(r.sampler == "oracle" for r in runs[-4:])
    seeds = {(r.task.id, r.seed, r.sampler): r.ompl_seed for r in runs}
    assert seeds[("t1", 0, "uniform")] == seeds[("t1", 0, "shrink")] == seeds[("t1", 0, "oracle")]
    assert seeds[("t1", 0, "uniform")] != seeds[("t1", 1, "uniform")]
    spec = runs[0]
    assert RunSpec.from_dict(spec.to_dict()) == spec and spec.key == "t1_seed0_uniform-it60-wall30"
    # Another carve rule gets its own shrink/oracle files and shares the uniform ones.
    other = suite.with_carve("obstacle").runs()
    assert other[0].key == "t1_seed0_uniform-it60-wall30" and other[0].same_run(spec.to_dict())
    assert runs[1].key == "t1_seed0_shrink-contact-it60-wall30"
    assert other[1].key == "t1_seed0_shrink-it60-wall30" and not other[1].same_run(runs[1].to_dict())


def test_growing_a_suite_keeps_its_runs():
    """More samplers, carve rules, ranges, budgets or sampler seeds add runs; the others keep
    their specs (hence keys and files), so the bench does not redo them."""
    base = suite_from_dict(TINY)
    grown = suite_from_dict({**TINY, "carves": ["contact", "obstacle"], "ranges": ["default", 0.5, 25],
                             "time_budgets_s": [0.5, 2], "sampler_seeds": {"oracle": [1]}})
    base_keys, grown_keys = [r.key for r in base.runs()], [r.key for r in grown.runs()]
    kept = set(base_keys) - {r.key for r in base.runs() if r.sampler == "oracle" and r.seed == 0}
    assert kept <= set(grown_keys) and len(set(grown_keys)) == len(grown_keys)
    by_key = {r.key: r for r in grown.runs()}
    assert all(by_key[r.key] == r for r in base.runs() if r.key in kept)
    # The cross product, with time budgets for uniform and shrink only, on no iteration budget.
    tasks, seeds = 2, 2
    pair = tasks * seeds * 3 * 3  # ranges x (uniform, shrink contact, shrink obstacle)
    assert len(grown_keys) == pair + 2 * pair + tasks * 1 * 3  # + two budgets + the oracle on seed 1
    timed = [r for r in grown.runs() if r.time_budget_s is not None]
    assert {r.sampler for r in timed} == {"uniform", "shrink"} and {r.iterations for r in timed} == {None}
    oracle = [r for r in grown.runs() if r.sampler == "oracle"]
    assert {r.seed for r in oracle} == {1} and {r.carve for r in oracle} == {"contact"}
    assert [r.sampler for r in grown.runs()[-len(oracle):]] == ["oracle"] * len(oracle)  # ceilings last


def test_equal_time_suite_without_iteration_runs():
    suite = suite_from_dict({**TINY, "samplers": ["uniform", "shrink"], "iterations": None, "time_budgets_s": [4]})
    assert {(r.iterations, r.time_budget_s) for r in suite.runs()} == {(None, 4.0)}
    assert suite.runs()[0].key == "t1_seed0_uniform-itnone-cpu4-wall30"


# -- running -----------------------------------------------------------------------------------


def test_every_run_written_with_progress(tiny_runs):
    suite, one = tiny_runs["suite"], tiny_runs["one"]
    assert not one.failed and not one.skipped and len(one.done) == len(suite.runs()) == 12
    for spec in suite.runs():
        document = load_run(run_path(tiny_runs["root"] / "one", spec), spec)
        assert document is not None and len(document["missions"]) == spec.task.goals
        assert (document["carved_mask"] is None) == (spec.sampler == "uniform")
    finished = [m for m in tiny_runs["messages"] if m.startswith("[")]
    assert len(finished) == 12 and finished[-1].startswith("[12/12]") and "ETA" in finished[-1]


def test_pairs_start_from_the_same_configurations(tiny_runs):
    suite = tiny_runs["suite"]
    documents = {spec.key: load_run(run_path(tiny_runs["root"] / "one", spec), spec) for spec in suite.runs()}
    for task in ("t1", "t2"):
        configurations = {json.dumps(d["configurations"]) for k, d in documents.items() if k.startswith(task)}
        assert len(configurations) == 1


def test_oracle_starts_with_more_carved_than_shrink(tiny_runs):
    suite = tiny_runs["suite"]
    spec = {(s.task.id, s.seed, s.sampler): s for s in suite.runs()}
    shrink = load_run(run_path(tiny_runs["root"] / "one", spec[("t1", 0, "shrink")]), spec[("t1", 0, "shrink")])
    oracle = load_run(run_path(tiny_runs["root"] / "one", spec[("t1", 0, "oracle")]), spec[("t1", 0, "oracle")])
    assert oracle["missions"][0]["carved_trace"][0][1] > 0.0 == shrink["missions"][0]["carved_trace"][0][1]


def test_a_local_cluster_gives_the_same_results(tiny_runs):
    assert not tiny_runs["two"].failed and len(tiny_runs["two"].done) == 12
    for spec in tiny_runs["suite"].runs():
        a = load_run(run_path(tiny_runs["root"] / "one", spec), spec)
        b = load_run(run_path(tiny_runs["root"] / "two", spec), spec)
        assert deterministic(a) == deterministic(b), spec.key


def test_resume_redoes_only_missing_and_broken_runs(tiny_runs):
    suite = tiny_runs["suite"]
    out = tiny_runs["root"] / "resume"
    shutil.copytree(tiny_runs["root"] / "one", out)
    specs = suite.runs()
    deleted, corrupt, foreign = specs[1], specs[4], specs[9]
    original = run_path(out, deleted).read_text()
    run_path(out, deleted).unlink()
    text = run_path(out, corrupt).read_text()
    run_path(out, corrupt).write_text(text[: len(text) // 2])  # a crash mid-write of a non-atomic writer
    document = json.loads(run_path(out, foreign).read_text())
    document["spec"]["iterations"] = 999  # made for another suite
    run_path(out, foreign).write_text(json.dumps(document))
    untouched = {s.key: run_path(out, s).stat().st_mtime_ns for s in specs if s not in (deleted, corrupt, foreign)}

    foreign_text = run_path(out, foreign).read_text()
    messages = []

    def progress(message):
        if "no longer match" in message:  # said before anything is overwritten
            assert run_path(out, foreign).read_text() == foreign_text
        messages.append(message)

    outcome = run_suite(suite, out, progress=progress)
    assert sorted(outcome.done) == sorted([deleted.key, corrupt.key, foreign.key])
    assert sorted(outcome.redone) == sorted([corrupt.key, foreign.key])  # the files that existed
    assert len(outcome.skipped) == len(specs) - 3 and not outcome.failed
    named = [m for m in messages if "no longer match" in m]
    assert len(named) == 1 and named[0].startswith("bench: 2 run file(s)")
    assert corrupt.key in named[0] and foreign.key in named[0] and deleted.key not in named[0]
    assert {k: run_path(out, s).stat().st_mtime_ns for s in specs if (k := s.key) in untouched} == untouched
    assert deterministic(json.loads(run_path(out, deleted).read_text())) == deterministic(json.loads(original))
    assert run_suite(suite, out).done == []  # nothing left to do


# -- CLI and report ----------------------------------------------------------------------------


@pytest.mark.slow
def test_cli_report_only_writes_tables_plots_and_logs(tiny_runs, tmp_path):
    out = tiny_runs["root"] / "one"
    docs = tmp_path / "docs"
    argv = ["bench", "--suite", str(tiny_runs["suite_path"]), "--out", str(out), "--report-only", "--docs", str(docs)]
    assert main(argv) == 0
    results = docs / "results.md"
    text = results.read_text()
    assert BEGIN_MARK in text and "Table II" in text and "Table IV" in text and "Ceilings" in text
    results.write_text(text.replace("## Comparison with the paper", "## Comparison with the paper\n\nhand-written"))
    assert main(argv) == 0
    assert "hand-written" in results.read_text()  # only the generated block is replaced
    for name in ("pct_differences", "rejected_per_goal", "carved_fraction", "world_carved"):
        assert (docs / "images" / f"results_{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (docs / "results_tableII.csv").read_text().startswith("range,iterations,time_budget_s,sampler,carve,task,")
    import sqlite3

    with sqlite3.connect(out / "logs" / "results.db") as connection:
        assert connection.execute("SELECT count(*) FROM runs").fetchone() == (2 * 3 * (2 + 1),)
    # Every log parses and holds the very numbers of the run files, for every mission.
    checked = 0
    for task in tiny_runs["suite"].tasks:
        log = read_benchmark_log(out / "logs" / f"{task.id}.log")
        for planner in log.planners:
            sampler = planner.common["sampler"]
            carve = "" if sampler == "uniform" else "-contact"  # the suite's rule, off the default
            assert planner.name == f"geometric_RRTstar_{sampler}{carve}-it60-wall30"
            for run in planner.runs:
                spec = RunSpec(task, run["seed INTEGER"], sampler, 60, 30.0, "contact")
                mission = load_run(run_path(out, spec), spec)["missions"][run["mission INTEGER"]]
                assert run["rejected nodes INTEGER"] == mission["rejected_nodes"]
                assert run["time REAL"] == mission["planning_time_s"]
                assert run["solution length REAL"] == mission["path_length"]
                assert run["collision checks INTEGER"] == mission["collision_checks"]
                checked += 1
    assert checked == 2 * 3 * (2 + 1)


def test_cli_bad_suite_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({**TINY, "iterations": -5}))
    assert main(["bench", "--suite", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "iterations" in capsys.readouterr().err


def test_tables_report_the_default_carve_rule_when_the_suite_runs_it():
    """Tables II-IV and the plots show shrink with the sampler's default rule if the suite has it
    (the oracles still run with the first rule, whatever it is)."""
    assert ShrinkingSamplingOptions.carve == "obstacle"
    assert suite_from_dict({**TINY, "carves": ["contact", "obstacle", "arm"]}).reported_carve == "obstacle"
    assert suite_from_dict({**TINY, "carves": ["arm", "contact"]}).reported_carve == "arm"
    runs = suite_from_dict({**TINY, "carves": ["contact", "obstacle"]}).runs()
    assert {r.carve for r in runs if r.sampler == "oracle"} == {"contact"}
