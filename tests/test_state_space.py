"""Compound SE2 x R^3 x SO2 space: bounds, conversions both ways, wrapping distances."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import random_configurations

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.state_space import (
    StateSpaceOptions,
    array_to_state,
    make_state_space,
    state_bounds,
    state_to_array,
)
from shrink_sampler.robot.model import configuration_bounds, wrap_angle


@pytest.fixture(scope="module")
def space():
    return make_state_space(StateSpaceOptions(bounds=(-5.0, 5.0, -3.0, 3.0)))


def test_bounds_follow_world_and_joint_limits(space):
    low, high = state_bounds(space)
    np.testing.assert_allclose(low, [-5, -3, -math.pi, -math.pi / 2, -math.pi / 2, -math.pi / 2, -math.pi])
    np.testing.assert_allclose(high, [5, 3, math.pi, math.pi / 2, math.pi / 2, math.pi / 2, math.pi])


def test_space_limits_are_the_robot_models_configuration_bounds(space):
    low, high = configuration_bounds((-5.0, 5.0, -3.0, 3.0))
    base, arm = space.getSubspace(0).getBounds(), space.getSubspace(1).getBounds()
    assert [base.low[0], base.high[0], base.low[1], base.high[1]] == [low[0], high[0], low[1], high[1]]
    assert [arm.low[i] for i in range(3)] == low[3:6].tolist()
    assert [arm.high[i] for i in range(3)] == high[3:6].tolist()


def test_round_trip_array_state_array(space):
    rng = np.random.default_rng(3)
    for q in random_configurations(rng, 200):
        back = state_to_array(array_to_state(space, q))
        np.testing.assert_allclose(back, q, atol=1e-12)


def test_round_trip_state_array_state(space):
    sampler = space.allocStateSampler()
    state = ob.State(space)
    for _ in range(100):
        sampler.sampleUniform(state())
        again = array_to_state(space, state_to_array(state))
        assert space.distance(state(), again()) < 1e-12


def _distance(space, a, b) -> float:
    # Hold the ob.State owners: their raw states dangle once the owners are collected.
    state_a, state_b = array_to_state(space, a), array_to_state(space, b)
    return space.distance(state_a(), state_b())


def test_distance_wraps_yaw_and_wrist_roll(space):
    a = np.zeros(7)
    b = np.zeros(7)
    a[2], b[2] = math.pi - 0.05, -math.pi + 0.05
    # SE2's yaw has weight 0.5 in OMPL's SE2 distance.
    assert _distance(space, a, b) == pytest.approx(0.5 * 0.1)
    a[2] = b[2] = 0.0
    a[6], b[6] = math.pi - 0.05, -math.pi + 0.05
    assert _distance(space, a, b) == pytest.approx(0.1)


def test_angles_are_wrapped_on_the_way_in(space):
    q = np.zeros(7)
    q[2] = 3 * math.pi + 0.25
    q[6] = -2 * math.pi - 0.5
    back = state_to_array(array_to_state(space, q))
    assert back[2] == pytest.approx(wrap_angle(q[2]))
    assert back[6] == pytest.approx(-0.5)


@pytest.mark.parametrize("index,value,name", [
    (0, float("nan"), "base_x"), (1, 3.5, "base_y"), (3, 2.0, "shoulder"),
    (4, -1.6, "elbow"), (5, float("inf"), "wrist_pitch"), (6, float("nan"), "wrist_roll"),
])
def test_bad_values_are_refused_by_name(space, index, value, name):
    q = np.zeros(7)
    q[index] = value
    with pytest.raises(ValueError, match=name):
        array_to_state(space, q)


def test_wrong_shape_is_refused(space):
    with pytest.raises(ValueError, match="shape"):
        array_to_state(space, np.zeros(6))


@pytest.mark.parametrize("bounds", [(1.0, 1.0, 0.0, 1.0), (0.0, 1.0, float("nan"), 1.0), (0.0, -1.0, 0.0, 1.0)])
def test_bad_bounds_are_refused(bounds):
    with pytest.raises(ValueError, match="bounds"):
        StateSpaceOptions(bounds=bounds)


def _python_built_space(bounds) -> ob.CompoundStateSpace:
    """The same space with every subspace built in Python: the reference for bit-identical answers."""
    low, high = configuration_bounds(bounds)
    base = ob.SE2StateSpace()
    base_bounds = ob.RealVectorBounds(2)
    for i in range(2):
        base_bounds.setLow(i, float(low[i]))
        base_bounds.setHigh(i, float(high[i]))
    base.setBounds(base_bounds)
    arm = ob.RealVectorStateSpace(3)
    arm_bounds = ob.RealVectorBounds(3)
    for i in range(3):
        arm_bounds.setLow(i, float(low[3 + i]))
        arm_bounds.setHigh(i, float(high[3 + i]))
    arm.setBounds(arm_bounds)
    space = ob.CompoundStateSpace()
    for subspace in (base, arm, ob.SO2StateSpace()):
        space.addSubspace(subspace, 1.0)
    space.setup()
    space.setLongestValidSegmentFraction(0.04 / space.getMaximumExtent())
    space.setup()
    return space


def test_distances_and_interpolations_equal_a_python_built_space_bit_for_bit(space):
    reference = _python_built_space((-5.0, 5.0, -3.0, 3.0))
    assert space.getMaximumExtent() == reference.getMaximumExtent()
    rng = np.random.default_rng(11)
    ours, theirs = ob.State(space), ob.State(reference)
    for a, b in zip(random_configurations(rng, 500), random_configurations(rng, 500)):
        s1, s2, r1, r2 = (array_to_state(sp, q) for sp, q in ((space, a), (space, b), (reference, a), (reference, b)))
        assert space.distance(s1(), s2()) == reference.distance(r1(), r2())
        assert space.validSegmentCount(s1(), s2()) == reference.validSegmentCount(r1(), r2())
        t = float(rng.uniform())
        space.interpolate(s1(), s2(), t, ours())
        reference.interpolate(r1(), r2(), t, theirs())
        assert state_to_array(ours).tolist() == state_to_array(theirs).tolist()


def test_the_arm_and_wrist_roll_subspaces_never_ask_python_for_an_override():
    """A Python-built subspace looks up ``distance`` on its Python object at every call from C++
    (an attribute set there is called); the C++-allocated arm and roll never do."""
    for build, python_side in ((lambda: make_state_space(StateSpaceOptions(bounds=(-5.0, 5.0, -3.0, 3.0))), [0]),
                               (lambda: _python_built_space((-5.0, 5.0, -3.0, 3.0)), [0, 1, 2])):
        built = build()
        calls: list[int] = []
        for i in range(3):
            built.getSubspace(i).distance = _recording_distance(calls, i)
        s1, s2 = array_to_state(built, np.zeros(7)), array_to_state(built, np.full(7, 0.5))
        built.distance(s1(), s2())
        assert calls == python_side


def _recording_distance(calls: list[int], index: int):
    """A Python ``distance`` override that records which subspace it was called on."""

    def distance(a, b) -> float:
        calls.append(index)
        return 0.0

    return distance
