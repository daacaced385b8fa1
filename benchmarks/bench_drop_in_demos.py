"""The drop-in ShrinkingSampler on the problems of OMPL's Python demos, paired against uniform sampling.

Usage::

    PYTHONPATH=. python benchmarks/bench_drop_in_demos.py                      # both problems, 20 seeds
    PYTHONPATH=. python benchmarks/bench_drop_in_demos.py --problem maze --maze PATH/TO/normal.ppm
    PYTHONPATH=. python benchmarks/bench_drop_in_demos.py --seeds 5 --budget 2 --planners RRTConnect
    PYTHONPATH=. python benchmarks/bench_drop_in_demos.py --samplers shrink oracle   # and the ceiling

Two problems, written here after what OMPL's demos plan (no demo code is copied):

``maze`` (``demos/Point2DPlanning.py``)
    A point in a PPM image, ``x`` in ``[0, width]`` and ``y`` in ``[0, height]``; a state is
    valid when its pixel ``(int(x), int(y))`` is light (every channel above 127), and motions
    are checked every pixel (resolution ``1 / maximum extent``).  ``--maze PATH`` reads a
    PPM (e.g. an OMPL checkout's ``demos/constraint/mazes/normal.ppm``); without it a maze
    of the same kind is generated from the seed 0: 10 x 10 cells, corridors and walls 19
    pixels wide in a 450 x 450 image, an entrance through the top border and an exit
    through the right one.  Start and goal are the middles of the first light run on the
    top (else left) border and of the last one on the right (else bottom) border.
    With the shrinking sampler the checker carves the pixel it finds dark, the closed box
    ``[x, x + 1] x [y, y + 1]`` of pixel ``(x, y)``: every state in it is invalid.
``optimal`` (``demos/OptimalPlanning.py``)
    A point in the unit square from (0, 0) to (1, 1) around one disc obstacle (centre
    (0.5, 0.5), radius 0.25), path length objective.  The checker carves the square
    inscribed in the disc when it finds a state inside the disc.

The shrinking side is README's minimal recipe: ``ShrinkingSampler(space, tracked=(0, 1),
depth=8, rng=...)`` set as the space's sampler allocator, ``carve_box`` called by the checker.
Each planner (RRT, RRTConnect, RRTstar) stops at its first solution (the objective's cost
threshold is infinite) or when its CPU budget runs out.  Runs are paired: the same OMPL seed
(``mission_seed(seed, 0)``) for both samplers, and the tree's rng from the seed.

``--samplers oracle`` adds the ceiling of any Python sampler on these problems: an
``ob.StateSampler`` subclass that hands out valid states only (drawn by rejection before the
clock starts, written straight into the state), so it pays the same C++ -> Python call per
sample as the shrinking sampler and knows everything the checker could ever teach it.
``--samplers crossing`` adds the floor: a Python ``sampleUniform`` that calls the default
sampler (uniform's draws, uniform's search), so its ratio is the cost of the call alone.

Printed per problem, planner and sampler: solved seeds of uniform and of the sampler, seeds
only uniform solved, and the geometric mean over seeds both solved of the sampler's CPU to the
first solution over uniform's, with a 95 % t interval (on the log ratios), and medians (ms).
``--json PATH`` writes every run; ``--calls`` prints what each part of the recipe costs per call
(``sampleUniform`` as OMPL calls it, the first carve and draw of a fresh sampler, repeated and
too-small carves) and stops.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from shrink_sampler import ShrinkingSampler
from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.ompl_adapter import ob, og
from shrink_sampler.ompl_adapter.seeding import mission_seed, seed_ompl

PLANNERS = ("RRT", "RRTConnect", "RRTstar")
SAMPLERS = ("uniform", "shrink", "oracle", "crossing")
#: Valid states pre-drawn for the oracle sampler (drawn again, from its rng, when used up).
ORACLE_POINTS = 1 << 16
#: Maze geometry of the generated maze (that of OMPL's demos/constraint/mazes/normal.ppm).
MAZE_CELLS, CORRIDOR, WALL, BORDER, MAZE_SIZE = 10, 19, 19, 43, 450
#: The disc of the optimal-planning problem.
DISC_CENTRE, DISC_RADIUS = (0.5, 0.5), 0.25


# ---------------------------------------------------------------------------------- mazes
def generated_maze(seed: int) -> np.ndarray:
    """A perfect maze (random depth-first spanning tree of the cells) as a light-pixel mask (rows = y)."""
    rng = np.random.default_rng(seed)
    light = np.zeros((MAZE_SIZE, MAZE_SIZE), dtype=bool)
    pitch = CORRIDOR + WALL

    def cell_origin(i: int) -> int:
        return BORDER + i * pitch

    for r in range(MAZE_CELLS):
        for c in range(MAZE_CELLS):
            light[cell_origin(r): cell_origin(r) + CORRIDOR, cell_origin(c): cell_origin(c) + CORRIDOR] = True
    seen = np.zeros((MAZE_CELLS, MAZE_CELLS), dtype=bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        r, c = stack[-1]
        options = [(r + dr, c + dc) for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
                   if 0 <= r + dr < MAZE_CELLS and 0 <= c + dc < MAZE_CELLS and not seen[r + dr, c + dc]]
        if not options:
            stack.pop()
            continue
        nr, nc = options[int(rng.integers(len(options)))]
        seen[nr, nc] = True
        # Open the wall between the two cells.
        top, left = min(cell_origin(r), cell_origin(nr)), min(cell_origin(c), cell_origin(nc))
        bottom = max(cell_origin(r), cell_origin(nr)) + CORRIDOR
        right = max(cell_origin(c), cell_origin(nc)) + CORRIDOR
        light[top:bottom, left:right] = True
        stack.append((nr, nc))
    entrance = cell_origin(MAZE_CELLS // 2 - 1)
    light[:BORDER, entrance: entrance + CORRIDOR] = True  # through the top border
    exit_row = cell_origin(MAZE_CELLS - 1)
    light[exit_row: exit_row + CORRIDOR, cell_origin(MAZE_CELLS - 1):] = True  # through the right border
    return light


def read_ppm(path: Path) -> np.ndarray:
    """Light-pixel mask (rows = y) of a PPM file, P6 (binary) or P3 (text): every channel above half."""
    data = path.read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos:pos + 1].isspace():
            pos += 1
        if data[pos:pos + 1] == b"#":
            pos = data.index(b"\n", pos) + 1
            continue
        end = pos
        while end < len(data) and not data[end:end + 1].isspace():
            end += 1
        tokens.append(data[pos:end])
        pos = end
    magic, width, height, maxval = tokens[0], int(tokens[1]), int(tokens[2]), int(tokens[3])
    if magic == b"P6":
        dtype = np.uint8 if maxval < 256 else np.dtype(">u2")
        pixels = np.frombuffer(data[pos + 1:], dtype=dtype, count=width * height * 3)
    elif magic == b"P3":
        pixels = np.array(data[pos:].split()[: width * height * 3], dtype=np.int64)
    else:
        raise SystemExit(f"{path}: not a P6 or P3 PPM file (magic {magic!r})")
    rgb = pixels.reshape(height, width, 3).astype(np.int64)
    # The demo's test is channel > 127 of 8-bit colours; scaled for other maximum values.
    return (rgb * 255 > 127 * maxval).all(axis=2)


def border_runs(light: np.ndarray) -> tuple[tuple[float, float], tuple[float, float]]:
    """Start and goal: middles of the first light run on the top (else left) border and of
    the last on the right (else bottom) border, in state coordinates (x = column, y = row)."""
    h, w = light.shape

    def middle(line: np.ndarray, last: bool) -> float | None:
        where = np.flatnonzero(line)
        if where.size == 0:
            return None
        breaks = np.flatnonzero(np.diff(where) > 1)
        if last:
            run = where[breaks[-1] + 1:] if breaks.size else where
        else:
            run = where[: breaks[0] + 1] if breaks.size else where
        return float(run[0] + run[-1] + 1) / 2

    x = middle(light[0], last=False)
    start = (x, 0.5) if x is not None else (0.5, middle(light[:, 0], last=False))
    y = middle(light[:, -1], last=True)
    goal = (w - 0.5, y) if y is not None else (middle(light[-1], last=True), h - 0.5)
    if None in start or None in goal:
        raise SystemExit("the maze has no light pixel on its top/left or right/bottom border to start or end at")
    return start, goal


# ---------------------------------------------------------------------------------- problems
@dataclass
class Problem:
    """A demo's problem: the space, the checker (carving through ``carve`` when given) and the query."""

    name: str
    make_space: Callable[[], ob.StateSpace]
    make_checker: Callable[[Callable | None, dict], Callable]
    start: tuple[float, float]
    goal: tuple[float, float]
    resolution: Callable[[ob.StateSpace], float] | None
    #: ``valid_points(rng, n)``: n states (n, 2) uniform over the valid ones (the oracle's draws).
    valid_points: Callable[[np.random.Generator, int], np.ndarray]


def maze_problem(light: np.ndarray, name: str) -> Problem:
    h, w = light.shape
    rows = light.tolist()  # lists: a Python checker indexes them faster than an array
    max_w, max_h = w - 1, h - 1

    def make_space() -> ob.StateSpace:
        space = ob.RealVectorStateSpace()
        space.addDimension(0.0, float(w))
        space.addDimension(0.0, float(h))
        return space

    def make_checker(carve: Callable | None, counts: dict) -> Callable:
        def is_valid(state) -> bool:
            counts["checks"] += 1
            x = min(int(state[0]), max_w)
            y = min(int(state[1]), max_h)
            if rows[y][x]:
                return True
            if carve is not None:
                carve((x, y), (x + 1, y + 1))  # every state in this pixel is invalid
            return False
        return is_valid

    def valid_points(rng: np.random.Generator, n: int) -> np.ndarray:
        chosen = np.empty((0, 2))
        while chosen.shape[0] < n:
            q = rng.uniform((0.0, 0.0), (float(w), float(h)), size=(2 * n, 2))
            chosen = np.vstack([chosen, q[light[np.minimum(q[:, 1].astype(int), max_h),
                                                np.minimum(q[:, 0].astype(int), max_w)]]])
        return chosen[:n]

    start, goal = border_runs(light)
    return Problem(name, make_space, make_checker, start, goal, lambda space: 1.0 / space.getMaximumExtent(),
                   valid_points)


def optimal_problem() -> Problem:
    cx, cy = DISC_CENTRE
    half = DISC_RADIUS / math.sqrt(2.0) * (1.0 - 1e-9)  # the inscribed square, a hair inside

    def make_space() -> ob.StateSpace:
        space = ob.RealVectorStateSpace(2)
        space.setBounds(0.0, 1.0)
        return space

    def make_checker(carve: Callable | None, counts: dict) -> Callable:
        def is_valid(state) -> bool:
            counts["checks"] += 1
            x, y = state[0], state[1]
            if math.sqrt((x - cx) * (x - cx) + (y - cy) * (y - cy)) - DISC_RADIUS > 0.0:
                return True
            if carve is not None:
                carve((cx - half, cy - half), (cx + half, cy + half))  # the square inside the disc
            return False
        return is_valid

    def valid_points(rng: np.random.Generator, n: int) -> np.ndarray:
        chosen = np.empty((0, 2))
        while chosen.shape[0] < n:
            q = rng.uniform(0.0, 1.0, size=(2 * n, 2))
            chosen = np.vstack([chosen, q[np.hypot(q[:, 0] - cx, q[:, 1] - cy) - DISC_RADIUS > 0.0]])
        return chosen[:n]

    return Problem("optimal", make_space, make_checker, (0.0, 0.0), (1.0, 1.0), None, valid_points)


# ---------------------------------------------------------------------------------- the oracle
class OracleSampler(ob.StateSampler):
    """The ceiling of any Python sampler here: valid states only, through the same C++ -> Python call.

    ``sampleUniform`` hands out pre-drawn valid states (x, y) written straight into the state,
    about the least a Python ``sampleUniform`` can do; near and Gaussian draws are the
    default sampler's (RRT, RRTConnect and RRT* call only ``sampleUniform``).
    """

    def __init__(self, space: ob.StateSpace, valid_points: Callable[[np.random.Generator, int], np.ndarray],
                 rng: np.random.Generator, points: list) -> None:
        super().__init__(space)
        self._default = space.allocDefaultStateSampler()
        self._valid_points, self._rng = valid_points, rng
        self._points, self._next = points, 0

    def sampleUniform(self, state) -> None:  # noqa: N802 (OMPL's name)
        i = self._next
        if i >= len(self._points):
            self._points, i = self._valid_points(self._rng, ORACLE_POINTS).tolist(), 0
        x, y = self._points[i]
        state[0] = x
        state[1] = y
        self._next = i + 1

    def sampleUniformNear(self, state, near, distance: float) -> None:  # noqa: N802
        self._default.sampleUniformNear(state, near, distance)

    def sampleGaussian(self, state, mean, stdDev: float) -> None:  # noqa: N802
        self._default.sampleGaussian(state, mean, stdDev)


class CrossingSampler(ob.StateSampler):
    """Uniform sampling through a Python ``sampleUniform``: the default sampler's own draws (the
    same search as uniform's, check for check), so what it adds is the C++ -> Python call alone."""

    def __init__(self, space: ob.StateSpace) -> None:
        # Made first: each OMPL sampler seeds its RNG from OMPL's seed sequence when made, so
        # the default one takes the seed uniform's own sampler takes (the drop-in does the same).
        default = space.allocDefaultStateSampler()
        super().__init__(space)
        self._default = default

    def sampleUniform(self, state) -> None:  # noqa: N802 (OMPL's name)
        self._default.sampleUniform(state)

    def sampleUniformNear(self, state, near, distance: float) -> None:  # noqa: N802
        self._default.sampleUniformNear(state, near, distance)

    def sampleGaussian(self, state, mean, stdDev: float) -> None:  # noqa: N802
        self._default.sampleGaussian(state, mean, stdDev)


# ---------------------------------------------------------------------------------- runs
def run_once(problem: Problem, planner_name: str, sampler_name: str, seed: int, budget_s: float,
             depth: int, time_carves: bool) -> dict:
    """One paired run: first solution or the CPU budget, whichever comes first."""
    space = problem.make_space()
    space.setup()
    sampler = None
    counts = {"checks": 0, "carves": 0}
    carve_cpu = [0.0]
    carve = None
    if sampler_name == "shrink":
        sampler = ShrinkingSampler(space, tracked=(0, 1), depth=depth, rng=np.random.default_rng(seed))
        space.setStateSamplerAllocator(sampler.allocator())
        if time_carves:
            def carve(low, high, _carve=sampler.carve_box):
                began = time.process_time()
                _carve(low, high)
                carve_cpu[0] += time.process_time() - began
        else:
            carve = sampler.carve_box
    oracles: list[OracleSampler] = []
    if sampler_name == "oracle":
        rng = np.random.default_rng(seed)
        points = problem.valid_points(rng, ORACLE_POINTS).tolist()  # drawn before the clock starts

        def allocate(s: ob.StateSpace) -> OracleSampler:
            oracles.append(OracleSampler(s, problem.valid_points, rng, points))
            return oracles[-1]

        space.setStateSamplerAllocator(ob.StateSamplerAllocator(allocate))
    if sampler_name == "crossing":
        crossings: list[CrossingSampler] = []

        def allocate_crossing(s: ob.StateSpace) -> CrossingSampler:
            crossings.append(CrossingSampler(s))
            return crossings[-1]

        space.setStateSamplerAllocator(ob.StateSamplerAllocator(allocate_crossing))
    information = ob.SpaceInformation(space)
    information.setStateValidityChecker(ob.StateValidityCheckerFn(problem.make_checker(carve, counts)))
    if problem.resolution is not None:
        information.setStateValidityCheckingResolution(problem.resolution(space))
    information.setup()
    seed_ompl(mission_seed(seed, 0))
    start, goal = ob.State(space), ob.State(space)
    start[0], start[1] = problem.start
    goal[0], goal[1] = problem.goal
    definition = ob.ProblemDefinition(information)
    definition.setStartAndGoalStates(start, goal)
    objective = ob.PathLengthOptimizationObjective(information)
    objective.setCostThreshold(ob.Cost(math.inf))  # any path will do: stop at the first
    definition.setOptimizationObjective(objective)
    planner = getattr(og, planner_name)(information)
    planner.setProblemDefinition(definition)
    planner.setup()
    began = time.process_time()

    def out_of_budget() -> bool:
        return time.process_time() - began > budget_s

    planner.solve(ob.PlannerTerminationCondition(ob.PlannerTerminationConditionFn(out_of_budget)))
    cpu = time.process_time() - began
    solved = bool(definition.hasExactSolution())
    record = {"problem": problem.name, "planner": planner_name, "sampler": sampler_name, "seed": seed,
              "solved": solved, "cpu_s": cpu, "checks": counts["checks"],
              "path_length": float(definition.getSolutionPath().length()) if solved else None}
    if sampler is not None:
        record.update(samples=sampler.samples_drawn, carves=sampler.carves, free_fraction=sampler.free_fraction,
                      sampler_used=bool(sampler.check(planner).used))
        if time_carves:
            record["carve_cpu_s"] = carve_cpu[0]
    if sampler_name == "oracle":
        record.update(samples=sum(o._next for o in oracles), samplers=len(oracles))
    return record


def summary(records: list[dict], problem: str, planner: str, sampler: str) -> str:
    """One table row: ``sampler`` against uniform sampling on one problem and planner."""
    by = {(r["sampler"], r["seed"]): r for r in records if r["problem"] == problem and r["planner"] == planner}
    seeds = sorted({seed for name, seed in by if name == sampler})
    solved = {s: sum(by[(s, seed)]["solved"] for seed in seeds) for s in ("uniform", sampler)}
    lost = [seed for seed in seeds if by[("uniform", seed)]["solved"] and not by[(sampler, seed)]["solved"]]
    both = [seed for seed in seeds if by[("uniform", seed)]["solved"] and by[(sampler, seed)]["solved"]]
    cell = "n/a"
    if len(both) >= 2:
        logs = np.log([by[(sampler, s)]["cpu_s"] / by[("uniform", s)]["cpu_s"] for s in both])
        half = stats.t.ppf(0.975, len(logs) - 1) * logs.std(ddof=1) / math.sqrt(len(logs))
        cell = f"{math.exp(logs.mean()):.2f} [{math.exp(logs.mean() - half):.2f}, {math.exp(logs.mean() + half):.2f}]"
    medians = {s: np.median([by[(s, seed)]["cpu_s"] for seed in both]) if both else math.nan
               for s in ("uniform", sampler)}
    if sampler == "shrink":
        carves = f"{np.median([by[(sampler, seed)]['carves'] for seed in seeds]):.0f}"
        free = f"{np.median([by[(sampler, seed)]['free_fraction'] for seed in seeds]):.4f}"
    else:
        carves = free = "-"
    return (f"| {problem} | {planner} | {sampler} | {solved['uniform']}/{len(seeds)} | {solved[sampler]}/{len(seeds)} | "
            f"{lost if lost else '-'} | {cell} | {medians['uniform'] * 1e3:.2f} | {medians[sampler] * 1e3:.2f} | "
            f"{carves} | {free} |")


# ---------------------------------------------------------------------------------- calls
def call_costs(repeats: int = 5) -> list[tuple[str, float]]:
    """CPU microseconds per call of what the recipe adds to a planner (best of ``repeats``)."""
    import timeit
    import warnings

    def best(f: Callable[[], object], number: int) -> float:
        return min(timeit.repeat(f, number=number, repeat=repeats, timer=time.process_time)) / number * 1e6

    def square() -> ob.StateSpace:
        space = ob.RealVectorStateSpace(2)
        space.setBounds(0.0, 1.0)
        space.setup()
        return space

    rows = []
    # sampleUniform as OMPL calls it: SpaceInformation.probabilityOfValidState loops sampleUniform
    # and an always-valid C++ checker, so the loop is C++ but for the sampler.
    for name, make in (("C++ default sampler", None), ("Python sampleUniform calling the default sampler", CrossingSampler),
                       ("ShrinkingSampler, nothing carved", "empty"), ("ShrinkingSampler, one box carved", "carved")):
        space = square()
        information = ob.SpaceInformation(space)
        information.setStateValidityChecker(ob.AllValidStateValidityChecker(information))
        information.setup()
        keep = []
        if make in ("empty", "carved"):
            sampler = ShrinkingSampler(space, tracked=(0, 1), depth=8, rng=np.random.default_rng(0))
            space.setStateSamplerAllocator(sampler.allocator())
            if make == "carved":
                sampler.carve_box((0.3, 0.3), (0.6, 0.6))
            keep.append(sampler)
        elif make is not None:
            space.setStateSamplerAllocator(
                ob.StateSamplerAllocator(lambda s, keep=keep, make=make: keep.append(make(s)) or keep[-1]))
        rows.append((f"sampleUniform: {name}",
                     best(lambda information=information: information.probabilityOfValidState(20_000), 1) / 20_000))
    half = DISC_RADIUS / math.sqrt(2.0) * (1.0 - 1e-9)
    low, high = (0.5 - half, 0.5 - half), (0.5 + half, 0.5 + half)
    fresh = []
    for seed in range(200):
        sampler = ShrinkingSampler(square(), tracked=(0, 1), depth=8, rng=np.random.default_rng(seed))
        fresh.append((sampler, sampler.allocator()(sampler.space), ob.State(sampler.space)))
    began = time.process_time()
    for sampler, _, _ in fresh:
        sampler.carve_box(low, high)
    rows.append(("first carve of a fresh sampler (the disc's inscribed square)", (time.process_time() - began) / 200 * 1e6))
    began = time.process_time()
    for _, state_sampler, state in fresh:
        state_sampler.sampleUniform(state())
    rows.append(("first sampleUniform after it (from Python)", (time.process_time() - began) / 200 * 1e6))
    sampler = fresh[0][0]
    rows.append(("the same box again", best(lambda: sampler.carve_box(low, high), 5000)))
    maze = ob.RealVectorStateSpace()
    maze.addDimension(0.0, 450.0)
    maze.addDimension(0.0, 450.0)
    maze.setup()
    sampler = ShrinkingSampler(maze, tracked=(0, 1), depth=8, rng=np.random.default_rng(0))
    sampler.allocator()(maze)
    pixels = iter([((i % 450, i // 450 % 450), (i % 450 + 1, i // 450 % 450 + 1)) for i in range(10 * 5000 * repeats)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rows.append(("a maze pixel, narrower than a cell, never seen", best(lambda: sampler.carve_box(*next(pixels)), 5000)))
        rows.append(("the same pixel again", best(lambda: sampler.carve_box((3, 4), (4, 5)), 5000)))
        tree = sampler.tree
        rows.append(("the pixel straight into the tree (SampleSpaceTree.carve_box)",
                     best(lambda: tree.carve_box((3, 4), (4, 5)), 5000)))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--problem", choices=("maze", "optimal", "all"), default="all")
    parser.add_argument("--maze", type=Path, default=None, help="a PPM maze (default: one generated from seed 0)")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=1)
    parser.add_argument("--budget", type=float, default=10.0, help="CPU seconds per run")
    parser.add_argument("--planners", nargs="+", choices=PLANNERS, default=list(PLANNERS))
    parser.add_argument("--depth", type=int, default=8, help="tree depth of the shrinking sampler (README: 8)")
    parser.add_argument("--samplers", nargs="+", choices=SAMPLERS[1:], default=["shrink"],
                        help="compared with uniform sampling (oracle: valid states only, the ceiling)")
    parser.add_argument("--time-carves", action="store_true", help="also measure the CPU spent in carve_box")
    parser.add_argument("--json", type=Path, default=None, help="write every run here")
    parser.add_argument("--calls", action="store_true", help="print the CPU cost per call of the recipe's parts, and stop")
    args = parser.parse_args()
    if args.calls:
        print("| call | CPU us per call |\n|---|---:|")
        for name, cost in call_costs():
            print(f"| {name} | {cost:.2f} |")
        return
    problems = []
    if args.problem in ("maze", "all"):
        light = read_ppm(args.maze) if args.maze else generated_maze(0)
        problems.append(maze_problem(light, f"maze ({args.maze.name})" if args.maze else "maze (generated)"))
    if args.problem in ("optimal", "all"):
        problems.append(optimal_problem())
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    records = []
    for problem in problems:
        for planner in args.planners:
            for seed in seeds:
                for sampler in ["uniform", *args.samplers]:
                    records.append(run_once(problem, planner, sampler, seed, args.budget, args.depth,
                                            args.time_carves))
    print(f"seeds {seeds.start}..{seeds.stop - 1}, {args.budget:g} CPU s per run, tree depth {args.depth}; "
          "ratio: geometric mean of sampler / uniform CPU to the first solution over seeds both solved [95 % CI]")
    print("| problem | planner | sampler | uniform solved | sampler solved | lost (seeds) | CPU ratio "
          "| median CPU ms uniform | median CPU ms sampler | carves (median) | free fraction (median) |")
    print("|---|---|---|---:|---:|---|---|---:|---:|---:|---:|")
    for problem in problems:
        for planner in args.planners:
            for sampler in args.samplers:
                print(summary(records, problem.name, planner, sampler))
    if args.json:
        atomic_write_text(args.json, json.dumps(records, indent=1))


if __name__ == "__main__":
    main()
