"""Uniform RRT* against its own range at equal time: is OMPL's default range the right default?

Usage: python benchmarks/uniform_by_range.py [docs/range_equal_time/results_missions.csv]

Reads the per-mission CSV the ``range_equal_time`` suite's report writes and prints, for the
uniform sampler at each range, over the missions every range ran (same tasks, seeds and goals):
missions solved, the best cost (path length at the end of the budget) over the missions every
range solved (median and mean, paired), the median CPU time to the first solution (an unsolved
mission counts as its budget) and the median iterations and rewires per mission. Judged by
uniform's own numbers only, never by shrink's gain (issue 9).
"""

from __future__ import annotations

import csv
import statistics
import sys
from collections import defaultdict


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else "docs/range_equal_time/results_missions.csv"
    by_range: dict[str, dict[tuple[str, str, str], dict[str, str]]] = defaultdict(dict)
    for row in csv.DictReader(open(path, encoding="utf-8")):
        if row["sampler"] == "uniform":
            by_range[row["spec_range"]][(row["task"], row["seed"], row["goal"])] = row
    shared = set.intersection(*(set(missions) for missions in by_range.values()))
    solved_by_all = [k for k in shared if all(m[k]["solved"] == "True" for m in by_range.values())]
    print(f"{len(shared)} missions run at every range; {len(solved_by_all)} solved at every range")
    print("| range | solved | best cost, median / mean (solved at every range) | first solution CPU s, median "
          "| iterations, median | rewires, median |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, missions in sorted(by_range.items(), key=lambda item: float(item[1][next(iter(shared))]["range"])):
        rows = [missions[k] for k in shared]
        costs = [float(missions[k]["path_length"]) for k in solved_by_all]
        first = [float(r["first_solution_cpu_s"]) if r["solved"] == "True" else float(r["planning_cpu_s"]) for r in rows]
        print(f"| {name} ({float(rows[0]['range']):.2f}) | {sum(r['solved'] == 'True' for r in rows)}/{len(rows)} | "
              f"{statistics.median(costs):.2f} / {statistics.mean(costs):.2f} | {statistics.median(first):.2f} | "
              f"{statistics.median(int(r['iterations']) for r in rows):.0f} | "
              f"{statistics.median(int(r['rewires']) for r in rows):.0f} |")


if __name__ == "__main__":
    main()
