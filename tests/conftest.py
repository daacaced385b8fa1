"""Shared fixtures: small worlds and scenes are built once per test session."""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.world import generate_world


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
