"""Geometry on the floor plane: distances to rotated rectangles and occupancy grids.

Pure numpy. A rectangle is given by its centre, its half extents along its own axes and its
yaw (counter-clockwise from the x axis); every function takes the points' x and y as separate
arrays of any (equal) shape, so callers that hold coordinates column by column (the tree's
regions) need not stack them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the model imports this module
    from shrink_sampler.world.model import Box

__all__ = ["blocked_grid", "grid_shape", "rectangle_distance", "rectangle_signed_distance"]


def _excess(
    x: np.ndarray, y: np.ndarray, center: Sequence[float], half_extents: Sequence[float], yaw: float
) -> tuple[np.ndarray, np.ndarray]:
    """How far points lie beyond the rectangle's half extents along its two axes (negative within)."""
    cos_yaw, sin_yaw = math.cos(yaw), math.sin(yaw)
    dx, dy = x - center[0], y - center[1]
    # Rotate into the rectangle's frame, where it is axis-aligned and centred.
    excess_x = np.abs(dx * cos_yaw + dy * sin_yaw) - half_extents[0]
    excess_y = np.abs(-dx * sin_yaw + dy * cos_yaw) - half_extents[1]
    return excess_x, excess_y


def rectangle_distance(
    x: np.ndarray, y: np.ndarray, center: Sequence[float], half_extents: Sequence[float], yaw: float
) -> np.ndarray:
    """Euclidean distance from points to a rotated rectangle, 0 inside.

    Parameters
    ----------
    x, y : ndarray, same shape
        Point coordinates.
    center : (float, float)
    half_extents : (float, float)
        Half side lengths along the rectangle's own axes.
    yaw : float
        Rotation of the rectangle, radians.

    Returns
    -------
    ndarray, the shape of ``x``
    """
    excess_x, excess_y = _excess(x, y, center, half_extents, yaw)
    return np.hypot(np.maximum(excess_x, 0.0), np.maximum(excess_y, 0.0))


def rectangle_signed_distance(
    x: np.ndarray, y: np.ndarray, center: Sequence[float], half_extents: Sequence[float], yaw: float
) -> np.ndarray:
    """Signed distance from points to a rotated rectangle: as :func:`rectangle_distance`
    outside, minus the distance to the nearest side inside."""
    excess_x, excess_y = _excess(x, y, center, half_extents, yaw)
    outside = np.hypot(np.maximum(excess_x, 0.0), np.maximum(excess_y, 0.0))
    inside = np.minimum(np.maximum(excess_x, excess_y), 0.0)
    return outside + inside


def grid_shape(bounds: tuple[float, float, float, float], resolution: float) -> tuple[int, int]:
    """Cells (ny, nx) of the grid of ``resolution`` m cells that covers ``bounds`` (see :func:`blocked_grid`)."""
    xmin, xmax, ymin, ymax = bounds
    nx = max(1, int(math.ceil((xmax - xmin) / resolution - 1e-9)))
    ny = max(1, int(math.ceil((ymax - ymin) / resolution - 1e-9)))
    return ny, nx


def blocked_grid(
    boxes: Iterable[Box], bounds: tuple[float, float, float, float], resolution: float, inflation: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid cells (cell centres) closer than ``inflation`` to any box footprint.

    Parameters
    ----------
    boxes : iterable of Box
    bounds : (xmin, xmax, ymin, ymax)
        The floor the grid covers, metres.
    resolution : float
        Cell size, metres.
    inflation : float
        Metres around each footprint that count as blocked.

    Returns
    -------
    blocked : ndarray of bool, shape (ny, nx)
    xs : ndarray, shape (nx,)
        Cell-centre x coordinates.
    ys : ndarray, shape (ny,)
        Cell-centre y coordinates.
    """
    xmin, xmax, ymin, ymax = bounds
    ny, nx = grid_shape(bounds, resolution)
    xs = xmin + (np.arange(nx) + 0.5) * resolution
    ys = ymin + (np.arange(ny) + 0.5) * resolution
    blocked = np.zeros((ny, nx), dtype=bool)
    for box in boxes:
        # Only the window the inflated footprint can reach is evaluated: walls are thin and long.
        corners = box.footprint_corners()
        low = corners.min(axis=0) - inflation
        high = corners.max(axis=0) + inflation
        i0 = max(0, int(math.floor((low[0] - xmin) / resolution)))
        i1 = min(nx, int(math.ceil((high[0] - xmin) / resolution)) + 1)
        j0 = max(0, int(math.floor((low[1] - ymin) / resolution)))
        j1 = min(ny, int(math.ceil((high[1] - ymin) / resolution)) + 1)
        if i0 >= i1 or j0 >= j1:
            continue
        grid_x, grid_y = np.meshgrid(xs[i0:i1], ys[j0:j1])
        distance = box.footprint_distance(np.stack([grid_x, grid_y], axis=-1))
        blocked[j0:j1, i0:i1] |= distance < inflation
    return blocked, xs, ys
