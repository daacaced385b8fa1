"""The pybullet pictures of runs: path interpolation, the run render and the film."""

from __future__ import annotations

import io

import numpy as np
import pytest

from shrink_sampler.drawing.scene_render import (
    configurations_along,
    render_run,
    save_path_animation,
    save_run_render,
)
from shrink_sampler.drawing.world_drawing import mission_colour
from shrink_sampler.robot.model import wrap_angle


def _reference_along(path: np.ndarray, count: int) -> np.ndarray:
    """Independent: unwrap the angles over the whole path, then interpolate every coordinate
    by cumulative Euclidean length with np.interp, then wrap again."""
    unwrapped = path.copy()
    for d in (2, 6):
        unwrapped[:, d] = np.unwrap(path[:, d])
    lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(unwrapped, axis=0), axis=1))])
    wanted = np.linspace(0.0, lengths[-1], count)
    result = np.column_stack([np.interp(wanted, lengths, unwrapped[:, d]) for d in range(7)])
    for d in (2, 6):
        result[:, d] = wrap_angle(result[:, d])
    return result


def test_configurations_along_a_path_follow_its_segments_evenly():
    rng = np.random.default_rng(4)
    path = rng.uniform(-3, 3, size=(5, 7))
    path[:, 2] = [3.0, -3.0, 2.9, -2.9, 0.0]  # yaw crosses +-pi the short way
    path[:, 6] = [-3.1, 3.1, 0.0, 1.0, -3.0]
    for count in (2, 7, 40):
        along = configurations_along(path, count)
        np.testing.assert_allclose(along, _reference_along(path, count), atol=1e-9)
        np.testing.assert_allclose(along[[0, -1]], _reference_along(path, 2), atol=1e-9)
    assert configurations_along(path[:1], 3).tolist() == [path[0].tolist()] * 3
    with pytest.raises(ValueError, match="count"):
        configurations_along(path, 0)
    with pytest.raises(ValueError, match="path"):
        configurations_along(np.zeros((3, 6)), 2)


def _paths(world):
    points = world.room_points_array()
    straight = np.zeros((2, 7))
    straight[:, :2] = points[0], points[0] + (0.3, 0.0)
    other = np.zeros((3, 7))
    other[:, :2] = points[1], points[1] + (0.0, 0.3), points[1] + (0.3, 0.3)
    return straight, other


def test_run_render_shows_each_path_in_its_colour_and_the_robots(world41):
    straight, other = _paths(world41)
    configurations = [straight[0], straight[-1], other[-1]]
    drawn = render_run(world41, configurations, [straight, None], width=320, close_up_size=(96, 72))
    alone = render_run(world41, configurations, [None, None], width=320, close_up_size=(96, 72))
    assert drawn.overview.shape == alone.overview.shape and drawn.overview.shape[1] == 320
    assert len(drawn.close_ups) == 3 and drawn.close_ups[0].shape == (72, 96, 3)
    assert drawn.marks.shape == (3, 2)
    assert (drawn.overview != alone.overview).any(axis=-1).sum() > 30  # the path and its poses
    changed = drawn.overview[(drawn.overview != alone.overview).any(axis=-1)].astype(float)
    # The line on the floor is drawn in mission 1's colour (blue, C0): blue dominates what changed.
    from matplotlib.colors import to_rgb

    blue = np.asarray(to_rgb(mission_colour(0)))
    assert blue[2] > blue[0] and changed.mean(axis=0)[2] > changed.mean(axis=0)[0]
    # Another path gives another picture.
    moved = render_run(world41, configurations, [None, other], width=320, close_up_size=(96, 72))
    assert (moved.overview != drawn.overview).any()
    # The overview looks along +y with x to the right: the marks' columns follow the robots' x.
    xs = np.array([q[0] for q in configurations])
    assert (np.argsort(drawn.marks[:, 0]) == np.argsort(xs)).all()
    assert ((drawn.marks >= 0) & (drawn.marks < drawn.overview.shape[1::-1])).all()
    with pytest.raises(ValueError, match="2 paths for 1 missions"):
        render_run(world41, configurations[:2], [straight, None])


def test_saved_run_render_is_one_png_with_a_title(world41, tmp_path):
    from matplotlib.image import imread

    straight, other = _paths(world41)
    path = save_run_render(world41, tmp_path / "run.png", [straight[0], straight[-1], other[-1]],
                           [straight, other], title="a title")
    image = imread(path)
    assert image.shape[1] == 1280 and image.shape[0] > 900
    with pytest.raises(ValueError, match="labels"):
        save_run_render(world41, tmp_path / "bad.png", [straight[0], straight[-1]], [straight], title="t",
                        labels=["start"])
    assert not (tmp_path / "bad.png").exists()


def test_path_film_moves_the_robot_along_the_path(world41, tmp_path):
    from PIL import Image

    straight, other = _paths(world41)
    path = save_path_animation(world41, tmp_path / "film.gif", other, title="film", frames=6, size=(160, 100))
    film = Image.open(io.BytesIO(path.read_bytes()))
    assert film.format == "GIF" and film.n_frames == 6 and film.size == (160, 100)
    frames = []
    for index in range(film.n_frames):
        film.seek(index)
        frames.append(np.asarray(film.convert("RGB"), dtype=int))
    assert all((a != b).any() for a, b in zip(frames, frames[1:]))  # the robot (and camera) move
    with pytest.raises(ValueError, match="frames"):
        save_path_animation(world41, tmp_path / "no.gif", other, title="t", frames=1)
