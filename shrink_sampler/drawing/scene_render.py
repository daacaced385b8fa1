"""Headless pybullet pictures of a world with the robot in it (the paper's Fig. 2b), and films.

Everything is drawn through :class:`BulletScene`'s own methods (``set_configuration``,
``add_robot_copy``, ``add_floor_line``, ``camera_image``); nothing here calls pybullet.

- :func:`save_run_render`: one PNG per run. On top the whole floor with the robot at the start
  and at every goal, each planned base path as a coloured line on the floor (the colours of
  the top-down drawing) and the arm poses along it as robot copies in the path's colour;
  below, one close-up per start and goal in which the robot is large, from the side that no
  wall hides it from. A title says what the picture shows.
- :func:`save_path_animation`: an animated GIF of the robot executing one planned path.

Paths between waypoints are interpolated as OMPL interpolates them (every coordinate
linearly, the two angles the short way round), so the poses drawn are the poses that were
checked.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from shrink_sampler.atomic_files import atomic_write_bytes
from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
from shrink_sampler.drawing.world_drawing import mission_colour
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES, STATE_DIMENSION, wrap_angle
from shrink_sampler.validation import require_integer
from shrink_sampler.world import World

#: Robot copies drawn along each path, evenly spaced by its length (start and goal not counted).
POSES_ALONG_PATH = 4
#: Camera headings (degrees) a close-up tries; it keeps the one that sees most of its robot.
_CLOSE_UP_YAWS = tuple(range(0, 360, 45))
#: A close-up's camera looks at a point this high above the base's centre, from this far,
#: this steeply: from above the walls (2 m), with the upright arm (1.4 m) in view.
_CLOSE_UP_HEIGHT = 0.75
_CLOSE_UP_DISTANCE = 2.8
_CLOSE_UP_PITCH = -48.0
#: The film's camera follows the robot from this far, this steeply.
_FILM_DISTANCE = 4.0
_FILM_PITCH = -62.0
#: Labels in the overview stand this high above a robot's base.
_MARK_HEIGHT = 1.5
#: The overview looks down steeply, so that walls hide little of the floor.
_OVERVIEW_PITCH = -72.0
_OVERVIEW_YAW = 0.0


def _configuration_array(q, what: str) -> np.ndarray:
    array = np.asarray(q, dtype=float)
    if array.shape != (STATE_DIMENSION,) or not np.isfinite(array).all():
        raise ConfigurationError(f"{what} must be {STATE_DIMENSION} finite numbers, got {np.asarray(q).tolist()}")
    return array


def _path_array(path, what: str) -> np.ndarray:
    array = np.asarray(path, dtype=float)
    if array.ndim != 2 or array.shape[1] != STATE_DIMENSION or len(array) < 1 or not np.isfinite(array).all():
        raise ConfigurationError(f"{what} must be (m >= 1, {STATE_DIMENSION}) finite numbers, got shape {array.shape}")
    return array


def _steps(path: np.ndarray) -> np.ndarray:
    """Differences between consecutive waypoints, angles the short way round (m - 1, 7)."""
    steps = np.diff(path, axis=0)
    for d in CONTINUOUS_JOINT_INDICES:
        steps[:, d] = wrap_angle(steps[:, d])
    return steps


def configurations_along(path: Sequence[Sequence[float]] | np.ndarray, count: int) -> np.ndarray:
    """``count`` configurations evenly spaced along a path by its length, both ends included.

    Parameters
    ----------
    path : (m, 7) array
        Waypoints; between two of them every coordinate moves linearly and the angles the
        short way round, as OMPL interpolates. Spacing is by the Euclidean length of those
        steps in the 7 coordinates.
    count : int
        At least 1 (then the first waypoint alone).

    Returns
    -------
    (count, 7) float array
        Angles wrapped into [-pi, pi).
    """
    path = _path_array(path, "path")
    count = require_integer("count", count, minimum=1)
    if len(path) == 1 or count == 1:
        return np.repeat(path[:1], count, axis=0)
    steps = _steps(path)
    lengths = np.linalg.norm(steps, axis=1)
    along = np.concatenate([[0.0], np.cumsum(lengths)])
    if along[-1] == 0.0:
        return np.repeat(path[:1], count, axis=0)
    wanted = np.linspace(0.0, along[-1], count)
    segment = np.clip(np.searchsorted(along, wanted, side="right") - 1, 0, len(steps) - 1)
    fraction = np.divide(wanted - along[segment], lengths[segment], out=np.zeros(count), where=lengths[segment] > 0)
    result = path[segment] + fraction[:, None] * steps[segment]
    for d in CONTINUOUS_JOINT_INDICES:
        result[:, d] = wrap_angle(result[:, d])
    return result


def _rgba(colour: str, lighten: float = 0.0) -> tuple[float, float, float, float]:
    """A matplotlib colour as pybullet's opaque RGBA, ``lighten`` of the way towards white."""
    from matplotlib.colors import to_rgb

    rgb = np.asarray(to_rgb(colour))
    rgb = rgb + lighten * (1.0 - rgb)
    return (float(rgb[0]), float(rgb[1]), float(rgb[2]), 1.0)


def _best_view(scene: BulletScene, body: int, target: Sequence[float], distance: float, pitch: float) -> float:
    """The camera heading of ``_CLOSE_UP_YAWS`` from which most pixels show ``body``."""
    seen = [(int((scene.camera_image(96, 72, target=target, distance=distance, yaw=yaw, pitch=pitch).bodies
                  == body).sum()), -index, yaw) for index, yaw in enumerate(_CLOSE_UP_YAWS)]
    return max(seen)[2]


def _overview_distance(scene: BulletScene, world: World, aspect: float) -> float:
    """Camera distance of the overview at which the floor and its perimeter walls just fit.

    Found by looking: a point's offset from the image centre shrinks about as 1 / distance,
    so a few tiny renders that project the perimeter's corners settle it.
    """
    xmin, xmax, ymin, ymax = world.bounds
    grow = 0.5 * world.wall_thickness
    corners = [(x, y, z) for x in (xmin - grow, xmax + grow) for y in (ymin - grow, ymax + grow)
               for z in (0.0, world.wall_height)]
    width, height = 64, max(1, round(64 / aspect))
    distance = 1.2 * math.hypot(xmax - xmin, ymax - ymin)
    for _ in range(4):
        image = scene.camera_image(width, height, distance=distance, yaw=_OVERVIEW_YAW, pitch=_OVERVIEW_PITCH)
        offsets = np.abs(image.pixels(corners) / (width, height) * 2.0 - 1.0)
        distance *= float(offsets.max()) / 0.97
    return distance


def _marks(configurations: Sequence[np.ndarray]) -> list[str]:
    """Labels of the start and goals ("S", "G1", ...), one per base position: a goal where the
    start (or an earlier goal) stands is named with it, e.g. "S = G2", and the later ones get ""."""
    names = ["S"] + [f"G{k}" for k in range(1, len(configurations))]
    labels = list(names)
    for k, q in enumerate(configurations):
        for j in range(k):
            if labels[j] and np.hypot(*(q[:2] - configurations[j][:2])) < 0.3:
                labels[j] += f" = {names[k]}"
                labels[k] = ""
                break
    return labels


@dataclass(frozen=True)
class RunRender:
    """The images of :func:`render_run`.

    Attributes
    ----------
    overview : (h, w, 3) uint8 array
        The whole floor.
    marks : (n, 2) float array
        Where, in ``overview``, each configuration's robot stands (pixel column, row of a point
        above its base), to label it.
    close_ups : list of (h, w, 3) uint8 arrays
        One per configuration, the robot large in the middle.
    """

    overview: np.ndarray
    marks: np.ndarray
    close_ups: list[np.ndarray]


def render_run(world: World, configurations: Sequence[np.ndarray] | np.ndarray,
               paths: Sequence[np.ndarray | None] = (), *, width: int = 1280,
               close_up_size: tuple[int, int] = (400, 300)) -> RunRender:
    """Render a run: the overview and one close-up per configuration.

    Parameters
    ----------
    world : World
    configurations : sequence of (7,) arrays
        The start, then the goals (at least one configuration).
    paths : sequence of (m, 7) arrays or None
        Mission k's planned path (from configuration k to k + 1), None when it was not solved;
        at most ``len(configurations) - 1``. Drawn in ``mission_colour(k)``.
    width : int
        Overview width in pixels (its height follows the floor's shape).
    close_up_size : (int, int)
        Width and height of each close-up in pixels.
    """
    configurations = [_configuration_array(q, f"configurations[{k}]") for k, q in enumerate(configurations)]
    if not configurations:
        raise ConfigurationError("a render needs at least one configuration (the start)")
    paths = list(paths)
    if len(paths) > len(configurations) - 1:
        raise ConfigurationError(f"{len(paths)} paths for {len(configurations) - 1} missions")
    checked = [None if p is None else _path_array(p, f"paths[{k}]") for k, p in enumerate(paths)]
    if width < 16 or min(close_up_size) < 16:
        raise ConfigurationError(f"render sizes must be at least 16 pixels, got {width} and {close_up_size}")
    xmin, xmax, ymin, ymax = world.bounds
    # The steep camera sees the floor a little foreshortened; clamped for extreme floors.
    height = int(round(width * min(max(0.9 * (ymax - ymin + 0.6) / (xmax - xmin + 0.6), 0.3), 1.5)))
    with BulletScene(world, BulletSceneOptions(self_collisions=False, visual_floor=True)) as scene:
        scene.set_configuration(configurations[0])
        bodies = [scene.robot] + [scene.add_robot_copy(q) for q in configurations[1:]]
        for k, path in enumerate(checked):
            if path is not None and len(path) >= 2:
                scene.add_floor_line(path[:, :2], _rgba(mission_colour(k)), width=0.06)
        close_ups = []
        for q, body in zip(configurations, bodies):
            target = (float(q[0]), float(q[1]), _CLOSE_UP_HEIGHT)
            yaw = _best_view(scene, body, target, _CLOSE_UP_DISTANCE, _CLOSE_UP_PITCH)
            close_ups.append(scene.render(*close_up_size, target=target, distance=_CLOSE_UP_DISTANCE, yaw=yaw,
                                          pitch=_CLOSE_UP_PITCH))
        # The arm poses along the paths only in the overview: in a close-up they would crowd the robot.
        for k, path in enumerate(checked):
            if path is not None:
                for q in configurations_along(path, POSES_ALONG_PATH + 2)[1:-1]:
                    scene.add_robot_copy(q, rgba=_rgba(mission_colour(k), lighten=0.35))
        image = scene.camera_image(width, height, distance=_overview_distance(scene, world, width / height),
                                   yaw=_OVERVIEW_YAW, pitch=_OVERVIEW_PITCH)
    marks = image.pixels([(q[0], q[1], _MARK_HEIGHT) for q in configurations])
    return RunRender(image.rgb, marks, close_ups)


def _png(figure) -> bytes:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100)  # no tight bounding box: the layout is in pixels
    return buffer.getvalue()


def save_run_render(world: World, path: str | os.PathLike, configurations: Sequence[np.ndarray] | np.ndarray,
                    paths: Sequence[np.ndarray | None] = (), *, title: str,
                    labels: Sequence[str] | None = None) -> Path:
    """Render a run (see :func:`render_run`) with a title and write it as a PNG, atomically.

    Parameters
    ----------
    title : str
        Above the overview.
    labels : sequence of str, optional
        Caption of each close-up (start, then goals); default "start", "G1", "G2", ... The
        overview marks the robots "S", "G1", "G2", ...

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    count = len(configurations)
    labels = list(labels) if labels is not None else ["start"] + [f"G{k}" for k in range(1, count)]
    if len(labels) != count:
        raise ConfigurationError(f"{len(labels)} labels for {count} start and goal configurations")
    rendered = render_run(world, configurations, paths)
    # Laid out in pixels (1 inch = 100 px): title band, overview, a row of close-ups with captions.
    overview_height, width = rendered.overview.shape[:2]
    title_band, gap, caption_band = 46, 8, 26
    columns = max(count, 3)
    close_width = (width - gap * (columns - 1)) / columns
    close_height = close_width * rendered.close_ups[0].shape[0] / rendered.close_ups[0].shape[1]
    total = title_band + overview_height + gap + close_height + caption_band
    figure = Figure(figsize=(width / 100.0, total / 100.0), dpi=100)
    FigureCanvasAgg(figure)

    def axes_at(left: float, top: float, w: float, h: float):
        axes = figure.add_axes((left / width, 1.0 - (top + h) / total, w / width, h / total))
        axes.set_xticks([])
        axes.set_yticks([])
        return axes

    figure.text(0.5, 1.0 - 0.5 * title_band / total, title, ha="center", va="center", fontsize=14)
    top = axes_at(0, title_band, width, overview_height)
    top.imshow(rendered.overview)
    for (column, row), mark in zip(rendered.marks, _marks([np.asarray(q, float) for q in configurations])):
        if not mark:
            continue
        top.text(column, row, mark, ha="center", va="bottom", fontsize=11, fontweight="bold", color="black",
                 bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.8, "edgecolor": "none"})
    top.set_xlim(0, width)
    top.set_ylim(overview_height, 0)
    for k, (image, label) in enumerate(zip(rendered.close_ups, labels)):
        axes = axes_at(k * (close_width + gap), title_band + overview_height + gap, close_width, close_height)
        axes.imshow(image)
        axes.set_xlabel(label, fontsize=10, labelpad=3)
    return atomic_write_bytes(path, _png(figure))


def save_path_animation(world: World, path: str | os.PathLike, mission_path: Sequence[Sequence[float]] | np.ndarray,
                        *, title: str, colour: str = "C0", frames: int = 60, size: tuple[int, int] = (640, 420),
                        frame_ms: int = 80) -> Path:
    """An animated GIF of the robot executing a planned path, rendered headless; written atomically.

    The robot moves at a steady pace (by path length) from the start (a square on the floor)
    to the goal (a cross); the path lies on the floor as a line in ``colour``. The camera follows
    the robot (smoothed, so it glides), looking down steeply from the heading that walls hide it
    least from along the whole path (it can still vanish under a lintel for a moment).

    Parameters
    ----------
    mission_path : (m, 7) array
        The waypoints of the path.
    title : str
        Written on every frame.
    frames : int
        Poses along the path (>= 2); the first and the last are held a little longer.
    size : (int, int)
        Width and height of a frame in pixels.
    frame_ms : int
        Duration of one frame in milliseconds.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    from PIL import Image, ImageDraw, ImageFont

    waypoints = _path_array(mission_path, "mission_path")
    frames = require_integer("frames", frames, minimum=2)
    width, height = size
    if width < 16 or height < 16:
        raise ConfigurationError(f"frame size must be at least 16 x 16 pixels, got {size}")
    poses = configurations_along(waypoints, frames)
    # The camera's target: the base's position averaged over a window of frames, so it glides.
    window = max(1, frames // 8)
    padded = np.concatenate([np.repeat(poses[:1, :2], window, axis=0), poses[:, :2],
                             np.repeat(poses[-1:, :2], window, axis=0)])
    kernel = np.ones(2 * window + 1) / (2 * window + 1)
    targets = np.column_stack([np.convolve(padded[:, 0], kernel, mode="valid"),
                               np.convolve(padded[:, 1], kernel, mode="valid"), np.full(frames, _CLOSE_UP_HEIGHT)])
    images = []
    with BulletScene(world, BulletSceneOptions(self_collisions=False, visual_floor=True)) as scene:
        line = _rgba(colour)
        if len(waypoints) >= 2:
            scene.add_floor_line(waypoints[:, :2], line, width=0.05)
        # The start as a square around the base, the goal as a cross under it (a robot copy
        # there would flicker where the moving robot overlaps it).
        side = 0.3
        x, y = waypoints[0, :2]
        scene.add_floor_line([(x - side, y - side), (x + side, y - side), (x + side, y + side), (x - side, y + side),
                              (x - side, y - side)], line, width=0.04, height=0.03)
        x, y = waypoints[-1, :2]
        scene.add_floor_line([(x - side, y - side), (x + side, y + side)], line, width=0.05, height=0.03)
        scene.add_floor_line([(x - side, y + side), (x + side, y - side)], line, width=0.05, height=0.03)

        def visibility(yaw: float) -> float:
            # Square roots reward headings that never lose the robot over ones that see it
            # best most of the time.
            seen = 0.0
            for q, target in list(zip(poses, targets))[:: max(1, frames // 15)]:
                scene.set_configuration(q)
                seen += math.sqrt((scene.camera_image(96, 64, target=target, distance=_FILM_DISTANCE, yaw=yaw,
                                                      pitch=_FILM_PITCH).bodies == scene.robot).sum())
            return seen

        yaw = max(_CLOSE_UP_YAWS, key=visibility)
        font = ImageFont.load_default(size=max(12, height // 28))
        for index, (q, target) in enumerate(zip(poses, targets)):
            scene.set_configuration(q)
            frame = Image.fromarray(scene.render(width, height, target=target, distance=_FILM_DISTANCE, yaw=yaw,
                                                 pitch=_FILM_PITCH))
            draw = ImageDraw.Draw(frame)
            draw.rectangle((0, 0, width, font.size + 10), fill=(255, 255, 255))
            draw.text((8, 4), f"{title}   {100 * index // (frames - 1):3d} %", fill=(0, 0, 0), font=font)
            images.append(frame.convert("P", palette=Image.Palette.ADAPTIVE, colors=255))
    durations = [frame_ms] * len(images)
    durations[0] = durations[-1] = 12 * frame_ms  # a pause at the start and at the goal
    buffer = io.BytesIO()
    images[0].save(buffer, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0)
    return atomic_write_bytes(path, buffer.getvalue())
