"""CPU to the first solution and where it goes, per planner, sampler and mission index.

Usage::

    python benchmarks/first_solution_split.py [--suite scenarios/first_solution.json] [--out out/first_solution]

Reads the finished runs of a suite (``shrink-sampler bench --suite ... --out ...``) and prints,
for every planner x sampler x mode (missions stopped at the first solution, or equal time) x
mission index (1-based):

- missions solved;
- the geometric mean of the CPU seconds to the first solution over the missions solved, with
  its 95 % bootstrap interval (:func:`shrink_sampler.experiments.planner_comparison.geometric_mean_ci`,
  the bootstrap conventions of :mod:`shrink_sampler.experiments.paired_statistics`), and for
  the shrinking sampler the geometric mean of its paired ratio to uniform sampling on the same
  planner over the missions both solved;
- the pooled shares of pybullet, the motion validator, the validity checker, the sampler,
  carving and OMPL in the time up to the first solution (``time_split_first_s``) and over the
  whole mission (``time_split_s``), see :mod:`shrink_sampler.planning.cpu_split`.

Then the table "against OMPL's planners" of the report, and the measuring overhead: the timed
calls per CPU second of planning, times the cost of one timer wrapper measured here on a no-op
(wrapped minus bare), as a share of the mission's time.
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

from shrink_sampler.experiments.planner_comparison import mission_index_rows, planner_markdown, planner_rows
from shrink_sampler.experiments.run_files import load_suite_results
from shrink_sampler.experiments.suite import load_suite
from shrink_sampler.planning.cpu_split import SHARES, TimeSplit

SHORT = {"pybullet": "pyb", "motion_validator": "mv", "validity_checker": "vc", "sampler": "smp", "carving": "carve",
         "ompl": "ompl"}


def wrapper_cost_s(repeats: int = 200_000) -> float:
    """Seconds one TimeSplit wrapper adds to a call (best of 5, wrapped no-op minus bare no-op)."""
    class Owner:
        def noop(self) -> None:
            return None

    bare = Owner()
    wrapped = Owner()
    split = TimeSplit()
    split.wrap(wrapped, ("noop",), "pybullet")
    split.start()
    bare_s = min(timeit.repeat(bare.noop, number=repeats, repeat=5)) / repeats
    wrapped_s = min(timeit.repeat(wrapped.noop, number=repeats, repeat=5)) / repeats
    return max(wrapped_s - bare_s, 0.0)


def _shares(shares: dict[str, float] | None) -> str:
    if shares is None:
        return "n/a"
    return " ".join(f"{SHORT[s]} {100.0 * shares[s]:4.1f}" for s in SHARES)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", type=Path, default=Path("scenarios/first_solution.json"))
    parser.add_argument("--out", type=Path, default=Path("out/first_solution"))
    args = parser.parse_args(argv)
    suite = load_suite(args.suite)
    documents = load_suite_results(suite, args.out)
    print(f"{suite.name}: {len(documents)} of {len(suite.runs())} runs finished in {args.out}")
    if not documents:
        return 1
    rows = mission_index_rows(suite, documents)
    print("\nCPU s to the first solution (geometric mean over solved missions [95 % bootstrap CI]); ratio: paired "
          "with uniform on the same planner; shares in % of the time up to the first solution | over the mission")
    header = f"{'planner':12} {'sampler':8} {'mode':6} {'m':>2} {'solved':>7}  {'CPU to first':34} {'vs uniform':34}"
    print(header)
    for r in rows:
        mode = "first" if r.first_solution else "equal"
        print(f"{r.planner:12} {r.sampler:8} {mode:6} {r.mission:2d} {r.solved:3d}/{r.missions:<3d}  "
              f"{r.first_cpu.cell(3):34} {r.first_cpu_ratio.cell(3):34}")
        print(f"{'':34}first: {_shares(r.shares_first)} | mission: {_shares(r.shares_mission)}")
    print("\nAgainst OMPL's planners (pooled over missions):\n")
    print(planner_markdown(planner_rows(suite, documents)))
    cost = wrapper_cost_s()
    rates = [r.calls_per_second for r in rows if r.calls_per_second is not None]
    if rates:
        low, high = min(rates), max(rates)
        print(f"\nMeasuring overhead: one timer wrapper costs {1e6 * cost:.2f} us here; {low:.0f}-{high:.0f} timed "
              f"calls per CPU second of planning, i.e. {100 * cost * low:.2f}-{100 * cost * high:.2f} % of the time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
