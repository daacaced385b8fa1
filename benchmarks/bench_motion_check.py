"""Certified vs discrete motion checks in RRT*: pybullet queries and CPU per iteration, and equal time.

Usage: python benchmarks/bench_motion_check.py [--worlds 3] [--goals 3] [--iterations 300]
                                               [--time-budget 4] [--first-world 1] [--cache-size N]
                                               [--skip-equal-time]

Part 1, per iteration (iteration budget, paired: the same runs with the same seeds, only the
motion check differs), for the uniform and the shrinking sampler at OMPL's default range:
planning CPU per iteration and pybullet queries per iteration (discrete: the validity
checker's state checks; certified: clearance queries + link-pair queries + state checks).
Part 2, equal time (``--time-budget`` CPU seconds per mission): solved missions, time to
first solution (paired geometric mean over missions both solved) and best cost (path length),
certified vs uniform-with-discrete checking. ``--cache-size`` sets the certified validator's
end-state cache (``CertifiedMotionOptions.cache_size``; 0 turns it off) for this process.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run


def _queries(mission) -> int:
    if "certified_pybullet_queries" in mission.extra:
        return int(mission.extra["certified_pybullet_queries"]) + (mission.collision_checks
                                                                   - int(mission.extra["certified_state_checks"]))
    return mission.collision_checks


def _geometric_mean(values: list[float]) -> float:
    return math.exp(float(np.mean(np.log(values)))) if values else math.nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=3)
    parser.add_argument("--first-world", type=int, default=1)
    parser.add_argument("--goals", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=300)
    parser.add_argument("--time-budget", type=float, default=4.0)
    parser.add_argument("--cache-size", type=int, default=None)
    parser.add_argument("--skip-equal-time", action="store_true")
    args = parser.parse_args()
    if args.cache_size is not None:
        from shrink_sampler.ompl_adapter import certified_motion_validator

        # The planner builds its validator with default options; a benchmark may change the default.
        options = certified_motion_validator.CertifiedMotionOptions(cache_size=args.cache_size)
        certified_motion_validator.CertifiedMotionOptions = lambda: options
    seeds = range(args.first_world, args.first_world + args.worlds)
    print(f"Part 1: {args.worlds} worlds x {args.goals} missions x {args.iterations} iterations, RRT*, default range")
    print(f"{'sampler':>8} {'check':>10} {'cpu us/it':>10} {'queries/it':>11} {'certified %':>12}")
    for sampler in ("uniform", "shrink"):
        per = {}
        for check in ("discrete", "certified"):
            cpu = queries = iterations = 0.0
            accepted = certified = 0.0
            for seed in seeds:
                task = TaskSpec(f"world{seed}", 6, args.goals, seed)
                for m in execute_run(RunSpec(task, 0, sampler, args.iterations, PlannerOptions.time_limit_s,
                                             motion_check=check)).missions:
                    cpu += m.planning_cpu_s
                    queries += _queries(m)
                    iterations += m.iterations
                    accepted += m.extra.get("certified_accepted_length", 0.0)
                    certified += m.extra.get("certified_certified_length", 0.0)
            per[check] = (cpu / iterations, queries / iterations)
            share = f"{100 * certified / accepted:12.1f}" if accepted else f"{'':>12}"
            print(f"{sampler:>8} {check:>10} {1e6 * cpu / iterations:10.0f} {queries / iterations:11.1f} {share}")
        print(f"{sampler:>8} {'ratio':>10} {per['certified'][0] / per['discrete'][0]:10.2f} "
              f"{per['certified'][1] / per['discrete'][1]:11.2f}")

    if args.skip_equal_time:
        return
    print(f"\nPart 2: equal time, {args.time_budget} CPU s per mission")
    print(f"{'sampler':>8} {'check':>10} {'solved':>7} {'first s (gm)':>13} {'vs uniform+discrete':>20} {'best cost':>10}")
    results = {}
    for sampler in ("uniform", "shrink"):
        for check in ("discrete", "certified"):
            missions = []
            for seed in seeds:
                task = TaskSpec(f"world{seed}", 6, args.goals, seed)
                missions += execute_run(RunSpec(task, 0, sampler, None, PlannerOptions.time_limit_s,
                                                time_budget_s=args.time_budget, motion_check=check)).missions
            results[sampler, check] = missions
    reference = results["uniform", "discrete"]
    for (sampler, check), missions in results.items():
        both = [(m.first_solution_cpu_s, r.first_solution_cpu_s) for m, r in zip(missions, reference)
                if m.first_solution_cpu_s and r.first_solution_cpu_s]
        ratio = _geometric_mean([a / b for a, b in both])
        first = _geometric_mean([a for a, _ in both])
        costs = [m.path_length for m in missions if m.path_length is not None]
        print(f"{sampler:>8} {check:>10} {sum(m.solved for m in missions):3d}/{len(missions):<3d} {first:13.3f} "
              f"{ratio:20.2f} {np.mean(costs) if costs else math.nan:10.2f}")


if __name__ == "__main__":
    main()
