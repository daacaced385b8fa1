"""The OMPL 1.7.0 wheel's double libompl load must not crash the process at exit."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=120)


def test_planning_a_tiny_problem_exits_cleanly():
    result = _run("""
        import shrink_sampler
        from shrink_sampler.ompl_adapter.bindings import ob, og
        space = ob.RealVectorStateSpace(2)
        bounds = ob.RealVectorBounds(2); bounds.setLow(0.0); bounds.setHigh(1.0); space.setBounds(bounds)
        setup = og.SimpleSetup(space)
        setup.setStateValidityChecker(ob.StateValidityCheckerFn(lambda state: True))
        start = ob.State(space); start[0] = 0.1; start[1] = 0.1
        goal = ob.State(space); goal[0] = 0.9; goal[1] = 0.9
        setup.setStartAndGoalStates(start, goal)
        setup.setPlanner(og.RRTstar(setup.getSpaceInformation()))
        assert setup.solve(0.2)
        print("planned", setup.getSolutionPath().length())
    """)
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])
    assert "planned" in result.stdout


@pytest.mark.slow
def test_package_import_alone_exits_cleanly():
    result = _run("import shrink_sampler.ompl_adapter.bindings, shrink_sampler.planning.mission_planner")
    assert result.returncode == 0, (result.returncode, result.stderr[-2000:])

