"""The report's tables as rows: paired summaries per task and pooled, one dataclass per table.

Tables II-IV, the ceilings, the range study, equal time, the attribution of rejected
iterations and the success rates, computed from a :class:`RunIndex`; the statistical rules are
listed in :mod:`shrink_sampler.experiments.results_report`. Rendering lives in
:mod:`~shrink_sampler.experiments.report_markdown` and :mod:`~shrink_sampler.experiments.report_csv`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from shrink_sampler.experiments.paired_statistics import (
    PairedSummary,
    bootstrap_median_ci,
    discordant_pairs_p,
    percent_differences,
    summarize_pairs,
    summarize_percentages,
)
from shrink_sampler.experiments.run_index import Arm, Condition, RunIndex, suite_arms, suite_conditions
from shrink_sampler.experiments.suite import PAIR

__all__ = [
    "METRICS", "LINK_GROUPS", "group_order",
    "MetricRow", "paired_table", "per_goal_table",
    "CeilingRow", "ceiling_rows",
    "RangeRow", "range_rows",
    "first_solution_cpu", "EqualTimeRow", "equal_time_rows",
    "AttributionRow", "attribution_rows",
    "TimingRow", "timing_table",
    "ConditionTables", "SuiteTables", "suite_tables",
]

METRICS = (("first_solution_iteration", "first-solution iteration", True),
           ("rejected_nodes", "rejected nodes", False),
           ("path_length", "path length", True))


#: Link groups of a colliding state, in the order the tables show them.
LINK_GROUPS = ("base", "arm", "hand")


def _median(values: Sequence[float]) -> float | None:
    return float(np.median(values)) if len(values) else None


def _pooled_percent(arm: Sequence[float], base: Sequence[float]) -> PairedSummary:
    """Summary of per-pair % differences pooled over tasks (see the rules in ``results_report``)."""
    return summarize_percentages([v for v in percent_differences(arm, base) if math.isfinite(v)])


# ---------------------------------------------------------------------------------------------
# Tables II-IV
# ---------------------------------------------------------------------------------------------


@dataclass
class MetricRow:
    """One task's (or the pooled) summary of one metric in one table."""

    table: str
    task: str
    metric: str
    summary: PairedSummary
    uniform_dnf: int
    shrink_dnf: int
    counted: int
    mark: str
    pct: list[float]


def _mark(uniform_dnf: int, shrink_dnf: int, counted: int) -> str:
    u, s = 2 * uniform_dnf > counted, 2 * shrink_dnf > counted
    return "Both DNF" if u and s else "Uniform DNF" if u else "Shrink DNF" if s else ""


def paired_table(index: RunIndex, condition: Condition, arm: Arm, table: str) -> list[MetricRow]:
    """Rows of Table II (``table="II"``, mission 1) or III (``"III"``, missions averaged)."""
    rows: list[MetricRow] = []
    pooled: dict[str, list[float]] = {m: [] for m, _, _ in METRICS}
    for task in index.suite.tasks:
        values = {m: ([], []) for m, _, _ in METRICS}
        uniform_dnf = shrink_dnf = counted = 0
        for _seed, shrink, uniform in index.pairs(condition, task, arm):
            missions = [0] if table == "II" else list(range(len(uniform)))
            counted += len(missions)
            uniform_dnf += sum(not uniform[k]["solved"] for k in missions)
            shrink_dnf += sum(not shrink[k]["solved"] for k in missions)
            both = [k for k in missions if uniform[k]["solved"] and shrink[k]["solved"]]
            for metric, _, needs_solution in METRICS:
                used = both if needs_solution else missions
                if not used:
                    continue
                values[metric][0].append(float(np.mean([shrink[k][metric] for k in used])))
                values[metric][1].append(float(np.mean([uniform[k][metric] for k in used])))
        mark = _mark(uniform_dnf, shrink_dnf, counted)
        for metric, _, _ in METRICS:
            s, u = values[metric]
            pct = [float(v) for v in percent_differences(s, u)]
            pooled[metric] += [v for v in pct if math.isfinite(v)]
            rows.append(MetricRow(table, task.id, metric, summarize_pairs(s, u), uniform_dnf, shrink_dnf, counted,
                                  mark, pct))
    for metric, _, _ in METRICS:
        rows.append(MetricRow(table, "all", metric, summarize_percentages(pooled[metric]),
                              sum(r.uniform_dnf for r in rows if r.metric == metric),
                              sum(r.shrink_dnf for r in rows if r.metric == metric),
                              sum(r.counted for r in rows if r.metric == metric), "", pooled[metric]))
    return rows


def per_goal_table(index: RunIndex, condition: Condition, arm: Arm) -> dict[tuple[str, int], PairedSummary]:
    """Table IV: (task id or "all", goal k 1-based) -> summary of rejected-node % differences."""
    out: dict[tuple[str, int], PairedSummary] = {}
    pooled: dict[int, list[float]] = {}
    for task in index.suite.tasks:
        for k in range(task.goals):
            s, u = [], []
            for _seed, shrink, uniform in index.pairs(condition, task, arm):
                s.append(shrink[k]["rejected_nodes"])
                u.append(uniform[k]["rejected_nodes"])
            if s:
                out[(task.id, k + 1)] = summarize_pairs(s, u)
                pooled.setdefault(k + 1, []).extend(v for v in percent_differences(s, u) if math.isfinite(v))
    for goal, values in sorted(pooled.items()):
        out[("all", goal)] = summarize_percentages(values)
    return out


# ---------------------------------------------------------------------------------------------
# Ceilings: shrink's share of each oracle's reduction
# ---------------------------------------------------------------------------------------------


@dataclass
class CeilingRow:
    """Shrink against one ceiling over the missions all three (uniform, shrink, ceiling) ran."""

    ceiling: Arm
    shrink: Arm
    task: str
    shrink_summary: PairedSummary
    ceiling_summary: PairedSummary
    share_median: float | None
    share_ci: tuple[float, float] | None
    share_n: int
    share_of_totals: float | None


def ceiling_rows(index: RunIndex, condition: Condition, ceiling: Arm, shrink: Arm) -> list[CeilingRow]:
    """Per task and pooled ("all"): rejected-node reductions of shrink and of the ceiling, and
    the share of the ceiling's reduction that shrink reaches, per mission and of the totals."""
    rows = []
    everything: list[tuple[float, float, float]] = []
    for task in index.suite.tasks:
        triples = []
        for seed in index.suite.seeds:
            u, s, c = (index.missions(condition, arm, task, seed) for arm in (index.uniform, shrink, ceiling))
            if u is None or s is None or c is None:
                continue
            triples += [(float(mu["rejected_nodes"]), float(ms["rejected_nodes"]), float(mc["rejected_nodes"]))
                        for mu, ms, mc in zip(u, s, c)]
        if triples:
            rows.append(_ceiling_row(ceiling, shrink, task.id, triples, pooled=False))
            everything += triples
    if everything:
        rows.append(_ceiling_row(ceiling, shrink, "all", everything, pooled=True))
    return rows


def _ceiling_row(ceiling: Arm, shrink: Arm, task: str, triples: Sequence[tuple[float, float, float]],
                 pooled: bool) -> CeilingRow:
    u, s, c = (np.array(column) for column in zip(*triples))
    reduction = u - c
    defined = reduction > 0
    shares = (u[defined] - s[defined]) / reduction[defined]
    total = float(reduction.sum())
    summarize = _pooled_percent if pooled else summarize_pairs
    return CeilingRow(ceiling, shrink, task, summarize(s, u), summarize(c, u), _median(shares),
                      bootstrap_median_ci(shares), int(len(shares)),
                      float((u - s).sum() / total) if total > 0 else None)


# ---------------------------------------------------------------------------------------------
# Range study, equal time, attribution, success rates
# ---------------------------------------------------------------------------------------------


@dataclass
class RangeRow:
    """One arm at one range, over the missions it and uniform both ran.

    ``reduction`` summarises the per-mission rejected-node % differences vs uniform (None for
    uniform itself); ``ratio_of_totals_pct`` = 100 (sum R_arm / sum R_uniform - 1);
    ``solved`` and ``uniform_solved`` count solved missions of those pairs; ``range_used`` is
    the range the missions recorded (OMPL's default resolved to its value).
    """

    condition: Condition
    arm: Arm
    range_used: float | None
    missions: int
    reduction: PairedSummary | None
    ratio_of_totals_pct: float | None
    solved: int
    uniform_solved: int
    rewires_median: float | None


def range_rows(index: RunIndex) -> list[RangeRow]:
    """Every arm at every iteration-budget range (uniform over all its missions)."""
    rows = []
    for condition in suite_conditions(index.suite):
        if condition.equal_time:
            continue
        for arm in suite_arms(index.suite, condition):
            is_uniform = arm == index.uniform
            if is_uniform:
                missions = index.arm_missions(condition, arm)
                pairs = [(m, m) for m in missions]
            else:
                pairs = index.mission_pairs(condition, arm)
            if not pairs:
                continue
            a = [float(m["rejected_nodes"]) for m, _ in pairs]
            b = [float(m["rejected_nodes"]) for _, m in pairs]
            rows.append(RangeRow(
                condition, arm, _median([m["range"] for m, _ in pairs if m.get("range") is not None]), len(pairs),
                None if is_uniform else _pooled_percent(a, b),
                None if is_uniform or sum(b) == 0 else 100.0 * (sum(a) / sum(b) - 1.0),
                sum(bool(m["solved"]) for m, _ in pairs), sum(bool(m["solved"]) for _, m in pairs),
                _median([m["rewires"] for m, _ in pairs])))
    return rows


def first_solution_cpu(mission: Mapping[str, Any]) -> float:
    """CPU s to the first solution; for an unsolved mission the CPU time it ran (a lower bound)."""
    if mission["solved"] and mission.get("first_solution_cpu_s") is not None:
        return float(mission["first_solution_cpu_s"])
    return float(mission["planning_cpu_s"])


@dataclass
class EqualTimeRow:
    """Shrink (one carve rule) vs uniform at one CPU budget and range, one task or pooled."""

    condition: Condition
    arm: Arm
    task: str
    pairs: int
    solved_uniform: int
    solved_arm: int
    only_uniform: int
    only_arm: int
    solved_p: float | None
    first_cpu_uniform: float | None
    first_cpu_arm: float | None
    first_cpu_censored: tuple[bool, bool]
    first_cpu: PairedSummary
    cost: PairedSummary
    iterations_uniform: float | None
    iterations_arm: float | None
    rewires_uniform: float | None
    rewires_arm: float | None


def equal_time_rows(index: RunIndex, condition: Condition, arm: Arm) -> list[EqualTimeRow]:
    """Per task and pooled ("all"), see the module's rules for unsolved missions."""
    rows = []
    for task in [*index.suite.tasks, None]:
        pairs = index.mission_pairs(condition, arm, task)
        if not pairs:
            continue
        pooled = task is None
        summarize = _pooled_percent if pooled else summarize_pairs
        solved_a = np.array([bool(a["solved"]) for a, _ in pairs])
        solved_u = np.array([bool(u["solved"]) for _, u in pairs])
        time_a = [first_solution_cpu(a) for a, _ in pairs]
        time_u = [first_solution_cpu(u) for _, u in pairs]
        both = [(a, u) for a, u in pairs if a["solved"] and u["solved"]]
        only_u, only_a = int(np.sum(solved_u & ~solved_a)), int(np.sum(solved_a & ~solved_u))
        rows.append(EqualTimeRow(
            condition, arm, "all" if pooled else task.id, len(pairs), int(solved_u.sum()), int(solved_a.sum()),
            only_u, only_a, discordant_pairs_p(only_u, only_a), _median(time_u), _median(time_a),
            (2 * int((~solved_u).sum()) > len(pairs), 2 * int((~solved_a).sum()) > len(pairs)),
            summarize(time_a, time_u),
            summarize([a["path_length"] for a, _ in both], [u["path_length"] for _, u in both]),
            _median([u["iterations"] for _, u in pairs]), _median([a["iterations"] for a, _ in pairs]),
            _median([u["rewires"] for _, u in pairs]), _median([a["rewires"] for a, _ in pairs])))
    return rows


@dataclass
class AttributionRow:
    """Why one arm's iterations were rejected, summed over its missions in one condition.

    ``groups``: link groups in contact of the colliding new states (``"base+arm"``...).
    """

    condition: Condition
    arm: Arm
    missions: int
    iterations: int
    rejected: int
    invalid_state: int
    failed_motion: int
    groups: dict[str, int] = field(default_factory=dict)

    @property
    def base_involved(self) -> int:
        return sum(n for g, n in self.groups.items() if "base" in g.split("+"))


def attribution_rows(index: RunIndex, condition: Condition) -> list[AttributionRow]:
    rows = []
    for arm in suite_arms(index.suite, condition):
        missions = index.arm_missions(condition, arm)
        if not missions:
            continue
        groups: dict[str, int] = {}
        for m in missions:
            for group, count in m["rejected_state_groups"].items():
                groups[group] = groups.get(group, 0) + int(count)
        rows.append(AttributionRow(condition, arm, len(missions), sum(int(m["iterations"]) for m in missions),
                                   sum(int(m["rejected_nodes"] or 0) for m in missions),
                                   sum(int(m["rejected_invalid_state"]) for m in missions),
                                   sum(int(m["rejected_failed_motion"]) for m in missions), groups))
    return rows


def group_order(group: str) -> tuple[int, tuple[int, ...]]:
    parts = group.split("+")
    return len(parts), tuple(LINK_GROUPS.index(p) if p in LINK_GROUPS else len(LINK_GROUPS) for p in parts)


@dataclass
class TimingRow:
    task: str
    success: dict[Arm, tuple[int, int]]
    first_time: dict[Arm, float | None]
    first_time_pct: PairedSummary
    planning_time: dict[Arm, float | None]
    rewires: dict[Arm, float | None]


def timing_table(index: RunIndex, condition: Condition, shrink: Arm) -> list[TimingRow]:
    """Per task: success rates, median wall time to the first solution and per mission, median
    rewires per mission, for every arm; first-solution time paired (shrink vs uniform, both solved)."""
    rows = []
    arms = suite_arms(index.suite, condition)
    for task in index.suite.tasks:
        success, first_time, planning, rewires = {}, {}, {}, {}
        for arm in arms:
            missions = index.arm_missions(condition, arm, task)
            success[arm] = (sum(bool(m["solved"]) for m in missions), len(missions))
            first_time[arm] = _median([m["first_solution_time_s"] for m in missions
                                       if m["solved"] and m.get("first_solution_time_s") is not None])
            planning[arm] = _median([m["planning_time_s"] for m in missions])
            rewires[arm] = _median([m["rewires"] for m in missions])
        both = [(s, u) for s, u in index.mission_pairs(condition, shrink, task) if s["solved"] and u["solved"]]
        rows.append(TimingRow(task.id, success, first_time,
                              summarize_pairs([s["first_solution_time_s"] for s, _ in both],
                                              [u["first_solution_time_s"] for _, u in both]),
                              planning, rewires))
    return rows




@dataclass
class ConditionTables:
    """Tables II-IV, the ceilings and the success rates of one iteration-budget condition."""

    condition: Condition
    shrink: Arm
    paired: dict[str, list[MetricRow]]
    per_goal: dict[tuple[str, int], PairedSummary]
    per_goal_ceilings: dict[Arm, dict[tuple[str, int], PairedSummary]]
    ceilings: list[CeilingRow]
    timing: list[TimingRow]


@dataclass
class SuiteTables:
    """Every table of a suite's report."""

    conditions: list[ConditionTables]
    ranges: list[RangeRow]
    equal_time: list[EqualTimeRow]
    attribution: list[AttributionRow]


def suite_tables(index: RunIndex) -> SuiteTables:
    suite = index.suite
    shrink = Arm("shrink", suite.reported_carve, suite.motion_checks[0])
    conditions, equal_time, attribution = [], [], []
    for condition in suite_conditions(suite):
        if condition.equal_time:
            for arm in suite_arms(suite, condition):
                if arm != index.uniform:
                    equal_time += equal_time_rows(index, condition, arm)
            continue
        attribution += attribution_rows(index, condition)
        ceilings_of = [a for a in suite_arms(suite, condition) if a.sampler not in PAIR]
        ceilings = [row for ceiling in ceilings_of
                    for arm in suite_arms(suite, condition) if arm.sampler == "shrink"
                    for row in ceiling_rows(index, condition, ceiling, arm)
                    if arm == shrink or row.task == "all"]
        conditions.append(ConditionTables(
            condition, shrink, {t: paired_table(index, condition, shrink, t) for t in ("II", "III")},
            per_goal_table(index, condition, shrink),
            {c: per_goal_table(index, condition, c) for c in ceilings_of},
            ceilings, timing_table(index, condition, shrink)))
    return SuiteTables(conditions, range_rows(index), equal_time, attribution)
