"""The drop-in sampler where other people's programs meet it: small boxes, boxes over every joint,
its generator, the box helpers, and carving while no sampler is allocated."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from shrink_sampler import ShrinkingSampler
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter import ob
from shrink_sampler.ompl_adapter.drop_in_sampler import (
    WARN_AFTER_CARVES,
    CarveTooSmallWarning,
    VoxelBlock,
    boxes_within_bounds,
    voxel_aligned_box,
)


def space(dimension: int = 2) -> ob.RealVectorStateSpace:
    s = ob.RealVectorStateSpace(dimension)
    s.setBounds(0.0, 1.0)
    s.setup()
    return s


def test_a_box_smaller_than_a_cell_is_counted_and_warned_once_with_the_depth_that_resolves_it():
    sampler = ShrinkingSampler(space(), tracked=(0, 1), depth=4, rng=np.random.default_rng(0))
    small = ([0.30, 0.30], [0.33, 0.35])  # 0.03 wide; cells are 1/16 = 0.0625
    with pytest.warns(CarveTooSmallWarning, match=r"cell size at depth 4: .*0\.0625.*depth=\d+ would resolve") as caught:
        assert sampler.carve_box(*small) == 0
    depth = int(str(caught[0].message).split("depth=")[1].split()[0])
    with warnings.catch_warnings():
        warnings.simplefilter("error", CarveTooSmallWarning)
        assert sampler.carve_box([0.5, 0.5], [0.52, 0.9]) == 0  # counted, not warned again
        assert sampler.carve_box([0.0, 0.0], [0.5, 0.5]) > 0  # holds whole cells: no warning
    assert sampler.small_boxes == 2
    finer = ShrinkingSampler(space(), tracked=(0, 1), depth=depth, rng=np.random.default_rng(1))
    assert finer.carve_box(*small) > 0
    assert finer.small_boxes == 0


def test_a_box_over_every_real_is_projected_when_it_spans_the_untracked_ones_else_refused():
    projected = ShrinkingSampler(space(3), tracked=(0, 1), depth=5, rng=np.random.default_rng(2))
    sliced = ShrinkingSampler(space(3), tracked=(0, 1), depth=5, rng=np.random.default_rng(3))
    removed = projected.carve_box([0.25, 0.25, -np.inf], [0.75, 0.5, np.inf])
    assert removed == sliced.carve_box([0.25, 0.25], [0.75, 0.5]) > 0
    assert projected.tree == sliced.tree
    assert projected.carve_box([0.0, 0.5, 0.0], [0.25, 1.0, 1.0]) > 0  # the whole bounds count too
    with pytest.raises(ConfigurationError, match=r"2 \(.*\): \[0\.2, 0\.6\] of \[0, 1\].*pass low\[\[0, 1\]\]"):
        projected.carve_box([0.5, 0.5, 0.2], [0.9, 0.9, 0.6])


def test_the_generator_is_read_only():
    sampler = ShrinkingSampler(space(), rng=np.random.default_rng(4))
    rng = sampler.rng
    with pytest.raises(AttributeError):
        sampler.rng = np.random.default_rng(5)
    assert sampler.rng is rng and sampler.core.rng is rng


def test_the_box_helpers_are_public_and_do_what_the_docs_say():
    low, high = np.zeros(2), np.ones(2)
    assert boxes_within_bounds([2.0, 2.0], [3.0, 3.0], low, high) == []
    parts = boxes_within_bounds([-0.5, 0.2], [0.5, 0.4], low, high)
    assert len(parts) == 1 and np.allclose(parts[0][0], [0.0, 0.2]) and np.allclose(parts[0][1], [0.5, 0.4])
    block = voxel_aligned_box(np.array([0.1, 0.1]), np.array([0.6, 0.9]), low, high, 4)
    assert isinstance(block, VoxelBlock) and (block.low >= 0.1).all() and (block.high <= [0.6, 0.9]).all()
    sampler = ShrinkingSampler(space(), tracked=(0, 1), depth=4, rng=np.random.default_rng(6))
    assert sampler.carve_region(block) > 0
    assert voxel_aligned_box(np.array([0.1, 0.1]), np.array([0.12, 0.9]), low, high, 4) is None


def test_carves_wait_while_no_sampler_is_allocated_and_apply_when_one_is(monkeypatch):
    sampler = ShrinkingSampler(space(), tracked=(0, 1), depth=6, rng=np.random.default_rng(7))
    reference = ShrinkingSampler(space(), tracked=(0, 1), depth=6, rng=np.random.default_rng(7))
    reference.allocator()(reference.space)  # allocated: it carves at once
    rng = np.random.default_rng(8)
    boxes = [(c, c + 0.1) for c in rng.uniform(0, 0.9, size=(WARN_AFTER_CARVES + 30, 2))]
    calls = []
    original = type(sampler.core.tree).carve_box
    monkeypatch.setattr(type(sampler.core.tree), "carve_box",
                        lambda self, lo, hi: calls.append(1) or original(self, lo, hi))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for low, high in boxes:
            sampler.carve_box(low, high)
            reference.carve_box(low, high)
    # Beyond the warning threshold the sampler that waits left its tree alone.
    assert len(calls) == WARN_AFTER_CARVES + len(boxes)
    sampler.allocator()(sampler.space)  # OMPL allocates: the waiting carves are applied
    assert sampler.core.tree == reference.tree
    assert sampler.free_fraction == reference.free_fraction < 1.0
