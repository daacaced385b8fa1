"""``shrink-sampler plan --carve arm``: the knowledge files it saves, loads and refuses."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shrink_sampler import load_knowledge

#: A knowledge file written by the retired ``arm-cells`` rule (world 41, nothing learnt).
RETIRED_FILE = Path(__file__).parent / "data" / "arm_cells_world41.sst"


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shrink_sampler.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.slow
def test_plan_with_the_arm_rule_carves_more_than_the_base_rule_and_its_file_says_so(tmp_path):
    arm_file, base_file = tmp_path / "arm.sst", tmp_path / "base.sst"
    plan = ("plan", "--seed", "41", "--goals", "1", "--sampler", "shrink", "--json", "--iterations", "300")
    arm = _cli(*plan, "--carve", "arm", "--save-tree", str(arm_file))
    assert arm.returncode == 0, arm.stderr[-2000:]
    base = _cli(*plan, "--carve", "obstacle", "--save-tree", str(base_file))
    assert base.returncode == 0, base.stderr[-2000:]
    mission, base_mission = json.loads(arm.stdout)["missions"][-1], json.loads(base.stdout)["missions"][-1]
    assert mission["carve_mode"] == "arm" and mission["known_boxes"] > 0
    assert mission["carved_fraction"] > base_mission["carved_fraction"] + 0.01
    assert mission["carved_fraction"] > mission["base_carved_fraction"]
    assert "arm_trees" not in mission

    saved = load_knowledge(arm_file)
    assert saved.carve == "arm" and len(saved.arm_obstacles) == mission["known_boxes"]
    assert [t.name for t in saved.trees] == ["base"]
    q = np.random.default_rng(62).uniform([-5, -3, -np.pi, -np.pi / 2, -np.pi / 2, -np.pi / 2, -np.pi],
                                          [5, 3, np.pi, np.pi / 2, np.pi / 2, np.pi / 2, np.pi], size=(50_000, 7))
    assert abs(saved.is_carved(q).mean() - mission["carved_fraction"]) < 0.02

    again = _cli(*plan, "--carve", "arm", "--load-tree", str(arm_file))
    assert again.returncode == 0, again.stderr[-2000:]
    assert json.loads(again.stdout)["missions"][0]["known_boxes"] >= mission["known_boxes"]

    refused = _cli(*plan, "--carve", "arm", "--load-tree", str(base_file))
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert "--carve arm needs a knowledge file saved with --carve arm," in refused.stderr
    wrong_rule = _cli(*plan, "--carve", "obstacle", "--load-tree", str(arm_file))
    assert wrong_rule.returncode == 2 and "is a knowledge file of an arm carve rule" in wrong_rule.stderr


def test_the_retired_cell_rule_is_gone_from_the_cli_and_its_files_are_refused_with_the_way_on():
    plan = ("plan", "--seed", "41", "--goals", "1", "--sampler", "shrink", "--json", "--iterations", "20")
    gone = _cli(*plan, "--carve", "arm-cells")
    assert gone.returncode == 2 and "invalid choice: 'arm-cells'" in gone.stderr
    for carve in ("arm", "obstacle"):
        refused = _cli(*plan, "--carve", carve, "--load-tree", str(RETIRED_FILE))
        assert refused.returncode == 2 and "Traceback" not in refused.stderr
        assert "was saved with --carve arm-cells: the arm-cells carve rule was retired" in refused.stderr
        assert "re-learn the knowledge with it" in refused.stderr
