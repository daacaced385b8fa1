"""The parts of the certified walk, on a robot whose clearances are known in closed form.

The robot: one value x on a line, one link (a point) moving at lever 1, and walls at x <= LOW
and x >= HIGH. Its clearance at x is ``min(x - LOW, HIGH - x)``; a configuration collides when
that is negative. Every verdict of the walk is compared with a brute-force dense check of that
formula, and every part with what its definition says.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from shrink_sampler.ompl_adapter.certified_motion_validator import (
    CertifiedMotionStatistics,
)
from shrink_sampler.ompl_adapter.certified_walk import EndpointCache, MotionWalk

LOW, HIGH = 0.0, 1.0
RESOLUTION = 0.01


def clearance(x: float) -> float:
    return min(x - LOW, HIGH - x)


class LineSpace:
    """The OMPL calls the walk makes, for states that are one-element lists."""

    def validSegmentCount(self, s1, s2) -> int:  # noqa: N802 (OMPL's name)
        return max(1, math.ceil(abs(s2[0] - s1[0]) / RESOLUTION))

    def interpolate(self, s1, s2, t, out) -> None:
        out[0] = s1[0] + t * (s2[0] - s1[0])


class LineClearances:
    """A MotionClearances of the line robot, counting its queries."""

    def __init__(self) -> None:
        self.link_levers = np.array([[1.0]])
        self.pair_levers = np.zeros((0, 1))
        self.periodic = np.array([False])
        self.translation = None
        self.checked: list[float] = []
        self.measured: list[float] = []

    def configuration(self, state) -> list[float]:
        return [float(state[0])]

    def link_clearances(self, q, cap: float) -> np.ndarray:
        self.measured.append(q[0])
        return np.array([min(cap, clearance(q[0]))])

    def some_link_clearances(self, q, links, caps) -> list[float]:
        self.measured.append(q[0])
        return [min(cap, clearance(q[0])) for cap in caps]

    def pair_clearances(self, cap: float) -> np.ndarray:
        return np.zeros(0)

    def some_pair_clearances(self, pairs, caps) -> list[float]:
        return []

    def set_configuration(self, q) -> None:
        pass

    def check(self, q) -> bool:
        self.checked.append(q[0])
        return clearance(q[0]) >= 0.0


def statistics() -> CertifiedMotionStatistics:
    return CertifiedMotionStatistics()


def walk(a: float, b: float, cache_size: int = 10, margin: float = 0.005, model=None) -> MotionWalk:
    return MotionWalk(LineSpace(), model or LineClearances(), margin, 1.0, EndpointCache(cache_size), statistics(),
                      [a], [b], [0.0])


def test_the_cache_serves_the_most_recent_and_drops_the_oldest():
    cache = EndpointCache(2)
    keys = [cache.key([float(i)]) for i in range(3)]
    cache.put(keys[0], (1.0, [0.5], None))
    cache.put(keys[1], (1.0, [0.6], None))
    assert cache.peek(keys[0])[1] == [0.5]  # a peek does not make it recent
    cache.put(keys[2], (1.0, [0.7], None))
    assert cache.peek(keys[0]) is None and len(cache) == 2
    cache.touch(keys[1])
    cache.put(keys[0], (1.0, [0.5], None))
    assert cache.peek(keys[2]) is None and cache.peek(keys[1]) is not None
    empty = EndpointCache(0)
    assert empty.key([1.0]) is None
    empty.put(None, (1.0, [0.5], None))
    assert not empty and len(empty) == 0
    cache.clear()
    assert not cache


def test_radii_are_clearance_beyond_the_margin_over_speed():
    w = walk(0.2, 0.6)  # speed 0.4 per unit of t
    assert w.speeds == [pytest.approx(0.4)]
    assert w.radii([0.105], [0]) == [pytest.approx(0.1 / 0.4)]
    assert w.radii([0.004], [0]) == [-math.inf]


def test_an_end_state_is_measured_once_then_served_by_the_cache_up_to_its_cap():
    model = LineClearances()
    w = walk(0.2, 0.6, model=model)
    first = w.at_end([0.6], [0.3])
    assert w.statistics.clearance_queries == 1 and model.measured == [0.6]
    assert w.at_end([0.6], [0.2]) == first and w.statistics.cache_hits == 1
    w.at_end([0.6], [0.5])  # a larger cap than measured: measured again
    assert w.statistics.clearance_queries == 2


def test_next_point_steps_on_the_resolution_grid_and_stops_at_a_checked_end():
    w = walk(0.2, 0.3)  # ten resolution steps
    assert w.n == 10
    w.covered, w.guess = 0.3, 0.0
    t, on_grid = w.next_point()
    assert on_grid and t == pytest.approx(0.4)
    w.covered = 3 / 10  # 0.30000000000000004 * 10 rounds past 3
    assert w.next_point()[0] > w.covered
    w.covered, w.end_checked = 0.95, True
    assert w.next_point() is None
    w.end_checked = False
    assert w.next_point() == (1.0, True)
    w.covered, w.guess, w.active, w.target = 0.1, 0.5, [0], [0.4]
    assert w.next_point() == (0.4, False)  # off the grid, never past an active target


def test_certificates_join_only_when_they_touch_the_free_stretch():
    w = walk(0.2, 0.6)
    w.free, w.active, w.target, w.covered = [0.1], [0], [1.0], 0.1
    gap, smallest = w.absorb(0.5, [0], [0.2])  # certifies [0.3, 0.7]: a gap after 0.1
    assert gap and smallest == 0.2 and w.free == [0.1]
    w.join()
    assert w.free == [0.1] and w.covered == 0.1
    w.absorb(0.25, [0], [0.15])  # [0.1, 0.4] touches 0.1 and then the pending [0.3, 0.7]
    w.join()
    assert w.free == [pytest.approx(0.7)] and w.covered == pytest.approx(0.7)
    w.absorb(0.8, [0], [0.25])  # reaches the target: the entity is done
    w.join()
    assert w.active == [] and w.covered == 1.0  # nothing left to certify: the whole motion is


def test_caps_look_far_enough_to_join_both_ways():
    w = walk(0.2, 0.6)
    w.free, w.target = [0.1], [0.9]
    assert w.caps_for(0.3, [0]) == [pytest.approx(0.005 + 0.4 * 0.6)]
    assert w.caps_for(0.8, [0]) == [pytest.approx(0.005 + 0.4 * 0.7)]


@pytest.mark.parametrize("end_first", [True, False])
def test_verdicts_match_a_dense_check_of_the_closed_form(end_first):
    rng = np.random.default_rng(3)
    outcomes = {True: 0, False: 0}
    for _ in range(300):
        a = float(rng.uniform(LOW + 0.001, HIGH - 0.001))
        b = float(rng.uniform(LOW - 0.2, HIGH + 0.2))
        model = LineClearances()
        valid, reached = walk(a, b, model=model).run(end_first)
        dense = np.linspace(a, b, 2001)
        free = np.minimum(dense - LOW, HIGH - dense) >= 0.0
        outcomes[valid] += 1
        if valid:
            assert free.all() and reached == 1.0
        else:
            # Invalid only where the discrete check at the resolution finds a collision.
            assert not free.all()
            prefix = np.linspace(a, a + reached * (b - a), 200)
            assert (np.minimum(prefix - LOW, HIGH - prefix) >= 0.0).all()
        # Certificates do the work: far fewer states checked than resolution steps.
        assert len(model.checked) <= max(4, math.ceil(abs(b - a) / RESOLUTION) // 3)
    assert outcomes[True] > 50 and outcomes[False] > 50


def test_an_end_state_in_collision_is_rejected_by_one_check():
    model = LineClearances()
    w = walk(0.5, 1.1, model=model)
    assert w.run(True) == (False, 0.0)
    assert w.end_state_collided and model.checked == [1.1] and model.measured == []


def test_a_motion_hugging_a_wall_is_checked_state_by_state():
    """Within the margin of a wall nothing certifies: every resolution state goes to the checker."""
    model = LineClearances()
    w = walk(0.001, 0.004, model=model, margin=0.005)
    w.n = 3
    assert w.run(False) == (True, 1.0)
    assert w.discrete == pytest.approx(1.0)


def test_known_collisions_reject_a_free_ended_motion_without_a_query():
    """The end state is checked first (a collision there is the checker's, as without
    knowledge); with it free, interior states q1 + t delta are asked in one call, and a known
    one rejects the motion before any clearance is measured."""
    asked: list[np.ndarray] = []

    def known(q: np.ndarray) -> np.ndarray:
        asked.append(q.copy())
        return (q[:, 0] >= HIGH) | ((q[:, 0] > 0.6) & (q[:, 0] < 0.65))

    model = LineClearances()
    end = walk(0.5, 1.1, model=model)
    assert end.run(True, known, interior=4) == (False, 0.0)
    assert end.end_state_collided and not end.known_rejection and model.checked == [1.1] and not asked
    model = LineClearances()
    through = walk(0.5, 0.9, model=model)  # interior states at 0.58, 0.66, ...: none in (0.6, 0.65)
    assert through.run(True, known, interior=4)[0]
    assert asked[-1][:, 0].tolist() == pytest.approx([0.58, 0.66, 0.74, 0.82])
    model = LineClearances()
    hit = walk(0.52, 0.77, model=model)  # interior 0.57, 0.62, ...: 0.62 is known
    assert hit.run(True, known, interior=4) == (False, 0.0)
    assert not hit.end_state_collided and hit.known_rejection and hit.statistics.known_rejections == 1
    assert model.checked == [0.77] and model.measured == []
    short = walk(0.5, 0.505, model=LineClearances())  # one resolution step: no interior state
    calls = len(asked)
    assert short.run(True, known, interior=4)[0] and len(asked) == calls
    assert walk(0.52, 0.77).run(False, known, interior=4)[0]  # a free prefix asked for: no knowledge


def test_knowledge_that_knows_nothing_changes_no_verdict_and_no_query():
    rng = np.random.default_rng(8)
    for _ in range(100):
        a, b = float(rng.uniform(LOW + 0.001, HIGH - 0.001)), float(rng.uniform(LOW - 0.2, HIGH + 0.2))
        plain_model, known_model = LineClearances(), LineClearances()
        plain = walk(a, b, model=plain_model).run(True)
        known = walk(a, b, model=known_model).run(True, lambda q: np.zeros(len(q), dtype=bool), interior=4)
        assert plain == known
        assert (plain_model.checked, plain_model.measured) == (known_model.checked, known_model.measured)
