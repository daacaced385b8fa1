"""Equal-time ratios against uniform (checked discretely, when the suite has it): first solution and CPU per iteration.

Usage: python benchmarks/equal_time_ratios.py [docs/equal_time/results_missions.csv]

Reads the per-mission CSV the ``equal_time`` suite's report writes. For each arm (sampler,
carve rule, motion check) it prints geometric means, over the missions paired with uniform
checked discretely (or, in suites without discrete checks such as ``arm_equal_time``, with
certified ones), of:

- the CPU time to the first solution, with an unsolved mission counted at the CPU time it ran
  (its budget: a lower bound of its time), over all missions and over those both solved;
- the planning CPU per iteration.

It also prints the missions each arm solved. The report's table gives the paired medians with
CIs; this gives the ratios that issue 11's goals are stated in.
"""

from __future__ import annotations

import csv
import math
import sys
from collections import defaultdict


def _first_cpu(row: dict[str, str]) -> float:
    return float(row["first_solution_cpu_s"]) if row["solved"] == "True" else float(row["planning_cpu_s"])


def _geometric_mean(logs: list[float]) -> float:
    return math.exp(sum(logs) / len(logs)) if logs else math.nan


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else "docs/equal_time/results_missions.csv"
    arms: dict[tuple[str, str, str], dict[tuple[str, str, str], dict[str, str]]] = defaultdict(dict)
    for row in csv.DictReader(open(path, encoding="utf-8")):
        carve = row["carve"] if row["sampler"] == "shrink" else ""
        arms[(row["sampler"], carve, row["motion_check"])][(row["task"], row["seed"], row["goal"])] = row
    base = arms.get(("uniform", "", "discrete")) or arms[("uniform", "", "certified")]
    print("| arm | missions | solved | first solution, gm ratio (all) | (both solved: n) | CPU per iteration, gm ratio |")
    print("|---|---:|---:|---:|---:|---:|")
    for (sampler, carve, check), missions in sorted(arms.items()):
        every, both, per_iteration = [], [], []
        for key, row in missions.items():
            other = base[key]
            ratio = math.log(_first_cpu(row) / _first_cpu(other))
            every.append(ratio)
            if row["solved"] == "True" and other["solved"] == "True":
                both.append(ratio)
            per_iteration.append(math.log((float(row["planning_cpu_s"]) / int(row["iterations"]))
                                          / (float(other["planning_cpu_s"]) / int(other["iterations"]))))
        name = " ".join(part for part in (sampler, carve, check) if part)
        solved = sum(row["solved"] == "True" for row in missions.values())
        print(f"| {name} | {len(missions)} | {solved} | {_geometric_mean(every):.2f}x | "
              f"{_geometric_mean(both):.2f}x ({len(both)}) | {_geometric_mean(per_iteration):.2f}x |")


if __name__ == "__main__":
    main()
