"""Start and goal configurations for successive missions in one world.

The start has every joint at zero with the base on one room's seed point. Each goal puts the
base on another room's seed point (never the room it comes from) with yaw and arm joints drawn
uniformly within their limits, redrawn until the configuration is collision-free. Goal k is the
start of mission k + 1.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.robot.model import ARM_JOINT_LIMITS, STATE_DIMENSION
from shrink_sampler.validation import require_integer
from shrink_sampler.world import World

#: How many arm poses are tried at one room point before the goal is declared impossible.
MAX_GOAL_DRAWS = 500


def mission_number(index: int) -> int:
    """The number people read for mission ``index``: the one place the two countings meet.

    Results and run files count missions from 0 (``MissionResult.mission``, as lists do);
    tables, pictures and progress lines from 1, so that mission k ends at goal Gk.
    """
    return int(index) + 1


def mission_configurations(world: World, goals: int, rng: np.random.Generator,
                           is_free: Callable[[np.ndarray], bool]) -> np.ndarray:
    """Start followed by ``goals`` goal configurations.

    Parameters
    ----------
    world : World
    goals : int
        Number of successive goals, at least 1.
    rng : numpy.random.Generator
        The only source of randomness.
    is_free : callable
        ``is_free(q)`` for q of shape (7,): True when collision-free.

    Returns
    -------
    (goals + 1, 7) float array
        Row 0 is the start; row k the goal of mission k (1-based) and start of mission k + 1.

    Raises
    ------
    ConfigurationError
        For a bad ``goals``, a start in collision, or a room where no collision-free goal pose
        was found.
    """
    require_integer("goals", goals, minimum=1)
    points = np.asarray(world.room_points, dtype=float)
    rooms = len(points)
    room = int(rng.integers(rooms))
    start = np.zeros(STATE_DIMENSION)
    start[:2] = points[room]
    if not is_free(start):
        raise ConfigurationError(f"the start configuration at room {room} point {points[room].tolist()} is in collision")
    configurations = [start]
    limits = np.asarray(ARM_JOINT_LIMITS, dtype=float)
    for goal_index in range(1, goals + 1):
        room = int((room + rng.integers(1, rooms)) % rooms)
        for _ in range(MAX_GOAL_DRAWS):
            q = np.empty(STATE_DIMENSION)
            q[:2] = points[room]
            q[2] = rng.uniform(-math.pi, math.pi)
            q[3:6] = rng.uniform(limits[:, 0], limits[:, 1])
            q[6] = rng.uniform(-math.pi, math.pi)
            if is_free(q):
                break
        else:
            raise ConfigurationError(f"no collision-free goal pose found for goal {goal_index} at room {room} "
                             f"after {MAX_GOAL_DRAWS} draws")
        configurations.append(q)
    return np.array(configurations)
