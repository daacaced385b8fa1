"""Benchmark suites: paired runs of the uniform, shrinking and oracle samplers, resumable.

A *suite* (JSON, see ``scenarios/bench_suite.json`` and :func:`suite_from_dict`) lists tasks
(a world: rooms, world seed; and a number of successive goals), run seeds, an iteration budget,
a wall-time cap per mission and the carve rule. The unit of work is one *run*:
(task, seed, sampler) = every mission of the task, in order, in one world from one start
through the same goals, with one sampler whose knowledge carries over between missions.

Pairing: the world comes from ``generate_world(world_seed, rooms, ...)`` and the start and goals
from ``mission_configurations`` with ``default_rng([world_seed, 1])`` (the same generator as
``shrink-sampler plan --seed world_seed``), so every seed and sampler of a task share world,
start and goals. The OMPL seed of a run depends on (world seed, run seed) only, so the
uniform, shrinking and oracle runs of one seed see the same OMPL random stream; the shrinking
and oracle samplers draw from ``default_rng([world_seed, seed, 2])``.

Resume: each finished run is written atomically to ``<out>/runs/<task>_seed<k>_<sampler>.json``
the moment it finishes. A re-run skips every run whose file exists, parses and was made for the
very same run specification (suite changes invalidate it); a missing, partial or corrupt file
is redone. Tables are built from these files only (:mod:`shrink_sampler.experiments.results_report`).

Workers: ``--workers N`` runs N spawn-started worker processes; each run builds (and closes)
its own :class:`MissionPlanner`, hence one pybullet client per worker at any time. Workers
import OMPL only through :mod:`shrink_sampler.ompl_adapter.bindings`, so they exit cleanly.
"""

from __future__ import annotations

import base64
import concurrent.futures
import json
import math
import multiprocessing
import os
import platform
import re
import signal
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.atomic_files import atomic_write_text

#: Version of the run-file layout; files of another version are redone.
RUN_SCHEMA = 1

SAMPLERS = ("uniform", "shrink", "oracle")
CARVE_MODES = ("contact", "obstacle")

#: Side of the carved-region grid stored in each shrink/oracle run file (cells along x).
CARVED_MASK_RESOLUTION = 200

_ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_SUITE_KEYS = {"name", "description", "iterations", "time_limit_s", "carve", "seeds", "samplers",
               "oracle_seeds", "world", "tasks"}
_TASK_KEYS = {"id", "rooms", "goals", "world_seed"}
_WORLD_KEYS = {"width", "length"}


@dataclass(frozen=True)
class TaskSpec:
    """One world and its successive goals.

    Attributes
    ----------
    id : str
        Letters, digits, ``_`` and ``-`` only (it names files).
    rooms : int
        Rooms of the Voronoi world (>= 2).
    goals : int
        Successive goals, i.e. missions per run (>= 1).
    world_seed : int
        Seed of the world and of the start and goals.
    width, length : float
        Floor size in metres.
    """

    id: str
    rooms: int
    goals: int
    world_seed: int
    width: float = 10.0
    length: float = 6.0


@dataclass(frozen=True)
class RunSpec:
    """One run: every mission of ``task`` with one sampler and one seed."""

    task: TaskSpec
    seed: int
    sampler: str
    iterations: int
    time_limit_s: float
    carve: str

    @property
    def key(self) -> str:
        """File stem of the run, e.g. ``task03_seed2_shrink`` (``..._shrink-obstacle`` for the
        non-default carve rule, so that both rules can share one output folder)."""
        sampler = self.sampler if self.sampler == "uniform" or self.carve == "contact" else f"{self.sampler}-{self.carve}"
        return f"{self.task.id}_seed{self.seed}_{sampler}"

    def same_run(self, other: Mapping[str, Any]) -> bool:
        """True when the spec dict ``other`` describes this run (the carve rule is no part of a
        uniform run, which carves nothing)."""
        mine = self.to_dict()
        if self.sampler == "uniform":
            mine.pop("carve")
            other = {k: v for k, v in other.items() if k != "carve"}
        return mine == other

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "RunSpec":
        values = dict(data)
        values["task"] = TaskSpec(**values["task"])
        return cls(**values)

    @property
    def ompl_seed(self) -> int:
        """Run seed handed to ``plan_sequence``: shared by the samplers of one (task, seed)."""
        return int(np.random.SeedSequence([self.task.world_seed, self.seed, 3]).generate_state(1)[0])


@dataclass(frozen=True)
class BenchSuite:
    """A validated suite; build it with :func:`load_suite` or :func:`suite_from_dict`.

    Attributes
    ----------
    oracle_seeds : tuple of int
        Seeds that also get an oracle run (all seeds by default); the oracle only sets a
        ceiling, so a suite may spend it on fewer seeds.
    """

    name: str
    tasks: tuple[TaskSpec, ...]
    seeds: tuple[int, ...]
    iterations: int = 1000
    time_limit_s: float = 60.0
    carve: str = "contact"
    samplers: tuple[str, ...] = SAMPLERS
    oracle_seeds: tuple[int, ...] | None = None
    description: str = ""

    def runs(self) -> list[RunSpec]:
        """Every run of the suite, in execution order.

        Uniform and shrink pairs come first, seed by seed (so an interrupted suite has whole
        seeds of every task), then the oracle runs: the ceiling is the part to lose first.
        """
        def spec(task: TaskSpec, seed: int, sampler: str) -> RunSpec:
            return RunSpec(task, seed, sampler, self.iterations, self.time_limit_s, self.carve)

        paired = [spec(t, s, k) for s in self.seeds for t in self.tasks for k in self.samplers if k != "oracle"]
        oracle_seeds = self.seeds if self.oracle_seeds is None else self.oracle_seeds
        oracle = ([spec(t, s, "oracle") for s in oracle_seeds for t in self.tasks]
                  if "oracle" in self.samplers else [])
        return paired + oracle

    def with_carve(self, carve: str) -> "BenchSuite":
        if carve not in CARVE_MODES:
            raise ValueError(f"carve must be one of {CARVE_MODES}, got {carve!r}")
        return BenchSuite(self.name, self.tasks, self.seeds, self.iterations, self.time_limit_s, carve,
                          self.samplers, self.oracle_seeds, self.description)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _int_field(value: Any, where: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{where} must be an integer, got {value!r}")
    if value < minimum:
        raise ValueError(f"{where} must be at least {minimum}, got {value}")
    return int(value)


def _positive_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{where} must be a positive finite number, got {value!r}")
    return float(value)


def _check_keys(data: Mapping[str, Any], allowed: set[str], required: set[str], where: str) -> None:
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ValueError(f"{where} has unknown field(s) {unknown}; allowed: {sorted(allowed)}")
    missing = sorted(required - set(data))
    if missing:
        raise ValueError(f"{where} lacks required field(s) {missing}")


def suite_from_dict(data: Mapping[str, Any], where: str = "suite") -> BenchSuite:
    """Validate a suite document and build the :class:`BenchSuite`.

    Required fields: ``tasks`` (list of ``{"id", "rooms", "goals", "world_seed"}``) and ``seeds``
    (list of distinct non-negative integers). Optional: ``name``, ``description``,
    ``iterations`` (default 1000), ``time_limit_s`` (per mission, default 60), ``carve``
    ("contact" or "obstacle"), ``samplers`` (subset of uniform/shrink/oracle holding uniform
    and shrink), ``oracle_seeds`` (subset of seeds), ``world`` (``{"width", "length"}``).

    Raises
    ------
    ValueError
        Naming the offending field, e.g. ``suite.tasks[3].rooms``.
    """
    _check_keys(data, _SUITE_KEYS, {"tasks", "seeds"}, where)
    world = data.get("world", {})
    _check_keys(world, _WORLD_KEYS, set(), f"{where}.world")
    width = _positive_number(world.get("width", 10.0), f"{where}.world.width")
    length = _positive_number(world.get("length", 6.0), f"{where}.world.length")

    tasks_data = data["tasks"]
    if not isinstance(tasks_data, list) or not tasks_data:
        raise ValueError(f"{where}.tasks must be a non-empty list, got {tasks_data!r}")
    tasks = []
    for i, entry in enumerate(tasks_data):
        at = f"{where}.tasks[{i}]"
        _check_keys(entry, _TASK_KEYS, _TASK_KEYS, at)
        task_id = entry["id"]
        if not isinstance(task_id, str) or not _ID_PATTERN.match(task_id):
            raise ValueError(f"{at}.id must be 1-64 letters, digits, '_' or '-', got {task_id!r}")
        tasks.append(TaskSpec(task_id, _int_field(entry["rooms"], f"{at}.rooms", 2),
                              _int_field(entry["goals"], f"{at}.goals", 1),
                              _int_field(entry["world_seed"], f"{at}.world_seed", 0), width, length))
    ids = [t.id for t in tasks]
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    if repeated:
        raise ValueError(f"{where}.tasks ids repeat: {repeated}")

    seeds_data = data["seeds"]
    if not isinstance(seeds_data, list) or not seeds_data:
        raise ValueError(f"{where}.seeds must be a non-empty list of integers, got {seeds_data!r}")
    seeds = tuple(_int_field(s, f"{where}.seeds[{i}]", 0) for i, s in enumerate(seeds_data))
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"{where}.seeds repeat: {list(seeds)}")

    samplers_data = data.get("samplers", list(SAMPLERS))
    if (not isinstance(samplers_data, list) or any(s not in SAMPLERS for s in samplers_data)
            or len(set(samplers_data)) != len(samplers_data)):
        raise ValueError(f"{where}.samplers must be distinct names from {SAMPLERS}, got {samplers_data!r}")
    if "uniform" not in samplers_data or "shrink" not in samplers_data:
        raise ValueError(f"{where}.samplers must include 'uniform' and 'shrink' (they are the pair), "
                         f"got {samplers_data!r}")
    samplers = tuple(s for s in SAMPLERS if s in samplers_data)

    oracle_seeds = None
    if "oracle_seeds" in data:
        raw = data["oracle_seeds"]
        if not isinstance(raw, list):
            raise ValueError(f"{where}.oracle_seeds must be a list of seeds, got {raw!r}")
        oracle_seeds = tuple(_int_field(s, f"{where}.oracle_seeds[{i}]", 0) for i, s in enumerate(raw))
        stray = [s for s in oracle_seeds if s not in seeds]
        if stray:
            raise ValueError(f"{where}.oracle_seeds {stray} are not in {where}.seeds {list(seeds)}")

    carve = data.get("carve", "contact")
    if carve not in CARVE_MODES:
        raise ValueError(f"{where}.carve must be one of {CARVE_MODES}, got {carve!r}")
    name = data.get("name", "suite")
    if not isinstance(name, str) or not _ID_PATTERN.match(name):
        raise ValueError(f"{where}.name must be 1-64 letters, digits, '_' or '-', got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ValueError(f"{where}.description must be a string, got {description!r}")
    return BenchSuite(
        name=name, tasks=tuple(tasks), seeds=seeds,
        iterations=_int_field(data.get("iterations", 1000), f"{where}.iterations", 1),
        time_limit_s=_positive_number(data.get("time_limit_s", 60.0), f"{where}.time_limit_s"),
        carve=carve, samplers=samplers, oracle_seeds=oracle_seeds, description=description)


def load_suite(path: str | os.PathLike) -> BenchSuite:
    """Read and validate a suite file (see :func:`suite_from_dict`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ValueError(f"cannot read suite {path}: {error.strerror or error}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"suite {path} is not valid JSON: {error}") from None
    try:
        return suite_from_dict(data)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


# ---------------------------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------------------------


def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """A 2-D bool array as ``{"shape": [ny, nx], "bits": base64 of numpy.packbits}``."""
    mask = np.asarray(mask, dtype=bool)
    return {"shape": list(mask.shape), "bits": base64.b64encode(np.packbits(mask.ravel())).decode("ascii")}


def decode_mask(data: Mapping[str, Any]) -> np.ndarray:
    """Inverse of :func:`encode_mask`; shape (ny, nx) bool."""
    shape = tuple(int(v) for v in data["shape"])
    bits = np.frombuffer(base64.b64decode(data["bits"]), dtype=np.uint8)
    return np.unpackbits(bits)[: int(np.prod(shape))].astype(bool).reshape(shape)


def execute_run(spec: RunSpec) -> dict[str, Any]:
    """Plan every mission of one run and return its JSON-ready document.

    The document holds the spec, the world signature, the configurations, every mission's
    metrics (``MissionResult.to_dict`` without the path) and, for shrink and oracle, the carved
    base region at the end of the run (see :func:`encode_mask`).
    """
    # Imported here so that loading suites and reading results never touches OMPL or pybullet.
    from shrink_sampler.planning.missions import mission_configurations
    from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
    from shrink_sampler.ompl_adapter.shrinking_sampler import ShrinkingSampling, ShrinkingSamplingOptions
    from shrink_sampler.world import WorldOptions, generate_world

    began = time.perf_counter()
    task = spec.task
    world = generate_world(task.world_seed, WorldOptions(rooms=task.rooms, width=task.width, length=task.length))
    strategy = None
    if spec.sampler != "uniform":
        options = ShrinkingSamplingOptions(carve=spec.carve)
        rng = np.random.default_rng([task.world_seed, spec.seed, 2])
        strategy = (ShrinkingSampling(world, options, rng=rng) if spec.sampler == "shrink"
                    else ShrinkingSampling.oracle(world, options, rng=rng))
    planner = MissionPlanner(world, PlannerOptions(iterations=spec.iterations, time_limit_s=spec.time_limit_s),
                             strategy)
    try:
        configurations = mission_configurations(world, task.goals, np.random.default_rng([task.world_seed, 1]),
                                                lambda q: not planner.scene.in_collision(q))
        results = planner.plan_sequence(configurations, spec.ompl_seed)
    finally:
        planner.close()
    return {
        "schema": RUN_SCHEMA,
        "key": spec.key,
        "spec": spec.to_dict(),
        "world_signature": world.signature(),
        "configurations": np.asarray(configurations).tolist(),
        "missions": [r.to_dict(include_path=False) for r in results],
        "carved_mask": (encode_mask(strategy.carved_base_mask(CARVED_MASK_RESOLUTION))
                        if strategy is not None else None),
        "wall_time_s": time.perf_counter() - began,
        "host": platform.node(),
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def _run_in_worker(spec_data: dict[str, Any], path: str) -> dict[str, Any]:
    """Worker entry point: run, write the file atomically, return a short summary."""
    spec = RunSpec.from_dict(spec_data)
    document = execute_run(spec)
    atomic_write_text(path, json.dumps(document))
    return summarize_run(document)


def summarize_run(document: Mapping[str, Any]) -> dict[str, Any]:
    missions = document["missions"]
    return {"key": document["key"], "solved": sum(bool(m["solved"]) for m in missions), "missions": len(missions),
            "rejected": sum(int(m["rejected_nodes"] or 0) for m in missions),
            "wall_time_s": float(document["wall_time_s"])}


def run_path(out: str | os.PathLike, spec: RunSpec) -> Path:
    return Path(out) / "runs" / f"{spec.key}.json"


_MISSION_KEYS = ("solved", "first_solution_iteration", "rejected_nodes", "path_length", "iterations",
                 "planning_time_s", "collision_checks")


def load_run(path: str | os.PathLike, spec: RunSpec) -> dict[str, Any] | None:
    """The run document at ``path`` if it is complete and made for ``spec``; else None.

    None (redo the run) for a missing, unreadable, truncated or foreign file: wrong schema,
    another spec (suite edited since), or the wrong number of missions.
    """
    try:
        document = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    try:
        if document["schema"] != RUN_SCHEMA or not spec.same_run(document["spec"]):
            return None
        missions = document["missions"]
        if len(missions) != spec.task.goals or any(k not in m for m in missions for k in _MISSION_KEYS):
            return None
        if spec.sampler != "uniform" and not isinstance(document.get("carved_mask"), dict):
            return None
    except (KeyError, TypeError):
        return None
    return document


@dataclass
class SuiteOutcome:
    """What :func:`run_suite` did: keys of runs skipped (valid file), done now, and failed."""

    skipped: list[str] = field(default_factory=list)
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0


def _duration(seconds: float) -> str:
    seconds = max(int(round(seconds)), 0)
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _terminate_as_interrupt(_signum: int, _frame: Any) -> None:
    """SIGTERM handler: stop a suite the way Ctrl-C does (workers terminated, files intact)."""
    raise KeyboardInterrupt


def run_suite(suite: BenchSuite, out: str | os.PathLike, *, workers: int = 1,
              progress: Callable[[str], None] | None = None) -> SuiteOutcome:
    """Run every run of ``suite`` that has no valid file under ``out/runs`` yet.

    Parameters
    ----------
    workers : int
        1 runs in this process; more use a spawn-context process pool of that size.
    progress : callable, optional
        Gets one line per finished run: count/total, the run, elapsed time and ETA.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "suite.json", json.dumps(suite.to_dict(), indent=1))
    outcome = SuiteOutcome()
    pending = []
    for spec in suite.runs():
        if load_run(run_path(out, spec), spec) is not None:
            outcome.skipped.append(spec.key)
        else:
            pending.append(spec)
    total = len(outcome.skipped) + len(pending)
    say = progress or (lambda _message: None)
    say(f"bench {suite.name}: {total} runs, {len(outcome.skipped)} already done, {len(pending)} to do, "
        f"{workers} worker(s), output {out}")
    began = time.perf_counter()

    def finished(spec: RunSpec, summary: dict[str, Any] | None, error: BaseException | None) -> None:
        if error is None:
            outcome.done.append(spec.key)
            status = (f"{summary['solved']}/{summary['missions']} solved, rejected {summary['rejected']}, "
                      f"{summary['wall_time_s']:.0f} s")
        else:
            outcome.failed[spec.key] = f"{type(error).__name__}: {error}"
            status = f"FAILED {type(error).__name__}: {error}"
        count = len(outcome.done) + len(outcome.failed)
        elapsed = time.perf_counter() - began
        eta = elapsed / count * (len(pending) - count)
        say(f"[{len(outcome.skipped) + count}/{total}] {spec.key}: {status} | elapsed {_duration(elapsed)}, "
            f"ETA {_duration(eta)}")

    if workers == 1:
        for spec in pending:
            try:
                summary = _run_in_worker(spec.to_dict(), str(run_path(out, spec)))
            except Exception as error:  # noqa: BLE001 - one bad run must not sink the suite
                finished(spec, None, error)
            else:
                finished(spec, summary, None)
    elif pending:
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(_run_in_worker, spec.to_dict(), str(run_path(out, spec))): spec for spec in pending}
            previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
            try:
                for future in concurrent.futures.as_completed(futures):
                    error = future.exception()
                    finished(futures[future], None if error else future.result(), error)
            except KeyboardInterrupt:
                # Workers would otherwise finish their current run as orphans; their half-done
                # runs leave no file (writes are atomic) and are redone on resume.
                pool.shutdown(wait=False, cancel_futures=True)
                for process in list(getattr(pool, "_processes", {}).values()):
                    process.terminate()
                raise
            finally:
                signal.signal(signal.SIGTERM, previous)
    outcome.wall_time_s = time.perf_counter() - began
    return outcome


def load_suite_results(suite: BenchSuite, out: str | os.PathLike) -> list[dict[str, Any]]:
    """Valid run documents of ``suite`` under ``out`` (missing runs are simply absent)."""
    documents = []
    for spec in suite.runs():
        document = load_run(run_path(out, spec), spec)
        if document is not None:
            documents.append(document)
    return documents


def command_bench(args: Any) -> int:
    """``shrink-sampler bench``: run (or resume) a suite, then write tables, plots and logs."""
    suite = load_suite(args.suite)
    if getattr(args, "carve", None):
        suite = suite.with_carve(args.carve)

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    outcome = SuiteOutcome()
    if not args.report_only:
        try:
            outcome = run_suite(suite, args.out, workers=args.workers, progress=progress)
        except KeyboardInterrupt:
            progress("bench: interrupted; every finished run is kept, the same command resumes the suite")
            return 130
        progress(f"bench: {len(outcome.done)} runs done in {_duration(outcome.wall_time_s)}, "
                 f"{len(outcome.skipped)} skipped, {len(outcome.failed)} failed")
    from shrink_sampler.experiments.results_report import ReportOptions, write_report

    command = "shrink-sampler " + " ".join(sys.argv[1:])
    record = Path(args.out) / "bench_command.txt"
    shown = f"`{command}`"
    if not args.report_only:
        atomic_write_text(record, command + "\n")
    elif record.exists():
        # The report names the command that ran the suite, not the one that only re-read it.
        shown = f"`{record.read_text(encoding='utf-8').strip()}` (report rebuilt with `{command}`)"
    written = write_report(suite, args.out, ReportOptions(docs=args.docs, command=shown))
    for path in written:
        print(f"wrote {path}")
    for key, message in outcome.failed.items():
        print(f"run {key} failed: {message}", file=sys.stderr)
    return 1 if outcome.failed else 0
