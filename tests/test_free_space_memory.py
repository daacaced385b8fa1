"""The free-space memory against independent references: closed-form clearances of a line, a
circle and a plane, and a separate pybullet scene measured afresh (states near remembered
certificates, inside and just outside their bounds; whole motions checked densely; a box added)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_certified_motion_validator import _Setup
from test_certified_walk import HIGH, LOW, LineClearances, LineSpace
from test_certified_walk import clearance as line_clearance

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionOptions, CertifiedMotionStatistics
from shrink_sampler.ompl_adapter.certified_walk import EndpointCache, MotionWalk
from shrink_sampler.ompl_adapter.free_space_memory import FreeSpaceMemory


def line_memory(**kwargs) -> FreeSpaceMemory:
    return FreeSpaceMemory(np.array([[1.0]]), np.zeros((0, 1)), np.array([False]), None, **kwargs)


def test_on_a_line_the_bound_is_the_remembered_clearance_less_the_distance():
    memory = line_memory()
    kept = [0.3, 0.5, 0.93]
    for x in kept:
        memory.add([x], [line_clearance(x)])
    for x in np.linspace(LOW - 0.2, HIGH + 0.2, 1401):
        expected = max(line_clearance(k) - abs(x - k) for k in kept)
        bound = memory.bounds([x])
        assert bound.shape == (1,) and bound[0] == pytest.approx(expected, abs=1e-12)
        assert bound[0] <= line_clearance(x) + 1e-12  # a lower bound of the true clearance
    # Tight where the point moves toward the wall nearest the certificate: the lever arm 1 is exact.
    assert memory.bounds([0.2])[0] == pytest.approx(line_clearance(0.2))


def test_angles_are_compared_the_short_way_round_and_a_planar_slide_by_its_length():
    # A point at 0.7 m from a turning axis: one radian moves it 0.7 m at most.
    circle = FreeSpaceMemory(np.array([[0.7]]), np.zeros((0, 1)), np.array([True]), None)
    circle.add([math.pi - 0.01], [0.5])
    assert circle.bounds([-math.pi + 0.01])[0] == pytest.approx(0.5 - 0.7 * 0.02)
    assert circle.bounds([0.0])[0] == pytest.approx(0.5 - 0.7 * (math.pi - 0.01))
    # The walk's interior points are not wrapped: pi + 0.05 is -pi + 0.05, 0.06 from pi - 0.01.
    assert circle.bounds([math.pi + 0.05])[0] == pytest.approx(0.5 - 0.7 * 0.06)
    wrapped = FreeSpaceMemory(np.array([[0.7]]), np.zeros((0, 1)), np.array([True]), None)
    wrapped.add([-math.pi + 0.01], [0.5])
    for turned in (math.pi + 0.05, 3 * math.pi + 0.05, -math.pi - 0.03):
        short = abs((turned - (-math.pi + 0.01) + math.pi) % (2 * math.pi) - math.pi)
        assert wrapped.bounds([turned])[0] == pytest.approx(0.5 - 0.7 * short)
    # A disc on a plane (x, y) and a pair that the slide does not move relative to each other.
    plane = FreeSpaceMemory(np.array([[1.0, 1.0, 0.2]]), np.array([[0.0, 0.0, 0.3]]), np.array([False, False, True]),
                            (0, 1), cell=10.0)
    plane.add([1.0, 1.0, 0.0], [0.6], [0.4])
    bound = plane.bounds([1.3, 1.4, 0.5])
    assert bound[0] == pytest.approx(0.6 - 0.5 - 0.2 * 0.5)  # hypot(0.3, 0.4) = 0.5
    assert bound[1] == pytest.approx(0.4 - 0.3 * 0.5)


def test_each_entity_takes_its_best_certificate_and_an_unmeasured_value_bounds_nothing():
    plane = FreeSpaceMemory(np.ones((2, 2)), np.zeros((0, 2)), np.zeros(2, bool), (0, 1), cell=10.0)
    plane.add([0.0, 0.0], [0.5, -math.inf])
    plane.add([0.1, 0.0], [0.1, 0.3])
    bound = plane.bounds([0.05, 0.0])
    assert bound[0] == pytest.approx(0.45) and bound[1] == pytest.approx(0.25)


def test_cells_keep_their_newest_certificates_and_are_looked_up_alone():
    plane = FreeSpaceMemory(np.array([[1.0, 1.0]]), np.zeros((0, 2)), np.zeros(2, bool), (0, 1), cell=1.0,
                            per_cell=2)
    for k, c in enumerate((0.3, 0.2, 0.1)):
        plane.add([0.1 * k + 0.05, 0.5], [c])
    assert len(plane) == 2  # the oldest (0.3 at x = 0.05) is out
    assert plane.bounds([0.05, 0.5])[0] == pytest.approx(0.2 - 0.1)
    assert plane.bounds([1.05, 0.5]) is None  # another cell
    assert plane.best_in_cell([0.5, 0.5]) == [0.3]  # the cell's best stays an upper bound of every bound


def test_forget_near_drops_exactly_the_certificates_a_box_there_may_touch():
    rng = np.random.default_rng(3)
    plane = FreeSpaceMemory(np.array([[1.0, 1.0], [1.0, 1.0]]), np.array([[0.0, 0.0]]), np.zeros(2, bool), (0, 1),
                            cell=0.5, per_cell=1000)
    kept = []
    for _ in range(400):
        q = rng.uniform(-3.0, 3.0, size=2)
        links = rng.uniform(0.0, 0.8, size=2)
        plane.add(q, links, [0.2])
        kept.append((q, links))
    center, radius = (0.4, -0.2), 1.1
    stale = [math.hypot(q[0] - center[0], q[1] - center[1]) < radius + links.max() for q, links in kept]
    assert 0 < sum(stale) < len(stale)
    assert plane.forget_near(*center, radius) == sum(stale)
    left = {tuple(np.round(q, 12)) for q, _ in plane.certificates()}
    assert left == {tuple(np.round(q, 12)) for (q, _), s in zip(kept, stale) if not s}
    assert plane.forget_near(*center, radius) == 0


def test_options_and_memory_refuse_bad_values():
    for bad in ({"free_space_memory": 1}, {"memory_cell": 0.0}, {"memory_cell": math.inf},
                {"memory_per_cell": 0}, {"memory_per_cell": 2.5}):
        with pytest.raises(ConfigurationError):
            CertifiedMotionOptions(**bad)
    with pytest.raises(ConfigurationError, match="cell"):
        line_memory(cell=-1.0)
    with pytest.raises(ConfigurationError, match="per_cell"):
        line_memory(per_cell=0)


# -- the walk on the line, with the memory ------------------------------------------------------


def _walk(a, b, model, memory, stats, cache_size=0) -> bool:
    return MotionWalk(LineSpace(), model, 0.005, 1.0, EndpointCache(cache_size), stats, [a], [b], [0.0],
                      memory=memory).run(end_first=True)[0]


def test_walks_through_the_memory_keep_the_dense_verdicts_and_save_measurements():
    rng = np.random.default_rng(8)
    motions = []
    for _ in range(300):
        a = rng.uniform(LOW + 0.001, HIGH - 0.001)
        motions.append((a, a + rng.uniform(-0.6, 0.6)))
    plain, remembering = LineClearances(), LineClearances()
    memory = line_memory(per_cell=64)
    plain_stats, stats = CertifiedMotionStatistics(), CertifiedMotionStatistics()
    for a, b in motions + motions[::-1]:
        dense = all(line_clearance(a + (b - a) * j / 1000) >= 0.0 for j in range(1001))
        assert _walk(a, b, plain, None, plain_stats) == dense
        assert _walk(a, b, remembering, memory, stats) == dense
    assert stats.memory_answers > 50 and stats.memory_state_checks > 20
    assert len(remembering.measured) < len(plain.measured)
    assert plain_stats.memory_answers == plain_stats.memory_lookups == 0


def test_an_end_state_the_memory_proves_free_is_not_checked():
    memory = line_memory()
    memory.add([0.5], [0.5])
    model, stats = LineClearances(), CertifiedMotionStatistics()
    assert _walk(0.45, 0.6, model, memory, stats)
    assert 0.6 not in model.checked and stats.memory_state_checks == 1
    # Past the bound (0.5 - 0.5 + margin is not kept at x = 0.999) the end state is checked.
    model, stats = LineClearances(), CertifiedMotionStatistics()
    assert _walk(0.9, 0.999, model, memory, stats)
    assert model.checked[:1] == [0.999] and stats.memory_state_checks == 0


# -- the rooms robot in pybullet, against a separate scene measured afresh -----------------------

#: pybullet's distances are exact to GJK's tolerance (below 1e-8 m, tests/test_certified_motion_validator.py).
TOLERANCE = 1e-6


class _Rooms(_Setup):
    """The validator tests' rooms setup, with a certified validator that remembers free space
    (``validator``) and one that does not (``plain``) over the same clearances."""

    def __init__(self, world_seed: int, world=None) -> None:
        from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionValidator
        from shrink_sampler.ompl_adapter.motion_clearances import RoomsClearances

        super().__init__(world_seed, world)
        clearances = RoomsClearances(self.scene, self.checker)
        self.validator = CertifiedMotionValidator(self.si, clearances, CertifiedMotionOptions(free_space_memory=True))
        self.plain = CertifiedMotionValidator(self.si, clearances)
        self.pairs = clearances._pairs

    def states(self, a, b):
        from shrink_sampler.ompl_adapter.state_space import array_to_state

        return array_to_state(self.space, a), array_to_state(self.space, b)

    def fill(self, rng: np.random.Generator, motions: int) -> list[tuple[np.ndarray, np.ndarray]]:
        """Short random motions from free states (as RRT*'s near the tree); returns the accepted ones."""
        from shrink_sampler.robot.model import configuration_bounds

        low, high = configuration_bounds(self.world.bounds)
        accepted = []
        for _ in range(motions):
            a = rng.uniform(low, high)
            if self.reference.in_collision(a):
                continue
            b = a + 0.3 * (rng.uniform(low, high) - a)
            s1, s2 = self.states(a, b)
            if self.validator.checkMotion(s1(), s2()):
                accepted.append((a, b))
        return accepted

    def fresh(self, q) -> np.ndarray:
        """Every link's and pair's clearance at q in the reference scene, uncapped below 2 m."""
        links = self.reference.link_clearances(q, 2.0)
        pairs = self.reference.link_pair_clearances(self.pairs, 2.0)
        return np.concatenate([links, pairs])


def test_remembered_bounds_hold_in_pybullet_near_and_just_outside_the_certificates():
    """States drawn around remembered certificates, out to 1.5 times their reach: every bound is
    at most the clearance measured afresh, and every state the memory proves free is free."""
    from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES, JOINT_NAMES

    periodic = np.isin(np.arange(len(JOINT_NAMES)), CONTINUOUS_JOINT_INDICES)
    rooms = _Rooms(101)
    rng = np.random.default_rng(21)
    try:
        rooms.fill(rng, 120)
        memory = rooms.validator.memory
        certificates = memory.certificates()
        assert len(certificates) > 100
        levers = np.vstack([rooms.validator.clearances.link_levers, rooms.validator.clearances.pair_levers])
        proven = outside = 0
        for k in rng.choice(len(certificates), size=150, replace=False):
            centre, values = certificates[k]
            reach = float(np.max(values[:memory.links]))
            for _ in range(6):
                direction = rng.normal(size=len(JOINT_NAMES))
                # Scale the step so the hand's bound moves by a share of the reach, up to 1.5 x.
                step = direction / float(np.abs(direction) @ levers[4]) * reach * rng.uniform(0.0, 1.5)
                q = centre + step
                bounds = memory.bounds(q)
                if bounds is None:
                    continue  # another cell: the memory does not look there
                fresh = rooms.fresh(q)
                finite = np.isfinite(bounds)
                assert np.all(bounds[finite] <= fresh[finite] + TOLERANCE), (q, bounds, fresh)
                # The same pose with its angles a turn away (the walk's interior points are not wrapped).
                turned = q + 2.0 * math.pi * rng.choice([-1.0, 1.0], size=q.size) * periodic
                again = memory.bounds(turned)
                assert np.allclose(again, bounds, atol=1e-9, equal_nan=True)
                assert np.all(again[finite] <= rooms.fresh(turned)[finite] + TOLERANCE)
                if np.all(bounds >= rooms.validator.options.margin):
                    proven += 1
                    assert not rooms.reference.in_collision(q)
                elif np.any(bounds[:memory.links] < 0.0):
                    outside += 1
        print("proven free", proven, "outside", outside, "certificates", len(certificates))
        assert proven > 100 and outside > 50  # both sides of the bound were drawn
    finally:
        rooms.close()


@pytest.mark.slow
def test_motions_certified_through_the_memory_are_free_and_never_weaker_than_discrete():
    """Motions near earlier ones (the memory then answers): every accepted one is free under a
    dense check, and every one the discrete check rejects is rejected."""
    from shrink_sampler.robot.model import configuration_bounds

    rooms = _Rooms(202)
    rng = np.random.default_rng(4)
    low, high = configuration_bounds(rooms.world.bounds)
    try:
        accepted = rooms.fill(rng, 150)
        statistics = rooms.validator.statistics
        answers_before = statistics.memory_answers
        valid = invalid = 0
        for a, b in accepted:
            for _ in range(2):
                a2 = np.clip(a + rng.normal(scale=0.05, size=a.size), low, high)
                b2 = np.clip(b + rng.normal(scale=0.2, size=b.size), low, high)
                if rooms.reference.in_collision(a2):
                    continue
                s1, s2 = rooms.states(a2, b2)
                verdict = rooms.validator.checkMotion(s1(), s2())
                if verdict:
                    valid += 1
                    assert not rooms.dense_collision(s1, s2)
                else:
                    invalid += 1
                if not rooms.discrete.checkMotion(s1(), s2()):
                    assert not verdict
        answered = statistics.memory_answers - answers_before
        print("valid", valid, "invalid", invalid, "answered", answered, statistics.to_dict())
        assert valid > 50 and invalid > 5
        assert answered > 30 and statistics.memory_state_checks > 10
    finally:
        rooms.close()


def test_a_box_added_drops_the_certificates_it_may_touch_and_the_rest_still_hold():
    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.robot.model import ARM_REACH, BASE_RADIUS
    from shrink_sampler.world import Box, generate_world
    from shrink_sampler.world.edits import AddBox

    world = generate_world(41)
    crate = Box((0.5, 0.5, 0.4), (0.8, 0.6, 0.8), 0.3, "wall")
    edited = world.with_edits(AddBox(crate, "crate"))
    rooms = _Rooms(41, world)
    rng = np.random.default_rng(11)
    try:
        rooms.fill(rng, 200)
        memory = rooms.validator.memory
        before = memory.certificates()
        # Every point of the robot lies within BASE_RADIUS + ARM_REACH of its base axis; the
        # box's half-diagonal reaches the rest.
        radius = BASE_RADIUS + ARM_REACH + 0.5 * math.hypot(*crate.size[:2])
        cx, cy = crate.center[:2]
        stale = [math.hypot(q[0] - cx, q[1] - cy) < radius + values[:memory.links].max() for q, values in before]
        exact_entries = len(rooms.validator._cache)
        dropped = rooms.validator.forget_near(crate.center[:2], radius)
        after = memory.certificates()
        assert 0 < sum(stale) < len(before) and len(after) == len(before) - sum(stale)
        assert dropped == sum(stale) + exact_entries - len(rooms.validator._cache)
        with BulletScene(edited) as fresh:
            for q, values in after:
                links = values[:memory.links]
                finite = np.isfinite(links)
                measured = fresh.link_clearances(q, 2.0)
                assert np.all(links[finite] <= measured[finite] + TOLERANCE)
            # The drop was needed: some dropped certificate claims more than the edited world allows.
            too_large = sum(bool(np.any(values[:memory.links] > fresh.link_clearances(q, 2.0) + 0.01))
                            for (q, values), s in zip(before, stale) if s)
        print("stale", sum(stale), "of", len(before), "too large", too_large)
        assert too_large > 0
    finally:
        rooms.close()


@pytest.mark.slow
def test_remembered_bounds_of_the_iiwa_hold_for_its_links_and_self_pairs():
    """The generic robot (a fixed-base iiwa by its shelf, one bucket, self pairs measured): bounds
    near and past remembered certificates never exceed pybullet's fresh links' and pairs' clearances."""
    from shrink_sampler.ompl_adapter.bindings import ob
    from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionValidator
    from shrink_sampler.ompl_adapter.motion_clearances import RobotClearances
    from shrink_sampler.ompl_adapter.robot_validity_checker import RobotValidityChecker
    from shrink_sampler.ompl_adapter.seeding import seed_ompl
    from shrink_sampler.scenarios.arm_shelf import ArmShelfScene, _joint_space

    scene, reference = ArmShelfScene(), ArmShelfScene()
    try:
        space = _joint_space(scene.chain, 0.05)
        seed_ompl(5)
        si = ob.SpaceInformation(space)
        validity = RobotValidityChecker(si, scene.checker)
        si.setStateValidityChecker(validity)
        clearances = RobotClearances(si, validity, scene.chain)
        validator = CertifiedMotionValidator(si, clearances,
                                             CertifiedMotionOptions(free_space_memory=True, memory_per_cell=400))
        si.setup()
        sampler = space.allocDefaultStateSampler()
        s1, s2, scratch = ob.State(space), ob.State(space), ob.State(space)
        reach = 0.2 * space.getMaximumExtent()
        for _ in range(150):
            sampler.sampleUniform(s1())
            if reference.checker.in_collision(validity.configuration(s1())):
                continue
            sampler.sampleUniform(s2())
            distance = space.distance(s1(), s2())
            if distance > reach:
                space.interpolate(s1(), s2(), reach / distance, scratch())
                space.copyState(s2(), scratch())
            validator.checkMotion(s1(), s2())
        memory = validator.memory
        certificates = memory.certificates()
        assert len(certificates) > 50
        levers = np.vstack([clearances.link_levers, clearances.pair_levers])
        fastest = levers[int(np.argmax(levers.sum(axis=1)))]
        moving = levers.sum(axis=1) > 0  # a link no joint moves (the base on its table) never changes
        rng = np.random.default_rng(2)
        checker, pairs = reference.checker, range(len(reference.checker.self_pairs))
        proven = outside = 0
        for k in rng.choice(len(certificates), size=60, replace=False):
            centre, values = certificates[k]
            spread = float(np.max(values[np.isfinite(values)]))
            for _ in range(5):
                direction = rng.normal(size=centre.size)
                q = centre + direction / float(np.abs(direction) @ fastest) * spread * rng.uniform(0.0, 1.5)
                bounds = memory.bounds(q)
                fresh = np.concatenate([checker.link_clearances(q, 2.0),
                                        checker.some_self_pair_clearances(pairs, [2.0] * len(pairs))])
                finite = np.isfinite(bounds)
                assert np.all(bounds[finite] <= fresh[finite] + TOLERANCE), (q, bounds, fresh)
                if np.all(bounds[moving] >= validator.options.margin):
                    proven += 1
                    assert not checker.in_collision(q)
                elif np.any(bounds[moving] < 0.0):
                    outside += 1
        print("proven free", proven, "outside", outside, "certificates", len(certificates))
        assert proven > 20 and outside > 20
    finally:
        scene.close()
        reference.close()
