"""A robot whose links touch wherever its joints are (the Panda's fingers) is told which allowed_pairs to pass."""

from __future__ import annotations

import warnings

import numpy as np
import pybullet
import pybullet_data
import pytest

from shrink_sampler.collision.robot_checker import RobotCheckerOptions, RobotCollisionChecker, TouchingLinksWarning

JOINTS = [f"panda_joint{i}" for i in range(1, 8)]
FINGERS = ("panda_leftfinger", "panda_rightfinger")


@pytest.fixture
def panda():
    client = pybullet.connect(pybullet.DIRECT)
    try:
        robot = pybullet.loadURDF(f"{pybullet_data.getDataPath()}/franka_panda/panda.urdf", useFixedBase=True,
                                  physicsClientId=client)
        yield client, robot
    finally:
        pybullet.disconnect(client)


def test_the_panda_without_allowed_pairs_is_told_what_to_pass(panda):
    with pytest.warns(TouchingLinksWarning) as caught:
        checker = RobotCollisionChecker(*panda, JOINTS)
    message = str(caught[0].message)
    assert message.endswith(f"pass RobotCheckerOptions(allowed_pairs=({FINGERS!r},))")
    # What the warning foretells, checked independently: a configuration well inside the limits collides,
    # and only through the fingers.
    q = np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8])
    reports = checker.collisions(q)
    assert reports and {tuple(sorted((r.robot_link, r.obstacle_link_name))) for r in reports} == {FINGERS}


def test_passing_the_named_pairs_silences_it_and_frees_the_arm(panda):
    with warnings.catch_warnings():
        warnings.simplefilter("error", TouchingLinksWarning)
        checker = RobotCollisionChecker(*panda, JOINTS, RobotCheckerOptions(allowed_pairs=(FINGERS,)))
    assert not checker.in_collision(np.array([0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.8]))


def test_a_robot_whose_links_are_apart_gets_no_warning():
    from shrink_sampler.scenarios.arm_shelf import ArmShelfScene

    with warnings.catch_warnings():
        warnings.simplefilter("error", TouchingLinksWarning)
        ArmShelfScene().close()
