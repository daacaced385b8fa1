"""Command line: ``shrink-sampler world | plan | demo | bench``.

Bad arguments exit with code 2 and a message that names what was wrong; progress goes to
stderr so that ``--json`` output on stdout stays one clean document.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.carving.base_carving import CARVE_MODES
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import SAMPLERS, RunResult, RunSpec, TaskSpec, execute_run, make_world

EXIT_USAGE = 2

#: Run seed of ``plan`` and ``demo``: ``plan --seed S`` is the bench's run (world seed S, run seed 0).
PLAN_RUN_SEED = 0

TABLE_COLUMNS = (
    ("mission", "mission", "{:d}"),
    ("sampler", "sampler", "{}"),
    ("solved", "solved", "{}"),
    ("first", "first_solution_iteration", "{}"),
    ("rejected", "rejected_nodes", "{}"),
    ("length", "path_length", "{:.3f}"),
    ("iters", "iterations", "{:d}"),
    ("checks", "collision_checks", "{:d}"),
    ("base/arm hits", None, None),
    ("carved", "carved_fraction", "{:.3f}"),
    ("time s", "planning_time_s", "{:.2f}"),
)


class UsageError(ValueError):
    """A bad command-line value: reported with exit code 2."""


def _progress(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive whole number, got {value}")
    return value


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def mission_table(rows: Sequence[dict[str, Any]]) -> str:
    """Fixed-width text table of mission dicts (as produced by ``MissionResult.to_dict``)."""
    header = [name for name, _, _ in TABLE_COLUMNS]
    lines = []
    for row in rows:
        cells = []
        for name, key, fmt in TABLE_COLUMNS:
            if key is None:
                cells.append(f"{row['base_collisions']}/{row['arm_collisions']}")
                continue
            value = row.get(key)
            cells.append("-" if value is None else fmt.format(value))
        lines.append(cells)
    widths = [max(len(h), *(len(r[i]) for r in lines)) if lines else len(h) for i, h in enumerate(header)]
    out = ["  ".join(h.rjust(w) for h, w in zip(header, widths))]
    out += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in lines]
    return "\n".join(out)


def _add_world_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=_int, required=True, help="seed of the world and the missions")
    parser.add_argument("--rooms", type=_int, default=6, help="number of rooms (default 6)")
    parser.add_argument("--width", type=_positive_float, default=10.0, help="floor size along x in m")
    parser.add_argument("--length", type=_positive_float, default=6.0, help="floor size along y in m")


def _add_plan_arguments(parser: argparse.ArgumentParser, *, demo: bool = False) -> None:
    parser.add_argument("--goals", type=_positive_int, default=3, help="successive goals (default 3)")
    parser.add_argument("--iterations", type=_positive_int, default=1000,
                        help="RRT* iterations per mission (default 1000)")
    parser.add_argument("--time-limit", type=_positive_float, default=120.0,
                        help="wall-time cap per mission in s (default 120)")
    parser.add_argument("--planner", choices=("RRTstar", "RRT"), default="RRTstar")
    parser.add_argument("--range", type=_positive_float, default=PlannerOptions.max_distance, dest="max_distance",
                        help=f"RRT* range in OMPL's metric (default {PlannerOptions.max_distance})")
    parser.add_argument("--carve", choices=CARVE_MODES, default="contact",
                        help="what a collision removes: contact (the paper's, default) or obstacle for the "
                             "base; arm: the base by contact and the arm links' collisions too")
    parser.add_argument("--out", type=Path, default=Path("out/demo") if demo else None,
                        help="folder for pictures (created)")
    if not demo:
        parser.add_argument("--sampler", choices=SAMPLERS, default="uniform")
        parser.add_argument("--json", action="store_true", help="print one JSON document on stdout")
        parser.add_argument("--save-tree", type=Path, help="save the learned sample space here")
        parser.add_argument("--load-tree", type=Path, help="start from a sample space saved by --save-tree")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="shrink-sampler", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)

    world = commands.add_parser("world", help="generate a world and draw it")
    _add_world_arguments(world)
    world.add_argument("--out", type=Path, required=True, help="top-down PNG to write")
    world.add_argument("--json", type=Path, dest="json_path", help="also write the world as JSON")
    world.add_argument("--render", type=Path, help="also write a pybullet render (PNG)")

    plan = commands.add_parser("plan", help="plan successive missions in one world")
    _add_world_arguments(plan)
    _add_plan_arguments(plan)

    demo = commands.add_parser("demo", help="compare uniform and shrinking samplers on one world")
    demo.add_argument("--seed", type=_int, default=41)
    demo.add_argument("--rooms", type=_int, default=6)
    demo.add_argument("--width", type=_positive_float, default=10.0)
    demo.add_argument("--length", type=_positive_float, default=6.0)
    _add_plan_arguments(demo, demo=True)

    bench = commands.add_parser("bench", help="run (or resume) a paired benchmark suite and report it")
    bench.add_argument("--suite", type=Path, default=Path("scenarios/bench_suite.json"), help="suite JSON")
    bench.add_argument("--out", type=Path, default=Path("out/bench"), help="runs, tables, plots and logs")
    bench.add_argument("--workers", type=_positive_int, default=1, help="parallel worker processes")
    bench.add_argument("--carve", choices=CARVE_MODES, help="override the suite's carve rule")
    bench.add_argument("--docs", type=Path, help="also write results.md and images into this folder")
    bench.add_argument("--report-only", action="store_true", help="build the report from finished runs only")
    return parser


def command_world(args) -> int:
    from shrink_sampler.drawing.world_drawing import save_world_figure

    world = make_world(args.seed, args.rooms, args.width, args.length)
    save_world_figure(world, args.out, title=f"world seed {args.seed}, {args.rooms} rooms")
    print(f"wrote {args.out}")
    if args.json_path is not None:
        world.save(args.json_path)
        print(f"wrote {args.json_path}")
    if args.render is not None:
        from shrink_sampler.drawing.scene_render import save_world_render

        start = np.zeros(7)
        start[:2] = world.room_points[0]
        save_world_render(world, args.render, [start])
        print(f"wrote {args.render}")
    return 0


def plan_run_spec(args: argparse.Namespace, sampler: str) -> RunSpec:
    """The run ``plan`` and ``demo`` make: the bench's run (world seed ``--seed``, run seed 0)."""
    task = TaskSpec(f"world{args.seed}", args.rooms, args.goals, args.seed, args.width, args.length)
    return RunSpec(task, PLAN_RUN_SEED, sampler, args.iterations, args.time_limit, args.carve,
                   planner=args.planner, max_distance=args.max_distance)


def plan_document(result: RunResult) -> dict[str, Any]:
    """The JSON document of ``plan``: world, run and every mission with its path."""
    spec = result.spec
    return {
        "world": result.world.to_dict(),
        "sampler": spec.sampler,
        "seed": spec.task.world_seed,
        "iterations": spec.iterations,
        "configurations": np.asarray(result.configurations).tolist(),
        "missions": [m.to_dict() for m in result.missions],
        "spec": spec.to_dict(),
    }


def carved_overlay(strategy, resolution: int = 400) -> dict[str, Any]:
    """The carved base region as ``draw_world_top_down(carved=...)`` wants it."""
    return {"mask": strategy.carved_base_mask(resolution),
            "label": f"carved base region ({strategy.options.carve})"}


def _write_pictures(world, document: dict[str, Any], out: Path, stem: str, strategy=None) -> list[Path]:
    from shrink_sampler.drawing.scene_render import save_world_render
    from shrink_sampler.drawing.world_drawing import save_world_figure

    out.mkdir(parents=True, exist_ok=True)
    configurations = np.asarray(document["configurations"])
    traces = [np.asarray(m["path"], float).reshape(-1, 7)[:, :2] for m in document["missions"] if m["solved"]]
    top = out / f"{stem}_top.png"
    save_world_figure(world, top, base_traces=traces, start=configurations[0, :2],
                      goals=configurations[1:, :2], title=f"{stem}: world seed {document['seed']}",
                      carved=carved_overlay(strategy) if strategy is not None else None)
    render = out / f"{stem}_render.png"
    save_world_render(world, render, list(configurations))
    return [top, render]


def command_plan(args) -> int:
    spec = plan_run_spec(args, args.sampler)
    if args.save_tree is not None and spec.sampler == "uniform":
        raise UsageError("--save-tree needs --sampler shrink or oracle: the uniform sampler learns no sample space")
    result = execute_run(spec, tree=args.load_tree, progress=_progress)
    if args.save_tree is not None:
        result.strategy.save_tree(args.save_tree)
    document = plan_document(result)
    pictures = []
    if args.out is not None:
        pictures = _write_pictures(result.world, document, args.out, args.sampler, result.strategy)
        atomic_write_text(args.out / f"{args.sampler}_missions.json", json.dumps(document, indent=1))
    if args.json:
        json.dump(document, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(mission_table(document["missions"]))
        for path in pictures:
            print(f"wrote {path}")
    return 0


def command_demo(args) -> int:
    began = time.perf_counter()
    _progress(f"demo: world seed {args.seed} (run seed {PLAN_RUN_SEED}), {args.rooms} rooms, {args.goals} goals, "
              f"{args.iterations} iterations per mission, samplers uniform and shrink ({args.carve})")
    # Both runs of one task and seed: same world, start, goals and OMPL seed, a paired sample.
    uniform_run = execute_run(plan_run_spec(args, "uniform"), progress=_progress)
    shrink_run = execute_run(plan_run_spec(args, "shrink"), progress=_progress)
    uniform, shrink = plan_document(uniform_run), plan_document(shrink_run)
    rows = uniform["missions"] + shrink["missions"]
    rows.sort(key=lambda r: (r["mission"], r["sampler"] != "uniform"))
    print(mission_table(rows))
    print(_demo_summary(uniform["missions"], shrink["missions"]))
    out: Path = args.out
    pictures = (_write_pictures(uniform_run.world, uniform, out, "uniform")
                + _write_pictures(shrink_run.world, shrink, out, "shrink", shrink_run.strategy))
    atomic_write_text(out / "demo.json", json.dumps({"uniform": uniform, "shrink": shrink}, indent=1))
    print(f"pictures and demo.json in {out.resolve()}: " + ", ".join(p.name for p in pictures))
    print(f"demo took {time.perf_counter() - began:.0f} s")
    return 0


def _demo_summary(uniform: list[dict], shrink: list[dict]) -> str:
    def total(rows, key):
        return sum(r[key] for r in rows if r[key] is not None)

    ru, rs = total(uniform, "rejected_nodes"), total(shrink, "rejected_nodes")
    tu, ts = total(uniform, "planning_time_s"), total(shrink, "planning_time_s")
    change = f"{100.0 * (rs - ru) / ru:+.1f} %" if ru else "n/a"
    return (f"rejected nodes: uniform {ru}, shrink {rs} ({change}); "
            f"planning time: uniform {tu:.1f} s, shrink {ts:.1f} s ({ts / tu if tu else float('nan'):.2f}x)")


def command_bench(args) -> int:
    from shrink_sampler.experiments.runner import command_bench as run_bench

    return run_bench(args)


COMMANDS = {"world": command_world, "plan": command_plan, "demo": command_demo, "bench": command_bench}


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except (ValueError, OSError) as error:
        # OSError: a file named on the command line that cannot be read or written.
        print(f"shrink-sampler {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
