"""Command line: ``shrink-sampler world | plan | demo | scenario | bench``.

Bad arguments exit with code 2 and a message that names what was wrong, before any long work:
every output path is checked first, and options that would be ignored are refused. Progress
goes to stderr so that ``--json`` output on stdout stays one clean document.

Ctrl-C (SIGINT) or SIGTERM ends ``plan`` and ``demo`` with exit code 130 or 143 (128 + the
signal's number) and one line on stderr saying what was kept. During planning the signal only
asks the planner to stop: OMPL's termination condition, Python code run at every RRT*
iteration, sees the request, so the current mission ends within an iteration; the missions
finished before it are printed (with ``--json``, as the plan document with an
``"interrupted"`` field) and the tree learned so far is saved when ``--save-tree`` was given.
A signal outside planning, or a second one, ends the command at once (``world`` and
``scenario`` too). Anything that is neither the user's mistake nor a signal is a bug: a line
saying so, the traceback, exit code 1 (:mod:`shrink_sampler.cli.errors`).
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import sys
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.atomic_files import (
    atomic_write_text,
    check_writable,
    check_writable_folder,
    is_special_file,
)
from shrink_sampler.carving.base_carving import CARVE_MODES
from shrink_sampler.carving.carve_rules import carve_rule_names
from shrink_sampler.carving.knowledge import ShrinkingSamplingOptions
from shrink_sampler.cli.errors import (
    BUG_HEADER,
    EXIT_BUG,
    EXIT_USAGE,
    is_users_error,
    removed_if_left_empty,
)
from shrink_sampler.cli.output import (
    demo_summary,
    film_mission,
    mission_route,
    mission_table,
    picture_files,
    write_pictures,
)
from shrink_sampler.cli.probes import add_probes_option, probes_document, probes_line, refuse_probes_that_do_not_apply
from shrink_sampler.cli.signals import Interruption, SignalStop, interrupted_line
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.planning.missions import mission_number
from shrink_sampler.planning.planner_options import MOTION_CHECKS, PLANNERS, RECOMMENDED_PLANNER, PlannerOptions
from shrink_sampler.planning.runs import (
    LEARNING_SAMPLERS,
    SAMPLERS,
    TREE_SAMPLERS,
    RunResult,
    RunSpec,
    TaskSpec,
    execute_run,
    make_world,
)
from shrink_sampler.planning.world_changes import ON_CHANGE_MODES
from shrink_sampler.scenarios import SCENARIOS
from shrink_sampler.world.changes import load_changes
from shrink_sampler.world.voronoi_rooms import MAX_SEED, GenerationStopped

#: What OMPL's default range is, for ``--help`` (a test checks the number against OMPL).
OMPL_DEFAULT_RANGE_HELP = "0.2 x the state space's maximum extent, 4.36 on the default 10 x 6 m floor"

MOTION_CHECKS_HELP = ("discrete = OMPL's, every state at the resolution; certified = stretches proven free by "
                      "clearance")
MOTION_CHECK_HELP = f"how motions are checked (default {PlannerOptions.motion_check}): {MOTION_CHECKS_HELP}"

#: Run seed of ``plan`` and ``demo``: ``plan --seed S`` is the bench's run (world seed S, run seed 0).
PLAN_RUN_SEED = 0

DESCRIPTION = ("shrink-sampler: OMPL's RRT* on a sample space that shrinks as the planner learns from its "
               "collisions. Commands: world, plan, demo, scenario, bench; 'shrink-sampler COMMAND --help' for each.")


class HelpFormatter(argparse.HelpFormatter):
    """Shows each option's default after its help, unless the help already says what it is."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (not action.option_strings or "default" in text or action.default in (None, False, argparse.SUPPRESS)
                or action.required):
            return text
        return text + " (default: %(default)s)"


class UsageError(ConfigurationError):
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


def _rooms(text: str) -> int:
    value = _int(text)
    if value < 2:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 2 (a world has at least two rooms), got {value}")
    return value


def _seed(text: str) -> int:
    value = _int(text)
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"expected a whole number in [0, 2**63 - 1], got {value}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text}")
    return value


def _add_world_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seed", type=_seed, required=True, help="seed of the world and the missions")
    parser.add_argument("--rooms", type=_rooms, default=6, help="number of rooms")
    parser.add_argument("--width", type=_positive_float, default=10.0, help="floor size along x in m")
    parser.add_argument("--length", type=_positive_float, default=6.0, help="floor size along y in m")


def _add_plan_arguments(parser: argparse.ArgumentParser, *, demo: bool = False) -> None:
    parser.add_argument("--goals", type=_positive_int, default=3, help="successive goals")
    parser.add_argument("--iterations", type=_positive_int, default=None,
                        help=f"RRT* iterations per mission (default {PlannerOptions.iterations}; none when only "
                             "--time-budget is given)")
    parser.add_argument("--time-budget", type=_positive_float, default=None, dest="time_budget", metavar="S",
                        help="CPU seconds per mission (process time of the planner); with --iterations too, "
                             "whichever ends first. Not with the oracle samplers: they run on iteration budgets only "
                             "(default: none, the iterations end each mission)")
    parser.add_argument("--time-limit", type=_positive_float, default=120.0,
                        help="wall-time cap per mission in s")
    parser.add_argument("--planner", choices=PLANNERS, default=PlannerOptions.planner,
                        help="OMPL planner of every mission; LazyPRMstar and PRMstar keep their roadmap across the "
                             "missions; InformedRRTstar and BITstar sample their informed sets by rejection from the sampler")
    parser.add_argument("--first-solution", action="store_true", dest="first_solution",
                        help="end every mission at its first solution (the budgets still cap it; default: off)")
    parser.add_argument("--range", type=_positive_float, default=PlannerOptions.max_distance, dest="max_distance",
                        help=f"RRT* range in OMPL's metric (default OMPL's own: {OMPL_DEFAULT_RANGE_HELP})")
    parser.add_argument("--motion-check", choices=MOTION_CHECKS, default=PlannerOptions.motion_check,
                        dest="motion_check",
                        help=MOTION_CHECK_HELP)
    # No default here, so that a --carve the uniform sampler would ignore can be refused.
    # Choices read from the rule table when the parser is built: rules registered from user code count.
    parser.add_argument("--carve", choices=carve_rule_names(),
                        help=f"what a collision removes (default {ShrinkingSamplingOptions.carve}): contact (the "
                             "paper's) or obstacle for the base; arm: the base by obstacle, and every configuration "
                             "that certainly puts an arm link into a box a collision revealed. Not for the uniform "
                             "sampler")
    parser.add_argument("--experience-share", type=float, default=ShrinkingSamplingOptions.experience_share,
                        dest="experience_share", metavar="S",
                        help="share in [0, 1) of the draws made near the states of earlier missions' solutions, the "
                             "rest uniform over what is left (default 0: off). For the samplers that carve")
    parser.add_argument("--out", type=Path, default=Path("out/demo") if demo else None,
                        help="folder (created) for the pictures, demo.json and the film" if demo else
                        "folder (created) for the pictures and SAMPLER_missions.json, the plan document with every "
                        "path (default: none, nothing written)")
    if not demo:
        parser.add_argument("--sampler", choices=SAMPLERS, default="uniform", help="how RRT* draws its samples")
        parser.add_argument("--json", action="store_true",
                            help="print one JSON document on stdout instead of the table (default: the table)")
        parser.add_argument("--save-tree", type=Path,
                            help=f"save the learned sample space here (--sampler {'|'.join(LEARNING_SAMPLERS)}; "
                                 "default: not saved)")
        parser.add_argument("--load-tree", type=Path,
                            help=f"start from a sample space saved by --save-tree (--sampler "
                                 f"{'|'.join(LEARNING_SAMPLERS)}; default: an empty one)")
        parser.add_argument("--changes", type=Path,
                            help="a changes file (docs/worlds.md): the world edits applied before missions; "
                                 "--load-tree then also takes a tree saved in one of its stages (default: the "
                                 "world stays)")
        add_probes_option(parser)
        parser.add_argument("--on-change", choices=ON_CHANGE_MODES, default="follow",
                            help="at a change the knowledge follows the edits, or forgets everything learnt "
                                 "(default: follow)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="shrink-sampler", description=DESCRIPTION, formatter_class=HelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    command = functools.partial(commands.add_parser, formatter_class=HelpFormatter)

    world = command("world", help="generate a world and draw it")
    _add_world_arguments(world)
    world.add_argument("--out", type=Path, required=True, help="top-down PNG to write")
    world.add_argument("--json", type=Path, dest="json_path", help="also write the world as JSON (default: not written)")
    world.add_argument("--render", type=Path, help="also write a pybullet render, PNG (default: not written)")

    plan = command("plan", help="plan successive missions in one world")
    _add_world_arguments(plan)
    _add_plan_arguments(plan)

    demo = command("demo", help="compare uniform and shrinking samplers on one world")
    demo.add_argument("--seed", type=_seed, default=41, help="seed of the world and the missions")
    demo.add_argument("--rooms", type=_rooms, default=6, help="number of rooms")
    demo.add_argument("--width", type=_positive_float, default=10.0, help="floor size along x in m")
    demo.add_argument("--length", type=_positive_float, default=6.0, help="floor size along y in m")
    _add_plan_arguments(demo, demo=True)

    scenario = command("scenario", help="run a ready-made problem of the drop-in API and print its numbers")
    scenario.add_argument("name", choices=sorted(SCENARIOS), metavar="NAME",
                          help=f"one of {', '.join(sorted(SCENARIOS))} (see scenarios/*.md)")
    scenario.add_argument("--sampler", choices=("uniform", "shrink"), default="uniform",
                          help="OMPL's uniform sampler or the shrinking one")
    scenario.add_argument("--goals", type=_positive_int, default=3, help="successive goals")
    scenario.add_argument("--seed", type=_seed, help="seed of the scenario's world and missions (its own default)")
    scenario.add_argument("--motion-check", choices=MOTION_CHECKS, dest="motion_check",
                          help=f"how motions are checked: {MOTION_CHECKS_HELP} (default: the scenario's own, "
                               f"{PlannerOptions.motion_check} for rooms, discrete for arm-shelf, where it was "
                               "measured no faster, and point-2d, which has no pybullet scene)")
    scenario.add_argument("--json", action="store_true",
                          help="print one JSON document on stdout instead of the table (default: the table)")
    scenario.add_argument("--changing", action="store_true",
                          help="rooms only: the world changes between missions (a gate closes, another opens, a "
                               "door moves into a doorway used before; default: off)")
    scenario.add_argument("--on-change", choices=ON_CHANGE_MODES, dest="on_change",
                          help="rooms --changing: the knowledge follows the edits or forgets everything "
                               "(default: follow)")

    bench = command("bench", help="run (or resume) a paired benchmark suite and report it")
    bench.add_argument("--suite", type=Path, default=Path("scenarios/bench_suite.json"), help="suite JSON")
    bench.add_argument("--out", type=Path, default=Path("out/bench"),
                       help="folder of the runs, tables, plots and logs (one bench at a time: it holds a lock file)")
    bench.add_argument("--workers", type=_positive_int, default=1,
                       help="1: runs in this process; N: a local Dask cluster of N worker processes")
    bench.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the workers of a running Dask scheduler, e.g. tcp://host:8786 (default: none)")
    bench.add_argument("--carve", choices=CARVE_MODES, help="override the suite's carve rule (default: the suite's)")
    bench.add_argument("--docs", type=Path, help="also write results.md and images into this folder (default: not "
                                                 "written; refused with --report-only when no run is finished)")
    bench.add_argument("--report-only", action="store_true",
                       help="build the report from finished runs only (default: run what is missing first)")
    return parser


def _check_output_files(files: Sequence[tuple[Path | None, str]]) -> None:
    """Refuse, before any work, output files that could not be written (their folders are made).

    ``files`` pairs each path (None: not asked for) with the option that named it.
    """
    for path, option in files:
        if path is not None:
            check_writable(path, f"{option} file")


def _check_output_folder(folder: Path, files: Sequence[Path]) -> None:
    """Make ``--out`` (if needed) and refuse it, or a file in it, that could not be written."""
    check_writable_folder(folder, "--out folder")
    _check_output_files([(path, "--out") for path in files])


def _check_png_name(path: Path | None, option: str) -> None:
    """Refuse a picture path whose extension says another format (a device or FIFO takes any name)."""
    if path is not None and path.suffix.lower() != ".png" and not is_special_file(path):
        raise UsageError(f"{option} {path}: the picture is PNG data, so the file name must end in .png")


def _world_progress(attempt: int, max_attempts: int) -> None:
    if attempt % 10 == 0:
        _progress(f"world: {attempt} of at most {max_attempts} draws gave no valid world; drawing again")


def command_world(args) -> int:
    from shrink_sampler.drawing.world_drawing import save_world_figure

    _check_png_name(args.out, "--out")
    _check_png_name(args.render, "--render")
    _check_output_files([(args.out, "--out"), (args.json_path, "--json"), (args.render, "--render")])
    with SignalStop() as stop, stop.deferred():
        try:
            world = make_world(args.seed, args.rooms, args.width, args.length, should_stop=stop,
                               progress=_world_progress)
        except GenerationStopped:
            print(interrupted_line("world", stop.signal_name, " while generating the world", []), file=sys.stderr)
            return stop.exit_code
        stop.expect_poll()  # writing the pictures does not poll: a signal ends it at once
        save_world_figure(world, args.out, title=f"world seed {args.seed}, {args.rooms} rooms")
        print(f"wrote {args.out}")
        stop.kept.append(str(args.out))
        if args.json_path is not None:
            world.save(args.json_path)
            print(f"wrote {args.json_path}")
            stop.kept.append(str(args.json_path))
        if args.render is not None:
            from shrink_sampler.drawing.scene_render import save_run_render

            start = np.zeros(7)
            start[:2] = world.room_points[0]
            save_run_render(world, args.render, [start], labels=["the robot at room 0"],
                            title=f"world seed {args.seed}, {args.rooms} rooms")
            print(f"wrote {args.render}")
    return 0


def plan_run_spec(args: argparse.Namespace, sampler: str) -> RunSpec:
    """The run ``plan`` and ``demo`` make: the bench's run (world seed ``--seed``, run seed 0).

    Raises
    ------
    UsageError
        When the options make no valid run: the spec only validates them, so its refusal is the user's.
    """
    carve = args.carve if args.carve is not None else ShrinkingSamplingOptions.carve
    try:
        task = TaskSpec(f"world{args.seed}", args.rooms, args.goals, args.seed, args.width, args.length)
        changes = None
        if getattr(args, "changes", None) is not None:  # plan only; checked against the world up front
            changes = load_changes(args.changes, task.build_world())
        elif getattr(args, "on_change", "follow") != "follow":
            raise UsageError(f"--on-change {args.on_change} needs --changes (without, the world never changes)")
        return RunSpec(task, PLAN_RUN_SEED, sampler, plan_iterations(args), args.time_limit, carve,
                       planner=args.planner, max_distance=args.max_distance, time_budget_s=args.time_budget,
                       motion_check=args.motion_check, stop_at_first_solution=args.first_solution,
                       experience_share=args.experience_share,
                       changes=changes, on_change=getattr(args, "on_change", "follow") if changes else "follow")
    except OSError as error:
        raise UsageError(f"--changes {args.changes}: {error.strerror or error}") from None
    except ValueError as error:
        raise UsageError(str(error)) from None


def plan_iterations(args: argparse.Namespace) -> int | None:
    """``--iterations``, else 1000, except that ``--time-budget`` alone means no iteration budget
    (an equal-time run is ended by its clock only)."""
    if args.iterations is not None:
        return args.iterations
    return None if args.time_budget is not None else PlannerOptions.iterations


def _refuse_options_that_do_not_apply(args: argparse.Namespace) -> None:
    """``--carve``, ``--save-tree`` and ``--load-tree`` with a sampler that would ignore them."""
    if args.carve is not None and args.sampler == "uniform":
        carving = [name for name in SAMPLERS if name != "uniform"]
        raise UsageError(f"--carve applies to --sampler {'|'.join(carving)}: the uniform sampler carves nothing")
    if args.experience_share != ShrinkingSamplingOptions.experience_share and args.sampler not in LEARNING_SAMPLERS:
        raise UsageError(f"--experience-share applies to --sampler {'|'.join(LEARNING_SAMPLERS)}: the "
                         f"{args.sampler} sampler draws nothing from experience")
    for option, path in (("--save-tree", args.save_tree), ("--load-tree", args.load_tree)):
        if path is not None and args.sampler not in LEARNING_SAMPLERS:
            raise UsageError(f"{option} needs --sampler {'|'.join(LEARNING_SAMPLERS)}: the {args.sampler} sampler "
                             "learns nothing from its collisions, so it has no sample space to save or load")
    if (why := refuse_probes_that_do_not_apply(args, LEARNING_SAMPLERS)) is not None:
        raise UsageError(why)
    if args.load_tree is not None and not args.load_tree.is_file():
        state = "is not a file" if args.load_tree.exists() else "does not exist"
        raise UsageError(f"--load-tree {args.load_tree} {state}")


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


def _print_missions(document: dict[str, Any], as_json: bool) -> None:
    if as_json:
        json.dump(document, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(mission_table(document["missions"]))
    sys.stdout.flush()


def _missions_kept(finished: int, of: int) -> str:
    return f"{finished} of {of} missions (printed)" if finished else f"none of {of} missions"


def command_plan(args) -> int:
    spec = plan_run_spec(args, args.sampler)
    _refuse_options_that_do_not_apply(args)
    pictures = picture_files(args.out, args.sampler) if args.out is not None else []
    document_file = args.out / f"{args.sampler}_missions.json" if args.out is not None else None
    if args.out is not None:
        _check_output_folder(args.out, [*pictures, document_file])
    _check_output_files([(args.save_tree, "--save-tree")])
    _progress(f"plan: world seed {args.seed}, {args.rooms} rooms, {args.goals} goal{'s' * (args.goals != 1)}, "
              f"sampler {args.sampler}")
    with SignalStop() as stop:
        with stop.deferred():
            result = execute_run(spec, tree=args.load_tree, progress=_progress, stop_requested=stop)
            stop.kept.append(_missions_kept(len(result.missions), spec.task.goals))
            if args.save_tree is not None:
                result.strategy.save_tree(args.save_tree)
                stop.kept.append(f"the tree learned so far in {args.save_tree}")
            document = plan_document(result)
            if stop.signal_number is not None:
                document["interrupted"] = stop.signal_name
            elif args.probes:
                document["probes"] = probes_document(result, args.probes, args.seed)
                _progress(probes_line(document["probes"]))
            _print_missions(document, args.json)
        if stop.signal_number is not None:
            where = f" during mission {mission_number(len(result.missions))} of {spec.task.goals}" \
                if len(result.missions) < spec.task.goals else ""
            if args.out is not None:
                stop.kept.append("no pictures written")
            print(interrupted_line("plan", stop.signal_name, where, stop.kept), file=sys.stderr)
            return stop.exit_code
        if args.out is not None:
            write_pictures(result.world, document, args.out, args.sampler,
                            result.strategy if spec.sampler in TREE_SAMPLERS else None)
            atomic_write_text(document_file, json.dumps(document, indent=1))
            if not args.json:
                for path in pictures:
                    print(f"wrote {path}")
    return 0


def _demo_files(out: Path) -> list[Path]:
    """Everything ``demo`` writes into ``--out``."""
    return [*picture_files(out, "uniform"), *picture_files(out, "shrink"), out / "demo.json",
            out / "demo_path.gif"]


def command_demo(args) -> int:
    from shrink_sampler.drawing.world_drawing import mission_colour

    began = time.perf_counter()
    files = _demo_files(args.out)
    carve = plan_run_spec(args, "shrink").carve  # refuses bad options before the folder is made
    _check_output_folder(args.out, files)
    _progress(f"demo: world seed {args.seed} (run seed {PLAN_RUN_SEED}), {args.rooms} rooms, {args.goals} goals, "
              f"{_budget_text(plan_iterations(args), args.time_budget)} per mission, samplers uniform and shrink "
              f"({carve})")
    runs: list[RunResult] = []
    with SignalStop() as stop:
        with stop.deferred():
            # Both runs of one task and seed: same world, start, goals and OMPL seed, a paired sample.
            for sampler in ("uniform", "shrink"):
                if stop():
                    break
                stop.expect_poll()  # until this run plans, a signal ends the demo at once
                runs.append(execute_run(plan_run_spec(args, sampler), progress=_progress, stop_requested=stop))
            documents = [plan_document(run) for run in runs]
            rows = [row for document in documents for row in document["missions"]]
            rows.sort(key=lambda r: (r["mission"], r["sampler"] != "uniform"))
            print(mission_table(rows), flush=True)
        if stop.signal_number is not None:
            sampler = ("uniform", "shrink")[len(runs) - 1] if runs else "uniform"
            finished = len(runs[-1].missions) if runs else 0
            where = f" during the {sampler} run, mission {mission_number(finished)} of {args.goals}" \
                if finished < args.goals else ""
            kept = [f"{run.spec.sampler} {_missions_kept(len(run.missions), args.goals)}" for run in runs]
            print(interrupted_line("demo", stop.signal_name, where, kept + ["no pictures written"]),
                  file=sys.stderr)
            return stop.exit_code
        uniform, shrink = documents
        print(demo_summary(uniform["missions"], shrink["missions"]), flush=True)
        if args.planner != RECOMMENDED_PLANNER:
            print(f"for successive missions in one world the measured fastest is --planner {RECOMMENDED_PLANNER} "
                  f"--sampler shrink (its roadmap and the tree are kept across missions): "
                  f"shrink-sampler demo --planner {RECOMMENDED_PLANNER}", flush=True)
        stop.kept.append("the table (printed)")
        out: Path = args.out
        pictures = (write_pictures(runs[0].world, uniform, out, "uniform")
                    + write_pictures(runs[1].world, shrink, out, "shrink", runs[1].strategy))
        stop.kept.append(f"the pictures in {out}")
        atomic_write_text(out / "demo.json", json.dumps({"uniform": uniform, "shrink": shrink}, indent=1))
        filmed = film_mission([("uniform", uniform), ("shrink", shrink)])
        if filmed is not None:
            from shrink_sampler.drawing.scene_render import save_path_animation

            stem, document, mission = filmed
            index = mission["mission"]
            film = files[-1]
            _progress(f"demo: filming the {stem} sampler's mission {mission_number(index)} ({film.name})")
            save_path_animation(runs[0].world, film, mission["path"], colour=mission_colour(index),
                                title=f"{stem} sampler, mission {mission_number(index)}: {mission_route(index)} "
                                      f"(world seed {document['seed']})")
            pictures.append(film)
        else:
            _progress("demo: no mission was solved, so there is no film")
    print(f"pictures and demo.json in {out.resolve()}: " + ", ".join(p.name for p in pictures))
    print(f"demo took {time.perf_counter() - began:.0f} s")
    return 0


def _budget_text(iterations: int | None, time_budget_s: float | None) -> str:
    budgets = ([f"{iterations} iterations"] if iterations is not None else []) + \
        ([f"{time_budget_s:g} CPU s"] if time_budget_s is not None else [])
    return " or ".join(budgets)


def command_scenario(args) -> int:
    from shrink_sampler.scenarios import scenario_runner

    run = scenario_runner(args.name)
    seed = {} if args.seed is None else {"seed": args.seed}
    check = {} if args.motion_check is None else {"motion_check": args.motion_check}
    if (args.changing or args.on_change is not None) and args.name != "rooms":
        raise UsageError(f"--changing and --on-change apply to the rooms scenario, not {args.name}")
    if args.on_change is not None and not args.changing:
        raise UsageError("--on-change needs --changing")
    if args.changing:
        check.update(changing=True, on_change=args.on_change or "follow")
    with SignalStop():  # a signal ends the scenario at once (exit 130 or 143), like plan outside planning
        document = run(sampler=args.sampler, goals=args.goals, **check, **seed)
    if args.json:
        json.dump(document, sys.stdout)
        sys.stdout.write("\n")
        return 0
    print(f"scenario {args.name}, sampler {args.sampler}, motion check {document['motion_check']}, "
          f"seed {document['seed']}")
    rows = [[str(mission_number(k)), str(m["solved"]), str(m["rejected_nodes"]), str(m["iterations"]),
             f"{m['planning_cpu_s']:.2f}"] for k, m in enumerate(document["missions"])]
    header = ["mission", "solved", "rejected", "iters", "cpu s"]
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(header)]
    print("  ".join(h.rjust(w) for h, w in zip(header, widths)))
    for row in rows:
        print("  ".join(c.rjust(w) for c, w in zip(row, widths)))
    return 0


def command_bench(args) -> int:
    from shrink_sampler.experiments.runner import command_bench as run_bench

    return run_bench(args)


COMMANDS = {"world": command_world, "plan": command_plan, "demo": command_demo, "scenario": command_scenario,
            "bench": command_bench}


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; exit status 0, 1 (failed runs of a bench, or a bug), 2 (refused) or 128 + signal."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "bench":  # the runner installs its own handlers: it closes its cluster first
            return COMMANDS[args.command](args)
        with SignalStop(), removed_if_left_empty(_out_folder(args)), _quiet_planner(args.command):
            return COMMANDS[args.command](args)
    except Interruption as interruption:
        print(interrupted_line(args.command, str(interruption), "", interruption.kept), file=sys.stderr)
        return 128 + interruption.signal_number
    except Exception as error:  # noqa: BLE001 - sorted here into the user's mistakes and the package's bugs
        if not is_users_error(error, args):
            print(BUG_HEADER.format(command=args.command), file=sys.stderr)
            traceback.print_exc()
            return EXIT_BUG
        print(f"shrink-sampler {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE


def _quiet_planner(command: str) -> contextlib.AbstractContextManager:
    """OMPL's Info lines off while a planning command runs (``world`` does not load OMPL at all)."""
    if command == "world":
        return contextlib.nullcontext()
    from shrink_sampler.ompl_adapter.bindings import quiet_ompl_logs

    return quiet_ompl_logs()


def _out_folder(args: argparse.Namespace) -> Path | None:
    """The folder ``--out`` of plan and demo (a picture file for world)."""
    return getattr(args, "out", None) if args.command in ("plan", "demo") else None
