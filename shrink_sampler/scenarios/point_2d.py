"""The ``point-2d`` scenario: a point robot among boxes, the smallest user of ShrinkingSampler.

The robot is a point in a 10 m x 10 m square, a 2-D ``RealVectorStateSpace``; the obstacles
are axis-aligned boxes. The validity function knows its boxes: a state inside one is invalid,
and with the shrinking sampler that whole box is carved (a point inside a box collides, so
the box is exactly a set of certainly-colliding states). Missions run one after another,
each a fresh RRT* (or RRT) from the previous goal to the next; the carved space carries over.

Everything here is plain OMPL plus :class:`ShrinkingSampler`; no pybullet.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter import ob, og
from shrink_sampler.ompl_adapter.drop_in_sampler import ShrinkingSampler
from shrink_sampler.ompl_adapter.seeding import mission_seed, seed_ompl
from shrink_sampler.validation import require_integer
from shrink_sampler.world.voronoi_rooms import MAX_SEED

NAME = "point-2d"
SAMPLERS = ("uniform", "shrink")
PLANNERS = ("RRTstar", "RRT")

#: Side of the square the point moves in (m).
SIDE = 10.0
#: Goals are at least this far from the previous one (m), so missions cross the square.
MIN_MISSION_DISTANCE = 4.0
#: Candidate points drawn before the waypoints are given up on.
WAYPOINT_TRIES = 10_000


@dataclass(frozen=True)
class Point2dOptions:
    """How the world and the missions are made.

    Attributes
    ----------
    boxes : int
        Obstacles, placed at random (they may overlap).
    box_sizes : (float, float)
        Range of a box's side lengths (m), drawn per side.
    iterations : int
        Planner iterations per mission (termination-condition calls).
    time_limit_s : float
        Wall-time cap per mission.
    planner : str
        ``RRTstar`` or ``RRT``.
    depth : int
        Tree depth of the shrinking sampler (2**depth cells per axis).
    resolution : float
        Motion-check step as a fraction of the square's diagonal.
    """

    boxes: int = 16
    box_sizes: tuple[float, float] = (0.8, 2.5)
    iterations: int = 1000
    time_limit_s: float = 30.0
    planner: str = "RRTstar"
    depth: int = 8
    resolution: float = 0.002

    def __post_init__(self) -> None:
        if isinstance(self.boxes, bool) or not isinstance(self.boxes, int) or self.boxes < 0:
            raise ValueError(f"boxes must be an integer >= 0, got {self.boxes!r}")
        low, high = (float(v) for v in self.box_sizes)
        if not (0 < low <= high < SIDE / 2):
            raise ValueError(f"box_sizes must satisfy 0 < low <= high < {SIDE / 2}, got {self.box_sizes}")
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, int) or self.iterations < 1:
            raise ValueError(f"iterations must be a positive integer, got {self.iterations!r}")
        if not (self.time_limit_s > 0 and math.isfinite(self.time_limit_s)):
            raise ValueError(f"time_limit_s must be positive, got {self.time_limit_s}")
        if self.planner not in PLANNERS:
            raise ValueError(f"planner must be one of {PLANNERS}, got {self.planner!r}")
        if not (0 < self.resolution < 0.1):
            raise ValueError(f"resolution must lie in (0, 0.1), got {self.resolution}")


def make_boxes(options: Point2dOptions, rng: np.random.Generator) -> np.ndarray:
    """Obstacles as rows (xmin, ymin, xmax, ymax), inside the square."""
    size = rng.uniform(*options.box_sizes, size=(options.boxes, 2))
    low = rng.uniform(0.0, 1.0, size=(options.boxes, 2)) * (SIDE - size)
    return np.hstack([low, low + size])


def inside_any(boxes: np.ndarray, point: np.ndarray) -> np.ndarray:
    """For points (n, 2): inside (closed) some box?"""
    point = np.atleast_2d(point)
    inside = ((boxes[None, :, :2] <= point[:, None, :]) & (point[:, None, :] <= boxes[None, :, 2:])).all(axis=2)
    return inside.any(axis=1)


def make_waypoints(boxes: np.ndarray, goals: int, rng: np.random.Generator) -> np.ndarray:
    """Start and ``goals`` goals (goals + 1, 2), free, each far enough from the one before."""
    points = []
    for _ in range(WAYPOINT_TRIES):
        if len(points) == goals + 1:
            return np.array(points)
        candidate = rng.uniform(0.0, SIDE, size=2)
        if inside_any(boxes, candidate)[0]:
            continue
        if points and np.linalg.norm(candidate - points[-1]) < MIN_MISSION_DISTANCE:
            continue
        points.append(candidate)
    raise ValueError(f"found only {len(points)} of {goals + 1} free waypoints in {WAYPOINT_TRIES} tries: the boxes "
                     "leave too little free space")


def run(sampler: str = "shrink", goals: int = 3, seed: int = 0,
        options: Point2dOptions | None = None, motion_check: str = "discrete") -> dict[str, Any]:
    """Plan ``goals`` successive missions in the world of ``seed`` with one sampler.

    Parameters
    ----------
    sampler : {"uniform", "shrink"}
        OMPL's own uniform sampler, or a :class:`ShrinkingSampler` that carves every box hit.
    goals : int >= 1
    seed : int
        Fixes the boxes, the start and goals (the same for both samplers) and the planners'
        randomness.
    options : Point2dOptions, optional
    motion_check : {"discrete"}
        Only OMPL's discrete check: the validity function is plain Python, with no clearance
        to ask (certified checks need a pybullet scene).

    Returns
    -------
    dict
        JSON-ready: ``scenario``, ``sampler``, ``seed``, ``options``, ``boxes``, ``waypoints``,
        ``missions`` (one dict each: ``solved``, ``rejected_nodes`` = iterations whose new
        state did not enter the tree, ``iterations``, ``collision_checks``, ``collisions``,
        ``planning_time_s`` (wall), ``planning_cpu_s``, ``path_length``, ``path`` (the
        waypoints), and for shrink ``free_fraction`` and ``sampler_used``) and ``totals``
        (rejected nodes, solved and all missions, planning wall and CPU time).
    """
    if sampler not in SAMPLERS:
        raise ConfigurationError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    if isinstance(goals, bool) or not isinstance(goals, int) or goals < 1:
        raise ConfigurationError(f"goals must be a positive integer, got {goals!r}")
    if motion_check != "discrete":
        raise ConfigurationError(f"point-2d checks motions discretely only (its validity function is plain Python, with no "
                         f"clearance to ask), got motion_check {motion_check!r}")
    seed = require_integer("seed", seed, 0, MAX_SEED)
    options = options or Point2dOptions()
    rng = np.random.default_rng([int(seed), 2])
    boxes = make_boxes(options, rng)
    waypoints = make_waypoints(boxes, goals, rng)

    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, SIDE)
    space.setup()
    shrinking = None
    if sampler == "shrink":
        shrinking = ShrinkingSampler(space, tracked=(0, 1), depth=options.depth,
                                     rng=np.random.default_rng([int(seed), 3]))
        space.setStateSamplerAllocator(shrinking.allocator())

    counts = {"checks": 0, "collisions": 0}
    box_rows = boxes.tolist()  # plain floats: the validity function is the hot path

    def is_valid(state) -> bool:
        counts["checks"] += 1
        x, y = state[0], state[1]
        for index, (xmin, ymin, xmax, ymax) in enumerate(box_rows):
            if xmin <= x <= xmax and ymin <= y <= ymax:
                counts["collisions"] += 1
                if shrinking is not None:
                    shrinking.carve_box(boxes[index, :2], boxes[index, 2:])
                return False
        return True

    information = ob.SpaceInformation(space)
    information.setStateValidityChecker(ob.StateValidityCheckerFn(is_valid))
    information.setStateValidityCheckingResolution(options.resolution)
    information.setup()

    missions = [{"mission": k, **_plan_mission(information, space, waypoints[k], waypoints[k + 1], options,
                                               mission_seed(seed, k), counts, shrinking)}
                for k in range(goals)]
    return {
        "scenario": NAME,
        "sampler": sampler,
        "seed": int(seed),
        "motion_check": motion_check,
        "options": {**asdict(options), "box_sizes": list(options.box_sizes)},
        "boxes": boxes.tolist(),
        "waypoints": waypoints.tolist(),
        "missions": missions,
        "totals": {
            "rejected_nodes": sum(m["rejected_nodes"] for m in missions),
            "solved": sum(m["solved"] for m in missions),
            "missions": len(missions),
            "planning_time_s": sum(m["planning_time_s"] for m in missions),
            "planning_cpu_s": sum(m["planning_cpu_s"] for m in missions),
        },
    }


def _plan_mission(information: ob.SpaceInformation, space: ob.RealVectorStateSpace, start: np.ndarray,
                  goal: np.ndarray, options: Point2dOptions, seed: int, counts: dict[str, int],
                  shrinking: ShrinkingSampler | None) -> dict[str, Any]:
    seed_ompl(seed)
    start_state, goal_state = ob.State(space), ob.State(space)
    for state, point in ((start_state, start), (goal_state, goal)):
        state[0], state[1] = float(point[0]), float(point[1])
    problem = ob.ProblemDefinition(information)
    problem.setStartAndGoalStates(start_state, goal_state)
    planner = getattr(og, options.planner)(information)
    planner.setProblemDefinition(problem)
    planner.setup()

    calls = 0
    began = time.perf_counter()

    def should_stop() -> bool:
        nonlocal calls
        calls += 1
        return calls > options.iterations or time.perf_counter() - began > options.time_limit_s

    checks_before, collisions_before = counts["checks"], counts["collisions"]
    cpu_began = time.process_time()
    planner.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(should_stop)))
    planning_time = time.perf_counter() - began
    planning_cpu = time.process_time() - cpu_began
    # RRT* counts its iterations; RRT keeps no counter, and the last termination check ended its loop.
    iterations = int(planner.numIterations()) if hasattr(planner, "numIterations") else max(calls - 1, 0)
    data = ob.PlannerData(information)
    planner.getPlannerData(data)
    solved = bool(problem.hasExactSolution())
    path = problem.getSolutionPath() if solved else None
    mission: dict[str, Any] = {
        "solved": solved,
        "rejected_nodes": max(iterations - (int(data.numVertices()) - 1), 0),
        "iterations": iterations,
        "collision_checks": counts["checks"] - checks_before,
        "collisions": counts["collisions"] - collisions_before,
        "planning_time_s": planning_time,
        "planning_cpu_s": planning_cpu,
        "path_length": float(path.length()) if solved else None,
        "path": [[path.getState(i)[0], path.getState(i)[1]] for i in range(path.getStateCount())] if solved else [],
    }
    if shrinking is not None:
        mission["free_fraction"] = shrinking.free_fraction
        mission["sampler_used"] = shrinking.check(planner).used
    return mission
