"""Shared fixtures: small worlds and scenes are built once per test session."""

from __future__ import annotations

import signal

import numpy as np
import pytest

from shrink_sampler.world import generate_world


@pytest.fixture(scope="session", autouse=True)
def default_sigint():
    """Ctrl-C's default disposition, for the tests of interrupts and the commands they start.

    A suite started in the background of a non-interactive shell (``nohup bash .ci/run &``)
    inherits SIGINT ignored, and ignored signals stay ignored in every child: the interrupt
    tests would then test the launcher, not the code.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield


@pytest.fixture(scope="session")
def world41():
    return generate_world(41)


@pytest.fixture(scope="session")
def scene41(world41):
    from shrink_sampler.collision.bullet_scene import BulletScene

    scene = BulletScene(world41)
    yield scene
    scene.close()


def random_configurations(rng: np.random.Generator, n: int, bounds=(-5.0, 5.0, -3.0, 3.0)) -> np.ndarray:
    """n configurations (n, 7) uniform over the floor, the angles and the arm's limits."""
    xmin, xmax, ymin, ymax = bounds
    q = np.empty((n, 7))
    q[:, 0] = rng.uniform(xmin, xmax, n)
    q[:, 1] = rng.uniform(ymin, ymax, n)
    q[:, 2] = rng.uniform(-np.pi, np.pi, n)
    q[:, 3:6] = rng.uniform(-np.pi / 2, np.pi / 2, (n, 3))
    q[:, 6] = rng.uniform(-np.pi, np.pi, n)
    return q


class BaseOnlyChecker:
    """An independent check of the base alone: a bare cylinder against the world's boxes.

    Its own pybullet client, no robot URDF, fresh closest-point queries, boxes preselected
    by their footprint distance in numpy. pybullet is imported here, not at the top, so that
    tests of the numpy rooms do not load it unless they need this reference.
    """

    def __init__(self, world):
        import pybullet
        from pybullet_utils import bullet_client

        from shrink_sampler.robot.model import BASE_HEIGHT, BASE_RADIUS

        self.base_radius, self.base_height = BASE_RADIUS, BASE_HEIGHT
        # A client of its own, not the product's scene code: the reference stays independent.
        self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.world = world
        shape = self.client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=BASE_RADIUS, height=BASE_HEIGHT)
        self.cylinder = self.client.createMultiBody(1.0, shape, basePosition=[0, 0, BASE_HEIGHT / 2])
        self.boxes = []
        for box in world.boxes:
            half = [s / 2 for s in box.size]
            body = self.client.createMultiBody(0.0, self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half),
                                               basePosition=box.center,
                                               baseOrientation=self.client.getQuaternionFromEuler((0, 0, box.yaw)))
            self.boxes.append((box, body))

    def collides(self, xy: np.ndarray) -> np.ndarray:
        result = np.zeros(len(xy), dtype=bool)
        near = [(body, box.footprint_distance(xy) < self.base_radius + 0.01) for box, body in self.boxes
                if box.z_min < self.base_height]
        for i, (x, y) in enumerate(xy):
            self.client.resetBasePositionAndOrientation(self.cylinder, [x, y, self.base_height / 2], [0, 0, 0, 1])
            for body, close in near:
                if close[i] and any(p[8] < 0 for p in self.client.getClosestPoints(self.cylinder, body, 0.0)):
                    result[i] = True
                    break
        return result

    def close(self):
        self.client.disconnect()


def removed_configurations(knowledge, n: int, rng: np.random.Generator) -> np.ndarray:
    """n configurations (n, 7) uniform over a knowledge's removed voxels times the untracked box."""
    tracked = knowledge.tracked_dimensions
    found = []
    while sum(len(f) for f in found) < n:
        q = rng.uniform(knowledge.low, knowledge.high, size=(200_000, 7))
        found.append(q[~knowledge.tree.is_free(q[:, tracked])])
    return np.concatenate(found)[:n]


class RobotWorldChecker:
    """An independent check of the whole robot against the world's boxes.

    Its own pybullet client with the packaged URDF and the boxes, joints set by name, fresh
    ``getClosestPoints`` queries per (robot, box) pair, boxes preselected by their footprint
    distance from the base (no link reaches farther than 1.2 m from the base axis). Self
    collisions are not looked at: carved configurations must hit the world. pybullet is
    imported here, not at the top, as in :class:`BaseOnlyChecker`.
    """

    REACH = 1.2

    def __init__(self, world):
        import pybullet
        from pybullet_utils import bullet_client

        from shrink_sampler.robot.model import JOINT_NAMES, urdf_path

        self.client = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        self.robot = self.client.loadURDF(str(urdf_path()), useFixedBase=True)
        by_name = {self.client.getJointInfo(self.robot, j)[1].decode(): j
                   for j in range(self.client.getNumJoints(self.robot))}
        self.joints = [by_name[name] for name in JOINT_NAMES]
        self.boxes = []
        for box in world.boxes:
            shape = self.client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[s / 2 for s in box.size])
            body = self.client.createMultiBody(0.0, shape, basePosition=box.center,
                                               baseOrientation=self.client.getQuaternionFromEuler((0, 0, box.yaw)))
            self.boxes.append((box, body))

    def collides(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: whether each configuration (n, 7) puts a robot link into a world box."""
        q = np.atleast_2d(q)
        result = np.zeros(len(q), dtype=bool)
        near = [(body, box.footprint_distance(q[:, :2]) < self.REACH) for box, body in self.boxes]
        for i, values in enumerate(q):
            for joint, value in zip(self.joints, values):
                self.client.resetJointState(self.robot, joint, float(value))
            for body, close in near:
                if close[i] and any(p[8] < 0 for p in self.client.getClosestPoints(self.robot, body, 0.0)):
                    result[i] = True
                    break
        return result

    def close(self):
        self.client.disconnect()
