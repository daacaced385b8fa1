"""Every room of the package imports only what its row in ``ROOMS`` allows.

A room is a folder of ``shrink_sampler/`` (``tree``, ``world``, ...) or one of its top-level
modules (``atomic_files.py``, ``errors.py``, ``__init__.py`` for the package itself). Its row
says which third-party libraries and which other rooms its modules may import (the standard
library is always allowed, and so is the room itself), and which libraries must stay out of
``sys.modules`` when every module of the room is imported in a fresh interpreter, so the
room can be used and tested without them.

Every import counts: module level, inside functions and classes, under ``if``/``try``
(``TYPE_CHECKING`` too), relative ones, and ``importlib.import_module("...")`` /
``__import__("...")`` with a literal name. The rules are checked per room folder, not per
file, so modules may move within a room and new ones are checked as soon as they exist. A
new room (folder or top-level module) needs a row here: a new room is an architecture
decision.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = "shrink_sampler"
SOURCE = Path(__file__).resolve().parents[1] / PACKAGE

PYBULLET = frozenset({"pybullet", "pybullet_utils", "pybullet_data"})
#: What the numpy rooms must be usable without.
HEAVY = frozenset({"ompl", "matplotlib"}) | PYBULLET


@dataclass(frozen=True)
class Room:
    """What the modules of one room may import.

    Attributes
    ----------
    libraries : frozenset of str
        Third-party packages (top-level names) the room's modules may import.
    rooms : frozenset of str
        Other rooms of this package they may import. An entry naming one module
        (``"collision/reports.py"``) allows that module only, not the rest of its room.
    never_loads : frozenset of str
        Libraries that importing every module of the room (and so everything they import in
        turn) must leave out of ``sys.modules``.
    """

    libraries: frozenset[str] = frozenset()
    rooms: frozenset[str] = frozenset()
    never_loads: frozenset[str] = frozenset()


def _room(*, libraries=(), rooms=(), never_loads=()) -> Room:
    return Room(frozenset(libraries), frozenset(rooms) | frozenset(_COMMON), frozenset(never_loads))


#: Stdlib-only modules every room may use: the package's exceptions and its value checks.
_COMMON = ("errors.py", "validation.py")

_BELOW_THE_CLI = ("tree", "robot", "world", "collision", "carving", "ompl_adapter", "planning", "drawing",
                  "atomic_files.py")

ROOMS: dict[str, Room] = {
    # The numpy core: no simulator, no planner, no plotting.
    "tree": _room(libraries={"numpy"}, rooms={"atomic_files.py"}, never_loads=HEAVY | {"scipy"}),
    # yourdfpy (and trimesh, for mesh vertices) read users' URDFs inside KinematicChain.from_urdf
    # only: importing the room loads neither (never_loads).
    "robot": _room(libraries={"numpy", "yourdfpy", "trimesh"}, never_loads=HEAVY | {"scipy", "yourdfpy", "trimesh"}),
    "world": _room(libraries={"numpy", "scipy"}, rooms={"robot", "atomic_files.py"}, never_loads=HEAVY),
    # Collision reports are the collision room's pure-data door (numpy only): the checker
    # produces them, carving consumes them.
    "carving": _room(libraries={"numpy"},
                     rooms={"tree", "robot", "world", "atomic_files.py", "collision/reports.py"},
                     never_loads=HEAVY),
    # The two edges: pybullet only in collision, OMPL only in the adapter (and there only
    # through ONLY_THROUGH below).
    "collision": _room(libraries={"numpy"} | PYBULLET, rooms={"robot", "world"},
                       never_loads={"ompl", "matplotlib"}),
    "ompl_adapter": _room(libraries={"numpy", "ompl"},
                          rooms={"tree", "robot", "world", "collision", "carving", "atomic_files.py"},
                          never_loads={"matplotlib"}),
    # Built on the edges, calling neither library itself.
    "planning": _room(libraries={"numpy"},
                      rooms={"tree", "robot", "world", "collision", "carving", "ompl_adapter", "atomic_files.py"},
                      never_loads={"matplotlib"}),
    # The render builds a BulletScene (collision room) and calls no pybullet itself; Pillow
    # (which matplotlib needs anyway) writes the animated GIF.
    "drawing": _room(libraries={"numpy", "matplotlib", "PIL"},
                     rooms={"tree", "robot", "world", "collision", "atomic_files.py"},
                     never_loads={"ompl"}),
    # Ready-made problems for the drop-in API (point-2d, arm-shelf): users of the rooms below.
    "scenarios": _room(libraries={"numpy"}, rooms=_BELOW_THE_CLI, never_loads={"matplotlib"}),
    # Dask distributed is the bench's engine, tqdm its progress bar.
    "experiments": _room(libraries={"numpy", "scipy", "matplotlib", "dask", "distributed", "tqdm"},
                         rooms=_BELOW_THE_CLI),
    "cli": _room(libraries={"numpy"}, rooms={*_BELOW_THE_CLI, "experiments", "scenarios"}),
    "atomic_files.py": _room(never_loads=HEAVY | {"scipy"}),
    "errors.py": _room(never_loads=HEAVY | {"scipy"}),
    "validation.py": _room(never_loads=HEAVY | {"scipy"}),
    # The package itself: `import shrink_sampler` stays light.
    # The top-level exports beyond the tree (ShrinkingSampler, load_knowledge) are lazy
    # (module __getattr__): never_loads checks that importing the package loads none of them.
    "__init__.py": _room(rooms={"tree", "ompl_adapter", "carving"}, never_loads=HEAVY | {"scipy"}),
}

#: Libraries that even their own room imports through one module only. OMPL: the 1.7.0
#: wheel loads libompl twice and crashes at exit unless bindings.py imports it.
ONLY_THROUGH: dict[str, str] = {"ompl": "ompl_adapter/bindings.py"}


# -- the checker -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Import:
    line: int
    target: str  # absolute dotted name of the module imported


def package_modules(source: Path = SOURCE) -> dict[str, str]:
    """Dotted name -> path relative to the package folder ("tree/regions.py"), every module."""
    modules = {}
    for path in sorted(source.rglob("*.py")):
        relative = path.relative_to(source).as_posix()
        parts = [PACKAGE, *relative[:-3].split("/")]
        if parts[-1] == "__init__":
            parts.pop()
        modules[".".join(parts)] = relative
    return modules


MODULES = package_modules()


def room_of(relative: str) -> str:
    """The room of a module given by its path inside the package folder."""
    first, _, rest = relative.partition("/")
    return first if rest else relative


def _own_package(relative: str) -> str:
    parts = [PACKAGE, *relative[:-3].split("/")]
    return ".".join(parts[:-1])  # for an __init__.py this is the package itself


def _absolute(module: str | None, level: int, relative: str) -> str:
    if level == 0:
        return module or ""
    base = _own_package(relative).split(".")
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _literal_import_call(node: ast.Call) -> str | None:
    function = node.func
    name = function.attr if isinstance(function, ast.Attribute) else getattr(function, "id", None)
    if name not in ("import_module", "__import__") or not node.args:
        return None
    first = node.args[0]
    return first.value if isinstance(first, ast.Constant) and isinstance(first.value, str) else None


def imports_of(source: str, relative: str, modules: dict[str, str] = MODULES) -> list[Import]:
    """Every import in the source of the module at ``relative`` (path inside the package)."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [Import(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            module = _absolute(node.module, node.level, relative)
            for alias in node.names:
                # `from shrink_sampler import cli` imports the module shrink_sampler.cli.
                submodule = f"{module}.{alias.name}"
                found.append(Import(node.lineno, submodule if submodule in modules else module))
        elif isinstance(node, ast.Call) and (name := _literal_import_call(node)) is not None:
            level = len(name) - len(name.lstrip("."))
            found.append(Import(node.lineno, _absolute(name.lstrip(".") or None, level, relative)))
    return found


def _target(target: str, modules: dict[str, str]) -> tuple[str, str | None]:
    """Room and module path ("collision/reports.py") of an in-package import target."""
    known = target
    while known not in modules and known.count(".") > 1:  # a module that does not exist (yet)
        known = known.rsplit(".", 1)[0]
    if known in modules:
        return room_of(modules[known]), modules[known]
    return target.split(".")[1], None  # a room that does not exist


def violations(source: str, relative: str, rooms: dict[str, Room] = ROOMS,
               modules: dict[str, str] = MODULES) -> list[str]:
    """What the module at ``relative`` imports against the rules; empty when it obeys them."""
    own = room_of(relative)
    if own not in rooms:
        return [f"{relative}: room {own!r} has no row in ROOMS"]
    row = rooms[own]
    found = []
    for item in imports_of(source, relative, modules):
        top = item.target.split(".")[0]
        where = f"{relative}:{item.line} imports {item.target}"
        if top == PACKAGE:
            room, path = _target(item.target, modules)
            if room != own and room not in row.rooms and path not in row.rooms:
                found.append(f"{where}: room {own!r} may not import room {room!r}")
        elif top in sys.stdlib_module_names:
            continue
        elif top not in row.libraries:
            found.append(f"{where}: room {own!r} may not import {top!r}")
        elif top in ONLY_THROUGH and relative != ONLY_THROUGH[top]:
            found.append(f"{where}: {top!r} is imported only by {ONLY_THROUGH[top]}")
    return found


def _room_modules(room: str) -> list[str]:
    return [relative for relative in MODULES.values() if room_of(relative) == room]


# -- the checker catches each kind of import ---------------------------------------------------


@pytest.mark.parametrize("relative, source, complaint", [
    ("tree/new.py", "import numpy as np\nimport os, json\nfrom collections import deque\n", None),
    ("tree/new.py", "def f():\n    import pybullet\n", "may not import 'pybullet'"),
    ("robot/new.py", "class A:\n    def m(self):\n        from scipy import stats\n", "may not import 'scipy'"),
    ("world/new.py", "try:\n    import matplotlib.pyplot\nexcept ImportError:\n    pass\n",
     "may not import 'matplotlib'"),
    ("world/new.py", "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import ompl\n",
     "may not import 'ompl'"),
    ("drawing/new.py", "import importlib\nbullet = importlib.import_module('pybullet')\n",
     "may not import 'pybullet'"),
    ("drawing/new.py", "bindings = __import__('shrink_sampler.ompl_adapter.bindings')\n",
     "may not import room 'ompl_adapter'"),
    ("ompl_adapter/state_space.py", "from ompl import base as ob\n", "imported only by ompl_adapter/bindings.py"),
    ("ompl_adapter/bindings.py", "import ompl\nfrom ompl import base as ob\n", None),
    ("planning/new.py", "from ompl import geometric\n", "may not import 'ompl'"),
    ("carving/new.py", "from shrink_sampler.planning.mission_planner import MissionPlanner\n",
     "may not import room 'planning'"),
    ("carving/new.py", "from shrink_sampler.collision.reports import CollisionReport\n", None),
    ("carving/new.py", "from shrink_sampler.collision import reports\n", None),
    ("carving/new.py", "from shrink_sampler.collision.bullet_scene import BulletScene\n",
     "may not import room 'collision'"),
    ("carving/new.py", "import shrink_sampler.ompl_adapter.state_space\n", "may not import room 'ompl_adapter'"),
    ("tree/new.py", "from shrink_sampler import cli\n", "may not import room 'cli'"),
    ("tree/new.py", "from shrink_sampler import SampleSpaceTree\n", "may not import room '__init__.py'"),
    ("drawing/new.py", "from .. import cli\n", "may not import room 'cli'"),
    ("drawing/new.py", "from ..experiments import runner\n", "may not import room 'experiments'"),
    ("drawing/new.py", "from . import world_drawing\nfrom .world_drawing import save_world_figure\n", None),
    ("tree/__init__.py", "from . import regions\nfrom .regions import DiscRegion\n", None),
    ("experiments/new.py", "from shrink_sampler.cli import main\n", "may not import room 'cli'"),
    ("atomic_files.py", "import numpy\n", "may not import 'numpy'"),
    ("helpers.py", "import os\n", "room 'helpers.py' has no row in ROOMS"),
    ("misc/new.py", "import os\n", "room 'misc' has no row in ROOMS"),
])
def test_checker_on_synthetic_sources(relative, source, complaint):
    found = violations(source, relative)
    if complaint is None:
        assert found == []
    else:
        assert len(found) == 1 and complaint in found[0], found


def test_checker_resolves_relative_imports():
    assert [i.target for i in imports_of("from . import morton\nfrom .. import atomic_files\n",
                                         "tree/sample_space_tree.py")] == [
        "shrink_sampler.tree.morton", "shrink_sampler.atomic_files"]
    assert [i.target for i in imports_of("from . import regions\n", "tree/__init__.py")] == [
        "shrink_sampler.tree.regions"]
    assert room_of("tree/sample_space_tree.py") == "tree" and room_of("cli/__init__.py") == "cli"


# -- the package obeys them --------------------------------------------------------------------


def test_every_module_has_a_room_and_every_room_has_modules():
    assert {room_of(relative) for relative in MODULES.values()} == set(ROOMS)
    for row in ROOMS.values():
        named = {room_of(entry) for entry in row.rooms}
        assert named <= set(ROOMS), named - set(ROOMS)
        for entry in row.rooms:
            if "/" in entry:
                assert entry in MODULES.values(), f"{entry} is not a module"
    assert set(ONLY_THROUGH.values()) <= set(MODULES.values())


def test_the_table_keeps_the_architecture():
    """The rules the design states; loosening one is a decision, not a table edit."""
    assert {room for room, row in ROOMS.items() if row.libraries & PYBULLET} == {"collision"}
    assert {room for room, row in ROOMS.items() if "ompl" in row.libraries} == {"ompl_adapter"}
    for room in ("tree", "robot", "carving"):
        # robot may read URDFs (yourdfpy, trimesh) on demand, never at import (never_loads).
        assert ROOMS[room].libraries - {"yourdfpy", "trimesh"} == {"numpy"}, room
        assert HEAVY <= ROOMS[room].never_loads, room
    assert not {"ompl_adapter", "planning", "experiments", "cli", "drawing"} & (
        ROOMS["tree"].rooms | ROOMS["robot"].rooms | ROOMS["world"].rooms | ROOMS["carving"].rooms)
    # Carving sees the collision reports, not the scene.
    assert "collision/reports.py" in ROOMS["carving"].rooms and "collision" not in ROOMS["carving"].rooms
    assert "ompl_adapter" not in ROOMS["drawing"].rooms
    assert "cli" not in set().union(*(row.rooms for row in ROOMS.values()))


@pytest.mark.parametrize("room", sorted(ROOMS))
def test_room_imports_only_what_its_row_allows(room):
    modules = _room_modules(room)
    assert modules, f"no module in room {room}"
    found = []
    for relative in modules:
        found += violations((SOURCE / relative).read_text(), relative)
    assert found == [], "\n".join(found)


# -- and a fresh interpreter confirms what stays unloaded -------------------------------------


def loaded_after_importing(modules: list[str], libraries: frozenset[str]) -> list[str]:
    """Which of ``libraries`` are in ``sys.modules`` after importing ``modules``, freshly."""
    code = textwrap.dedent(f"""
        import importlib, pathlib, sys
        for name in {sorted(modules)!r}:
            importlib.import_module(name)
        import {PACKAGE}
        assert pathlib.Path({PACKAGE}.__file__).resolve().parent == pathlib.Path({str(SOURCE)!r}), {PACKAGE}.__file__
        print(sorted({{name.split(".")[0] for name in sys.modules}} & set({sorted(libraries)!r})))
    """)
    # The copy of the package under test, not an installed one.
    path = os.pathsep.join([str(SOURCE.parent), os.environ.get("PYTHONPATH", "")])
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                            env={**os.environ, "PYTHONPATH": path})
    assert result.returncode == 0, result.stderr[-3000:]
    return ast.literal_eval(result.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_the_probe_sees_a_library_that_is_loaded():
    assert loaded_after_importing(["shrink_sampler.collision.bullet_scene"], HEAVY) == ["pybullet"]


@pytest.mark.slow
@pytest.mark.parametrize("room", sorted(room for room, row in ROOMS.items() if row.never_loads))
def test_importing_a_room_leaves_its_never_loads_out(room):
    modules = [name for name, relative in MODULES.items() if room_of(relative) == room]
    assert modules
    assert loaded_after_importing(modules, ROOMS[room].never_loads) == []
