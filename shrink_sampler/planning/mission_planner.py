"""Missions of OMPL's RRT* (or another of ``PLANNERS``) through a world, with the metrics the paper compares.

One :class:`MissionPlanner` holds one world: its pybullet scene, the compound state space and
the validity checker. Each mission gets a fresh planner (RRT*'s tree is not kept), except the
``ROADMAP_PLANNERS``, whose one planner keeps its roadmap across the missions (``clearQuery``
between them); whatever the sampling strategy has learned lives in the strategy and so
outlives missions. How each planner is built: :mod:`shrink_sampler.planning.ompl_planners`.

How each metric is counted (``MissionResult``):

- ``iterations``: RRT*'s own loop counter (``RRTstar::numIterations``). The termination
  condition is evaluated once at the top of every loop pass, so it doubles as an exact
  iteration budget. The roadmap planners report the roadmap iterations of this mission
  (``getIterationCount`` difference); PRM* also asks the termination condition inside its
  roadmap growth, so an iteration budget is approximate for it. Planners without a counter:
  termination checks minus one.
- ``rejected_nodes``: iterations whose new state did not enter the tree. RRT* adds the new
  state exactly when the motion from its nearest neighbour is valid, and nothing else removes
  or refuses vertices in the configuration used here (no pruning, no sample or new-state
  rejection), so this is ``iterations - (vertices - 1)``: every one of them failed a collision
  check. None for planners other than ``TREE_COUNTING_PLANNERS``.
- ``first_solution_iteration``: the 1-based iteration during which the first exact solution
  was found (OMPL's intermediate-solution callback fires inside that iteration); None if none.
  For the roadmap planners, counted as ``iterations`` is.
  An exact solution needs the goal state itself in the tree, so the first solution can only
  come on a goal-bias iteration; the goal-bias coin uses OMPL's RNG, which every sampler of a
  run shares, so paired differences of this metric are often exactly 0.
  The roadmap planners report no intermediate solutions: LazyPRM*'s first solution is seen at
  the first termination check after its best cost became finite (at most one roadmap iteration
  late); PRM* tells its best cost to nobody before ``solve`` returns, so its first solution is
  known only in missions stopped at the first solution (None otherwise, also when solved).
  RRT and RRTConnect report none either, and always stop at their first solution: its time is
  the end of ``solve``.
- ``first_solution_time_s`` / ``first_solution_cpu_s``: wall and process CPU time from the start
  of ``solve`` to that solution.
- ``time_split_first_s`` / ``time_split_s``: the seconds of pybullet, the motion validator, the
  validity checker, the sampler, carving and OMPL up to the first solution and over the whole
  mission (:mod:`shrink_sampler.planning.cpu_split`; ``time_split_first_s`` is None when
  unsolved), and ``time_split_calls`` the wrapped calls timed (the measuring overhead).
- ``cost_trace_s``: ``[CPU seconds, cost]`` of the first solution and of every better one after
  it (path length, in the objective's units), as OMPL's intermediate-solution callback reports
  them; LazyPRM*'s from its best cost polled at every termination check; a solution no callback
  reported (PRM*'s) at the end of the mission. Empty when unsolved.
- ``vertices``: vertices of the planner's graph at the end (for a kept roadmap: all missions' so
  far), ``roadmap_vertices_at_start`` those a kept roadmap had before the mission.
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
from shrink_sampler.errors import ConfigurationError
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
from shrink_sampler.planning import world_changes
from shrink_sampler.planning.cpu_split import TimeSplit
from shrink_sampler.planning.missions import mission_number
from shrink_sampler.planning.ompl_planners import make_objective, make_planner
from shrink_sampler.planning.planner_options import (
    FIRST_SOLUTION_PLANNERS,
    ROADMAP_PLANNERS,
    TREE_COUNTING_PLANNERS,
    PlannerOptions,
)
from shrink_sampler.robot.model import STATE_DIMENSION
from shrink_sampler.world import World
from shrink_sampler.world.changes import Changes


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
    ConfigurationError
        For a strategy that is :class:`OffTheClock` with a time budget in ``options``.
    """

    def __init__(self, world: World, options: PlannerOptions | None = None,
                 strategy: SamplingStrategy | None = None, scene: BulletScene | None = None) -> None:
        self.world = world
        self.options = options or PlannerOptions()
        if isinstance(strategy, OffTheClock) and self.options.time_budget_s is not None:
            raise ConfigurationError(f"the {strategy.name} sampler runs on iteration budgets only (its own checks "
                                     f"are kept off the clock), got time_budget_s={self.options.time_budget_s}")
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
        #: Exclusive timers of the mission's parts (see :mod:`shrink_sampler.planning.cpu_split`).
        self.time_split = TimeSplit()
        self.time_split.wrap(self.scene, ("collisions", "in_collision", "link_clearances", "some_link_clearances",
                                          "link_pair_clearances", "set_configuration"), "pybullet")
        self.time_split.wrap(self.checker, ("check_configuration",), "validity_checker")
        self.time_split.wrap(self.motion_validator, ("_check",), "motion_validator")
        # One objective for every mission: a kept roadmap planner holds on to the one it was set up with.
        self.objective = make_objective(self.space_information, self.options)
        #: The planner of the last mission; the roadmap planners plan every mission with it.
        self.planner: ob.Planner | None = None

    @property
    def sampler_name(self) -> str:
        return "uniform" if self.strategy is None else self.strategy.name

    @property
    def planner_range(self) -> float:
        """RRT*'s range: the option, or OMPL's default 0.2 x the space's maximum extent."""
        if self.options.max_distance is not None:
            return float(self.options.max_distance)
        return 0.2 * float(self.space.getMaximumExtent())

    @property
    def keeps_roadmap(self) -> bool:
        return self.options.planner in ROADMAP_PLANNERS

    def _mission_planner(self, pdef: ob.ProblemDefinition) -> ob.Planner:
        """A planner set up for ``pdef``: a new one, or the kept roadmap planner with its query cleared."""
        if self.keeps_roadmap and self.planner is not None:
            planner = self.planner
            planner.clearQuery()
            planner.setProblemDefinition(pdef)
            return planner
        planner = make_planner(self.space_information, self.options, self.planner_range)
        planner.setProblemDefinition(pdef)
        planner.setup()
        self.planner = planner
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
        ConfigurationError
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
                raise ConfigurationError(f"mission {self.missions_planned} {label} configuration "
                                         f"{np.round(state_to_array(state), 4).tolist()} is in collision ({hits})")
        seed_ompl(seed)
        if self.strategy is not None:
            self.strategy.begin_mission()
        pdef = ob.ProblemDefinition(self.space_information)
        pdef.setStartAndGoalStates(start_state, goal_state)
        pdef.setOptimizationObjective(self.objective)
        planner = self._mission_planner(pdef)
        vertices_at_start = self._vertices(planner) if self.keeps_roadmap else 0
        iterations_at_start = self._roadmap_iterations(planner)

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
        time_split = self.time_split
        time_split.start()
        split_first: list[dict[str, float]] = []
        strategy = self.strategy

        def split() -> dict[str, float]:
            if strategy is None:
                return time_split.split()
            return time_split.split(strategy.sampler_time_s, getattr(strategy, "carve_time_s", 0.0))

        def excluded() -> tuple[float, float]:
            """Wall and CPU seconds of the strategy's work this mission that is not planning."""
            if off_the_clock is None:
                return 0.0, 0.0
            return off_the_clock.excluded_time_s, off_the_clock.excluded_cpu_s

        cost_trace: list[list[float]] = []  # [CPU seconds, cost] of every better solution

        def on_solution(_planner, _states, cost) -> None:
            value = float(cost.value()) if cost is not None else math.nan
            if not first_solution:
                excluded_time, excluded_cpu = excluded()
                # A roadmap planner asks the termination condition more often than it iterates:
                # its iterations are its own counter's.
                at = (self._roadmap_iterations(planner) - iterations_at_start) if self.keeps_roadmap else iteration
                first_solution.extend((at, time.perf_counter() - began - excluded_time,
                                       time.process_time() - cpu_began - excluded_cpu))
                split_first.append(split())
                cost_trace.append([first_solution[2], value])
            elif not cost_trace or value < cost_trace[-1][1]:
                cost_trace.append([time.process_time() - cpu_began - excluded()[1], value])

        pdef.setIntermediateSolutionCallback(ob.ReportIntermediateSolutionFn(on_solution))

        on_iteration = self.strategy.on_iteration if self.strategy is not None else None
        interrupted = False
        # The roadmap planners call no intermediate-solution callback: LazyPRM*'s best cost is polled.
        best_cost = planner.getBestCost if self.options.planner == "LazyPRMstar" else None

        ended_by_condition = [False]

        def should_stop() -> bool:
            ended_by_condition[0] = stop = keep_going_or_stop()
            return stop

        def keep_going_or_stop() -> bool:
            nonlocal iteration, next_report, interrupted
            if stop_requested is not None and stop_requested():
                interrupted = True
                return True
            if best_cost is not None:
                value = float(best_cost())
                if math.isfinite(value) and (not cost_trace or value < cost_trace[-1][1]):
                    on_solution(None, None, ob.Cost(value))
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
            split_first.append(split())
        else:
            planner.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(should_stop)))
            if interrupted:
                raise MissionInterrupted(f"mission {mission_number(self.missions_planned)} was stopped "
                                         f"at iteration {iteration}")
        split_mission = split()
        excluded_time, excluded_cpu = excluded()
        planning_time = time.perf_counter() - began - excluded_time
        planning_cpu = time.process_time() - cpu_began - excluded_cpu
        counts = self.checker.counters.since(counters_before)

        data = ob.PlannerData(self.space_information)
        planner.getPlannerData(data)
        iterations = 0 if trivial else self._iterations(planner, iteration - ended_by_condition[0],
                                                             iterations_at_start)
        solved = bool(pdef.hasExactSolution())
        path: list[list[float]] = []
        path_length = None
        if solved:
            solution = pdef.getSolutionPath()
            path_length = float(solution.length())
            path = [state_to_array(solution.getState(i)).tolist() for i in range(solution.getStateCount())]
        if solved and not first_solution and (self.options.stop_at_first_solution or best_cost is not None
                                              or self.options.planner in FIRST_SOLUTION_PLANNERS):
            # A planner that reports no intermediate solutions and stopped at its first one.
            first_solution.extend((iterations, planning_time, planning_cpu))
            split_first.append(split_mission)
        if solved:
            final_cost = float(pdef.getSolutionPath().cost(self.objective).value())
            # LazyPRM*'s polled cost is printed to 6 digits: only a better solution counts.
            if not cost_trace or not final_cost >= cost_trace[-1][1] * (1.0 - 1e-6):
                # A solution no callback reported (a roadmap's, or RRT*'s last one): at the end.
                cost_trace.append([planning_cpu, final_cost])
        else:
            first_solution.clear()
            split_first.clear()
            cost_trace.clear()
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
            extra={"time_split_first_s": split_first[0] if split_first else None, "time_split_s": split_mission,
                   "time_split_calls": time_split.calls, "cost_trace_s": cost_trace,
                   "vertices": self._vertices(planner, data),
                   **({"roadmap_vertices_at_start": vertices_at_start} if self.keeps_roadmap else {}),
                   **(self.strategy.mission_metrics() if self.strategy is not None else {}),
                   **({f"certified_{k}": v for k, v in self.certified_validator.statistics.to_dict().items()}
                      if self.certified_validator is not None else {})},
        )
        remember_path = getattr(self.strategy, "remember_path", None)
        if solved and remember_path is not None:
            # Off the clock: the next missions' experience draws start from this path's states.
            remember_path(np.asarray(path, dtype=float))
        self.missions_planned += 1
        return result

    def plan_sequence(self, configurations: np.ndarray, seed: int,
                      progress: Callable[[str], None] | None = None,
                      stop_requested: Callable[[], bool] | None = None,
                      changes: Changes | None = None, on_change: str = "follow") -> list[MissionResult]:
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
        changes : Changes, optional
            World edits applied before missions (:mod:`shrink_sampler.planning.world_changes`,
            with ``on_change`` saying whether the knowledge follows them or is thrown away);
            every mission then reports ``world_signature`` and ``edits_applied``, and one whose
            start or goal collides in its world is reported unsolvable instead of planned.
        """
        configurations = np.asarray(configurations, dtype=float)
        if configurations.ndim != 2 or configurations.shape[0] < 2 or configurations.shape[1] != STATE_DIMENSION:
            raise ConfigurationError(f"configurations must have shape (m + 1, {STATE_DIMENSION}) with m >= 1, "
                                     f"got {configurations.shape}")
        results = []
        for k in range(len(configurations) - 1):
            if stop_requested is not None and stop_requested():
                break
            if changes is not None:
                edits = changes.edits_before(k)
                difference = world_changes.follow_world(self, self.world.with_edits(edits), on_change) if edits else None
                blocked = world_changes.blocked_endpoint(self, configurations[k], configurations[k + 1])
                if blocked is not None:
                    results.append(world_changes.unsolvable_result(self, configurations[k], configurations[k + 1],
                                                                   blocked))
                    results[-1].extra.update(world_changes.world_fields(self.world, difference))
                    continue
            try:
                result = self.plan(configurations[k], configurations[k + 1], mission_seed(seed, k), progress,
                                   stop_requested)
            except MissionInterrupted:
                break
            if changes is not None:
                result.extra.update(world_changes.world_fields(self.world, difference))
            results.append(result)
            if progress is not None:
                progress(f"{self.sampler_name}: mission {mission_number(k)}/{len(configurations) - 1} "
                         f"{'solved' if result.solved else 'not solved'} in {result.planning_time_s:.1f} s")
        return results

    def _iterations(self, planner: ob.Planner, passes: int, roadmap_iterations_at_start: int) -> int:
        """The mission's iterations; ``passes`` counts the termination checks that let the loop go on."""
        if hasattr(planner, "numIterations"):
            return int(planner.numIterations())
        if self.keeps_roadmap:
            return self._roadmap_iterations(planner) - roadmap_iterations_at_start
        # RRT and RRTConnect keep no counter: one termination check at the top of every pass.
        return max(passes, 0)

    def _roadmap_iterations(self, planner: ob.Planner) -> int:
        """A roadmap planner's iterations so far (all missions'); 0 for other planners."""
        return int(planner.getIterationCount()) if self.keeps_roadmap else 0

    def _vertices(self, planner: ob.Planner, data: ob.PlannerData | None = None) -> int:
        """Vertices of the planner's graph; a roadmap's milestones (its planner data leaves out
        milestones without edges)."""
        if self.keeps_roadmap:
            return int(planner.getMilestoneCountString())
        if data is None:
            data = ob.PlannerData(self.space_information)
            planner.getPlannerData(data)
        return int(data.numVertices())

    def _rejected_nodes(self, iterations: int, data: ob.PlannerData) -> int | None:
        if self.options.planner not in TREE_COUNTING_PLANNERS:
            # Two trees and a connect step, roadmaps, pruning: vertices are added and removed
            # other than one per accepted iteration, so the difference would not count rejections.
            return None
        return max(iterations - (int(data.numVertices()) - 1), 0)

    def close(self) -> None:
        self.time_split.unwrap()
        if self._owns_scene:
            self.scene.close()
