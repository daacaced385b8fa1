"""What the generic penetration certificate sees and buys: pybullet's depths, box sizes, rooms.

Usage: python benchmarks/bench_certificate.py [--collisions 300] [--world 41]

0. Checker cost: RobotCollisionChecker.collisions on uniform iiwa configurations in the
   arm-shelf scene, free and colliding ones apart.
1. Depth error: for random collisions of the iiwa in the arm-shelf scene, the reported depth d
   against how far the obstacle must be translated to separate the pair, along the reported
   normal and along the best of 40 directions near it (an upper bound on the true depth):
   d above it would mean pybullet over-reports (the margin has to cover that).
2. Box sizes: half-widths per joint and the share of the tracked joint box that a certified
   box covers (joints 1-6 tracked, as in the scenario), and how many hold a voxel at depth 8.
3. Rooms: in a generated rooms world, the share of the base's (x, y, yaw) box carved after the
   same random collisions, by the specialised base carver (discs, contact rule) and by the
   generic certificate with x, y and yaw tracked, each into a SampleSpaceTree of depth 9.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from shrink_sampler.carving.base_carving import BaseCarver
from shrink_sampler.carving.penetration_certificate import PenetrationCertificate, boxes_within_bounds
from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.ompl_adapter.shrinking_sampler import configuration_bounds
from shrink_sampler.robot.kinematic_chain import KinematicChain
from shrink_sampler.robot.model import JOINT_NAMES, urdf_path
from shrink_sampler.scenarios.arm_shelf import ArmShelfScene, voxel_aligned_box
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world.generator import generate_world


def _separation(client, shelf, robot, link_a, link_b, direction, depth) -> float:
    """Smallest translation of the shelf along -direction that separates the pair (bisection)."""
    base = client.getBasePositionAndOrientation(shelf)

    def apart(s):
        client.resetBasePositionAndOrientation(shelf, (np.asarray(base[0]) - s * direction).tolist(), base[1])
        return not any(p[8] < 0 for p in client.getClosestPoints(robot, shelf, 0.0, link_a, link_b))

    low, high = 0.0, 2.0 * depth + 0.01
    while not apart(high):
        high *= 2.0
    for _ in range(30):
        middle = 0.5 * (low + high)
        low, high = (low, middle) if apart(middle) else (middle, high)
    client.resetBasePositionAndOrientation(shelf, *base)
    return high


def checker_cost(scene: ArmShelfScene, checks: int, rng: np.random.Generator) -> None:
    chain, checker = scene.chain, scene.checker
    times, hits = np.empty(checks), np.empty(checks, dtype=bool)
    for k, q in enumerate(rng.uniform(chain.lower, chain.upper, size=(checks, 7))):
        began = time.perf_counter()
        hits[k] = bool(checker.collisions(q))
        times[k] = time.perf_counter() - began
    times *= 1e6
    print(f"0. checker, {checks} uniform configurations, {hits.mean():.0%} colliding: median {np.median(times[~hits]):.0f} us "
          f"free, {np.median(times[hits]):.0f} us colliding, mean {times.mean():.0f} us")


def depth_error(scene: ArmShelfScene, collisions: int, rng: np.random.Generator) -> None:
    chain, checker = scene.chain, scene.checker
    along, best, found = [], [], 0
    while found < collisions:
        for report in checker.collisions(rng.uniform(chain.lower, chain.upper)):
            if report.is_self_collision or found >= collisions:
                continue
            found += 1
            checker.set_configuration(report.configuration)
            link = checker.link_index[report.robot_link]
            points = scene.client.getClosestPoints(scene.robot, scene.shelf, 0.0, link, report.obstacle_link)
            deepest = min(points, key=lambda p: p[8])
            normal = np.asarray(deepest[7])  # on the obstacle, pointing towards the robot link
            depth = report.penetration_depth
            s_normal = _separation(scene.client, scene.shelf, scene.robot, link, report.obstacle_link, normal, depth)
            directions = normal + 0.3 * rng.normal(size=(40, 3))
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            s_best = min([s_normal] + [_separation(scene.client, scene.shelf, scene.robot, link, report.obstacle_link,
                                                   d, depth) for d in directions])
            along.append(depth - s_normal)
            best.append(depth - s_best)
    along, best = np.array(along) * 1e3, np.array(best) * 1e3
    print(f"1. depth error over {collisions} iiwa-shelf collisions (mm; reported depth minus separation):")
    print(f"   along the reported normal: min {along.min():.4f}, median {np.median(along):.4f}, max {along.max():.4f}")
    print(f"   best of 41 directions:     min {best.min():.4f}, median {np.median(best):.4f}, max {best.max():.4f}")


def box_sizes(scene: ArmShelfScene, collisions: int, rng: np.random.Generator) -> None:
    chain, checker = scene.chain, scene.checker
    tracked = list(range(6))
    certificate = PenetrationCertificate(chain, tracked)
    low, high = chain.lower[tracked], chain.upper[tracked]
    halves, shares, voxel_boxes, reports = [], [], 0, 0
    while reports < collisions:
        for report in checker.collisions(rng.uniform(chain.lower, chain.upper)):
            reports += 1
            box = certificate.box(report)
            if box is None:
                continue
            halves.append(0.5 * (box[1] - box[0])[tracked])
            parts = boxes_within_bounds(box[0][tracked], box[1][tracked], low, high)
            shares.append(sum(np.prod((b - a) / (high - low)) for a, b in parts))
            voxel_boxes += any(voxel_aligned_box(a, b, low, high, 8) is not None for a, b in parts)
    halves, shares = np.array(halves), np.array(shares)
    stats = certificate.statistics
    print(f"2. {reports} reports: {stats.certified} certified, {stats.too_shallow} too shallow, "
          f"{stats.untracked} moved by joint 7 (untracked), {stats.not_convex} not convex")
    print("   median half-width per tracked joint (rad): "
          + ", ".join(f"{h:.3g}" for h in np.median(halves, axis=0)))
    print(f"   share of the tracked box: median {np.median(shares):.3g}, max {shares.max():.3g}; "
          f"{voxel_boxes} of {len(shares)} hold a whole voxel at depth 8")


def rooms(world_seed: int, collisions: int, rng: np.random.Generator) -> None:
    world = generate_world(world_seed)
    low, high = configuration_bounds(world)
    tracked = [0, 1, 2]
    periodic = np.array([False, False, True])
    special = SampleSpaceTree(low[tracked], high[tracked], 9, periodic=periodic)
    generic = SampleSpaceTree(low[tracked], high[tracked], 9, periodic=periodic)
    carver = BaseCarver(special, (0, 1))
    with BulletScene(world) as scene:
        checker = RobotCollisionChecker(scene.client, scene.robot, JOINT_NAMES,
                                        RobotCheckerOptions(obstacles=tuple(scene.box_body_ids)))
        chain = KinematicChain.from_urdf(urdf_path(), JOINT_NAMES)
        certificate = PenetrationCertificate(chain, tracked)
        base_hits = 0
        while base_hits < collisions:
            q = rng.uniform(low, high)
            reports = scene.collisions(q)
            if not any(r.is_base_collision for r in reports):
                continue
            base_hits += 1
            carver.carve(reports)
            for box in certificate.boxes(checker.collisions(q)):
                for part in boxes_within_bounds(box[0][tracked], box[1][tracked], low[tracked], high[tracked],
                                                periodic):
                    generic.carve_box(*part)
    print(f"3. rooms world {world_seed}, {collisions} random base collisions, share of the (x, y, yaw) box carved:")
    print(f"   specialised base carver (contact discs): {1 - special.free_fraction:.4g}")
    print(f"   generic certificate (x, y, yaw tracked):  {1 - generic.free_fraction:.4g} "
          f"({certificate.statistics.certified} boxes)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--collisions", type=int, default=300)
    parser.add_argument("--world", type=int, default=41)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    with ArmShelfScene() as scene:
        checker_cost(scene, 20 * args.collisions, rng)
        depth_error(scene, args.collisions, rng)
        box_sizes(scene, 10 * args.collisions, rng)
    rooms(args.world, args.collisions, rng)


if __name__ == "__main__":
    main()
