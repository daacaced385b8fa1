"""The arm carve rule against the base rule and the uniform sampler: cost, memory, effect, soundness.

Usage: PYTHONPATH=. python benchmarks/bench_arm_carving.py [--worlds 3] [--goals 5]
           [--iterations 1000] [--probes 100000] [--ceiling-volume 50000] [--json out.json]

For each world (seeds 1..N, 6 rooms, OMPL's default range, the default motion check)
the bench's run of that world with run seed 0 (:mod:`shrink_sampler.planning.runs`) is made
three times, paired (same start, goals and planner seeds): uniform, ``shrink --carve
obstacle`` (the arm rule's own base rule) and ``shrink --carve arm``. Printed per world and pooled:

- rejected nodes per mission and in total, and their paired % differences;
- sampling + carving time (+ the arm rule's carved-volume estimates) as a share of planning
  time, both wall clock (the knowledge's own timers against ``solve``'s);
- the carved 7-D volume share, estimated with 200,000 uniform configurations through
  ``is_carved`` (the base rule's is also exact), next to the ceilings': the base oracle's
  (its tree, exact) and the arm-oracle's (the share of ``--ceiling-volume`` uniform
  configurations it refuses, each checked in its own scene), and the share of the
  arm-specific volume (arm-oracle minus base oracle) that the arm rule adds to obstacle's;
- the arm trees' memory after the task, and one draw's time on the learned knowledge;
- soundness probes: ``--probes`` configurations inside each arm tree's removed voxels
  (wrist roll random), each checked in a scene of its own, and the negative control.

``--whole-obstacles L`` measures the ``obstacle``-style ceiling of the four-joint tree instead:
every box's whole neighbourhood certified down to level L (see :class:`WholeObstacle`),
preloaded into a ``--carve arm`` run of world 1.

``--ceiling N`` prints instead how much any search could learn: of N uniform configurations
of world 1 in which an arm link hits a box and the base does not, the share whose aligned
cell at each level of each link's tree is certified against the box it hits (the cells a
complete search of that level would carve), and what one such cell weighs.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time

import numpy as np

from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.experiments.paired_statistics import summarize_pairs
from shrink_sampler.experiments.soundness_probes import probe_knowledge
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run
from shrink_sampler.tree.regions import Region

SAMPLERS = (("uniform", "uniform", "obstacle"), ("obstacle", "shrink", "obstacle"), ("arm", "shrink", "arm"))
VOLUME_SAMPLES = 200_000
DRAWS = 100_000


def overhead_s(mission) -> float:
    extra = mission.extra
    return extra.get("sampler_time_s", 0.0) + extra.get("carve_time_s", 0.0) + extra.get("estimate_time_s", 0.0)


def carved_volume(knowledge, rng: np.random.Generator) -> float:
    q = rng.uniform(knowledge.low, knowledge.high, size=(VOLUME_SAMPLES, 7))
    return float(knowledge.is_carved(q).mean())


def draw_time_us(knowledge) -> float:
    began = time.process_time()
    for _ in range(DRAWS):
        knowledge.draw()
    return 1e6 * (time.process_time() - began) / DRAWS


def ceiling_volumes(world, n: int, rng: np.random.Generator) -> dict[str, float]:
    """The 7-D volume shares the base oracle never draws (exact) and the arm-oracle refuses
    (estimated from n uniform configurations, each checked in the ceiling's own scene)."""
    from shrink_sampler.carving.knowledge import ShrinkingSampling
    from shrink_sampler.planning.ceiling_samplers import CeilingSampling

    oracle = ShrinkingSampling.oracle(world, rng=rng)
    with CeilingSampling(world, "arm-oracle", rng=rng) as arm_oracle:
        q = rng.uniform(oracle.low, oracle.high, size=(n, 7))
        refused = float(np.mean([not arm_oracle.accepts(c) for c in q]))
    return {"oracle": oracle.carved_fraction, "arm-oracle": refused, "arm-oracle_samples": n}


def run_world(seed: int, args) -> dict:
    task = TaskSpec(f"world{seed}", 6, args.goals, seed)
    world = {"seed": seed}
    if args.ceiling_volume:
        world["ceiling_volume"] = ceiling_volumes(task.build_world(), args.ceiling_volume,
                                                  np.random.default_rng([seed, 98]))
    for label, sampler, carve in SAMPLERS:
        result = execute_run(RunSpec(task, 0, sampler, args.iterations, PlannerOptions.time_limit_s, carve))
        missions = result.missions
        entry = {
            "rejected": [m.rejected_nodes for m in missions],
            "planning_wall_s": sum(m.planning_time_s for m in missions),
            "planning_cpu_s": sum(m.planning_cpu_s for m in missions),
            "overhead_wall_s": sum(overhead_s(m) for m in missions),
        }
        knowledge = result.strategy
        if knowledge is not None:
            rng = np.random.default_rng([seed, 99])
            entry["carved_fraction"] = knowledge.carved_fraction
            entry["carved_volume_sampled"] = carved_volume(knowledge, rng)
            entry["base_carved_fraction"] = 1.0 - float(knowledge.tree.free_fraction)
            entry["draw_us"] = draw_time_us(knowledge)
            entry["tree_bytes"] = {"base": knowledge.tree.nbytes,
                                   **{f"arm{t.d}": t.nbytes for t in knowledge.arm_trees}}
            entry["arm_removed_fraction"] = {f"arm{t.d}": 1.0 - float(t.free_fraction) for t in knowledge.arm_trees}
            if knowledge.arm_trees and args.probes:
                entry["probes"] = [p.to_dict() for p in probe_knowledge(
                    knowledge, result.world, args.probes, rng, trees=tuple(f"arm{t.d}" for t in knowledge.arm_trees))]
        world[label] = entry
        print(f"world {seed} {label}: rejected {entry['rejected']} (total {sum(entry['rejected'])}), "
              f"sampling+carving {100 * entry['overhead_wall_s'] / entry['planning_wall_s']:.1f} % of planning "
              f"wall time" + (f", carved {entry['carved_volume_sampled']:.4f}" if knowledge is not None else ""),
              flush=True)
    return world


def report(worlds: list[dict]) -> None:
    print("\n| world | uniform | obstacle | arm | arm vs obstacle | sampling+carving obstacle / arm | "
          "carved obstacle / arm | arm trees MiB | draw us obstacle / arm |")
    print("|---|---|---|---|---|---|---|---|---|")
    for w in worlds:
        u, c, a = (sum(w[k]["rejected"]) for k in ("uniform", "obstacle", "arm"))
        share = [100 * w[k]["overhead_wall_s"] / w[k]["planning_wall_s"] for k in ("obstacle", "arm")]
        mib = {k: v / 2**20 for k, v in w["arm"]["tree_bytes"].items() if k != "base"}
        print(f"| {w['seed']} | {u} | {c} | {a} | {100 * (a - c) / c:+.1f} % | {share[0]:.1f} / {share[1]:.1f} % | "
              f"{w['obstacle']['carved_volume_sampled']:.4f} / {w['arm']['carved_volume_sampled']:.4f} | "
              + ", ".join(f"{k} {v:.1f}" for k, v in mib.items())
              + f" | {w['obstacle']['draw_us']:.2f} / {w['arm']['draw_us']:.2f} |")
    per_mission = {k: np.concatenate([w[k]["rejected"] for w in worlds]).astype(float)
                   for k in ("uniform", "obstacle", "arm")}
    totals = {k: v.sum() for k, v in per_mission.items()}
    print(f"\npooled rejected nodes: uniform {totals['uniform']:.0f}, obstacle {totals['obstacle']:.0f} "
          f"({100 * (totals['obstacle'] / totals['uniform'] - 1):+.1f} %), arm {totals['arm']:.0f} "
          f"({100 * (totals['arm'] / totals['uniform'] - 1):+.1f} %)")
    for mine, theirs in (("arm", "obstacle"), ("arm", "uniform"), ("obstacle", "uniform")):
        summary = summarize_pairs(per_mission[mine], per_mission[theirs])
        print(f"per mission, {mine} vs {theirs}: median {summary.cell()} % (n = {summary.n}, "
              f"Wilcoxon p {summary.p_cell()})")
    overhead = sum(w["arm"]["overhead_wall_s"] for w in worlds) / sum(w["arm"]["planning_wall_s"] for w in worlds)
    print(f"arm rule: sampling + carving {100 * overhead:.1f} % of planning wall time (pooled)")
    if all("ceiling_volume" in w for w in worlds):
        print("\n| world | carved 7-D volume: obstacle | arm | base oracle | arm-oracle (refused) | "
              "arm rule's share of the arm-specific volume |")
        print("|---|---|---|---|---|---|")
        for w in worlds:
            c, a = w["obstacle"]["carved_volume_sampled"], w["arm"]["carved_volume_sampled"]
            o, ao = w["ceiling_volume"]["oracle"], w["ceiling_volume"]["arm-oracle"]
            print(f"| {w['seed']} | {c:.4f} | {a:.4f} | {o:.4f} | {ao:.4f} | {100 * (a - c) / (ao - o):.1f} % |")
    for w in worlds:
        for probe in w["arm"].get("probes", []):
            print(f"world {w['seed']} probes {probe['tree']}: {probe['colliding']}/{probe['probes']} collide; "
                  f"control: {probe['control_free']}/{probe['control']} free")


class WholeObstacle(Region):
    """Region of a four-joint arm tree: every cell down to ``level`` certified against one box.

    A cell is split while its optimistic score (the radii counted in its favour) is positive,
    which every certified sub-cell needs; at ``level`` splitting stops.
    """

    def __init__(self, carver, footprint, level: int) -> None:
        self.carver, self.footprint, self.level = carver, footprint, level
        tree = carver.tree
        reach = 1.2 + float(np.hypot(*footprint.half_extents))  # no arm point is farther from the base
        self._bounds = (np.r_[np.array(footprint.center) - reach, tree.low[2:]],
                        np.r_[np.array(footprint.center) + reach, tree.high[2:]])

    @property
    def axes(self) -> tuple[int, ...]:
        return (0, 1, 2, 3)

    def bounds(self):
        return self._bounds

    def classify(self, lo, hi):
        tree = self.carver.tree
        certified = self.carver.certify(lo, hi, self.footprint) > 0
        hopeful = self.carver.certify(lo, hi, self.footprint, optimistic=True) > 0
        level = tree.depth - np.round(np.log2(np.maximum((hi[:, 0] - lo[:, 0]) / tree.voxel_size[0], 1)))
        return np.where(certified, 2, np.where(hopeful & (level < self.level), 1, 0)).astype(np.int8)

    def contains(self, lo, hi):
        return self.classify(lo, hi) == 2

    def intersects(self, lo, hi):
        return self.classify(lo, hi) >= 1


def whole_obstacles(level: int, goals: int, iterations: int, path: str) -> None:
    from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
    from shrink_sampler.collision.reports import ObstacleFootprint

    task = TaskSpec("world1", 6, goals, 1)
    world = task.build_world()
    knowledge = ShrinkingSampling(world, ShrinkingSamplingOptions(carve="arm"), rng=np.random.default_rng(0))
    carver = knowledge.arm_carvers[0]
    began = time.process_time()
    for box in world.boxes:
        footprint = ObstacleFootprint(center=box.center[:2], half_extents=(box.size[0] / 2, box.size[1] / 2),
                                      yaw=box.yaw, z_range=(box.z_min, box.z_max))
        carver.tree.carve_region(WholeObstacle(carver, footprint, level))
    print(f"whole neighbourhoods of {len(world.boxes)} boxes to level {level}: "
          f"{time.process_time() - began:.1f} s CPU, {1 - carver.tree.free_fraction:.4f} of the four-joint tree")
    knowledge.save_tree(path)
    result = execute_run(RunSpec(task, 0, "shrink", iterations, PlannerOptions.time_limit_s, "arm"), tree=path)
    rejected = [m.rejected_nodes for m in result.missions]
    print(f"preloaded --carve arm: rejected {rejected} (total {sum(rejected)}), "
          f"carved {result.strategy.carved_fraction:.4f}")


def ceiling(n: int) -> None:
    from shrink_sampler.carving.arm_carving import JOINTS_MOVING, ArmCarver, ArmCarvingOptions
    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.robot.model import configuration_bounds
    from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

    world = TaskSpec("world1", 6, 1, 1).build_world()
    low, high = configuration_bounds(world.bounds)
    rng = np.random.default_rng(1)
    hits = {link: [] for link in JOINTS_MOVING}
    base_hits = 0
    with BulletScene(world) as scene:
        for q in rng.uniform(low, high, size=(n, 7)):
            reports = [r for r in scene.collisions(q) if not r.is_self_collision]
            if any(r.is_base_collision for r in reports):
                base_hits += 1
                continue
            for r in reports:
                if r.robot_link in hits:
                    hits[r.robot_link].append(r)
    print(f"{n} uniform configurations: base hits {base_hits / n:.3f}; arm link hits without the base: "
          + ", ".join(f"{link} {len(v) / n:.3f}" for link, v in hits.items()))
    print("| link | tree joints | " + " | ".join(f"level {level}" for level in range(3, 9)) + " |")
    print("|---|---|" + "---|" * 6)
    for link, reports in hits.items():
        d = JOINTS_MOVING[link]
        cells = []
        for level in range(3, 9):
            tree = SampleSpaceTree(low[:d], high[:d], level, periodic=[i == 2 for i in range(d)])
            carver = ArmCarver(tree, (link,), ArmCarvingOptions(d, level, 0, 1))
            keys = tree.voxel_keys(np.array([r.configuration[:d] for r in reports]))
            lo, hi = tree.voxel_bounds(keys)
            certified = np.mean([carver.certify(lo[i], hi[i], r.footprint)[0] > 0 for i, r in enumerate(reports)])
            cells.append(f"{certified:.3f} ({2.0 ** (-d * level):.0e})")
        print(f"| {link} | {d} | " + " | ".join(cells) + " |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=3)
    parser.add_argument("--goals", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--probes", type=int, default=100_000, help="probes per arm tree (0: none)")
    parser.add_argument("--json", help="also write every number to this file")
    parser.add_argument("--ceiling-volume", type=int, default=50_000, metavar="N",
                        help="uniform configurations checked for the arm-oracle's refused volume (0: none)")
    parser.add_argument("--ceiling", type=int, default=0, metavar="N",
                        help="only the certifiable-share table, from N configurations")
    parser.add_argument("--whole-obstacles", type=int, default=0, metavar="LEVEL",
                        help="only the obstacle-style ceiling of the four-joint tree, down to LEVEL")
    args = parser.parse_args()
    if args.whole_obstacles:
        with tempfile.TemporaryDirectory() as folder:
            whole_obstacles(args.whole_obstacles, args.goals, args.iterations, f"{folder}/preloaded.sst")
        return
    if args.ceiling:
        ceiling(args.ceiling)
        return
    worlds = [run_world(seed, args) for seed in range(1, args.worlds + 1)]
    report(worlds)
    if args.json:
        atomic_write_text(args.json, json.dumps(worlds, indent=1))


if __name__ == "__main__":
    main()
