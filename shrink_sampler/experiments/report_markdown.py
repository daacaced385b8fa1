"""The report's Markdown: one table per section, the suite's summary, the rules and the page itself."""

from __future__ import annotations

import os
import platform
from collections.abc import Mapping, Sequence
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from shrink_sampler.experiments.paired_statistics import BOOTSTRAP_RESAMPLES, PairedSummary, format_p
from shrink_sampler.experiments.report_rows import (
    METRICS,
    AttributionRow,
    CeilingRow,
    EqualTimeRow,
    MetricRow,
    RangeRow,
    SuiteTables,
    TimingRow,
    group_order,
)
from shrink_sampler.experiments.run_index import RunIndex, primary_condition, suite_conditions
from shrink_sampler.experiments.suite import BenchSuite

if TYPE_CHECKING:
    from shrink_sampler.experiments.results_report import ReportOptions

__all__ = [
    "FIRST_ITERATION_CAVEAT", "RULES",
    "paired_markdown", "per_goal_markdown", "ceiling_markdown", "range_markdown", "equal_time_markdown",
    "attribution_markdown", "timing_markdown",
    "machine_description", "suite_summary", "build_markdown",
]

FIRST_ITERATION_CAVEAT = (
    "First-solution iteration: an exact solution needs the goal state itself in the tree, so the first "
    "solution can only come on a goal-bias iteration, and the goal-bias coin uses OMPL's RNG, which the "
    "samplers of one task and seed share: paired differences of this metric are often exactly 0 (they "
    "drop out of the Wilcoxon test) and its median % difference is then 0 whatever the sampler.")


def _markdown_table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _task_label(suite: BenchSuite, task_id: str) -> str:
    if task_id == "all":
        return "**all (pooled)**"
    task = next(t for t in suite.tasks if t.id == task_id)
    return f"{task.id} ({task.rooms} r, {task.goals} g)"


def _number(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def _percent(part: int, whole: int) -> str:
    return f"{100.0 * part / whole:.0f} %" if whole else "-"


def paired_markdown(suite: BenchSuite, rows: list[MetricRow]) -> str:
    header = ["task", "pairs", "first-solution iteration %", "p", "rejected nodes %", "p", "path length %", "p",
              "DNF uniform / shrink"]
    body = []
    for task_id in [t.id for t in suite.tasks] + ["all"]:
        cells = [_task_label(suite, task_id)]
        by_metric = {r.metric: r for r in rows if r.task == task_id}
        rejected = by_metric["rejected_nodes"]
        cells.append(str(rejected.summary.n))
        for metric, _, needs_solution in METRICS:
            row = by_metric[metric]
            if needs_solution and row.mark:
                cells += [row.mark, ""]
            else:
                cells += [row.summary.cell(), row.summary.p_cell()]
        cells.append(f"{rejected.uniform_dnf} / {rejected.shrink_dnf} of {rejected.counted}")
        body.append(cells)
    means = []
    for metric, _, _ in METRICS:
        medians = [r.summary.median for r in rows if r.metric == metric and r.task != "all"
                   and r.summary.median is not None and not (r.mark and metric != "rejected_nodes")]
        means.append(f"{np.mean(medians):+.1f}" if medians else "n/a")
    body.append(["mean of task medians (paper's AVG)", "", means[0], "", means[1], "", means[2], "", ""])
    return _markdown_table(header, body)


def per_goal_markdown(suite: BenchSuite, table: Mapping[tuple[str, int], PairedSummary]) -> str:
    goals = max(t.goals for t in suite.tasks)
    header = ["task"] + [f"goal {k}" for k in range(1, goals + 1)]
    body = []
    for task_id in [t.id for t in suite.tasks] + ["all"]:
        cells = [_task_label(suite, task_id)]
        for k in range(1, goals + 1):
            summary = table.get((task_id, k))
            cells.append("" if summary is None else f"{summary.cell()} p={summary.p_cell()}")
        body.append(cells)
    return _markdown_table(header, body)


def _share_cell(median: float | None, ci: tuple[float, float] | None, n: int) -> str:
    text = "n/a" if median is None else f"{median:.2f}"
    if ci is not None:
        text += f" [{ci[0]:.2f}, {ci[1]:.2f}]"
    return f"{text} ({n})"


def ceiling_markdown(suite: BenchSuite, rows: list[CeilingRow]) -> str:
    header = ["ceiling", "shrink", "task", "missions", "shrink vs uniform, rejected %", "p",
              "ceiling vs uniform, rejected %", "p",
              "share of the ceiling's reduction per mission: median [CI] (n defined)", "share of the totals"]
    body = [[r.ceiling.label(suite), r.shrink.label(suite), _task_label(suite, r.task), str(r.ceiling_summary.n),
             r.shrink_summary.cell(), r.shrink_summary.p_cell(), r.ceiling_summary.cell(), r.ceiling_summary.p_cell(),
             _share_cell(r.share_median, r.share_ci, r.share_n),
             "n/a" if r.share_of_totals is None else f"{r.share_of_totals:.2f}"] for r in rows]
    return _markdown_table(header, body)


def range_markdown(suite: BenchSuite, rows: list[RangeRow]) -> str:
    header = ["range", "used", "sampler", "missions", "rejected nodes vs uniform, % per mission: median [CI]", "p",
              "ratio of totals %", "solved", "uniform solved (same missions)", "rewires per mission (median)"]
    body = [[r.condition.range_cell, _number(r.range_used, 2), r.arm.label(suite), str(r.missions),
             "-" if r.reduction is None else r.reduction.cell(), "-" if r.reduction is None else r.reduction.p_cell(),
             "-" if r.ratio_of_totals_pct is None else f"{r.ratio_of_totals_pct:+.1f}",
             f"{r.solved}/{r.missions} ({_percent(r.solved, r.missions)})",
             "-" if r.arm.sampler == "uniform" else f"{r.uniform_solved}/{r.missions}", _number(r.rewires_median, 0)]
            for r in rows]
    return _markdown_table(header, body)


def equal_time_markdown(suite: BenchSuite, rows: list[EqualTimeRow]) -> str:
    header = ["sampler", "task", "missions", "solved uniform / shrink", "solved only by uniform / shrink", "p",
              "first-solution CPU s, median uniform / shrink", "first-solution CPU time % (paired)", "p",
              "best cost % (both solved)", "p", "iterations, median uniform / shrink",
              "rewires, median uniform / shrink"]

    def seconds(value: float | None, censored: bool) -> str:
        return "-" if value is None else (">" if censored else "") + f"{value:.2f}"

    body = [[r.arm.label(suite), _task_label(suite, r.task), str(r.pairs), f"{r.solved_uniform} / {r.solved_arm}",
             f"{r.only_uniform} / {r.only_arm}", format_p(r.solved_p),
             f"{seconds(r.first_cpu_uniform, r.first_cpu_censored[0])} / "
             f"{seconds(r.first_cpu_arm, r.first_cpu_censored[1])}",
             r.first_cpu.cell(), r.first_cpu.p_cell(), f"{r.cost.cell()} (n={r.cost.n})", r.cost.p_cell(),
             f"{_number(r.iterations_uniform, 0)} / {_number(r.iterations_arm, 0)}",
             f"{_number(r.rewires_uniform, 0)} / {_number(r.rewires_arm, 0)}"] for r in rows]
    return _markdown_table(header, body)


def attribution_markdown(suite: BenchSuite, rows: list[AttributionRow]) -> str:
    groups = sorted({g for r in rows for g in r.groups}, key=group_order)
    header = (["range", "sampler", "missions", "rejected / iterations", "invalid new state", "failed motion"]
              + [f"{g} only" if "+" not in g else g for g in groups] + ["base involved"])
    body = [[r.condition.range_cell, r.arm.label(suite), str(r.missions),
             f"{r.rejected}/{r.iterations} ({_percent(r.rejected, r.iterations)})",
             _percent(r.invalid_state, r.rejected), _percent(r.failed_motion, r.rejected)]
            + [_percent(r.groups.get(g, 0), r.invalid_state) for g in groups]
            + [_percent(r.base_involved, r.invalid_state)] for r in rows]
    return _markdown_table(header, body)


def timing_markdown(suite: BenchSuite, rows: list[TimingRow]) -> str:
    arms = list(rows[0].success) if rows else []
    labels = [a.label(suite) for a in arms]
    header = (["task"] + [f"solved {s}" for s in labels] + [f"first solution s, {s}" for s in labels]
              + ["first-solution time % (pairs)", "p"] + [f"s per mission, {s}" for s in labels]
              + [f"rewires, {s}" for s in labels])
    body = []
    for row in rows:
        body.append([_task_label(suite, row.task)]
                    + [f"{row.success[a][0]}/{row.success[a][1]}" for a in arms]
                    + [_number(row.first_time[a]) for a in arms]
                    + [row.first_time_pct.cell(), row.first_time_pct.p_cell()]
                    + [_number(row.planning_time[a]) for a in arms]
                    + [_number(row.rewires[a], 0) for a in arms])
    totals = ["**all**"]
    for a in arms:
        solved = sum(r.success[a][0] for r in rows)
        total = sum(r.success[a][1] for r in rows)
        totals.append(f"{solved}/{total} ({_percent(solved, total)})" if total else "-")
    body.append(totals + [""] * (len(header) - len(totals)))
    return _markdown_table(header, body)




def machine_description() -> str:
    model = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.node()}: {os.cpu_count()} cores, {model}, Python {platform.python_version()}"


def _run_span(index: RunIndex) -> str:
    if not index.documents:
        return "no runs"
    finished = [datetime.fromisoformat(d["finished_at"]) for d in index.documents.values()]
    first_start = min(datetime.fromisoformat(d["finished_at"]).timestamp() - d["wall_time_s"]
                      for d in index.documents.values())
    span = max(f.timestamp() for f in finished) - first_start
    busy = sum(d["wall_time_s"] for d in index.documents.values())
    started = datetime.fromtimestamp(first_start, finished[0].tzinfo).isoformat(timespec="seconds")
    return (f"runs finished between {started} "
            f"and {max(finished).isoformat(timespec='seconds')}: {span / 60:.1f} min wall, "
            f"{busy / 60:.1f} worker-min")


def suite_summary(suite: BenchSuite) -> str:
    """One paragraph: what the suite runs."""
    seeds = "".join(f"; {s} on seeds {list(v)}" for s, v in suite.sampler_seeds.items())
    ranges = ", ".join("OMPL's default" if r is None else f"{r:g}" for r in suite.ranges)
    budgets = ([f"{suite.iterations} iterations per mission"] if suite.iterations is not None else []) + \
        [f"{b:g} CPU s per mission (uniform and shrink only)" for b in suite.time_budgets_s]
    return (f"Suite `{suite.name}`: {len(suite.tasks)} tasks ({min(t.rooms for t in suite.tasks)} to "
            f"{max(t.rooms for t in suite.tasks)} rooms, {min(t.goals for t in suite.tasks)} to "
            f"{max(t.goals for t in suite.tasks)} goals), seeds {list(suite.seeds)}, samplers {list(suite.samplers)}"
            f"{seeds}; carve rules {list(suite.carves)}; motion checks {list(suite.motion_checks)} (uniform with "
            f"{suite.motion_checks[0]} checks is every arm's baseline); RRT* ranges {ranges}; budgets: "
            f"{'; '.join(budgets)}; wall-time cap {suite.time_limit_s:g} s per mission."
            + (f" {suite.description}" if suite.description else ""))


RULES = (
    "Rules: % difference = 100 (sampler - uniform) / uniform, negative = the sampler better. Cells: median "
    f"[95 % percentile bootstrap CI, {BOOTSTRAP_RESAMPLES} resamples, fixed seed]; p = two-sided Wilcoxon "
    "signed-rank test of the paired values (exact for small n, so n pairs cannot give p below 2/2^n: 0.0625 for 5, "
    "0.002 for 10); n/a = undefined (fewer than 2 pairs, or every difference zero). DNF = mission not solved "
    "within the budget; first-solution iteration and path length compare only missions both samplers solved; "
    "rejected nodes use every mission. A task is marked 'Uniform DNF' / 'Shrink DNF' / 'Both DNF' when that sampler "
    "failed a strict majority of the missions counted (II: first missions of all seeds; III: all missions); the "
    "solution columns then show the mark. Pooled rows: all pairs of all tasks (the missions of one run as if "
    "independent), Wilcoxon signed-rank test of the log ratios log(sampler / uniform) against 0 (a % difference is "
    "lopsided: x2 = +100 %, x1/2 = -50 %).")


def build_markdown(suite: BenchSuite, index: RunIndex, tables: SuiteTables, images: dict[str, str],
                   options: ReportOptions, missing: list[str]) -> str:
    lines = [
        suite_summary(suite), "",
        f"Command: {options.command}", "",
        f"Machine: {machine_description()}; {_run_span(index)}.", "",
        f"Runs: {len(index.documents)} of {len(suite.runs())} finished."
        + (f" **Missing ({len(missing)})**: {', '.join(missing[:40])}{', ...' if len(missing) > 40 else ''}."
           if missing else ""),
        "", RULES, "", FIRST_ITERATION_CAVEAT, "",
    ]
    if len(suite.ranges) > 1 and tables.ranges:
        lines += [
            "### Range study: every sampler against RRT*'s range", "",
            "Per range and sampler, over the missions it and uniform both ran: the per-mission % difference in "
            "rejected nodes vs uniform, pooled (median [CI], Wilcoxon p of the log ratios), the ratio of the "
            "totals, the missions solved (and uniform's on the same missions) and the median rewires per mission. "
            "'used' is the range the missions recorded (OMPL's default resolved).", "",
            range_markdown(suite, tables.ranges), ""]
        for name, caption in (("range_rejected", "Rejected-node reduction vs uniform against range"),
                              ("range_solved", "Solved missions against range")):
            if name in images:
                lines += [f"![{caption}]({images[name]})", "", f"*{caption}.*", ""]
    for condition in [c for c in suite_conditions(suite) if c.equal_time]:
        rows = [r for r in tables.equal_time if r.condition == condition]
        if not rows:
            continue
        lines += [
            f"### Equal time: {condition.label}", "",
            "Uniform and shrink with the same CPU-time budget per mission (process time of the planner, no "
            "iteration budget), paired per mission. Solved: counts, the missions only one side solved, and the "
            "exact sign test of those. First-solution CPU time: an unsolved mission counts as the CPU time it ran "
            "(the budget, a lower bound of its time; a median marked '>' is such a bound); % = paired "
            "100 (shrink - uniform) / uniform. Best cost = the path length at the end, over the missions both "
            "solved (n). A more productive sampler makes RRT* accept more motions and so spend more per "
            "iteration: the iterations column shows how many each side ran.", "",
            equal_time_markdown(suite, rows), ""]
    if tables.attribution:
        lines += [
            "### Rejected iterations by cause", "",
            "Summed over every mission of each sampler (iteration budgets), from the instrumented motion checks: a "
            "rejected iteration either had an invalid new state or a valid new state whose motion from its nearest "
            "vertex collided (% of rejected). The link groups in contact of the invalid new states (% of invalid "
            "states): 'base only' is what carving the base's (x, y) space can remove; 'base involved' counts every "
            "group with the base.", "",
            attribution_markdown(suite, tables.attribution), ""]
    rule = f" (shrink with the `{suite.reported_carve}` rule)" if len(suite.carves) > 1 else ""
    for condition_tables in tables.conditions:
        condition = condition_tables.condition
        lines += [
            f"### {condition.label[0].upper()}{condition.label[1:]}{rule}", "",
            f"#### Table II: one mission (mission 1 of every run), {condition.range_text}", "",
            paired_markdown(suite, condition_tables.paired["II"]), "",
            f"#### Table III: successive missions (per pair: metric averaged over the run's missions), "
            f"{condition.range_text}", "",
            paired_markdown(suite, condition_tables.paired["III"]), "",
            f"#### Table IV: rejected nodes per successive goal, % difference (median [CI] p), "
            f"{condition.range_text}", "",
            per_goal_markdown(suite, condition_tables.per_goal), ""]
        if condition_tables.ceilings:
            lines += [
                f"#### Ceilings: shrink's share of each oracle's reduction in rejected nodes, {condition.range_text}",
                "",
                "oracle = the base's whole obstacle region carved up front; arm-oracle = every state whose base, "
                "lower arm, forearm or wrist hits a wall or lintel refused; valid-oracle = only collision-free states "
                "(perfect knowledge of C-free). Measuring sticks, not planners. Share = (R_uniform - R_shrink) / "
                "(R_uniform - R_ceiling) per mission, over the missions all three ran, defined where the ceiling "
                "rejected fewer nodes than uniform; 'share of the totals' divides the summed reductions instead.",
                "", ceiling_markdown(suite, condition_tables.ceilings), ""]
        lines += [
            f"#### Success rates, wall time and rewires, {condition.range_text}", "",
            "Solved = missions solved within the budget; first solution s = median wall time to the first solution "
            "over solved missions; % = shrink vs uniform, paired over missions both solved; s per mission = median "
            "planning time; rewires = median per mission (parents RRT* changed).", "",
            timing_markdown(suite, condition_tables.timing), ""]
    primary = primary_condition(suite)
    if primary is not None and any(k in images for k in ("pct", "goal", "carved", "world")):
        lines += [f"### Plots ({primary.label})", ""]
        for name, caption in (("pct", "Per-task % differences with 95 % CIs (Tables II and III)"),
                              ("goal", "Rejected nodes per successive goal (Table IV), with the paper's averages"),
                              ("carved", "Carved fraction against iterations"),
                              ("world", "Carved base region (top) above the true one (bottom)")):
            if name in images:
                lines += [f"![{caption}]({images[name]})", "", f"*{caption}.*", ""]
    return "\n".join(lines)
