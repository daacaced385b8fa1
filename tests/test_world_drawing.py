"""Tests of the top-down world drawing (Agg only, no pyplot)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.image import imread
from matplotlib.patches import Polygon

from shrink_sampler.drawing.world_drawing import draw_world_top_down, save_world_figure
from shrink_sampler.world import World, generate_world

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def world() -> World:
    return generate_world(41)


def _everything(world: World) -> dict:
    points = world.room_points_array()
    mask = np.zeros((60, 100), dtype=bool)
    mask[10:25, 5:30] = True
    return {
        "base_traces": [np.linspace(points[0], points[1], 25), np.linspace(points[1], points[2], 10)],
        "start": np.concatenate([points[0], np.zeros(5)]),  # a full 7-DOF configuration
        "goals": [points[1], np.concatenate([points[2], np.full(5, 0.3)])],
        "carved": {"mask": mask, "label": "carved base region"},
        "title": "seed 41 with everything",
    }


def test_save_writes_a_png_atomically(world, tmp_path):
    path = save_world_figure(world, tmp_path / "world.png", **_everything(world))
    assert path == tmp_path / "world.png"
    assert path.read_bytes()[:8] == PNG_MAGIC
    assert sorted(p.name for p in tmp_path.iterdir()) == ["world.png"]  # no temp file left
    image = imread(path)
    assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 600
    # The dark perimeter walls and the blue room points are actually painted.
    rgb = image[..., :3]
    assert np.any(np.all(rgb < 0.2, axis=-1))
    blue = (rgb[..., 2] > 0.6) & (rgb[..., 0] < 0.3)
    assert np.count_nonzero(blue) > 20


def test_save_replaces_an_existing_png(world, tmp_path):
    path = tmp_path / "world.png"
    path.write_bytes(b"old")
    save_world_figure(world, path)
    assert path.read_bytes()[:8] == PNG_MAGIC


def test_drawing_holds_every_box_gate_point_and_overlay(world):
    ax = draw_world_top_down(world, **_everything(world))
    polygons = [patch for patch in ax.patches if isinstance(patch, Polygon)]
    assert len(polygons) == len(world.boxes)
    texts = [text.get_text() for text in ax.texts]
    for gate in world.gates:
        assert f"{gate.lintel_height:.2f} m" in texts
    for room in range(world.room_count):
        assert str(room) in texts
    assert "G1" in texts and "G2" in texts
    assert len(ax.images) == 1  # the carved mask
    assert ax.get_title() == "seed 41 with everything"
    legend_labels = [text.get_text() for text in ax.get_legend().get_texts()]
    for label in ("carved base region", "room point", "start", "goal", "path 1", "path 2"):
        assert label in legend_labels
    trace_lines = [line for line in ax.lines if line.get_label().startswith("path")]
    assert len(trace_lines) == 2 and trace_lines[0].get_color() != trace_lines[1].get_color()
    xmin, xmax, ymin, ymax = world.bounds
    assert ax.get_xlim()[0] < xmin and ax.get_xlim()[1] > xmax
    assert ax.get_ylim()[0] < ymin and ax.get_ylim()[1] > ymax


def test_draws_into_a_given_axes(world):
    figure = Figure(figsize=(6, 4))
    FigureCanvasAgg(figure)
    ax = figure.add_subplot(1, 2, 2)
    assert draw_world_top_down(world, ax=ax) is ax
    assert ax.get_title() == "world seed 41, 6 rooms"
    assert len(ax.images) == 0


@pytest.mark.parametrize(
    ("keywords", "message"),
    [
        ({"base_traces": [np.zeros(5)]}, r"base_traces\[0\]"),
        ({"base_traces": [np.zeros((0, 2))]}, r"base_traces\[0\]"),
        ({"start": [1.0]}, "start"),
        ({"start": [np.nan, 0.0]}, "start"),
        ({"goals": [[0.0, 0.0], [[1.0, 2.0]]]}, r"goals\[1\]"),
        ({"carved": {"mask": np.zeros((4, 4))}}, "mask"),
        ({"carved": {"mask": np.zeros(4, dtype=bool)}}, "mask"),
        ({"carved": {"mask": np.zeros((4, 4), dtype=bool), "label": 3}}, "label"),
        ({"carved": np.zeros((4, 4), dtype=bool)}, "carved"),
    ],
)
def test_bad_drawing_input_raises_value_error(world, keywords, message):
    with pytest.raises(ValueError, match=message):
        draw_world_top_down(world, **keywords)


def test_save_refuses_an_axes_and_a_non_world(world, tmp_path):
    with pytest.raises(ValueError, match="ax"):
        save_world_figure(world, tmp_path / "x.png", ax=object())
    with pytest.raises(ValueError, match="World"):
        draw_world_top_down(world.to_dict())  # type: ignore[arg-type]


@pytest.mark.slow
def test_drawing_never_touches_pyplot(tmp_path):
    code = (
        "import sys\n"
        "from shrink_sampler.world import WorldOptions, generate_world\n"
        "from shrink_sampler.drawing.world_drawing import save_world_figure\n"
        f"save_world_figure(generate_world(3, WorldOptions(rooms=3)), {str(tmp_path / 'w.png')!r})\n"
        "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot was imported'\n"
    )
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
    environment.pop("MPLBACKEND", None)
    subprocess.run([sys.executable, "-c", code], check=True, env=environment, timeout=120)
    assert (tmp_path / "w.png").read_bytes()[:8] == PNG_MAGIC


def test_every_path_is_in_the_legend_in_its_colour_and_unsolved_ones_are_marked(world):
    from matplotlib.colors import to_rgba

    from shrink_sampler.drawing.world_drawing import mission_colour

    points = world.room_points_array()
    labels = ["mission 1: start to G1", "mission 2: G1 to G2", "mission 3: G2 to G3"]
    ax = draw_world_top_down(world, base_traces=[np.linspace(points[0], points[1], 5), None,
                                                 np.linspace(points[2], points[3], 5)], trace_labels=labels)
    legend = {text.get_text(): line for text, line in zip(ax.get_legend().get_texts(), ax.get_legend().get_lines())}
    assert {"mission 1: start to G1", "mission 2: G1 to G2: not solved", "mission 3: G2 to G3"} <= set(legend)
    for k, label in enumerate(["mission 1: start to G1", "mission 2: G1 to G2: not solved", "mission 3: G2 to G3"]):
        assert to_rgba(legend[label].get_color())[:3] == to_rgba(mission_colour(k))[:3]
    # Only the solved ones are drawn on the floor, each in its mission's colour.
    drawn = {line.get_label(): line for line in ax.lines if line.get_label().startswith("mission")}
    assert set(drawn) == {labels[0], labels[2]}
    np.testing.assert_allclose(drawn[labels[2]].get_xydata(), np.linspace(points[2], points[3], 5))
    assert to_rgba(drawn[labels[2]].get_color())[:3] == to_rgba(mission_colour(2))[:3]
    with pytest.raises(ValueError, match="trace_labels has 1 labels for 3"):
        draw_world_top_down(world, base_traces=[points[:2], None, points[:2]], trace_labels=["one"])


def test_a_very_long_floor_gets_a_figure_matplotlib_can_save(tmp_path):
    from shrink_sampler.world import WorldOptions

    long_world = generate_world(3, WorldOptions(rooms=2, width=2.0, length=60.0))
    path = save_world_figure(long_world, tmp_path / "long.png")
    assert imread(path).shape[0] <= 40 * 120
