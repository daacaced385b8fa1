"""Kinematic model of the 7-DOF holonomic mobile manipulator (pure numpy).

The robot is the one of the paper's Section II: a cylindrical base that translates (q1, q2)
and turns (q3) on the floor, and an arm with a shoulder (q4), an elbow (q5), a wrist pitch (q6)
and a wrist roll (q7). Its forward kinematics follow the paper's Denavit-Hartenberg table
(Table I); the packaged URDF is built so that each DH frame is the frame of one URDF link
(:data:`LINK_DH_FRAMES`), which ``tests/test_robot_model.py`` checks against yourdfpy and
pybullet. See ``docs/robot.md`` for the derivation.

This module deliberately imports neither pybullet, ompl nor yourdfpy: the planner's samplers
and the sample-space tree use it in processes that need no physics engine.

Configuration vectors have shape (7,) or (n, 7) and are ordered as :data:`JOINT_NAMES`.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from importlib import resources
from pathlib import Path
from typing import Final

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shrink_sampler.errors import ConfigurationError, FileFormatError

__all__ = [
    "BASE_RADIUS",
    "BASE_HEIGHT",
    "L0",
    "L1",
    "L2",
    "L3",
    "L4",
    "L5",
    "ARM_RADIUS",
    "HAND_SIZE",
    "ROBOT_HEIGHT",
    "ARM_REACH",
    "JOINT_NAMES",
    "STATE_DIMENSION",
    "JOINT_TYPES",
    "ARM_JOINT_NAMES",
    "ARM_JOINT_INDICES",
    "ARM_JOINT_LIMITS",
    "CONTINUOUS_JOINTS",
    "CONTINUOUS_JOINT_INDICES",
    "PRISMATIC_LIMIT",
    "DH_TABLE",
    "DH_JOINT_INDEX",
    "DH_FRAME_NAMES",
    "N_DH_FRAMES",
    "URDF_LINK_NAMES",
    "ROBOT_LINK_NAMES",
    "ADJACENT_LINK_PAIRS",
    "LINK_DH_FRAMES",
    "configuration_bounds",
    "wrap_angle",
    "link_dh_frame_map",
    "forward_kinematics",
    "link_frames",
    "validate_configuration",
    "urdf_path",
    "check_urdf",
    "LINK_GROUPS",
    "link_group",
]

# --- dimensions (metres) -----------------------------------------------------------------------

BASE_RADIUS: Final[float] = 0.20
BASE_HEIGHT: Final[float] = 0.50
#: Height of the base centre above the floor (the DH base frame's z).
L0: Final[float] = 0.25
#: Shoulder height above the base centre.
L1: Final[float] = 0.275
#: Lower arm, forearm and wrist link lengths.
L2: Final[float] = 0.50
L3: Final[float] = 0.25
L4: Final[float] = 0.125
#: Hand centre beyond the end of the wrist link (DH frame 5 is L4 + L5 beyond the wrist pitch).
L5: Final[float] = 0.05
ARM_RADIUS: Final[float] = 0.025
#: Hand box full extents along the x, y, z axes of DH frame 5 (z is the wrist roll axis).
HAND_SIZE: Final[tuple[float, float, float]] = (0.01, 0.05, 0.10)
#: Hand tip height with all joints zero: L0 + L1 + L2 + L3 + L4 + L5 + HAND_SIZE[2] / 2.
ROBOT_HEIGHT: Final[float] = 1.5
#: Shoulder to hand tip with all joints zero.
ARM_REACH: Final[float] = 0.975

# --- joints ------------------------------------------------------------------------------------

JOINT_NAMES: Final[tuple[str, ...]] = (
    "base_x", "base_y", "base_yaw", "shoulder", "elbow", "wrist_pitch", "wrist_roll",
)
#: Length of a configuration vector q.
STATE_DIMENSION: Final[int] = len(JOINT_NAMES)
#: URDF joint type of each entry of :data:`JOINT_NAMES`.
JOINT_TYPES: Final[dict[str, str]] = {
    "base_x": "prismatic",
    "base_y": "prismatic",
    "base_yaw": "continuous",
    "shoulder": "revolute",
    "elbow": "revolute",
    "wrist_pitch": "revolute",
    "wrist_roll": "continuous",
}
ARM_JOINT_NAMES: Final[tuple[str, ...]] = ("shoulder", "elbow", "wrist_pitch")
ARM_JOINT_INDICES: Final[tuple[int, ...]] = (3, 4, 5)
#: Limits (low, high) in radians of the revolute joints, rows as :data:`ARM_JOINT_NAMES`.
ARM_JOINT_LIMITS: Final[NDArray[np.float64]] = np.array([[-np.pi / 2, np.pi / 2]] * 3)
ARM_JOINT_LIMITS.setflags(write=False)  # shared by every importer; nobody may widen it in place
#: Joints without limits; a planner should treat them as SO(2).
CONTINUOUS_JOINTS: Final[tuple[str, ...]] = ("base_yaw", "wrist_roll")
#: Indices of q that are angles wrapping at +-pi (see :func:`wrap_angle`).
CONTINUOUS_JOINT_INDICES: Final[tuple[int, ...]] = (2, 6)
#: |base_x|, |base_y| limit written in the URDF. Deliberately wide: the world's bounds are the
#: planner's business, the URDF only has to accept every position inside them.
PRISMATIC_LIMIT: Final[float] = 50.0

# --- Denavit-Hartenberg table (paper, Table I) -------------------------------------------------

#: Rows (d, theta offset, r, alpha) of links 1, 2, 3, 4-I, 4-II, 5; theta = offset + q.
DH_TABLE: Final[NDArray[np.float64]] = np.array([
    [L1, np.pi / 2, 0.0, np.pi / 2],  # 1: yaw q3
    [0.0, np.pi / 2, L2, np.pi / 2],  # 2: shoulder q4
    [0.0, 0.0, L3, 0.0],              # 3: elbow q5
    [0.0, 0.0, L4, 0.0],              # 4-I: wrist pitch q6
    [0.0, np.pi / 2, 0.0, np.pi / 2],  # 4-II: constant
    [L5, 0.0, 0.0, 0.0],              # 5: wrist roll q7
])
DH_TABLE.setflags(write=False)
#: Index into q of the joint variable added to theta of each DH row; None for a constant row.
DH_JOINT_INDEX: Final[tuple[int | None, ...]] = (2, 3, 4, 5, None, 6)
#: Names of the frames returned by :func:`forward_kinematics`, in order.
DH_FRAME_NAMES: Final[tuple[str, ...]] = ("base", "1", "2", "3", "4-I", "4-II", "5")
N_DH_FRAMES: Final[int] = len(DH_FRAME_NAMES)

# --- URDF links --------------------------------------------------------------------------------

#: Every link of the packaged URDF: the kinematic chain from the root, then the leaf links that
#: only mark DH frames. This is also pybullet's link order (index = position - 1; "world" is
#: pybullet's base, index -1).
URDF_LINK_NAMES: Final[tuple[str, ...]] = (
    "world", "base_x_link", "base_y_link", "base_link", "lower_arm_link", "forearm_link",
    "wrist_link", "hand_link", "dh_frame_4i", "dh_frame_4ii", "dh_frame_3", "dh_frame_2",
)
#: The URDF links that carry collision geometry, in chain order.
ROBOT_LINK_NAMES: Final[tuple[str, ...]] = (
    "base_link", "lower_arm_link", "forearm_link", "wrist_link", "hand_link",
)
#: Geometry links joined by one joint. Their shapes touch at that joint in ordinary poses
#: (e.g. the lower arm lies on the base top at shoulder = +-pi/2), so self-collision checking
#: must skip these pairs.
ADJACENT_LINK_PAIRS: Final[tuple[tuple[str, str], ...]] = (
    ("base_link", "lower_arm_link"),
    ("lower_arm_link", "forearm_link"),
    ("forearm_link", "wrist_link"),
    ("wrist_link", "hand_link"),
)
#: URDF link -> index of the DH frame (into :data:`DH_FRAME_NAMES`) its frame coincides with,
#: position and orientation.
LINK_DH_FRAMES: Final[dict[str, int]] = {
    "base_y_link": 0,
    "base_link": 1,
    "dh_frame_2": 2,
    "dh_frame_3": 3,
    "dh_frame_4i": 4,
    "dh_frame_4ii": 5,
    "hand_link": 6,
}


def _dh_matrix(d: float, theta: NDArray[np.float64], r: float, alpha: float) -> NDArray[np.float64]:
    """Standard DH transforms for a batch of theta, shape (n,) -> (n, 4, 4)."""
    ct, st = np.cos(theta), np.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    # cos(pi/2) is 6e-17, not 0; snap it so that zero-pose frames are exact and the URDF
    # (whose rpy pi/2 rotations pybullet evaluates just as inexactly) is matched to ~1e-16.
    ca = 0.0 if abs(ca) < 1e-15 else ca
    sa = 0.0 if abs(sa) < 1e-15 else sa
    out = np.zeros(theta.shape + (4, 4))
    out[:, 0, 0] = ct
    out[:, 0, 1] = -st * ca
    out[:, 0, 2] = st * sa
    out[:, 0, 3] = r * ct
    out[:, 1, 0] = st
    out[:, 1, 1] = ct * ca
    out[:, 1, 2] = -ct * sa
    out[:, 1, 3] = r * st
    out[:, 2, 1] = sa
    out[:, 2, 2] = ca
    out[:, 2, 3] = d
    out[:, 3, 3] = 1.0
    return out


def _as_batch(q: ArrayLike) -> NDArray[np.float64]:
    """Configurations as a float array (n, 7); a single (7,) becomes (1, 7)."""
    arr = np.asarray(q, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != STATE_DIMENSION:
        raise ConfigurationError(
            f"configurations must have shape ({STATE_DIMENSION},) or (n, {STATE_DIMENSION}) in the order "
            f"{JOINT_NAMES}; got shape {np.shape(q)}"
        )
    return arr


def forward_kinematics(q: ArrayLike) -> NDArray[np.float64]:
    """World poses of all DH frames of the paper's Table I.

    Parameters
    ----------
    q : array_like, shape (n, 7) or (7,)
        Configurations ordered as :data:`JOINT_NAMES`. Joint limits are not enforced here
        (use :func:`validate_configuration`), so a planner may evaluate any state.

    Returns
    -------
    frames : ndarray, shape (n, F, 4, 4), F = 7
        Homogeneous world transforms of the frames :data:`DH_FRAME_NAMES`:
        0 the base frame (translation (q1, q2, L0), world orientation), 1 frame 1 (shoulder),
        2 frame 2 (elbow), 3 frame 3 (wrist pitch joint), 4 frame 4-I (end of the wrist link),
        5 frame 4-II (same origin, z along the wrist roll axis), 6 frame 5 (hand centre).
        A single configuration gives n = 1.

    Raises
    ------
    ConfigurationError
        If ``q`` has the wrong shape or a non-finite entry.
    """
    qs = _as_batch(q)
    if not np.all(np.isfinite(qs)):
        bad_row, bad_col = np.argwhere(~np.isfinite(qs))[0]
        raise ConfigurationError(
            f"configuration {bad_row} has non-finite {JOINT_NAMES[bad_col]} = {float(qs[bad_row, bad_col])}"
        )
    n = qs.shape[0]
    frames = np.empty((n, N_DH_FRAMES, 4, 4))
    base = np.zeros((n, 4, 4))
    base[:, 0, 0] = base[:, 1, 1] = base[:, 2, 2] = base[:, 3, 3] = 1.0
    base[:, 0, 3] = qs[:, 0]
    base[:, 1, 3] = qs[:, 1]
    base[:, 2, 3] = L0
    frames[:, 0] = base
    current = base
    # Six matrix products over the whole batch; the loop is over DH rows, not configurations.
    for row, ((d, theta0, r, alpha), joint) in enumerate(zip(DH_TABLE, DH_JOINT_INDEX)):
        theta = np.full(n, theta0) if joint is None else theta0 + qs[:, joint]
        current = current @ _dh_matrix(float(d), theta, float(r), float(alpha))
        frames[:, row + 1] = current
    return frames


def _translation_x(x: float) -> NDArray[np.float64]:
    out = np.eye(4)
    out[0, 3] = x
    return out


# Offsets of the geometry links that sit on a joint axis, as (DH frame index, link frame in that
# DH frame). They are rigid with the DH frame at the far end of the same link: DH frame 2 is
# the lower arm frame moved by Tx(L2) Rx(pi/2) (the elbow joint origin in the URDF), frame 3 the
# forearm frame moved by Tx(L3), frame 4-I the wrist frame moved by Tx(L4).
_ELBOW_ORIGIN = _translation_x(L2) @ np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
_LINK_OFFSETS: dict[str, tuple[int, NDArray[np.float64]]] = {
    **{name: (frame, np.eye(4)) for name, frame in LINK_DH_FRAMES.items()},
    "lower_arm_link": (2, np.linalg.inv(_ELBOW_ORIGIN)),
    "forearm_link": (3, _translation_x(-L3)),
    "wrist_link": (4, _translation_x(-L4)),
}


def link_dh_frame_map() -> dict[str, int]:
    """URDF links whose frames coincide with a DH frame.

    Returns
    -------
    mapping : dict of str to int
        URDF link name -> index into :data:`DH_FRAME_NAMES` (and into axis 1 of
        :func:`forward_kinematics`). A fresh copy of :data:`LINK_DH_FRAMES`.
    """
    return dict(LINK_DH_FRAMES)


def link_frames(q: ArrayLike, links: tuple[str, ...] = ROBOT_LINK_NAMES) -> NDArray[np.float64]:
    """World poses of URDF link frames, computed from the DH forward kinematics.

    Besides the links of :data:`LINK_DH_FRAMES`, this covers the arm links whose frame lies on
    their joint axis (lower arm, forearm, wrist), each a constant offset from a DH frame.

    Parameters
    ----------
    q : array_like, shape (n, 7) or (7,)
        Configurations ordered as :data:`JOINT_NAMES`.
    links : tuple of str, length L
        URDF link names; defaults to the geometry links :data:`ROBOT_LINK_NAMES`.

    Returns
    -------
    frames : ndarray, shape (n, L, 4, 4)
        The URDF link frames (joint frames, as pybullet's ``worldLinkFramePosition``), world
        coordinates.

    Raises
    ------
    ConfigurationError
        For an unknown link name or a bad configuration array.
    """
    unknown = [name for name in links if name not in _LINK_OFFSETS]
    if unknown:
        raise ConfigurationError(f"no DH-based pose for the links {unknown}; known: {sorted(_LINK_OFFSETS)}")
    dh = forward_kinematics(q)
    index = [_LINK_OFFSETS[name][0] for name in links]
    offsets = np.stack([_LINK_OFFSETS[name][1] for name in links])
    return dh[:, index] @ offsets[None]


def configuration_bounds(
    floor_bounds: tuple[float, float, float, float],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Lower and upper limit of every coordinate of q on a floor.

    Parameters
    ----------
    floor_bounds : (xmin, xmax, ymin, ymax)
        Where the base may stand, metres (usually ``World.bounds``).

    Returns
    -------
    low, high : ndarray, shape (7,) each
        The floor for base_x and base_y, [-pi, pi] for the continuous joints (which wrap,
        see :func:`wrap_angle`), :data:`ARM_JOINT_LIMITS` for the arm.

    Raises
    ------
    ConfigurationError
        If ``floor_bounds`` is not four finite numbers with xmin < xmax and ymin < ymax.
    """
    try:
        xmin, xmax, ymin, ymax = (float(v) for v in floor_bounds)
    except (TypeError, ValueError):
        raise ConfigurationError(f"floor_bounds must be four numbers (xmin, xmax, ymin, ymax), got "
                                 f"{floor_bounds!r}") from None
    if not all(math.isfinite(v) for v in (xmin, xmax, ymin, ymax)) or xmin >= xmax or ymin >= ymax:
        raise ConfigurationError(f"floor_bounds must be finite with xmin < xmax and ymin < ymax, "
                                 f"got {floor_bounds!r}")
    low = np.empty(STATE_DIMENSION)
    high = np.empty(STATE_DIMENSION)
    low[:2], high[:2] = (xmin, ymin), (xmax, ymax)
    low[list(CONTINUOUS_JOINT_INDICES)], high[list(CONTINUOUS_JOINT_INDICES)] = -math.pi, math.pi
    low[list(ARM_JOINT_INDICES)], high[list(ARM_JOINT_INDICES)] = ARM_JOINT_LIMITS[:, 0], ARM_JOINT_LIMITS[:, 1]
    return low, high


def wrap_angle(angle: float | ArrayLike) -> float | NDArray[np.float64]:
    """Map angles into [-pi, pi); a float in gives a float out, an array an array."""
    wrapped = (np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi
    return float(wrapped) if wrapped.ndim == 0 else wrapped


def validate_configuration(q: ArrayLike, tol: float = 1e-9) -> NDArray[np.float64]:
    """Check configurations against the robot's joint limits.

    Parameters
    ----------
    q : array_like, shape (7,) or (n, 7)
        Configurations ordered as :data:`JOINT_NAMES`.
    tol : float
        Slack in radians (metres for the base) beyond a limit that is still accepted, so that a
        state that an interpolation put on a limit up to round-off passes.

    Returns
    -------
    q : ndarray, shape as given
        The configurations as float64.

    Raises
    ------
    ConfigurationError
        For a wrong shape, a NaN or infinite joint value, an arm joint (shoulder, elbow,
        wrist_pitch) outside :data:`ARM_JOINT_LIMITS`, or a base position beyond the URDF's
        +-:data:`PRISMATIC_LIMIT`. The message names the configuration, joint and value.
    """
    arr = np.asarray(q, dtype=float)
    qs = _as_batch(arr)
    nonfinite = np.argwhere(~np.isfinite(qs))
    if len(nonfinite):
        row, col = nonfinite[0]
        raise ConfigurationError(f"configuration {row}: joint {JOINT_NAMES[col]} is {float(qs[row, col])}")
    for column, (low, high) in zip(ARM_JOINT_INDICES, ARM_JOINT_LIMITS):
        values = qs[:, column]
        outside = np.flatnonzero((values < low - tol) | (values > high + tol))
        if len(outside):
            row = outside[0]
            raise ConfigurationError(
                f"configuration {row}: joint {JOINT_NAMES[column]} = {float(values[row])!r} is outside "
                f"its limits [{float(low)!r}, {float(high)!r}]"
            )
    for column in (0, 1):
        values = qs[:, column]
        outside = np.flatnonzero(np.abs(values) > PRISMATIC_LIMIT + tol)
        if len(outside):
            row = outside[0]
            raise ConfigurationError(
                f"configuration {row}: joint {JOINT_NAMES[column]} = {float(values[row])!r} is outside "
                f"the URDF limits [-{PRISMATIC_LIMIT}, {PRISMATIC_LIMIT}]"
            )
    return arr


def urdf_path() -> Path:
    """Path of the packaged robot description ``shrink_sampler/robot/data/mobile_manipulator.urdf``.

    Returns
    -------
    path : pathlib.Path

    Raises
    ------
    RuntimeError
        If the package is not installed as plain files (e.g. imported from a zip), since
        pybullet can only load a URDF from a real file.
    """
    resource = resources.files(__package__ or "shrink_sampler").joinpath("data", "mobile_manipulator.urdf")
    if not isinstance(resource, Path):
        raise RuntimeError(f"the robot URDF is not a plain file ({resource!r}); install the package unzipped")
    return resource


def check_urdf(path: str | Path) -> Path:
    """Check that a file is a URDF of this robot before handing it to pybullet.

    pybullet reports any problem as "Cannot load URDF file.", so this names it instead: the
    file exists and is XML with a ``<robot>`` root, link names are unique, every joint of
    :data:`JOINT_NAMES` exists with the type of :data:`JOINT_TYPES`, joins links that exist
    and has a ``<limit>`` with lower < upper if it is revolute or prismatic, and every link of
    :data:`ROBOT_LINK_NAMES` exists and has collision geometry.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    path : pathlib.Path
        The path, for chaining.

    Raises
    ------
    ConfigurationError or FileFormatError
        Naming the file and the first problem found.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigurationError(f"robot URDF {path} does not exist or is not a file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as error:
        raise FileFormatError(f"robot URDF {path} is not well-formed XML: {error}") from None
    if root.tag != "robot":
        raise FileFormatError(f"robot URDF {path}: root element is <{root.tag}>, expected <robot>")

    link_names = [link.get("name") for link in root.findall("link")]
    if None in link_names:
        raise FileFormatError(f"robot URDF {path}: a <link> has no name")
    duplicates = sorted({name for name in link_names if link_names.count(name) > 1})
    if duplicates:
        raise FileFormatError(f"robot URDF {path}: duplicate link names {duplicates}")
    links = {link.get("name"): link for link in root.findall("link")}
    joints = {joint.get("name"): joint for joint in root.findall("joint")}

    for name in JOINT_NAMES:
        joint = joints.get(name)
        if joint is None:
            raise FileFormatError(f"robot URDF {path}: required joint {name!r} is missing")
        kind = joint.get("type")
        if kind != JOINT_TYPES[name]:
            raise FileFormatError(
                f"robot URDF {path}: joint {name!r} has type {kind!r}, expected {JOINT_TYPES[name]!r}"
            )
        for role in ("parent", "child"):
            element = joint.find(role)
            link = None if element is None else element.get("link")
            if link not in links:
                raise FileFormatError(f"robot URDF {path}: joint {name!r} has {role} link {link!r}, "
                                      f"which is not defined")
        if kind in ("revolute", "prismatic"):
            limit = joint.find("limit")
            try:
                low, high = float(limit.get("lower")), float(limit.get("upper"))  # type: ignore[union-attr,arg-type]
            except (AttributeError, TypeError, ValueError):
                raise FileFormatError(f"robot URDF {path}: joint {name!r} lacks a numeric "
                                      f"<limit lower= upper=>") from None
            if not low < high:
                raise FileFormatError(f"robot URDF {path}: joint {name!r} has limits [{low}, {high}]")

    for name in ROBOT_LINK_NAMES:
        if name not in links:
            raise FileFormatError(f"robot URDF {path}: required link {name!r} is missing")
        if links[name].find("collision/geometry") is None:
            raise FileFormatError(f"robot URDF {path}: link {name!r} has no collision geometry")
    return path


#: Link groups of the collision attribution: the base, the arm links a 6-D carving over
#: (x, y, yaw, shoulder, elbow, wrist pitch) can learn, and the hand (moved by the wrist roll).
LINK_GROUPS: Final[dict[str, str]] = {
    "base_link": "base",
    "lower_arm_link": "arm",
    "forearm_link": "arm",
    "wrist_link": "arm",
    "hand_link": "hand",
}


def link_group(link: str) -> str:
    """``"base"``, ``"arm"`` or ``"hand"``: the group of a link of :data:`ROBOT_LINK_NAMES`."""
    try:
        return LINK_GROUPS[link]
    except KeyError:
        raise ConfigurationError(f"{link!r} is not a robot link with geometry; those are {list(LINK_GROUPS)}") from None
