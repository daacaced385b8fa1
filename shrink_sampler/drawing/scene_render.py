"""A headless pybullet picture of a world with the robot in it (the paper's Fig. 2b)."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence

import numpy as np

from shrink_sampler.atomic_files import atomic_write_bytes
from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
from shrink_sampler.world import World


def render_world(world: World, configurations: Sequence[np.ndarray], *, width: int = 960,
                 height: int = 640) -> np.ndarray:
    """Render the world with one robot per configuration.

    Parameters
    ----------
    world : World
    configurations : sequence of (7,) arrays
        The first is the scene's own robot; each further one adds a copy of the robot.
    width, height : int
        Image size in pixels.

    Returns
    -------
    (height, width, 3) uint8 array
    """
    if width < 16 or height < 16:
        raise ValueError(f"render size must be at least 16 x 16 pixels, got {width} x {height}")
    with BulletScene(world, BulletSceneOptions(self_collisions=False, visual_floor=True)) as scene:
        if len(configurations):
            scene.set_configuration(np.asarray(configurations[0], dtype=float))
        for q in configurations[1:]:
            scene.add_robot_copy(q)
        return scene.render(width, height)


def save_world_render(world: World, path: str | os.PathLike, configurations: Sequence[np.ndarray],
                      **size) -> None:
    """Render (see :func:`render_world`) and write a PNG atomically."""
    from matplotlib.image import imsave

    image = render_world(world, configurations, **size)
    buffer = io.BytesIO()
    imsave(buffer, image, format="png")
    atomic_write_bytes(path, buffer.getvalue())
