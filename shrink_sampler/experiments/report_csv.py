"""The report's CSV files: every table, plus every mission of every run, one row each."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from typing import Any

from shrink_sampler.experiments.paired_statistics import PairedSummary
from shrink_sampler.experiments.report_rows import SuiteTables, group_order
from shrink_sampler.experiments.run_index import Arm, Condition, RunIndex
from shrink_sampler.planning.runs import TREE_SAMPLERS, RunSpec

__all__ = ["STATS_HEADER", "CONDITION_HEADER", "tables_csv"]


def _csv(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow(["" if v is None else v for v in row])
    return buffer.getvalue()


STATS_HEADER = ["n", "median_pct", "ci_low", "ci_high", "wilcoxon_p"]
CONDITION_HEADER = ["range", "iterations", "time_budget_s"]


def _summary_cells(summary: PairedSummary | None) -> list[Any]:
    if summary is None:
        return [None] * len(STATS_HEADER)
    low, high = summary.ci if summary.ci is not None else (None, None)
    return [summary.n, summary.median, low, high, summary.p]


def _carve_cell(arm: Arm | RunSpec) -> str | None:
    """The carve rule of a sampler that uses one (``TREE_SAMPLERS``), else empty."""
    return arm.carve if arm.sampler in TREE_SAMPLERS else None


def _condition_cells(condition: Condition) -> list[Any]:
    return [condition.range_cell, condition.iterations, condition.time_budget_s]



def tables_csv(index: RunIndex, tables: SuiteTables) -> dict[str, str]:
    """File name -> CSV text of every table, plus every mission of every run."""
    files = {}
    for table in ("II", "III"):
        files[f"results_table{table}.csv"] = _csv(
            CONDITION_HEADER + ["sampler", "carve", "task", "metric"] + STATS_HEADER
            + ["uniform_dnf", "shrink_dnf", "missions_counted", "mark"],
            [_condition_cells(c.condition) + [c.shrink.sampler, c.shrink.carve, r.task, r.metric,
                                              *_summary_cells(r.summary), r.uniform_dnf, r.shrink_dnf, r.counted,
                                              r.mark]
             for c in tables.conditions for r in c.paired[table]])
    files["results_tableIV.csv"] = _csv(
        CONDITION_HEADER + ["sampler", "carve", "task", "goal"] + STATS_HEADER,
        [_condition_cells(c.condition) + [arm.sampler, _carve_cell(arm), task, goal, *_summary_cells(s)]
         for c in tables.conditions
         for arm, per_goal in [(c.shrink, c.per_goal), *c.per_goal_ceilings.items()]
         for (task, goal), s in per_goal.items()])
    files["results_ceilings.csv"] = _csv(
        CONDITION_HEADER + ["ceiling", "shrink_carve", "task"] + ["shrink_" + h for h in STATS_HEADER]
        + ["ceiling_" + h for h in STATS_HEADER] + ["share_median", "share_ci_low", "share_ci_high", "share_n",
                                                    "share_of_totals"],
        [_condition_cells(c.condition) + [r.ceiling.sampler, r.shrink.carve, r.task, *_summary_cells(r.shrink_summary),
                                          *_summary_cells(r.ceiling_summary), r.share_median,
                                          *(r.share_ci or (None, None)), r.share_n, r.share_of_totals]
         for c in tables.conditions for r in c.ceilings])
    files["results_timing.csv"] = _csv(
        CONDITION_HEADER + ["task", "sampler", "carve", "solved", "missions", "median_first_solution_s",
                            "median_planning_s", "median_rewires"] + ["shrink_first_time_" + h for h in STATS_HEADER],
        [_condition_cells(c.condition) + [r.task, arm.sampler, _carve_cell(arm),
                                          *r.success[arm], r.first_time[arm], r.planning_time[arm], r.rewires[arm],
                                          *_summary_cells(r.first_time_pct)]
         for c in tables.conditions for r in c.timing for arm in r.success])
    files["results_range_study.csv"] = _csv(
        CONDITION_HEADER + ["range_used", "sampler", "carve", "motion_check", "missions"]
        + ["rejected_" + h for h in STATS_HEADER]
        + ["rejected_ratio_of_totals_pct", "solved", "uniform_solved", "median_rewires"],
        [_condition_cells(r.condition) + [r.range_used, r.arm.sampler,
                                          _carve_cell(r.arm), r.arm.motion_check, r.missions,
                                          *_summary_cells(r.reduction), r.ratio_of_totals_pct, r.solved,
                                          r.uniform_solved, r.rewires_median] for r in tables.ranges])
    files["results_equal_time.csv"] = _csv(
        CONDITION_HEADER + ["sampler", "carve", "motion_check", "task", "pairs", "solved_uniform", "solved_sampler",
                            "only_uniform",
                            "only_sampler", "solved_sign_test_p", "median_first_cpu_s_uniform",
                            "median_first_cpu_s_sampler"] + ["first_cpu_" + h for h in STATS_HEADER]
        + ["cost_" + h for h in STATS_HEADER] + ["median_iterations_uniform", "median_iterations_sampler",
                                                 "median_rewires_uniform", "median_rewires_sampler"],
        [_condition_cells(r.condition) + [r.arm.sampler, r.arm.carve, r.arm.motion_check, r.task, r.pairs,
                                          r.solved_uniform, r.solved_arm,
                                          r.only_uniform, r.only_arm, r.solved_p, r.first_cpu_uniform,
                                          r.first_cpu_arm, *_summary_cells(r.first_cpu), *_summary_cells(r.cost),
                                          r.iterations_uniform, r.iterations_arm, r.rewires_uniform, r.rewires_arm]
         for r in tables.equal_time])
    groups = sorted({g for r in tables.attribution for g in r.groups}, key=group_order)
    files["results_attribution.csv"] = _csv(
        CONDITION_HEADER + ["sampler", "carve", "missions", "iterations", "rejected", "rejected_invalid_state",
                            "rejected_failed_motion"] + [f"state_group_{g}" for g in groups] + ["state_base_involved"],
        [_condition_cells(r.condition) + [r.arm.sampler, _carve_cell(r.arm),
                                          r.missions, r.iterations, r.rejected, r.invalid_state, r.failed_motion]
         + [r.groups.get(g, 0) for g in groups] + [r.base_involved] for r in tables.attribution])
    mission_keys = ["solved", "first_solution_iteration", "rejected_nodes", "path_length", "iterations", "rewires",
                    "motion_checks", "rejected_invalid_state", "rejected_failed_motion", "collision_checks",
                    "base_collisions", "arm_collisions", "range", "planning_time_s", "planning_cpu_s",
                    "first_solution_time_s", "first_solution_cpu_s", "carved_fraction"]
    rows = []
    for _key, document in sorted(index.documents.items()):
        spec = RunSpec.from_dict(document["spec"])
        for m in document["missions"]:
            rows.append([spec.task.id, spec.seed, spec.sampler, _carve_cell(spec), spec.motion_check,
                         "default" if spec.max_distance is None else spec.max_distance, spec.iterations,
                         spec.time_budget_s, m["mission"] + 1] + [m.get(k) for k in mission_keys]
                        # Worlds that change: the knowledge mode and the edits made just before the mission.
                        + [None if spec.changes is None else spec.on_change, len(m.get("edits_applied", ()))])
    files["results_missions.csv"] = _csv(["task", "seed", "sampler", "carve", "motion_check", "spec_range",
                                          "iteration_budget",
                                          "time_budget_s", "goal"] + mission_keys + ["on_change", "edits_applied"],
                                         rows)
    return files
