"""The certified motion check against independent references: a separate pybullet scene
checked densely (10x finer than the resolution), OMPL's own discrete check, brute-force
link point motion, and pybullet's self distances for the pairs proven apart."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
from shrink_sampler.ompl_adapter.bindings import ob
from shrink_sampler.ompl_adapter.certified_motion_validator import (
    CertifiedMotionOptions,
    CertifiedMotionValidator,
)
from shrink_sampler.ompl_adapter.motion_clearances import RoomsClearances
from shrink_sampler.ompl_adapter.state_space import (
    StateSpaceOptions,
    array_to_state,
    make_state_space,
    state_bounds,
    state_to_list,
)
from shrink_sampler.ompl_adapter.validity_checker import PybulletValidityChecker
from shrink_sampler.robot.lever_arms import (
    LINK_LEVER_ARMS,
    PROVEN_SEPARATE_PAIRS,
    proven_separations,
)
from shrink_sampler.robot.model import ROBOT_LINK_NAMES, configuration_bounds, link_frames
from shrink_sampler.world.voronoi_rooms import generate_world

#: OMPL's default RRT* range on the 10 x 6 m floor.
RANGE = 4.36


class _Setup:
    def __init__(self, world_seed: int, world=None) -> None:
        self.world = world if world is not None else generate_world(world_seed)
        self.scene = BulletScene(self.world)
        self.reference = BulletScene(self.world)  # the independent dense check's own client
        self.space = make_state_space(StateSpaceOptions(bounds=self.world.bounds))
        self.si = ob.SpaceInformation(self.space)
        self.checker = PybulletValidityChecker(self.si, self.scene)
        self.si.setStateValidityChecker(self.checker)
        self.certified = CertifiedMotionValidator(self.si, RoomsClearances(self.scene, self.checker))
        self.discrete = ob.DiscreteMotionValidator(self.si)
        self.si.setup()
        self.scratch = ob.State(self.space)

    def close(self) -> None:
        self.scene.close()
        self.reference.close()

    def random_motion(self, rng: np.random.Generator) -> tuple[ob.State, ob.State]:
        low, high = state_bounds(self.space)
        while True:
            start = rng.uniform(low, high)
            if not self.reference.in_collision(start):
                break
        s1, s2 = array_to_state(self.space, start), array_to_state(self.space, rng.uniform(low, high))
        distance = self.space.distance(s1(), s2())
        if distance > RANGE:  # as RRT* extends: at most the range
            self.space.interpolate(s1(), s2(), RANGE / distance, self.scratch())
            self.space.copyState(s2(), self.scratch())
        return s1, s2

    def dense_collision(self, s1: ob.State, s2: ob.State) -> bool:
        n = 10 * self.space.validSegmentCount(s1(), s2())
        for j in range(1, n + 1):
            self.space.interpolate(s1(), s2(), j / n, self.scratch())
            if self.reference.in_collision(state_to_list(self.scratch())):
                return True
        return False


@pytest.mark.slow
@pytest.mark.parametrize("world_seed", [101, 202])
def test_certified_motions_are_free_and_never_weaker_than_discrete(world_seed):
    setup = _Setup(world_seed)
    rng = np.random.default_rng(world_seed + 7)
    outcome = {"both valid": 0, "both invalid": 0, "certified only invalid": 0, "discrete tunnelled": 0}
    try:
        for _ in range(600):
            s1, s2 = setup.random_motion(rng)
            certified = setup.certified.checkMotion(s1(), s2())
            discrete = setup.discrete.checkMotion(s1(), s2())
            if certified:
                assert not setup.dense_collision(s1, s2), "a certified motion holds a colliding configuration"
            if not discrete:
                assert not certified, "the discrete check rejects a motion the certified one accepts"
            if certified and discrete:
                outcome["both valid"] += 1
            elif not certified and not discrete:
                outcome["both invalid"] += 1
            else:
                outcome["certified only invalid"] += 1
                # The certified check found a colliding state between two resolution states.
                assert setup.dense_collision(s1, s2)
                outcome["discrete tunnelled"] += 1
        statistics = setup.certified.statistics
        print(world_seed, outcome, statistics.to_dict())
        # Both kinds of motion occurred, and certificates did most of the work.
        assert outcome["both valid"] > 100 and outcome["both invalid"] > 100
        assert statistics.certified_share > 0.9
        assert statistics.clearance_queries < 0.25 * setup.checker.counters.checks
    finally:
        setup.close()


@pytest.mark.slow
def test_only_links_whose_certificates_run_out_are_measured_again():
    """Inside a motion the slow base is measured far less often than the fast hand (the end
    states measure every link), and every verdict stays sound."""
    setup = _Setup(303)
    rng = np.random.default_rng(5)
    measured = {name: 0 for name in ROBOT_LINK_NAMES}
    clearances = setup.certified.clearances
    some = clearances.some_link_clearances

    def count_some(q, links, caps):
        for k in links:
            measured[ROBOT_LINK_NAMES[k]] += 1
        return some(q, links, caps)

    clearances.some_link_clearances = count_some
    try:
        valid = 0
        for _ in range(150):
            s1, s2 = setup.random_motion(rng)
            if setup.certified.checkMotion(s1(), s2()):
                valid += 1
                assert not setup.dense_collision(s1, s2)
        assert valid > 30 and setup.certified.statistics.link_queries > 0
        assert measured["base_link"] < 0.6 * measured["hand_link"], measured
    finally:
        setup.close()


@pytest.mark.slow
def test_cached_end_states_keep_motions_sound_and_save_queries():
    """Rewiring-like motions: many share an end state. With the cache every verdict is still
    sound (dense check) and never weaker than discrete; the cache answers part of the queries."""
    setup = _Setup(404)
    uncached = CertifiedMotionValidator(setup.si, RoomsClearances(setup.scene, setup.checker),
                                        CertifiedMotionOptions(cache_size=0))
    small = CertifiedMotionValidator(setup.si, RoomsClearances(setup.scene, setup.checker),
                                     CertifiedMotionOptions(cache_size=3))
    rng = np.random.default_rng(5)
    try:
        valid = 0
        for _ in range(25):
            hub, _ = setup.random_motion(rng)
            for _ in range(8):
                _, spoke = setup.random_motion(rng)
                for a, b in ((hub, spoke), (spoke, hub)):
                    discrete = setup.discrete.checkMotion(a(), b())
                    for validator in (setup.certified, uncached, small):
                        verdict = validator.checkMotion(a(), b())
                        if verdict:
                            assert not setup.dense_collision(a, b)
                        if not discrete:
                            assert not verdict
                    valid += discrete
        cached, plain = setup.certified.statistics, uncached.statistics
        assert valid > 50 and plain.cache_hits == 0 and len(small._cache) <= 3
        assert cached.cache_hits > 100 and cached.clearance_queries < plain.clearance_queries
        assert cached.clearance_queries + cached.cache_hits >= plain.clearance_queries - plain.motions
        setup.certified.clear_cache()
        assert not setup.certified._cache
    finally:
        setup.close()


@pytest.mark.slow
def test_last_valid_is_a_free_prefix_and_reported_as_ompl_does():
    setup = _Setup(303)
    rng = np.random.default_rng(11)
    rejected = 0
    try:
        for _ in range(300):
            s1, s2 = setup.random_motion(rng)
            last = ob.State(setup.space)
            # OMPL's std::pair<State*, double> (ob.pairStateDouble) cannot be built from Python;
            # planners such as KPIECE1 pass one from C++. The validator uses only .first and .second.
            pair = _LastValid(last(), 0.5)
            valid = setup.certified.checkMotion(s1(), s2(), pair)
            assert valid == setup.certified.checkMotion(s1(), s2())
            if valid:
                continue
            rejected += 1
            fraction = pair.second
            assert 0.0 <= fraction < 1.0
            setup.space.interpolate(s1(), s2(), fraction, setup.scratch())
            assert state_to_list(last()) == pytest.approx(state_to_list(setup.scratch()), abs=1e-12)
            # Everything up to the reported fraction is free (checked densely on that prefix).
            prefix_end = ob.State(setup.space)
            setup.space.copyState(prefix_end(), last())
            if fraction > 0:
                assert not setup.dense_collision(s1, prefix_end)
        assert rejected > 50
    finally:
        setup.close()


class _LastValid:
    def __init__(self, first, second) -> None:
        self.first, self.second = first, second


def test_lever_arms_bound_the_motion_of_every_link_point():
    """Brute force: corners of each link's shape, moved by random joint changes, never travel
    farther than the lever-arm bound."""
    rng = np.random.default_rng(5)
    low, high = configuration_bounds((-5.0, 5.0, -3.0, 3.0))
    # Shape points in each link frame: cylinder rims (axis x for the arm links), hand corners.
    angles = np.linspace(0.0, 2.0 * math.pi, 16, endpoint=False)
    rim = np.stack([np.zeros(16), 0.025 * np.cos(angles), 0.025 * np.sin(angles)], axis=1)
    points = {
        "base_link": np.concatenate([np.stack([0.2 * np.cos(angles), np.full(16, y), 0.2 * np.sin(angles)], axis=1)
                                     for y in (-0.525, -0.025)]),
        "lower_arm_link": np.concatenate([rim, rim + [0.5, 0, 0]]),
        "forearm_link": np.concatenate([rim, rim + [0.25, 0, 0]]),
        "wrist_link": np.concatenate([rim, rim + [0.125, 0, 0]]),
        "hand_link": np.array([[sx * 0.005, sy * 0.025, sz * 0.05] for sx in (-1, 1) for sy in (-1, 1)
                               for sz in (-1, 1)]),
    }
    q = rng.uniform(low, high, (400, 7))
    step = rng.normal(0.0, 0.3, (400, 7)) * (rng.random((400, 7)) < 0.5)
    q2 = np.clip(q + step, low, high)
    q2[:, [2, 6]] = q[:, [2, 6]] + step[:, [2, 6]]  # angles may wrap
    frames_a, frames_b = link_frames(q), link_frames(q2)
    for k, name in enumerate(ROBOT_LINK_NAMES):
        homogeneous = np.column_stack([points[name], np.ones(len(points[name]))])
        moved = np.linalg.norm(np.einsum("nij,pj->npi", frames_b[:, k] - frames_a[:, k], homogeneous)[:, :, :3], axis=2)
        bound = np.abs(q2 - q) @ LINK_LEVER_ARMS[k]
        assert (moved.max(axis=1) <= bound + 1e-12).all(), name


def test_pairs_proven_apart_stay_apart_in_pybullet():
    rng = np.random.default_rng(9)
    world = generate_world(404)
    separations = proven_separations()
    assert all(v > 0 for v in separations.values())
    low, high = configuration_bounds(world.bounds)
    with BulletScene(world, BulletSceneOptions()) as scene:
        nearest = {pair: math.inf for pair in PROVEN_SEPARATE_PAIRS}
        for q in rng.uniform(low, high, (3000, 7)):
            scene.set_configuration(q)
            distances = scene.link_pair_clearances(PROVEN_SEPARATE_PAIRS, 1.0)
            for pair, d in zip(PROVEN_SEPARATE_PAIRS, distances):
                nearest[pair] = min(nearest[pair], d)
        for pair in PROVEN_SEPARATE_PAIRS:
            # pybullet's distance exceeds the URDF shapes' by at most 1.5 mm (rounded edges).
            assert nearest[pair] >= separations[pair] - 0.002, pair


def test_link_clearances_match_the_boxes_one_by_one():
    from shrink_sampler.collision.bullet_scene import pybullet

    rng = np.random.default_rng(3)
    world = generate_world(505)
    low, high = configuration_bounds(world.bounds)
    with BulletScene(world) as scene:
        slot = {scene.link_names[j]: j for j in scene.link_names}
        for q in rng.uniform(low, high, (200, 7)):
            clearances = scene.link_clearances(q, 0.7)
            for k, name in enumerate(ROBOT_LINK_NAMES):
                expected = 0.7
                for body in scene.box_body_ids:
                    for point in pybullet.getClosestPoints(scene.robot, body, 0.7, slot[name],
                                                           physicsClientId=scene.client_id):
                        expected = min(expected, point[8])
                assert clearances[k] == pytest.approx(expected, abs=1e-9)
            assert bool((clearances < 0).any()) == any(not r.is_self_collision for r in scene.collisions(q))
            # Some links alone, each with a cap of its own, answer as the whole query where both look.
            links = sorted(rng.choice(len(ROBOT_LINK_NAMES), 2, replace=False).tolist())
            caps = rng.uniform(0.05, 0.7, 2).tolist()
            for k, cap, value in zip(links, caps, scene.some_link_clearances(q, links, caps)):
                assert value == pytest.approx(min(cap, clearances[k]), abs=1e-9)


def test_a_planar_translation_needs_equal_lever_arms():
    """The walk bounds a planar slide by hypot(dx, dy): only sound where x and y move every point alike."""
    setup = _Setup(101)
    try:
        clearances = RoomsClearances(setup.scene, setup.checker)
        clearances.link_levers = clearances.link_levers.copy()
        clearances.link_levers[2, 1] = 0.5
        with pytest.raises(ValueError, match="planar translation's two link lever arm columns 0 and 1 differ"):
            CertifiedMotionValidator(setup.si, clearances)
    finally:
        setup.close()


def test_options_refuse_bad_values():
    with pytest.raises(ValueError, match="margin"):
        CertifiedMotionOptions(margin=0.0)
    with pytest.raises(ValueError, match="max_cap"):
        CertifiedMotionOptions(max_cap=0.001)
    with pytest.raises(ValueError, match="cache_size must be an integer >= 0"):
        CertifiedMotionOptions(cache_size=-1)


def test_known_collisions_reject_without_queries_and_keep_motions_sound():
    """Knowledge that answers True only where the robot truly collides (here: a separate scene):
    every motion it passes is still checked soundly (dense check), a rejection costs no query of
    the validator's scene beyond the end state's check, and no motion that the walk alone
    rejects is accepted."""
    setup = _Setup(101)

    def truly_colliding(q: np.ndarray) -> np.ndarray:
        return np.array([setup.reference.in_collision(row) for row in q])

    knowing = CertifiedMotionValidator(setup.si, RoomsClearances(setup.scene, setup.checker),
                                       CertifiedMotionOptions(known_interior=8), known_collision=truly_colliding)
    rng = np.random.default_rng(9)
    try:
        known = 0
        for _ in range(120):
            s1, s2 = setup.random_motion(rng)
            plain = setup.certified.checkMotion(s1(), s2())
            before = knowing.statistics.pybullet_queries
            verdict = knowing.checkMotion(s1(), s2())
            if knowing.known_rejection:
                known += 1  # after the end state's check, no query
                assert not verdict and knowing.statistics.pybullet_queries == before + 1
                assert setup.dense_collision(s1, s2)
            if verdict:
                assert plain and not setup.dense_collision(s1, s2)
            else:
                assert not plain or setup.dense_collision(s1, s2)
        print("known rejections", known)
        assert known > 20 and knowing.statistics.known_rejections == known
        assert knowing.statistics.pybullet_queries < setup.certified.statistics.pybullet_queries
    finally:
        setup.close()


def test_the_instrumented_validator_consults_the_knowledge_on_extensions_only():
    from shrink_sampler.ompl_adapter.motion_validator import InstrumentedMotionValidator

    setup = _Setup(101)
    asked: list[int] = []

    def knows_nothing(q: np.ndarray) -> np.ndarray:
        asked.append(len(q))
        return np.zeros(len(q), dtype=bool)

    certified = CertifiedMotionValidator(setup.si, RoomsClearances(setup.scene, setup.checker),
                                         CertifiedMotionOptions(known_interior=8), known_collision=knows_nothing)
    instrumented = InstrumentedMotionValidator(setup.si, lambda: setup.checker.counters.checks,
                                               lambda: setup.checker.last_reports, certified)
    rng = np.random.default_rng(4)
    try:
        for _ in range(5):
            instrumented.begin_iteration()
            motions = [setup.random_motion(rng) for _ in range(3)]
            for s1, s2 in motions:
                plain = setup.certified.checkMotion(s1(), s2())
                assert instrumented.checkMotion(s1(), s2()) == plain
        # At most once per iteration: the extension, when its end state is free.
        assert 0 < len(asked) <= 5 and instrumented.counters.motion_checks == 15
        assert len(asked) == 5 - instrumented.counters.extensions_rejected_state
    finally:
        setup.close()
