"""The generic penetration certificate: pybullet's depths, and probes inside certified boxes.

Soundness is checked the way the certificate is used: random collisions of a robot give
reports, each certified box is probed (uniformly inside and at its corners, where the bound is
tightest), and every probe is checked again in a separate pybullet client: the certified pair
must still penetrate, so the robot collides.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from shrink_sampler.carving.penetration_certificate import (
    PenetrationCertificate,
    PenetrationCertificateOptions,
    boxes_within_bounds,
    equal_share_half_widths,
    motion_bound,
)
from shrink_sampler.collision.reports import RobotCollisionReport
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.collision.scene_building import add_static_boxes, connect_client, load_robot, pybullet_data_path
from shrink_sampler.robot.kinematic_chain import KinematicChain
from shrink_sampler.robot.model import JOINT_NAMES as ROOMS_JOINTS
from shrink_sampler.robot.model import urdf_path
from shrink_sampler.scenarios.arm_shelf import JOINT_NAMES as IIWA_JOINTS
from shrink_sampler.scenarios.arm_shelf import ROBOT_URDF, shelf_boxes

# -- pybullet's depth of a convex pair --------------------------------------------------------


def _sat_depth(center_a, rotation_a, half_a, center_b, rotation_b, half_b) -> float:
    """Exact penetration depth of two boxes (negative gap if apart): the smallest overlap over
    the 15 separating-axis candidates, which include every face normal of their Minkowski difference."""
    axes = [rotation_a[:, i] for i in range(3)] + [rotation_b[:, i] for i in range(3)]
    axes += [np.cross(rotation_a[:, i], rotation_b[:, j]) for i in range(3) for j in range(3)]
    offset = center_b - center_a
    best = math.inf
    for axis in axes:
        norm = np.linalg.norm(axis)
        if norm < 1e-9:
            continue
        n = axis / norm
        reach = np.abs(n @ rotation_a) @ half_a + np.abs(n @ rotation_b) @ half_b
        best = min(best, reach - abs(n @ offset))
    return best


def test_reported_depth_of_two_boxes_never_exceeds_their_penetration_depth():
    client = connect_client()
    try:
        rng = np.random.default_rng(0)
        half_a, half_b = np.array([0.05, 0.08, 0.12]), np.array([0.4, 0.3, 0.02])
        moving = client.createMultiBody(1.0, client.createCollisionShape(3, halfExtents=half_a.tolist()))
        board = client.createMultiBody(0.0, client.createCollisionShape(3, halfExtents=half_b.tolist()))
        gaps, aligned = [], []
        for trial in range(400):
            turned = trial % 2 == 1
            orientation = rng.normal(size=4) if turned else np.array([0, 0, 0, 1.0])
            orientation /= np.linalg.norm(orientation)
            position = rng.uniform([-0.5, -0.4, -0.2], [0.5, 0.4, 0.2])
            client.resetBasePositionAndOrientation(moving, position.tolist(), orientation.tolist())
            rotation = np.array(client.getMatrixFromQuaternion(orientation.tolist())).reshape(3, 3)
            depth = _sat_depth(position, rotation, half_a, np.zeros(3), np.eye(3), half_b)
            points = client.getClosestPoints(moving, board, 0.0)
            if depth <= 1e-4 or not points:
                continue
            reported = -min(p[8] for p in points)
            (gaps if turned else aligned).append(depth - reported)
        assert len(aligned) > 50 and len(gaps) > 50
        # Axis-aligned boxes: pybullet's depth is the penetration depth itself.
        assert np.abs(aligned).max() < 1e-5
        # Turned boxes: never deeper than the truth (the safe side); short by bullet's rounding
        # of corners and edges at most.
        assert min(gaps) > -1e-5 and max(gaps) < 3e-3
    finally:
        client.disconnect()


# -- soundness probes -------------------------------------------------------------------------


def _shelf_scene(robot_urdf=ROBOT_URDF, position=(0.0, 0.0, 0.0)):
    client = connect_client()
    robot = load_robot(client, robot_urdf, position=position)
    shelf = add_static_boxes(client, *shelf_boxes())
    return client, robot, shelf


def _probes(rng, low, high, lower, upper, count):
    """Uniform points of the box, then its corners; unbounded sides span the joint limits."""
    low = np.where(np.isfinite(low), low, lower)
    high = np.where(np.isfinite(high), high, upper)
    inside = rng.uniform(low, high, size=(count, len(low)))
    corners = np.where(rng.random((count, len(low))) < 0.5, low, high)
    return np.concatenate([inside, corners])


def _probe_reports(checker, certificate, configurations, fresh_depth, rng, per_box):
    """Probe every certified box of the collisions at ``configurations``.

    Fails at the first probe where the pair no longer penetrates. Returns (boxes, probes,
    smallest depth left beyond the margin, largest share of a box's budget b = d - margin that
    a probe used up, (d - depth at the probe) / b): the proof says depth >= margin, i.e. share <= 1.
    """
    chain = certificate.chain
    lower = np.where(np.isfinite(chain.lower), chain.lower, -math.pi)
    upper = np.where(np.isfinite(chain.upper), chain.upper, math.pi)
    boxes = probes = 0
    slack, share = math.inf, 0.0
    for q0 in configurations:
        for report in checker.collisions(q0):
            box = certificate.box(report)
            if box is None:
                continue
            boxes += 1
            budget = report.penetration_depth - certificate.options.margin
            for q in _probes(rng, *box, lower, upper, per_box):
                depth = fresh_depth(q, report)
                probes += 1
                assert depth > 0, (report.robot_link, report.obstacle, report.penetration_depth, q0.tolist(), q.tolist())
                slack = min(slack, depth - certificate.options.margin)
                share = max(share, (report.penetration_depth - depth) / budget)
    return boxes, probes, slack, share


@pytest.mark.slow
def test_certified_boxes_of_the_iiwa_in_the_shelf_collide():
    client, robot, _ = _shelf_scene()
    fresh, fresh_robot, fresh_shelf = _shelf_scene()
    try:
        checker = RobotCollisionChecker(client, robot, IIWA_JOINTS)
        chain = KinematicChain.from_urdf(pybullet_data_path() / ROBOT_URDF, IIWA_JOINTS)
        certificate = PenetrationCertificate(chain)
        link = {fresh.getJointInfo(fresh_robot, j)[12].decode(): j for j in range(fresh.getNumJoints(fresh_robot))}
        link[fresh.getBodyInfo(fresh_robot)[0].decode()] = -1

        def fresh_depth(q, report):
            for j, value in enumerate(q):
                fresh.resetJointState(fresh_robot, j, float(value))
            other = (fresh_robot, link[report.obstacle_link_name]) if report.is_self_collision \
                else (fresh_shelf, report.obstacle_link)
            points = fresh.getClosestPoints(fresh_robot, other[0], 0.0, link[report.robot_link], other[1])
            return -min((p[8] for p in points), default=1.0)

        rng = np.random.default_rng(7)
        configurations = rng.uniform(chain.lower, chain.upper, size=(1400, 7))
        boxes, probes, slack, share = _probe_reports(checker, certificate, configurations, fresh_depth, rng, 10)
        assert probes >= 10_000 and certificate.statistics.certified == boxes
        # Quantitatively: every probe still penetrates by the margin (up to pybullet's rounding
        # of corners, < 1 mm). The worst corners use up about half of the budget (measured 0.47):
        # the bound is conservative by about 2, not by orders of magnitude.
        assert slack > -1e-3
        assert 0.3 < share <= 1.0
        stats = certificate.statistics
        assert stats.too_shallow > 0 and stats.not_convex == 0
    finally:
        client.disconnect()
        fresh.disconnect()


def _rooms_walls():
    centres = np.array([[1.0, 0.0, 0.5], [0.0, 1.2, 0.3], [-1.0, -0.5, 1.2], [0.0, -1.0, 0.9]])
    halves = np.array([[0.05, 1.0, 0.5], [1.0, 0.05, 0.3], [0.3, 0.3, 0.05], [0.4, 0.05, 0.1]])
    return centres, halves


@pytest.mark.slow
@pytest.mark.parametrize("planar", ["urdf_joints", "from_state"])
def test_certified_boxes_of_a_planar_base_robot_collide(planar):
    """The rooms robot (x, y, yaw as URDF joints; cylinders and a box), and the iiwa on a planar
    base set from the state."""
    clients = []
    try:
        checkers = []
        for _ in range(2):  # the planner's client, and a fresh one for the probes
            client = connect_client()
            clients.append(client)
            if planar == "urdf_joints":
                robot = client.loadURDF(str(urdf_path()), useFixedBase=True)
                joints, options = ROOMS_JOINTS, RobotCheckerOptions()
            else:
                robot = load_robot(client, ROBOT_URDF, position=(0.0, 0.0, 0.02))
                joints, options = IIWA_JOINTS, RobotCheckerOptions(planar_base=True)
            add_static_boxes(client, *_rooms_walls())
            checkers.append(RobotCollisionChecker(client, robot, joints, options))
        checker, fresh = checkers
        path = urdf_path() if planar == "urdf_joints" else pybullet_data_path() / ROBOT_URDF
        chain = KinematicChain.from_urdf(path, joints, planar_base=planar == "from_state")
        certificate = PenetrationCertificate(chain)

        def fresh_depth(q, report):
            hits = [r for r in fresh.collisions(q) if (r.robot_link, r.obstacle_link_name, r.obstacle_link)
                    == (report.robot_link, report.obstacle_link_name, report.obstacle_link)]
            return max((r.penetration_depth for r in hits), default=-1.0)

        rng = np.random.default_rng(8)
        low = np.where(np.isfinite(chain.lower), chain.lower, -math.pi)
        high = np.where(np.isfinite(chain.upper), chain.upper, math.pi)
        low[:2], high[:2] = -1.3, 1.3
        boxes, probes, slack, share = _probe_reports(checker, certificate, rng.uniform(low, high, size=(200, len(low))),
                                                     fresh_depth, rng, 5)
        assert boxes > 50 and probes >= 500
        assert slack > -1e-3 and share <= 1.0
    finally:
        for client in clients:
            client.disconnect()


# -- the rule itself --------------------------------------------------------------------------


def _report(q, link="lbr_iiwa_link_4", depth=0.03, convex=True, obstacle="body:1:0", other=""):
    return RobotCollisionReport(configuration=np.asarray(q, dtype=float), robot_link=link, obstacle=obstacle,
                                points_on_obstacle=np.zeros((1, 3)), points_on_robot=np.zeros((1, 3)),
                                distances=np.array([-depth]), obstacle_link_name=other, convex=convex)


@pytest.fixture(scope="module")
def iiwa_chain():
    return KinematicChain.from_urdf(pybullet_data_path() / ROBOT_URDF, IIWA_JOINTS)


def test_box_spends_the_budget_in_equal_shares(iiwa_chain):
    certificate = PenetrationCertificate(iiwa_chain, options=PenetrationCertificateOptions(margin=0.005))
    q0 = np.array([0.1, 0.5, -0.2, 1.0, 0.0, 0.3, 0.0])
    low, high = certificate.box(_report(q0))
    lever = iiwa_chain.lever_arms("lbr_iiwa_link_4")
    moving = lever > 0
    assert moving.tolist() == [True] * 4 + [False] * 3
    half = 0.5 * (high - low)
    np.testing.assert_allclose(lever[moving] * half[moving], 0.025 / 4)
    np.testing.assert_allclose(0.5 * (high + low)[moving], q0[moving])
    # Joints that do not move link 4 span their limits.
    np.testing.assert_array_equal(low[~moving], iiwa_chain.lower[~moving])
    np.testing.assert_array_equal(high[~moving], iiwa_chain.upper[~moving])
    # Near a limit the box is clipped to it.
    near = q0.copy()
    near[0] = iiwa_chain.upper[0] - 1e-3
    assert certificate.box(_report(near))[1][0] == iiwa_chain.upper[0]


def test_what_certifies_nothing(iiwa_chain):
    q0 = np.zeros(7)
    certificate = PenetrationCertificate(iiwa_chain, tracked=range(6))
    assert certificate.box(_report(q0, convex=False)) is None
    assert certificate.box(_report(q0, depth=0.004)) is None
    assert certificate.box(_report(q0, link="lbr_iiwa_link_7")) is None  # joint 7 is untracked
    assert certificate.box(_report(q0, link="lbr_iiwa_link_6")) is not None
    self_report = _report(q0, link="lbr_iiwa_link_2", obstacle="self:lbr_iiwa_link_6", other="lbr_iiwa_link_6")
    low, high = certificate.box(self_report)
    # Joints 1 and 2 move both links rigidly: any value keeps them intersecting.
    np.testing.assert_array_equal(low[:2], iiwa_chain.lower[:2])
    no_self = PenetrationCertificate(iiwa_chain, options=PenetrationCertificateOptions(self_collisions=False))
    assert no_self.box(self_report) is None
    stats = certificate.statistics
    assert (stats.not_convex, stats.too_shallow, stats.untracked, stats.certified) == (1, 1, 1, 2)
    assert no_self.statistics.self_skipped == 1


def test_continuous_joints_wrap_and_cap_at_pi():
    chain = KinematicChain.from_urdf(urdf_path(), ROOMS_JOINTS)
    certificate = PenetrationCertificate(chain)
    q0 = np.array([0.0, 0.0, 3.1, 0.0, 0.0, 0.0, 0.0])
    low, high = certificate.box(_report(q0, link="base_link", depth=0.105))
    assert high[2] > math.pi  # crosses +pi: the interval wraps
    lever = chain.lever_arms("base_link")
    # The yaw's lever is the base cylinder's radius, plus the rim's sagitta and the shape margin.
    radius = 0.2 + 0.2 * (1 - math.cos(math.pi / 32)) + 0.002
    assert lever[:3].tolist() == [1.0, 1.0, pytest.approx(radius)] and (lever[3:] == 0).all()
    tiny = PenetrationCertificate(chain)
    deep = tiny.box(_report(q0, link="base_link", depth=5.0))
    assert deep[1][2] - deep[0][2] == pytest.approx(2 * math.pi)


def test_bad_input_is_refused(iiwa_chain):
    with pytest.raises(ValueError, match="tracked joint 7"):
        PenetrationCertificate(iiwa_chain, tracked=[0, 7])
    with pytest.raises(ValueError, match="margin"):
        PenetrationCertificateOptions(margin=0.0)
    with pytest.raises(ValueError, match="shape \\(6,\\)"):
        PenetrationCertificate(iiwa_chain).box(_report(np.zeros(6)))


def test_motion_bound_and_shares():
    assert motion_bound([1.0, 0.5], [0.2, -0.4]) == pytest.approx(0.4)
    assert motion_bound([0.0, 2.0], [9.0, 2 * math.pi - 0.1], periodic=[False, True]) == pytest.approx(0.2)
    h = equal_share_half_widths([0.5, 0.0, 2.0], 0.1)
    assert h[1] == math.inf
    np.testing.assert_allclose([0.5 * h[0], 2.0 * h[2]], [0.05, 0.05])


def test_boxes_within_bounds_match_brute_force_membership():
    rng = np.random.default_rng(3)
    bounds_low, bounds_high = np.array([-1.0, -math.pi]), np.array([2.0, math.pi])
    periodic = np.array([False, True])
    for low, high in [([-2.0, 2.5], [0.5, 4.0]), ([0.0, -4.0], [3.0, -3.0]), ([3.0, 0.0], [4.0, 1.0]),
                      ([-0.5, -10.0], [0.5, 10.0])]:
        low, high = np.array(low), np.array(high)
        parts = boxes_within_bounds(low, high, bounds_low, bounds_high, periodic)
        points = rng.uniform(bounds_low, bounds_high, size=(4000, 2))
        in_parts = np.zeros(len(points), dtype=bool)
        for part_low, part_high in parts:
            assert (part_low >= bounds_low).all() and (part_high <= bounds_high).all()
            in_parts |= ((points >= part_low) & (points <= part_high)).all(axis=1)
        offset = (points[:, 1] - low[1]) % (2 * math.pi)  # wrapped distance past the box's start
        expected = (points[:, 0] >= low[0]) & (points[:, 0] <= high[0]) & (offset <= high[1] - low[1])
        np.testing.assert_array_equal(in_parts, expected)
    assert list(itertools.chain(boxes_within_bounds([5.0], [6.0], [0.0], [1.0]))) == []
