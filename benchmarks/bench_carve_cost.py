"""What one carve costs: carves that remove nothing, repeated carves and new carves, by depth and d.

Usage::

    PYTHONPATH=. python benchmarks/bench_carve_cost.py            # depths 6-10, d = 2 and 3
    PYTHONPATH=. python benchmarks/bench_carve_cost.py --quick    # fewer calls

Targets: a carve that removes nothing at most 20 us, a repeated carve of a box already carved
at most 2 us (CPU time per call, this process).  The trees: d = 2 over a 10 m square, d = 3
over a 10 m x 6 m floor and a periodic yaw; each is first given 60 obstacle footprints
(rounded rectangles, the obstacle rule) and 60 boxes, so that the carves below meet a tree
with carved boundaries.  Rows:

- ``no-op: inside one voxel`` -- a new box 0.6 voxels wide each call;
- ``no-op: across voxel faces`` -- a new box 0.9 voxels wide around a voxel corner (it
  holds no whole voxel but its key range spans two voxels per axis);
- ``no-op: inside carved space`` -- a new box (new numbers) inside a box carved before;
- ``repeat: same box`` -- one of the boxes carved before, again;
- ``new: pixel box`` -- a new box 2.3 voxels wide (a maze pixel at depth 10);
- ``new: obstacle box`` -- a new box 0.8-2.5 m wide (whole yaw range for d = 3);
- ``new: obstacle footprint`` -- ``carve_region`` of a new rounded rectangle 2 m x 0.1 m
  grown by 0.2 m (the obstacle rule's footprint of a wall).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from shrink_sampler import SampleSpaceTree
from shrink_sampler.carving.base_regions import RoundedRectangleRegion

TREES = {
    2: (np.array([0.0, 0.0]), np.array([10.0, 10.0]), None),
    3: (np.array([-5.0, -3.0, -np.pi]), np.array([5.0, 3.0, np.pi]), np.array([False, False, True])),
}


def footprint(rng: np.random.Generator, low: np.ndarray, high: np.ndarray) -> RoundedRectangleRegion:
    return RoundedRectangleRegion(rng.uniform(low[:2], high[:2]), (1.0, 0.05), float(rng.uniform(-np.pi, np.pi)), 0.2)


def obstacle_box(rng: np.random.Generator, d: int, low: np.ndarray, high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lo = rng.uniform(low[:2], high[:2] - 0.8)
    hi = lo + rng.uniform(0.8, 2.5, 2)
    if d == 3:
        lo, hi = np.append(lo, -np.inf), np.append(hi, np.inf)
    return lo, hi


def prepared_tree(d: int, depth: int, rng: np.random.Generator) -> tuple[SampleSpaceTree, list]:
    low, high, periodic = TREES[d]
    tree = SampleSpaceTree(low, high, depth, periodic=periodic)
    boxes = []
    for _ in range(60):
        tree.carve_region(footprint(rng, low, high))
        lo, hi = obstacle_box(rng, d, low, high)
        tree.carve_box(lo, hi)
        boxes.append((lo, hi))
    return tree, boxes


def per_call_us(tree: SampleSpaceTree, calls: list, removes_nothing: bool) -> float:
    """CPU us per call; asserts what a no-op row claims (each call removed nothing)."""
    removed = 0
    began = time.process_time()
    for call in calls:
        removed += call(tree)
    spent = time.process_time() - began
    if removes_nothing and removed:
        raise AssertionError(f"a carve meant to remove nothing removed {removed} voxels")
    return spent / len(calls) * 1e6


def rows_for(d: int, depth: int, calls: int) -> list[tuple[str, float]]:
    rng = np.random.default_rng(depth * 10 + d)
    tree, boxes = prepared_tree(d, depth, rng)
    low, high, _ = TREES[d]
    size = tree.voxel_size
    tracked = 2  # x and y; for d = 3 the boxes span the whole yaw range

    def box_call(lo, hi):
        return lambda t: t.carve_box(lo, hi)

    def widen(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if d == 3:
            return np.append(lo, -np.inf), np.append(hi, np.inf)
        return lo, hi

    inside_voxel, across_faces, inside_carved, pixels = [], [], [], []
    for _ in range(calls):
        k = rng.integers(1, tree.total_voxels ** (1 / d) - 1, tracked)
        corner = low[:2] + k * size[:2]
        inside_voxel.append(box_call(*widen(corner + 0.2 * size[:2], corner + 0.8 * size[:2])))
        across_faces.append(box_call(*widen(corner - 0.45 * size[:2], corner + 0.45 * size[:2])))
        lo, hi = boxes[int(rng.integers(len(boxes)))]
        a = lo[:2] + rng.random(2) * 0.5 * (hi[:2] - lo[:2])
        inside_carved.append(box_call(*widen(a, a + 0.4 * (hi[:2] - lo[:2]))))
        centre = rng.uniform(low[:2] + 1, high[:2] - 1)
        pixels.append(box_call(*widen(centre, centre + 2.3 * size[:2])))
    repeats = [box_call(*boxes[i % len(boxes)]) for i in range(calls)]
    new_calls = max(calls // 10, 10)
    new_boxes = [box_call(*obstacle_box(rng, d, low, high)) for _ in range(new_calls)]
    new_footprints = [(lambda region: (lambda t: t.carve_region(region)))(footprint(rng, low, high))
                      for _ in range(new_calls)]
    return [
        ("no-op: inside one voxel", per_call_us(tree, inside_voxel, True)),
        ("no-op: across voxel faces", per_call_us(tree, across_faces, True)),
        ("no-op: inside carved space", per_call_us(tree, inside_carved, True)),
        ("repeat: same box", per_call_us(tree, repeats, True)),
        ("new: pixel box", per_call_us(tree, pixels, False)),
        ("new: obstacle box", per_call_us(tree, new_boxes, False)),
        ("new: obstacle footprint", per_call_us(tree, new_footprints, False)),
    ]


def calibration_us() -> float:
    """CPU us of one tiny numpy call here and now: on a shared machine every row scales with it."""
    x = np.zeros(2)
    began = time.process_time()
    for _ in range(20000):
        np.add(x, x)
    return (time.process_time() - began) / 20000 * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer calls per row")
    parser.add_argument("--depths", type=int, nargs="+", default=[6, 7, 8, 9, 10])
    args = parser.parse_args()
    calls = 200 if args.quick else 2000
    results = {(d, depth): dict(rows_for(d, depth, calls)) for d in (2, 3) for depth in args.depths}
    labels = list(next(iter(results.values())))
    print(f"# bench_carve_cost | numpy {np.__version__} | Python {platform.python_version()} | "
          f"CPU us per call, {calls} calls per no-op / repeat row, {max(calls // 10, 10)} per new row | "
          f"calibration: np.add of two 2-element arrays {calibration_us():.2f} us (about 0.4 us on an idle core)")
    header = " | ".join(f"d={d} depth {depth}" for d, depth in results)
    print(f"| carve | {header} |")
    print("|---|" + "---:|" * len(results))
    for label in labels:
        print(f"| {label} | " + " | ".join(f"{results[key][label]:.1f}" for key in results) + " |")


if __name__ == "__main__":
    main()
