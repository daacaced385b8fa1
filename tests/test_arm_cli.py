"""``shrink-sampler plan --carve arm``: the knowledge file it saves, loads and refuses."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from shrink_sampler import load_knowledge


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shrink_sampler.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_plan_with_the_arm_rule_saves_and_reloads_both_kinds_of_tree(tmp_path):
    arm_file, base_file = tmp_path / "arm.sst", tmp_path / "base.sst"
    plan = ("plan", "--seed", "41", "--goals", "1", "--sampler", "shrink", "--json")
    first = _cli(*plan, "--iterations", "200", "--carve", "arm", "--save-tree", str(arm_file))
    assert first.returncode == 0, first.stderr[-2000:]
    mission = json.loads(first.stdout)["missions"][-1]
    assert mission["carve_mode"] == "arm"
    # The base tree carves as the obstacle rule does; the arm trees add what they learn, which
    # mostly lies where the base collides too (docs/performance.md, arm carving).
    assert mission["carved_fraction"] >= mission["base_carved_fraction"] > 0
    assert all(tree["removed_fraction"] > 0 for tree in mission["arm_trees"])
    assert [tree["joints"][-1] for tree in mission["arm_trees"]] == ["shoulder", "wrist_pitch"]

    saved = load_knowledge(arm_file)
    assert saved.carve == "arm" and [t.name for t in saved.trees] == ["base", "arm4", "arm6"]
    q = np.random.default_rng(61).uniform([-5, -3, -np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi],
                                          [5, 3, np.pi, np.pi / 2, np.pi / 2, np.pi / 2, np.pi], size=(50_000, 7))
    carved = saved.is_carved(q).mean()
    assert abs(carved - mission["carved_fraction"]) < 0.02

    second = _cli(*plan, "--iterations", "20", "--carve", "arm", "--load-tree", str(arm_file))
    assert second.returncode == 0, second.stderr[-2000:]
    assert json.loads(second.stdout)["missions"][0]["arm_trees"][0]["removed_fraction"] >= \
        mission["arm_trees"][0]["removed_fraction"] > 0

    contact = _cli(*plan, "--iterations", "20", "--save-tree", str(base_file))
    assert contact.returncode == 0, contact.stderr[-2000:]
    refused = _cli(*plan, "--iterations", "20", "--carve", "arm", "--load-tree", str(base_file))
    assert refused.returncode == 2
    assert "base-only" in refused.stderr and "--carve arm" in refused.stderr
    assert "Traceback" not in refused.stderr
    wrong_rule = _cli(*plan, "--iterations", "20", "--load-tree", str(arm_file))
    assert wrong_rule.returncode == 2 and "arm carve rule" in wrong_rule.stderr
