"""What a world edit costs the knowledge: removing one box from a base tree with provenance.

Usage: PYTHONPATH=. python benchmarks/bench_world_edits.py [--repeats 30] [--json out.json]

For each base rule the tree is the sampler's (base x and y, depth 9 on the 10 x 6 m floor,
the same 2 cm voxels on the larger floor), and one box, the *target*, is carved the way the
rule carves it (``obstacle``: its footprint grown by the base radius; ``contact``: discs of
contact points every 5 cm along its faces). Before it, k carves of *other* boxes are made
(k = 1, 10, 100: the knowledge of earlier missions; for ``obstacle`` one region per box of a
30-room 20 x 12 m world, nearest boxes first so that the target's neighbours are among them;
the target is the wall of median length, then the longest).
Then :meth:`CarveProvenance.forget_box` removes the target; the target is carved again
before the next repeat. Printed per rule and k: the median and maximum process time of the
removal (ms), the median time of carving the target's regions in the first place and the
ratio (machine load cancels in it), the regions restored and the voxels freed (deterministic:
equal at every k once the neighbours are in, which is what makes the cost independent of the
history).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

from shrink_sampler.carving.base_carving import BaseCarvingOptions
from shrink_sampler.carving.base_provenance import base_regions
from shrink_sampler.carving.provenance import CarveProvenance
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.model import configuration_bounds
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world import WorldOptions, generate_world


def base_tree(world, depth: int) -> SampleSpaceTree:
    low, high = configuration_bounds(world.bounds)
    return SampleSpaceTree(low[:2], high[:2], depth)


def contact_report(world, box_id: str, spacing: float = 0.05) -> CollisionReport:
    """A base report on box ``box_id`` with contact points every ``spacing`` m along its faces."""
    box = world.box_by_id(box_id)
    corners = box.footprint_corners()
    points = []
    for start, end in zip(corners, np.roll(corners, -1, axis=0)):
        count = max(1, int(math.ceil(np.hypot(*(end - start)) / spacing)))
        points.extend(start + (end - start) * t for t in np.arange(count) / count)
    xyz = np.column_stack([np.array(points), np.full(len(points), 0.1)])
    return CollisionReport(configuration=np.zeros(7), robot_link="base_link", obstacle=f"box:{world.box_index(box_id)}",
                           points_on_obstacle=xyz, points_on_robot=xyz, distances=np.full(len(xyz), -0.01),
                           footprint=ObstacleFootprint.of_box(box))


def measure(world, depth: int, mode: str, target: str, others: list[str], k: int, repeats: int) -> dict:
    options = BaseCarvingOptions(mode=mode)
    tree = base_tree(world, depth)
    provenance = CarveProvenance(tree)
    other_regions: list[tuple[str, object]] = []
    for box_id in others:
        for region in base_regions(contact_report(world, box_id), options, (0, 1)):
            other_regions.append((box_id, region))
    if len(other_regions) < k:
        raise SystemExit(f"only {len(other_regions)} other regions for k = {k}")
    for box_id, region in other_regions[:k]:
        provenance.carve(region, any_of=(box_id,))
    target_regions = base_regions(contact_report(world, target), options, (0, 1))
    times, carve_times, counts = [], [], None
    for _ in range(repeats):
        start = time.process_time()
        for region in target_regions:
            provenance.carve(region, any_of=(target,))
        carve_times.append(1e3 * (time.process_time() - start))
        restored = len(provenance.handles_of(target))
        start = time.process_time()
        freed = provenance.forget_box(target)
        times.append(1e3 * (time.process_time() - start))
        counts = {"restored": restored, "freed_voxels": freed}
    tree.check_invariants()
    median, carve = statistics.median(times), statistics.median(carve_times)
    return {"rule": mode, "k": k, "target_regions": len(target_regions), "median_ms": median, "max_ms": max(times),
            "carve_ms": carve, "edit_per_carve": median / carve, **(counts or {})}


def nearest_others(world, target: str) -> list[str]:
    centre = np.array(world.box_by_id(target).center[:2])
    candidates = [i for i, box in zip(world.box_ids, world.boxes) if i != target and box.kind != "lintel"]
    return sorted(candidates, key=lambda i: float(np.hypot(*(np.array(world.box_by_id(i).center[:2]) - centre))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--json", type=str, default=None)
    args = parser.parse_args()
    rows = []
    small = generate_world(1)
    walls = [i for i, box in zip(small.box_ids, small.boxes) if box.kind == "wall"]
    target = max(walls, key=lambda i: small.box_by_id(i).size[0])  # the longest wall: the largest footprint
    for k in (1, 10, 100):
        row = measure(small, 9, "contact", target, nearest_others(small, target), k, args.repeats)
        rows.append({**row, "rule": f"contact (longest wall, {small.box_by_id(target).size[0]:.2f} m)"})
    large = generate_world(1, WorldOptions(rooms=30, width=20.0, length=12.0))
    walls = sorted((i for i, box in zip(large.box_ids, large.boxes) if box.kind == "wall"),
                   key=lambda i: large.box_by_id(i).size[0])
    for name, target in (("median", walls[len(walls) // 2]), ("longest", walls[-1])):
        for k in (1, 10, 100):
            row = measure(large, 10, "obstacle", target, nearest_others(large, target), k, args.repeats)
            rows.append({**row, "rule": f"obstacle ({name} wall, {large.box_by_id(target).size[0]:.2f} m)"})
    print(f"{'rule':36} {'k':>4} {'target regions':>14} {'restored':>8} {'freed':>7} {'median ms':>9} {'max ms':>7} "
          f"{'carve ms':>8} {'edit/carve':>10}")
    for row in rows:
        print(f"{row['rule']:36} {row['k']:>4} {row['target_regions']:>14} {row['restored']:>8} "
              f"{row['freed_voxels']:>7} {row['median_ms']:>9.2f} {row['max_ms']:>7.2f} {row['carve_ms']:>8.2f} "
              f"{row['edit_per_carve']:>10.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(rows, handle, indent=1)


if __name__ == "__main__":
    main()
