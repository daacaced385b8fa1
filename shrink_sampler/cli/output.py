"""What the commands print and draw: mission tables, the demo's summary, the run pictures."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.planning.missions import mission_number

TABLE_COLUMNS = (
    ("mission", "mission", None),
    ("sampler", "sampler", "{}"),
    ("solved", "solved", "{}"),
    ("first", "first_solution_iteration", "{}"),
    ("rejected", "rejected_nodes", "{}"),
    ("length", "path_length", "{:.3f}"),
    ("iters", "iterations", "{:d}"),
    ("rewires", "rewires", "{:d}"),
    ("checks", "collision_checks", "{:d}"),
    ("base/arm hits", None, None),
    ("carved", "carved_fraction", "{:.3f}"),
    ("time s", "planning_time_s", "{:.2f}"),
)


def mission_table(rows: Sequence[dict[str, Any]]) -> str:
    """Fixed-width text table of mission dicts (as produced by ``MissionResult.to_dict``).

    Missions are numbered from 1 (``mission_number``), as in the pictures and progress lines.
    """
    header = [name for name, _, _ in TABLE_COLUMNS]
    lines = []
    for row in rows:
        cells = []
        for _, key, fmt in TABLE_COLUMNS:
            if key is None:
                cells.append(f"{row['base_collisions']}/{row['arm_collisions']}")
                continue
            if key == "mission":
                cells.append(str(mission_number(row["mission"])))
                continue
            value = row.get(key)
            cells.append("-" if value is None else fmt.format(value))
        lines.append(cells)
    widths = [max(len(h), *(len(r[i]) for r in lines)) if lines else len(h) for i, h in enumerate(header)]
    out = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in lines]
    return "\n".join(out)


def carved_overlay(strategy, resolution: int = 400) -> dict[str, Any]:
    """The carved base region as ``draw_world_top_down(carved=...)`` wants it.

    ``resolution`` cells along the floor's longer side, so that the mask stays small on any floor.
    """
    xmin, xmax, ymin, ymax = strategy.world.bounds
    along_x = max(1, int(resolution * min(1.0, (xmax - xmin) / (ymax - ymin))))
    return {"mask": strategy.carved_base_mask(along_x),
            "label": f"carved base region ({strategy.options.carve})"}


def picture_files(out: Path, stem: str) -> list[Path]:
    """What :func:`write_pictures` writes for one run: top-down drawing and pybullet render."""
    return [out / f"{stem}_top.png", out / f"{stem}_render.png"]


def mission_route(index: int) -> str:
    """Where mission ``index`` (0-based) goes, in the goals' names of the pictures."""
    number = mission_number(index)
    return f"{'start' if number == 1 else f'G{number - 1}'} to G{number}"


def write_pictures(world, document: dict[str, Any], out: Path, stem: str, strategy=None) -> list[Path]:
    from shrink_sampler.drawing.scene_render import save_run_render
    from shrink_sampler.drawing.world_drawing import save_world_figure

    top, render = picture_files(out, stem)
    configurations = np.asarray(document["configurations"])
    missions = document["missions"]
    paths = [np.asarray(m["path"], float).reshape(-1, 7) if m["solved"] else None for m in missions]
    labels = [f"mission {mission_number(m['mission'])}: {mission_route(m['mission'])}" for m in missions]
    solved = sum(m["solved"] for m in missions)
    summary = f"world seed {document['seed']}, {len(missions)} missions, {solved} solved"
    save_world_figure(world, top, base_traces=paths, trace_labels=labels, start=configurations[0, :2],
                      goals=configurations[1:, :2], title=f"{stem} sampler: {summary}",
                      carved=carved_overlay(strategy) if strategy is not None else None)
    captions = ["start"] + [f"G{mission_number(m['mission'])}: end of mission {mission_number(m['mission'])} "
                            f"({'solved' if m['solved'] else 'not solved'})" for m in missions]
    save_run_render(world, render, configurations, paths, labels=captions,
                    title=f"{stem} sampler: {summary}; planned base paths with arm poses along them")
    return [top, render]


def film_mission(runs: Sequence[tuple[str, dict[str, Any]]]) -> tuple[str, dict[str, Any], dict[str, Any]] | None:
    """The mission the demo films: the first solved one of the shrinking sampler, else of uniform."""
    for stem, document in reversed(runs):
        for mission in document["missions"]:
            if mission["solved"] and len(mission["path"]) >= 2:
                return stem, document, mission
    return None


def demo_summary(uniform: list[dict], shrink: list[dict]) -> str:
    def total(rows, key):
        return sum(r[key] for r in rows if r[key] is not None)

    ru, rs = total(uniform, "rejected_nodes"), total(shrink, "rejected_nodes")
    tu, ts = total(uniform, "planning_time_s"), total(shrink, "planning_time_s")
    change = f"{100.0 * (rs - ru) / ru:+.1f} %" if ru else "n/a"
    return (f"rejected nodes: uniform {ru}, shrink {rs} ({change}); "
            f"planning time: uniform {tu:.1f} s, shrink {ts:.1f} s ({ts / tu if tu else float('nan'):.2f}x)")
