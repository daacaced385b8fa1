"""One run: every mission of a task with one sampler, a pure function of its :class:`RunSpec`.

The CLI (``plan``, ``demo``) and the bench (:mod:`shrink_sampler.experiments.runner`) both plan
through :func:`execute_run`, so a run means the same thing everywhere:

- **World, start and goals** depend on the task only: the world of :meth:`TaskSpec.build_world`,
  the configurations of ``mission_configurations`` drawn from :meth:`TaskSpec.mission_rng`
  (``default_rng([world_seed, 1])``). Every seed and sampler of a task share them.
- **OMPL's seed** depends on (world seed, run seed) only: :attr:`RunSpec.ompl_seed`
  (``SeedSequence([world_seed, seed, 3])``), so the uniform, shrinking and oracle runs of one
  seed see the same OMPL random stream and form a paired sample.
- **The sampler's generator** is :meth:`RunSpec.sampler_rng` (``default_rng([world_seed, seed, 2])``).

``shrink-sampler plan --seed S`` is the run (world seed S, run seed 0).

Nothing here imports OMPL or pybullet until a run is executed, so suites and reports can be
read without them.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, fields, replace
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np

from shrink_sampler.carving.carve_rules import carve_rule_names
from shrink_sampler.carving.knowledge import ShrinkingSamplingOptions
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.world_changes import ON_CHANGE_MODES
from shrink_sampler.world import World, WorldOptions, generate_world
from shrink_sampler.world.changes import Changes

if TYPE_CHECKING:
    from shrink_sampler.carving.knowledge import ShrinkingSampling
    from shrink_sampler.planning.ceiling_samplers import CeilingSampling
    from shrink_sampler.planning.mission_planner import MissionResult

@dataclass(frozen=True)
class SamplerKind:
    """One sampler a run can use, and what it can do (a row of :data:`SAMPLER_KINDS`).

    Attributes
    ----------
    name : str
    summary : str
        One line for people.
    keeps_tree : bool
        Keeps a sample space tree: a carved region to draw, a tree to save and load; only these
        use the carve rule.
    time_budget : bool
        May run on a CPU-time budget. The others are measuring sticks whose own knowledge costs
        nothing on the planner's clock (carved up front, or checked in a scene of their own), so
        at equal time they would be handed free work: they run on iteration budgets.
    learns : bool
        Learns from the collisions it meets, so that its sample space is worth saving and
        loading (``--save-tree``, ``--load-tree``); the others know nothing (uniform) or
        everything (the oracles) before the first mission.
    """

    name: str
    summary: str
    keeps_tree: bool = False
    time_budget: bool = False
    learns: bool = False


#: Every sampler of a run, in the order tables list them: ``uniform`` is OMPL's own sampler;
#: ``shrink`` learns the colliding region from the collisions it meets; ``oracle`` has the
#: base's region carved from the known geometry up front; ``arm-oracle`` and ``valid-oracle``
#: are ceilings, measuring sticks rather than planners, that hand out only states free of base
#: and arm-link collisions with the boxes, or fully valid
#: (:mod:`shrink_sampler.planning.ceiling_samplers`).
SAMPLER_KINDS: dict[str, SamplerKind] = {kind.name: kind for kind in (
    SamplerKind("uniform", "OMPL's own uniform sampler", time_budget=True),
    SamplerKind("shrink", "learns where the robot certainly collides, draws from the rest",
                keeps_tree=True, time_budget=True, learns=True),
    SamplerKind("oracle", "the base's obstacle region carved from the world up front", keeps_tree=True),
    SamplerKind("arm-oracle", "ceiling: only states whose base and arm links touch no box"),
    SamplerKind("valid-oracle", "ceiling: only valid states"),
)}


def samplers_where(**capabilities: bool) -> tuple[str, ...]:
    """The names of the samplers whose capabilities (``keeps_tree``, ``time_budget``, ``learns``) are as given."""
    return tuple(name for name, kind in SAMPLER_KINDS.items()
                 if all(getattr(kind, flag) == value for flag, value in capabilities.items()))


#: Views of :data:`SAMPLER_KINDS` by capability.
SAMPLERS = tuple(SAMPLER_KINDS)
TREE_SAMPLERS = samplers_where(keeps_tree=True)
TIME_BUDGET_SAMPLERS = samplers_where(time_budget=True)
LEARNING_SAMPLERS = samplers_where(learns=True)

#: Run-spec fields a spec may lack, with the value every run had before the field existed (so
#: that resumed benches still find their runs): missions ran to their budgets.
IMPLIED_FIELDS = {"stop_at_first_solution": False, "changes": None, "on_change": "follow",
                  "experience_share": 0.0}

#: Task ids and suite names: they name files.
ID_PATTERN = re.compile(r"^[A-Za-z0-9_-]{1,64}$")

def make_world(world_seed: int, rooms: int, width: float, length: float, **generation: Any) -> World:
    """The world of a seed: the one place runs and the CLI call the world generator.

    ``generation``: ``should_stop`` and ``progress`` of :func:`~shrink_sampler.world.generate_world`.
    """
    return generate_world(world_seed, WorldOptions(rooms=rooms, width=width, length=length), **generation)


def _check_integer(name: str, value: Any, minimum: int) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")


def _check_positive(name: str, value: Any) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True)
class TaskSpec:
    """One world and its successive goals.

    Attributes
    ----------
    id : str
        1-64 letters, digits, ``_`` and ``-`` (it names files).
    rooms : int
        Rooms of the Voronoi world (>= 2).
    goals : int
        Successive goals, i.e. missions per run (>= 1).
    world_seed : int
        Seed of the world and of the start and goals (>= 0).
    width, length : float
        Floor size in metres.

    Raises
    ------
    ValueError
        Naming the field (``rooms must be ...``).
    """

    id: str
    rooms: int
    goals: int
    world_seed: int
    width: float = 10.0
    length: float = 6.0

    def __post_init__(self) -> None:
        if not isinstance(self.id, str) or not ID_PATTERN.match(self.id):
            raise ValueError(f"id must be 1-64 letters, digits, '_' or '-', got {self.id!r}")
        _check_integer("rooms", self.rooms, 2)
        _check_integer("goals", self.goals, 1)
        _check_integer("world_seed", self.world_seed, 0)
        _check_positive("width", self.width)
        _check_positive("length", self.length)

    def build_world(self) -> World:
        return make_world(self.world_seed, self.rooms, self.width, self.length)

    def mission_rng(self) -> np.random.Generator:
        """Generator of the start and goals: one per task, shared by every seed and sampler."""
        return np.random.default_rng([self.world_seed, 1])


def _number(value: float) -> str:
    """Shortest text of a number that reads back as the same number (``0.5``, ``25``, ``4.36``)."""
    text = f"{value:g}"
    return text if float(text) == float(value) else repr(float(value))


def _uses_carve(sampler: str) -> bool:
    """The carve rule is no part of a run whose sampler carves nothing."""
    return sampler in TREE_SAMPLERS


@dataclass(frozen=True)
class RunSpec:
    """One run: every mission of ``task`` with one sampler and one seed.

    The one definition of what makes a run: every field can change the results, two runs are
    the same run exactly when their specs are equal (:meth:`same_run`), and :attr:`key` names
    the run's file. Defaults are :class:`PlannerOptions`' (and the shrinking sampler's carve
    rule).

    Attributes
    ----------
    task : TaskSpec
    seed : int
        Run seed (>= 0); with the task's world seed it seeds OMPL and the sampler.
    sampler : str
        One of ``SAMPLERS``.
    iterations : int or None
        Iteration budget per mission; None for none (then ``time_budget_s`` is the budget).
    time_limit_s : float
        Wall-time cap per mission, a safety net on top of the budgets.
    carve : str
        A rule of ``carve_rule_names()``; ignored (and left out of the key) outside ``TREE_SAMPLERS``.
    planner : str
        One of ``PLANNERS``.
    max_distance : float or None
        RRT*'s range; None = OMPL's default (0.2 x the space's maximum extent).
    time_budget_s : float or None
        CPU-time budget per mission (``TIME_BUDGET_SAMPLERS`` only); with ``iterations`` too,
        whichever ends first.
    motion_check : str
        One of ``MOTION_CHECKS``.
    stop_at_first_solution : bool
        End every mission at its first solution (``PlannerOptions.stop_at_first_solution``).
    changes : Changes or None
        World edits applied before missions (None: the world stays); uniform and
        ``TREE_SAMPLERS`` only. Left out of the key and of :meth:`to_dict` when None.
    on_change : str
        One of ``ON_CHANGE_MODES``: ``follow`` (the knowledge follows the edits) or ``forget``
        (everything learnt is thrown away at each change: the baseline); ``forget`` needs ``changes``.
    experience_share : float
        ``ShrinkingSamplingOptions.experience_share``; ignored (and left out of the key) outside
        ``TREE_SAMPLERS`` and at 0.

    Raises
    ------
    ValueError
        Naming the field: an unknown sampler, carve rule or motion check, a negative seed, a
        time budget for a sampler outside ``TIME_BUDGET_SAMPLERS``, or planner settings
        :class:`PlannerOptions` refuses.
    """

    task: TaskSpec
    seed: int
    sampler: str
    iterations: int | None = PlannerOptions.iterations
    time_limit_s: float = PlannerOptions.time_limit_s
    carve: str = ShrinkingSamplingOptions.carve
    planner: str = PlannerOptions.planner
    max_distance: float | None = PlannerOptions.max_distance
    time_budget_s: float | None = PlannerOptions.time_budget_s
    motion_check: str = PlannerOptions.motion_check
    stop_at_first_solution: bool = PlannerOptions.stop_at_first_solution
    changes: Changes | None = None
    on_change: str = "follow"
    experience_share: float = ShrinkingSamplingOptions.experience_share

    def __post_init__(self) -> None:
        if not isinstance(self.task, TaskSpec):
            raise ValueError(f"task must be a TaskSpec, got {type(self.task).__name__}")
        _check_integer("seed", self.seed, 0)
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if self.carve not in carve_rule_names():
            raise ValueError(f"carve must be one of {carve_rule_names()}, got {self.carve!r}")
        if self.time_budget_s is not None and self.sampler not in TIME_BUDGET_SAMPLERS:
            raise ValueError(f"time_budget_s: the {self.sampler} sampler runs on iteration budgets only "
                             f"(time budgets are for {TIME_BUDGET_SAMPLERS}), got {self.time_budget_s}")
        if self.changes is not None and not isinstance(self.changes, Changes):
            raise ConfigurationError(f"changes must be Changes or None, got {type(self.changes).__name__}")
        if self.changes is not None and self.sampler != "uniform" and self.sampler not in TREE_SAMPLERS:
            raise ConfigurationError(f"changes: the {self.sampler} sampler cannot follow a world that changes (its "
                                     f"checks are made in scenes of its own); worlds change for uniform and "
                                     f"{TREE_SAMPLERS}")
        if self.on_change not in ON_CHANGE_MODES:
            raise ConfigurationError(f"on_change must be one of {ON_CHANGE_MODES}, got {self.on_change!r}")
        if self.on_change != "follow" and self.changes is None:
            raise ConfigurationError(f"on_change={self.on_change!r} needs changes")
        self.planner_options()
        ShrinkingSamplingOptions(experience_share=self.experience_share)

    def planner_options(self) -> PlannerOptions:
        return PlannerOptions(iterations=self.iterations, time_limit_s=self.time_limit_s, planner=self.planner,
                              max_distance=self.max_distance, time_budget_s=self.time_budget_s,
                              motion_check=self.motion_check, stop_at_first_solution=self.stop_at_first_solution)

    @property
    def variant(self) -> str:
        """The sampler and every setting off its default, e.g. ``shrink-obstacle-range0.5-cpu4``.

        Runs of one task and seed differ in nothing else, so this names a planner configuration
        (the benchmark logs use it). Settings, in this order: the carve rule (``TREE_SAMPLERS``),
        the planner, ``range<r>``, ``it<n>`` (``itnone`` for no iteration budget),
        ``cpu<s>`` (CPU-time budget), ``wall<s>`` (wall-time cap), the motion check, ``first``
        (missions stopped at their first solution), ``exp<share>`` (experience draws, ``TREE_SAMPLERS``).
        """
        parts = [self.sampler]
        if _uses_carve(self.sampler) and self.carve != ShrinkingSamplingOptions.carve:
            parts.append(self.carve)
        if self.planner != PlannerOptions.planner:
            parts.append(self.planner)
        if self.max_distance is not None:
            parts.append(f"range{_number(self.max_distance)}")
        if self.iterations != PlannerOptions.iterations:
            parts.append("itnone" if self.iterations is None else f"it{self.iterations}")
        if self.time_budget_s is not None:
            parts.append(f"cpu{_number(self.time_budget_s)}")
        if self.time_limit_s != PlannerOptions.time_limit_s:
            parts.append(f"wall{_number(self.time_limit_s)}")
        if self.motion_check != PlannerOptions.motion_check:
            parts.append(self.motion_check)
        if self.stop_at_first_solution:
            parts.append("first")
        if self.changes is not None:
            digest = hashlib.sha256(json.dumps(self.changes.to_dict(), sort_keys=True).encode()).hexdigest()
            parts.append(f"changes{digest[:8]}")
        if self.on_change != "follow":
            parts.append(self.on_change)
        if _uses_carve(self.sampler) and self.experience_share != ShrinkingSamplingOptions.experience_share:
            parts.append(f"exp{_number(self.experience_share)}")
        return "-".join(parts)

    @property
    def key(self) -> str:
        """File stem of the run: ``<task id>_seed<seed>_<variant>``, e.g. ``task03_seed2_shrink``
        at every default, ``task03_seed2_shrink-obstacle-range0.5`` off them (see :attr:`variant`).

        A function of the spec alone, so adding samplers, ranges or budgets to a suite leaves
        the keys (and files) of its other runs as they were.
        """
        return f"{self.task.id}_seed{self.seed}_{self.variant}"

    def same_run(self, other: Mapping[str, Any]) -> bool:
        """True when the spec dict ``other`` describes this run (the carve rule is no part of a
        run whose sampler carves nothing).

        Raises
        ------
        KeyError, TypeError, ValueError
            When ``other`` is no spec at all (see :meth:`from_dict`).
        """
        theirs = RunSpec.from_dict(other)
        if not _uses_carve(self.sampler):
            theirs = replace(theirs, carve=self.carve, experience_share=self.experience_share)
        return theirs == self

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready dict; ``changes`` (as its file's document), ``on_change`` and
        ``experience_share`` only when set, so that runs of a static world without experience keep
        the dict (and files) they always had (``IMPLIED_FIELDS`` reads them back)."""
        data = {f.name: getattr(self, f.name) for f in fields(self)}
        data["task"] = asdict(self.task)
        if self.changes is None:
            del data["changes"]
        else:
            data["changes"] = self.changes.to_dict()
        if self.on_change == "follow":
            del data["on_change"]
        if self.experience_share == IMPLIED_FIELDS["experience_share"]:
            del data["experience_share"]
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> RunSpec:
        """Inverse of :meth:`to_dict`. Every field is required: a spec that lacks a field was
        made with some value of it that need not be the current default (a run file without
        ``time_budget_s``, for one, is refused, and the bench redoes its run). The exceptions
        are ``IMPLIED_FIELDS``: a spec without one of them was made when every run had that
        field's value.

        Raises
        ------
        ValueError
            Naming missing or unknown fields, or a bad value (see the class).
        """
        if not isinstance(data, Mapping):
            raise ValueError(f"a run spec must be a mapping, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]
        data = {**IMPLIED_FIELDS, **data}
        missing = [n for n in names if n not in data]
        unknown = sorted(set(data) - set(names))
        if missing or unknown:
            problems = ([f"lacks field(s) {missing}"] if missing else []) + \
                ([f"has unknown field(s) {unknown}"] if unknown else [])
            raise ValueError(f"run spec {' and '.join(problems)}")
        task = data["task"]
        if not isinstance(task, Mapping):
            raise ValueError(f"task must be a mapping, got {type(task).__name__}")
        task_names = {f.name for f in fields(TaskSpec)}
        if set(task) != task_names:
            raise ValueError(f"task must have the fields {sorted(task_names)}, got {sorted(task)}")
        changes = data["changes"]
        if changes is not None and not isinstance(changes, Changes):
            changes = Changes.from_dict(changes)
        return cls(**{**data, "task": TaskSpec(**task), "changes": changes})

    @property
    def ompl_seed(self) -> int:
        """Run seed handed to ``plan_sequence``: shared by the samplers of one (task, seed)."""
        return int(np.random.SeedSequence([self.task.world_seed, self.seed, 3]).generate_state(1)[0])

    def sampler_rng(self) -> np.random.Generator:
        """The only source of randomness of the shrinking and oracle samplers."""
        return np.random.default_rng([self.task.world_seed, self.seed, 2])


@dataclass
class RunResult:
    """What :func:`execute_run` returns.

    Attributes
    ----------
    configurations : (goals + 1, 7) float array
        Start, then the successive goals.
    missions : list of MissionResult
        One per goal, paths included.
    strategy : ShrinkingSampling, CeilingSampling or None
        The sampler's knowledge at the end of the run (None for uniform): for ``TREE_SAMPLERS``
        its carved region, its tree to save.
    wall_time_s : float
        From building the world to closing the planner.
    """

    spec: RunSpec
    world: World
    configurations: np.ndarray
    missions: list[MissionResult]
    strategy: ShrinkingSampling | CeilingSampling | None
    wall_time_s: float


def sampling_strategy(spec: RunSpec, world: World) -> ShrinkingSampling | CeilingSampling | None:
    """The sampler of ``spec`` in ``world``; None stands for OMPL's uniform sampler.

    The ceilings carve nothing, so they ignore the carve rule.
    """
    if spec.sampler == "uniform":
        return None
    if not SAMPLER_KINDS[spec.sampler].keeps_tree:
        from shrink_sampler.planning.ceiling_samplers import CeilingSampling

        return CeilingSampling(world, spec.sampler, rng=spec.sampler_rng())
    from shrink_sampler.carving.knowledge import ShrinkingSampling

    build = ShrinkingSampling if spec.sampler == "shrink" else ShrinkingSampling.oracle
    return build(world, ShrinkingSamplingOptions(carve=spec.carve, experience_share=spec.experience_share),
                 rng=spec.sampler_rng())


def execute_run(spec: RunSpec, *, tree: str | PathLike | None = None,
                progress: Callable[[str], None] | None = None,
                stop_requested: Callable[[], bool] | None = None) -> RunResult:
    """Plan every mission of one run.

    Parameters
    ----------
    tree : path, optional
        Start the shrinking or oracle sampler from a sample space saved with ``save_tree``
        (it must have been saved for this world, robot, depth and carve rule).
    progress : callable, optional
        Gets a line now and then while missions are planned.
    stop_requested : callable, optional
        Asked before each mission and at every RRT* iteration; once it answers True the run
        ends early (``MissionPlanner.plan_sequence``): ``missions`` then holds the missions
        finished before, and ``strategy`` everything learned, the stopped mission included.

    Raises
    ------
    ValueError
        For a ``tree`` with the uniform sampler, a tree saved for something else, a start in
        collision or a goal that cannot be placed.
    """
    # Imported here so that loading suites and reading results never touches OMPL or pybullet.
    from shrink_sampler.planning.mission_planner import MissionPlanner
    from shrink_sampler.planning.missions import mission_configurations

    began = time.perf_counter()
    world = spec.task.build_world()
    if spec.changes is not None:
        spec.changes.validate_for(world)
    strategy = sampling_strategy(spec, world)
    if tree is not None:
        if spec.sampler not in TREE_SAMPLERS:
            raise ValueError(f"the {spec.sampler} sampler has no sample space to load a tree into")
        strategy.load_tree(tree, changes=spec.changes)
    planner = MissionPlanner(world, spec.planner_options(), strategy)
    try:
        configurations = mission_configurations(world, spec.task.goals, spec.task.mission_rng(),
                                                lambda q: not planner.scene.in_collision(q))
        missions = planner.plan_sequence(configurations, spec.ompl_seed, progress, stop_requested,
                                         changes=spec.changes, on_change=spec.on_change)
    finally:
        planner.close()
    return RunResult(spec, world, configurations, missions, strategy, time.perf_counter() - began)
