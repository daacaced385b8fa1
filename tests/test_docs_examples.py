"""The Python examples of the docs run as written (so that they cannot drift from the code)."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs"


def python_blocks(page: str, section: str) -> list[str]:
    """The fenced python blocks under ``section`` (a level-2 heading) of ``docs/<page>``."""
    text = (DOCS / page).read_text(encoding="utf-8")
    start = text.index(section)
    end = text.find("\n## ", start + len(section))
    return re.findall(r"```python\n(.*?)```", text[start:end if end >= 0 else None], flags=re.S)


def test_the_world_edits_example_runs(tmp_path):
    blocks = python_blocks("worlds.md", "## Ids and edits")
    assert len(blocks) == 1, f"expected one python block under 'Ids and edits', found {len(blocks)}"
    # Its own process and folder: the example's asserts are the test, and nothing it writes lands here.
    result = subprocess.run([sys.executable, "-c", blocks[0]], capture_output=True, text=True, timeout=300,
                            cwd=tmp_path)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert result.stderr == ""
