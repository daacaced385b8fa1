"""KinematicChain against pybullet: forward kinematics, and lever arms bounding how pybullet's hulls move.

The references are independent of the chain: pybullet's own link frames and its own convex-hull
vertices (``getMeshData``), placed with pybullet's inertial and collision frames.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest

from shrink_sampler.carving.penetration_certificate import motion_bound
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.collision.scene_building import connect_client, load_robot, pybullet_data_path
from shrink_sampler.robot.kinematic_chain import ChainJoint, KinematicChain, LinkGeometry
from shrink_sampler.robot.model import JOINT_NAMES, urdf_path

IIWA = "kuka_iiwa/model.urdf"
IIWA_JOINTS = tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
PANDA = "franka_panda/panda.urdf"
PANDA_JOINTS = tuple(f"panda_joint{i}" for i in range(1, 8))


@pytest.fixture(scope="module")
def client():
    c = connect_client()
    yield c
    c.disconnect()


def _pybullet_link_frames(client, body: int) -> dict[str, np.ndarray]:
    """World frame of every URDF link, from pybullet (the root's from its base and inertial frame)."""
    frames = {}
    position, orientation = client.getBasePositionAndOrientation(body)
    inertial = client.getDynamicsInfo(body, -1)[3:5]
    root = client.multiplyTransforms(position, orientation, *client.invertTransform(*inertial))
    frames[client.getBodyInfo(body)[0].decode()] = _matrix(*root)
    for j in range(client.getNumJoints(body)):
        state = client.getLinkState(body, j, computeForwardKinematics=True)
        frames[client.getJointInfo(body, j)[12].decode()] = _matrix(state[4], state[5])
    return frames


def _matrix(position, orientation) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    m[:3, 3] = position
    return m


def _set_joints(client, body: int, names, q) -> None:
    index = {client.getJointInfo(body, j)[1].decode(): j for j in range(client.getNumJoints(body))}
    for name, value in zip(names, q):
        client.resetJointState(body, index[name], float(value))


@pytest.mark.parametrize("urdf, joints", [(IIWA, IIWA_JOINTS), (PANDA, PANDA_JOINTS), ("rooms", JOINT_NAMES)])
def test_forward_kinematics_matches_pybullet(client, urdf, joints):
    path = urdf_path() if urdf == "rooms" else pybullet_data_path() / urdf
    chain = KinematicChain.from_urdf(path, joints)
    body = client.loadURDF(str(path), useFixedBase=True)
    rng = np.random.default_rng(3)
    low = np.where(np.isfinite(chain.lower), chain.lower, -math.pi).clip(-3, None)
    high = np.where(np.isfinite(chain.upper), chain.upper, math.pi).clip(None, 3)
    try:
        for q in rng.uniform(low, high, size=(20, chain.dimension)):
            _set_joints(client, body, joints, q)
            expected = _pybullet_link_frames(client, body)
            frames = chain.link_frames(q)
            for name, frame in expected.items():
                np.testing.assert_allclose(frames[name], frame, atol=2e-6, err_msg=name)
    finally:
        client.removeBody(body)


def test_planar_base_from_state_matches_pybullet(client):
    """x, y, yaw set from the state on a base that starts shifted, raised and turned."""
    body = load_robot(client, IIWA, position=(1.0, -2.0, 0.3), yaw=0.7)
    try:
        checker = RobotCollisionChecker(client, body, IIWA_JOINTS[:5], RobotCheckerOptions(planar_base=True,
                                                                                            obstacles=()))
        chain = KinematicChain.from_urdf(pybullet_data_path() / IIWA, IIWA_JOINTS[:5], planar_base=True)
        assert chain.joint_names[:3] == ("planar_base_x", "planar_base_y", "planar_base_yaw")
        rng = np.random.default_rng(4)
        for _ in range(20):
            q = np.concatenate([rng.uniform(-3, 3, 3), rng.uniform(-2, 2, 5)])
            checker.set_configuration(q)
            frames = chain.link_frames(q, base_pose=checker.base_pose)
            for name, frame in _pybullet_link_frames(client, body).items():
                np.testing.assert_allclose(frames[name], frame, atol=2e-6, err_msg=name)
    finally:
        client.removeBody(body)


def _hull_points(client, body: int, link: int) -> np.ndarray:
    """pybullet's convex-hull vertices of a link, in world coordinates."""
    if link == -1:
        position, orientation = client.getBasePositionAndOrientation(body)
    else:
        position, orientation = client.getLinkState(body, link, computeForwardKinematics=True)[:2]
    points = []
    for index, shape in enumerate(client.getCollisionShapeData(body, link)):
        local = client.multiplyTransforms(position, orientation, shape[5], shape[6])
        vertices = np.asarray(client.getMeshData(body, link, collisionShapeIndex=index)[1], dtype=float)
        points.append(vertices @ _matrix(*local)[:3, :3].T + local[0])
    return np.concatenate(points)


@pytest.mark.parametrize("urdf, joints", [(IIWA, IIWA_JOINTS), (PANDA, PANDA_JOINTS)])
def test_lever_arms_bound_how_far_pybullet_hulls_move(client, urdf, joints):
    """No hull vertex moves farther than the bound, and single-joint moves nearly reach it."""
    chain = KinematicChain.from_urdf(pybullet_data_path() / urdf, joints)
    body = client.loadURDF(str(pybullet_data_path() / urdf), useFixedBase=True)
    links = {client.getJointInfo(body, j)[12].decode(): j for j in range(client.getNumJoints(body))}
    rng = np.random.default_rng(5)
    best_ratio = 0.0
    try:
        for trial in range(60):
            q = rng.uniform(chain.lower, chain.upper)
            scale = (0.02, 0.3, 3.0)[trial % 3]
            q2 = np.clip(q + rng.normal(0.0, scale, 7) * (rng.random(7) < 0.6), chain.lower, chain.upper)
            single = q.copy()
            joint = trial % 7
            single[joint] = np.clip(q[joint] + 0.01, chain.lower[joint], chain.upper[joint])
            for name, link in links.items():
                if not client.getCollisionShapeData(body, link) or name not in chain.geometry:
                    continue
                lever = chain.lever_arms(name)
                _set_joints(client, body, joints, q)
                before = _hull_points(client, body, link)
                for other in (q2, single):
                    _set_joints(client, body, joints, other)
                    moved = np.linalg.norm(_hull_points(client, body, link) - before, axis=1).max()
                    bound = motion_bound(lever, other - q)
                    assert moved <= bound + 1e-9, (name, moved, bound)
                    if other is single and chain.moving_joints(name)[-1] == joint and bound > 0:
                        best_ratio = max(best_ratio, moved / bound)
    finally:
        client.removeBody(body)
    # The bound of a link's own joint is the exact largest distance from its axis.
    assert best_ratio > 0.95


def test_pair_lever_arms_ignore_shared_joints():
    chain = KinematicChain.from_urdf(pybullet_data_path() / IIWA, IIWA_JOINTS)
    pair = chain.pair_lever_arms("lbr_iiwa_link_3", "lbr_iiwa_link_6")
    a, b = chain.lever_arms("lbr_iiwa_link_3"), chain.lever_arms("lbr_iiwa_link_6")
    # Joints 1-3 move both links; 4-6 move link 6 only; 7 moves neither.
    np.testing.assert_array_equal(pair, np.concatenate([[0, 0, 0], b[3:6], [0]]))
    assert (a[3:] == 0).all() and (b[:6] > 0).all()


def test_geometry_and_chain_validation():
    joint = ChainJoint("j", "revolute", "a", "b", np.eye(4), (0, 0, 2), -1.0, 1.0)
    np.testing.assert_allclose(joint.axis, [0, 0, 1])
    with pytest.raises(ValueError, match="type 'floating'"):
        ChainJoint("j", "floating", "a", "b", np.eye(4))
    with pytest.raises(ValueError, match="axis"):
        ChainJoint("j", "revolute", "a", "b", np.eye(4), (0, 0, 0), -1, 1)
    with pytest.raises(ValueError, match="limits"):
        ChainJoint("j", "prismatic", "a", "b", np.eye(4), (1, 0, 0), 1, -1)
    geometry = {"b": LinkGeometry(np.array([[0.3, 0.4, 5.0]]), np.array([0.1]))}
    chain = KinematicChain([joint], geometry, ["j"])
    assert chain.lever_arms("b")[0] == pytest.approx(0.6)  # distance from the z axis plus radius
    assert geometry["b"].radius == pytest.approx(math.sqrt(0.25 + 25.0) + 0.1)
    with pytest.raises(ValueError, match="not in the URDF"):
        KinematicChain([joint], geometry, ["nope"])
    with pytest.raises(ValueError, match="one root"):
        KinematicChain([joint, ChainJoint("k", "fixed", "c", "d", np.eye(4))], {}, ["j"])
    with pytest.raises(ValueError, match="is not in the robot"):
        chain.lever_arms("nowhere")
    with pytest.raises(ValueError, match="need 1 values"):
        chain.link_frames([0.0, 1.0])
    with pytest.raises(ValueError, match="does not exist"):
        KinematicChain.from_urdf("/no/such.urdf")
