"""Cost of one validity check: pybullet scene of a generated world, random configurations.

Usage: python benchmarks/bench_checker.py [--seed 41] [--checks 20000]

Prints the median and percentiles of the time per check, split into collision-free and
colliding configurations (a colliding one pays a second, history-free closest-point pass).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.ompl_adapter.state_space import array_to_state
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
from shrink_sampler.world import WorldOptions, generate_world


def random_configurations(rng: np.random.Generator, n: int, bounds) -> np.ndarray:
    xmin, xmax, ymin, ymax = bounds
    low = np.array([xmin, ymin, -np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi])
    high = np.array([xmax, ymax, np.pi, np.pi / 2, np.pi / 2, np.pi / 2, np.pi])
    return rng.uniform(low, high, size=(n, 7))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=41)
    parser.add_argument("--rooms", type=int, default=6)
    parser.add_argument("--checks", type=int, default=20000)
    args = parser.parse_args()
    world = generate_world(args.seed, WorldOptions(rooms=args.rooms))
    configurations = random_configurations(np.random.default_rng(0), args.checks, world.bounds)

    with BulletScene(world) as scene:
        times = np.empty(args.checks)
        hits = np.empty(args.checks, dtype=bool)
        for i, q in enumerate(configurations):
            began = time.perf_counter()
            hits[i] = bool(scene.collisions(q))
            times[i] = time.perf_counter() - began
    # Through OMPL: the Python StateValidityChecker called from C++ (what RRT* pays).
    planner = MissionPlanner(world, PlannerOptions())
    try:
        states = [array_to_state(planner.space, q) for q in configurations[:5000]]
        si = planner.space_information
        ompl_times = np.empty(len(states))
        for i, state in enumerate(states):
            began = time.perf_counter()
            si.isValid(state())
            ompl_times[i] = time.perf_counter() - began
    finally:
        planner.close()

    us = 1e6
    print(f"world seed {args.seed}, {args.rooms} rooms, {len(world.boxes)} boxes, {args.checks} random configurations")
    print(f"colliding fraction: {hits.mean():.3f}")
    print(f"{'':28s}{'median':>10s}{'p10':>10s}{'p90':>10s}{'mean':>10s}   (microseconds)")
    for label, t in (("scene.collisions, all", times), ("  collision-free", times[~hits]),
                     ("  colliding", times[hits]), ("OMPL si.isValid, all", ompl_times)):
        print(f"{label:28s}{np.median(t) * us:10.1f}{np.percentile(t, 10) * us:10.1f}"
              f"{np.percentile(t, 90) * us:10.1f}{t.mean() * us:10.1f}")


if __name__ == "__main__":
    main()
