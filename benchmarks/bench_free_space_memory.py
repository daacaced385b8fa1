"""The free-space memory of the certified motion check, on and off: per mission index.

Usage::

    python benchmarks/bench_free_space_memory.py [--seeds 41 101 102] [--samplers uniform shrink]
                                                 [--goals 5] [--iterations 1000] [--repeats 1]

Runs ``shrink-sampler plan --seed S --goals G --iterations N --json --sampler X`` once with
``CertifiedMotionOptions(free_space_memory=False)`` and once with ``True`` (each run in a
process of its own, the two alternating), and prints per sampler, memory setting and mission
index (1-based), summed over the seeds: pybullet queries (clearance, link and pair queries and
state checks), the memory's answers and end states it proved free, planning CPU seconds, and the
geometric mean over seeds of the CPU to the first solution; then the per-index paired ratios
on/off (geometric means over seeds and repeats). Same seeds, same OMPL seeds: the two runs
differ only in how motions are certified, never in what is valid. A verdict can differ only for
a motion that collides between resolution states (the certificates decide which gaps are
checked state by state), and a free prefix where it ends, so the trees stay nearly alike; the
queries are deterministic (the same on every run of one arm). ``--lookup-cost`` only times one
lookup against pybullet's clearance queries in this process.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np


def one_run(sampler: str, memory: bool, seed: int, goals: int, iterations: int) -> list[dict]:
    """The missions of one plan run in this process, with the memory set as asked."""
    from shrink_sampler.ompl_adapter import certified_motion_validator

    options = certified_motion_validator.CertifiedMotionOptions(free_space_memory=memory)
    # The planner builds its validator with default options; this process changes the default.
    certified_motion_validator.CertifiedMotionOptions = lambda: options
    from shrink_sampler.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        main(["plan", "--seed", str(seed), "--goals", str(goals), "--iterations", str(iterations), "--json",
              "--sampler", sampler])
    keep = ("planning_cpu_s", "first_solution_cpu_s", "solved", "path_length", "certified_pybullet_queries",
            "certified_clearance_queries", "certified_link_queries", "certified_pair_queries",
            "certified_state_checks", "certified_memory_answers", "certified_memory_state_checks",
            "certified_memory_lookups", "collision_checks", "motion_checks")
    return [{k: m.get(k) for k in keep} for m in json.loads(out.getvalue())["missions"]]


def lookup_cost(repeats: int = 5, number: int = 4000) -> None:
    """Microseconds of one lookup in a full cell (16 certificates of the rooms robot) next to one
    whole-robot clearance query and one single-link query at free configurations, same process."""
    import timeit

    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.ompl_adapter.free_space_memory import FreeSpaceMemory
    from shrink_sampler.robot.lever_arms import LINK_LEVER_ARMS, SELF_COLLISION_PAIRS, pair_lever_arms
    from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES, configuration_bounds
    from shrink_sampler.world.voronoi_rooms import generate_world

    world = generate_world(41)
    rng = np.random.default_rng(0)
    low, high = configuration_bounds(world.bounds)
    periodic = np.isin(np.arange(len(low)), CONTINUOUS_JOINT_INDICES)
    memory = FreeSpaceMemory(LINK_LEVER_ARMS, np.stack([pair_lever_arms(a, b) for a, b in SELF_COLLISION_PAIRS]),
                             periodic, (0, 1), cell=0.5, per_cell=16)
    with BulletScene(world) as scene:
        free = []
        while len(free) < 64:
            q = rng.uniform(low, high)
            if not scene.in_collision(q):
                free.append(q.tolist())
        centre = free[0]
        for _ in range(16):
            q = np.array(centre) + rng.normal(scale=0.05, size=len(centre))
            q[:2] = centre[:2]
            memory.add(q, scene.link_clearances(q, 1.0).tolist(), [0.2] * len(SELF_COLLISION_PAIRS))
        probe = list(centre)
        cycle = iter(range(10 ** 9))

        def whole() -> None:
            scene.link_clearances(free[next(cycle) % 64], 1.0)

        def one_link() -> None:
            scene.some_link_clearances(free[next(cycle) % 64], [4], [0.5])

        for name, call in (("memory lookup (16 certificates)", lambda: memory.bounds(probe).tolist()),
                           ("whole-robot clearance query", whole), ("one link's clearance query", one_link)):
            best = min(timeit.repeat(call, number=number, repeat=repeats)) / number
            print(f"{name:>34}: {1e6 * best:6.1f} us")


def _gm(values: list[float]) -> float:
    values = [v for v in values if v and v > 0]
    return math.exp(float(np.mean(np.log(values)))) if values else math.nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[41, 101, 102, 103, 104, 105])
    parser.add_argument("--samplers", nargs="+", default=["uniform", "shrink"])
    parser.add_argument("--goals", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--one", nargs=3, metavar=("SAMPLER", "MEMORY", "SEED"), help=argparse.SUPPRESS)
    parser.add_argument("--save", type=Path, default=None, help="write every run's missions here (JSON)")
    parser.add_argument("--lookup-cost", action="store_true",
                        help="only time one memory lookup against pybullet's clearance queries, in this process")
    args = parser.parse_args()
    if args.lookup_cost:
        lookup_cost()
        return
    if args.one:
        sampler, memory, seed = args.one
        print(json.dumps(one_run(sampler, memory == "on", int(seed), args.goals, args.iterations)))
        return
    runs: dict[tuple[str, str, int, int], list[dict]] = {}
    for repeat in range(args.repeats):
        for sampler in args.samplers:
            for seed in args.seeds:
                for memory in (("off", "on") if (seed + repeat) % 2 == 0 else ("on", "off")):
                    done = subprocess.run([sys.executable, __file__, "--one", sampler, memory, str(seed),
                                           "--goals", str(args.goals), "--iterations", str(args.iterations)],
                                          check=True, capture_output=True, text=True)
                    runs[sampler, memory, seed, repeat] = json.loads(done.stdout.strip().splitlines()[-1])
                    print(f"# {sampler} {memory} seed {seed} repeat {repeat}: "
                          f"{sum(m['planning_cpu_s'] for m in runs[sampler, memory, seed, repeat]):.2f} s",
                          file=sys.stderr)
    if args.save is not None:
        args.save.write_text(json.dumps({"|".join(map(str, k)): v for k, v in runs.items()}))
    print(f"seeds {args.seeds}, {args.goals} missions x {args.iterations} iterations, repeats {args.repeats}")
    print(f"{'sampler':>8} {'memory':>6} {'mission':>7} {'queries':>8} {'answers':>8} {'proved':>7} "
          f"{'cpu s':>7} {'first s gm':>10} {'solved':>6}")
    for sampler in args.samplers:
        for memory in ("off", "on"):
            for index in range(args.goals):
                missions = [runs[sampler, memory, seed, r][index] for seed in args.seeds for r in range(args.repeats)]
                print(f"{sampler:>8} {memory:>6} {index + 1:7d} "
                      f"{sum(m['certified_pybullet_queries'] for m in missions) / args.repeats:8.0f} "
                      f"{sum(m['certified_memory_answers'] or 0 for m in missions) / args.repeats:8.0f} "
                      f"{sum(m['certified_memory_state_checks'] or 0 for m in missions) / args.repeats:7.0f} "
                      f"{sum(m['planning_cpu_s'] for m in missions) / args.repeats:7.2f} "
                      f"{_gm([m['first_solution_cpu_s'] for m in missions]):10.4f} "
                      f"{sum(bool(m['solved']) for m in missions):6d}")
        print(f"{sampler:>8} {'on/off':>6} {'mission':>7} {'queries':>8} {'cpu':>8} {'first':>8}")
        for index in range(args.goals):
            pairs = [(runs[sampler, "on", seed, r][index], runs[sampler, "off", seed, r][index])
                     for seed in args.seeds for r in range(args.repeats)]
            queries = _gm([a["certified_pybullet_queries"] / b["certified_pybullet_queries"] for a, b in pairs])
            cpu = _gm([a["planning_cpu_s"] / b["planning_cpu_s"] for a, b in pairs])
            first = _gm([a["first_solution_cpu_s"] / b["first_solution_cpu_s"] for a, b in pairs
                         if a["first_solution_cpu_s"] and b["first_solution_cpu_s"]])
            print(f"{sampler:>8} {'ratio':>6} {index + 1:7d} {queries:8.3f} {cpu:8.3f} {first:8.3f}")


if __name__ == "__main__":
    main()
