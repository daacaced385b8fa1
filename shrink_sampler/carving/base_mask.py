"""Which base positions a tree has carved, on a grid over the floor (for pictures)."""

from __future__ import annotations

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["carved_base_mask"]


def carved_base_mask(tree: SampleSpaceTree, tracked: tuple[str, ...], bounds: tuple[float, float, float, float],
                     resolution: int = 400) -> np.ndarray:
    """Which base positions are carved, on a grid over the floor.

    Parameters
    ----------
    tree : SampleSpaceTree
        Over the joints ``tracked`` (base_x and base_y among them).
    bounds : (xmin, xmax, ymin, ymax)
        The floor.
    resolution : int
        Cells along x; y gets as many as keep the cells square.

    Returns
    -------
    (ny, resolution) bool array
        Row 0 at ymin, column 0 at xmin; True where the cell centre's base position is
        removed. With yaw tracked too, the answer for yaw 0 (carving never depends on yaw).
    """
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 1:
        raise ConfigurationError(f"resolution must be a positive integer, got {resolution!r}")
    xmin, xmax, ymin, ymax = bounds
    ny = max(int(resolution * (ymax - ymin) / (xmax - xmin)), 1)
    xs = xmin + (np.arange(resolution) + 0.5) * (xmax - xmin) / resolution
    ys = ymin + (np.arange(ny) + 0.5) * (ymax - ymin) / ny
    grid_x, grid_y = np.meshgrid(xs, ys)
    points = np.zeros((grid_x.size, len(tracked)))
    points[:, tracked.index("base_x")] = grid_x.ravel()
    points[:, tracked.index("base_y")] = grid_y.ravel()
    return ~tree.is_free(points).reshape(grid_x.shape)
