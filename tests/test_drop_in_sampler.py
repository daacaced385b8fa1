"""ShrinkingSampler over arbitrary OMPL spaces: what it draws, what it refuses, what it keeps.

References are independent of the tree: carved voxels are recomputed by brute force over the
voxel grid, uniformity is judged by chi-square against free volume computed from that grid,
and OMPL's own default sampler is the reference for untracked reals and near-sampling spread.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from shrink_sampler import ShrinkingSampler
from shrink_sampler.carving.base_regions import DiscRegion
from shrink_sampler.ompl_adapter import ob, ou
from shrink_sampler.ompl_adapter.real_layout import QUATERNION, REAL_VECTOR, SO2_ANGLE, real_layout


def real_vector_space(dimension: int, low: float, high: float) -> ob.RealVectorStateSpace:
    space = ob.RealVectorStateSpace(dimension)
    space.setBounds(low, high)
    space.setup()
    return space


def se2_space() -> ob.SE2StateSpace:
    space = ob.SE2StateSpace()
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    space.setup()
    return space


def compound_space() -> ob.CompoundStateSpace:
    """SE(2) x R^3 x SO(2), the shape of the project's own robot."""
    arm = ob.RealVectorStateSpace(3)
    arm.setBounds(-2.0, 2.0)
    space = ob.CompoundStateSpace()
    space.addSubspace(se2_space(), 1.0)
    space.addSubspace(arm, 1.0)
    space.addSubspace(ob.SO2StateSpace(), 1.0)
    space.setup()
    return space


def draw(sampler: ShrinkingSampler, n: int, method: str = "uniform", *args) -> np.ndarray:
    """n states from a sampler OMPL would get, as rows of all reals."""
    space = sampler.space
    state_sampler = sampler.allocator()(space)
    state = ob.State(space)
    reals = ou.vectorDouble()
    out = []
    for _ in range(n):
        if method == "uniform":
            state_sampler.sampleUniform(state())
        elif method == "near":
            state_sampler.sampleUniformNear(state(), args[0](), args[1])
        else:
            state_sampler.sampleGaussian(state(), args[0](), args[1])
        space.copyToReals(reals, state())
        out.append(list(reals))
    return np.array(out)


def carved_voxels_brute_force(low, high, depth, boxes) -> np.ndarray:
    """(2**depth,)*d bool grid: voxel lies entirely inside some closed box (2-D only)."""
    cells = 2**depth
    edges = [np.linspace(low[a], high[a], cells + 1) for a in range(2)]
    vlo_x, vlo_y = np.meshgrid(edges[0][:-1], edges[1][:-1], indexing="ij")
    vhi_x, vhi_y = np.meshgrid(edges[0][1:], edges[1][1:], indexing="ij")
    carved = np.zeros((cells, cells), dtype=bool)
    for (bx0, by0), (bx1, by1) in boxes:
        carved |= (vlo_x >= bx0) & (vhi_x <= bx1) & (vlo_y >= by0) & (vhi_y <= by1)
    return carved


def test_layout_of_a_compound_space_follows_copy_to_reals():
    space = compound_space()
    layout = real_layout(space)
    assert [c.kind for c in layout] == [REAL_VECTOR, REAL_VECTOR, SO2_ANGLE] + [REAL_VECTOR] * 3 + [SO2_ANGLE]
    assert [c.periodic for c in layout] == [False, False, True, False, False, False, True]
    assert (layout[0].low, layout[0].high, layout[3].low, layout[3].high) == (-1.0, 1.0, -2.0, 2.0)
    # Independent: write distinct values through the subspaces' own setters, read copyToReals.
    state = ob.State(space)
    state()[0].setX(0.1)
    state()[0].setY(0.2)
    state()[0].setYaw(0.3)
    for j in range(3):
        state()[1][j] = 0.4 + 0.1 * j
    state()[2].value = 0.7
    reals = ou.vectorDouble()
    space.copyToReals(reals, state())
    assert np.allclose(list(reals), [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7])
    # OMPL's compound sampler shares distances by weight: SE(2) gets 1/3 of them, its x and y 1/1.5 of that.
    assert math.isclose(layout[0].near_scale, (1 / 3) * (1 / 1.5))
    assert math.isclose(layout[2].near_scale, (1 / 3) * (0.5 / 1.5))
    assert math.isclose(layout[6].near_scale, 1 / 3)


def test_samples_never_fall_in_carved_boxes_and_are_uniform_over_the_rest():
    space = real_vector_space(2, 0.0, 1.0)
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=6, rng=np.random.default_rng(1))
    rng = np.random.default_rng(2)
    boxes = []
    for _ in range(6):  # not voxel-aligned: partly covered voxels stay free
        low = rng.uniform(0.0, 0.8, 2)
        boxes.append((low, low + rng.uniform(0.05, 0.3, 2)))
        sampler.carve_box(*boxes[-1])
    carved = carved_voxels_brute_force([0, 0], [1, 1], 6, boxes)
    assert math.isclose(sampler.free_fraction, 1 - carved.mean())

    samples = draw(sampler, 40_000)
    keys = np.minimum((samples * 64).astype(int), 63)
    assert not carved[keys[:, 0], keys[:, 1]].any()
    # Chi-square over 8 x 8 coarse cells against the free volume of each.
    free_per_cell = (~carved).reshape(8, 8, 8, 8).sum(axis=(1, 3)).astype(float)
    coarse = keys // 8
    observed = np.zeros((8, 8))
    np.add.at(observed, (coarse[:, 0], coarse[:, 1]), 1)
    expected = len(samples) * free_per_cell / free_per_cell.sum()
    keep = expected > 0
    assert observed[~keep].sum() == 0
    statistic, p_value = stats.chisquare(observed[keep], expected[keep])
    assert p_value > 1e-3, (statistic, p_value)


def test_voxel_aligned_boxes_hold_no_sample_and_a_carve_between_draws_is_respected():
    space = real_vector_space(2, 0.0, 8.0)
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=3, rng=np.random.default_rng(3))
    sampler.carve_box([0.0, 0.0], [4.0, 8.0])  # the left half, on voxel faces
    state_sampler = sampler.allocator()(space)
    state = ob.State(space)
    xs = []
    for i in range(4000):
        if i == 2000:
            sampler.carve_box([4.0, 4.0], [8.0, 8.0])
        state_sampler.sampleUniform(state())
        xs.append((state[0], state[1], i >= 2000))
    xs = np.array(xs)
    assert (xs[:, 0] >= 4.0).all()
    assert not ((xs[:, 2] == 1) & (xs[:, 1] > 4.0)).any()
    assert sampler.samples_drawn == 4000


def test_untracked_reals_come_from_the_default_sampler():
    space = compound_space()
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=6, rng=np.random.default_rng(4))
    sampler.carve_box([-1.0, -1.0], [0.0, 1.0])
    samples = draw(sampler, 6000)
    assert (samples[:, 0] >= 0.0).all()  # x = 0 is a voxel face at depth 6
    # Yaw, the arm and the roll are uniform over their bounds, as OMPL's default draws them.
    for column, (low, high) in ((2, (-math.pi, math.pi)), (3, (-2.0, 2.0)), (5, (-2.0, 2.0)),
                                (6, (-math.pi, math.pi))):
        assert stats.kstest(samples[:, column], stats.uniform(low, high - low).cdf).pvalue > 1e-3


def test_se2_yaw_wraps_through_pi():
    space = se2_space()
    sampler = ShrinkingSampler(space, tracked=(0, 1, 2), depth=5, rng=np.random.default_rng(5))
    assert sampler.periodic.tolist() == [False, False, True]
    # low > high on the periodic axis: the interval [2.5, pi] u [-pi, -2.5], for every x and y.
    sampler.carve_box([-1.0, -1.0, 2.5], [1.0, 1.0, -2.5])
    removed_share = (2 * math.pi - 5.0) / (2 * math.pi)
    voxel = 2 * math.pi / 32
    assert removed_share - 2 * voxel / (2 * math.pi) <= 1 - sampler.free_fraction <= removed_share
    samples = draw(sampler, 5000)
    yaw = samples[:, 2]
    assert (np.abs(yaw) <= 2.5 + voxel).all()
    assert yaw.min() < -2.3 and yaw.max() > 2.3
    assert stats.kstest(samples[:, 0], stats.uniform(-1, 2).cdf).pvalue > 1e-3


@pytest.mark.slow
def test_sampling_near_a_state_across_the_wrap():
    space = ob.CompoundStateSpace()
    space.addSubspace(ob.SO2StateSpace(), 1.0)
    space.addSubspace(real_vector_space(1, 0.0, 1.0), 1.0)
    space.setup()
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=6, rng=np.random.default_rng(6))
    sampler.carve_box([-math.pi, 0.0], [-3.0, 1.0])  # angles just past -pi
    near = ob.State(space)
    near()[0].value = 3.0
    near()[1][0] = 0.5
    distance = 0.8  # each subspace gets half of it
    samples = draw(sampler, 3000, "near", near, distance)
    offset = np.angle(np.exp(1j * (samples[:, 0] - 3.0)))
    assert (np.abs(offset) <= 0.4 + 1e-9).all()
    assert offset.max() > 0.2  # it did cross pi ...
    assert not ((samples[:, 0] > -math.pi + 0.05) & (samples[:, 0] < -3.05)).any()  # ... around the carve
    assert (np.abs(samples[:, 1] - 0.5) <= 0.4 + 1e-9).all()


@pytest.mark.slow
def test_near_samples_spread_like_the_default_sampler_and_keep_within_the_distance():
    space = compound_space()
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=7, rng=np.random.default_rng(7))
    sampler.carve_region(DiscRegion(center=[0.0, 0.0], radius=0.3, axes=(0, 1)))
    near = ob.State(space)
    near()[0].setXY(0.1, 0.1)
    near()[0].setYaw(0.0)
    for j in range(3):
        near()[1][j] = 0.0
    near()[2].value = 0.0
    distance = 1.5
    ours = draw(sampler, 3000, "near", near, distance)
    default_sampler = space.allocDefaultStateSampler()
    state, reals, theirs = ob.State(space), ou.vectorDouble(), []
    for _ in range(3000):
        default_sampler.sampleUniformNear(state(), near(), distance)
        space.copyToReals(reals, state())
        theirs.append(list(reals))
    theirs = np.array(theirs)
    reach = np.abs(theirs[:, :2] - 0.1).max(axis=0)
    assert np.all(np.abs(ours[:, :2] - 0.1) <= reach + 1e-3)
    assert np.all(np.abs(ours[:, :2] - 0.1).max(axis=0) > 0.9 * reach)
    assert (np.hypot(ours[:, 0], ours[:, 1]) > 0.3 - 2 * 2 / 128).all()


def test_near_a_fully_carved_neighbourhood_keeps_the_default_draw_within_the_distance():
    space = real_vector_space(2, 0.0, 1.0)
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=6, rng=np.random.default_rng(8))
    sampler.carve_box([0.25, 0.25], [0.75, 0.75])
    near = ob.State(space)
    near[0], near[1] = 0.5, 0.5
    samples = draw(sampler, 200, "near", near, 0.1)
    assert (np.abs(samples - 0.5) <= 0.1 + 1e-12).all()


def test_gaussian_samples_avoid_carved_space():
    space = real_vector_space(2, 0.0, 1.0)
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=6, rng=np.random.default_rng(9))
    sampler.carve_box([0.0, 0.0], [0.5, 1.0])
    mean = ob.State(space)
    mean[0], mean[1] = 0.5, 0.5
    samples = draw(sampler, 3000, "gaussian", mean, 0.1)
    assert (samples[:, 0] >= 0.5).all()
    assert abs(np.median(samples[:, 1]) - 0.5) < 0.02
    # Half-normal in x: mean distance stdDev * sqrt(2 / pi) from the carved face.
    assert abs(np.mean(samples[:, 0] - 0.5) - 0.1 * math.sqrt(2 / math.pi)) < 0.01


@pytest.mark.parametrize("make_space, tracked, message", [
    (lambda: real_vector_space(2, 0, 1), (0, 2), "tracked index 2 is outside the layout"),
    (lambda: real_vector_space(2, 0, 1), (0, 0), "repeat"),
    (lambda: real_vector_space(2, 0, 1), (), "at least one"),
    (lambda: real_vector_space(7, 0, 1), tuple(range(7)),
     r"tracked reals \[0, 1, 2, 3, 4, 5, 6\] at depth 8: d = 7 > 6"),
    (lambda: real_vector_space(2, 0, 1), (0.5,), "integers"),
    (lambda: real_vector_space(2, -math.inf, math.inf), (0, 1), "tracked index 0 .* is unbounded"),
])
def test_bad_tracked_indices_are_refused_by_name(make_space, tracked, message):
    with pytest.raises(ValueError, match=message):
        ShrinkingSampler(make_space(), tracked=tracked, rng=np.random.default_rng(0))


def test_quaternion_reals_are_refused_and_se3_positions_tracked():
    space = ob.SE3StateSpace()
    bounds = ob.RealVectorBounds(3)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    space.setup()
    assert [c.kind for c in real_layout(space)] == [REAL_VECTOR] * 3 + [QUATERNION] * 4
    with pytest.raises(ValueError, match="tracked index 3 is a quaternion real"):
        ShrinkingSampler(space, tracked=(0, 3), rng=np.random.default_rng(0))
    sampler = ShrinkingSampler(space, tracked=(0, 1, 2), depth=4, rng=np.random.default_rng(0))
    sampler.carve_box([-1.0, -1.0, -1.0], [0.0, 1.0, 1.0])
    samples = draw(sampler, 500)
    assert (samples[:, 0] >= 0.0).all()
    assert np.allclose(np.linalg.norm(samples[:, 3:], axis=1), 1.0)  # rotations stay unit quaternions


def test_a_space_not_set_up_and_a_missing_generator_are_refused():
    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, 1.0)
    with pytest.raises(ValueError, match="setup"):
        ShrinkingSampler(space, rng=np.random.default_rng(0))
    space.setup()
    with pytest.raises(ValueError, match="numpy.random.Generator"):
        ShrinkingSampler(space, rng=0)


@pytest.mark.parametrize("low, high, message", [
    ([0.1, math.nan], [0.2, 0.3], "NaN"),
    ([0.3, 0.1], [0.2, 0.3], "low 0.3 > high 0.2"),
    ([1.5, 0.1], [2.0, 0.3], r"\[1.5, 2\] of tracked index 0 .* lies outside its bounds \[0, 1\]"),
    ([0.1], [0.2], "2 low and 2 high values"),
])
def test_bad_boxes_are_refused_by_name(low, high, message):
    sampler = ShrinkingSampler(real_vector_space(2, 0, 1), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match=message):
        sampler.carve_box(low, high)
    assert sampler.free_fraction == 1.0


def test_a_box_reaching_past_the_border_is_clipped_and_a_repeated_box_is_free():
    sampler = ShrinkingSampler(real_vector_space(2, 0, 1), depth=4, rng=np.random.default_rng(0))
    assert sampler.carve_box([-5.0, -math.inf], [0.5, math.inf]) == 128
    assert sampler.carve_box([-5.0, -math.inf], [0.5, math.inf]) == 0
    assert sampler.free_fraction == 0.5


def test_regions_are_checked_against_the_tracked_axes():
    sampler = ShrinkingSampler(real_vector_space(3, 0, 1), tracked=(0, 2), rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="region axes"):
        sampler.carve_region(DiscRegion(center=[0.5, 0.5], radius=0.2, axes=(1, 2)))
    with pytest.raises(ValueError, match="contains"):
        sampler.carve_region(object())
    assert sampler.carve_region(DiscRegion(center=[0.5, 0.5], radius=0.2, axes=(0, 1))) > 0


def test_a_sampler_for_another_space_is_refused():
    sampler = ShrinkingSampler(real_vector_space(2, 0, 1), rng=np.random.default_rng(0))
    other = real_vector_space(2, 0, 1)
    other.setStateSamplerAllocator(sampler.allocator())
    with pytest.raises(ValueError, match="made for state space"):
        other.allocStateSampler()


def test_save_load_and_reset(tmp_path):
    space = se2_space()
    sampler = ShrinkingSampler(space, tracked=(0, 1, 2), depth=5, rng=np.random.default_rng(10))
    sampler.carve_box([-1.0, -1.0, 2.5], [0.0, 0.0, -2.5])
    path = tmp_path / "tree.sst"
    sampler.save(path, signature="my robot in my room")

    copy = ShrinkingSampler(space, tracked=(0, 1, 2), depth=5, rng=np.random.default_rng(11))
    state_sampler = copy.allocator()(space)  # allocated before the load: it must follow the new tree
    copy.load(path, signature="my robot in my room")
    assert copy.tree == sampler.tree and copy.free_fraction == sampler.free_fraction < 1.0
    state = ob.State(space)
    for _ in range(500):
        state_sampler.sampleUniform(state())
        assert sampler.tree.is_free(np.array([[state().getX(), state().getY(), state().getYaw()]]))[0]

    with pytest.raises(ValueError, match="'my robot in my room', not 'another room'"):
        copy.load(path, signature="another room")
    with pytest.raises(ValueError, match=r"tracks reals \[0,1,2\], this sampler tracks \[0,1\]"):
        ShrinkingSampler(space, tracked=(0, 1), depth=5, rng=np.random.default_rng(0)).load(
            path, signature="my robot in my room")
    with pytest.raises(ValueError, match="at depth 5, this sampler .* at depth 6"):
        ShrinkingSampler(space, tracked=(0, 1, 2), depth=6, rng=np.random.default_rng(0)).load(
            path, signature="my robot in my room")
    with pytest.raises(ValueError, match="signature must be a string"):
        copy.save(path, signature=None)

    copy.reset()
    assert copy.free_fraction == 1.0
    assert copy.carve_box([-1.0, -1.0, 2.5], [0.0, 0.0, -2.5]) > 0  # forgotten, so carved anew


def test_import_shrink_sampler_loads_neither_ompl_nor_pybullet():
    code = ("import sys, shrink_sampler; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('ompl', 'pybullet')))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
    code = "import sys; from shrink_sampler import ShrinkingSampler; print('ompl.base' in sys.modules)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert (result.returncode, result.stdout.strip()) == (0, "True"), result.stderr
