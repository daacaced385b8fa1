"""RobotCollisionChecker against a brute-force pybullet check in a separate client.

The reference asks ``getClosestPoints`` about every pair (each robot link against each
obstacle link, each non-neighbouring pair of robot links), without any broad phase.
"""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.collision.reports import RobotCollisionReport
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.collision.scene_building import add_static_boxes, connect_client, load_robot, pybullet_data_path
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.robot_validity_checker import RobotValidityChecker
from shrink_sampler.scenarios.arm_shelf import JOINT_NAMES, ROBOT_URDF, shelf_boxes

IIWA_LIMITS = np.array([2.967, 2.094, 2.967, 2.094, 2.967, 2.094, 3.054])


def _scene():
    client = connect_client()
    robot = load_robot(client, ROBOT_URDF)
    shelf = add_static_boxes(client, *shelf_boxes())
    return client, robot, shelf


@pytest.fixture(scope="module")
def scene():
    client, robot, shelf = _scene()
    yield client, robot, shelf
    client.disconnect()


@pytest.fixture(scope="module")
def reference():
    """A separate client with the same scene, and the brute-force answer for a configuration."""
    client, robot, shelf = _scene()
    links = list(range(-1, client.getNumJoints(robot)))
    neighbours = {(j - 1, j) for j in range(client.getNumJoints(robot))}
    shelf_links = list(range(-1, client.getNumJoints(shelf)))

    def pairs(q) -> set[tuple[str, str]]:
        for j, value in enumerate(q):
            client.resetJointState(robot, j, float(value))
        found = set()
        for a in links:
            for s in shelf_links:
                if any(p[8] < 0 for p in client.getClosestPoints(robot, shelf, 0.0, a, s)):
                    found.add((a, f"body:{shelf}:{s}"))
            for b in links:
                if b > a and (a, b) not in neighbours:
                    if any(p[8] < 0 for p in client.getClosestPoints(robot, robot, 0.0, a, b)):
                        found.add((a, f"self:{b}"))
        return found

    yield pairs
    client.disconnect()


def test_verdicts_and_pairs_match_brute_force(scene, reference):
    client, robot, shelf = scene
    checker = RobotCollisionChecker(client, robot, JOINT_NAMES)
    rng = np.random.default_rng(11)
    colliding = 0
    for q in rng.uniform(-IIWA_LIMITS, IIWA_LIMITS, size=(400, 7)):
        reports = checker.collisions(q)
        got = {(checker.link_index[r.robot_link],
                f"self:{checker.link_index[r.obstacle_link_name]}" if r.is_self_collision else r.obstacle)
               for r in reports}
        assert got == reference(q), q
        colliding += bool(reports)
        for r in reports:
            assert isinstance(r, RobotCollisionReport) and r.convex
            assert (r.distances < 0).all() and r.penetration_depth == pytest.approx(-r.distances.min())
            assert r.points_on_robot.shape == r.points_on_obstacle.shape == (len(r.distances), 3)
            np.testing.assert_array_equal(r.configuration, q)
            if not r.is_self_collision:
                assert r.obstacle_body == shelf and r.obstacle == f"body:{shelf}:{r.obstacle_link}"
    assert 50 < colliding < 350  # both kinds of answer were compared


def test_listeners_and_counters(scene):
    client, robot, _ = scene
    checker = RobotCollisionChecker(client, robot, JOINT_NAMES)
    heard: list[list[RobotCollisionReport]] = []
    checker.add_collision_listener(heard.append)
    assert checker.is_valid(np.zeros(7))
    deep = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.0])  # leaning forward into the shelf
    assert not checker.is_valid(deep)
    assert checker.checks == 2 and checker.collisions_found == 1
    assert len(heard) == 1 and heard[0] and all(not r.is_self_collision for r in heard[0])
    checker.remove_collision_listener(heard.append)
    checker.is_valid(deep)
    assert len(heard) == 1


def test_ompl_checker_maps_reals_to_joints(scene):
    client, robot, _ = scene
    checker = RobotCollisionChecker(client, robot, JOINT_NAMES)
    space = ob.RealVectorStateSpace(7)
    bounds = ob.RealVectorBounds(7)
    bounds.setLow(-3.1)
    bounds.setHigh(3.1)
    space.setBounds(bounds)
    space.setup()
    si = ob.SpaceInformation(space)
    reversed_order = RobotValidityChecker(si, checker, reals=list(range(6, -1, -1)))
    state = ob.State(space)
    q = np.array([0.0, 1.2, 0.0, 0.0, 0.0, 0.0, 0.3])
    for i, value in enumerate(q[::-1]):
        state[i] = float(value)
    assert reversed_order.configuration(state()) == pytest.approx(q.tolist())
    assert not reversed_order.isValid(state())
    with pytest.raises(ValueError, match="outside the state's 7 reals"):
        RobotValidityChecker(si, checker, reals=[0, 1, 2, 3, 4, 5, 7])


def test_massless_robot_against_static_obstacle_is_found():
    """Two static bodies get no contact points from bullet; getClosestPoints still sees them."""
    client = connect_client()
    try:
        box = client.createCollisionShape(3, halfExtents=[0.1, 0.1, 0.1])  # GEOM_BOX
        reaching = client.createCollisionShape(3, halfExtents=[0.1, 0.1, 0.1], collisionFramePosition=[0.5, 0, 0])
        arm = client.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=box, basePosition=[0, 0, 0],
            linkMasses=[0.0], linkCollisionShapeIndices=[reaching], linkVisualShapeIndices=[-1],
            linkPositions=[[0, 0, 0]], linkOrientations=[[0, 0, 0, 1]], linkInertialFramePositions=[[0, 0, 0]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]], linkParentIndices=[0], linkJointTypes=[0],
            linkJointAxis=[[0, 0, 1]])
        wall = add_static_boxes(client, np.array([[0.0, 0.5, 0.0]]), np.array([[0.2, 0.05, 0.2]]))
        checker = RobotCollisionChecker(client, arm, [client.getJointInfo(arm, 0)[1].decode()])
        assert not checker.in_collision([0.0])
        reports = checker.collisions([np.pi / 2])  # the link swings into the wall
        assert [(r.robot_link, r.obstacle_body) for r in reports] == [(client.getJointInfo(arm, 0)[12].decode(), wall)]
    finally:
        client.disconnect()


def test_concave_mesh_obstacle_is_reported_not_convex():
    client = connect_client()
    try:
        robot = load_robot(client, ROBOT_URDF)
        mesh = str(pybullet_data_path() / "kuka_iiwa/meshes/link_3.obj")
        concave = client.createCollisionShape(5, fileName=mesh, flags=1)  # GEOM_MESH, FORCE_CONCAVE_TRIMESH
        hull = client.createCollisionShape(5, fileName=mesh)
        bodies = {}
        for name, shape, x in (("concave", concave, 0.25), ("hull", hull, -0.25)):
            bodies[name] = client.createMultiBody(0.0, shape, -1, [x, 0.0, 0.8])
        checker = RobotCollisionChecker(client, robot, JOINT_NAMES)
        convex_of = {}
        for q in np.random.default_rng(2).uniform(-IIWA_LIMITS, IIWA_LIMITS, size=(300, 7)):
            for r in checker.collisions(q):
                if not r.is_self_collision:
                    convex_of[r.obstacle_body] = r.convex
        assert convex_of == {bodies["concave"]: False, bodies["hull"]: True}
    finally:
        client.disconnect()


def test_self_collision_options(scene):
    client, robot, _ = scene
    folded = np.array([0.0, 0.0, 0.0, 2.09, 0.0, 2.09, 0.0])
    assert any(r.is_self_collision for r in RobotCollisionChecker(client, robot, JOINT_NAMES).collisions(folded))
    without = RobotCollisionChecker(client, robot, JOINT_NAMES, RobotCheckerOptions(self_collisions=False))
    assert not any(r.is_self_collision for r in without.collisions(folded))
    self_pairs = [tuple(sorted((r.robot_link, r.obstacle_link_name))) for r in
                  RobotCollisionChecker(client, robot, JOINT_NAMES).collisions(folded) if r.is_self_collision]
    allowed = RobotCollisionChecker(client, robot, JOINT_NAMES, RobotCheckerOptions(allowed_pairs=tuple(self_pairs)))
    assert not any(r.is_self_collision for r in allowed.collisions(folded))


def test_bad_input_is_refused(scene):
    client, robot, shelf = scene
    with pytest.raises(ValueError, match="no joint 'elbow'"):
        RobotCollisionChecker(client, robot, ["elbow"])
    with pytest.raises(ValueError, match="repeat"):
        RobotCollisionChecker(client, robot, [JOINT_NAMES[0]] * 2)
    with pytest.raises(ValueError, match="robot body 99"):
        RobotCollisionChecker(client, 99, JOINT_NAMES)
    with pytest.raises(ValueError, match=r"obstacle bodies \[98\]"):
        RobotCollisionChecker(client, robot, JOINT_NAMES, RobotCheckerOptions(obstacles=(shelf, 98)))
    with pytest.raises(ValueError, match="allowed pair names link 'hand'"):
        RobotCollisionChecker(client, robot, JOINT_NAMES,
                              RobotCheckerOptions(allowed_pairs=(("hand", "lbr_iiwa_link_1"),)))
    with pytest.raises(ValueError, match="pairs of link names"):
        RobotCheckerOptions(allowed_pairs=(("a",),))


def test_contacts_broad_phase_finds_the_same_pairs_and_points_as_aabb():
    """The rooms robot (mass on every link with geometry, loaded with self-collisions) among
    boxes in a user's client: both broad phases give the same reports, pair for pair; aabb is
    checked against brute force above."""
    from shrink_sampler.robot.model import JOINT_NAMES as ROOMS_JOINTS
    from shrink_sampler.robot.model import urdf_path

    client = connect_client()
    try:
        robot = client.loadURDF(str(urdf_path()), useFixedBase=True, flags=client.URDF_USE_SELF_COLLISION)
        rng = np.random.default_rng(5)
        centers = np.column_stack([rng.uniform(-2, 2, (12, 2)), rng.uniform(0.2, 1.5, 12)])
        boxes = add_static_boxes(client, centers, rng.uniform(0.05, 0.4, (12, 3)))
        options = {"obstacles": (boxes,)}
        aabb = RobotCollisionChecker(client, robot, ROOMS_JOINTS, RobotCheckerOptions(**options))
        contacts = RobotCollisionChecker(client, robot, ROOMS_JOINTS,
                                         RobotCheckerOptions(**options, broad_phase="contacts"))
        low = np.array([-2.5, -2.5, -np.pi, -np.pi, -2.6, -2.6, -2.6])
        kinds = set()
        for q in rng.uniform(low, -low, size=(400, 7)):
            def answer(checker, q=q):
                return {(r.robot_link, r.obstacle): (r.points_on_robot.round(9).tolist(), r.distances.round(9).tolist())
                        for r in checker.collisions(q)}
            got = answer(contacts)
            assert got == answer(aabb), q
            kinds |= {"self" if name.startswith("self:") else "box" for _, name in got} or {"free"}
        assert kinds == {"free", "box", "self"}  # every kind of answer was compared
    finally:
        client.disconnect()


def test_contacts_broad_phase_refuses_a_massless_link(scene):
    client, robot, _ = scene  # the iiwa's fixed base link has collision geometry and no mass
    with pytest.raises(ValueError, match=r"massless: \['lbr_iiwa_link_0'\]"):
        RobotCollisionChecker(client, robot, JOINT_NAMES, RobotCheckerOptions(broad_phase="contacts"))
    with pytest.raises(ValueError, match="broad_phase must be one of"):
        RobotCheckerOptions(broad_phase="sweep")
