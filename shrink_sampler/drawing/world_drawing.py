"""Top-down drawings of a :class:`~shrink_sampler.world.World` (like the paper's Fig. 2a).

Only the object-oriented matplotlib API is used (``matplotlib.figure.Figure`` with the Agg
canvas), never ``pyplot``: no display is needed and no global figure state is touched, so
drawings can be made from worker processes and tests alike. matplotlib is imported inside the
functions so that importing this module stays cheap.
"""

from __future__ import annotations

import os
import pathlib
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from shrink_sampler.atomic_files import atomic_write
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.validation import require_bool
from shrink_sampler.world import World

if TYPE_CHECKING:  # pragma: no cover - typing only
    from matplotlib.axes import Axes

__all__ = ["draw_world_top_down", "mission_colour", "save_world_figure"]

_WALL_COLOUR = "#555555"
_PERIMETER_COLOUR = "#222222"
_LINTEL_COLOUR = "#d9a441"
_ROOM_POINT_COLOUR = "tab:blue"
_START_COLOUR = "tab:green"
_GOAL_COLOUR = "tab:red"
_CARVED_COLOUR = "tab:purple"


def mission_colour(index: int) -> str:
    """The colour of path ``index`` (0-based) in every picture: matplotlib's cycle C0..C9."""
    return f"C{index % 10}"


def _floor_position(value: Any, field: str) -> np.ndarray:
    """The base position (2,) from a position (2,) or a full configuration (>= 2,)."""
    array = np.asarray(value, dtype=float)
    if array.ndim != 1 or array.shape[0] < 2:
        raise ConfigurationError(f"{field} must be a base position (2,) or a configuration, got shape {array.shape}")
    if not np.all(np.isfinite(array[:2])):
        raise ConfigurationError(f"{field} must be finite, got {array[:2]}")
    return array[:2]


def _checked_traces(base_traces: Sequence[Any]) -> list[np.ndarray | None]:
    traces: list[np.ndarray | None] = []
    for k, trace in enumerate(base_traces):
        if trace is None:
            traces.append(None)
            continue
        array = np.asarray(trace, dtype=float)
        if array.ndim != 2 or array.shape[1] < 2 or array.shape[0] < 1:
            raise ConfigurationError(f"base_traces[{k}] must have shape (n, 2) (or (n, >=2)) or be None, "
                                     f"got {array.shape}")
        traces.append(array[:, :2])
    return traces


def _checked_carved(carved: Mapping[str, Any] | None) -> tuple[np.ndarray, str] | None:
    if carved is None:
        return None
    if not isinstance(carved, Mapping) or "mask" not in carved:
        raise ConfigurationError('carved must be a dict {"mask": (ny, nx) bool array, "label": str}')
    mask = np.asarray(carved["mask"])
    if mask.ndim != 2 or mask.dtype != bool or mask.size == 0:
        raise ConfigurationError(f"carved['mask'] must be a non-empty 2-D bool array, got {mask.dtype} {mask.shape}")
    label = carved.get("label", "carved")
    if not isinstance(label, str):
        raise ConfigurationError(f"carved['label'] must be a str, got {type(label).__name__}")
    return mask, label


def _readable_degrees(yaw: float) -> float:
    """A text angle along ``yaw`` that never reads upside down, degrees in (-90, 90]."""
    degrees = float(np.degrees(yaw)) % 180.0
    return degrees - 180.0 if degrees > 90.0 else degrees


def draw_world_top_down(
    world: World,
    *,
    base_traces: Sequence[np.ndarray | None] = (),
    trace_labels: Sequence[str] | None = None,
    start: np.ndarray | Sequence[float] | None = None,
    goals: Sequence[np.ndarray | Sequence[float]] = (),
    carved: Mapping[str, Any] | None = None,
    title: str | None = None,
    ax: Axes | None = None,
    show_ids: bool = False,
) -> Axes:
    """Draw a world seen from above, with optional paths, start, goals and a carved region.

    Parameters
    ----------
    world : World
    base_traces : sequence of ndarray, each shape (n, 2), or None
        Base positions along each path (extra columns, e.g. full configurations (n, 7), are
        ignored); path k in ``mission_colour(k)``. None stands for a path that was not found:
        it is listed in the legend, marked "not solved", and nothing is drawn.
    trace_labels : sequence of str, optional
        Legend label of each entry of ``base_traces``; default "path 1", "path 2", ... (just
        "path" for a single one).
    start : array_like, shape (2,) or (7,), optional
        Start base position, or a start configuration (its first two entries are used).
    goals : sequence of array_like, each shape (2,) or (7,)
        Goal base positions or configurations; drawn numbered G1, G2, ...
    carved : dict, optional
        ``{"mask": (ny, nx) bool array, "label": str}``: a region over the world's bounds
        (row 0 at ymin, column 0 at xmin) drawn semi-transparently, e.g. the carved base region.
    title : str, optional
        Axes title; defaults to the world's seed and room count.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new Agg-backed figure is made if omitted.
    show_ids : bool
        Write each box's and gate's id (what world edits name them by) in small type on it;
        lintels are named by their gate, so only walls, perimeter walls and gates are labelled.

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on (``ax.figure`` is its figure).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    if not isinstance(world, World):
        raise ConfigurationError(f"world must be a World, got {type(world).__name__}")
    traces = _checked_traces(base_traces)
    if trace_labels is None:
        labels = [f"path {k + 1}" if len(traces) > 1 else "path" for k in range(len(traces))]
    else:
        labels = [str(label) for label in trace_labels]
        if len(labels) != len(traces):
            raise ConfigurationError(f"trace_labels has {len(labels)} labels for {len(traces)} base traces")
    start_xy = None if start is None else _floor_position(start, "start")
    goal_xys = [_floor_position(goal, f"goals[{k}]") for k, goal in enumerate(goals)]
    carved_checked = _checked_carved(carved)

    own_figure = ax is None
    if ax is None:
        xmin, xmax, ymin, ymax = world.bounds
        aspect = (ymax - ymin) / (xmax - xmin)
        # Wide enough for the legend beside the floor, tall enough for the floor at equal scale
        # (up to 40 inches: a floor far longer than wide is drawn narrower instead).
        figure = Figure(figsize=(12.0, min(max(3.5, 9.0 * aspect + 1.2), 40.0)), dpi=100)
        FigureCanvasAgg(figure)
        ax = figure.add_subplot(1, 1, 1)

    xmin, xmax, ymin, ymax = world.bounds
    legend_handles: list[Any] = []

    if carved_checked is not None:
        mask, label = carved_checked
        from matplotlib.colors import ListedColormap

        # Masked cells are transparent, so only the carved cells tint the floor.
        ax.imshow(
            np.ma.masked_where(~mask, np.ones(mask.shape)),
            extent=(xmin, xmax, ymin, ymax),
            origin="lower",
            cmap=ListedColormap([_CARVED_COLOUR]),
            alpha=0.35,
            interpolation="nearest",
            zorder=1,
        )
        legend_handles.append(Patch(facecolor=_CARVED_COLOUR, alpha=0.35, label=label))

    for box in world.boxes:
        if box.kind == "lintel":
            # A lintel does not stop the base; it is drawn as a light outline over the gate.
            patch = Polygon(box.footprint_corners(), closed=True, facecolor=_LINTEL_COLOUR,
                            alpha=0.25, edgecolor="none", zorder=2)
        else:
            colour = _PERIMETER_COLOUR if box.kind == "perimeter" else _WALL_COLOUR
            patch = Polygon(box.footprint_corners(), closed=True, facecolor=colour,
                            edgecolor=colour, linewidth=0.5, zorder=3)
        ax.add_patch(patch)
    if require_bool("show_ids", show_ids):
        for box, box_id in zip(world.boxes, world.box_ids):
            if box.kind != "lintel":
                ax.text(box.center[0], box.center[1], box_id, fontsize=4.5, color="white", ha="center",
                        va="center", rotation=_readable_degrees(box.yaw), rotation_mode="anchor", zorder=6)
        for gate, gate_id in zip(world.gates, world.gate_ids):
            normal = np.array([-np.sin(gate.yaw), np.cos(gate.yaw)])
            at = np.array(gate.center) - 0.12 * normal
            ax.text(at[0], at[1], gate_id, fontsize=5, color="#7a5410", ha="center", va="center", zorder=6)

    for gate in world.gates:
        ends = gate.endpoints()
        ax.plot(ends[:, 0], ends[:, 1], linestyle=":", color=_LINTEL_COLOUR, linewidth=2.0, zorder=4)
        normal = np.array([-np.sin(gate.yaw), np.cos(gate.yaw)])
        label_at = np.array(gate.center) + 0.12 * normal
        ax.text(label_at[0], label_at[1], f"{gate.lintel_height:.2f} m", fontsize=7, color="#7a5410",
                ha="center", va="center", zorder=6,
                bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.7, "edgecolor": "none"})
    if world.gates:
        legend_handles.append(Line2D([], [], linestyle=":", color=_LINTEL_COLOUR, linewidth=2.0,
                                     label="gate (lintel height)"))

    room_points = world.room_points_array()
    ax.scatter(room_points[:, 0], room_points[:, 1], s=18, color=_ROOM_POINT_COLOUR, zorder=5)
    for room, (x, y) in enumerate(room_points):
        ax.annotate(str(room), (x, y), xytext=(4, 4), textcoords="offset points", fontsize=8,
                    color=_ROOM_POINT_COLOUR, zorder=6)
    legend_handles.append(Line2D([], [], marker="o", linestyle="none", color=_ROOM_POINT_COLOUR,
                                 markersize=5, label="room point"))

    for k, (trace, label) in enumerate(zip(traces, labels)):
        colour = mission_colour(k)
        if trace is None:
            # Every path has its line in the legend, so the colours keep their meaning.
            legend_handles.append(Line2D([], [], color=colour, linewidth=1.6, linestyle=(0, (1, 2)), alpha=0.6,
                                         label=f"{label}: not solved"))
            continue
        ax.plot(trace[:, 0], trace[:, 1], color=colour, linewidth=1.6, alpha=0.9, zorder=7, label=label)
        legend_handles.append(Line2D([], [], color=colour, linewidth=1.6, label=label))

    if start_xy is not None:
        ax.scatter([start_xy[0]], [start_xy[1]], marker="*", s=180, color=_START_COLOUR,
                   edgecolor="black", linewidth=0.6, zorder=10)  # above a goal in the same room
        legend_handles.append(Line2D([], [], marker="*", linestyle="none", color=_START_COLOUR,
                                     markeredgecolor="black", markersize=11, label="start"))
    for k, goal_xy in enumerate(goal_xys):
        ax.scatter([goal_xy[0]], [goal_xy[1]], marker="X", s=90, color=_GOAL_COLOUR,
                   edgecolor="black", linewidth=0.6, zorder=8)
        ax.annotate(f"G{k + 1}", (goal_xy[0], goal_xy[1]), xytext=(5, -11), textcoords="offset points",
                    fontsize=9, fontweight="bold", color=_GOAL_COLOUR, zorder=9)
    if goal_xys:
        legend_handles.append(Line2D([], [], marker="X", linestyle="none", color=_GOAL_COLOUR,
                                     markeredgecolor="black", markersize=8, label="goal"))

    margin = 2.0 * world.wall_thickness
    ax.set_xlim(xmin - margin, xmax + margin)
    ax.set_ylim(ymin - margin, ymax + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title if title is not None else f"world seed {world.seed}, {world.room_count} rooms")
    ax.legend(handles=legend_handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              borderaxespad=0.0)
    if own_figure:
        # A caller's figure keeps the caller's layout.
        ax.figure.tight_layout()
    return ax


def save_world_figure(world: World, path: str | os.PathLike[str], *, dpi: int = 120, **kw: Any) -> pathlib.Path:
    """Draw a world (see :func:`draw_world_top_down` for ``kw``) and write it as a PNG, atomically.

    Parameters
    ----------
    world : World
    path : str or os.PathLike
        Output file; written via a temporary file in the same folder and ``os.replace``.
    dpi : int
        Resolution of the PNG.
    **kw
        Keyword arguments of :func:`draw_world_top_down` (except ``ax``).

    Returns
    -------
    pathlib.Path
        The path written.
    """
    if "ax" in kw:
        raise ConfigurationError("save_world_figure draws its own figure; do not pass ax")
    path = pathlib.Path(path)
    axes = draw_world_top_down(world, **kw)
    # Agg renders to the open temporary file; atomic_write renames it only once complete.
    return atomic_write(
        path, lambda stream: axes.figure.savefig(stream, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.1)
    )
