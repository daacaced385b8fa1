"""The report's tables against numbers worked out by hand, and the report of a real bench_quick run.

The synthetic run documents below are written per (condition, sampler, seed) with chosen
per-mission values; every expected number is computed in the comments from those values.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from shrink_sampler.cli import main
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.experiments.benchmark_log import read_benchmark_log
from shrink_sampler.experiments.report_csv import tables_csv
from shrink_sampler.experiments.report_markdown import build_markdown
from shrink_sampler.experiments.report_rows import (
    attribution_rows,
    ceiling_rows,
    equal_time_rows,
    paired_table,
    per_goal_table,
    range_rows,
    suite_tables,
)
from shrink_sampler.experiments.results_report import (
    BEGIN_MARK,
    END_MARK,
    ReportOptions,
    update_generated_block,
    write_report,
)
from shrink_sampler.experiments.run_files import load_run, run_path
from shrink_sampler.experiments.run_index import Arm, Condition, RunIndex
from shrink_sampler.experiments.runner import run_suite
from shrink_sampler.experiments.suite import load_suite, suite_from_dict
from shrink_sampler.planning.runs import RunSpec

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

SUITE = suite_from_dict({
    "name": "synthetic", "iterations": 100, "time_limit_s": 30, "seeds": [0, 1, 2],
    "samplers": ["uniform", "shrink", "oracle", "valid-oracle"], "carves": ["contact", "obstacle"],
    "ranges": ["default", 25], "time_budgets_s": [4],
    "tasks": [{"id": "t1", "rooms": 4, "goals": 2, "world_seed": 100}]})
TASK = SUITE.tasks[0]
DEFAULT = Condition(None, 100)
FAR = Condition(25.0, 100)
TIMED = Condition(None, None, 4.0)
UNIFORM, SHRINK, OBSTACLE = Arm("uniform", "contact"), Arm("shrink", "contact"), Arm("shrink", "obstacle")
VALID = Arm("valid-oracle", "contact")


def mission(k: int, rejected: int, solved: bool = True, **fields) -> dict:
    values = {"mission": k, "rejected_nodes": rejected, "solved": solved,
              "first_solution_iteration": 50 if solved else None, "path_length": 10.0 if solved else None,
              "iterations": 100, "planning_time_s": 1.0, "planning_cpu_s": 1.0,
              "first_solution_time_s": 0.5 if solved else None, "first_solution_cpu_s": 0.5 if solved else None,
              "range": 4.36, "rewires": 0, "rejected_invalid_state": rejected, "rejected_failed_motion": 0,
              "rejected_state_groups": {}}
    return {**values, **fields}


def document(sampler: str, seed: int, missions: list[dict], *, carve: str = "contact", max_distance=None,
             iterations=100, time_budget_s=None) -> dict:
    spec = RunSpec(TASK, seed, sampler, iterations, 30.0, carve, max_distance=max_distance,
                   time_budget_s=time_budget_s)
    return {"spec": spec.to_dict(), "key": spec.key, "missions": missions, "wall_time_s": 1.0,
            "finished_at": "2026-01-01T00:00:00+00:00"}


def synthetic_documents() -> list[dict]:
    docs = []
    # Default range, iteration budget. Rejected nodes per seed (2 missions each):
    uniform = [[100, 200], [50, 80], [40, 10]]
    invalid = [[60, 140], [40, 50], [20, 10]]  # the rest failed their motion
    groups = [[{"base": 60}, {"base": 40, "arm": 80, "hand": 20}], [{"base+arm": 40}, {"base+arm": 50}],
              [{"base+arm": 20}, {"base+arm": 10}]]
    uniform_solved = [[True, True], [True, True], [False, True]]
    for seed in range(3):
        docs.append(document("uniform", seed, [
            mission(k, uniform[seed][k], uniform_solved[seed][k], rewires=1 + 2 * seed + k,
                    rejected_invalid_state=invalid[seed][k], rejected_failed_motion=uniform[seed][k] - invalid[seed][k],
                    rejected_state_groups=groups[seed][k]) for k in range(2)]))
    shrink = [[90, 150], [55, 60], [20, 10]]
    shrink_solved = [[True, True], [False, True], [True, True]]
    for seed in range(3):
        docs.append(document("shrink", seed, [mission(k, shrink[seed][k], shrink_solved[seed][k],
                                                      rewires=3 + 4 * seed + 2 * k) for k in range(2)]))
        docs.append(document("shrink", seed, [mission(k, uniform[seed][k]) for k in range(2)], carve="obstacle"))
    valid = [[50, 100], [30, 40], [40, 20]]
    for seed in range(3):
        docs.append(document("valid-oracle", seed, [mission(k, valid[seed][k]) for k in range(2)]))
    # Range 25: seed 0 only, for uniform and shrink (contact).
    docs.append(document("uniform", 0, [mission(k, 100, range=25.0) for k in range(2)], max_distance=25.0))
    docs.append(document("shrink", 0, [mission(0, 50, range=25.0), mission(1, 100, range=25.0)], max_distance=25.0))
    # Equal time, 4 CPU s, default range. Unsolved missions ran 4.1 CPU s.
    timed_uniform = [[(True, 1.0, 10.0), (True, 2.0, 10.0)], [(True, 3.0, 10.0), (False, None, None)],
                     [(False, None, None), (False, None, None)]]
    timed_shrink = [[(True, 0.5, 9.0), (True, 4.0, 10.0)], [(True, 1.5, 12.0), (True, 2.0, 11.0)],
                    [(True, 1.0, 8.0), (False, None, None)]]
    for sampler, table, iterations in (("uniform", timed_uniform, 400), ("shrink", timed_shrink, 300)):
        for seed in range(3):
            docs.append(document(sampler, seed, [
                mission(k, 10, solved, planning_cpu_s=4.1, first_solution_cpu_s=cpu, path_length=cost,
                        iterations=iterations + 10 * (2 * seed + k))
                for k, (solved, cpu, cost) in enumerate(table[seed])], iterations=None, time_budget_s=4.0))
    return docs


@pytest.fixture(scope="module")
def index() -> RunIndex:
    return RunIndex(SUITE, synthetic_documents())


def test_range_study_by_hand(index):
    rows = {(r.condition, r.arm): r for r in range_rows(index)}
    row = rows[(DEFAULT, SHRINK)]
    # % per mission: -10, -25, +10, -25, -50, 0 -> median (-25 - 10) / 2.
    assert row.reduction.median == -17.5 and row.reduction.n == 6 and row.missions == 6
    # Totals: 385 against 480.
    assert row.ratio_of_totals_pct == pytest.approx(100 * (385 / 480 - 1))
    assert (row.solved, row.uniform_solved) == (5, 5) and row.rewires_median == 8.0  # rewires 3 5 7 9 11 13
    assert row.range_used == 4.36
    assert rows[(DEFAULT, OBSTACLE)].reduction.median == 0.0  # equal to uniform everywhere
    assert rows[(DEFAULT, UNIFORM)].reduction is None and rows[(DEFAULT, UNIFORM)].rewires_median == 3.5
    far = rows[(FAR, SHRINK)]
    assert far.missions == 2 and far.reduction.median == -25.0 and far.range_used == 25.0  # -50 and 0
    assert (FAR, VALID) not in rows  # no run: no row
    assert rows[(DEFAULT, VALID)].reduction.median == pytest.approx(-45.0)  # -50 -50 -40 -50 0 +100


def test_ceiling_share_by_hand(index):
    rows = {r.task: r for r in ceiling_rows(index, DEFAULT, VALID, SHRINK)}
    # (u, s, c): (100, 90, 50) 0.2; (200, 150, 100) 0.5; (50, 55, 30) -0.25; (80, 60, 40) 0.5;
    # (40, 20, 40) and (10, 10, 20): the ceiling reduced nothing, no share.
    pooled = rows["all"]
    assert pooled.share_n == 4 and pooled.share_median == pytest.approx(0.35)
    assert pooled.share_of_totals == pytest.approx(95 / 200)
    assert rows["t1"].share_median == pytest.approx(0.35)


def test_equal_time_by_hand(index):
    rows = {r.task: r for r in equal_time_rows(index, TIMED, SHRINK)}
    row = rows["all"]
    assert (row.pairs, row.solved_uniform, row.solved_arm, row.only_uniform, row.only_arm) == (6, 3, 5, 0, 2)
    assert row.solved_p == 0.5  # two discordant pairs, both for shrink: 2 * 0.5**2
    # CPU s (unsolved = the 4.1 s it ran): uniform 1 2 3 4.1 4.1 4.1, shrink 0.5 4 1.5 2 1 4.1.
    assert row.first_cpu_uniform == pytest.approx(3.55) and row.first_cpu_arm == pytest.approx(1.75)
    assert row.first_cpu_censored == (False, False)  # 3 of 6 unsolved is no majority
    # % per mission: -50, +100, -50, 2/4.1 - 1, 1/4.1 - 1, 0 -> median -50.
    assert row.first_cpu.median == pytest.approx(-50.0) and row.first_cpu.n == 6
    # Cost, both solved: 9 10 12 against 10 10 10 -> -10, 0, +20.
    assert row.cost.n == 3 and row.cost.median == pytest.approx(0.0)
    assert (row.iterations_uniform, row.iterations_arm) == (425.0, 325.0)
    assert rows["t1"].first_cpu.median == pytest.approx(-50.0)


def test_attribution_by_hand(index):
    rows = {r.arm: r for r in attribution_rows(index, DEFAULT)}
    uniform = rows[UNIFORM]
    assert (uniform.missions, uniform.iterations, uniform.rejected) == (6, 600, 480)
    assert (uniform.invalid_state, uniform.failed_motion) == (320, 160)
    assert uniform.groups == {"base": 100, "arm": 80, "hand": 20, "base+arm": 120} and uniform.base_involved == 220
    markdown = build_markdown(SUITE, index, suite_tables(index), {}, ReportOptions(), [])
    line = next(r for r in markdown.splitlines() if r.startswith("| default | uniform | 6 | 480/600"))
    # invalid 320/480, failed 160/480; groups of the 320: base 100, arm 80, hand 20, base+arm 120;
    # base involved 220.
    assert line == "| default | uniform | 6 | 480/600 (80 %) | 67 % | 33 % | 31 % | 25 % | 6 % | 38 % | 69 % |"
    assert "often exactly 0" in markdown  # the first-solution-iteration caveat


def test_csv_holds_the_same_numbers(index):
    files = tables_csv(index, suite_tables(index))
    attribution = [line.split(",") for line in files["results_attribution.csv"].splitlines()]
    header, rows = attribution[0], attribution[1:]
    uniform = dict(zip(header, next(r for r in rows if r[3] == "uniform" and r[0] == "default")))
    assert (uniform["rejected"], uniform["rejected_invalid_state"], uniform["state_group_base+arm"],
            uniform["state_base_involved"]) == ("480", "320", "120", "220")
    missions = files["results_missions.csv"].splitlines()
    assert len(missions) == 1 + sum(len(d["missions"]) for d in synthetic_documents())
    assert missions[0].startswith("task,seed,sampler,carve,motion_check,spec_range,iteration_budget,time_budget_s,goal")


def test_tables_by_hand():
    """Tables II-IV of one 2-goal task over three seeds."""
    suite = suite_from_dict({"name": "t", "iterations": 100, "time_limit_s": 30, "seeds": [0, 1, 2],
                             "samplers": ["uniform", "shrink", "oracle"], "tasks": [
                                 {"id": "t1", "rooms": 4, "goals": 2, "world_seed": 100}]})
    rejected = {(0, "uniform"): [100, 100], (0, "shrink"): [90, 50], (0, "oracle"): [80, 40],
                (1, "uniform"): [200, 100], (1, "shrink"): [150, 100], (1, "oracle"): [100, 50],
                (2, "uniform"): [400, 100], (2, "shrink"): [400, 80], (2, "oracle"): [300, 120]}
    solved = {key: [True, True] for key in rejected}
    solved[(1, "uniform")] = [False, True]
    solved[(2, "uniform")] = [False, True]
    first = {key: [200 if s[0] else None, 100] for key, s in solved.items()}
    first[(0, "shrink")] = [100, 100]
    docs = [document(sampler, seed, [mission(k, r, solved[(seed, sampler)][k],
                                             first_solution_iteration=first[(seed, sampler)][k])
                                     for k, r in enumerate(values)])
            for (seed, sampler), values in rejected.items()]
    index = RunIndex(suite, docs)

    table2 = {r.metric: r for r in paired_table(index, DEFAULT, SHRINK, "II") if r.task == "t1"}
    # Mission 1: rejected % = -10, -25, 0 -> median -10; uniform failed 2 of 3 first missions.
    assert table2["rejected_nodes"].summary.median == -10.0
    assert table2["rejected_nodes"].mark == "Uniform DNF" and table2["rejected_nodes"].uniform_dnf == 2
    # Only seed 0 solved by both: first iteration 100 vs 200.
    assert table2["first_solution_iteration"].pct == [-50.0] and table2["first_solution_iteration"].summary.n == 1

    table3 = {r.metric: r for r in paired_table(index, DEFAULT, SHRINK, "III") if r.task == "t1"}
    # Run averages: (70 vs 100), (125 vs 150), (240 vs 250) -> -30, -16.7, -4.
    assert table3["rejected_nodes"].pct == pytest.approx([-30.0, -100 / 6, -4.0])
    assert table3["rejected_nodes"].mark == ""  # uniform failed 2 of 6 missions: no majority

    goals = per_goal_table(index, DEFAULT, SHRINK)
    assert goals[("t1", 2)].median == -20.0  # -50, 0, -20

    rows = {r.task: r for r in ceiling_rows(index, DEFAULT, Arm("oracle", "contact"), SHRINK)}
    # Shares: 10/20, 50/60, 50/100, 0/50, 0/100; seed 2 goal 2: the oracle rejected more -> none.
    # Totals: (10 + 50 + 50 + 0 + 0 + 20) / (20 + 60 + 100 + 50 + 100 - 20).
    assert rows["all"].share_n == 5 and rows["all"].share_median == 0.5
    assert rows["all"].share_of_totals == pytest.approx(130 / 310)
    assert math.isfinite(rows["t1"].ceiling_summary.median)


# -- a real bench_quick run --------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("quick")
    suite = load_suite(SCENARIOS / "bench_quick.json")
    outcome = run_suite(suite, out)
    written = write_report(suite, out, ReportOptions(docs=out / "docs"))
    return {"suite": suite, "out": out, "outcome": outcome, "written": written}


def _run_files(quick) -> dict[str, dict]:
    return {spec.key: load_run(run_path(quick["out"], spec), spec) for spec in quick["suite"].runs()}


@pytest.mark.slow
def test_bench_quick_exercises_ranges_and_a_time_budget(quick):
    suite = quick["suite"]
    assert len(suite.ranges) >= 2 and suite.time_budgets_s and not quick["outcome"].failed
    files = _run_files(quick)
    assert all(files.values()) and len(files) == len(suite.runs())
    timed = [d for d in files.values() if d["spec"]["time_budget_s"] is not None]
    assert timed and {d["spec"]["sampler"] for d in timed} == {"uniform", "shrink"}
    for d in timed:
        budget = d["spec"]["time_budget_s"]
        for m in d["missions"]:
            # No iteration budget: each mission ran until its CPU budget was spent (or it was solved at once).
            assert m["planning_cpu_s"] >= budget or m["iterations"] == 0
    ranges = {round(m["range"], 6) for d in files.values() for m in d["missions"]}
    assert 1.5 in ranges and len(ranges) == 2


@pytest.mark.slow
def test_bench_quick_report_matches_its_run_files(quick):
    suite, out = quick["suite"], quick["out"]
    files = _run_files(quick)
    text = (out / "report" / "results.md").read_text()
    assert BEGIN_MARK in text and "Range study" in text and "Equal time" in text and "by cause" in text
    assert text.count("#### Table II:") == len(suite.ranges)
    for name in ("range_rejected", "range_solved", "pct_differences", "rejected_per_goal"):
        assert (out / "report" / "images" / f"results_{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "docs" / "results.md").exists()

    # Attribution: the CSV's sums are the run files' sums, recomputed here.
    lines = (out / "report" / "results_attribution.csv").read_text().splitlines()
    header = lines[0].split(",")
    for line in lines[1:]:
        row = dict(zip(header, line.split(",")))
        documents = [d for d in files.values() if d["spec"]["sampler"] == row["sampler"]
                     and d["spec"]["time_budget_s"] is None
                     and (d["spec"]["max_distance"] is None) == (row["range"] == "default")]
        missions = [m for d in documents for m in d["missions"]]
        assert int(row["rejected"]) == sum(m["rejected_nodes"] for m in missions)
        assert int(row["rejected_invalid_state"]) == sum(m["rejected_invalid_state"] for m in missions)
        assert int(row["rejected"]) == int(row["rejected_invalid_state"]) + int(row["rejected_failed_motion"])

    # Logs: one planner per variant, rewires as in the run files.
    checked = 0
    for task in suite.tasks:
        log = read_benchmark_log(out / "logs" / f"{task.id}.log")
        names = {p.name for p in log.planners}
        variants = {RunSpec.from_dict(d["spec"]).variant for d in files.values() if d["spec"]["task"]["id"] == task.id}
        assert names == {f"geometric_RRTstar_{v}" for v in variants}
        for planner in log.planners:
            document_of = {d["spec"]["seed"]: d for d in files.values()
                           if d["spec"]["task"]["id"] == task.id
                           and planner.name == f"geometric_RRTstar_{RunSpec.from_dict(d['spec']).variant}"}
            for run in planner.runs:
                m = document_of[run["seed INTEGER"]]["missions"][run["mission INTEGER"]]
                assert run["rewires INTEGER"] == m["rewires"] and run["cpu time REAL"] == m["planning_cpu_s"]
                checked += 1
    assert checked == sum(len(d["missions"]) for d in files.values())
    budgets = {p.common["time_budget_s"] for t in suite.tasks
               for p in read_benchmark_log(out / "logs" / f"{t.id}.log").planners}
    assert budgets == {"none", json.dumps(suite.time_budgets_s[0])}


def test_motion_checks_pair_every_arm_with_uniform_checked_the_first_way():
    suite = suite_from_dict({
        "name": "checks", "iterations": None, "time_limit_s": 30, "seeds": [0, 1], "time_budgets_s": [4],
        "motion_checks": ["discrete", "certified"], "tasks": [{"id": "t1", "rooms": 4, "goals": 2, "world_seed": 100}]})
    runs = suite.runs()
    assert len(runs) == 8 and {(r.sampler, r.motion_check) for r in runs} == {
        (s, m) for s in ("uniform", "shrink") for m in ("discrete", "certified")}
    docs = []
    # First solution CPU s per (sampler, motion check), the same on both seeds and missions.
    first = {("uniform", "discrete"): 2.0, ("uniform", "certified"): 1.0, ("shrink", "discrete"): 3.0,
             ("shrink", "certified"): 0.5}
    rule = suite.carves[0]  # the default carve rule: the suite names none
    for (sampler, check), cpu in first.items():
        for seed in (0, 1):
            spec = RunSpec(suite.tasks[0], seed, sampler, None, 30.0, rule, time_budget_s=4.0, motion_check=check)
            docs.append({"spec": spec.to_dict(), "key": spec.key, "wall_time_s": 1.0, "finished_at": "x",
                         "missions": [mission(k, 10, first_solution_cpu_s=cpu, planning_cpu_s=4.1) for k in range(2)]})
    index = RunIndex(suite, docs)
    rows = {(r.arm, r.task): r for r in suite_tables(index).equal_time}
    assert index.uniform == Arm("uniform", rule, "discrete")
    # Against uniform with discrete checks: 1/2 - 1 = -50 %, 3/2 - 1 = +50 %, 0.5/2 - 1 = -75 %.
    assert rows[(Arm("uniform", rule, "certified"), "all")].first_cpu.median == pytest.approx(-50.0)
    assert rows[(Arm("shrink", rule, "discrete"), "all")].first_cpu.median == pytest.approx(50.0)
    assert rows[(Arm("shrink", rule, "certified"), "all")].first_cpu.median == pytest.approx(-75.0)
    assert (Arm("uniform", rule, "discrete"), "all") not in rows
    assert Arm("shrink", rule, "certified").label(suite) == "shrink (certified)"
    with pytest.raises(ValueError, match=r"suite.motion_checks must be names from"):
        suite_from_dict({"seeds": [0], "motion_checks": ["exact"], "tasks": [{"id": "t", "rooms": 4, "goals": 1,
                                                                               "world_seed": 1}]})


def test_a_report_of_no_finished_run_leaves_the_docs_alone(tmp_path, capsys):
    docs = tmp_path / "docs"
    docs.mkdir()
    committed = f"# Benchmark results\n\n{BEGIN_MARK}\nthe committed tables\n{END_MARK}\n"
    (docs / "results.md").write_text(committed)
    empty = tmp_path / "out"
    with pytest.raises(ConfigurationError, match=rf"{re.escape(str(empty))} holds no finished run of suite "
                                                 r"'synthetic': the report would be empty"):
        write_report(SUITE, empty, ReportOptions(docs=docs))
    assert (docs / "results.md").read_text() == committed and sorted(p.name for p in docs.iterdir()) == ["results.md"]
    # The CLI says why and exits 2, as for any unusable option.
    suite_file = tmp_path / "quick.json"
    suite_file.write_text((SCENARIOS / "bench_quick.json").read_text())
    argv = ["bench", "--suite", str(suite_file), "--out", str(empty), "--report-only", "--docs", str(docs)]
    assert main(argv) == 2
    error = capsys.readouterr().err
    assert f"--report-only: {empty} holds" in error and "is left as it is" in error
    assert (docs / "results.md").read_text() == committed


def test_a_docs_page_without_its_generated_block_is_refused(tmp_path):
    page = tmp_path / "results.md"
    page.write_text("# Hand-written results\n\nNo generated block here.\n")
    with pytest.raises(FileFormatError, match="exists without one generated block"):
        update_generated_block(page, "tables", title="t")
    assert page.read_text() == "# Hand-written results\n\nNo generated block here.\n"
