"""The drop-in sampler's quick answers: remembered and too-small boxes, listed first carves, row batches.

Every answer is compared with an independent reference: a plain ``SampleSpaceTree`` given the
same boxes (what the tree alone removes and returns), and cells recomputed by brute force over
the voxel grid (which cells a box holds; where samples may fall; chi-square uniformity).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import stats

from shrink_sampler import ShrinkingSampler
from shrink_sampler.ompl_adapter import ob, ou
from shrink_sampler.ompl_adapter.drop_in_sampler import CarveTooSmallWarning
from shrink_sampler.ompl_adapter.listed_carves import LISTED_BOXES
from shrink_sampler.tree import SampleSpaceTree

DEPTH = 5
CELLS = 2**DEPTH


def plane(low: float = 0.0, high: float = 1.0, dimension: int = 2) -> ob.RealVectorStateSpace:
    space = ob.RealVectorStateSpace(dimension)
    space.setBounds(low, high)
    space.setup()
    return space


def cells_inside(box, low=0.0, high=1.0, cells=CELLS) -> np.ndarray:
    """(cells, cells) bool: cell lies entirely inside the closed box (2-D, brute force)."""
    edges = np.linspace(low, high, cells + 1)
    (bx0, by0), (bx1, by1) = box
    inside_x = (edges[:-1] >= bx0) & (edges[1:] <= bx1)
    inside_y = (edges[:-1] >= by0) & (edges[1:] <= by1)
    return inside_x[:, None] & inside_y[None, :]


def sampler_of(space, seed: int = 0, **options) -> tuple[ShrinkingSampler, ob.StateSampler]:
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=DEPTH, rng=np.random.default_rng(seed), **options)
    return sampler, sampler.allocator()(space)


def uniform_draws(space, state_sampler, n: int) -> np.ndarray:
    state = ob.State(space)
    reals = ou.vectorDouble()
    out = []
    for _ in range(n):
        state_sampler.sampleUniform(state())
        space.copyToReals(reals, state())
        out.append(list(reals))
    return np.array(out)


def random_boxes(rng: np.random.Generator, n: int) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """Boxes of all kinds: wide, misaligned, narrower than a cell, reaching past the border; some repeated."""
    boxes = []
    for _ in range(n):
        if boxes and rng.random() < 0.3:
            boxes.append(boxes[int(rng.integers(len(boxes)))])
            continue
        width = rng.choice([0.5 / CELLS, 1.5 / CELLS, 0.1, 0.3]) * rng.uniform(0.8, 1.2, 2)
        low = rng.uniform(0.0, 0.9, 2) - 0.5 * width * (rng.random(2) < 0.2)  # some reach past the border
        boxes.append((tuple(low.tolist()), tuple((low + width).tolist())))
    return boxes


def test_every_carve_answers_what_the_tree_alone_answers_and_counts_the_boxes_holding_no_cell():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CarveTooSmallWarning)
        for seed in range(4):
            sampler, _ = sampler_of(plane(), seed)
            reference = SampleSpaceTree([0.0, 0.0], [1.0, 1.0], DEPTH)
            boxes = random_boxes(np.random.default_rng(seed), 40)
            carved = np.zeros((CELLS, CELLS), dtype=bool)
            small = 0
            for low, high in boxes:
                assert sampler.carve_box(low, high) == reference.carve_box(np.array(low), np.array(high))
                inside = cells_inside((np.clip(low, 0, 1), np.clip(high, 0, 1)))
                small += not inside.any()
                carved |= inside
            assert sampler.carves == len(boxes)
            assert sampler.small_boxes == small
            assert sampler.tree.removed_voxels == carved.sum() == reference.removed_voxels
            keys = np.argwhere(carved)
            assert not sampler.tree.is_free_voxel(keys).any()


def test_a_repeated_box_is_counted_and_a_reset_forgets_it():
    sampler, _ = sampler_of(plane())
    box = ((0.2, 0.2), (0.6, 0.5))
    expected = int(cells_inside(box).sum())
    assert sampler.carve_box(*box) == expected
    assert sampler.carve_box(*box) == 0
    assert sampler.carve_box(list(box[0]), np.array(box[1])) == 0  # the same numbers in other containers
    assert sampler.carves == 3
    sampler.reset()
    assert sampler.carve_box(*box) == expected  # the memo went with the tree
    assert sampler.tree.removed_voxels == expected


def test_bad_boxes_are_refused_every_time_and_never_remembered():
    sampler, _ = sampler_of(plane())
    for _ in range(2):
        with pytest.raises(ValueError, match="NaN"):
            sampler.carve_box((math.nan, 0.1), (0.5, 0.5))
        with pytest.raises(ValueError, match="outside"):
            sampler.carve_box((1.5, 0.1), (1.6, 0.5))
        with pytest.raises(ValueError, match="low"):
            sampler.carve_box((0.5, 0.1), (0.4, 0.5))


def test_listed_carves_draw_where_the_tree_would_and_hand_over_exactly_its_cells():
    """While the first carves are listed, every sample is in a cell free after the carves made
    before it, the draws are uniform over those cells, and the tree then holds exactly them."""
    space = plane()
    sampler, state_sampler = sampler_of(space, 3)
    rng = np.random.default_rng(4)
    carved = np.zeros((CELLS, CELLS), dtype=bool)
    boxes = []
    for _ in range(LISTED_BOXES - 2):
        low = rng.uniform(0.0, 0.75, 2)
        boxes.append((low, low + rng.uniform(0.05, 0.2, 2)))
        sampler.carve_box(*boxes[-1])
        carved |= cells_inside(boxes[-1])
        samples = uniform_draws(space, state_sampler, 40)  # carves between draws: the rows left are checked
        keys = np.minimum((samples * CELLS).astype(int), CELLS - 1)
        assert not carved[keys[:, 0], keys[:, 1]].any()
    assert sampler._listed is not None and len(sampler._listed.boxes) == len(boxes)  # still listed
    samples = uniform_draws(space, state_sampler, 30_000)
    keys = np.minimum((samples * CELLS).astype(int), CELLS - 1)
    assert not carved[keys[:, 0], keys[:, 1]].any()
    counts = np.bincount(keys[:, 0] * CELLS + keys[:, 1], minlength=CELLS * CELLS)[~carved.reshape(-1)]
    assert stats.chisquare(counts).pvalue > 1e-3
    # The tree takes the listed boxes when read, and holds exactly the brute-force cells.
    tree = sampler.tree
    assert sampler._listed is None
    free = tree.is_free_voxel(np.argwhere(np.ones((CELLS, CELLS), dtype=bool))).reshape(CELLS, CELLS)
    assert np.array_equal(~free, carved)


def test_a_full_list_goes_to_the_tree_and_the_counts_stay_those_of_the_tree_alone():
    sampler, _ = sampler_of(plane(), 5)
    reference = SampleSpaceTree([0.0, 0.0], [1.0, 1.0], DEPTH)
    rng = np.random.default_rng(6)
    for i in range(LISTED_BOXES + 4):  # overlapping boxes: the list's counts subtract what was listed
        low = rng.uniform(0.0, 0.6, 2)
        high = low + rng.uniform(0.1, 0.35, 2)
        assert sampler.carve_box(low, high) == reference.carve_box(low, high), i
    assert sampler._listed is None  # the list filled up
    assert sampler.tree == reference or sampler.tree.removed_voxels == reference.removed_voxels


def test_a_box_over_half_the_cells_goes_to_the_tree_at_once():
    sampler, _ = sampler_of(plane())
    assert sampler.carve_box((0.0, 0.0), (1.0, 0.75)) == CELLS * CELLS * 3 // 4
    assert sampler._listed is None


def test_tree_rows_after_carves_between_draws_and_after_space_comes_back():
    """Past the list, rows come from the tree's buffered draws: none in a cell carved before it
    is handed out; after a restore (space freed again) draws reach the freed cells at once."""
    space = plane()
    sampler, state_sampler = sampler_of(space, 7)
    sampler.carve_box((0.0, 0.0), (1.0, 0.6))  # over half the cells: into the tree
    carved = cells_inside(((0.0, 0.0), (1.0, 0.6)))
    rng = np.random.default_rng(8)
    for n in (3, 16, 17, 40, 100, 300):  # across the batch sizes 16, 32, 64, ...
        samples = uniform_draws(space, state_sampler, n)
        keys = np.minimum((samples * CELLS).astype(int), CELLS - 1)
        assert not carved[keys[:, 0], keys[:, 1]].any()
        assert sampler.core._tracked_sampler.peek(1).size  # rows drawn before the next carve are left
        low = np.array([rng.uniform(0.0, 0.7), rng.uniform(0.6, 0.7)])
        box = (low, low + 0.3)  # a fifth of the free band
        sampler.carve_box(*box)
        carved |= cells_inside(box)
    while sampler.core._tracked_sampler.peek(200).shape[0] < 200:  # many rows of the smaller free space left
        uniform_draws(space, state_sampler, 1)
    restored = ((0.0, 0.0), (1.0, 0.3))  # part of the space only: something stays carved
    sampler.tree.restore_box(np.array(restored[0]), np.array(restored[1]))
    carved &= ~cells_inside(restored)
    band = np.zeros((CELLS, CELLS), dtype=bool)
    band[:, : int(0.3 * CELLS)] = True
    share = (band & ~carved).sum() / (~carved).sum()
    samples = uniform_draws(space, state_sampler, 200)
    assert stats.binomtest(int((samples[:, 1] < 0.3).sum()), 200, share).pvalue > 1e-3


def test_untracked_reals_of_a_real_vector_space_still_come_from_the_default_sampler():
    space = plane(dimension=3)
    sampler = ShrinkingSampler(space, tracked=(0, 2), depth=DEPTH, rng=np.random.default_rng(9))
    state_sampler = sampler.allocator()(space)
    box = ((0.0, 0.0), (0.5, 1.0))  # over tracked (x, z): x < 0.5 is carved
    sampler.carve_box(*box)
    samples = uniform_draws(space, state_sampler, 5000)
    assert (samples[:, 0] >= 0.5).all()
    assert stats.kstest(samples[:, 1], "uniform").pvalue > 1e-3  # y: the default sampler's
    assert stats.kstest((samples[:, 0] - 0.5) * 2, "uniform").pvalue > 1e-3


def test_small_carves_between_draws_are_respected_by_the_buffered_tree_draws():
    """Carves of a few cells each (the tree's scalar carve, logged by its box) between tree draws:
    no draw ever lies in a cell carved before it (brute force), on a grid with a periodic axis too."""
    for periodic in (False, True):
        tree = SampleSpaceTree([0.0, 0.0], [1.0, 1.0], DEPTH, periodic=[False, periodic])
        draws = tree.sampler(np.random.default_rng(10), batch_size=256)
        rng = np.random.default_rng(11)
        carved = np.zeros((CELLS, CELLS), dtype=bool)
        for _ in range(150):
            for _ in range(int(rng.integers(1, 6))):
                q = draws.draw()
                key = np.minimum((q * CELLS).astype(int), CELLS - 1)
                assert not carved[key[0], key[1]]
            low = rng.uniform(0.0, 0.9, 2)
            box = (low, low + rng.uniform(1.0, 4.0, 2) / CELLS)  # at most 4 x 4 cells: the scalar carve
            tree.carve_box(*box)
            carved |= cells_inside(box)
        assert tree.removed_voxels == carved.sum()


def test_carves_waiting_for_a_sampler_are_respected_by_draw_tracked():
    """Past WARN_AFTER_CARVES carves with no sampler allocated, new carves wait (here while the
    first box is still listed); a draw applies them."""
    from shrink_sampler.ompl_adapter.drop_in_sampler import WARN_AFTER_CARVES

    sampler = ShrinkingSampler(plane(), tracked=(0, 1), depth=DEPTH, rng=np.random.default_rng(12))
    first = ((0.0, 0.0), (0.3, 0.3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(WARN_AFTER_CARVES + 1):  # one box, listed, and hit again and again
            sampler.carve_box(*first)
        later = [((0.5, 0.1 + 0.3 * i), (0.9, 0.3 + 0.3 * i)) for i in range(3)]
        for box in later:
            sampler.carve_box(*box)
    assert sampler._deferred and sampler._listed is not None  # waiting, and the first still listed
    carved = cells_inside(first)
    for box in later:
        carved |= cells_inside(box)
    draws = np.array([sampler.draw_tracked() for _ in range(2000)])
    keys = np.minimum((draws * CELLS).astype(int), CELLS - 1)
    assert not carved[keys[:, 0], keys[:, 1]].any()


def test_a_box_carved_again_after_a_restore_is_carved_again():
    sampler, _ = sampler_of(plane())
    box = ((0.2, 0.2), (0.5, 0.5))
    expected = int(cells_inside(box).sum())
    assert sampler.carve_box(*box) == expected
    sampler.tree.restore_box(np.array([0.0, 0.0]), np.array([1.0, 1.0]))
    assert sampler.tree.removed_voxels == 0
    assert sampler.carve_box(*box) == expected  # not answered from memory: the cells came back
    assert sampler.tree.removed_voxels == expected
