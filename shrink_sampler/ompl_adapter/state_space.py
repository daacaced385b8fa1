"""OMPL's compound state space for the mobile manipulator and conversions to numpy.

The configuration q = (x, y, yaw, shoulder, elbow, wrist_pitch, wrist_roll) lives in
SE(2) x R^3 x SO(2). OMPL measures distance on a compound space as the weighted sum of the
subspace distances; SE(2) is itself R^2 (weight 1) plus SO(2) (weight 0.5). Yaw and wrist roll
therefore wrap at +-pi in every distance and interpolation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.robot.model import ARM_JOINT_LIMITS, JOINT_NAMES

STATE_DIMENSION = 7
#: Indices of q that are angles wrapping at +-pi.
PERIODIC_DIMENSIONS = (2, 6)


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


def make_state_space(options: StateSpaceOptions) -> ob.CompoundStateSpace:
    """Build SE(2) x R^3 x SO(2) with the floor bounds and the arm's joint limits.

    Parameters
    ----------
    options : StateSpaceOptions

    Returns
    -------
    ob.CompoundStateSpace
        Subspace 0 is SE(2) (x, y, yaw), 1 is R^3 (shoulder, elbow, wrist pitch), 2 is SO(2)
        (wrist roll). All weights 1.
    """
    xmin, xmax, ymin, ymax = (float(v) for v in options.bounds)
    base = ob.SE2StateSpace()
    base_bounds = ob.RealVectorBounds(2)
    base_bounds.setLow(0, xmin)
    base_bounds.setHigh(0, xmax)
    base_bounds.setLow(1, ymin)
    base_bounds.setHigh(1, ymax)
    base.setBounds(base_bounds)

    arm = ob.RealVectorStateSpace(3)
    arm_bounds = ob.RealVectorBounds(3)
    for i, (low, high) in enumerate(np.asarray(ARM_JOINT_LIMITS, dtype=float)):
        arm_bounds.setLow(i, float(low))
        arm_bounds.setHigh(i, float(high))
    arm.setBounds(arm_bounds)

    roll = ob.SO2StateSpace()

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

    Angles that wrap report [-pi, pi].
    """
    base_bounds = space.getSubspace(0).getBounds()
    arm_bounds = space.getSubspace(1).getBounds()
    low = np.array([base_bounds.low[0], base_bounds.low[1], -math.pi,
                    arm_bounds.low[0], arm_bounds.low[1], arm_bounds.low[2], -math.pi])
    high = np.array([base_bounds.high[0], base_bounds.high[1], math.pi,
                     arm_bounds.high[0], arm_bounds.high[1], arm_bounds.high[2], math.pi])
    return low, high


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
        raise ValueError(f"a configuration has shape (7,), got {q.shape}")
    low, high = state_bounds(space)
    for i, name in enumerate(JOINT_NAMES):
        if not math.isfinite(q[i]):
            raise ValueError(f"configuration value for {name} is {q[i]}, not a finite number")
    q = q.copy()
    for i in PERIODIC_DIMENSIONS:
        q[i] = wrap_angle(q[i])
    for i, name in enumerate(JOINT_NAMES):
        if i in PERIODIC_DIMENSIONS:
            continue
        # A hair of tolerance: limits read back from OMPL have gone through float conversions.
        if not (low[i] - 1e-12 <= q[i] <= high[i] + 1e-12):
            raise ValueError(f"configuration value for {name} is {q[i]:.6g}, outside [{low[i]:.6g}, {high[i]:.6g}]")
    return q


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """Map angles into [-pi, pi); a float in gives a float out, an array an array."""
    wrapped = (np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped
