"""What experience draws buy: iterations and CPU to the first solution, per mission index.

Usage::

    python benchmarks/bench_experience.py [--worlds 300:6 301:8 302:6] [--seeds 0 1 2]
                                          [--shares 0 0.1 0.25] [--goals 5] [--iterations 4000]
                                          [--carve obstacle|arm] [--json out.json]

Runs RRT* with the shrinking sampler (``--carve``, default ``obstacle``) on worlds no suite uses, successive
missions in one world, every mission stopped at its first solution (``stop_at_first_solution``),
once per experience share (:attr:`ShrinkingSamplingOptions.experience_share`) with the same seeds,
one process (``--workers 1`` in spirit: runs one after another). Prints per mission index and
share: missions solved, the geometric mean of iterations and CPU seconds to the first solution,
and the geometric mean of the paired ratio (share s / share 0, same world, seed and mission,
both solved) with its 95 % bootstrap interval
(:func:`shrink_sampler.experiments.planner_comparison.geometric_mean_ci`); then the same pooled
over missions 2 and later (mission 1 has no experience: its draws are identical at every share).
Iterations are deterministic given the seeds; CPU seconds carry the machine's noise.
"""

from __future__ import annotations

import argparse
import json
import sys

from shrink_sampler.experiments.planner_comparison import geometric_mean_ci
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run


def _world(text: str) -> tuple[int, int]:
    seed, rooms = text.split(":")
    return int(seed), int(rooms)


def measure(worlds, seeds, shares, goals: int, iterations: int, carve: str = "obstacle") -> list[dict]:
    rows = []
    for world_seed, rooms in worlds:
        task = TaskSpec(f"exp{world_seed}", rooms, goals, world_seed)
        for seed in seeds:
            for share in shares:
                spec = RunSpec(task, seed, "shrink", iterations=iterations, carve=carve,
                               stop_at_first_solution=True, experience_share=share)
                result = execute_run(spec)
                for m in result.missions:
                    rows.append({"world": world_seed, "rooms": rooms, "seed": seed, "share": share,
                                 "mission": m.mission + 1, "solved": m.solved,
                                 "iterations": m.first_solution_iteration, "cpu_s": m.first_solution_cpu_s,
                                 "collision_checks": m.collision_checks, "vertices": m.extra.get("vertices")})
                print(f"world {world_seed} seed {seed} share {share}: "
                      + " ".join(f"{r['iterations']}" for r in rows[-len(result.missions):]), file=sys.stderr)
    return rows


def _format(estimate) -> str:
    if estimate.value is None:
        return "n/a"
    interval = "" if estimate.ci is None else f" [{estimate.ci[0]:.2f}, {estimate.ci[1]:.2f}]"
    return f"{estimate.value:.2f}{interval} (n={estimate.n})"


def report(rows: list[dict], shares) -> None:
    by_key = {(r["world"], r["seed"], r["mission"], r["share"]): r for r in rows}
    missions = sorted({r["mission"] for r in rows})
    groups = [(f"mission {k}", [k]) for k in missions] + [("missions 2+", [k for k in missions if k >= 2])]
    baseline = shares[0]
    for label, wanted in groups:
        print(f"\n{label}")
        for share in shares:
            mine = [r for r in rows if r["share"] == share and r["mission"] in wanted]
            solved = [r for r in mine if r["solved"] and r["iterations"] is not None]
            line = (f"  share {share:<5}: solved {len(solved)}/{len(mine)}; "
                    f"iterations {_format(geometric_mean_ci(r['iterations'] for r in solved))}; "
                    f"CPU s {_format(geometric_mean_ci(r['cpu_s'] for r in solved))}")
            if share != baseline:
                pairs = [(r, by_key[(r["world"], r["seed"], r["mission"], baseline)]) for r in solved]
                pairs = [(a, b) for a, b in pairs if b["solved"] and b["iterations"]]
                it = geometric_mean_ci(a["iterations"] / b["iterations"] for a, b in pairs)
                cpu = geometric_mean_ci(a["cpu_s"] / b["cpu_s"] for a, b in pairs if b["cpu_s"])
                line += f"\n      ratio to share {baseline}: iterations {_format(it)}; CPU {_format(cpu)}"
            print(line)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", nargs="+", type=_world, default=[(300, 6), (301, 8), (302, 6)],
                        help="world_seed:rooms pairs")
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--shares", nargs="+", type=float, default=[0.0, 0.1, 0.25])
    parser.add_argument("--goals", type=int, default=5, help="missions per run")
    parser.add_argument("--iterations", type=int, default=4000, help="iteration budget per mission")
    parser.add_argument("--carve", default="obstacle", help="carve rule (default obstacle)")
    parser.add_argument("--json", help="write the rows here")
    args = parser.parse_args(argv)
    rows = measure(args.worlds, args.seeds, args.shares, args.goals, args.iterations, args.carve)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)
    report(rows, args.shares)
    return 0


if __name__ == "__main__":
    sys.exit(main())
