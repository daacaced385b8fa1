"""OMPL imported before or after shrink_sampler: the process exits cleanly either way, or says why.

Each case runs in a fresh interpreter, since the order of the very first OMPL import is what
is tested. Without the exit guard the first cases die at exit with code 134 or 139.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

import pytest

PLAN = """
    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, 1.0)
    space.setup()
    sampler = ShrinkingSampler(space, rng=np.random.default_rng(0))
    space.setStateSamplerAllocator(sampler.allocator())
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(ob.StateValidityCheckerFn(lambda state: True))
    start, goal = ob.State(space), ob.State(space)
    start[0], start[1], goal[0], goal[1] = 0.1, 0.1, 0.9, 0.9
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTstar(setup.getSpaceInformation()))
    assert setup.solve(0.1)
    print("planned", sampler.check(setup.getPlanner()).used)
"""


def run_python(*parts: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    code = "".join(textwrap.dedent(part) for part in parts)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)


def test_ompl_imported_first_then_shrink_sampler_plans_and_exits_cleanly():
    result = run_python("""
        import numpy as np
        from ompl import base as ob, geometric as og
        from shrink_sampler import ShrinkingSampler
    """, PLAN)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert "planned True" in result.stdout
    assert "OmplImportOrderWarning" in result.stderr and "loaded twice" in result.stderr
    assert "Import shrink_sampler.ompl_adapter before ompl" in result.stderr  # what to do
    warning = result.stderr[result.stderr.index("OmplImportOrderWarning"):]
    assert len(warning.splitlines()[0]) + len(warning.splitlines()[1]) < 300  # two short lines, the rest in the docs


def test_importing_the_package_leaves_ompls_log_level_as_the_user_set_it():
    result = run_python("""
        from shrink_sampler.ompl_adapter import ou
        default = ou.getLogLevel()
        ou.setLogLevel(ou.LogLevel.LOG_INFO)
        import shrink_sampler.ompl_adapter.bindings as bindings
        from shrink_sampler import ShrinkingSampler
        import shrink_sampler.planning.mission_planner
        assert ou.getLogLevel() == ou.LogLevel.LOG_INFO
        with bindings.quiet_ompl_logs():
            assert ou.getLogLevel() == ou.LogLevel.LOG_WARN
        assert ou.getLogLevel() == ou.LogLevel.LOG_INFO
        print("default", default)
    """)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "LOG_DEBUG" in result.stdout  # the wheel's own default, untouched by the import


def test_shrink_sampler_first_then_ompl_needs_no_guard():
    result = run_python("""
        import numpy as np
        from shrink_sampler import ShrinkingSampler
        from ompl import base as ob, geometric as og, util as ou
        from shrink_sampler.ompl_adapter.bindings import OMPL_INSTALL
        assert len(OMPL_INSTALL.libompl_files) == 1 and not OMPL_INSTALL.exit_guard, OMPL_INSTALL
    """, PLAN)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert "planned True" in result.stdout
    assert "Warning" not in result.stderr


@pytest.mark.slow
def test_the_exit_guard_keeps_the_exit_status_and_flushes_c_output():
    for ending, code in (("sys.exit(3)", 3), ("raise KeyError('boom')", 1), ("pass", 0)):
        result = run_python(f"""
            import ctypes, sys
            import ompl.util
            import shrink_sampler.ompl_adapter
            ctypes.CDLL(None).printf(b"from C, still buffered\\n")
            {ending}
        """)
        assert result.returncode == code, (ending, result.returncode, result.stderr[-2000:])
        assert "from C, still buffered" in result.stdout  # the pipe makes C's stdout fully buffered


def test_another_ompl_is_detected_and_told_what_works(tmp_path):
    """A stand-in for the 2.x bindings: version 2.0.1, no setStateSamplerAllocator."""
    package = tmp_path / "ompl"
    for sub in ("base", "geometric", "util"):
        (package / sub).mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "base" / "__init__.py").write_text("class StateSpace:\n    pass\n")
    (package / "geometric" / "__init__.py").write_text("")
    (package / "util" / "__init__.py").write_text("")
    metadata = tmp_path / "ompl-2.0.1.dist-info"
    metadata.mkdir()
    (metadata / "METADATA").write_text("Metadata-Version: 2.1\nName: ompl\nVersion: 2.0.1\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), *sys.path])}
    result = run_python("""
        import pytest
        from shrink_sampler.ompl_adapter.bindings import OMPL_INSTALL, require_sampler_allocator
        assert (OMPL_INSTALL.version, OMPL_INSTALL.sampler_allocator) == ("2.0.1", False), OMPL_INSTALL
        with pytest.raises(RuntimeError, match="lack StateSpace.setStateSamplerAllocator"):
            require_sampler_allocator()
        print("told")
    """, env=env)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert "told" in result.stdout
    assert "OmplVersionWarning: OMPL 2.0.1 is installed, not the pinned ompl==1.7.0" in result.stderr
    assert "What does: the sample-space tree" in result.stderr
