"""Benchmark suites: which runs to make, validated from their JSON files.

A *suite* (JSON, see ``scenarios/bench_suite.json`` and :func:`suite_from_dict`) lists tasks
(a world: rooms, world seed; and a number of successive goals), run seeds, an iteration budget,
a wall-time cap per mission and the carve rule. The unit of work is one *run*
(:class:`~shrink_sampler.planning.runs.RunSpec`): (task, seed, sampler) = every mission of the
task, in order, in one world from one start through the same goals, with one sampler whose
knowledge carries over between missions. How a run is planned and seeded is
:mod:`shrink_sampler.planning.runs`; running a suite is :mod:`shrink_sampler.experiments.runner`.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.carving.base_carving import CARVE_MODES
from shrink_sampler.planning.runs import SAMPLERS, RunSpec, TaskSpec

_ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,64}$")
_SUITE_KEYS = {"name", "description", "iterations", "time_limit_s", "carve", "seeds", "samplers",
               "oracle_seeds", "world", "tasks"}
_TASK_KEYS = {"id", "rooms", "goals", "world_seed"}
_WORLD_KEYS = {"width", "length"}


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
