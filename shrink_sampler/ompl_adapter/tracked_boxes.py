"""Checks of the boxes a drop-in sampler is asked to carve, with messages that name the axis."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter.real_layout import RealCoordinate

__all__ = ["axis_name", "refuse_box", "projected_box"]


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
