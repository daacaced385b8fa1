"""The certified motion check for any robot of the generic checker (RobotClearances), against a
dense independent check (10x finer than the resolution) in a pybullet client of its own, and
against OMPL's discrete check. Two robots: the KUKA iiwa of the arm-shelf scenario (a fixed
base, 7 revolute joints, convex-hull meshes) and the rooms robot declared to the generic
checker (prismatic x, y, continuous yaw and wrist roll: SE(2) x R^3 x SO(2), angles that wrap)."""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionValidator
from shrink_sampler.ompl_adapter.motion_clearances import RobotClearances
from shrink_sampler.ompl_adapter.robot_validity_checker import RobotValidityChecker
from shrink_sampler.ompl_adapter.seeding import seed_ompl
from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, make_state_space
from shrink_sampler.robot.kinematic_chain import KinematicChain
from shrink_sampler.robot.model import JOINT_NAMES, urdf_path
from shrink_sampler.scenarios.arm_shelf import ArmShelfScene, _joint_space
from shrink_sampler.world.voronoi_rooms import generate_world


class _Generic:
    """An OMPL setup over ``space`` with the generic checker, both motion validators, and a
    dense reference: ``reference(q)`` is True when q collides in the reference's own client."""

    def __init__(self, space, checker, chain, reference) -> None:
        self.space, self.reference = space, reference
        self.si = ob.SpaceInformation(space)
        self.validity = RobotValidityChecker(self.si, checker)
        self.si.setStateValidityChecker(self.validity)
        self.clearances = RobotClearances(self.si, self.validity, chain)
        self.certified = CertifiedMotionValidator(self.si, self.clearances)
        self.discrete = ob.DiscreteMotionValidator(self.si)
        self.si.setup()
        self.sampler = space.allocDefaultStateSampler()
        self.scratch = ob.State(space)

    def random_motion(self, reach: float) -> tuple[ob.State, ob.State]:
        s1, s2 = ob.State(self.space), ob.State(self.space)
        while True:
            self.sampler.sampleUniform(s1())
            if not self.reference(self.validity.configuration(s1())):
                break
        self.sampler.sampleUniform(s2())
        distance = self.space.distance(s1(), s2())
        if distance > reach:  # as RRT* extends: at most the range
            self.space.interpolate(s1(), s2(), reach / distance, self.scratch())
            self.space.copyState(s2(), self.scratch())
        return s1, s2

    def dense_collision(self, s1, s2) -> bool:
        n = 10 * self.space.validSegmentCount(s1(), s2())
        for j in range(n + 1):
            self.space.interpolate(s1(), s2(), j / n, self.scratch())
            if self.reference(self.validity.configuration(self.scratch())):
                return True
        return False

    def compare(self, motions: int, reach: float) -> dict[str, int]:
        counts = {"certified_valid": 0, "discrete_invalid": 0, "tunnelled": 0}
        for _ in range(motions):
            s1, s2 = self.random_motion(reach)
            certified = self.certified.checkMotion(s1(), s2())
            discrete = self.discrete.checkMotion(s1(), s2())
            if certified:
                counts["certified_valid"] += 1
                assert not self.dense_collision(s1, s2)  # no configuration of it collides
            if not discrete:
                counts["discrete_invalid"] += 1
                assert not certified  # never weaker than OMPL's check
            if discrete and not certified:
                counts["tunnelled"] += 1
                assert self.dense_collision(s1, s2)  # discrete checking stepped over a collision
        return counts


@pytest.mark.slow
def test_certified_motions_of_the_iiwa_are_free_and_never_weaker_than_discrete():
    scene, reference = ArmShelfScene(), ArmShelfScene()
    try:
        space = _joint_space(scene.chain, 0.05)
        seed_ompl(3)
        setup = _Generic(space, scene.checker, scene.chain, reference.checker.in_collision)
        counts = setup.compare(300, 0.2 * space.getMaximumExtent())
        stats = setup.certified.statistics
        assert counts["certified_valid"] >= 30 and counts["discrete_invalid"] >= 30  # both answers compared
        assert stats.certified_share > 0.3  # certificates, not only discrete checks, made the verdicts
        assert stats.pair_queries > 0  # self pairs were certified too
    finally:
        scene.close()
        reference.close()


@pytest.mark.slow
def test_certified_motions_of_a_mobile_base_with_wrapping_angles():
    world = generate_world(7)
    scene, reference = BulletScene(world), BulletScene(world)
    try:
        checker = RobotCollisionChecker(scene.client_id, scene.robot, JOINT_NAMES,
                                        RobotCheckerOptions(obstacles=tuple(scene.box_body_ids)))
        chain = KinematicChain.from_urdf(urdf_path(), JOINT_NAMES)
        space = make_state_space(StateSpaceOptions(bounds=world.bounds))
        seed_ompl(4)
        setup = _Generic(space, checker, chain, reference.in_collision)
        assert setup.clearances.periodic.tolist() == [False, False, True, False, False, False, True]
        counts = setup.compare(250, 4.36)
        assert counts["certified_valid"] >= 30 and counts["discrete_invalid"] >= 30
        assert setup.certified.statistics.certified_share > 0.3
    finally:
        scene.close()
        reference.close()


def test_generic_clearances_refuse_what_they_cannot_certify():
    scene = ArmShelfScene()
    try:
        space = _joint_space(scene.chain, 0.05)
        si = ob.SpaceInformation(space)
        validity = RobotValidityChecker(si, scene.checker)
        other = KinematicChain.from_urdf(urdf_path(), JOINT_NAMES)
        with pytest.raises(ValueError, match="the chain declares joints"):
            RobotClearances(si, validity, other)
        with pytest.raises(ValueError, match="shape_allowance"):
            RobotClearances(si, validity, scene.chain, shape_allowance=-1.0)
    finally:
        scene.close()


def test_link_clearances_match_pybullet_link_by_link():
    """The whole-robot query per obstacle body, binned by link, against one query per link pair."""
    scene = ArmShelfScene()
    try:
        checker, client = scene.checker, scene.client
        rng = np.random.default_rng(2)
        for q in rng.uniform(scene.chain.lower, scene.chain.upper, size=(40, 7)):
            got = checker.link_clearances(q, 0.3)
            for k, link in enumerate(checker.geometry_links):
                distances = [p[8] for s in range(-1, client.getNumJoints(scene.shelf))
                             for p in client.getClosestPoints(scene.robot, scene.shelf, 0.3, link, s)]
                assert got[k] == pytest.approx(min(distances, default=0.3), abs=1e-9)
            pairs = checker.self_pair_clearances(0.3)
            for k, (a, b) in enumerate(checker.self_pairs):
                distances = [p[8] for p in client.getClosestPoints(scene.robot, scene.robot, 0.3, a, b)]
                assert pairs[k] == pytest.approx(min(distances, default=0.3), abs=1e-9)
            # Some links and pairs alone, each with a cap of its own, answer as the link-pair queries.
            links = sorted(rng.choice(len(checker.geometry_links), 3, replace=False).tolist())
            caps = rng.uniform(0.01, 0.5, 3).tolist()
            for k, cap, value in zip(links, caps, checker.some_link_clearances(q, links, caps)):
                distances = [p[8] for s in range(-1, client.getNumJoints(scene.shelf))
                             for p in client.getClosestPoints(scene.robot, scene.shelf, cap,
                                                              checker.geometry_links[k], s)]
                assert value == pytest.approx(min(distances, default=cap), abs=1e-9)
            if checker.self_pairs:
                chosen = [0, len(checker.self_pairs) - 1]
                for k, cap, value in zip(chosen, caps, checker.some_self_pair_clearances(chosen, caps)):
                    a, b = checker.self_pairs[k]
                    distances = [p[8] for p in client.getClosestPoints(scene.robot, scene.robot, cap, a, b)]
                    assert value == pytest.approx(min(distances, default=cap), abs=1e-9)
    finally:
        scene.close()


def test_kpiece_calls_the_last_valid_variant_from_cpp_and_gets_free_prefixes():
    """KPIECE1 asks ``checkMotion(s1, s2, lastValid)`` from C++; every prefix it is told is free is free."""
    from shrink_sampler.ompl_adapter.bindings import og
    from shrink_sampler.scenarios.arm_shelf import _state, goal_configurations

    scene, reference = ArmShelfScene(), ArmShelfScene()
    try:
        space = _joint_space(scene.chain, 0.05)
        si = ob.SpaceInformation(space)
        validity = RobotValidityChecker(si, scene.checker)
        si.setStateValidityChecker(validity)
        prefixes = []

        class Recording(CertifiedMotionValidator):
            def checkMotion(self, s1, s2, *last_valid):  # noqa: N802 (OMPL's name)
                # Read first: KPIECE passes s2 itself as lastValid.first, which the call overwrites.
                q1, q2 = validity.configuration(s1), validity.configuration(s2)
                valid = super().checkMotion(s1, s2, *last_valid)
                if last_valid and not valid:
                    prefixes.append((q1, q2, last_valid[0].second, validity.configuration(last_valid[0].first)))
                return valid

        si.setMotionValidator(Recording(si, RobotClearances(si, validity, scene.chain)))
        si.setup()
        seed_ompl(1)
        q = goal_configurations(scene, 1, np.random.default_rng(0))
        pdef = ob.ProblemDefinition(si)
        pdef.setStartAndGoalStates(_state(space, q[0]), _state(space, q[1]))
        planner = og.KPIECE1(si)
        planner.setProblemDefinition(pdef)
        planner.setup()
        planner.solve(5.0)
        assert pdef.hasExactSolution() and pdef.getSolutionPath().check()
        assert len(prefixes) >= 20  # the C++ planner used the variant
        for q1, q2, reached, last in prefixes[:40]:
            q1, q2 = np.array(q1), np.array(q2)
            assert 0.0 <= reached < 1.0
            np.testing.assert_allclose(last, q1 + reached * (q2 - q1), atol=1e-12)  # lastValid is q(reached)
            for t in np.linspace(0.0, reached, 50):
                assert not reference.checker.in_collision(q1 + t * (q2 - q1))
    finally:
        scene.close()
        reference.close()
