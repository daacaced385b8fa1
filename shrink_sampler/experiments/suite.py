"""Benchmark suites: which runs to make, validated from their JSON files.

A *suite* (JSON, see ``scenarios/bench_suite.json`` and :func:`suite_from_dict`) lists tasks
(a world: rooms, world seed; and a number of successive goals), run seeds, samplers, carve
rules, RRT* ranges and budgets. The unit of work is one *run*
(:class:`~shrink_sampler.planning.runs.RunSpec`): every mission of a task, in order, in one
world from one start through the same goals, with one sampler whose knowledge carries over
between missions. A suite is the cross product of its lists (:meth:`BenchSuite.runs`); each
run is a function of its own coordinates only, so adding a sampler, a range or a budget to a
suite leaves the specs, keys and files of its other runs as they were, and the bench does not
redo them. How a run is planned and seeded is :mod:`shrink_sampler.planning.runs`; running a
suite is :mod:`shrink_sampler.experiments.runner`.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.carving.base_carving import CARVE_MODES
from shrink_sampler.carving.knowledge import ShrinkingSamplingOptions
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.planning.planner_options import MOTION_CHECKS, PLANNERS, PlannerOptions
from shrink_sampler.planning.runs import ID_PATTERN, SAMPLERS, TIME_BUDGET_SAMPLERS, RunSpec, TaskSpec
from shrink_sampler.planning.world_changes import ON_CHANGE_MODES
from shrink_sampler.world.changes import Changes
from shrink_sampler.world.voronoi_rooms import MAX_SEED

#: The pair every suite compares: the baseline and the sampler under study.
PAIR = ("uniform", "shrink")

#: How a suite file spells OMPL's default range (``None`` in a spec).
DEFAULT_RANGE = "default"

_SUITE_KEYS = {"name", "description", "iterations", "time_limit_s", "carves", "seeds", "samplers",
               "sampler_seeds", "ranges", "time_budgets_s", "motion_checks", "world", "tasks", "planners",
               "stop_at_first_solution", "on_change"}
_TASK_KEYS = {"id", "rooms", "goals", "world_seed"}
_TASK_OPTIONAL_KEYS = {"changes"}
_WORLD_KEYS = {"width", "length"}


@dataclass(frozen=True)
class BenchSuite:
    """A validated suite; build it with :func:`load_suite` or :func:`suite_from_dict`.

    Attributes
    ----------
    iterations : int or None
        Iteration budget per mission of the iteration-budget runs; None makes no such runs
        (an equal-time suite).
    time_limit_s : float
        Wall-time cap per mission of every run (a safety net).
    carves : tuple of str
        Carve rules: shrink runs with each; the other carving samplers (the oracles) with the
        first only (their knowledge is carved from the geometry up front).
    samplers : tuple of str
        In ``SAMPLERS`` order; always holds ``PAIR``.
    ranges : tuple of (float or None)
        RRT* ranges; None is OMPL's default. Every sampler runs at every range.
    time_budgets_s : tuple of float
        CPU-time budgets per mission of the equal-time runs: the samplers of
        ``TIME_BUDGET_SAMPLERS`` run once more per budget, with no iteration budget.
    sampler_seeds : dict of str to tuple of int
        Seeds a sampler (not uniform, the baseline of every comparison) runs on, where fewer
        than ``seeds``: a ceiling may be spent on fewer seeds.
    motion_checks : tuple of str
        How motions are checked (``MOTION_CHECKS``): uniform and shrink run with each; the
        ceilings with the first only. The first is the baseline's (uniform with it is what
        every sampler is paired with).
    planners : tuple of str
        OMPL planners (``PLANNERS``); every run is made with each.
    stop_at_first_solution : tuple of bool
        Mission modes: False runs to the budgets, True ends each mission at its first solution;
        every run is made in each.
    task_changes : dict of str to Changes
        World edits between the missions of a task (by task id; tasks not listed stay).
    on_change : tuple of str
        ``ON_CHANGE_MODES`` the shrink runs of a task with changes are made in (each once).
    """

    name: str
    tasks: tuple[TaskSpec, ...]
    seeds: tuple[int, ...]
    iterations: int | None = PlannerOptions.iterations
    time_limit_s: float = PlannerOptions.time_limit_s
    carves: tuple[str, ...] = (ShrinkingSamplingOptions.carve,)
    samplers: tuple[str, ...] = PAIR
    ranges: tuple[float | None, ...] = (PlannerOptions.max_distance,)
    time_budgets_s: tuple[float, ...] = ()
    sampler_seeds: Mapping[str, tuple[int, ...]] = field(default_factory=dict)
    description: str = ""
    motion_checks: tuple[str, ...] = (PlannerOptions.motion_check,)
    planners: tuple[str, ...] = (PlannerOptions.planner,)
    stop_at_first_solution: tuple[bool, ...] = (PlannerOptions.stop_at_first_solution,)
    task_changes: Mapping[str, Changes] = field(default_factory=dict)
    on_change: tuple[str, ...] = ("follow",)

    def on_change_of(self, sampler: str, task: TaskSpec) -> tuple[str, ...]:
        """The knowledge modes of ``sampler``'s runs of ``task`` (every one for shrink with changes)."""
        return self.on_change if sampler == "shrink" and task.id in self.task_changes else ("follow",)

    def seeds_of(self, sampler: str) -> tuple[int, ...]:
        return self.sampler_seeds.get(sampler, self.seeds)

    def carves_of(self, sampler: str) -> tuple[str, ...]:
        """The carve rules ``sampler`` runs with (one, ignored, for uniform)."""
        return self.carves if sampler == "shrink" else self.carves[:1]

    @property
    def reported_carve(self) -> str:
        """The carve rule of the shrink runs in Tables II-IV and the plots: the sampler's default
        rule when the suite runs it, else the first (every rule has its rows in the range
        study and ceilings tables)."""
        default = ShrinkingSamplingOptions.carve
        return default if default in self.carves else self.carves[0]

    def motion_checks_of(self, sampler: str) -> tuple[str, ...]:
        """The motion checks ``sampler`` runs with (every one for the pair, the first for the ceilings)."""
        return self.motion_checks if sampler in PAIR else self.motion_checks[:1]

    def runs(self) -> list[RunSpec]:
        """Every run of the suite, in execution order.

        The pair (uniform, shrink with every carve rule) on iteration budgets comes first,
        seed by seed (so an interrupted suite has whole seeds of every task), then the
        equal-time pairs, then the other samplers: the ceilings are the part to lose first.
        """
        def specs(samplers: tuple[str, ...], iterations: int | None, budget: float | None) -> list[RunSpec]:
            return [RunSpec(task, seed, sampler, iterations, self.time_limit_s, carve, planner,
                            max_distance=max_distance, time_budget_s=budget, motion_check=motion_check,
                            stop_at_first_solution=first, changes=self.task_changes.get(task.id),
                            on_change=on_change)
                    for seed in self.seeds for task in self.tasks for max_distance in self.ranges
                    for motion_check in self.motion_checks
                    for first in self.stop_at_first_solution for planner in self.planners
                    for sampler in samplers if seed in self.seeds_of(sampler)
                    if motion_check in self.motion_checks_of(sampler)
                    for carve in self.carves_of(sampler) for on_change in self.on_change_of(sampler, task)]

        ceilings = tuple(s for s in self.samplers if s not in PAIR)
        timed = tuple(s for s in self.samplers if s in TIME_BUDGET_SAMPLERS)
        runs = specs(PAIR, self.iterations, None) if self.iterations is not None else []
        for budget in self.time_budgets_s:
            runs += specs(timed, None, budget)
        if self.iterations is not None:
            runs += [spec for sampler in ceilings for spec in specs((sampler,), self.iterations, None)]
        return runs

    def with_carve(self, carve: str) -> BenchSuite:
        """The same suite with one carve rule for every run (``bench --carve``)."""
        if carve not in CARVE_MODES:
            raise ConfigurationError(f"carve must be one of {CARVE_MODES}, got {carve!r}")
        return replace(self, carves=(carve,))

    def to_dict(self) -> dict[str, Any]:
        data = asdict(replace(self, task_changes={}))
        data["task_changes"] = {task: changes.to_dict() for task, changes in self.task_changes.items()}
        return data


def _int_field(value: Any, where: str, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ConfigurationError(f"{where} must be an integer, got {value!r}")
    if value < minimum:
        raise ConfigurationError(f"{where} must be at least {minimum}, got {value}")
    if maximum is not None and value > maximum:
        raise ConfigurationError(f"{where} must be at most {maximum} (2**63 - 1: what numpy's seeds and the results "
                                 f"database's 64-bit integers both take), got {value}")
    return int(value)


def _positive_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ConfigurationError(f"{where} must be a positive finite number, got {value!r}")
    return float(value)


def _check_keys(data: Mapping[str, Any], allowed: set[str], required: set[str], where: str) -> None:
    if not isinstance(data, Mapping):
        raise ConfigurationError(f"{where} must be a JSON object, got {type(data).__name__}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise ConfigurationError(f"{where} has unknown field(s) {unknown}; allowed: {sorted(allowed)}")
    missing = sorted(required - set(data))
    if missing:
        raise ConfigurationError(f"{where} lacks required field(s) {missing}")


def _distinct_list(data: Mapping[str, Any], key: str, default: list[Any], where: str) -> list[Any]:
    """``data[key]`` (or ``default``): a non-empty list without repeats."""
    values = data.get(key, default)
    if not isinstance(values, list) or (not values and default):
        raise ConfigurationError(f"{where}.{key} must be a non-empty list, got {values!r}")
    if len({json.dumps(v) for v in values}) != len(values):
        raise ConfigurationError(f"{where}.{key} repeat: {values!r}")
    return values


def _seed_list(values: Any, where: str) -> tuple[int, ...]:
    if not isinstance(values, list) or not values:
        raise ConfigurationError(f"{where} must be a non-empty list of integers, got {values!r}")
    seeds = tuple(_int_field(s, f"{where}[{i}]", 0, MAX_SEED) for i, s in enumerate(values))
    if len(set(seeds)) != len(seeds):
        raise ConfigurationError(f"{where} repeat: {list(seeds)}")
    return seeds


def suite_from_dict(data: Mapping[str, Any], where: str = "suite") -> BenchSuite:
    """Validate a suite document and build the :class:`BenchSuite`.

    Fields (only ``tasks`` and ``seeds`` are required):

    - ``tasks``: list of ``{"id", "rooms", "goals", "world_seed"}``; ``world``:
      ``{"width", "length"}`` of every task's floor (default 10 x 6 m).
    - ``seeds``: distinct non-negative integers.
    - ``samplers``: distinct names from ``SAMPLERS``, holding uniform and shrink (default just
      those two); ``sampler_seeds``: ``{sampler: [seeds]}``, subsets of ``seeds`` for samplers
      other than uniform.
    - ``carves``: distinct carve rules (default ``["obstacle"]``, the sampler's); shrink runs with each.
    - ``ranges``: distinct RRT* ranges, positive numbers or ``"default"`` (OMPL's default,
      0.2 x the space's maximum extent), default ``["default"]``.
    - ``iterations``: iteration budget per mission (default 1000), or null for no
      iteration-budget runs (then ``time_budgets_s`` must be given and ``samplers`` be
      uniform and shrink only).
    - ``time_budgets_s``: distinct CPU-time budgets per mission; uniform and shrink run once
      per budget with no iteration budget (the oracles never do: they run on iteration budgets
      only).
    - ``motion_checks``: distinct names from ``MOTION_CHECKS`` (default ``["certified"]``, the planner's);
      uniform and shrink run with each, the ceilings with the first; every sampler is paired
      with uniform checked the first way.
    - ``planners``: distinct names from ``PLANNERS`` (default ``["RRTstar"]``); every run is made
      with each.
    - ``stop_at_first_solution``: true, false or a list of both (default false): whether
      missions end at their first solution; every run is made in each mode.
    - ``time_limit_s``: wall-time cap per mission (default 120 s).
    - ``tasks[i].changes`` (optional): a changes document (``docs/worlds.md``) of world edits
      between that task's missions; ``on_change``: distinct ``ON_CHANGE_MODES`` (default
      ``["follow"]``), the shrink runs of a task with changes are made in each.
    - ``name`` (1-64 letters, digits, ``_``, ``-``), ``description``.

    Raises
    ------
    ConfigurationError
        Naming the offending field, e.g. ``suite.tasks[3].rooms``.
    """
    _check_keys(data, _SUITE_KEYS, {"tasks", "seeds"}, where)
    world = data.get("world", {})
    _check_keys(world, _WORLD_KEYS, set(), f"{where}.world")
    width = _positive_number(world.get("width", 10.0), f"{where}.world.width")
    length = _positive_number(world.get("length", 6.0), f"{where}.world.length")

    tasks_data = data["tasks"]
    if not isinstance(tasks_data, list) or not tasks_data:
        raise ConfigurationError(f"{where}.tasks must be a non-empty list, got {tasks_data!r}")
    tasks = []
    task_changes: dict[str, Changes] = {}
    for i, entry in enumerate(tasks_data):
        at = f"{where}.tasks[{i}]"
        _check_keys(entry, _TASK_KEYS | _TASK_OPTIONAL_KEYS, _TASK_KEYS, at)
        _int_field(entry["world_seed"], f"{at}.world_seed", 0, MAX_SEED)
        try:
            tasks.append(TaskSpec(entry["id"], entry["rooms"], entry["goals"], entry["world_seed"], width, length))
        except ValueError as error:
            raise ConfigurationError(f"{at}.{error}") from None
        if "changes" in entry:
            try:
                task_changes[tasks[-1].id] = Changes.from_dict(entry["changes"])
            except ValueError as error:
                raise ConfigurationError(f"{at}.changes: {error}") from None
    ids = [t.id for t in tasks]
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    if repeated:
        raise ConfigurationError(f"{where}.tasks ids repeat: {repeated}")

    seeds = _seed_list(data["seeds"], f"{where}.seeds")

    samplers_data = _distinct_list(data, "samplers", list(PAIR), where)
    if any(s not in SAMPLERS for s in samplers_data) or not set(PAIR) <= set(samplers_data):
        raise ConfigurationError(f"{where}.samplers must be names from {SAMPLERS} including {list(PAIR)} (the pair), "
                         f"got {samplers_data!r}")
    samplers = tuple(s for s in SAMPLERS if s in samplers_data)

    sampler_seeds: dict[str, tuple[int, ...]] = {}
    raw = data.get("sampler_seeds", {})
    if not isinstance(raw, Mapping):
        raise ConfigurationError(f"{where}.sampler_seeds must be an object {{sampler: [seeds]}}, got {raw!r}")
    for sampler, values in raw.items():
        at = f"{where}.sampler_seeds.{sampler}"
        if sampler not in samplers or sampler == "uniform":
            raise ConfigurationError(f"{at}: only samplers of {where}.samplers other than uniform (the baseline of "
                             f"every comparison, on every seed) take a seed subset, got {sampler!r}")
        subset = _seed_list(values, at)
        stray = [s for s in subset if s not in seeds]
        if stray:
            raise ConfigurationError(f"{at} {stray} are not in {where}.seeds {list(seeds)}")
        sampler_seeds[sampler] = subset

    carves = tuple(_distinct_list(data, "carves", [ShrinkingSamplingOptions.carve], where))
    bad = [c for c in carves if c not in CARVE_MODES]
    if bad:
        raise ConfigurationError(f"{where}.carves must be rules from {CARVE_MODES}, got {bad!r}")

    ranges: list[float | None] = []
    for i, value in enumerate(_distinct_list(data, "ranges", [DEFAULT_RANGE], where)):
        at = f"{where}.ranges[{i}]"
        ranges.append(None if value == DEFAULT_RANGE else _positive_number(value, at + f" (or {DEFAULT_RANGE!r})"))
    if len(set(ranges)) != len(ranges):
        raise ConfigurationError(f"{where}.ranges repeat: {ranges}")

    time_budgets = tuple(_positive_number(v, f"{where}.time_budgets_s[{i}]")
                         for i, v in enumerate(_distinct_list(data, "time_budgets_s", [], where)))
    if len(set(time_budgets)) != len(time_budgets):
        raise ConfigurationError(f"{where}.time_budgets_s repeat: {list(time_budgets)}")

    motion_checks = tuple(_distinct_list(data, "motion_checks", [PlannerOptions.motion_check], where))
    bad = [m for m in motion_checks if m not in MOTION_CHECKS]
    if bad:
        raise ConfigurationError(f"{where}.motion_checks must be names from {MOTION_CHECKS}, got {bad!r}")

    planners = tuple(_distinct_list(data, "planners", [PlannerOptions.planner], where))
    bad = [p for p in planners if p not in PLANNERS]
    if bad:
        raise ConfigurationError(f"{where}.planners must be names from {PLANNERS}, got {bad!r}")
    first_modes = data.get("stop_at_first_solution", [PlannerOptions.stop_at_first_solution])
    first_modes = first_modes if isinstance(first_modes, list) else [first_modes]
    if not first_modes or any(not isinstance(m, bool) for m in first_modes) or len(set(first_modes)) != len(first_modes):
        raise ConfigurationError(f"{where}.stop_at_first_solution must be true, false or a list of distinct "
                                 f"booleans, got {data.get('stop_at_first_solution')!r}")

    iterations = data.get("iterations", PlannerOptions.iterations)
    if iterations is not None:
        iterations = _int_field(iterations, f"{where}.iterations", 1)
    else:
        if not time_budgets:
            raise ConfigurationError(f"{where}.iterations is null (no iteration-budget runs), so "
                             f"{where}.time_budgets_s must list at least one budget")
        untimed = [s for s in samplers if s not in TIME_BUDGET_SAMPLERS]
        if untimed:
            raise ConfigurationError(f"{where}.samplers {untimed} run on iteration budgets only, but {where}.iterations "
                             f"is null")

    name = data.get("name", "suite")
    if not isinstance(name, str) or not ID_PATTERN.match(name):
        raise ConfigurationError(f"{where}.name must be 1-64 letters, digits, '_' or '-', got {name!r}")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise ConfigurationError(f"{where}.description must be a string, got {description!r}")
    on_change = tuple(_distinct_list(data, "on_change", ["follow"], where))
    bad = [m for m in on_change if m not in ON_CHANGE_MODES]
    if bad or not on_change:
        raise ConfigurationError(f"{where}.on_change must be names from {ON_CHANGE_MODES}, got {bad or on_change!r}")
    suite = BenchSuite(
        name=name, tasks=tuple(tasks), seeds=seeds, iterations=iterations,
        time_limit_s=_positive_number(data.get("time_limit_s", PlannerOptions.time_limit_s), f"{where}.time_limit_s"),
        carves=carves, samplers=samplers, ranges=tuple(ranges), time_budgets_s=time_budgets,
        sampler_seeds=sampler_seeds, description=description, motion_checks=motion_checks, planners=planners,
        stop_at_first_solution=tuple(first_modes), task_changes=task_changes, on_change=on_change)
    suite.runs()  # every combination is a valid run (RunSpec raises naming the field otherwise)
    return suite


def load_suite(path: str | os.PathLike) -> BenchSuite:
    """Read and validate a suite file (see :func:`suite_from_dict`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ConfigurationError(f"cannot read suite {path}: {error.strerror or error}") from None
    except UnicodeDecodeError as error:
        raise FileFormatError(f"suite {path} is not a suite file (not UTF-8 text: {error.reason} at byte "
                              f"{error.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise FileFormatError(f"suite {path} is not valid JSON: {error}") from None
    try:
        return suite_from_dict(data)
    except ValueError as error:
        raise ConfigurationError(f"{path}: {error}") from None
