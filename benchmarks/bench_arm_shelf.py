"""Uniform vs shrink on the arm-shelf scenario: paired runs over seeds, one table.

Usage: python benchmarks/bench_arm_shelf.py [--seeds 0 1 2] [--goals 3] [--iterations 3000] [--out FILE]

Each seed plans the same missions with both samplers (see :mod:`shrink_sampler.scenarios.arm_shelf`).
Prints per mission the rejected nodes, solved, planning time and carves, then totals; with
``--out`` the runs are also written as JSON (atomically).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.scenarios.arm_shelf import SAMPLERS, run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--goals", type=int, default=3)
    parser.add_argument("--iterations", type=int, default=3000)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    runs = [run(sampler, args.goals, seed, args.iterations) for seed in args.seeds for sampler in SAMPLERS]
    if args.out is not None:
        atomic_write_text(args.out, json.dumps(runs, indent=1) + "\n")
    print(f"{'seed':>4} {'mission':>7} {'sampler':>8} {'solved':>6} {'rejected':>8} {'time s':>7} {'cpu s':>6} "
          f"{'certified':>9} {'carves':>6} {'carved fraction':>15}")
    totals = {s: {"solved": 0, "rejected": 0, "cpu": 0.0, "missions": 0} for s in SAMPLERS}
    for result in runs:
        for m in result["missions"]:
            print(f"{result['seed']:>4} {m['mission']:>7} {result['sampler']:>8} {str(m['solved']):>6} "
                  f"{m['rejected_nodes']:>8} {m['planning_time_s']:>7.1f} {m['planning_cpu_s']:>6.1f} "
                  f"{m['certified_boxes']:>9} {m['carves']:>6} {1.0 - m['free_fraction']:>15.3g}")
            total = totals[result["sampler"]]
            total["solved"] += m["solved"]
            total["rejected"] += m["rejected_nodes"]
            total["cpu"] += m["planning_cpu_s"]
            total["missions"] += 1
    for sampler, total in totals.items():
        print(f"{sampler}: solved {total['solved']}/{total['missions']}, rejected nodes {total['rejected']}, "
              f"planning CPU {total['cpu']:.1f} s")


if __name__ == "__main__":
    main()
