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

import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, replace
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np

from shrink_sampler.carving.base_carving import CARVE_MODES
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.world import World, WorldOptions, generate_world

if TYPE_CHECKING:
    from shrink_sampler.carving.knowledge import ShrinkingSampling
    from shrink_sampler.planning.mission_planner import MissionResult

#: ``uniform``: OMPL's own sampler; ``shrink``: learns the base's colliding region from the
#: collisions it meets; ``oracle``: that region carved from the known geometry up front.
SAMPLERS = ("uniform", "shrink", "oracle")

#: The samplers that learn from the collisions they meet, so that their sample space is worth
#: saving and loading (``--save-tree``, ``--load-tree``); the others know nothing (uniform) or
#: everything (the oracles) before the first mission.
LEARNING_SAMPLERS = ("shrink",)

#: Spec fields that run files written before they existed lack, with the value those runs used.
_FIELDS_ADDED_LATER = {"planner": "RRTstar", "max_distance": 1.5}


def make_world(world_seed: int, rooms: int, width: float, length: float) -> World:
    """The world of a seed: the one place runs and the CLI call the world generator."""
    return generate_world(world_seed, WorldOptions(rooms=rooms, width=width, length=length))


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

    def build_world(self) -> World:
        return make_world(self.world_seed, self.rooms, self.width, self.length)

    def mission_rng(self) -> np.random.Generator:
        """Generator of the start and goals: one per task, shared by every seed and sampler."""
        return np.random.default_rng([self.world_seed, 1])


@dataclass(frozen=True)
class RunSpec:
    """One run: every mission of ``task`` with one sampler and one seed.

    Every field changes the results; the defaults of ``planner`` and ``max_distance`` are
    :class:`PlannerOptions`'.

    Raises
    ------
    ValueError
        For an unknown sampler or carve rule, or planner settings :class:`PlannerOptions` refuses.
    """

    task: TaskSpec
    seed: int
    sampler: str
    iterations: int
    time_limit_s: float
    carve: str
    planner: str = PlannerOptions.planner
    max_distance: float = PlannerOptions.max_distance

    def __post_init__(self) -> None:
        if self.sampler not in SAMPLERS:
            raise ValueError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        if self.carve not in CARVE_MODES:
            raise ValueError(f"carve must be one of {CARVE_MODES}, got {self.carve!r}")
        self.planner_options()

    def planner_options(self) -> PlannerOptions:
        return PlannerOptions(iterations=self.iterations, time_limit_s=self.time_limit_s, planner=self.planner,
                              max_distance=self.max_distance)

    @property
    def key(self) -> str:
        """File stem of the run, e.g. ``task03_seed2_shrink``.

        Settings off their default are appended so that runs differing only in them can share
        one output folder: the carve rule of shrink and oracle (``..._shrink-obstacle``), the
        planner (``-RRT``) and the range (``-range0.5``).
        """
        parts = [self.sampler]
        if self.sampler != "uniform" and self.carve != "contact":
            parts.append(self.carve)
        if self.planner != PlannerOptions.planner:
            parts.append(self.planner)
        if self.max_distance != PlannerOptions.max_distance:
            parts.append(f"range{self.max_distance:g}")
        return f"{self.task.id}_seed{self.seed}_{'-'.join(parts)}"

    def same_run(self, other: Mapping[str, Any]) -> bool:
        """True when the spec dict ``other`` describes this run (the carve rule is no part of a
        uniform run, which carves nothing).

        Raises
        ------
        KeyError, TypeError, ValueError
            When ``other`` is no spec at all (see :meth:`from_dict`).
        """
        theirs = RunSpec.from_dict(other)
        if self.sampler == "uniform":
            theirs = replace(theirs, carve=self.carve)
        return theirs == self

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "RunSpec":
        """Inverse of :meth:`to_dict`; also reads the specs of older run files (see
        ``_FIELDS_ADDED_LATER``)."""
        values = {**_FIELDS_ADDED_LATER, **data}
        values["task"] = TaskSpec(**values["task"])
        return cls(**values)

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
    strategy : ShrinkingSampling or None
        The sampler's knowledge at the end of the run (None for uniform): its carved region,
        its tree to save.
    wall_time_s : float
        From building the world to closing the planner.
    """

    spec: RunSpec
    world: World
    configurations: np.ndarray
    missions: list[MissionResult]
    strategy: ShrinkingSampling | None
    wall_time_s: float


def sampling_strategy(spec: RunSpec, world: World) -> ShrinkingSampling | None:
    """The sampler of ``spec`` in ``world``; None stands for OMPL's uniform sampler."""
    if spec.sampler == "uniform":
        return None
    from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions

    build = ShrinkingSampling if spec.sampler == "shrink" else ShrinkingSampling.oracle
    return build(world, ShrinkingSamplingOptions(carve=spec.carve), rng=spec.sampler_rng())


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
    strategy = sampling_strategy(spec, world)
    if tree is not None:
        if strategy is None:
            raise ValueError("the uniform sampler has no sample space to load a tree into")
        strategy.load_tree(tree)
    planner = MissionPlanner(world, spec.planner_options(), strategy)
    try:
        configurations = mission_configurations(world, spec.task.goals, spec.task.mission_rng(),
                                                lambda q: not planner.scene.in_collision(q))
        missions = planner.plan_sequence(configurations, spec.ompl_seed, progress, stop_requested)
    finally:
        planner.close()
    return RunResult(spec, world, configurations, missions, strategy, time.perf_counter() - began)
