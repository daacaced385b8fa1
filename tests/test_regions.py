"""Region box tests against brute force on dense point samples.

contains(box) must imply every point of the box is inside; not intersects(box) must imply no
point of the box is inside.  Both are also checked not to be vacuous.
"""

import numpy as np
import pytest

from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion
from shrink_sampler.tree.regions import BoxRegion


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
    status = region.classify(lo, hi)  # DiscRegion's own; Region's default for the others
    assert status.dtype == np.int8
    assert np.array_equal(status == 2, contained)
    assert np.array_equal(status >= 1, touching)
    return contained, all_inside


def disc_reference(center, radius, axes):
    """Closed disc membership of points (m, d), squared distances written out here."""
    a, b = axes

    def inside(points):
        return (points[:, a] - center[0]) ** 2 + (points[:, b] - center[1]) ** 2 <= radius ** 2

    return inside


def rounded_rectangle_reference(center, half_extents, yaw, radius, axes):
    """Membership of points (m, d) in a rotated rectangle grown by ``radius``.

    Explicit geometry, independent of the region's own distance function: the rectangle is
    its four corners; a point belongs when it lies on the inner side of all four edges, or
    within ``radius`` of one of the edge segments.
    """
    center = np.asarray(center, dtype=float)
    along = np.array([np.cos(yaw), np.sin(yaw)])  # the rectangle's first side
    across = np.array([-along[1], along[0]])
    hx, hy = half_extents
    corners = [center + sx * hx * along + sy * hy * across for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    edges = list(zip(corners, corners[1:] + corners[:1]))  # counter-clockwise

    def inside(points):
        p = points[:, list(axes)]
        in_rectangle = np.ones(len(p), dtype=bool)
        near_an_edge = np.zeros(len(p), dtype=bool)
        for start, end in edges:
            edge, rel = end - start, p - start
            in_rectangle &= edge[0] * rel[:, 1] - edge[1] * rel[:, 0] >= 0
            t = np.clip(rel @ edge / (edge @ edge), 0.0, 1.0)  # nearest point of the segment
            gap = rel - t[:, None] * edge
            near_an_edge |= (gap ** 2).sum(axis=1) <= radius ** 2
        return in_rectangle | near_an_edge

    return inside


def check_contains_points(region, inside_points, d, seed):
    """The region's own point membership agrees with the reference."""
    rng = np.random.default_rng(seed)
    points = rng.uniform(-3, 3, size=(4000, d))
    flags = inside_points(points)
    assert 0.05 < flags.mean() < 0.95
    assert np.array_equal(region.contains_points(points), flags)


@pytest.mark.parametrize("d,axes", [(2, (0, 1)), (3, (0, 1)), (3, (2, 0)), (4, (1, 3))])
def test_disc_region_brute_force(d, axes):
    disc = DiscRegion(center=(0.3, -0.2), radius=1.1, axes=axes)
    inside = disc_reference((0.3, -0.2), 1.1, axes)
    contained, all_inside = check_region(disc, inside, d, seed=d)
    # Exactness for convex regions: all corners inside (brute force) <=> contains.
    assert (contained == all_inside).mean() > 0.97
    check_contains_points(disc, inside, d, seed=d)


@pytest.mark.parametrize("yaw", [0.0, 0.4, np.pi / 2, -2.5])
@pytest.mark.parametrize("radius", [0.0, 0.3])
def test_rounded_rectangle_brute_force(yaw, radius):
    region = RoundedRectangleRegion(center=(0.1, 0.2), half_extents=(1.2, 0.5), yaw=yaw,
                                    radius=radius, axes=(0, 1))
    inside = rounded_rectangle_reference((0.1, 0.2), (1.2, 0.5), yaw, radius, (0, 1))
    seed = abs(int(10 * yaw)) + 7 + int(10 * radius)
    contained, all_inside = check_region(region, inside, 3, seed=seed)
    assert (contained == all_inside).mean() > 0.97
    check_contains_points(region, inside, 3, seed=seed)


def test_rounded_rectangle_reference_is_a_rounded_rectangle():
    """The reference itself, on points placed by hand around an unrotated rectangle."""
    inside = rounded_rectangle_reference((0.0, 0.0), (2.0, 1.0), 0.0, 0.5, (0, 1))
    points = np.array([[0.0, 0.0], [1.9, 0.9], [2.4, 0.0], [2.6, 0.0], [0.0, 1.4], [0.0, 1.6],
                       [2.3, 1.3], [2.4, 1.4]])  # corner: sqrt(0.18) < 0.5 < sqrt(0.32)
    assert inside(points).tolist() == [True, True, True, False, True, False, True, False]
    turned = rounded_rectangle_reference((0.0, 0.0), (2.0, 1.0), np.pi / 2, 0.5, (0, 1))
    assert turned(np.array([[0.0, 2.4], [2.4, 0.0]])).tolist() == [True, False]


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
