"""Worlds that change between missions: knowledge that follows the edits, against knowledge thrown
away and against uniform sampling, per mission index.

For a suite whose tasks have ``changes`` (``scenarios/changing_worlds.json``) this builds the
table "after a change": per task and mission index, what changed just before the mission, and
for each arm (uniform; shrink following the changes, ``on_change`` follow; shrink starting from
nothing at every change, forget)

- missions solved of the seeds run,
- rejected nodes (median over seeds),
- CPU s to the first solution (geometric mean over the missions that arm solved),
- the carved fraction the mission started with (median; what the knowledge kept),

then, paired by seed (same world, start, goals and OMPL seed): follow against forget in
rejected nodes (median % difference, bootstrap CI, Wilcoxon p) and in CPU to the first solution
(geometric mean of the ratios over missions both solved, bootstrap CI). The pooled rows
gather every mission that came just after a change of the world (mission 1 excluded: nothing
was learned before it) and every mission after the first change.

Only runs at the suite's primary iteration-budget condition, first motion check and reported
carve rule count. :func:`changing_worlds_section` is what the report calls.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from shrink_sampler.experiments.paired_statistics import PairedSummary, summarize_pairs, summarize_percentages
from shrink_sampler.experiments.planner_comparison import Estimate, geometric_mean_ci
from shrink_sampler.experiments.report_rows import first_solution_cpu
from shrink_sampler.experiments.run_index import Arm, RunIndex, primary_condition
from shrink_sampler.experiments.suite import BenchSuite
from shrink_sampler.planning.missions import mission_number

__all__ = ["ChangeArmCell", "ChangeRow", "change_rows", "changing_worlds_markdown", "changing_worlds_section"]

#: Arm names of the table, in its column order.
ARM_NAMES = ("uniform", "follow", "forget")


@dataclass(frozen=True)
class ChangeArmCell:
    """One arm's missions at one task and mission index (or pooled)."""

    solved: int
    missions: int
    rejected_median: float | None
    first_cpu: Estimate
    start_carved_median: float | None


@dataclass(frozen=True)
class ChangeRow:
    """One task's mission index (``mission`` 1-based; 0 on pooled rows), each arm and the pairings."""

    task: str
    mission: int
    edits: str
    cells: Mapping[str, ChangeArmCell]
    follow_vs_forget_rejected: PairedSummary
    follow_vs_forget_cpu: Estimate
    follow_vs_uniform_cpu: Estimate


def _edit_text(edit: Any) -> str:
    data = edit.to_dict()
    return f"{data['action']} {data.get('id', 'gate' if 'gate' in data else 'box')}"


def _start_carved(mission: Mapping[str, Any]) -> float | None:
    """The carved fraction at the mission's first iteration (its trace's first point)."""
    trace = mission.get("carved_trace")
    return float(trace[0][1]) if trace else None


def _median(values: Sequence[float | None]) -> float | None:
    finite = [v for v in values if v is not None]
    return float(np.median(finite)) if finite else None


def _cell(missions: Sequence[Mapping[str, Any]]) -> ChangeArmCell:
    solved = [m for m in missions if m["solved"]]
    return ChangeArmCell(len(solved), len(missions), _median([m["rejected_nodes"] for m in missions]),
                         geometric_mean_ci(first_solution_cpu(m) for m in solved),
                         _median([_start_carved(m) for m in missions]))


def _row(task: str, mission: int, edits: str, by_arm: Mapping[str, list[Mapping[str, Any] | None]],
         pooled: bool) -> ChangeRow:
    """``by_arm``: per arm, the missions in one shared order (None where that run is missing)."""
    complete = [i for i in range(len(by_arm["uniform"])) if all(by_arm[a][i] is not None for a in ARM_NAMES)]
    pick = {a: [by_arm[a][i] for i in complete] for a in ARM_NAMES}
    cells = {a: _cell(pick[a]) for a in ARM_NAMES}
    follow, forget, uniform = pick["follow"], pick["forget"], pick["uniform"]
    rejected_f = [m["rejected_nodes"] for m in follow]
    rejected_g = [m["rejected_nodes"] for m in forget]
    if pooled:  # missions of different tasks and indices: scale-free % differences, log-ratio test
        pct = [100.0 * (f - g) / g if g else np.nan for f, g in zip(rejected_f, rejected_g)]
        rejected = summarize_percentages(pct)
    else:
        rejected = summarize_pairs(rejected_f, rejected_g)

    def ratio(arm: list[Mapping[str, Any]], base: list[Mapping[str, Any]]) -> Estimate:
        return geometric_mean_ci(first_solution_cpu(a) / first_solution_cpu(b) for a, b in zip(arm, base)
                                 if a["solved"] and b["solved"] and first_solution_cpu(b) > 0)

    return ChangeRow(task, mission, edits, cells, rejected, ratio(follow, forget), ratio(follow, uniform))


def change_rows(index: RunIndex) -> list[ChangeRow]:
    """Per task with changes and mission index, then the two pooled rows ("after a change",
    "after the first change"); empty without changes or without an iteration-budget condition."""
    suite = index.suite
    condition = primary_condition(suite)
    if not suite.task_changes or condition is None or not {"follow", "forget"} <= set(suite.on_change):
        return []
    carve, check = suite.reported_carve, suite.motion_checks[0]
    arms = {"uniform": Arm("uniform", suite.carves[0], check), "follow": Arm("shrink", carve, check, "follow"),
            "forget": Arm("shrink", carve, check, "forget")}
    rows: list[ChangeRow] = []
    after_change: dict[str, list] = {a: [] for a in ARM_NAMES}
    after_first: dict[str, list] = {a: [] for a in ARM_NAMES}
    for task in suite.tasks:
        changes = suite.task_changes.get(task.id)
        if changes is None:
            continue
        runs = {a: [index.missions(condition, arm, task, seed) for seed in suite.seeds] for a, arm in arms.items()}
        first_change = min((m for m in changes.missions if m > 0), default=None)
        for mission in range(task.goals):
            by_arm = {a: [None if r is None or mission >= len(r) else r[mission] for r in runs[a]] for a in ARM_NAMES}
            edits = ", ".join(_edit_text(e) for e in changes.edits_before(mission))
            if not any(m is not None for m in by_arm["uniform"]):
                continue
            rows.append(_row(task.id, mission_number(mission), edits, by_arm, pooled=False))
            if mission > 0 and edits:
                for a in ARM_NAMES:
                    after_change[a] += by_arm[a]
            if first_change is not None and mission >= first_change:
                for a in ARM_NAMES:
                    after_first[a] += by_arm[a]
    for name, gathered in (("just after a change (pooled)", after_change),
                           ("every mission from the first change on (pooled)", after_first)):
        if gathered["uniform"]:
            rows.append(_row(name, 0, "", gathered, pooled=True))
    return rows


def _number(value: float | None, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def changing_worlds_markdown(suite: BenchSuite, rows: Sequence[ChangeRow]) -> str:
    """The section's Markdown: the rules, then the table."""
    labels = {"uniform": "uniform", "follow": "follow", "forget": "forget"}
    header = (["task", "mission", "changed before it"]
              + [f"solved {labels[a]}" for a in ARM_NAMES] + [f"rejected {labels[a]}" for a in ARM_NAMES]
              + [f"CPU s to first, {labels[a]}" for a in ARM_NAMES]
              + ["carved at start, follow / forget", "rejected follow vs forget %", "p",
                 "CPU to first, follow / forget", "CPU to first, follow / uniform"])
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        c = row.cells
        cells = ([f"**{row.task}**" if row.mission == 0 else row.task, str(row.mission or ""), row.edits or "-"]
                 + [f"{c[a].solved}/{c[a].missions}" for a in ARM_NAMES]
                 + [_number(c[a].rejected_median) for a in ARM_NAMES]
                 + [_number(c[a].first_cpu.value) for a in ARM_NAMES]
                 + [f"{_number(c['follow'].start_carved_median, 2)} / {_number(c['forget'].start_carved_median, 2)}",
                    row.follow_vs_forget_rejected.cell(),
                    "n/a" if row.follow_vs_forget_rejected.p is None else f"{row.follow_vs_forget_rejected.p:.3g}",
                    row.follow_vs_forget_cpu.cell(), row.follow_vs_uniform_cpu.cell()])
        lines.append("| " + " | ".join(cells) + " |")
    condition = primary_condition(suite)
    return "\n".join([
        f"### After a change of the world ({condition.label if condition else ''})",
        "",
        "Per task and mission index: what changed just before the mission; per arm (uniform; shrink whose "
        "knowledge follows the changes, `on_change` follow; shrink that throws its knowledge away at every "
        "change, forget) the missions solved of the seeds run, the median rejected nodes, the geometric mean "
        "CPU s to the first solution over the missions that arm solved, and the carved fraction the mission "
        "started with (median). Paired by seed (same world, start, goals and OMPL seed): follow against "
        "forget in rejected nodes (median % difference [95 % bootstrap CI], Wilcoxon signed-rank p; pooled "
        "rows: log-ratio test) and CPU to the first solution (geometric mean of the ratios over missions "
        "both solved [95 % bootstrap CI] (n)). Pooled rows: every mission just after a change (mission 1 "
        "excluded: nothing was learned before it), and every mission from the first change on. Before the "
        "first change, follow and forget are the same run.",
        "",
        *lines,
    ])


def changing_worlds_section(index: RunIndex) -> str | None:
    """The section, or None for a suite without changes (or without both knowledge modes)."""
    rows = change_rows(index)
    return changing_worlds_markdown(index.suite, rows) if rows else None
