"""Carving's memory is estimated before allocating: too fine a depth, or too large a carve, is refused."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.tree import SampleSpaceTree
from shrink_sampler.tree.memory_budget import BYTES_PER_BOUNDARY_CELL, carve_bytes, check_depth


def test_depth_31_on_two_axes_is_refused_with_the_estimate_before_allocating():
    tracemalloc.start()
    with pytest.raises(ConfigurationError) as refused:
        SampleSpaceTree(np.zeros(2), np.ones(2), 31)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    message = str(refused.value)
    # Two faces of 2**31 + 1 cells each, at 512 bytes a cell: 2 TiB.
    assert "depth 31 on 2 axes" in message and "2,048.0 GiB" in message and "use depth 20 or less" in message
    assert peak < 2**20  # nothing of the tree was allocated


@pytest.mark.parametrize(("d", "depth"), [(1, 62), (2, 20), (3, 9), (4, 8), (6, 8), (6, 10)])
def test_the_depths_the_project_and_its_scenarios_use_are_accepted(d, depth):
    check_depth(d, depth)


@pytest.mark.parametrize(("d", "depth", "lo", "hi"), [
    (2, 12, 1e-7, 1.0),        # one face per axis inside the tree, spanning it
    (2, 14, 0.3 + 1e-7, 0.36),  # a small box: four faces
    (3, 7, 1e-7, 1.0),
    (4, 5, 0.1 + 1e-7, 0.8),
    (6, 3, 1e-7, 1.0),
])
def test_the_estimate_bounds_the_measured_peak(d, depth, lo, hi):
    tree = SampleSpaceTree(np.zeros(d), np.ones(d), depth)
    box_lo, box_hi = np.full(d, lo), np.full(d, hi)
    estimate = carve_bytes([(box_lo, box_hi)], tree.low, tree.high, tree.voxel_size)
    tracemalloc.start()
    removed = tree.carve_box(box_lo, box_hi)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert removed > 0
    assert peak <= estimate, (peak, estimate)
    # And it is an estimate, not a blanket refusal: within a small factor of what was used.
    assert estimate <= 8 * peak + 64 * BYTES_PER_BOUNDARY_CELL


def test_a_carve_over_the_budget_is_refused_and_changes_nothing():
    # Without the check this carve asks numpy for 7.8 GiB at once (measured).
    tree = SampleSpaceTree(np.zeros(4), np.ones(4), 8)
    with pytest.raises(ConfigurationError, match=r"carving this box at depth 8 would take about [\d.,]+ GiB"):
        tree.carve_box(np.full(4, 1e-7), np.ones(4))  # four faces of 256**3 cells each
    assert tree.mutation_count == 0
    # The same box on the tree's bounds cuts no node: carved at once.
    assert tree.carve_box(np.zeros(4), np.ones(4)) == 2**32
