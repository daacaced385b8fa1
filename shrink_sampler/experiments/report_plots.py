"""The report's plots (matplotlib Figure + Agg canvas: no pyplot state), each written atomically as PNG."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from shrink_sampler.atomic_files import atomic_write
from shrink_sampler.experiments.report_rows import METRICS, ConditionTables, MetricRow, RangeRow
from shrink_sampler.experiments.run_files import decode_mask
from shrink_sampler.experiments.run_index import Arm, Condition, RunIndex
from shrink_sampler.experiments.suite import BenchSuite

__all__ = [
    "PAPER_TABLE_IV", "PCT_AXIS_CLIP",
    "plot_percent_differences", "plot_rejected_per_goal", "plot_range_rejected", "plot_range_solved",
    "plot_carved_fraction", "plot_world_carved",
]

#: The paper's averages (Table II/III) and Table IV goal averages, for the plots.
PAPER_TABLE_IV = (-14.3, -18.3, -24.4, -21.9, -19.6)

#: Upper limit of the % axes of the per-task plot; longer error bars run off the top.
PCT_AXIS_CLIP = 300.0


def _save_figure(figure, path: Path) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(figure)
    return atomic_write(path, lambda stream: figure.savefig(stream, format="png", dpi=110, bbox_inches="tight"))


def plot_percent_differences(suite: BenchSuite, paired: dict[str, list[MetricRow]], title: str, path: Path) -> Path:
    """Per task median % difference with its 95 % CI, Table II and III side by side, per metric."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(11, 9.5))
    axes = figure.subplots(3, 1, sharex=True)
    ids = [t.id for t in suite.tasks] + ["all"]
    x = np.arange(len(ids))
    styles = {"II": ("o", "tab:blue", -0.15, "Table II: mission 1"),
              "III": ("s", "tab:orange", 0.15, "Table III: missions averaged")}
    for ax, (metric, label, needs_solution) in zip(axes, METRICS):
        for table, rows in paired.items():
            marker, colour, offset, name = styles[table]
            by_task = {r.task: r for r in rows if r.metric == metric}
            for i, task_id in enumerate(ids):
                row = by_task[task_id]
                if needs_solution and row.mark:
                    ax.annotate(row.mark.replace(" DNF", "\nDNF"), (x[i] + offset, 0), fontsize=6, color=colour,
                                ha="center", va="bottom", rotation=90)
                    continue
                if row.summary.median is None:
                    continue
                low, high = row.summary.ci or (row.summary.median, row.summary.median)
                ax.errorbar(x[i] + offset, row.summary.median,
                            yerr=[[row.summary.median - low], [high - row.summary.median]],
                            fmt=marker, color=colour, capsize=3, markersize=5)
            ax.plot([], [], marker, color=colour, label=name)
        ax.axhline(0.0, color="0.4", linewidth=0.8)
        ax.axvline(len(ids) - 1.5, color="0.7", linewidth=0.8, linestyle=":")
        clipped = ax.get_ylim()[1] > PCT_AXIS_CLIP
        if clipped:
            # One run that found its path 17x later would otherwise squash every other task.
            ax.set_ylim(max(ax.get_ylim()[0], -105.0), PCT_AXIS_CLIP)
        ax.set_ylabel(f"{label}\n% difference" + (f"\n(clipped at +{PCT_AXIS_CLIP:.0f})" if clipped else ""))
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title(f"Shrinking vs uniform sampler ({title}): median % difference over seeds, 95 % bootstrap CI "
                      "(negative = shrinking better)", fontsize=10)
    axes[-1].set_xticks(x)
    labels = [f"{t.id}\n{t.rooms}r {t.goals}g" for t in suite.tasks] + ["pooled"]
    axes[-1].set_xticklabels(labels, fontsize=7)
    return _save_figure(figure, path)


def plot_rejected_per_goal(suite: BenchSuite, tables: ConditionTables, path: Path) -> Path:
    """Rejected-node % difference per successive goal: per task (thin) and pooled (with CI)."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8, 5))
    ax = figure.subplots()
    goals = max(t.goals for t in suite.tasks)
    per_goal = tables.per_goal
    for task in suite.tasks:
        ks = [k for k in range(1, task.goals + 1)
              if (task.id, k) in per_goal and per_goal[(task.id, k)].median is not None]
        if len(ks) > 1:
            ax.plot(ks, [per_goal[(task.id, k)].median for k in ks], color="0.75", linewidth=0.8)
    series = [(per_goal, "shrink vs uniform (pooled)")]
    series += [(table, f"{ceiling.label(suite)} vs uniform (pooled)")
               for ceiling, table in tables.per_goal_ceilings.items()]
    colours = ["tab:blue", "tab:green", "tab:red", "tab:purple", "tab:brown"]
    for i, (table, name) in enumerate(series):
        offset = 0.06 * (i - (len(series) - 1) / 2)
        ks = [k for k in range(1, goals + 1) if ("all", k) in table and table[("all", k)].median is not None]
        if not ks:
            continue
        medians = np.array([table[("all", k)].median for k in ks])
        cis = np.array([table[("all", k)].ci or (m, m) for k, m in zip(ks, medians)]).reshape(-1, 2)
        ax.errorbar(np.array(ks) + offset, medians, yerr=[medians - cis[:, 0], cis[:, 1] - medians], fmt="o-",
                    color=colours[i % len(colours)], capsize=4, label=name)
    ax.plot(range(1, len(PAPER_TABLE_IV) + 1), PAPER_TABLE_IV, "kx--", label="paper, Table IV task average")
    ax.plot([], [], color="0.75", linewidth=0.8, label="one task (median over seeds)")
    ax.axhline(0.0, color="0.4", linewidth=0.8)
    ax.set_xticks(range(1, goals + 1))
    ax.set_xlabel("goal (mission) index in the run")
    ax.set_ylabel("rejected nodes, % difference vs uniform")
    ax.set_title(f"Rejected nodes per successive goal ({tables.condition.label}; median, 95 % bootstrap CI)",
                 fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return _save_figure(figure, path)


def _range_axis(ax, rows: list[RangeRow]) -> None:
    ax.set_xscale("log")
    ticks = sorted({(r.range_used, r.condition.range_cell) for r in rows if r.range_used is not None})
    ax.set_xticks([t for t, _ in ticks])
    ax.set_xticklabels([f"{t:.3g}" + ("\n(OMPL default)" if cell == "default" else "") for t, cell in ticks])
    ax.minorticks_off()
    ax.set_xlabel("RRT* range (log scale)")
    ax.grid(alpha=0.3)


def plot_range_rejected(suite: BenchSuite, rows: list[RangeRow], path: Path) -> Path | None:
    """Rejected-node % difference vs uniform (pooled per-mission median, 95 % CI) against range."""
    from matplotlib.figure import Figure

    arms = list(dict.fromkeys(r.arm for r in rows if r.reduction is not None and r.reduction.median is not None))
    if not arms:
        return None
    figure = Figure(figsize=(8, 5))
    ax = figure.subplots()
    for i, arm in enumerate(arms):
        points = sorted((r.range_used, r.reduction) for r in rows
                        if r.arm == arm and r.range_used is not None and r.reduction.median is not None)
        xs = np.array([x for x, _ in points]) * 1.03 ** (i - (len(arms) - 1) / 2)  # dodge on a log axis
        medians = np.array([s.median for _, s in points])
        cis = np.array([s.ci or (s.median, s.median) for _, s in points]).reshape(-1, 2)
        ax.errorbar(xs, medians, yerr=[medians - cis[:, 0], cis[:, 1] - medians], fmt="o-", capsize=4,
                    label=arm.label(suite))
    ax.axhline(0.0, color="0.4", linewidth=0.8)
    _range_axis(ax, rows)
    ax.set_ylabel("rejected nodes, % difference vs uniform\n(per mission, pooled median)")
    ax.set_title("Rejected-node reduction against RRT*'s range (paired with uniform, 95 % bootstrap CI)",
                 fontsize=10)
    ax.legend(fontsize=8)
    return _save_figure(figure, path)


def plot_range_solved(suite: BenchSuite, rows: list[RangeRow], path: Path) -> Path | None:
    """Solved % of every arm (uniform included) against range."""
    from matplotlib.figure import Figure

    arms = list(dict.fromkeys(r.arm for r in rows))
    if not arms:
        return None
    figure = Figure(figsize=(8, 4.5))
    ax = figure.subplots()
    markers = "os^vDP*X"
    for i, arm in enumerate(arms):
        points = sorted((r.range_used, 100.0 * r.solved / r.missions) for r in rows
                        if r.arm == arm and r.range_used is not None and r.missions)
        dodge = 1.03 ** (i - (len(arms) - 1) / 2)  # equal rates would hide each other on a log axis
        ax.plot([x * dodge for x, _ in points], [y for _, y in points], marker=markers[i % len(markers)],
                label=arm.label(suite), color="black" if arm.sampler == "uniform" else None)
    ax.set_ylim(-3, 103)
    _range_axis(ax, rows)
    ax.set_ylabel("missions solved %")
    ax.set_title("Solved missions against RRT*'s range", fontsize=10)
    ax.legend(fontsize=8)
    return _save_figure(figure, path)


def plot_carved_fraction(index: RunIndex, condition: Condition, path: Path) -> Path | None:
    """Carved fraction of the base's (x, y) space against cumulative iterations, per task."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    suite = index.suite
    shrink, oracle = (Arm("shrink", suite.reported_carve, suite.motion_checks[0]),
                      Arm("oracle", suite.carves[0], suite.motion_checks[0]))
    figure = Figure(figsize=(9, 5))
    ax = figure.subplots()
    rooms = [t.rooms for t in suite.tasks]
    cmap = colormaps["viridis"]
    low, high = min(rooms), max(rooms)
    drawn = False
    for task in suite.tasks:
        colour = cmap((task.rooms - low) / max(high - low, 1))
        traces = []
        for seed in suite.seeds:
            missions = index.missions(condition, shrink, task, seed)
            if missions is None:
                continue
            xs, ys, offset = [], [], 0
            for m in missions:
                trace = np.asarray(m.get("carved_trace") or [[0, m.get("carved_fraction", 0.0)]], dtype=float)
                xs += list(trace[:, 0] + offset)
                ys += list(trace[:, 1])
                offset += int(m["iterations"])
            traces.append((np.array(xs), np.array(ys)))
        if not traces:
            continue
        drawn = True
        grid = np.linspace(0, max(t[0][-1] for t in traces), 200)
        median = np.median([np.interp(grid, xs, ys) for xs, ys in traces], axis=0)
        ax.plot(grid, median, color=colour, linewidth=1.2)
        if "oracle" in suite.samplers:
            levels = [m[0]["carved_fraction"] for seed in suite.seeds
                      if (m := index.missions(condition, oracle, task, seed))]
            if levels:
                ax.plot([grid[-1]], [np.median(levels)], marker="_", markersize=14, color=colour)
    if not drawn:
        return None
    ax.plot([], [], color="0.3", label="shrink: median over seeds, one line per task")
    ax.plot([], [], color="0.3", marker="_", markersize=14, linestyle="", label="oracle (known geometry), same task")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    figure.colorbar(ScalarMappable(Normalize(low, high), cmap), ax=ax, label="rooms")
    ax.set_xlabel("iterations since the first mission began (missions back to back)")
    ax.set_ylabel("carved fraction of the base's (x, y) space")
    ax.set_title(f"How fast the shrinking sampler carves the base's obstacle region ({condition.label})", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return _save_figure(figure, path)


def plot_world_carved(index: RunIndex, condition: Condition, path: Path) -> Path | None:
    """The largest task's world with the shrink run's carved region above the oracle's."""
    from matplotlib.figure import Figure

    from shrink_sampler.drawing.world_drawing import draw_world_top_down

    suite = index.suite
    shrink_arm, oracle_arm = (Arm("shrink", suite.reported_carve, suite.motion_checks[0]),
                              Arm("oracle", suite.carves[0], suite.motion_checks[0]))
    if "oracle" not in suite.samplers:
        return None
    for task in sorted(suite.tasks, key=lambda t: (-t.rooms, -t.goals)):
        for seed in suite.seeds:
            shrink = index.document(condition, shrink_arm, task, seed)
            oracle = next((d for s in suite.seeds if (d := index.document(condition, oracle_arm, task, s))), None)
            if shrink is None or oracle is None:
                continue
            world = task.build_world()
            configurations = np.asarray(shrink["configurations"])
            # One above the other: the world drawing puts its legend right of the floor.
            figure = Figure(figsize=(12, 9.5))
            axes = figure.subplots(2, 1)
            missions = f"{task.goals} mission{'s' if task.goals > 1 else ''}"
            learned = f"learned by the shrinking sampler (seed {seed}, after {missions})"
            known = "oracle: the base's whole obstacle region, from the geometry"
            for ax, document, label in ((axes[0], shrink, learned), (axes[1], oracle, known)):
                mask = decode_mask(document["carved_mask"])
                fraction = document["missions"][-1]["carved_fraction"]
                draw_world_top_down(world, start=configurations[0], goals=list(configurations[1:]),
                                    carved={"mask": mask, "label": f"carved ({100 * fraction:.1f} % of x-y)"},
                                    title=f"{task.id}, {task.rooms} rooms: {label}", ax=ax)
            return _save_figure(figure, path)
    return None
