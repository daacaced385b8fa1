"""Scenario ``arm-shelf``: a KUKA iiwa reaching between shelf boards and boxes.

The scene, built as a user would in a pybullet client of its own: the iiwa of ``pybullet_data``
(``kuka_iiwa/model.urdf``; yourdfpy reads its collision meshes, which pybullet turns into convex
hulls) stands on a floor 0.55 m in front of a shelf of two boards (at 0.25 and 0.85 m), two
sides and a back, with two boxes on the lower board and one on the top; floor, shelf and boxes
are one static body (:func:`shelf_boxes`).

The C-space is the arm's 7 joints as an OMPL ``RealVectorStateSpace(7)`` bounded by the URDF
limits. Missions go from the upright home pose through ``goals`` successive goals (valid
configurations reaching into the shelf: :func:`goal_configurations`), planned by RRT* within an
iteration budget each. Sampler ``uniform`` is OMPL's own; ``shrink`` is the shrinking sampler,
into which every box certified by the generic penetration certificate
(:mod:`shrink_sampler.carving.penetration_certificate`) is carved, its knowledge kept over the
missions of a run.

Tracked joints: 1 to 6 by default. The sample-space tree holds at most 6 dimensions (a last-level
node's voxel children are the bits of one uint64), and joint 7 turns link 7 alone, so leaving it
out only loses the certificates of link 7's collisions (an untracked joint moves that link).

Pairing: the goals depend on the seed alone (``default_rng([seed, 1])``), and mission k seeds
OMPL with ``mission_seed(seed, k)`` for both samplers, so the two samplers of one seed plan the
same missions; the shrinking sampler draws from ``default_rng([seed, 2])``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from shrink_sampler.carving.penetration_certificate import (
    PenetrationCertificate,
    PenetrationCertificateOptions,
    boxes_within_bounds,
)
from shrink_sampler.collision.reports import RobotCollisionReport
from shrink_sampler.collision.robot_checker import RobotCollisionChecker
from shrink_sampler.collision.scene_building import (
    add_static_boxes,
    connect_client,
    inverse_kinematics,
    load_robot,
    pybullet_data_path,
)
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter.bindings import ob, og
from shrink_sampler.ompl_adapter.certified_motion_validator import (
    CertifiedMotionValidator,
)
from shrink_sampler.ompl_adapter.drop_in_sampler import ShrinkingSampler
from shrink_sampler.ompl_adapter.motion_clearances import RobotClearances
from shrink_sampler.ompl_adapter.robot_validity_checker import RobotValidityChecker
from shrink_sampler.ompl_adapter.seeding import mission_seed, seed_ompl
from shrink_sampler.planning.planner_options import MOTION_CHECKS
from shrink_sampler.robot.kinematic_chain import KinematicChain
from shrink_sampler.tree.voxel_blocks import VoxelBlock, voxel_aligned_box
from shrink_sampler.validation import require_integer
from shrink_sampler.world.voronoi_rooms import MAX_SEED

__all__ = ["ROBOT_URDF", "JOINT_NAMES", "SAMPLERS", "HOME", "ArmShelfOptions", "ArmShelfScene", "shelf_boxes",
           "goal_regions", "goal_configurations", "voxel_aligned_box", "VoxelBlock", "run"]

ROBOT_URDF = "kuka_iiwa/model.urdf"
JOINT_NAMES: tuple[str, ...] = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
SAMPLERS = ("uniform", "shrink")
#: The start of every run: the arm upright, clear of the shelf.
HOME = np.zeros(7)
#: Link whose frame origin must lie in a goal region at a goal.
FLANGE_LINK = "lbr_iiwa_link_7"

#: Rest pose of the goals' inverse kinematics: leaning towards the shelf, elbow up.
REACH_REST = np.array([0.0, 0.6, 0.0, -1.4, 0.0, 0.8, 0.0])

# Shelf geometry, metres: the robot stands at the origin, the shelf in front of it along +x.
_BOARD = 0.02
_FRONT, _BACK, _HALF_WIDTH = 0.55, 0.90, 0.50
_BOARD_HEIGHTS = (0.25, 0.85)
#: Boxes standing on the boards: (centre x, centre y, board index, half extents).
_ITEMS = ((0.75, -0.25, 0, (0.06, 0.06, 0.08)), (0.70, 0.20, 0, (0.05, 0.10, 0.05)),
          (0.72, 0.00, 1, (0.06, 0.12, 0.06)))
#: Clearance kept between a goal's flange and the boards and sides.
_GOAL_CLEARANCE = 0.06


def shelf_boxes() -> tuple[np.ndarray, np.ndarray]:
    """The floor, boards, sides, back and the boxes on the boards: centres and half extents (k, 3)."""
    depth_centre, half_depth = 0.5 * (_FRONT + _BACK), 0.5 * (_BACK - _FRONT)
    top = _BOARD_HEIGHTS[-1]
    # The floor's top lies 5 mm below the robot's base, which stands on z = 0.
    boxes = [((0.3, 0.0, -0.015), (1.0, 1.0, 0.01))]
    boxes += [((depth_centre, 0.0, z), (half_depth, _HALF_WIDTH, 0.5 * _BOARD)) for z in _BOARD_HEIGHTS]
    boxes += [((depth_centre, y, 0.5 * top), (half_depth, 0.5 * _BOARD, 0.5 * top)) for y in (-_HALF_WIDTH, _HALF_WIDTH)]
    boxes.append(((_BACK, 0.0, 0.5 * top), (0.5 * _BOARD, _HALF_WIDTH, 0.5 * top)))
    for x, y, board, half in _ITEMS:
        boxes.append(((x, y, _BOARD_HEIGHTS[board] + 0.5 * _BOARD + half[2]), half))
    centres, halves = zip(*boxes)
    return np.array(centres, dtype=float), np.array(halves, dtype=float)


def goal_regions() -> list[tuple[np.ndarray, np.ndarray]]:
    """Where a goal's flange may lie (low, high corners): just inside the compartment between
    the boards, in the shelf's front 12 cm, clear of the boards and sides by the goal clearance.

    (A second region above the top board made most missions fail within budgets of thousands
    of RRT* iterations, for either sampler.)
    """
    inner = 0.5 * _BOARD + _GOAL_CLEARANCE
    bottom, top = _BOARD_HEIGHTS
    return [(np.array([_FRONT - 0.03, -_HALF_WIDTH + inner, bottom + inner]),
             np.array([_FRONT + 0.12, _HALF_WIDTH - inner, top - inner]))]


@dataclass(frozen=True)
class ArmShelfOptions:
    """How the arm-shelf missions are planned.

    Attributes
    ----------
    max_distance : float
        RRT*'s range (radians, the joint space's Euclidean metric).
    resolution : float
        Largest step between two states checked along a motion (radians). At the arm's reach
        of about 1.2 m, 0.04 moves no point more than 5 cm, less than a link's width (about
        12 cm) plus a board's thickness, so no link can step through a board.
    goal_bias : float
        Probability of sampling the goal.
    tracked : tuple of int
        Joints (0-based) the shrinking sampler tracks; at most 6 (see the module docstring).
    depth : int
        Tree depth of the shrinking sampler: 2**depth voxels per tracked joint.
    margin : float
        Certificate margin, metres.
    time_limit_s : float
        Wall-time cap per mission on top of the iteration budget.
    """

    max_distance: float = 0.5
    resolution: float = 0.04
    goal_bias: float = 0.1
    tracked: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
    depth: int = 8
    margin: float = 0.005
    time_limit_s: float = 300.0

    def __post_init__(self) -> None:
        for name in ("max_distance", "resolution", "time_limit_s"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"{name} must be a positive number, got {value!r}")
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError(f"goal_bias must lie in [0, 1], got {self.goal_bias}")
        tracked = tuple(int(i) for i in self.tracked)
        if not tracked or len(set(tracked)) != len(tracked) or not all(0 <= i < 7 for i in tracked):
            raise ValueError(f"tracked must be distinct joint indices in 0..6, got {self.tracked!r}")
        object.__setattr__(self, "tracked", tracked)
        if isinstance(self.depth, bool) or not isinstance(self.depth, int) or self.depth < 1:
            raise ValueError(f"depth must be a positive integer, got {self.depth!r}")
        PenetrationCertificateOptions(margin=self.margin)


class ArmShelfScene:
    """The iiwa and the shelf in a pybullet client of their own, with checker and chain."""

    def __init__(self) -> None:
        self.client = connect_client()
        try:
            self.robot = load_robot(self.client, ROBOT_URDF)
            self.shelf = add_static_boxes(self.client, *shelf_boxes())
            self.checker = RobotCollisionChecker(self.client, self.robot, JOINT_NAMES)
            self.chain = KinematicChain.from_urdf(pybullet_data_path() / ROBOT_URDF, JOINT_NAMES)
        except BaseException:
            self.client.disconnect()
            raise

    def close(self) -> None:
        if self.client is not None:
            self.client.disconnect()
            self.client = None

    def __enter__(self) -> ArmShelfScene:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def goal_configurations(scene: ArmShelfScene, goals: int, rng: np.random.Generator, tries: int = 500) -> np.ndarray:
    """``HOME`` then ``goals`` valid configurations that reach into the shelf, (goals + 1, 7).

    Goal k targets region k mod n of the n :func:`goal_regions`: a flange position drawn
    uniformly in it, the flange pointing into the shelf (+x) at a random roll, solved by
    pybullet's IK from :data:`REACH_REST` plus noise; kept when the flange really lies in the
    region (by the chain's forward kinematics) and the arm touches nothing.
    """
    if isinstance(goals, bool) or not isinstance(goals, int) or goals < 1:
        raise ValueError(f"goals must be a positive integer, got {goals!r}")
    chain, regions = scene.chain, goal_regions()
    flange = scene.checker.link_index[FLANGE_LINK]
    found = [HOME.copy()]
    for k in range(goals):
        low, high = regions[k % len(regions)]
        for _ in range(tries):
            pointing_in = (rng.uniform(-math.pi, math.pi), 0.5 * math.pi, 0.0)  # the flange's z along +x
            q = inverse_kinematics(scene.client, scene.robot, flange, rng.uniform(low, high), pointing_in,
                                   REACH_REST + rng.normal(0.0, 0.3, 7), chain.lower, chain.upper)
            q = np.clip(q, chain.lower, chain.upper)
            reached = chain.link_frames(q)[FLANGE_LINK][:3, 3]
            if ((reached >= low) & (reached <= high)).all() and not scene.checker.in_collision(q):
                found.append(q)
                break
        else:
            raise RuntimeError(f"no valid goal found in region {k % len(regions)} after {tries} tries")
    return np.array(found)


def _joint_space(chain: KinematicChain, resolution: float) -> ob.RealVectorStateSpace:
    space = ob.RealVectorStateSpace(chain.dimension)
    bounds = ob.RealVectorBounds(chain.dimension)
    for i, (low, high) in enumerate(zip(chain.lower, chain.upper)):
        bounds.setLow(i, float(low))
        bounds.setHigh(i, float(high))
    space.setBounds(bounds)
    space.setup()
    space.setLongestValidSegmentFraction(resolution / space.getMaximumExtent())
    space.setup()
    return space


def _state(space: ob.StateSpace, q: np.ndarray) -> ob.State:
    state = ob.State(space)
    for i, value in enumerate(np.asarray(q, dtype=float).tolist()):
        state[i] = value
    return state


def run(sampler: str = "shrink", goals: int = 3, seed: int = 0, iterations: int = 3000,
        options: ArmShelfOptions | None = None, progress: Callable[[str], None] | None = None,
        motion_check: str = "discrete") -> dict[str, Any]:
    """Plan the missions of one seed with one sampler; a JSON-ready summary.

    Parameters
    ----------
    sampler : {"uniform", "shrink"}
    goals : int
        Missions: from ``HOME`` through this many goals.
    seed : int
        Seeds the goals, OMPL and the shrinking sampler (see the module docstring).
    iterations : int
        RRT* iteration budget per mission.
    options : ArmShelfOptions, optional
    progress : callable, optional
        Receives one line per finished mission.
    motion_check : {"discrete", "certified"}
        OMPL's discrete motion check, or the certified one over the iiwa's URDF lever arms
        (:class:`~shrink_sampler.ompl_adapter.motion_clearances.RobotClearances`).

    Returns
    -------
    dict
        ``scenario``, ``sampler``, ``seed``, ``iterations``, ``options``, ``tracked_joints`` and
        ``missions``: per mission ``solved``, ``rejected_nodes`` (iterations whose new state
        did not enter RRT*'s tree: every one failed a collision check), ``iterations``,
        ``planning_time_s``, ``planning_cpu_s``, ``collision_checks``, ``collisions``,
        ``certified_boxes`` (boxes the certificate proved during the mission), ``carves`` (those
        holding a whole voxel, carved: see :func:`voxel_aligned_box`), ``free_fraction`` (of the
        tracked box, after the mission; 1.0 for uniform), ``first_solution_iteration``,
        ``path_length``, ``start`` and ``goal``; with certified motion checks also the
        validator's statistics as ``certified_*`` (queries, certified share).
    """
    if motion_check not in MOTION_CHECKS:
        raise ConfigurationError(f"motion_check must be one of {MOTION_CHECKS}, got {motion_check!r}")
    if sampler not in SAMPLERS:
        raise ConfigurationError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    if isinstance(iterations, bool) or not isinstance(iterations, int) or iterations < 1:
        raise ConfigurationError(f"iterations must be a positive integer, got {iterations!r}")
    seed = require_integer("seed", seed, 0, MAX_SEED)
    options = options or ArmShelfOptions()
    with ArmShelfScene() as scene:
        configurations = goal_configurations(scene, goals, np.random.default_rng([seed, 1]))
        space = _joint_space(scene.chain, options.resolution)
        carving = None
        if sampler == "shrink":
            carving = _Carving(scene.chain, space, options, np.random.default_rng([seed, 2]))
            space.setStateSamplerAllocator(carving.sampler.allocator())
            scene.checker.add_collision_listener(carving.on_collision)
        space_information = ob.SpaceInformation(space)
        validity = RobotValidityChecker(space_information, scene.checker)
        space_information.setStateValidityChecker(validity)
        certified = None
        if motion_check == "certified":
            certified = CertifiedMotionValidator(space_information,
                                                 RobotClearances(space_information, validity, scene.chain))
            space_information.setMotionValidator(certified)
        space_information.setup()
        missions = []
        for k in range(goals):
            if certified is not None:
                certified.reset()
            mission = _plan(space_information, space, configurations[k], configurations[k + 1],
                            mission_seed(seed, k), iterations, options, scene.checker, carving)
            mission["mission"] = k
            if certified is not None:
                mission.update({f"certified_{key}": value for key, value in certified.statistics.to_dict().items()})
            missions.append(mission)
            if progress is not None:
                progress(f"arm-shelf {sampler} seed {seed}: mission {k + 1}/{goals} "
                         f"{'solved' if mission['solved'] else 'not solved'}, {mission['rejected_nodes']} rejected, "
                         f"{mission['planning_time_s']:.1f} s")
    return {
        "scenario": "arm-shelf",
        "sampler": sampler,
        "seed": seed,
        "iterations": iterations,
        "motion_check": motion_check,
        "options": asdict(options),
        "tracked_joints": [JOINT_NAMES[i] for i in options.tracked],
        "missions": missions,
    }


class _Carving:
    """The shrinking sampler and the certificate that feeds it, as one collision listener."""

    def __init__(self, chain: KinematicChain, space: ob.RealVectorStateSpace, options: ArmShelfOptions,
                 rng: np.random.Generator) -> None:
        self.tracked = list(options.tracked)
        self.depth = options.depth
        self.certificate = PenetrationCertificate(chain, self.tracked,
                                                  PenetrationCertificateOptions(margin=options.margin))
        self.sampler = ShrinkingSampler(space, tracked=tuple(self.tracked), depth=options.depth, rng=rng)
        self.low, self.high = chain.lower[self.tracked], chain.upper[self.tracked]
        self.carves = 0

    def on_collision(self, reports: list[RobotCollisionReport]) -> None:
        for low, high in self.certificate.boxes(reports):
            for part in boxes_within_bounds(low[self.tracked], high[self.tracked], self.low, self.high):
                block = voxel_aligned_box(*part, self.low, self.high, self.depth)
                if block is not None:
                    self.sampler.carve_region(block)
                    self.carves += 1


def _plan(space_information: ob.SpaceInformation, space: ob.StateSpace, start: np.ndarray, goal: np.ndarray,
          seed: int, iterations: int, options: ArmShelfOptions, checker: RobotCollisionChecker,
          carving: _Carving | None) -> dict[str, Any]:
    seed_ompl(seed)
    pdef = ob.ProblemDefinition(space_information)
    pdef.setStartAndGoalStates(_state(space, start), _state(space, goal))
    planner = og.RRTstar(space_information)
    planner.setRange(options.max_distance)
    planner.setGoalBias(options.goal_bias)
    planner.setProblemDefinition(pdef)
    planner.setup()
    calls = 0
    first_solution: list[int] = []
    began = time.perf_counter()

    def on_solution(_planner, _states, _cost) -> None:
        if not first_solution:
            first_solution.append(calls)

    pdef.setIntermediateSolutionCallback(ob.ReportIntermediateSolutionFn(on_solution))

    def should_stop() -> bool:
        # Evaluated once at the top of every RRT* iteration, so it is an exact budget.
        nonlocal calls
        calls += 1
        return calls > iterations or time.perf_counter() - began > options.time_limit_s

    checks, collisions = checker.checks, checker.collisions_found
    carves = carving.carves if carving is not None else 0
    certified = carving.certificate.statistics.certified if carving is not None else 0
    cpu = time.process_time()
    planner.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(should_stop)))
    planning_cpu = time.process_time() - cpu
    planning_time = time.perf_counter() - began
    data = ob.PlannerData(space_information)
    planner.getPlannerData(data)
    done = int(planner.numIterations())
    solved = bool(pdef.hasExactSolution())
    return {
        "solved": solved,
        # As in MissionPlanner: RRT* adds the new state exactly when its motion is valid.
        "rejected_nodes": max(done - (int(data.numVertices()) - 1), 0),
        "iterations": done,
        "planning_time_s": planning_time,
        "planning_cpu_s": planning_cpu,
        "collision_checks": checker.checks - checks,
        "collisions": checker.collisions_found - collisions,
        "certified_boxes": (carving.certificate.statistics.certified - certified) if carving is not None else 0,
        "carves": (carving.carves - carves) if carving is not None else 0,
        "free_fraction": carving.sampler.free_fraction if carving is not None else 1.0,
        "first_solution_iteration": first_solution[0] if first_solution and solved else None,
        "path_length": float(pdef.getSolutionPath().length()) if solved else None,
        "start": [float(v) for v in start],
        "goal": [float(v) for v in goal],
    }
