"""docs/usage.md's "Your own robot" walk-through, examples/own_robot_panda.py, runs as documented."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "own_robot_panda.py"


def test_the_usage_guide_points_to_the_example():
    section = (ROOT / "docs" / "usage.md").read_text(encoding="utf-8").split("## Your own robot", 1)[1]
    assert "examples/own_robot_panda.py" in section.split("\n## ", 1)[0]


@pytest.mark.slow
def test_the_own_robot_example_plans_and_carves():
    # A fresh interpreter: the example imports shrink_sampler before OMPL, as the guide says to.
    code = (f"import json, runpy; main = runpy.run_path({str(EXAMPLE)!r})['main']; "
            "print('RESULT', json.dumps(main(iterations=1500, seed=1)))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, cwd=ROOT)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "TouchingLinksWarning" not in result.stderr  # the fingers' allowed_pairs are passed
    found = json.loads(result.stdout.split("RESULT", 1)[1])
    assert found["solved"] and found["sampler_used"]
    assert found["collisions"] > 0 and found["carves"] >= 1 and found["voxels_carved"] >= found["carves"]
    assert found["free_fraction"] < 1.0
