"""``shrink-sampler plan --carve arm`` and ``arm-cells``: the knowledge files they save, load and refuse."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from shrink_sampler import load_knowledge


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shrink_sampler.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_plan_with_the_arm_rule_saves_and_reloads_both_kinds_of_tree(tmp_path):
    arm_file, base_file = tmp_path / "arm.sst", tmp_path / "base.sst"
    plan = ("plan", "--seed", "41", "--goals", "1", "--sampler", "shrink", "--json")
    first = _cli(*plan, "--iterations", "200", "--carve", "arm-cells", "--save-tree", str(arm_file))
    assert first.returncode == 0, first.stderr[-2000:]
    mission = json.loads(first.stdout)["missions"][-1]
    assert mission["carve_mode"] == "arm-cells"
    # The base tree carves as the obstacle rule does; the arm trees add what they learn, which
    # mostly lies where the base collides too (docs/performance.md, arm carving).
    assert mission["carved_fraction"] >= mission["base_carved_fraction"] > 0
    assert all(tree["removed_fraction"] > 0 for tree in mission["arm_trees"])
    assert [tree["joints"][-1] for tree in mission["arm_trees"]] == ["shoulder", "wrist_pitch"]

    saved = load_knowledge(arm_file)
    assert saved.carve == "arm-cells" and [t.name for t in saved.trees] == ["base", "arm4", "arm6"]
    q = np.random.default_rng(61).uniform([-5, -3, -np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi],
                                          [5, 3, np.pi, np.pi / 2, np.pi / 2, np.pi / 2, np.pi], size=(50_000, 7))
    carved = saved.is_carved(q).mean()
    assert abs(carved - mission["carved_fraction"]) < 0.02

    second = _cli(*plan, "--iterations", "20", "--carve", "arm-cells", "--load-tree", str(arm_file))
    assert second.returncode == 0, second.stderr[-2000:]
    assert json.loads(second.stdout)["missions"][0]["arm_trees"][0]["removed_fraction"] >= \
        mission["arm_trees"][0]["removed_fraction"] > 0

    contact = _cli(*plan, "--iterations", "20", "--save-tree", str(base_file))
    assert contact.returncode == 0, contact.stderr[-2000:]
    refused = _cli(*plan, "--iterations", "20", "--carve", "arm-cells", "--load-tree", str(base_file))
    assert refused.returncode == 2
    assert "base-only" in refused.stderr and "--carve arm" in refused.stderr
    assert "Traceback" not in refused.stderr
    wrong_rule = _cli(*plan, "--iterations", "20", "--load-tree", str(arm_file))
    assert wrong_rule.returncode == 2 and "arm carve rule" in wrong_rule.stderr


@pytest.mark.slow
def test_plan_with_the_arm_rule_carves_more_than_the_base_rule_and_its_file_says_so(tmp_path):
    arm_file, cells_file = tmp_path / "arm.sst", tmp_path / "cells.sst"
    plan = ("plan", "--seed", "41", "--goals", "1", "--sampler", "shrink", "--json", "--iterations", "300")
    arm = _cli(*plan, "--carve", "arm", "--save-tree", str(arm_file))
    assert arm.returncode == 0, arm.stderr[-2000:]
    base = _cli(*plan, "--carve", "obstacle")
    assert base.returncode == 0, base.stderr[-2000:]
    mission, base_mission = json.loads(arm.stdout)["missions"][-1], json.loads(base.stdout)["missions"][-1]
    assert mission["carve_mode"] == "arm" and mission["known_boxes"] > 0
    assert mission["carved_fraction"] > base_mission["carved_fraction"] + 0.01
    assert mission["carved_fraction"] > mission["base_carved_fraction"]

    saved = load_knowledge(arm_file)
    assert saved.carve == "arm" and len(saved.arm_obstacles) == mission["known_boxes"]
    q = np.random.default_rng(62).uniform([-5, -3, -np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi],
                                          [5, 3, np.pi, np.pi / 2, np.pi / 2, np.pi / 2, np.pi], size=(50_000, 7))
    assert abs(saved.is_carved(q).mean() - mission["carved_fraction"]) < 0.02

    again = _cli(*plan, "--carve", "arm", "--load-tree", str(arm_file))
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout)["missions"][0]["known_boxes"] >= mission["known_boxes"]
    cells = _cli(*plan, "--iterations", "20", "--carve", "arm-cells", "--save-tree", str(cells_file))
    assert cells.returncode == 0, cells.stderr[-2000:]
    refused = _cli(*plan, "--carve", "arm", "--load-tree", str(cells_file))
    assert refused.returncode == 2 and "carve=arm-cells, this sampler has carve=arm" in refused.stderr
    assert "Traceback" not in refused.stderr
