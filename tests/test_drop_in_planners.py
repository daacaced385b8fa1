"""Which OMPL planners use ShrinkingSampler, and what it says about those that do not."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from shrink_sampler import ShrinkingSampler
from shrink_sampler.ompl_adapter import ob, og
from shrink_sampler.ompl_adapter.drop_in_sampler import WARN_AFTER_CARVES
from shrink_sampler.ompl_adapter.sampler_check import SamplerNotUsedWarning

#: A wall across the unit square with a gap at the top.
WALL = ((0.45, 0.0), (0.55, 0.8))


def inside_wall(x: float, y: float) -> bool:
    return WALL[0][0] <= x <= WALL[1][0] and WALL[0][1] <= y <= WALL[1][1]


def setup_with_sampler(seed: int):
    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, 1.0)
    space.setup()
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=7, rng=np.random.default_rng(seed))
    space.setStateSamplerAllocator(sampler.allocator())
    checked: list[tuple[float, float]] = []

    def is_valid(state) -> bool:
        checked.append((state[0], state[1]))
        if inside_wall(state[0], state[1]):
            sampler.carve_box(*WALL)
            return False
        return True

    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(ob.StateValidityCheckerFn(is_valid))
    setup.getSpaceInformation().setStateValidityCheckingResolution(0.005)
    start, goal = ob.State(space), ob.State(space)
    start[0], start[1], goal[0], goal[1] = 0.1, 0.1, 0.9, 0.1
    setup.setStartAndGoalStates(start, goal)
    return setup, sampler, checked


def make_planner(setup, name: str):
    information = setup.getSpaceInformation()
    if name == "RRTstar+informed":
        planner = og.RRTstar(information)
        planner.setInformedSampling(True)
        return planner
    return getattr(og, name)(information)


@pytest.mark.parametrize("name", ["RRTstar", "RRT", "RRTConnect", "PRM", "LazyPRM", "LBTRRT"])
def test_planners_that_allocate_the_sampler_plan_with_it(name):
    setup, sampler, checked = setup_with_sampler(1)
    planner = make_planner(setup, name)
    setup.setPlanner(planner)
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplerNotUsedWarning)
        # 2 s of wall time: enough for every planner here even on a loaded machine.
        assert setup.solve(2.0)
    assert setup.haveExactSolutionPath()
    report = sampler.check(planner)
    assert report.used and report.samplers_allocated >= 1 and report.samples_drawn > 0, report
    assert sampler.samples_drawn == report.samples_drawn
    assert sampler.free_fraction < 1.0  # the wall was hit and carved
    # The path's states avoid the wall (between them, discrete motion checking at the space's
    # resolution may cut the wall's corner by less than one step: not the sampler's business).
    path = setup.getSolutionPath()
    assert path.getStateCount() >= 2
    assert not any(inside_wall(path.getState(i)[0], path.getState(i)[1]) for i in range(path.getStateCount()))
    assert not sampler.check(planner).used  # nothing new since the previous check


@pytest.mark.parametrize("name", ["InformedRRTstar", "SORRTstar", "RRTstar+informed", "BITstar", "ABITstar",
                                  "AITstar", "EITstar"])
def test_informed_planners_never_allocate_it_and_are_told_apart(name):
    setup, sampler, checked = setup_with_sampler(2)
    planner = make_planner(setup, name)
    setup.setPlanner(planner)
    with pytest.warns(SamplerNotUsedWarning, match="never allocated this ShrinkingSampler") as caught:
        assert setup.solve(0.3)
    assert len([w for w in caught if w.category is SamplerNotUsedWarning]) == 1
    assert sum(inside_wall(x, y) for x, y in checked) >= WARN_AFTER_CARVES  # collisions were carved
    report = sampler.check(planner)
    assert not report.used and (report.samplers_allocated, report.samples_drawn) == (0, 0)
    assert "informed" in report.reason and "RRTstar with informed sampling off" in report.reason
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplerNotUsedWarning)  # once per sampler
        setup.solve(0.1)


def test_check_says_when_the_allocator_was_never_set():
    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, 1.0)
    space.setup()
    sampler = ShrinkingSampler(space, rng=np.random.default_rng(3))
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(ob.StateValidityCheckerFn(lambda state: True))
    start, goal = ob.State(space), ob.State(space)
    start[0], start[1], goal[0], goal[1] = 0.1, 0.1, 0.9, 0.9
    setup.setStartAndGoalStates(start, goal)
    planner = og.RRT(setup.getSpaceInformation())
    setup.setPlanner(planner)
    assert setup.solve(0.2)
    report = sampler.check(planner)
    assert not report.used and "setStateSamplerAllocator(sampler.allocator())" in str(report)

    other = ob.RealVectorStateSpace(2)
    other.setBounds(0.0, 1.0)
    other.setup()
    foreign = ShrinkingSampler(other, rng=np.random.default_rng(4))
    assert f"plans in state space {space.getName()!r}" in foreign.check(planner).reason


def test_carving_with_a_sampler_in_use_never_warns():
    setup, sampler, _ = setup_with_sampler(5)
    setup.setPlanner(og.RRT(setup.getSpaceInformation()))
    with warnings.catch_warnings():
        warnings.simplefilter("error", SamplerNotUsedWarning)
        setup.solve(0.2)
        for _ in range(2 * WARN_AFTER_CARVES):
            sampler.carve_box(*WALL)
