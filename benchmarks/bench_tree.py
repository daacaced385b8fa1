"""Benchmarks of the sample-space tree (issue 3 targets), printed as a table.

Usage::

    PYTHONPATH=. python benchmarks/bench_tree.py           # full run (about a minute)
    PYTHONPATH=. python benchmarks/bench_tree.py --quick   # smaller counts (a few seconds)
    PYTHONPATH=. python benchmarks/bench_tree.py --clock cpu   # CPU time instead of wall time

Targets (d = 3, depth 8, a 10 m x 6 m floor and yaw): sample >= 1e6 samples/s in batches of
10,000; one buffered sample <= 5 us amortised; carving a base collision (disc of radius
0.2 m extruded over yaw) <= 1 ms median; <= 64 MiB after 10,000 random disc carves.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from shrink_sampler import SampleSpaceTree
from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion

LOW3 = np.array([-5.0, -3.0, -np.pi])
HIGH3 = np.array([5.0, 3.0, np.pi])
PERIODIC3 = np.array([False, False, True])
#: What the timings measure: wall time, or this process's CPU time (on a shared machine wall
#: time also counts waiting for a core, so CPU time compares runs better).
CLOCKS: dict[str, Callable[[], float]] = {"wall": time.perf_counter, "cpu": time.process_time}


def floor_tree(depth: int = 8) -> SampleSpaceTree:
    return SampleSpaceTree(LOW3, HIGH3, depth, periodic=PERIODIC3)


def random_discs(rng: np.random.Generator, n: int, radius: float = 0.2) -> list[DiscRegion]:
    centres = rng.uniform(LOW3[:2], HIGH3[:2], size=(n, 2))
    return [DiscRegion(c, radius, axes=(0, 1)) for c in centres]


def timed(fn, repeat: int, clock: Callable[[], float]) -> np.ndarray:
    out = np.empty(repeat)
    for i in range(repeat):
        t0 = clock()
        fn()
        out[i] = clock() - t0
    return out


def bench_sampling(rows: list, quick: bool, clock: Callable[[], float]) -> None:
    rng = np.random.default_rng(1)
    for label, carves in (("empty tree", 0), ("after 1000 disc carves", 1000)):
        tree = floor_tree()
        for region in random_discs(rng, carves):
            tree.carve_region(region)
        tree.sample(10_000, rng)  # warm up
        batches = 20 if quick else 100
        t = timed(lambda tree=tree: tree.sample(10_000, rng), batches, clock)
        rows.append((f"sample, batches of 10,000 ({label})", f"{10_000 / np.median(t) / 1e6:.2f} M samples/s",
                     ">= 1.0 M/s", f"median of {batches} batches; free fraction {tree.free_fraction:.3f}"))
        sampler = tree.sampler(rng, batch_size=1024)
        n = 50_000 if quick else 300_000
        t0 = clock()
        for _ in range(n):
            sampler.draw()
        per = (clock() - t0) / n
        rows.append((f"one sample via BufferedSampler.draw ({label})", f"{per * 1e6:.2f} us", "<= 5 us",
                     f"amortised over {n} draws, batch 1024"))
    # Interleaved: a carve after every 100 draws (the shrinking sampler's pattern).
    tree = floor_tree()
    sampler = tree.sampler(rng, batch_size=1024)
    discs = random_discs(rng, 500 if quick else 2000)
    t_draw = 0.0
    draws = 0
    for region in discs:
        t0 = clock()
        for _ in range(100):
            sampler.draw()
        t_draw += clock() - t0
        draws += 100
        tree.carve_region(region)
    rows.append(("one sample, a carve after every 100 draws", f"{t_draw / draws * 1e6:.2f} us", "<= 5 us",
                 f"{draws} draws, carve time excluded; lazy re-check in chunks of 128"))


def bench_carving(rows: list, quick: bool, clock: Callable[[], float]) -> None:
    rng = np.random.default_rng(2)
    n = 300 if quick else 1000
    tree = floor_tree()
    discs = random_discs(rng, n)
    tree.carve_region(random_discs(rng, 1)[0])  # warm up
    t, cpu_all = np.empty(n), np.empty(n)
    for i, r in enumerate(discs):
        c0, t0 = time.process_time(), clock()
        tree.carve_region(r)
        t[i], cpu_all[i] = clock() - t0, time.process_time() - c0
    # CPU time as well: on a shared machine wall time also counts waiting for a core.
    cpu = []
    probe = floor_tree()
    for r in random_discs(np.random.default_rng(5), min(200, n)):
        c0 = time.process_time()
        probe.carve_region(r)
        cpu.append(time.process_time() - c0)
    first = min(200, n)
    rows.append(("carve disc r=0.2 over yaw (first 200 into a fresh tree)", f"{np.median(t[:first]) * 1e3:.3f} ms",
                 "<= 1 ms median", f"p90 {np.percentile(t[:first], 90) * 1e3:.3f} ms; CPU-time median {np.median(cpu) * 1e3:.3f} ms"))
    rows.append((f"carve disc r=0.2 over yaw (all {n}, tree filling up)", f"{np.median(t) * 1e3:.3f} ms",
                 "<= 1 ms median", f"p90 {np.percentile(t, 90) * 1e3:.3f} ms; CPU-time median {np.median(cpu_all) * 1e3:.3f} ms; "
                 f"free fraction after {tree.free_fraction:.3f}"))
    # Carving the same disc again (nothing new): the cost of a repeated collision.
    again = timed(lambda: tree.carve_region(discs[-1]), 50, clock)
    rows.append(("carve the same disc again (no change)", f"{np.median(again) * 1e3:.3f} ms", "", ""))
    # A rounded rectangle (a wall footprint grown by the base radius) with yaw dependence.
    fresh = floor_tree()
    rects = [RoundedRectangleRegion(rng.uniform(LOW3[:2], HIGH3[:2]), (1.0, 0.05), rng.uniform(-np.pi, np.pi), 0.2)
             for _ in range(50)]
    t = np.array([timed(lambda r=r: fresh.carve_region(r), 1, clock)[0] for r in rects])
    rows.append(("carve wall footprint 2 m x 0.1 m + 0.2 m", f"{np.median(t) * 1e3:.3f} ms", "", "median of 50"))
    # restore of a disc carved alone
    solo = floor_tree()
    t = []
    for region in random_discs(rng, 50):
        solo.carve_region(region)
        t.append(timed(lambda region=region: solo.restore_region(region), 1, clock)[0])
    rows.append(("restore a carved disc", f"{np.median(t) * 1e3:.3f} ms", "", "median of 50"))


def bench_memory(rows: list, quick: bool, clock: Callable[[], float]) -> None:
    rng = np.random.default_rng(3)
    n = 2000 if quick else 10_000
    tree = floor_tree()
    peak_bytes, peak_nodes = 0, 0
    t0 = clock()
    for i, region in enumerate(random_discs(rng, n)):
        tree.carve_region(region)
        if i % 50 == 0:
            peak_bytes = max(peak_bytes, tree.nbytes)
            peak_nodes = max(peak_nodes, tree.node_count)
    elapsed = clock() - t0
    tree.check_invariants()
    rows.append((f"memory after {n} random disc carves", f"{tree.nbytes / 2**20:.2f} MiB", "<= 64 MiB",
                 f"{tree.node_count} nodes; free fraction {tree.free_fraction:.4f}; {elapsed:.1f} s total"))
    rows.append((f"peak memory during those {n} carves", f"{peak_bytes / 2**20:.2f} MiB", "<= 64 MiB",
                 f"peak {peak_nodes} nodes (sampled every 50 carves)"))
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "tree.sst"
        tree_mid = floor_tree()
        for region in random_discs(rng, 500):
            tree_mid.carve_region(region)
        t_save = timed(lambda: tree_mid.save(path, signature="bench"), 3, clock)
        t_load = timed(lambda: SampleSpaceTree.load(path, expected_signature="bench"), 3, clock)
        rows.append(("save / load after 500 discs", f"{np.median(t_save) * 1e3:.1f} / {np.median(t_load) * 1e3:.1f} ms",
                     "", f"file {path.stat().st_size / 2**20:.2f} MiB, {tree_mid.node_count} nodes"))
    pts = tree_mid.sample(100_000, rng)
    t = timed(lambda: tree_mid.is_free(pts), 10, clock)
    rows.append(("is_free, 100,000 points", f"{100_000 / np.median(t) / 1e6:.2f} M points/s", "", ""))


def bench_d4(rows: list, quick: bool, clock: Callable[[], float]) -> None:
    rng = np.random.default_rng(4)
    tree = SampleSpaceTree(np.append(LOW3, -np.pi / 2), np.append(HIGH3, np.pi / 2), 7,
                           periodic=np.append(PERIODIC3, False))
    n = 20 if quick else 100
    t = np.array([timed(lambda r=r: tree.carve_region(r), 1, clock)[0] for r in random_discs(rng, n)])
    rows.append(("d=4 depth 7: carve disc r=0.2 over yaw and axis 3", f"{np.median(t) * 1e3:.2f} ms", "works",
                 f"median of {n}; {tree.node_count} nodes, {tree.nbytes / 2**20:.1f} MiB"))
    ts = timed(lambda: tree.sample(10_000, rng), 10, clock)
    pts = tree.sample(10_000, rng)
    assert tree.is_free(pts).all()
    rows.append(("d=4 depth 7: sample, batches of 10,000", f"{10_000 / np.median(ts) / 1e6:.2f} M samples/s", "works", ""))
    tree.check_invariants()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="smaller counts, a few seconds")
    parser.add_argument("--clock", choices=sorted(CLOCKS), default="wall",
                        help="what timings measure: wall time (default) or this process's CPU time")
    args = parser.parse_args()
    clock = CLOCKS[args.clock]
    rows: list[tuple[str, str, str, str]] = []
    bench_sampling(rows, args.quick, clock)
    bench_carving(rows, args.quick, clock)
    bench_memory(rows, args.quick, clock)
    bench_d4(rows, args.quick, clock)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# bench_tree {'--quick ' if args.quick else ''}| {args.clock} time "
          f"| numpy {np.__version__} | Python {platform.python_version()} "
          f"| {platform.processor() or platform.machine()} | {os.cpu_count()} CPUs | load average at end {load:.2f}")
    widths = [max(len(r[i]) for r in rows + [("what", "measured", "target", "notes")]) for i in range(4)]
    header = ("what", "measured", "target", "notes")
    print("| " + " | ".join(h.ljust(w) for h, w in zip(header, widths)) + " |")
    print("|" + "|".join("-" * (w + 2) for w in widths) + "|")
    for r in rows:
        print("| " + " | ".join(c.ljust(w) for c, w in zip(r, widths)) + " |")


if __name__ == "__main__":
    main()
