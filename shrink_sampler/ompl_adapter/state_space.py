"""OMPL's compound state space for the mobile manipulator and conversions to numpy.

The configuration q = (x, y, yaw, shoulder, elbow, wrist_pitch, wrist_roll) lives in
SE(2) x R^3 x SO(2). OMPL measures distance on a compound space as the weighted sum of the
subspace distances; SE(2) is itself R^2 (weight 1) plus SO(2) (weight 0.5). Yaw and wrist roll
therefore wrap at +-pi in every distance and interpolation.

Where OMPL's calls go. A space built in Python (``ob.RealVectorStateSpace(3)``) is Boost.Python's
wrapper subclass of the C++ class: every virtual call on it (``distance``, ``interpolate``,
``enforceBounds``, ...) first asks Python whether a subclass overrides the method, even from C++
loops such as RRT*'s nearest-neighbour search. A space that C++ itself allocated is the plain C++
class, and its calls never leave C++. OMPL's own ``SE3StateSpace`` and ``SE2StateSpace`` allocate
their R^3 and SO(2) components in C++, so the arm and the wrist roll are taken from them
(:func:`cpp_real_vector_space`, :func:`cpp_so2_space`): the same classes, so the same distances
and interpolations bit for bit, with two of the four look-ups per call gone. The compound itself
and its SE(2) have no C++ factory in the bindings and stay Python-built.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.robot.model import (
    ARM_JOINT_INDICES,
    CONTINUOUS_JOINT_INDICES,
    JOINT_NAMES,
    STATE_DIMENSION,
    configuration_bounds,
    wrap_angle,
)


@dataclass(frozen=True)
class StateSpaceOptions:
    """How the compound space is built.

    Attributes
    ----------
    bounds : (xmin, xmax, ymin, ymax)
        Floor area the base position may take, usually ``World.bounds``.
    longest_valid_segment : float
        Largest step, in OMPL's metric, between two states checked along a motion. One metric
        unit moves no point of the robot by more than about 2 m (yaw has weight 0.5 at ~1 m
        reach), so 0.04 keeps the arm (5 cm thick) from stepping through a 10 cm lintel.
    """

    bounds: tuple[float, float, float, float]
    longest_valid_segment: float = 0.04

    def __post_init__(self) -> None:
        xmin, xmax, ymin, ymax = (float(v) for v in self.bounds)
        if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)):
            raise ValueError(f"state space bounds must be finite, got {self.bounds}")
        if xmin >= xmax or ymin >= ymax:
            raise ValueError(f"state space bounds need xmin < xmax and ymin < ymax, got {self.bounds}")
        if not (self.longest_valid_segment > 0 and math.isfinite(self.longest_valid_segment)):
            raise ValueError(f"longest_valid_segment must be positive, got {self.longest_valid_segment}")


def cpp_real_vector_space(dimension: int) -> ob.RealVectorStateSpace:
    """An ``R^dimension`` space allocated by C++ (module docstring): SE(3)'s R^3 component, grown or kept.

    The returned space keeps itself alive (OMPL holds spaces by shared pointer); the SE(3) that
    made it is dropped. Set its bounds before use, as for any ``RealVectorStateSpace``.
    """
    if dimension < 3:
        raise ValueError(f"a C++-allocated real vector space has at least 3 dimensions, asked for {dimension}")
    space = ob.SE3StateSpace().getSubspace(0)
    for _ in range(dimension - 3):
        space.addDimension(0.0, 0.0)
    return space


def cpp_so2_space() -> ob.SO2StateSpace:
    """An SO(2) space allocated by C++ (module docstring): SE(2)'s rotation component."""
    return ob.SE2StateSpace().getSubspace(1)


def make_state_space(options: StateSpaceOptions) -> ob.CompoundStateSpace:
    """Build SE(2) x R^3 x SO(2) with the floor bounds and the arm's joint limits.

    Parameters
    ----------
    options : StateSpaceOptions

    Returns
    -------
    ob.CompoundStateSpace
        Subspace 0 is SE(2) (x, y, yaw), 1 is R^3 (shoulder, elbow, wrist pitch), 2 is SO(2)
        (wrist roll). All weights 1. R^3 and SO(2) are C++-allocated (module docstring).
    """
    low, high = configuration_bounds(options.bounds)
    base = ob.SE2StateSpace()
    base_bounds = ob.RealVectorBounds(2)
    for i in range(2):
        base_bounds.setLow(i, float(low[i]))
        base_bounds.setHigh(i, float(high[i]))
    base.setBounds(base_bounds)

    arm = cpp_real_vector_space(len(ARM_JOINT_INDICES))
    arm_bounds = ob.RealVectorBounds(len(ARM_JOINT_INDICES))
    for i, joint in enumerate(ARM_JOINT_INDICES):
        arm_bounds.setLow(i, float(low[joint]))
        arm_bounds.setHigh(i, float(high[joint]))
    arm.setBounds(arm_bounds)

    roll = cpp_so2_space()

    space = ob.CompoundStateSpace()
    space.addSubspace(base, 1.0)
    space.addSubspace(arm, 1.0)
    space.addSubspace(roll, 1.0)
    space.setName("SE2xR3xSO2")
    space.setup()
    space.setLongestValidSegmentFraction(options.longest_valid_segment / space.getMaximumExtent())
    space.setup()
    return space


def state_bounds(space: ob.CompoundStateSpace) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper limits of every coordinate of q, each of shape (7,).

    :func:`~shrink_sampler.robot.model.configuration_bounds` of the floor the space was built
    with (:func:`make_state_space` takes every limit from it); angles that wrap report [-pi, pi].
    """
    base_bounds = space.getSubspace(0).getBounds()
    return configuration_bounds((base_bounds.low[0], base_bounds.high[0], base_bounds.low[1], base_bounds.high[1]))


def state_to_array(state: ob.State | ob.CompoundState) -> np.ndarray:
    """Copy an OMPL state into a numpy array of shape (7,) in ``JOINT_NAMES`` order."""
    compound = state() if isinstance(state, ob.State) else state
    base = compound[0]
    arm = compound[1]
    return np.array([base.getX(), base.getY(), base.getYaw(),
                     arm[0], arm[1], arm[2], compound[2].value])


def state_to_list(state) -> list[float]:
    """The 7 coordinates of a state as a plain list: the checker's hot path skips numpy."""
    compound = state() if isinstance(state, ob.State) else state
    base = compound[0]
    arm = compound[1]
    return [base.getX(), base.getY(), base.getYaw(), arm[0], arm[1], arm[2], compound[2].value]


def write_array_to_state(q: np.ndarray, state: ob.State | ob.CompoundState) -> None:
    """Write q of shape (7,) into an existing OMPL state (no checks: the hot path)."""
    compound = state() if isinstance(state, ob.State) else state
    base = compound[0]
    base.setX(float(q[0]))
    base.setY(float(q[1]))
    base.setYaw(float(q[2]))
    arm = compound[1]
    arm[0] = float(q[3])
    arm[1] = float(q[4])
    arm[2] = float(q[5])
    compound[2].value = float(q[6])


def array_to_state(space: ob.CompoundStateSpace, q: np.ndarray) -> ob.State:
    """Make a new OMPL state from q of shape (7,), refusing NaN or out-of-bounds values.

    Yaw and wrist roll are wrapped into [-pi, pi); every other coordinate must lie within the
    space's bounds.

    Raises
    ------
    ValueError
        Naming the joint and the value that is wrong.
    """
    q = validate_array(space, q)
    state = ob.State(space)
    write_array_to_state(q, state)
    return state


def validate_array(space: ob.CompoundStateSpace, q: np.ndarray) -> np.ndarray:
    """Check q against the space and return it as float array (7,) with angles wrapped."""
    q = np.asarray(q, dtype=float)
    if q.shape != (STATE_DIMENSION,):
        raise ValueError(f"a configuration has shape ({STATE_DIMENSION},), got {q.shape}")
    low, high = state_bounds(space)
    for i, name in enumerate(JOINT_NAMES):
        if not math.isfinite(q[i]):
            raise ValueError(f"configuration value for {name} is {q[i]}, not a finite number")
    q = q.copy()
    for i in CONTINUOUS_JOINT_INDICES:
        q[i] = wrap_angle(q[i])
    for i, name in enumerate(JOINT_NAMES):
        if i in CONTINUOUS_JOINT_INDICES:
            continue
        # A hair of tolerance: limits read back from OMPL have gone through float conversions.
        if not (low[i] - 1e-12 <= q[i] <= high[i] + 1e-12):
            raise ValueError(f"configuration value for {name} is {q[i]:.6g}, outside [{low[i]:.6g}, {high[i]:.6g}]")
    return q
