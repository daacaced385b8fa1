"""Enclosures of the arm's axis points over whole cells, against the DH forward kinematics.

The reference is :func:`forward_kinematics` (the DH chain of 4 x 4 matrices, itself checked
against yourdfpy and pybullet in ``test_robot_model.py``): the closed form of
``cell_kinematics`` must reproduce its frame origins, and every configuration drawn in a cell
(corners included, any wrist roll) must lie inside the enclosures.
"""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.robot.cell_kinematics import (
    ARM_AXIS_LINKS,
    AXIS_POINTS,
    CELL_DIMENSION,
    AxisPoints,
    axis_point_positions,
    cell_point_bounds,
)
from shrink_sampler.robot.model import ARM_JOINT_LIMITS, forward_kinematics, link_frames

# DH frame whose origin starts each arm link's axis (the next frame's origin ends it).
FIRST_FRAME = {"lower_arm_link": 1, "forearm_link": 2, "wrist_link": 3}


def reference_points(q: np.ndarray, points: AxisPoints = AXIS_POINTS) -> np.ndarray:
    """World positions (n, m, 3) of the axis points, from the DH frames' origins."""
    origins = forward_kinematics(q)[:, :, :3, 3]
    first = np.array([FIRST_FRAME[link] for link in points.links])
    start, end = origins[:, first], origins[:, first + 1]
    return start + points.t[None, :, None] * (end - start)


def to_box_frame(p: np.ndarray, center: np.ndarray, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    rotation_t = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return (p - center) @ rotation_t.T


def random_cells(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Cells of very different sizes, from slivers to the whole range of the arm joints."""
    low = np.r_[-5.0, -3.0, -np.pi, ARM_JOINT_LIMITS[:, 0]]
    high = np.r_[5.0, 3.0, np.pi, ARM_JOINT_LIMITS[:, 1]]
    center = rng.uniform(low, high, (n, CELL_DIMENSION))
    scale = rng.choice([1e-4, 0.01, 0.05, 0.2, 1.0], size=(n, 1)) * rng.uniform(0.1, 1.0, (n, CELL_DIMENSION))
    half = scale * (high - low) / 2
    return np.clip(center - half, low, high), np.clip(center + half, low, high)


def test_axis_points_lie_on_the_link_axes_of_the_urdf_frames():
    rng = np.random.default_rng(1)
    q = rng.uniform(-1.5, 1.5, (50, 7))
    frames = link_frames(q, tuple(name for name, _ in ARM_AXIS_LINKS))
    points = reference_points(q)
    for k, (link, length) in enumerate(ARM_AXIS_LINKS):
        on = np.array(AXIS_POINTS.links) == link
        origin, axis = frames[:, k, :3, 3], frames[:, k, :3, 0]  # link frames have x along the link
        expected = origin[:, None, :] + AXIS_POINTS.t[on][None, :, None] * length * axis[:, None, :]
        np.testing.assert_allclose(points[:, on], expected, atol=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.6])
def test_cell_centres_match_the_forward_kinematics(yaw):
    rng = np.random.default_rng(2)
    lo, hi = random_cells(rng, 200)
    center, _ = cell_point_bounds(lo, hi, np.array([0.3, -1.2, 1.0]), yaw)
    mid = np.zeros((200, 7))
    mid[:, :6] = 0.5 * (lo + hi)
    expected = to_box_frame(reference_points(mid), np.array([0.3, -1.2, 1.0]), yaw)
    np.testing.assert_allclose(center.transpose(2, 1, 0), expected, atol=1e-12)


def test_every_configuration_of_a_cell_lies_inside_the_enclosures():
    rng = np.random.default_rng(3)
    n_cells, per_cell = 400, 300
    lo, hi = random_cells(rng, n_cells)
    box_centers = np.c_[rng.uniform(-4, 4, (n_cells, 2)), rng.uniform(0.5, 1.9, n_cells)]
    box_yaws = rng.uniform(-np.pi, np.pi, n_cells)
    center, radius = cell_point_bounds(lo, hi, box_centers, box_yaws)
    corners = ((np.arange(64)[:, None] >> np.arange(6)) & 1).astype(float)
    worst = -np.inf
    for i in range(n_cells):
        q = np.empty((per_cell + 64, 7))
        q[:per_cell, :6] = rng.uniform(lo[i], hi[i], (per_cell, 6))
        q[per_cell:, :6] = lo[i] + corners * (hi[i] - lo[i])
        q[:, 6] = rng.uniform(-np.pi, np.pi, len(q))  # the wrist roll moves none of these points
        p = to_box_frame(reference_points(q), box_centers[i], box_yaws[i])  # (k, m, 3)
        excess = np.abs(p - center[:, :, i].T[None]) - radius[:, :, i].T[None]
        worst = max(worst, float(excess.max()))
    assert worst <= 0.0, f"a point left its enclosure by {worst} m"


def test_enclosures_of_small_cells_are_tight():
    # Soundness alone would let the radius be huge; small cells must give small radii, or no
    # certificate would ever pass. A cell 1 mrad / 1 mm wide moves no point by more than ~5 mm.
    rng = np.random.default_rng(4)
    mid = rng.uniform(-1.0, 1.0, (100, 6))
    _, radius = cell_point_bounds(mid - 5e-4, mid + 5e-4, np.zeros(3), 0.0)
    assert radius.max() < 5e-3


def test_lower_arm_points_do_not_depend_on_elbow_or_wrist():
    lower = AXIS_POINTS.of_links("lower_arm_link")
    lo = np.array([[0.0, 0.0, 0.2, 0.3, -np.pi / 2, -np.pi / 2]])
    hi = np.array([[0.0, 0.0, 0.2, 0.3, np.pi / 2, np.pi / 2]])
    _, radius = cell_point_bounds(lo, hi, np.zeros(3), 0.0, lower)
    assert radius.max() < 1e-8  # only the slack: elbow and wrist pitch move nothing of it


def test_axis_points_spacing():
    points = AxisPoints.spaced(0.1)
    for link, length in ARM_AXIS_LINKS:
        t = points.t[np.array(points.links) == link]
        assert t[0] == 0.0 and t[-1] == 1.0 and np.diff(t).max() * length <= 0.1 + 1e-12
    assert AXIS_POINTS.of_links("wrist_link").links == ("wrist_link",) * 3
    with pytest.raises(ValueError, match="spacing"):
        AxisPoints.spaced(0.0)
    with pytest.raises(ValueError, match="no points"):
        AXIS_POINTS.of_links("hand_link")


def test_axis_point_positions_are_the_dh_frames_points():
    q = np.random.default_rng(7).uniform(-3.0, 3.0, (200, 7))
    for points in (AXIS_POINTS, AxisPoints.spaced(0.01)):
        np.testing.assert_allclose(axis_point_positions(q, points), reference_points(q, points), atol=1e-12)
