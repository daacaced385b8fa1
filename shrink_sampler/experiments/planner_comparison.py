"""Against OMPL's planners: a suite's planners and samplers side by side.

For a suite with several ``planners`` (``scenarios/first_solution.json``) this builds

- the table "against OMPL's planners": per planner and sampler, missions solved, CPU seconds to
  the first solution (geometric mean over the missions it solved, with a 95 % bootstrap interval,
  and paired with RRT* on uniform sampling over the missions both solved), and path length at
  the end of the budget (equal-time missions; median, and paired with RRT* on uniform);
- a cost-over-time plot per planner, as Planner Arena draws it: over the equal-time missions,
  the median of each mission's best path length at each CPU second, relative to the best any
  arm found in that mission at the end (so missions of different lengths pool), drawn where at
  least half the missions are solved, above the share of missions solved by then;
- :func:`mission_index_rows`: the same first-solution figures per mission index (1-based, as
  people read them), with the time split's shares (``time_split_first_s`` / ``time_split_s``),
  which ``benchmarks/first_solution_split.py`` prints.

First-solution figures come from the runs whose missions stop at their first solution when the
suite has them, else from the equal-time runs. Only runs at the suite's first range and motion
check and (for shrink) its reported carve rule count. :func:`planner_comparison_section` is what
the report calls.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.atomic_files import atomic_write
from shrink_sampler.experiments.paired_statistics import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, CONFIDENCE
from shrink_sampler.experiments.suite import BenchSuite
from shrink_sampler.planning.cpu_split import SHARES
from shrink_sampler.planning.missions import mission_number
from shrink_sampler.planning.planner_options import PLANNERS
from shrink_sampler.planning.runs import SAMPLERS, RunSpec

#: The arm every other is paired with.
BASELINE = ("RRTstar", "uniform")

#: File name of the cost-over-time plot.
COST_PLOT = "results_planners_cost.png"

#: Points of the plot's time grid.
GRID_POINTS = 200


@dataclass(frozen=True)
class Estimate:
    """A geometric mean (or median) with its 95 % bootstrap interval over ``n`` values."""

    value: float | None
    ci: tuple[float, float] | None
    n: int

    def cell(self, digits: int = 3, unit: str = "") -> str:
        if self.value is None:
            return "n/a"
        text = f"{self.value:.{digits}g}{unit}"
        if self.ci is not None:
            text += f" [{self.ci[0]:.{digits}g}, {self.ci[1]:.{digits}g}]"
        return f"{text} (n={self.n})"


def geometric_mean_ci(values: Iterable[float], *, resamples: int = BOOTSTRAP_RESAMPLES,
                      confidence: float = CONFIDENCE, seed: int = BOOTSTRAP_SEED) -> Estimate:
    """Geometric mean of positive ``values`` with a percentile-bootstrap interval (fixed seed).

    Non-positive and non-finite values are dropped (a zero CPU time is a trivial mission); None
    with fewer than 1 value, no interval with fewer than 2.
    """
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x) & (x > 0)]
    if len(x) == 0:
        return Estimate(None, None, 0)
    logs = np.log(x)
    value = float(np.exp(logs.mean()))
    if len(x) < 2:
        return Estimate(value, None, 1)
    rng = np.random.default_rng(seed)
    means = logs[rng.integers(0, len(x), size=(resamples, len(x)))].mean(axis=1)
    tail = 50.0 * (1.0 - confidence)
    low, high = np.exp(np.percentile(means, [tail, 100.0 - tail]))
    return Estimate(value, (float(low), float(high)), len(x))


def median_ci(values: Iterable[float], *, resamples: int = BOOTSTRAP_RESAMPLES, confidence: float = CONFIDENCE,
              seed: int = BOOTSTRAP_SEED) -> Estimate:
    """Median of the finite ``values`` with a percentile-bootstrap interval (fixed seed)."""
    x = np.asarray(list(values), dtype=float)
    x = x[np.isfinite(x)]
    if len(x) == 0:
        return Estimate(None, None, 0)
    if len(x) < 2:
        return Estimate(float(x[0]), None, 1)
    rng = np.random.default_rng(seed)
    medians = np.median(x[rng.integers(0, len(x), size=(resamples, len(x)))], axis=1)
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(medians, [tail, 100.0 - tail])
    return Estimate(float(np.median(x)), (float(low), float(high)), len(x))


#: (task id, run seed, mission index): one mission, the same for every arm of a suite.
MissionKey = tuple[str, int, int]


@dataclass
class ArmMissions:
    """Every mission of one (planner, sampler) in one mode, by :data:`MissionKey`."""

    planner: str
    sampler: str
    first_solution: bool
    time_budget_s: float | None
    missions: dict[MissionKey, dict[str, Any]]


def _counted(spec: RunSpec, suite: BenchSuite) -> bool:
    """Runs at the suite's first range and motion check and (shrink) its reported carve rule."""
    return (spec.max_distance == suite.ranges[0] and spec.motion_check == suite.motion_checks[0]
            and (spec.sampler != "shrink" or spec.carve == suite.reported_carve))


def arm_missions(suite: BenchSuite, documents: Iterable[Mapping[str, Any]]) -> dict[tuple[str, str, bool], ArmMissions]:
    """The missions of every (planner, sampler, stop_at_first_solution) of ``documents``."""
    arms: dict[tuple[str, str, bool], ArmMissions] = {}
    for document in documents:
        spec = RunSpec.from_dict(document["spec"])
        if not _counted(spec, suite):
            continue
        key = (spec.planner, spec.sampler, spec.stop_at_first_solution)
        arm = arms.setdefault(key, ArmMissions(spec.planner, spec.sampler, spec.stop_at_first_solution,
                                               spec.time_budget_s, {}))
        for mission in document["missions"]:
            arm.missions[(spec.task.id, spec.seed, int(mission["mission"]))] = mission
    return dict(sorted(arms.items(), key=lambda item: (PLANNERS.index(item[0][0]), SAMPLERS.index(item[0][1]),
                                                         item[0][2])))


def _first_cpu(mission: Mapping[str, Any]) -> float | None:
    if mission["solved"] and mission.get("first_solution_cpu_s") is not None:
        return float(mission["first_solution_cpu_s"])
    return None


def _first_solution_arms(arms: Mapping[tuple[str, str, bool], ArmMissions]) -> dict[tuple[str, str], ArmMissions]:
    """Per (planner, sampler): its first-solution runs when there are any, else its equal-time runs."""
    chosen: dict[tuple[str, str], ArmMissions] = {}
    for (planner, sampler, first), arm in arms.items():
        if first or (planner, sampler) not in chosen:
            chosen[(planner, sampler)] = arm
    return chosen


def _paired_ratio(arm: Mapping[MissionKey, dict[str, Any]], base: Mapping[MissionKey, dict[str, Any]],
                  value) -> Estimate:
    """Geometric mean of value(arm) / value(base) over the missions where both have a value."""
    ratios = []
    for key, mission in arm.items():
        other = base.get(key)
        if other is None:
            continue
        a, b = value(mission), value(other)
        if a is not None and b is not None and a > 0 and b > 0:
            ratios.append(a / b)
    return geometric_mean_ci(ratios)


def _path_length(mission: Mapping[str, Any]) -> float | None:
    return float(mission["path_length"]) if mission["solved"] and mission.get("path_length") is not None else None


@dataclass
class PlannerRow:
    """One row of the table "against OMPL's planners"."""

    planner: str
    sampler: str
    missions: int
    solved: int
    first_cpu: Estimate
    first_cpu_ratio: Estimate
    equal_time_missions: int
    equal_time_solved: int
    path_length: Estimate
    path_length_ratio: Estimate


def planner_rows(suite: BenchSuite, documents: Iterable[Mapping[str, Any]]) -> list[PlannerRow]:
    """The rows of the table, baseline first (see the module docstring)."""
    arms = arm_missions(suite, documents)
    first_arms = _first_solution_arms(arms)
    timed = {(p, s): arm for (p, s, first), arm in arms.items() if not first}
    base_first = first_arms.get(BASELINE)
    base_timed = timed.get(BASELINE)
    rows = []
    for (planner, sampler), arm in first_arms.items():
        equal = timed.get((planner, sampler))
        rows.append(PlannerRow(
            planner, sampler, len(arm.missions), sum(bool(m["solved"]) for m in arm.missions.values()),
            geometric_mean_ci(v for v in map(_first_cpu, arm.missions.values()) if v is not None),
            _paired_ratio(arm.missions, base_first.missions, _first_cpu) if base_first else Estimate(None, None, 0),
            len(equal.missions) if equal else 0,
            sum(bool(m["solved"]) for m in equal.missions.values()) if equal else 0,
            median_ci(v for v in map(_path_length, equal.missions.values()) if v is not None) if equal
            else Estimate(None, None, 0),
            _paired_ratio(equal.missions, base_timed.missions, _path_length) if equal and base_timed
            else Estimate(None, None, 0)))
    rows.sort(key=lambda r: ((r.planner, r.sampler) != BASELINE,))
    return rows


def planner_markdown(rows: Sequence[PlannerRow]) -> str:
    header = ["planner", "sampler", "solved (first-solution missions)", "CPU s to first solution (geo. mean)",
              "vs RRT* uniform (geo. mean ratio)", "solved (equal time)", "path length at the end (median)",
              "vs RRT* uniform (geo. mean ratio)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for r in rows:
        cells = [r.planner, r.sampler, f"{r.solved}/{r.missions}", r.first_cpu.cell(3),
                 r.first_cpu_ratio.cell(3), f"{r.equal_time_solved}/{r.equal_time_missions}" if r.equal_time_missions
                 else "n/a", r.path_length.cell(4), r.path_length_ratio.cell(3)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def split_shares(missions: Iterable[Mapping[str, Any]], field: str) -> dict[str, float] | None:
    """Pooled shares of ``SHARES`` in the time split ``field`` (``time_split_first_s`` or
    ``time_split_s``): each part's seconds over all missions divided by their total."""
    sums = dict.fromkeys(SHARES, 0.0)
    total = 0.0
    for mission in missions:
        split = mission.get(field)
        if not split:
            continue
        for share in SHARES:
            sums[share] += float(split[share])
        total += float(split["total"])
    if total <= 0.0:
        return None
    return {share: sums[share] / total for share in SHARES}


@dataclass
class MissionIndexRow:
    """First-solution figures of one (planner, sampler, mode) at one mission index."""

    planner: str
    sampler: str
    first_solution: bool
    mission: int  # 1-based
    missions: int
    solved: int
    first_cpu: Estimate
    first_cpu_ratio: Estimate
    shares_first: dict[str, float] | None
    shares_mission: dict[str, float] | None
    calls_per_second: float | None  # timed calls per CPU second of planning (the measuring overhead)


def mission_index_rows(suite: BenchSuite, documents: Iterable[Mapping[str, Any]]) -> list[MissionIndexRow]:
    """Per (planner, sampler, mode) and mission index: solved, CPU to the first solution (geometric
    mean over its solved missions; paired with uniform sampling on the same planner and mode) and
    the pooled time-split shares up to the first solution and over the mission."""
    arms = arm_missions(suite, documents)
    rows = []
    for (planner, sampler, first), arm in arms.items():
        base = arms.get((planner, "uniform", first))
        by_index: dict[int, dict[MissionKey, dict[str, Any]]] = defaultdict(dict)
        for key, mission in arm.missions.items():
            by_index[key[2]][key] = mission
        for index in sorted(by_index):
            missions = by_index[index]
            calls = sum(int(m.get("time_split_calls", 0)) for m in missions.values())
            seconds = sum(float(m["planning_cpu_s"]) for m in missions.values())
            ratio = (_paired_ratio(missions, base.missions, _first_cpu) if base is not None and sampler != "uniform"
                     else Estimate(None, None, 0))
            rows.append(MissionIndexRow(
                planner, sampler, first, mission_number(index), len(missions),
                sum(bool(m["solved"]) for m in missions.values()),
                geometric_mean_ci(v for v in map(_first_cpu, missions.values()) if v is not None), ratio,
                split_shares(missions.values(), "time_split_first_s"), split_shares(missions.values(), "time_split_s"),
                calls / seconds if seconds > 0 else None))
    return rows


def best_cost_at(trace: Sequence[Sequence[float]], times: np.ndarray) -> np.ndarray:
    """The best cost known at each of ``times`` from a ``cost_trace_s`` (inf before the first)."""
    costs = np.full(len(times), math.inf)
    for cpu, cost in trace:
        costs[times >= cpu] = np.minimum(costs[times >= cpu], cost)
    return costs


def plot_cost_over_time(suite: BenchSuite, documents: Iterable[Mapping[str, Any]], path: Path) -> Path | None:
    """The cost-over-time plot (module docstring); None without equal-time runs with traces."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    arms = {key: arm for key, arm in arm_missions(suite, documents).items() if not key[2] and arm.missions}
    if not arms:
        return None
    horizon = max(arm.time_budget_s or max(float(m["planning_cpu_s"]) for m in arm.missions.values())
                  for arm in arms.values())
    times = np.linspace(0.0, horizon, GRID_POINTS)
    best: dict[MissionKey, float] = {}
    for arm in arms.values():
        for key, mission in arm.missions.items():
            for _cpu, cost in mission.get("cost_trace_s") or []:
                best[key] = min(best.get(key, math.inf), float(cost))
    figure = Figure(figsize=(9, 7))
    cost_ax, solved_ax = figure.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    colours = {p: f"C{i}" for i, p in enumerate(PLANNERS)}
    for (planner, sampler, _first), arm in arms.items():
        relative = np.array([best_cost_at(m.get("cost_trace_s") or [], times) / best[key]
                             if key in best else np.full(len(times), math.inf)
                             for key, m in arm.missions.items()])
        solved = np.isfinite(relative).mean(axis=0)
        median = np.median(relative, axis=0)
        median[solved < 0.5] = np.nan
        style = "-" if sampler == "uniform" else "--"
        label = f"{planner} ({sampler}, {len(arm.missions)} missions)"
        cost_ax.plot(times, median, style, color=colours[planner], label=label)
        solved_ax.plot(times, solved, style, color=colours[planner])
    cost_ax.set_ylabel("median path length /\nbest found in the mission")
    cost_ax.set_title(f"{suite.name}: best path length over CPU time (equal-time missions; drawn where at least "
                      "half are solved)", fontsize=10)
    cost_ax.legend(fontsize=7, loc="upper right")
    cost_ax.grid(alpha=0.3)
    solved_ax.set_ylabel("share solved")
    solved_ax.set_xlabel("CPU seconds into the mission")
    solved_ax.set_ylim(-0.02, 1.02)
    solved_ax.grid(alpha=0.3)
    FigureCanvasAgg(figure)
    return atomic_write(path, lambda stream: figure.savefig(stream, format="png", dpi=110, bbox_inches="tight"))


@dataclass
class PlannerSection:
    """What :func:`planner_comparison_section` adds to the report."""

    markdown: str
    images: dict[str, str]  # report key -> path relative to the report folder
    files: list[Path]


def planner_comparison_section(suite: BenchSuite, documents: Sequence[Mapping[str, Any]],
                               report: Path) -> PlannerSection | None:
    """The report's section "against OMPL's planners", its plot written into ``report/images``.

    None when the suite plans with one planner only (nothing to compare).
    """
    if len(suite.planners) < 2:
        return None
    rows = planner_rows(suite, documents)
    lines = ["## Against OMPL's planners", "",
             ("Per planner and sampler, pooled over every task, seed and mission: missions solved and CPU "
             "seconds to the first solution (from the missions stopped at their first solution when the suite "
             "has them, else the equal-time ones; geometric mean over the missions solved, 95 % bootstrap "
             "interval; the ratio to RRT* with uniform sampling is over the missions both solved), and path "
             "length at the end of the equal-time budget (median over the missions solved; ratio as before). "
             "LazyPRM* and PRM* keep their roadmap across a run's missions. PRM* reports its first solution "
             "only when it stops there."), "", planner_markdown(rows), ""]
    images: dict[str, str] = {}
    files: list[Path] = []
    (report / "images").mkdir(parents=True, exist_ok=True)
    plotted = plot_cost_over_time(suite, documents, report / "images" / COST_PLOT)
    if plotted is not None:
        images["planners_cost"] = f"images/{COST_PLOT}"
        files.append(plotted)
        caption = ("Best path length over CPU time per planner and sampler (solid: uniform, dashed: shrink), as "
                   "Planner Arena draws it: median over the equal-time missions of the best length so far, "
                   "relative to the best any arm found in that mission; below, the share solved")
        lines += [f"![{caption}](images/{COST_PLOT})", "", f"*{caption}.*", ""]
    return PlannerSection("\n".join(lines), images, files)
