"""docs/design.md's table of rooms matches the package's folders and modules."""

from __future__ import annotations

import re
from pathlib import Path

import shrink_sampler

PACKAGE = Path(shrink_sampler.__file__).parent
DESIGN = Path(__file__).resolve().parents[1] / "docs" / "design.md"


def _table_rows() -> dict[str, str]:
    """First cell (the room's folder, e.g. ``tree/``) -> the row's text."""
    rows = {}
    for line in DESIGN.read_text(encoding="utf-8").splitlines():
        match = re.match(r"\| `([a-z_]+)/` \|", line)
        if match:
            rows[match.group(1)] = line
    return rows


def test_every_room_folder_has_a_row_listing_each_of_its_modules():
    rows = _table_rows()
    folders = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
    assert sorted(rows) == folders
    missing = [f"{folder}/{module.name}" for folder in folders for module in sorted((PACKAGE / folder).glob("*.py"))
               if module.name != "__init__.py" and f"`{module.name}`" not in rows[folder]]
    assert missing == [], f"docs/design.md's table does not name {missing}"


def test_the_table_names_no_module_that_does_not_exist():
    stale = [f"{folder}/{name}" for folder, row in _table_rows().items()
             for name in re.findall(r"`([a-z_]+\.py)`", row) if not (PACKAGE / folder / name).exists()]
    assert stale == []
