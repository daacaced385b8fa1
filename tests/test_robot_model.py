"""Tests of the robot model: DH forward kinematics, the packaged URDF, yourdfpy and pybullet.

The three descriptions of the robot (numpy DH kinematics, yourdfpy's reading of the URDF and
pybullet's) must agree to 1e-6 m in position and 1e-6 in rotation matrix entries on random
configurations inside the joint limits.
"""

from __future__ import annotations

import ast
import inspect
import math
import re
from pathlib import Path

import numpy as np
import pybullet
import pytest
import yourdfpy
from pybullet_utils import bullet_client

from shrink_sampler.robot import model as rm

N_RANDOM = 200
POS_TOL = 1e-6
ROT_TOL = 1e-6
# pybullet pads a link's AABB by its shape's collision margin: measured 0 for the hand box and
# 0.003 m for the base cylinder in pybullet 3.2.7. Accept up to this much above the true top.
AABB_MARGIN_TOL = 0.005


def random_configurations(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 7) configurations: base on the default 10 x 6 m floor, joints inside their limits."""
    q = np.empty((n, 7))
    q[:, 0] = rng.uniform(-5.0, 5.0, n)
    q[:, 1] = rng.uniform(-3.0, 3.0, n)
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)
    low, high = rm.ARM_JOINT_LIMITS[:, 0], rm.ARM_JOINT_LIMITS[:, 1]
    q[:, 3:6] = rng.uniform(low, high, (n, 3))
    q[:, 6] = rng.uniform(-np.pi, np.pi, n)
    return q


@pytest.fixture(scope="module")
def configurations() -> np.ndarray:
    q = random_configurations(np.random.default_rng(20261213), N_RANDOM)
    # The corners of the arm's limits are where a sign error would show most.
    corners = np.zeros((4, 7))
    corners[:, 3:6] = [[np.pi / 2] * 3, [-np.pi / 2] * 3, [np.pi / 2, -np.pi / 2, np.pi / 2],
                       [-np.pi / 2, np.pi / 2, -np.pi / 2]]
    return np.vstack([q, corners])


@pytest.fixture(scope="module")
def bullet():
    """Own DIRECT client with the robot loaded; yields (client, body, link index by name)."""
    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    body = client.loadURDF(str(rm.urdf_path()), useFixedBase=True)
    index = {client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))}
    index[client.getBodyInfo(body)[0].decode()] = -1
    yield client, body, index
    client.disconnect()


@pytest.fixture(scope="module")
def urdf() -> yourdfpy.URDF:
    return yourdfpy.URDF.load(str(rm.urdf_path()), build_scene_graph=True, load_meshes=False)


def set_bullet_configuration(client, body, q: np.ndarray) -> None:
    for j, value in enumerate(q):  # movable joints are pybullet joints 0..6 (tested below)
        client.resetJointState(body, j, float(value))


def bullet_link_frame(client, body, link: int) -> np.ndarray:
    state = client.getLinkState(body, link, computeForwardKinematics=True)
    frame = np.eye(4)
    frame[:3, :3] = np.reshape(client.getMatrixFromQuaternion(state[5]), (3, 3))
    frame[:3, 3] = state[4]
    return frame


def assert_frames_close(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    pos = np.max(np.abs(actual[..., :3, 3] - expected[..., :3, 3]))
    rot = np.max(np.abs(actual[..., :3, :3] - expected[..., :3, :3]))
    assert pos < POS_TOL, f"{what}: position differs by {pos:.3g} m"
    assert rot < ROT_TOL, f"{what}: rotation differs by {rot:.3g}"


# --- constants and the zero pose --------------------------------------------------------------


def test_dimensions_add_up():
    assert rm.L4 + rm.L5 == pytest.approx(0.175)
    assert rm.L0 + rm.BASE_HEIGHT / 2 == pytest.approx(0.5)
    tip = rm.L0 + rm.L1 + rm.L2 + rm.L3 + rm.L4 + rm.L5 + rm.HAND_SIZE[2] / 2
    assert tip == pytest.approx(rm.ROBOT_HEIGHT) == pytest.approx(1.5)
    assert tip - (rm.L0 + rm.L1) == pytest.approx(rm.ARM_REACH) == pytest.approx(0.975)
    assert rm.ARM_JOINT_LIMITS.shape == (3, 2)
    np.testing.assert_allclose(rm.ARM_JOINT_LIMITS, [[-np.pi / 2, np.pi / 2]] * 3)
    assert [rm.JOINT_NAMES[i] for i in rm.ARM_JOINT_INDICES] == list(rm.ARM_JOINT_NAMES)
    assert [rm.JOINT_NAMES[i] for i in rm.CONTINUOUS_JOINT_INDICES] == list(rm.CONTINUOUS_JOINTS)


def test_zero_pose_frames():
    frames = rm.forward_kinematics(np.zeros(7))
    assert frames.shape == (1, rm.N_DH_FRAMES, 4, 4) == (1, 7, 4, 4)
    heights = [0.25, 0.525, 1.025, 1.275, 1.4, 1.4, 1.45]
    np.testing.assert_allclose(frames[0, :, :3, 3], [[0, 0, h] for h in heights], atol=1e-12)
    # Standing upright: frame 2 and 3 x axes point up (the links lie along DH x), frame 5's z
    # (the wrist roll axis) points up.
    for k in (2, 3, 4):
        np.testing.assert_allclose(frames[0, k, :3, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(frames[0, 6, :3, 2], [0, 0, 1], atol=1e-12)
    tip = frames[0, 6] @ [0, 0, rm.HAND_SIZE[2] / 2, 1]
    assert tip[2] == pytest.approx(1.5, abs=1e-12)
    assert tip[2] - frames[0, 1, 2, 3] == pytest.approx(0.975, abs=1e-12)
    # The wrist pitch joint is at frame 3; the hand centre is L4 + L5 = 0.175 beyond it.
    assert frames[0, 6, 2, 3] - frames[0, 3, 2, 3] == pytest.approx(0.175, abs=1e-12)


def test_base_frame_is_pure_translation():
    q = np.array([1.5, -2.0, 2.3, 0.4, -0.3, 0.2, 1.0])
    base = rm.forward_kinematics(q)[0, 0]
    np.testing.assert_allclose(base[:3, :3], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(base[:3, 3], [1.5, -2.0, rm.L0])


def test_yaw_turns_about_vertical_and_keeps_the_shoulder_on_the_base_axis():
    q = np.zeros((2, 7))
    q[:, 3] = 0.7  # shoulder tilted, so the arm's direction shows the yaw
    q[1, 2] = 0.9
    frames = rm.forward_kinematics(q)
    c, s = math.cos(0.9), math.sin(0.9)
    yaw = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    for k in range(1, rm.N_DH_FRAMES):
        np.testing.assert_allclose(frames[1, k, :3, 3], yaw @ frames[0, k, :3, 3], atol=1e-12)
    np.testing.assert_allclose(frames[:, 1, :3, 3], [[0, 0, 0.525]] * 2, atol=1e-12)


# --- forward_kinematics API -------------------------------------------------------------------


def test_forward_kinematics_batch_matches_single(configurations):
    batch = rm.forward_kinematics(configurations)
    assert batch.shape == (len(configurations), 7, 4, 4)
    for i in (0, 17, len(configurations) - 1):
        np.testing.assert_array_equal(batch[i], rm.forward_kinematics(configurations[i])[0])
    rotations = batch[..., :3, :3]
    eye = np.broadcast_to(np.eye(3), rotations.shape)
    np.testing.assert_allclose(np.swapaxes(rotations, -1, -2) @ rotations, eye, atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-12)
    np.testing.assert_array_equal(batch[..., 3, :], np.broadcast_to([0, 0, 0, 1], batch[..., 3, :].shape))


def test_forward_kinematics_is_vectorised():
    source = inspect.getsource(rm.forward_kinematics)
    # The only loop runs over the six DH rows.
    assert source.count("for ") == 1 and "zip(DH_TABLE, DH_JOINT_INDEX)" in source
    assert rm.forward_kinematics(np.zeros((0, 7))).shape == (0, 7, 4, 4)


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((3, 8)), np.zeros((2, 3, 7)), np.zeros(())])
def test_forward_kinematics_rejects_bad_shapes(bad):
    with pytest.raises(ValueError, match="shape"):
        rm.forward_kinematics(bad)


def test_forward_kinematics_rejects_nan():
    q = np.zeros((3, 7))
    q[2, 4] = np.nan
    with pytest.raises(ValueError, match="configuration 2 has non-finite elbow"):
        rm.forward_kinematics(q)


# --- URDF against the DH model ----------------------------------------------------------------


def test_urdf_path_is_packaged_file():
    path = rm.urdf_path()
    assert isinstance(path, Path) and path.is_file()
    assert path.name == "mobile_manipulator.urdf" and path.parent.name == "data"
    assert path.parent.parent == Path(rm.__file__).parent


def test_module_imports_no_heavy_dependency():
    tree = ast.parse(Path(rm.__file__).read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.Import):
            top.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            top.add(node.module.split(".")[0])
    assert not top & {"pybullet", "pybullet_utils", "ompl", "yourdfpy", "trimesh"}, top


def test_yourdfpy_loads_with_the_expected_structure(urdf):
    assert urdf.base_link == "world"
    assert tuple(urdf.actuated_joint_names) == rm.JOINT_NAMES
    assert set(urdf.link_map) == set(rm.URDF_LINK_NAMES)
    for name in rm.JOINT_NAMES:
        assert urdf.joint_map[name].type == rm.JOINT_TYPES[name]
    for name in rm.ARM_JOINT_NAMES:
        limit = urdf.joint_map[name].limit
        assert (limit.lower, limit.upper) == pytest.approx((-np.pi / 2, np.pi / 2), abs=1e-15)
    for name in ("base_x", "base_y"):
        limit = urdf.joint_map[name].limit
        assert (limit.lower, limit.upper) == (-rm.PRISMATIC_LIMIT, rm.PRISMATIC_LIMIT)
    with_collision = tuple(n for n in rm.URDF_LINK_NAMES if urdf.link_map[n].collisions)
    with_visual = tuple(n for n in rm.URDF_LINK_NAMES if urdf.link_map[n].visuals)
    assert with_collision == with_visual == rm.ROBOT_LINK_NAMES


def test_fk_matches_yourdfpy(urdf, configurations):
    dh = rm.forward_kinematics(configurations)
    geometry = rm.link_frames(configurations)
    for q, frames, links in zip(configurations, dh, geometry):
        urdf.update_cfg(q)
        for name, k in rm.link_dh_frame_map().items():
            assert_frames_close(urdf.get_transform(name), frames[k], f"{name} vs DH {rm.DH_FRAME_NAMES[k]} at {q}")
        for name, frame in zip(rm.ROBOT_LINK_NAMES, links):
            assert_frames_close(urdf.get_transform(name), frame, f"{name} at {q}")


def test_fk_matches_pybullet(bullet, configurations):
    client, body, index = bullet
    dh = rm.forward_kinematics(configurations)
    geometry = rm.link_frames(configurations)
    for q, frames, links in zip(configurations, dh, geometry):
        set_bullet_configuration(client, body, q)
        for name, k in rm.link_dh_frame_map().items():
            got = bullet_link_frame(client, body, index[name])
            assert_frames_close(got, frames[k], f"{name} vs DH {rm.DH_FRAME_NAMES[k]} at {q}")
        for name, frame in zip(rm.ROBOT_LINK_NAMES, links):
            assert_frames_close(bullet_link_frame(client, body, index[name]), frame, f"{name} at {q}")


def test_pybullet_joint_and_link_order(bullet):
    client, body, _ = bullet
    infos = [client.getJointInfo(body, j) for j in range(client.getNumJoints(body))]
    movable = [(info[0], info[1].decode()) for info in infos if info[2] != pybullet.JOINT_FIXED]
    assert movable == list(enumerate(rm.JOINT_NAMES))
    assert client.getBodyInfo(body)[0].decode() == rm.URDF_LINK_NAMES[0]
    assert tuple(info[12].decode() for info in infos) == rm.URDF_LINK_NAMES[1:]
    for j in rm.ARM_JOINT_INDICES:
        assert (infos[j][8], infos[j][9]) == pytest.approx((-np.pi / 2, np.pi / 2), abs=1e-12)
    for j in (0, 1):
        assert infos[j][2] == pybullet.JOINT_PRISMATIC
        assert (infos[j][8], infos[j][9]) == (-rm.PRISMATIC_LIMIT, rm.PRISMATIC_LIMIT)


def test_adjacent_pairs_are_the_geometry_links_joined_by_one_joint(bullet):
    client, body, index = bullet
    name_of = {i: n for n, i in index.items()}
    parent = {j: client.getJointInfo(body, j)[16] for j in range(client.getNumJoints(body))}
    geometry = {j for j in name_of if client.getCollisionShapeData(body, j)}
    assert {name_of[j] for j in geometry} == set(rm.ROBOT_LINK_NAMES)
    pairs = set()
    for link in geometry:
        up = parent.get(link, -1)
        while up != -1 and up not in geometry:  # skip dummy links, as a self-collision filter must
            up = parent.get(up, -1)
        if up in geometry:
            pairs.add((name_of[up], name_of[link]))
    assert pairs == set(rm.ADJACENT_LINK_PAIRS)


def test_zero_pose_heights_in_pybullet(bullet):
    client, body, index = bullet
    set_bullet_configuration(client, body, np.zeros(7))
    hand_top = client.getAABB(body, index["hand_link"])[1][2]
    base_top = client.getAABB(body, index["base_link"])[1][2]
    assert 1.5 - 1e-9 <= hand_top <= 1.5 + AABB_MARGIN_TOL
    assert 0.5 - 1e-9 <= base_top <= 0.5 + AABB_MARGIN_TOL
    base_low = client.getAABB(body, index["base_link"])[0]
    assert -AABB_MARGIN_TOL <= base_low[2] <= 1e-9  # standing on the floor
    # Moving the base moves the AABB with it, and the arm's height does not depend on yaw.
    set_bullet_configuration(client, body, [2.0, -1.0, 1.2, 0, 0, 0, 0.5])
    lo, hi = client.getAABB(body, index["hand_link"])
    assert hi[2] == pytest.approx(hand_top, abs=1e-9)
    assert 0.5 * (lo[0] + hi[0]) == pytest.approx(2.0, abs=1e-9)
    assert 0.5 * (lo[1] + hi[1]) == pytest.approx(-1.0, abs=1e-9)


def test_zero_pose_heights_from_urdf_geometry(urdf):
    urdf.update_cfg(np.zeros(7))
    base = urdf.link_map["base_link"].collisions[0]
    base_pose = urdf.get_transform("base_link") @ base.origin
    # A URDF cylinder is along its own z: it must stand vertically with its top at 0.5.
    np.testing.assert_allclose(np.abs(base_pose[:3, 2]), [0, 0, 1], atol=1e-12)
    assert base.geometry.cylinder.radius == rm.BASE_RADIUS
    assert base.geometry.cylinder.length == rm.BASE_HEIGHT
    assert base_pose[2, 3] + base.geometry.cylinder.length / 2 == pytest.approx(0.5, abs=1e-12)
    hand = urdf.link_map["hand_link"].collisions[0]
    assert tuple(hand.geometry.box.size) == rm.HAND_SIZE
    hand_pose = urdf.get_transform("hand_link") @ hand.origin
    assert (hand_pose @ [0, 0, hand.geometry.box.size[2] / 2, 1])[2] == pytest.approx(1.5, abs=1e-12)
    for name, length in (("lower_arm_link", rm.L2), ("forearm_link", rm.L3), ("wrist_link", rm.L4)):
        cylinder = urdf.link_map[name].collisions[0].geometry.cylinder
        assert (cylinder.radius, cylinder.length) == (rm.ARM_RADIUS, length)


def test_colours_and_masses(bullet):
    client, body, index = bullet
    colour = {}
    for shape in client.getVisualShapeData(body):
        colour[shape[1]] = tuple(round(c, 3) for c in shape[7])
    base, arm, hand = (colour[index[n]] for n in ("base_link", "lower_arm_link", "hand_link"))
    assert len({base, arm, hand}) == 3
    assert colour[index["forearm_link"]] == colour[index["wrist_link"]] == arm
    for name in rm.URDF_LINK_NAMES:
        mass = client.getDynamicsInfo(body, index[name])[0]
        if name in rm.ROBOT_LINK_NAMES:
            assert 0.1 <= mass <= 50.0, name
        elif name == "world":
            assert mass == 0.0  # pybullet makes a fixed base static whatever the URDF says
        else:
            assert 0.0 < mass <= 0.01, name  # dummy and frame links are massless-ish


# --- link_frames and the DH map ---------------------------------------------------------------


def test_link_dh_frame_map():
    mapping = rm.link_dh_frame_map()
    assert sorted(mapping.values()) == list(range(rm.N_DH_FRAMES))
    assert set(mapping) <= set(rm.URDF_LINK_NAMES)
    mapping["hand_link"] = 0
    assert rm.link_dh_frame_map()["hand_link"] == 6  # a copy: callers cannot corrupt it


def test_link_frames_api():
    q = np.zeros((2, 7))
    frames = rm.link_frames(q)
    assert frames.shape == (2, len(rm.ROBOT_LINK_NAMES), 4, 4)
    np.testing.assert_allclose(frames[0, :, 2, 3], [0.525, 0.525, 1.025, 1.275, 1.45], atol=1e-12)
    assert rm.link_frames(q[0], ("hand_link",)).shape == (1, 1, 4, 4)
    with pytest.raises(ValueError, match="base_x_link"):
        rm.link_frames(q, ("base_x_link",))


# --- validate_configuration -------------------------------------------------------------------


def test_validate_accepts_limits_and_returns_array(configurations):
    out = rm.validate_configuration(configurations)
    assert out.shape == configurations.shape and out.dtype == np.float64
    q = [0, 0, 10.0, np.pi / 2, -np.pi / 2, np.pi / 2 + 1e-12, -25.0]  # continuous joints: any
    assert rm.validate_configuration(q).shape == (7,)


@pytest.mark.parametrize("joint", range(7))
def test_validate_names_nan_joint(joint):
    q = np.zeros((2, 7))
    q[1, joint] = np.nan
    with pytest.raises(ValueError, match=rf"configuration 1: joint {rm.JOINT_NAMES[joint]} is nan"):
        rm.validate_configuration(q)


@pytest.mark.parametrize("joint, value", [(3, 1.6), (4, -2.0), (5, 1.5708), (0, 50.5), (1, -51.0)])
def test_validate_names_out_of_limit_joint(joint, value):
    q = np.zeros(7)
    q[joint] = value
    with pytest.raises(ValueError, match=rf"joint {rm.JOINT_NAMES[joint]} = {value!r} is outside"):
        rm.validate_configuration(q)


def test_validate_rejects_bad_shape():
    with pytest.raises(ValueError, match="shape"):
        rm.validate_configuration(np.zeros(5))


# --- configuration bounds and angle wrapping --------------------------------------------------


def test_state_dimension_and_continuous_joints_are_the_urdfs(urdf):
    assert rm.STATE_DIMENSION == len(urdf.actuated_joint_names) == 7
    continuous = [i for i, name in enumerate(urdf.actuated_joint_names) if urdf.joint_map[name].type == "continuous"]
    assert tuple(continuous) == rm.CONTINUOUS_JOINT_INDICES


def test_configuration_bounds_are_the_floor_the_angles_and_the_urdf_limits(urdf):
    low, high = rm.configuration_bounds((-5.0, 4.0, -3.0, 2.5))
    assert low.shape == high.shape == (rm.STATE_DIMENSION,)
    for index, name in enumerate(rm.JOINT_NAMES):
        joint = urdf.joint_map[name]
        if name in ("base_x", "base_y"):
            continue
        if joint.type == "continuous":
            assert (low[index], high[index]) == (-math.pi, math.pi), name
        else:
            assert (low[index], high[index]) == pytest.approx((joint.limit.lower, joint.limit.upper), abs=1e-15)
    assert (low[0], high[0], low[1], high[1]) == (-5.0, 4.0, -3.0, 2.5)
    # Every configuration inside the bounds is accepted by the robot's own limit check.
    rng = np.random.default_rng(4)
    rm.validate_configuration(rng.uniform(low, high, (500, rm.STATE_DIMENSION)))


@pytest.mark.parametrize("floor", [(1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 2.0, 2.0), (0.0, 1.0, 0.0), (0.0, np.inf, 0.0, 1.0),
                                   "abcd", None])
def test_configuration_bounds_name_a_bad_floor(floor):
    with pytest.raises(ValueError, match="floor_bounds"):
        rm.configuration_bounds(floor)


def test_wrap_angle_lands_in_minus_pi_to_pi_on_the_same_angle():
    angles = np.random.default_rng(5).uniform(-50.0, 50.0, 10_000)
    wrapped = rm.wrap_angle(angles)
    assert wrapped.shape == angles.shape
    assert np.all((wrapped >= -math.pi) & (wrapped < math.pi))
    turns = (angles - wrapped) / (2.0 * math.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-12)
    assert rm.wrap_angle(math.pi) == -math.pi and rm.wrap_angle(-math.pi) == -math.pi
    assert isinstance(rm.wrap_angle(7.0), float) and rm.wrap_angle(7.0) == pytest.approx(7.0 - 2.0 * math.pi)


# --- check_urdf -------------------------------------------------------------------------------


def test_check_urdf_accepts_packaged_file():
    assert rm.check_urdf(rm.urdf_path()) == rm.urdf_path()


def _write_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = rm.urdf_path().read_text()
    assert old in text
    path = tmp_path / "robot.urdf"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, message", [
    ('<joint name="elbow"', '<joint name="knee"', "required joint 'elbow' is missing"),
    ('name="wrist_roll" type="continuous"', 'name="wrist_roll" type="fixed"',
     "joint 'wrist_roll' has type 'fixed', expected 'continuous'"),
    ('<child link="hand_link"/>', '<child link="paw_link"/>',
     "joint 'wrist_roll' has child link 'paw_link', which is not defined"),
    ('<limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="100"',
     '<limit effort="100"', "joint 'shoulder' lacks a numeric <limit"),
    ('<robot name="mobile_manipulator">', '<robot name="mobile_manipulator"',
     "not well-formed XML"),
])
def test_check_urdf_names_the_problem(tmp_path, old, new, message):
    path = _write_variant(tmp_path, old, new)
    with pytest.raises(ValueError, match=re.escape(message)):
        rm.check_urdf(path)


def test_check_urdf_missing_collision_and_file(tmp_path):
    text = rm.urdf_path().read_text()
    start = text.index("    <collision>", text.index('<link name="forearm_link">'))
    end = text.index("</collision>", start) + len("</collision>")
    path = tmp_path / "no_collision.urdf"
    path.write_text(text[:start] + text[end:])
    with pytest.raises(ValueError, match="link 'forearm_link' has no collision geometry"):
        rm.check_urdf(path)
    with pytest.raises(ValueError, match="does not exist"):
        rm.check_urdf(tmp_path / "absent.urdf")
    not_robot = tmp_path / "not_robot.urdf"
    not_robot.write_text("<model/>")
    with pytest.raises(ValueError, match="expected <robot>"):
        rm.check_urdf(not_robot)


def test_broken_urdf_is_what_pybullet_cannot_explain(tmp_path):
    """Why check_urdf exists: pybullet's error for a broken file names no cause."""
    path = _write_variant(tmp_path, "</robot>", "")
    with pytest.raises(ValueError, match="not well-formed XML"):
        rm.check_urdf(path)
    client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
    try:
        with pytest.raises(pybullet.error):
            client.loadURDF(str(path), useFixedBase=True)
    finally:
        client.disconnect()
