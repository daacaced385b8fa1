"""Missions of OMPL's RRT* through a world, with the metrics the paper compares.

One :class:`MissionPlanner` holds one world: its pybullet scene, the compound state space and
the validity checker. Each mission gets a fresh planner (RRT*'s tree is not kept), while
whatever the sampling strategy has learned lives in the strategy and so outlives missions.

How each metric is counted (``MissionResult``):

- ``iterations``: RRT*'s own loop counter (``RRTstar::numIterations``). The termination
  condition is evaluated once at the top of every loop pass, so it doubles as an exact
  iteration budget.
- ``rejected_nodes``: iterations whose new state did not enter the tree. RRT* adds the new
  state exactly when the motion from its nearest neighbour is valid, and nothing else removes
  or refuses vertices in the configuration used here (no pruning, no sample or new-state
  rejection), so this is ``iterations - (vertices - 1)``: every one of them failed a collision
  check.
- ``first_solution_iteration``: the 1-based iteration during which the first exact solution
  was found (OMPL's intermediate-solution callback fires inside that iteration); None if none.
  An exact solution needs the goal state itself in the tree, so the first solution can only
  come on a goal-bias iteration; the goal-bias coin uses OMPL's RNG, which every sampler of a
  run shares, so paired differences of this metric are often exactly 0.
- ``first_solution_time_s`` / ``first_solution_cpu_s``: wall and process CPU time from the start
  of ``solve`` to that solution.
- ``rewires``: vertices whose parent RRT* changed to the new state, counted by the instrumented
  motion validator (:mod:`shrink_sampler.ompl_adapter.motion_validator`), with
  ``rewire_checks`` (attempts) and ``motion_checks`` (every motion check); ``rejected_invalid_state``
  and ``rejected_failed_motion`` split ``rejected_nodes`` by whether the new state itself
  collided, and ``rejected_state_groups`` counts the robot link groups of those new states.
- ``range``: RRT*'s range actually used (OMPL's default, 0.2 x the space's maximum extent,
  unless set).
- ``path_length``: length of the final exact solution in OMPL's metric on SE2 x R^3 x SO2
  (``PathGeometric.length()``, wrap-aware); None if not solved.
- ``collision_checks``: configurations the validity checker examined during the mission
  (motion checks included), and the collision counts beside it.
- ``planning_time_s``: wall time of ``solve``; ``planning_cpu_s`` the process CPU time of the
  same call, which other load on the machine does not inflate. A strategy whose own work is
  not planning (:class:`OffTheClock`: the ceiling samplers' own collision checks) has that
  work's seconds subtracted from both, and from the first-solution times.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
from shrink_sampler.collision.reports import CollisionReport
from shrink_sampler.ompl_adapter.bindings import ob, og
from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionValidator
from shrink_sampler.ompl_adapter.motion_clearances import RoomsClearances
from shrink_sampler.ompl_adapter.motion_validator import InstrumentedMotionValidator
from shrink_sampler.ompl_adapter.seeding import mission_seed, seed_ompl
from shrink_sampler.ompl_adapter.state_sampler import SamplingKnowledge, state_sampler_allocator
from shrink_sampler.ompl_adapter.state_space import (
    StateSpaceOptions,
    array_to_state,
    make_state_space,
    state_to_array,
)
from shrink_sampler.ompl_adapter.validity_checker import PybulletValidityChecker
from shrink_sampler.planning.missions import mission_number
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.robot.model import STATE_DIMENSION
from shrink_sampler.world import World


class SamplingStrategy(SamplingKnowledge, Protocol):
    """What a sampler plug-in offers the planner (the uniform baseline is ``None``).

    Its draws reach OMPL through :func:`state_sampler_allocator`; the rest are the hooks the
    planner calls.
    """

    name: str

    def on_collision(self, reports: list[CollisionReport]) -> None:
        """Learn from the collisions of one configuration."""

    def begin_mission(self) -> None:
        """Reset per-mission counters."""

    def on_iteration(self, iteration: int) -> None:
        """Called at the top of every planner iteration (1-based)."""

    def mission_metrics(self) -> dict[str, Any]:
        """Extra per-mission fields for :class:`MissionResult`."""


@runtime_checkable
class OffTheClock(Protocol):
    """A strategy part of whose work is no part of planning: the hook that keeps it off the clock.

    The ceiling samplers (:mod:`shrink_sampler.planning.ceiling_samplers`) check their draws in a
    pybullet scene of their own; that is the measuring stick's cost, not the planner's. The two
    counters hold the wall and process CPU seconds of that work since ``begin_mission``;
    :class:`MissionPlanner` subtracts them from ``planning_time_s`` / ``planning_cpu_s`` and from
    the first-solution times. Such a strategy runs on iteration budgets only: a CPU-time budget
    would either charge it the checks it is excused from or hand it time for free.
    """

    excluded_time_s: float
    excluded_cpu_s: float


@dataclass
class MissionResult:
    """Outcome of one mission; see the module docstring for how each field is counted."""

    mission: int
    sampler: str
    solved: bool
    first_solution_iteration: int | None
    rejected_nodes: int | None
    path_length: float | None
    iterations: int
    planning_time_s: float
    planning_cpu_s: float
    collision_checks: int
    collisions: int
    base_collisions: int
    arm_collisions: int
    self_collisions: int
    start: list[float]
    goal: list[float]
    path: list[list[float]] = field(default_factory=list, repr=False)
    first_solution_time_s: float | None = None
    first_solution_cpu_s: float | None = None
    range: float | None = None
    motion_checks: int = 0
    rewires: int = 0
    rewire_checks: int = 0
    parent_checks: int = 0
    rejected_invalid_state: int = 0
    rejected_failed_motion: int = 0
    rejected_state_groups: dict[str, int] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self, include_path: bool = True) -> dict[str, Any]:
        """Plain JSON-ready dict; the sampler's extra fields are merged in at the top level."""
        data = asdict(self)
        extra = data.pop("extra")
        if not include_path:
            data.pop("path")
        data.update(extra)
        return data

    def path_array(self) -> np.ndarray:
        """The solution path, shape (m, 7); empty (0, 7) when not solved."""
        return np.asarray(self.path, dtype=float).reshape(-1, STATE_DIMENSION)


class MissionInterrupted(Exception):
    """A mission stopped because its ``stop_requested()`` turned true; nothing of it is kept.

    What the sampler learned during it stays learned (carving is sound whenever it stops).
    """


class MissionPlanner:
    """Plans successive missions in one world with one sampling strategy.

    Parameters
    ----------
    world : World
    options : PlannerOptions, optional
    strategy : SamplingStrategy or None
        None plans with OMPL's own uniform sampler.
    scene : BulletScene or None
        Reuse an existing scene (the planner then does not close it).

    Raises
    ------
    ValueError
        For a strategy that is :class:`OffTheClock` with a time budget in ``options``.
    """

    def __init__(self, world: World, options: PlannerOptions | None = None,
                 strategy: SamplingStrategy | None = None, scene: BulletScene | None = None) -> None:
        self.world = world
        self.options = options or PlannerOptions()
        if isinstance(strategy, OffTheClock) and self.options.time_budget_s is not None:
            raise ValueError(f"the {strategy.name} sampler runs on iteration budgets only (its own checks are "
                             f"kept off the clock), got time_budget_s={self.options.time_budget_s}")
        self.strategy = strategy
        self._owns_scene = scene is None
        self.scene = scene if scene is not None else BulletScene(world, BulletSceneOptions())
        self.space = make_state_space(StateSpaceOptions(bounds=world.bounds,
                                                        longest_valid_segment=self.options.longest_valid_segment))
        if strategy is not None:
            self.space.setStateSamplerAllocator(ob.StateSamplerAllocator(state_sampler_allocator(strategy)))
        self.space_information = ob.SpaceInformation(self.space)
        self.checker = PybulletValidityChecker(self.space_information, self.scene)
        if strategy is not None:
            self.checker.add_collision_listener(strategy.on_collision)
        self.space_information.setStateValidityChecker(self.checker)
        #: The certified motion check when ``options.motion_check`` asks for it (its statistics).
        self.certified_validator = (CertifiedMotionValidator(self.space_information,
                                                             RoomsClearances(self.scene, self.checker),
                                                             known_collision=getattr(strategy, "is_carved", None))
                                    if self.options.motion_check == "certified" else None)
        self.motion_validator = InstrumentedMotionValidator(
            self.space_information, lambda: self.checker.counters.checks, lambda: self.checker.last_reports,
            self.certified_validator)
        self.space_information.setMotionValidator(self.motion_validator)
        self.space_information.setup()
        self.missions_planned = 0

    @property
    def sampler_name(self) -> str:
        return "uniform" if self.strategy is None else self.strategy.name

    @property
    def planner_range(self) -> float:
        """RRT*'s range: the option, or OMPL's default 0.2 x the space's maximum extent."""
        if self.options.max_distance is not None:
            return float(self.options.max_distance)
        return 0.2 * float(self.space.getMaximumExtent())

    def _make_planner(self) -> ob.Planner:
        name = self.options.planner
        planner = getattr(og, name)(self.space_information)
        planner.setRange(self.planner_range)
        if name != "RRTConnect":
            planner.setGoalBias(self.options.goal_bias)
        return planner

    def plan(self, start: np.ndarray, goal: np.ndarray, seed: int,
             progress: Callable[[str], None] | None = None,
             stop_requested: Callable[[], bool] | None = None) -> MissionResult:
        """Plan from ``start`` to ``goal`` (each (7,)) within the iteration budget.

        A goal that the start already satisfies is solved at once (0 iterations, a two-state
        path of length ~0, ``first_solution_iteration`` 0).

        ``stop_requested`` is asked at every RRT* iteration (OMPL's termination condition,
        Python code, runs once per iteration even while ``solve`` runs in C++): when it answers
        True the mission ends at once and :class:`MissionInterrupted` is raised.

        Raises
        ------
        ValueError
            When the start or the goal is out of bounds or in collision.
        MissionInterrupted
            When ``stop_requested()`` turned true during the mission.
        """
        start_state = array_to_state(self.space, start)
        goal_state = array_to_state(self.space, goal)
        for label, state in (("start", start_state), ("goal", goal_state)):
            reports = self.scene.collisions(state_to_array(state))
            if reports:
                hits = ", ".join(sorted({f"{r.robot_link} hits {r.obstacle}" for r in reports}))
                raise ValueError(f"mission {self.missions_planned} {label} configuration "
                                 f"{np.round(state_to_array(state), 4).tolist()} is in collision ({hits})")
        seed_ompl(seed)
        if self.strategy is not None:
            self.strategy.begin_mission()
        pdef = ob.ProblemDefinition(self.space_information)
        pdef.setStartAndGoalStates(start_state, goal_state)
        planner = self._make_planner()
        planner.setProblemDefinition(pdef)
        planner.setup()

        iteration = 0
        first_solution: list[float] = []  # [iteration, wall seconds, CPU seconds]
        budget = self.options.iterations if self.options.iterations is not None else math.inf
        cpu_budget = self.options.time_budget_s if self.options.time_budget_s is not None else math.inf
        time_limit = self.options.time_limit_s
        motion_validator = self.motion_validator
        motion_validator.reset()
        began = time.perf_counter()
        cpu_began = time.process_time()
        next_report = began + 5.0

        off_the_clock = self.strategy if isinstance(self.strategy, OffTheClock) else None

        def excluded() -> tuple[float, float]:
            """Wall and CPU seconds of the strategy's work this mission that is not planning."""
            if off_the_clock is None:
                return 0.0, 0.0
            return off_the_clock.excluded_time_s, off_the_clock.excluded_cpu_s

        def on_solution(_planner, _states, _cost) -> None:
            if not first_solution:
                excluded_time, excluded_cpu = excluded()
                first_solution.extend((iteration, time.perf_counter() - began - excluded_time,
                                       time.process_time() - cpu_began - excluded_cpu))

        pdef.setIntermediateSolutionCallback(ob.ReportIntermediateSolutionFn(on_solution))

        on_iteration = self.strategy.on_iteration if self.strategy is not None else None
        interrupted = False

        def should_stop() -> bool:
            nonlocal iteration, next_report, interrupted
            if stop_requested is not None and stop_requested():
                interrupted = True
                return True
            iteration += 1
            motion_validator.begin_iteration()
            if iteration > budget or time.process_time() - cpu_began > cpu_budget:
                return True
            if on_iteration is not None:
                on_iteration(iteration)
            now = time.perf_counter()
            if now > next_report and progress is not None:
                of = f"/{budget}" if self.options.iterations is not None else ""
                progress(f"  mission {mission_number(self.missions_planned)}: iteration {iteration}{of}")
                next_report = now + 5.0
            return now - began > time_limit

        counters_before = self.checker.counters.copy()
        # RRT* only tests new vertices against the goal, so a start that already satisfies it
        # (within the goal's threshold) would never count as solved: it is, at once, by a path of
        # length ~0 (OMPL's RRT behaves so too).
        trivial = bool(pdef.getGoal().isSatisfied(start_state()))
        if trivial:
            pdef.addSolutionPath(og.PathGeometric(self.space_information, start_state(), goal_state()))
            first_solution.extend((0, 0.0, 0.0))
        else:
            planner.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(should_stop)))
            if interrupted:
                raise MissionInterrupted(f"mission {mission_number(self.missions_planned)} was stopped "
                                         f"at iteration {iteration}")
        excluded_time, excluded_cpu = excluded()
        planning_time = time.perf_counter() - began - excluded_time
        planning_cpu = time.process_time() - cpu_began - excluded_cpu
        counts = self.checker.counters.since(counters_before)

        data = ob.PlannerData(self.space_information)
        planner.getPlannerData(data)
        iterations = 0 if trivial else self._iterations(planner, iteration)
        solved = bool(pdef.hasExactSolution())
        path: list[list[float]] = []
        path_length = None
        if solved:
            solution = pdef.getSolutionPath()
            path_length = float(solution.length())
            path = [state_to_array(solution.getState(i)).tolist() for i in range(solution.getStateCount())]
        if not solved or not first_solution:
            first_solution.clear()
        result = MissionResult(
            mission=self.missions_planned,
            sampler=self.sampler_name,
            solved=solved,
            first_solution_iteration=int(first_solution[0]) if first_solution else None,
            rejected_nodes=0 if trivial else self._rejected_nodes(iterations, data),
            path_length=path_length,
            iterations=iterations,
            planning_time_s=planning_time,
            planning_cpu_s=planning_cpu,
            collision_checks=counts.checks,
            collisions=counts.collisions,
            base_collisions=counts.base_collisions,
            arm_collisions=counts.arm_collisions,
            self_collisions=counts.self_collisions,
            start=[float(v) for v in state_to_array(start_state)],
            goal=[float(v) for v in state_to_array(goal_state)],
            path=path,
            first_solution_time_s=first_solution[1] if first_solution else None,
            first_solution_cpu_s=first_solution[2] if first_solution else None,
            range=self.planner_range,
            **self.motion_validator.counters.to_dict(),
            extra={**(self.strategy.mission_metrics() if self.strategy is not None else {}),
                   **({f"certified_{k}": v for k, v in self.certified_validator.statistics.to_dict().items()}
                      if self.certified_validator is not None else {})},
        )
        self.missions_planned += 1
        return result

    def plan_sequence(self, configurations: np.ndarray, seed: int,
                      progress: Callable[[str], None] | None = None,
                      stop_requested: Callable[[], bool] | None = None) -> list[MissionResult]:
        """Plan mission k from ``configurations[k]`` to ``configurations[k + 1]`` for every k.

        With ``stop_requested``, asked before each mission and at every iteration (see
        :meth:`plan`), the sequence ends early once it answers True: the list then holds the
        missions finished before, and the one it stopped is dropped.

        Parameters
        ----------
        configurations : (m + 1, 7) float array
            Start, then the successive goals (see :func:`mission_configurations`).
        seed : int
            Mission k seeds OMPL with ``mission_seed(seed, k)``, so a mission's randomness does
            not depend on how the earlier ones went.
        """
        configurations = np.asarray(configurations, dtype=float)
        if configurations.ndim != 2 or configurations.shape[0] < 2 or configurations.shape[1] != STATE_DIMENSION:
            raise ValueError(f"configurations must have shape (m + 1, {STATE_DIMENSION}) with m >= 1, "
                             f"got {configurations.shape}")
        results = []
        for k in range(len(configurations) - 1):
            if stop_requested is not None and stop_requested():
                break
            try:
                result = self.plan(configurations[k], configurations[k + 1], mission_seed(seed, k), progress,
                                   stop_requested)
            except MissionInterrupted:
                break
            results.append(result)
            if progress is not None:
                progress(f"{self.sampler_name}: mission {mission_number(k)}/{len(configurations) - 1} "
                         f"{'solved' if result.solved else 'not solved'} in {result.planning_time_s:.1f} s")
        return results

    def _iterations(self, planner: ob.Planner, ptc_calls: int) -> int:
        if hasattr(planner, "numIterations"):
            return int(planner.numIterations())
        # RRT and RRTConnect keep no counter; the last termination check ended the loop.
        return max(ptc_calls - 1, 0)

    def _rejected_nodes(self, iterations: int, data: ob.PlannerData) -> int | None:
        if self.options.planner == "RRTConnect":
            # Two trees and a connect step: an iteration can add several vertices, so the
            # difference would not count rejections. Not a metric for that planner.
            return None
        return max(iterations - (int(data.numVertices()) - 1), 0)

    def close(self) -> None:
        if self._owns_scene:
            self.scene.close()
