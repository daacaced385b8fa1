"""Issue 12's gap per successive mission and per task: how much of the ceilings' reductions the arm rules reach.

Usage: python benchmarks/arm_gap_shares.py [docs/arm_gap/results_missions.csv]

Reads the per-mission CSV the ``arm_gap`` suite's report writes. For every mission number
(goal 1, 2, ... of a run) and every task it pools the rejected nodes of each arm over the
seeds and prints, against uniform: each shrink rule's reduction, the base oracle's and the
arm-oracle's, the arm rule's share of the arm-oracle's reduction, and the gap it closes,
``(arm - oracle) / (arm-oracle - oracle)`` (the issue's goal: at least 0.5 pooled).
"""

from __future__ import annotations

import csv
import sys
from collections import Counter, defaultdict

RULES = ("obstacle", "arm-cells", "arm")


def _arm(row: dict[str, str]) -> str:
    return f"shrink-{row['carve']}" if row["sampler"] == "shrink" else row["sampler"]


def pooled(rows: list[dict[str, str]], key: str) -> dict[str, Counter]:
    """Rejected nodes summed per arm and per value of ``key`` ("goal" or "task")."""
    totals: dict[str, Counter] = defaultdict(Counter)
    for row in rows:
        totals[_arm(row)][row[key]] += int(row["rejected_nodes"])
        totals[_arm(row)]["all"] += int(row["rejected_nodes"])
    return totals


def print_table(totals: dict[str, Counter], key: str) -> None:
    shrink = [f"shrink-{r}" for r in RULES if f"shrink-{r}" in totals]
    print(f"| {key} | uniform | " + " | ".join(s.removeprefix("shrink-") for s in shrink)
          + " | base oracle | arm-oracle | arm: share of the arm-oracle's reduction | arm: gap closed |")
    print("|---" * (7 + len(shrink) - 1) + "|")
    values = sorted((k for k in totals["uniform"] if k != "all"), key=lambda k: (len(k), k)) + ["all"]
    for value in values:
        uniform = totals["uniform"][value]
        cut = {arm: 100.0 * (totals[arm][value] / uniform - 1.0) for arm in shrink + ["oracle", "arm-oracle"]}
        cells = [f"{totals[arm][value]} ({cut[arm]:+.1f} %)" for arm in shrink]
        arm, oracle, ceiling = cut.get("shrink-arm"), cut["oracle"], cut["arm-oracle"]
        share = f"{arm / ceiling:.2f}" if arm is not None else "n/a"
        gap = f"{(arm - oracle) / (ceiling - oracle):.2f}" if arm is not None else "n/a"
        label = "**pooled**" if value == "all" else value
        print(f"| {label} | {uniform} | " + " | ".join(cells) + f" | {oracle:+.1f} % | {ceiling:+.1f} % | {share} | {gap} |")


def main() -> None:
    path = sys.argv[1] if len(sys.argv) > 1 else "docs/arm_gap/results_missions.csv"
    with open(path, newline="") as stream:
        rows = list(csv.DictReader(stream))
    for key, title in (("goal", "mission"), ("task", "task")):
        print_table(pooled(rows, key), title)
        print()


if __name__ == "__main__":
    main()
