"""The drop-in ShrinkingSampler: what a sample costs, and uniform vs shrink on the point-2d scenario.

Usage: python benchmarks/bench_drop_in.py [--seeds 20] [--goals 3] [--iterations 1000] [--calls 100000]

Part 1 times one ``sampleUniform`` called from Python on a 2-D RealVector space: OMPL's default
sampler, the ShrinkingSampler before any carve (the default draw is handed out as is) and after
one (tracked reals written back with copyToReals / copyFromReals), and, for comparison, the
same with the reals written directly into the state (the path the module chose not to take).
Part 2 plans the point-2d scenario for every seed with both samplers (same boxes, goals and
planner seeds) and prints a markdown table: rejected nodes, solved missions, planning CPU time.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shrink_sampler import ShrinkingSampler
from shrink_sampler.ompl_adapter import ob
from shrink_sampler.scenarios.point_2d import Point2dOptions, run


def per_call_us(call, calls: int) -> float:
    began = time.perf_counter()
    for _ in range(calls):
        call()
    return (time.perf_counter() - began) / calls * 1e6


def sample_costs(calls: int) -> None:
    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, 1.0)
    space.setup()
    state = ob.State(space)
    raw = state()
    default = space.allocDefaultStateSampler()
    sampler = ShrinkingSampler(space, rng=np.random.default_rng(0))
    tree_sampler = sampler.allocator()(space)
    rows = [("OMPL default sampler", per_call_us(lambda: default.sampleUniform(raw), calls)),
            ("ShrinkingSampler, nothing carved", per_call_us(lambda: tree_sampler.sampleUniform(raw), calls))]
    sampler.carve_box([0.4, 0.0], [0.6, 0.8])
    rows.append(("ShrinkingSampler, after a carve", per_call_us(lambda: tree_sampler.sampleUniform(raw), calls)))

    def direct() -> None:
        default.sampleUniform(raw)
        x, y = sampler.draw_tracked().tolist()
        raw[0] = x
        raw[1] = y

    rows.append(("same, writing the state directly", per_call_us(direct, calls)))
    print("| sampleUniform from Python | us per call |\n|---|---:|")
    for label, us in rows:
        print(f"| {label} | {us:.2f} |")


def scenario_table(seeds: int, goals: int, iterations: int) -> None:
    options = Point2dOptions(iterations=iterations)
    print(f"\npoint-2d: seeds 1..{seeds}, {goals} missions each, {iterations} RRT* iterations per mission")
    print("| sampler | rejected nodes per mission (median) | mission 1 | missions 2+ | solved "
          "| CPU s per mission (median) |")
    print("|---|---:|---:|---:|---:|---:|")
    ratios = []
    per_sampler = {}
    for sampler in ("uniform", "shrink"):
        missions = [run(sampler, goals, seed, options)["missions"] for seed in range(1, seeds + 1)]
        per_sampler[sampler] = missions
        flat = [m for ms in missions for m in ms]
        rejected = [m["rejected_nodes"] for m in flat]
        first = [ms[0]["rejected_nodes"] for ms in missions]
        later = [m["rejected_nodes"] for ms in missions for m in ms[1:]]
        solved = sum(m["solved"] for m in flat)
        print(f"| {sampler} | {np.median(rejected):.0f} | {np.median(first):.0f} | "
              f"{np.median(later) if later else float('nan'):.0f} | {solved}/{len(flat)} | "
              f"{np.median([m['planning_cpu_s'] for m in flat]):.2f} |")
    for u, s in zip(per_sampler["uniform"], per_sampler["shrink"]):
        for mu, ms in zip(u, s):
            ratios.append(ms["planning_cpu_s"] / mu["planning_cpu_s"])
    paired = [s["rejected_nodes"] - u["rejected_nodes"]
              for us, ss in zip(per_sampler["uniform"], per_sampler["shrink"]) for u, s in zip(us, ss)]
    print(f"\npaired per mission: rejected nodes shrink - uniform median {np.median(paired):.0f}, "
          f"CPU time ratio shrink / uniform median {np.median(ratios):.2f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--goals", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--calls", type=int, default=100_000)
    args = parser.parse_args()
    sample_costs(args.calls)
    scenario_table(args.seeds, args.goals, args.iterations)


if __name__ == "__main__":
    main()
