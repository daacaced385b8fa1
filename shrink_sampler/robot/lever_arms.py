"""How far one unit of each joint can move the robot's links, and which links can touch each other.

Pure numpy, from the dimensions of :mod:`shrink_sampler.robot.model`. The certified motion
check (:mod:`shrink_sampler.ompl_adapter.certified_motion_validator`) turns a clearance into a
stretch of motion with these numbers.

Why not the generic :class:`KinematicChain` of the drop-in work: it reads URDFs with yourdfpy
and trimesh, which the robot room may not import (``tests/test_import_boundaries.py``); for
this robot the bounds follow from five lengths, and are the same numbers (within its 2 mm
shape padding).

Lever arms (:data:`LINK_LEVER_ARMS`). Turning a revolute joint by t moves a point at distance
r from its axis by the chord ``2 r sin(|t| / 2) <= r |t|``; sliding base_x or base_y by s moves
every point by ``|s|``. With ``lever[L, i]`` bounding, over every configuration, the distance
from joint i's axis to every point of link L, changing the joints one after another from q to
q' moves no point of L by more than ``sum_i lever[L, i] |q'_i - q_i|`` (triangle inequality
over the one-joint steps; each step's bound holds whatever the other joints are). Every joint
axis of the arm passes through a joint point of the chain (the yaw axis through the shoulder,
which sits on it), so a link's distance from an axis is at most its distance from that point:
the lengths of the links between plus the link's own farthest point. Link shapes: cylinders of
radius :data:`ARM_RADIUS` along the arm links (farthest point from the near end
``hypot(length, radius)``), the base cylinder of radius :data:`BASE_RADIUS` about the yaw
axis, the hand box of :data:`HAND_SIZE` centred ``L4 + L5`` beyond the wrist pitch axis with
its long side along the wrist roll axis.

Self-collision (:data:`SELF_COLLISION_PAIRS`). Of the six pairs of non-adjacent links, three
cannot touch within the joint limits, proven here (and checked by :func:`proven_separations`);
the other three (the base against the forearm, the wrist and the hand) can, and must be
measured. The lower arm, forearm and wrist lie in one plane: the elbow and wrist pitch axes
are both z of DH frame 2 (alpha = 0 in rows 3 and 4-I), perpendicular to the lower arm (x of
frame 2). In that plane let E be the elbow, a the lower arm's direction (the lower arm runs
from E back along -a), f the forearm's direction at angle p1 = elbow in [-pi/2, pi/2] from a,
u the wrist's at p1 + p2 (p2 = wrist pitch, same limits). The wrist and hand lie within
``w = hypot(HAND_SIZE[0], HAND_SIZE[1]) / 2`` (>= ARM_RADIUS) of the segment
``P(s) = E + L3 f + s u``, ``0 <= s <= S = L4 + L5 + HAND_SIZE[2] / 2``.

- *Forearm - hand.* The hand's axis points are ``W + s u`` with s >= L4 + L5 - HAND_SIZE[2]/2,
  and ``u . f = cos p2 >= 0``, so their projection on the forearm's line lies beyond W: the
  nearest forearm axis point is W, at distance s. Separation >= L4 + L5 - HAND_SIZE[2]/2 -
  ARM_RADIUS - w.
- *Lower arm - wrist and hand.* Take p1 >= 0 (mirror otherwise). Along a, P(s) has
  ``A = L3 cos p1 + s cos(p1 + p2)``, across ``N = L3 sin p1 + s sin(p1 + p2)``. If A >= 0 the
  nearest lower-arm axis point is E and ``|P - E|^2 = L3^2 + s^2 + 2 L3 s cos p2 >= L3^2``.
  If A < 0 then p1 + p2 lies in (pi/2, pi], so both sines are >= 0 and N >= L3 sin p1; and
  ``cos(p1 + p2) >= cos(p1 + pi/2) = -sin p1`` gives ``S sin p1 > L3 cos p1``, i.e.
  ``p1 > atan(L3 / S)``. Separation >= min(L3, L3 sin(atan(L3 / S))) - ARM_RADIUS - w.
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

from shrink_sampler.robot.model import (
    ARM_RADIUS,
    BASE_RADIUS,
    HAND_SIZE,
    L2,
    L3,
    L4,
    L5,
    ROBOT_LINK_NAMES,
    STATE_DIMENSION,
)

__all__ = ["LINK_LEVER_ARMS", "SELF_COLLISION_PAIRS", "PROVEN_SEPARATE_PAIRS", "proven_separations",
           "pair_lever_arms"]

_HAND_HALF_DIAGONAL = 0.5 * math.sqrt(sum(v * v for v in HAND_SIZE))
#: Farthest point of the hand from the wrist roll axis.
_HAND_AXIS_RADIUS = 0.5 * math.hypot(HAND_SIZE[0], HAND_SIZE[1])


def _lever_table() -> NDArray[np.float64]:
    forearm_from_elbow = math.hypot(L3, ARM_RADIUS)
    wrist_from_pitch = math.hypot(L4, ARM_RADIUS)
    hand_from_pitch = L4 + L5 + _HAND_HALF_DIAGONAL
    # Columns: x, y, yaw, shoulder, elbow, pitch, roll.
    rows = {
        "base_link": (1, 1, BASE_RADIUS, 0, 0, 0, 0),
        "lower_arm_link": (1, 1, math.hypot(L2, ARM_RADIUS), math.hypot(L2, ARM_RADIUS), 0, 0, 0),
        "forearm_link": (1, 1, L2 + forearm_from_elbow, L2 + forearm_from_elbow, forearm_from_elbow, 0, 0),
        "wrist_link": (1, 1, L2 + L3 + wrist_from_pitch, L2 + L3 + wrist_from_pitch, L3 + wrist_from_pitch,
                       wrist_from_pitch, 0),
        "hand_link": (1, 1, L2 + L3 + hand_from_pitch, L2 + L3 + hand_from_pitch, L3 + hand_from_pitch,
                      hand_from_pitch, _HAND_AXIS_RADIUS),
    }
    table = np.array([rows[name] for name in ROBOT_LINK_NAMES], dtype=float)
    assert table.shape == (len(ROBOT_LINK_NAMES), STATE_DIMENSION)
    return table


#: (5, 7): row L (as :data:`ROBOT_LINK_NAMES`), column i (as ``JOINT_NAMES``): metres that one
#: unit of joint i can move any point of link L at most (0 for joints that do not move L).
LINK_LEVER_ARMS: Final[NDArray[np.float64]] = _lever_table()
LINK_LEVER_ARMS.setflags(write=False)

#: Non-adjacent link pairs that the joint limits allow to touch: their distance must be measured.
SELF_COLLISION_PAIRS: Final[tuple[tuple[str, str], ...]] = (
    ("base_link", "forearm_link"), ("base_link", "wrist_link"), ("base_link", "hand_link"),
)
#: Non-adjacent link pairs that cannot touch within the joint limits (module docstring).
PROVEN_SEPARATE_PAIRS: Final[tuple[tuple[str, str], ...]] = (
    ("forearm_link", "hand_link"), ("lower_arm_link", "wrist_link"), ("lower_arm_link", "hand_link"),
)


def proven_separations() -> dict[tuple[str, str], float]:
    """Lower bounds (metres) on the distance of each pair of :data:`PROVEN_SEPARATE_PAIRS`.

    They hold for every configuration within the joint limits (proof in the module
    docstring); all are positive for this robot's dimensions.
    """
    reach = L4 + L5 + 0.5 * HAND_SIZE[2]
    forearm_hand = L4 + L5 - 0.5 * HAND_SIZE[2] - ARM_RADIUS - _HAND_AXIS_RADIUS
    lower_arm_chain = min(L3, L3 * math.sin(math.atan2(L3, reach))) - ARM_RADIUS - _HAND_AXIS_RADIUS
    return {PROVEN_SEPARATE_PAIRS[0]: forearm_hand, PROVEN_SEPARATE_PAIRS[1]: lower_arm_chain,
            PROVEN_SEPARATE_PAIRS[2]: lower_arm_chain}


def pair_lever_arms(link_a: str, link_b: str) -> NDArray[np.float64]:
    """(7,) bound on how far one unit of each joint moves link_a relative to link_b.

    A joint that moves both links moves them rigidly together, so it cannot change their
    distance: its entry is 0; every other joint moves one of them, by at most its lever arm.
    """
    a = LINK_LEVER_ARMS[ROBOT_LINK_NAMES.index(link_a)]
    b = LINK_LEVER_ARMS[ROBOT_LINK_NAMES.index(link_b)]
    return np.where((a > 0) & (b > 0), 0.0, a + b)
