"""Checks of the boxes a drop-in sampler is asked to carve, with messages that name the axis."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter.real_layout import RealCoordinate

__all__ = ["axis_name", "refuse_box", "projected_box", "too_small_message"]


def axis_name(coordinate: RealCoordinate) -> str:
    return f"tracked index {coordinate.index} ({coordinate.path})"


def refuse_box(coordinates: Sequence[RealCoordinate], low_list: list[float], high_list: list[float]) -> None:
    """Raise ConfigurationError naming the first axis on which the box is wrong (NaN, low > high
    off an angle, or outside the bounds)."""
    for coordinate, low_a, high_a in zip(coordinates, low_list, high_list):
        if math.isnan(low_a) or math.isnan(high_a):
            raise ConfigurationError(f"box bound of {axis_name(coordinate)} is NaN: low={low_a}, high={high_a}")
        if coordinate.periodic:
            continue
        if low_a > high_a:
            raise ConfigurationError(f"box of {axis_name(coordinate)} has low {low_a:.6g} > high {high_a:.6g} "
                                     "(only SO(2) angles wrap)")
        if high_a < coordinate.low or low_a > coordinate.high:
            raise ConfigurationError(f"box [{low_a:.6g}, {high_a:.6g}] of {axis_name(coordinate)} lies outside "
                                     f"its bounds [{coordinate.low:.6g}, {coordinate.high:.6g}]")


def projected_box(layout: Sequence[RealCoordinate], tracked: Sequence[int], low: np.ndarray,
                  high: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A box over every real of the layout, as a box of the tracked reals.

    Sound only when the box spans every untracked real's whole range: the tree removes a
    box of tracked reals for all values of the others.
    """
    partial = []
    for c in layout:
        if c.index in tracked:
            continue
        whole = (high[c.index] - low[c.index] >= 2 * math.pi) if c.periodic else (
            low[c.index] <= c.low and high[c.index] >= c.high)
        if not whole:
            partial.append(f"{c.index} ({c.path}): [{low[c.index]:.6g}, {high[c.index]:.6g}] of "
                           f"[{c.low:.6g}, {c.high:.6g}]")
    if partial:
        raise ConfigurationError(
            f"a box over all {len(layout)} reals covers the untracked reals only in part "
            f"({'; '.join(partial)}), and the tree removes a box of the tracked reals {list(tracked)} for "
            f"every value of the others; pass low[{list(tracked)}], high[{list(tracked)}] only if every "
            f"state in that slice collides whatever the untracked reals are")
    index = list(tracked)
    return low[index], high[index]


def too_small_message(coordinates: Sequence[RealCoordinate], depth: int, low: list[float], high: list[float]) -> str:
    """Why ``carve_box(low, high)`` removed nothing, with the cell size and the depth that would resolve it."""
    tree_low = np.array([c.low for c in coordinates])
    tree_high = np.array([c.high for c in coordinates])
    low, high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
    span = tree_high - tree_low
    width = np.maximum(np.minimum(high, tree_high) - np.maximum(low, tree_low), 0.0)
    # A box of width w holds a whole voxel of any alignment once the voxel is at most w / 2.
    needed = [int(math.ceil(math.log2(2 * span[a] / width[a]))) if width[a] > 0 else None
              for a in range(len(coordinates))]
    needed_depth = None if None in needed else max(needed)
    limit = 62 // len(coordinates)
    advice = (f"depth={needed_depth} would resolve boxes this size" + ("" if needed_depth <= limit else
              f", beyond this sampler's limit of {limit} for {len(coordinates)} tracked reals")
              if needed_depth is not None else "a box of zero width never removes anything")
    cells = ", ".join(f"{c.path}: {v:.4g}" for c, v in zip(coordinates, span / 2**depth))
    return (f"carve_box({low.tolist()}, {high.tolist()}) removes nothing: it holds no whole cell of the tree "
            f"(cell size at depth {depth}: {cells}); {advice}. Such boxes are counted in "
            f"sampler.small_boxes; this warning is given once.")
