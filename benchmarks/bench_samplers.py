"""Uniform vs shrinking sampler side by side: what the shrinking sampler costs per iteration.

Usage: python benchmarks/bench_samplers.py [--worlds 5] [--goals 3] [--iterations 1000]
                                           [--carve contact|obstacle]

For each world (seeds 1..N, 6 rooms) both samplers make the bench's run of that world with run
seed 0 (:mod:`shrink_sampler.planning.runs`): the same start, goals and planner seeds. Prints per
world: planning CPU time of each (wall time is at the mercy of whatever else runs on the machine),
the ratio, the share of the
shrinking run's planning time spent in sampling plus carving, and the time per collision
check (the samplers steer RRT* differently, so they do different numbers of checks).
"""

from __future__ import annotations

import argparse

import numpy as np

from shrink_sampler.carving.carve_rules import carve_rule_names
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=5)
    parser.add_argument("--goals", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--carve", choices=carve_rule_names(), default="contact")
    args = parser.parse_args()

    print(f"{args.worlds} worlds x {args.goals} missions x {args.iterations} iterations, carve={args.carve}")
    header = (f"{'world':>5} {'uniform cpu s':>10} {'shrink cpu s':>9} {'ratio':>6} {'sample+carve %':>15} "
              f"{'us/check u':>11} {'us/check s':>11} {'rejected u':>11} {'rejected s':>11}")
    print(header)
    totals = np.zeros(7)
    for seed in range(1, args.worlds + 1):
        task = TaskSpec(f"world{seed}", 6, args.goals, seed)
        uniform, shrink = (execute_run(RunSpec(task, 0, sampler, args.iterations, PlannerOptions.time_limit_s,
                                               args.carve)).missions
                           for sampler in ("uniform", "shrink"))
        # CPU time of the planning process: other load on a shared machine does not inflate it.
        tu = sum(r.planning_cpu_s for r in uniform)
        ts = sum(r.planning_cpu_s for r in shrink)
        overhead = sum(r.extra["sampler_time_s"] + r.extra["carve_time_s"] for r in shrink)
        cu = sum(r.collision_checks for r in uniform)
        cs = sum(r.collision_checks for r in shrink)
        ru = sum(r.rejected_nodes for r in uniform)
        rs = sum(r.rejected_nodes for r in shrink)
        wall_u = sum(r.planning_time_s for r in uniform)
        wall_s = sum(r.planning_time_s for r in shrink)
        totals += (tu, ts, overhead, ru, rs, wall_u, wall_s)
        print(f"{seed:5d} {tu:10.2f} {ts:9.2f} {ts / tu:6.2f} {100 * overhead / ts:15.2f} "
              f"{1e6 * tu / cu:11.1f} {1e6 * ts / cs:11.1f} {ru:11d} {rs:11d}")
    tu, ts, overhead, ru, rs, wall_u, wall_s = totals
    print(f"{'all':>5} {tu:10.2f} {ts:9.2f} {ts / tu:6.2f} {100 * overhead / ts:15.2f} {'':>11} {'':>11} "
          f"{int(ru):11d} {int(rs):11d}")
    print(f"shrinking sampler: sampling + carving = {100 * overhead / ts:.2f} % of its planning CPU time; "
          f"CPU time {ts / tu:.2f}x uniform (wall time {wall_s / wall_u:.2f}x); "
          f"rejected nodes {100 * (rs - ru) / ru:+.1f} %")


if __name__ == "__main__":
    main()
