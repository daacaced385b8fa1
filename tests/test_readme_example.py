"""The README's "Use it in your own OMPL setup" example runs as written and plans."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

README = pathlib.Path(__file__).resolve().parents[1] / "README.md"
SECTION = "## Use it in your own OMPL setup"


def readme_example() -> str:
    text = README.read_text()
    section = text[text.index(SECTION):]
    section = section[: section.find("\n## ", len(SECTION))]
    blocks = re.findall(r"```python\n(.*?)```", section, flags=re.S)
    assert len(blocks) == 1, f"expected one python block under {SECTION!r}, found {len(blocks)}"
    return blocks[0]


def test_the_readme_example_plans(tmp_path):
    result = subprocess.run([sys.executable, "-c", readme_example()], capture_output=True, text=True,
                            timeout=120, cwd=tmp_path)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert "RRTstar used this sampler" in result.stdout
    assert re.search(r"carved [1-9]\d*% of the square", result.stdout), result.stdout
    assert result.stderr == ""
