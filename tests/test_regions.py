"""Region box tests against brute force on dense point samples.

contains(box) must imply every point of the box is inside; not intersects(box) must imply no
point of the box is inside.  Both are also checked not to be vacuous.
"""

import math

import numpy as np
import pytest

from shrink_sampler.tree.regions import BoxRegion, DiscRegion, RoundedRectangleRegion


def random_boxes(rng, n, d, scale):
    centre = rng.uniform(-2, 2, size=(n, d))
    half = rng.uniform(0, scale, size=(n, d)) * rng.choice([0.05, 0.3, 1.0], size=(n, 1))
    return centre - half, centre + half


def box_points(lo, hi, rng, per_axis=7):
    """Grid (with the corners and faces) plus random points of one box, (m, d)."""
    d = lo.size
    ticks = [np.linspace(lo[a], hi[a], per_axis) for a in range(d)]
    grid = np.stack(np.meshgrid(*ticks, indexing="ij"), axis=-1).reshape(-1, d)
    return np.concatenate([grid, lo + rng.random((200, d)) * (hi - lo)])


def inside_disc(center, radius, axes):
    """Closed disc membership of points (m, d), written here rather than taken from the region."""
    (cx, cy), (a, b) = center, axes
    return lambda p: (p[:, a] - cx) ** 2 + (p[:, b] - cy) ** 2 <= radius**2


def inside_rounded_rectangle(center, half_extents, yaw, radius, axes):
    """Closed membership of a rectangle grown by ``radius``: the union of the rectangle grown
    along each of its axes and a disc at each corner (not the module's distance function)."""
    (cx, cy), (hx, hy), (a, b) = center, half_extents, axes
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [(cx + c * x - s * y, cy + s * x + c * y) for x in (-hx, hx) for y in (-hy, hy)]

    def inside(p):
        u = c * (p[:, a] - cx) + s * (p[:, b] - cy)  # coordinates along the rectangle's sides
        v = -s * (p[:, a] - cx) + c * (p[:, b] - cy)
        result = (np.abs(u) <= hx + radius) & (np.abs(v) <= hy)
        result |= (np.abs(u) <= hx) & (np.abs(v) <= hy + radius)
        for corner in corners:
            result |= inside_disc(corner, radius, axes)(p)
        return result

    return inside


def check_region(region, inside_points, d, seed, n=600, scale=1.0):
    rng = np.random.default_rng(seed)
    lo, hi = random_boxes(rng, n, d, scale)
    contained = region.contains(lo, hi)
    touching = region.intersects(lo, hi)
    assert contained.dtype == bool and contained.shape == (n,)
    assert touching.dtype == bool and touching.shape == (n,)
    assert not (contained & ~touching).any()
    all_inside = np.empty(n, dtype=bool)
    any_inside = np.empty(n, dtype=bool)
    for i in range(n):
        pts = box_points(lo[i], hi[i], rng)
        flags = inside_points(pts)
        all_inside[i] = flags.all()
        any_inside[i] = flags.any()
    # Soundness (the properties the tree relies on).
    assert not (contained & ~all_inside).any(), "contains() said yes for a box poking out"
    assert not (~touching & any_inside).any(), "intersects() said no for a box with a point inside"
    # Not vacuous: the sample has both kinds and contains() catches nearly all inside boxes.
    assert contained.sum() >= 10 and (~touching).sum() >= 10
    if hasattr(region, "classify"):
        status = region.classify(lo, hi)
        assert status.dtype == np.int8
        assert np.array_equal(status == 2, contained)
        assert np.array_equal(status >= 1, touching)
    return contained, all_inside


@pytest.mark.parametrize("d,axes", [(2, (0, 1)), (3, (0, 1)), (3, (2, 0)), (4, (1, 3))])
def test_disc_region_brute_force(d, axes):
    disc = DiscRegion(center=(0.3, -0.2), radius=1.1, axes=axes)
    contained, all_inside = check_region(disc, inside_disc((0.3, -0.2), 1.1, axes), d, seed=d)
    # Exactness for convex regions: all corners inside (brute force) <=> contains.
    assert (contained == all_inside).mean() > 0.97


@pytest.mark.parametrize("yaw", [0.0, 0.4, np.pi / 2, -2.5])
@pytest.mark.parametrize("radius", [0.0, 0.3])
def test_rounded_rectangle_brute_force(yaw, radius):
    region = RoundedRectangleRegion(center=(0.1, 0.2), half_extents=(1.2, 0.5), yaw=yaw,
                                    radius=radius, axes=(0, 1))
    inside = inside_rounded_rectangle((0.1, 0.2), (1.2, 0.5), yaw, radius, (0, 1))
    contained, all_inside = check_region(region, inside, 3, seed=abs(int(10 * yaw)) + 7 + int(10 * radius))
    assert (contained == all_inside).mean() > 0.97


def test_box_region_brute_force():
    region = BoxRegion(lo=(-1.0, -0.5, -np.inf), hi=(1.0, 1.5, 0.5))

    def inside(p):
        return ((p >= region.lo) & (p <= region.hi)).all(axis=1)

    contained, all_inside = check_region(region, inside, 3, seed=3)
    assert np.array_equal(contained, all_inside)
    assert region.axes == (0, 1, 2)
    assert BoxRegion(lo=(0, -np.inf), hi=(1, np.inf)).axes == (0,)


def test_disc_exact_cases():
    disc = DiscRegion(center=(0.0, 0.0), radius=1.0)
    lo = np.array([[-0.5, -0.5, 0.0], [0.5, 0.5, 0.0], [1.0, 0.0, 0.0], [2.0, 2.0, 0.0]])
    hi = np.array([[0.5, 0.5, 9.0], [0.8, 0.8, 9.0], [1.5, 0.1, 9.0], [3.0, 3.0, 9.0]])
    assert disc.contains(lo, hi).tolist() == [True, False, False, False]
    assert disc.intersects(lo, hi).tolist() == [True, True, True, False]
    # A zero radius disc contains no box.
    assert not DiscRegion((0, 0), 0.0).contains(lo, hi).any()


def test_region_validation():
    with pytest.raises(ValueError):
        DiscRegion(center=(0, 0, 0), radius=1)
    with pytest.raises(ValueError):
        DiscRegion(center=(0, 0), radius=-1)
    with pytest.raises(ValueError):
        DiscRegion(center=(0, 0), radius=1, axes=(1, 1))
    with pytest.raises(ValueError):
        RoundedRectangleRegion(center=(0, 0), half_extents=(-1, 1), yaw=0, radius=0)
    with pytest.raises(ValueError):
        RoundedRectangleRegion(center=(0, 0), half_extents=(1, 1), yaw=np.nan, radius=0)
    with pytest.raises(ValueError):
        BoxRegion(lo=(0, 0), hi=(1,))
    with pytest.raises(ValueError):
        BoxRegion(lo=(np.nan, 0), hi=(1, 1))
