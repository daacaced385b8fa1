"""Regression: a carve whose cells above the leaf level are all settled (none split).

In 6 dimensions (64 children per node) carving the aligned cube [2, 4]^6 of an 8^6 grid left
no cell to split just above the leaves; the descent still asked for the leaves' tests of zero
cells and numpy raised IndexError. Reference: a dense count of the voxels inside.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from shrink_sampler.tree.sample_space_tree import SampleSpaceTree


@pytest.mark.parametrize("start, stop", [(2, 4), (2, 6), (0, 2), (4, 6)])
def test_carving_an_aligned_cube_in_six_dimensions(start, stop):
    tree = SampleSpaceTree(np.zeros(6), np.full(6, 8.0), 3)
    removed = tree.carve_box(np.full(6, float(start)), np.full(6, float(stop)))
    assert removed == (stop - start) ** 6
    centres = np.array(list(itertools.product(range(start - 1, stop + 1), repeat=2)), dtype=float) + 0.5
    points = np.full((len(centres), 6), start + 0.5)
    points[:, :2] = np.clip(centres, 0.5, 7.5)
    inside = ((points > start) & (points < stop)).all(axis=1)
    np.testing.assert_array_equal(~tree.is_free(points), inside)
