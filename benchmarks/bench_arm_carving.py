"""The arm carve rule against the base rule and the uniform sampler: cost, memory, effect, soundness.

Usage: PYTHONPATH=. python benchmarks/bench_arm_carving.py [--worlds 3] [--goals 5]
           [--iterations 1000] [--probes 100000] [--ceiling-volume 50000] [--json out.json]

For each world (seeds 1..N, 6 rooms, OMPL's default range, the default motion check)
the bench's run of that world with run seed 0 (:mod:`shrink_sampler.planning.runs`) is made
three times, paired (same start, goals and planner seeds): uniform, ``shrink --carve
obstacle`` (the arm rule's own base rule) and ``shrink --carve arm`` (known boxes). Printed per world and pooled:

- rejected nodes per mission and in total, and their paired % differences;
- sampling + carving time (+ the arm rule's carved-volume estimates) as a share of planning
  time, both wall clock (the knowledge's own timers against ``solve``'s);
- the carved 7-D volume share, estimated with 200,000 uniform configurations through
  ``is_carved`` (the base rule's is also exact), next to the ceilings': the base oracle's
  (its tree, exact) and the arm-oracle's (the share of ``--ceiling-volume`` uniform
  configurations it refuses, each checked in its own scene), and the share of the
  arm-specific volume (arm-oracle minus base oracle) that the arm rule adds to obstacle's;
- the known boxes' count after the task, and one draw's time on the learned knowledge;
- soundness probes: ``--probes`` configurations in the known boxes' region (wrist roll
  random), each checked in a scene of its own, and the negative control.

``--ceiling N`` prints instead how much the ``arm`` rule's certificate could learn: of N
uniform configurations of world 1 in which an arm link hits a box and the base does not, the
share it holds for (per configuration, every world box known).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.experiments.paired_statistics import summarize_pairs
from shrink_sampler.experiments.soundness_probes import probe_knowledge
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run

SAMPLERS = (("uniform", "uniform", "obstacle"), ("obstacle", "shrink", "obstacle"), ("arm", "shrink", "arm"))
#: The rules compared with uniform, and the arm rules compared with obstacle.
RULES = ("obstacle", "arm")
ARM_RULES = ("arm",)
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
            entry["tree_bytes"] = {"base": knowledge.tree.nbytes}
            if knowledge.arm_obstacles is not None:
                entry["known_boxes"] = len(knowledge.arm_obstacles)
            probed = ("arm-boxes",) if knowledge.arm_obstacles is not None else ()
            if probed and args.probes:
                entry["probes"] = [p.to_dict() for p in probe_knowledge(
                    knowledge, result.world, args.probes, rng, trees=probed)]
        world[label] = entry
        print(f"world {seed} {label}: rejected {entry['rejected']} (total {sum(entry['rejected'])}), "
              f"sampling+carving {100 * entry['overhead_wall_s'] / entry['planning_wall_s']:.1f} % of planning "
              f"wall time" + (f", carved {entry['carved_volume_sampled']:.4f}" if knowledge is not None else ""),
              flush=True)
    return world


def report(worlds: list[dict]) -> None:
    print("\n| world | uniform | " + " | ".join(RULES) + " | " + " | ".join(f"{r} vs obstacle" for r in ARM_RULES)
          + " | sampling+carving " + " / ".join(RULES) + " | carved " + " / ".join(RULES)
          + " | arm known boxes | draw us " + " / ".join(RULES) + " |")
    print("|---" * (9 + len(ARM_RULES)) + "|")
    for w in worlds:
        totals = {k: sum(w[k]["rejected"]) for k in ("uniform",) + RULES}
        share = [100 * w[k]["overhead_wall_s"] / w[k]["planning_wall_s"] for k in RULES]
        print(f"| {w['seed']} | " + " | ".join(str(totals[k]) for k in ("uniform",) + RULES) + " | "
              + " | ".join(f"{100 * (totals[r] - totals['obstacle']) / totals['obstacle']:+.1f} %" for r in ARM_RULES)
              + " | " + " / ".join(f"{x:.1f}" for x in share) + " % | "
              + " / ".join(f"{w[k]['carved_volume_sampled']:.4f}" for k in RULES) + " | "
              + f"{w['arm']['known_boxes']} | "
              + " / ".join(f"{w[k]['draw_us']:.2f}" for k in RULES) + " |")
    per_mission = {k: np.concatenate([w[k]["rejected"] for w in worlds]).astype(float) for k in ("uniform",) + RULES}
    totals = {k: v.sum() for k, v in per_mission.items()}
    print(f"\npooled rejected nodes: uniform {totals['uniform']:.0f}, "
          + ", ".join(f"{k} {totals[k]:.0f} ({100 * (totals[k] / totals['uniform'] - 1):+.1f} %)" for k in RULES))
    pairs = [(r, "obstacle") for r in ARM_RULES] + [(r, "uniform") for r in RULES]
    for mine, theirs in pairs:
        summary = summarize_pairs(per_mission[mine], per_mission[theirs])
        print(f"per mission, {mine} vs {theirs}: median {summary.cell()} % (n = {summary.n}, "
              f"Wilcoxon p {summary.p_cell()})")
    for rule in RULES:
        overhead = sum(w[rule]["overhead_wall_s"] for w in worlds) / sum(w[rule]["planning_wall_s"] for w in worlds)
        print(f"{rule}: sampling + carving {100 * overhead:.1f} % of planning wall time (pooled)")
    if all("ceiling_volume" in w for w in worlds):
        print("\n| world | carved 7-D volume: " + " | ".join(RULES) + " | base oracle | arm-oracle (refused) | "
              + " | ".join(f"{r}: share of the arm-specific volume" for r in ARM_RULES) + " |")
        print("|---" * (4 + len(RULES) + len(ARM_RULES)) + "|")
        for w in worlds:
            c = w["obstacle"]["carved_volume_sampled"]
            o, ao = w["ceiling_volume"]["oracle"], w["ceiling_volume"]["arm-oracle"]
            print(f"| {w['seed']} | " + " | ".join(f"{w[k]['carved_volume_sampled']:.4f}" for k in RULES)
                  + f" | {o:.4f} | {ao:.4f} | "
                  + " | ".join(f"{100 * (w[r]['carved_volume_sampled'] - c) / (ao - o):.1f} %" for r in ARM_RULES)
                  + " |")
    for w in worlds:
        for rule in ARM_RULES:
            for probe in w[rule].get("probes", []):
                print(f"world {w['seed']} {rule} probes {probe['tree']}: {probe['colliding']}/{probe['probes']} "
                      f"collide; control: {probe['control_free']}/{probe['control']} free")


def ceiling(n: int) -> None:
    from shrink_sampler.carving.arm_obstacles import KnownArmObstacles
    from shrink_sampler.carving.knowledge import ShrinkingSamplingOptions
    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.collision.reports import ObstacleFootprint
    from shrink_sampler.robot.model import configuration_bounds

    world = TaskSpec("world1", 6, 1, 1).build_world()
    low, high = configuration_bounds(world.bounds)
    rng = np.random.default_rng(1)
    hits = {link: [] for link in ("lower_arm_link", "forearm_link", "wrist_link")}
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
    known = KnownArmObstacles(ShrinkingSamplingOptions.safety_margin,
                              {f"box:{i}": ObstacleFootprint.of_box(box) for i, box in enumerate(world.boxes)})
    arm_only = np.array([r.configuration for reports in hits.values() for r in reports])
    arm_only = np.unique(arm_only, axis=0)
    print(f"the arm rule's certificate, every box known, holds for {known.collides(arm_only).mean():.3f} of the "
          f"{len(arm_only)} configurations where an arm link hits a box without the base")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--worlds", type=int, default=3)
    parser.add_argument("--goals", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--probes", type=int, default=100_000, help="probes in the known boxes' region (0: none)")
    parser.add_argument("--json", help="also write every number to this file")
    parser.add_argument("--ceiling-volume", type=int, default=50_000, metavar="N",
                        help="uniform configurations checked for the arm-oracle's refused volume (0: none)")
    parser.add_argument("--ceiling", type=int, default=0, metavar="N",
                        help="only the certifiable share of the arm rule, from N configurations")
    args = parser.parse_args()
    if args.ceiling:
        ceiling(args.ceiling)
        return
    worlds = [run_world(seed, args) for seed in range(1, args.worlds + 1)]
    report(worlds)
    if args.json:
        atomic_write_text(args.json, json.dumps(worlds, indent=1))


if __name__ == "__main__":
    main()
