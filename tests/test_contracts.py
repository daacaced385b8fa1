"""One contract, every sampler (scikit-learn's ``check_estimator`` idea): the same checks for each.

The samplers: ``shrink`` under every registered carve rule (the built-in ones and a rule written
here), ``oracle``, the ceilings ``arm-oracle`` and ``valid-oracle``, and the drop-in
``ShrinkingSampler`` on an OMPL space. Each case carries an *independent* reference of what its
sampler must never draw: voxel-aligned boxes written out as inequalities, a brute-force
classification of every voxel against the oracle's regions, a fresh set of known boxes, or a
pybullet scene of the test's own. The checks: draws in bounds and never in carved space (also
when carves come between draws), uniform over what is left (chi-square against rejection
sampling with the reference), near and Gaussian draws free and where they belong, and, for
samplers with files, a save/load round trip and the refusal of a file made for something else.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import pytest
from scipy import stats

from shrink_sampler import ShrinkingSampler
from shrink_sampler.carving.arm_obstacles import KnownArmObstacles
from shrink_sampler.carving.base_regions import RoundedRectangleRegion
from shrink_sampler.carving.carve_rules import BaseRule, carve_rule_names, register_carve_rule
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.errors import FileFormatError
from shrink_sampler.ompl_adapter import ob, ou
from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES
from shrink_sampler.world import base_obstacle_boxes, generate_world

DEPTH = 6
DRAWS = 3000
#: Shoulder angle above which the test's own rule removes every configuration.
SHOULDER_LIMIT = 1.0


class NoHighShoulder(BaseRule):
    """A rule written here: the obstacle rule, and no shoulder above SHOULDER_LIMIT once anything collided."""

    rejects = True

    def __init__(self, context) -> None:
        super().__init__(context, "obstacle")
        self.mutation_count, self.grow_count, self.active = 0, 0, False

    def learn(self, reports) -> bool:
        changed = super().learn(reports)
        if reports and not self.active:
            self.active = True
            self.mutation_count += 1
            return True
        return changed

    def is_carved(self, q):
        q = np.asarray(q)
        return q[:, 3] > SHOULDER_LIMIT if self.active else np.zeros(q.shape[0], dtype=bool)

    def to_state(self):
        return {"active": self.active}

    def from_state(self, state, where):
        self.active = bool(state["active"])
        self.mutation_count += 1


register_carve_rule("test-no-high-shoulder", NoHighShoulder, replace=True)

WORLD = generate_world(41)


def _boxes_carved(q: np.ndarray) -> np.ndarray:
    """The voxel-aligned base boxes every shrink case carves (depth 6 over [-5, 5] x [-3, 3])."""
    x, y = q[:, 0], q[:, 1]
    return ((x >= 2.5) & (y >= 1.5)) | ((x < -2.5) & (y < 0.0))


def _carve_boxes(knowledge: ShrinkingSampling) -> None:
    knowledge.tree.carve_box(np.array([2.5, 1.5]), knowledge.high[:2])
    knowledge.tree.carve_box(knowledge.low[:2], np.array([-2.5, 0.0]))


def _world_footprints() -> dict[str, ObstacleFootprint]:
    return {f"box:{i}": ObstacleFootprint.of_box(box) for i, box in enumerate(WORLD.boxes)}


@dataclass
class Case:
    """A sampler with the draw protocol, and what the test knows independently about it."""

    name: str
    draw: Callable[[], np.ndarray]
    draw_near: Callable[[np.ndarray, float], np.ndarray]
    draw_gaussian: Callable[[np.ndarray, float], np.ndarray]
    low: np.ndarray
    high: np.ndarray
    angles: tuple[int, ...]
    carved: Callable[[np.ndarray], np.ndarray]  # the independent reference
    carve_more: Callable[[], None] | None = None  # a carve between draws (updates ``carved``)
    save: Callable[[object], None] | None = None
    load_copy: Callable[[object], Callable[[np.ndarray], np.ndarray]] | None = None  # -> its is_carved
    refuse: Callable[[object], None] | None = None  # loads a file for something else
    cells: Callable[[np.ndarray], np.ndarray] = field(default=lambda q: q)
    close: Callable[[], None] = field(default=lambda: None)


def _cells_7d(q: np.ndarray) -> np.ndarray:
    """4 x 3 x 2 bins over base x, base y and shoulder."""
    x = np.clip(((q[:, 0] + 5) / 10 * 4).astype(int), 0, 3)
    y = np.clip(((q[:, 1] + 3) / 6 * 3).astype(int), 0, 2)
    s = (q[:, 3] > 0).astype(int)
    return x * 6 + y * 2 + s


def shrink_case(rule: str, tmp_path) -> Case:
    knowledge = ShrinkingSampling(WORLD, ShrinkingSamplingOptions(carve=rule, depth=DEPTH, batch_size=512),
                                  rng=np.random.default_rng(7))
    _carve_boxes(knowledge)
    reference: list[Callable[[np.ndarray], np.ndarray]] = [_boxes_carved]
    later: list = []
    if rule == "arm":
        # Half the boxes known up front, the rest learnt from collision reports between draws.
        footprints = _world_footprints()
        names = sorted(footprints)
        first = {name: footprints[name] for name in names[::2]}
        knowledge.rule.from_state({"boxes": KnownArmObstacles(0.005, first).to_json()}, "test")
        reference.append(KnownArmObstacles(0.005, first).collides)
        rest = [CollisionReport(np.zeros(7), "forearm_link", name, np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1),
                                footprints[name]) for name in names[1::2]]
        later.append(lambda: knowledge.on_collision(rest))
        later.append(lambda: reference.append(KnownArmObstacles(0.005, footprints).collides))
    elif rule == "test-no-high-shoulder":
        knowledge.rule.from_state({"active": True}, "test")  # as after a first collision
        reference.append(lambda q: q[:, 3] > SHOULDER_LIMIT)
    extra = []

    def carved(q):
        out = np.zeros(q.shape[0], dtype=bool)
        for ref in reference + extra:
            out |= ref(q)
        return out

    def carve_more():
        knowledge.tree.carve_box(np.array([0.0, -3.0]), np.array([1.25, -1.5]))
        extra.append(lambda q: (q[:, 0] >= 0.0) & (q[:, 0] < 1.25) & (q[:, 1] < -1.5))
        for step in later:
            step()

    def load_copy(path):
        copy = ShrinkingSampling(WORLD, knowledge.options, rng=np.random.default_rng(8))
        copy.load_tree(path)
        return copy.is_carved

    def refuse(path):
        other = ShrinkingSampling(generate_world(42), knowledge.options, rng=np.random.default_rng(9))
        other.load_tree(path)

    return Case(f"shrink-{rule}", knowledge.draw, knowledge.draw_near, knowledge.draw_gaussian, knowledge.low,
                knowledge.high, CONTINUOUS_JOINT_INDICES, carved, carve_more, knowledge.save_tree, load_copy, refuse,
                _cells_7d)


def oracle_case(tmp_path) -> Case:
    knowledge = ShrinkingSampling.oracle(WORLD, ShrinkingSamplingOptions(depth=DEPTH, batch_size=512),
                                         rng=np.random.default_rng(10))
    # Brute force: every voxel of the grid against every base obstacle's region.
    n = 2**DEPTH
    low, high = knowledge.low[:2], knowledge.high[:2]
    size = (high - low) / n
    keys = np.stack(np.meshgrid(np.arange(n), np.arange(n), indexing="ij"), axis=-1).reshape(-1, 2)
    lo, hi = low + keys * size, low + (keys + 1) * size
    removed = np.zeros(len(keys), dtype=bool)
    margin, radius, height = 0.005, knowledge.carver.options.base_radius, knowledge.carver.options.base_height
    for box in base_obstacle_boxes(WORLD, height):
        f = ObstacleFootprint.of_box(box)
        if f.z_range[0] < height - margin and f.z_range[1] > margin:
            region = RoundedRectangleRegion(center=f.center, half_extents=f.half_extents, yaw=f.yaw,
                                            radius=radius - margin, axes=(0, 1))
            removed |= region.contains(lo, hi)
    grid = removed.reshape(n, n)

    def carved(q):
        k = np.clip(((q[:, :2] - low) / size).astype(int), 0, n - 1)
        return grid[k[:, 0], k[:, 1]]

    def load_copy(path):
        copy = ShrinkingSampling(WORLD, knowledge.options, rng=np.random.default_rng(11))
        copy.load_tree(path)
        return copy.is_carved

    def refuse(path):
        ShrinkingSampling(WORLD, ShrinkingSamplingOptions(carve="contact", depth=DEPTH),
                          rng=np.random.default_rng(12)).load_tree(path)

    assert grid.any()
    return Case("oracle", knowledge.draw, knowledge.draw_near, knowledge.draw_gaussian, knowledge.low,
                knowledge.high, CONTINUOUS_JOINT_INDICES, carved, None, knowledge.save_tree, load_copy, refuse,
                _cells_7d)


def ceiling_case(name: str) -> Case:
    from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
    from shrink_sampler.planning.ceiling_samplers import CEILING_RULES, CeilingSampling

    ceiling = CeilingSampling(WORLD, name, rng=np.random.default_rng(13))
    rule = CEILING_RULES[name]
    scene = BulletScene(WORLD, BulletSceneOptions(self_collisions=rule.self_collisions))

    def carved(q):
        return np.array([rule.rejects(scene.collisions(c)) for c in q])

    def close():
        ceiling.close()
        scene.close()

    return Case(name, ceiling.draw, ceiling.draw_near, ceiling.draw_gaussian, ceiling.proposal.low,
                ceiling.proposal.high, CONTINUOUS_JOINT_INDICES, carved, cells=_cells_7d, close=close)


def drop_in_case(tmp_path) -> Case:
    space = ob.RealVectorStateSpace(2)
    space.setBounds(0.0, 1.0)
    space.setup()
    sampler = ShrinkingSampler(space, tracked=(0, 1), depth=DEPTH, rng=np.random.default_rng(14), batch_size=512)
    sampler.carve_box([0.25, 0.0], [0.5, 0.75])
    state_sampler = sampler.allocator()(space)
    state, other = ob.State(space), ob.State(space)
    reals = ou.vectorDouble()
    extra = []

    def read(s) -> np.ndarray:
        space.copyToReals(reals, s())
        return np.array([reals[0], reals[1]])

    def write(s, q) -> None:
        space.copyToReals(reals, s())
        reals[0], reals[1] = float(q[0]), float(q[1])
        space.copyFromReals(s(), reals)

    def draw():
        state_sampler.sampleUniform(state())
        return read(state)

    def draw_near(center, distance):
        write(other, center)
        state_sampler.sampleUniformNear(state(), other(), distance)
        return read(state)

    def draw_gaussian(mean, std):
        write(other, mean)
        state_sampler.sampleGaussian(state(), other(), std)
        return read(state)

    def carved(q):
        out = (q[:, 0] >= 0.25) & (q[:, 0] < 0.5) & (q[:, 1] < 0.75)
        for ref in extra:
            out |= ref(q)
        return out

    def carve_more():
        sampler.carve_box([0.75, 0.5], [1.0, 1.0])
        extra.append(lambda q: (q[:, 0] >= 0.75) & (q[:, 1] >= 0.5))

    def save(path):
        sampler.save(path, signature="contract")

    def load_copy(path):
        copy = ShrinkingSampler(space, tracked=(0, 1), depth=DEPTH, rng=np.random.default_rng(15))
        copy.load(path, signature="contract")
        return lambda q: ~copy.tree.is_free(q)

    def refuse(path):
        ShrinkingSampler(space, tracked=(0, 1), depth=DEPTH, rng=np.random.default_rng(16)).load(
            path, signature="something else")

    def cells(q):
        return np.clip((q[:, 0] * 4).astype(int), 0, 3) * 4 + np.clip((q[:, 1] * 4).astype(int), 0, 3)

    return Case("drop-in", draw, draw_near, draw_gaussian, np.zeros(2), np.ones(2), (), carved, carve_more, save,
                load_copy, refuse, cells)


CASES = [f"shrink-{rule}" for rule in carve_rule_names()] + ["oracle", "arm-oracle", "valid-oracle", "drop-in"]
#: The ceilings check every draw in pybullet: slower, fewer draws.
CEILINGS = ("arm-oracle", "valid-oracle")


@pytest.fixture(params=CASES)
def case(request, tmp_path):
    name = request.param
    if name.startswith("shrink-"):
        made = shrink_case(name[len("shrink-"):], tmp_path)
    elif name == "oracle":
        made = oracle_case(tmp_path)
    elif name in CEILINGS:
        made = ceiling_case(name)
    else:
        made = drop_in_case(tmp_path)
    yield made
    made.close()


def _draws(case: Case) -> int:
    return 600 if case.name in CEILINGS else DRAWS


def _in_bounds(case: Case, q: np.ndarray) -> np.ndarray:
    inside = (q >= case.low) & (q <= case.high)
    for a in case.angles:
        inside[:, a] = (q[:, a] >= -np.pi) & (q[:, a] < np.pi)
    return inside.all(axis=1)


def test_draws_are_in_bounds_and_never_in_carved_space_also_with_carves_between_them(case):
    n = _draws(case)
    first = np.array([case.draw().copy() for _ in range(n // 2)])
    assert _in_bounds(case, first).all()
    assert not case.carved(first).any()
    if case.carve_more is not None:
        case.carve_more()
    second = np.array([case.draw().copy() for _ in range(n // 2)])
    assert _in_bounds(case, second).all()
    assert not case.carved(second).any(), "a draw lies in space carved before it was handed out"


def test_draws_are_uniform_over_what_is_left(case):
    n = _draws(case)
    draws = np.array([case.draw().copy() for _ in range(n)])
    rng = np.random.default_rng(17)
    reference = rng.uniform(case.low, case.high, size=(4 * n, case.low.size))
    reference = reference[~case.carved(reference)]
    cells = max(int(case.cells(reference).max()), int(case.cells(draws).max())) + 1
    table = np.array([np.bincount(case.cells(draws), minlength=cells),
                      np.bincount(case.cells(reference), minlength=cells)])
    table = table[:, table.sum(axis=0) > 0]
    _, p, _, _ = stats.chi2_contingency(table)
    assert p > 1e-3, f"{case.name}: draws are not uniform over the free space (p = {p:.2g})"


def test_near_and_gaussian_draws_are_free_and_where_they_belong(case):
    rng = np.random.default_rng(18)
    tries = 40 if case.name in CEILINGS else 300
    centers = []
    while len(centers) < tries:
        c = rng.uniform(case.low, case.high)
        if not case.carved(c[None, :])[0]:
            centers.append(c)
    span = case.high - case.low
    for center in centers:
        distance = 0.05 * float(span.min())
        q = case.draw_near(center, distance)
        assert _in_bounds(case, q[None, :])[0] and not case.carved(q[None, :])[0]
        g = case.draw_gaussian(center, distance)
        assert _in_bounds(case, g[None, :])[0] and not case.carved(g[None, :])[0]
    # Near draws around free centres land in the box (wrapped on angles) unless they fell back
    # to a uniform draw, which must stay the exception.
    distance = 0.05 * float(span.min())
    inside = []
    for c in centers:
        offset = np.abs(case.draw_near(c, distance) - c)
        for a in case.angles:
            offset[a] = min(offset[a], 2 * np.pi - offset[a])
        inside.append((offset <= distance + 1e-9).all())
    assert np.mean(inside) > 0.8


def test_save_and_load_round_trip_and_a_file_for_something_else_is_refused(case, tmp_path):
    if case.save is None:
        pytest.skip(f"{case.name} keeps no tree to save (SAMPLER_KINDS: keeps_tree is false)")
    if case.carve_more is not None:
        case.carve_more()
    path = tmp_path / "saved.sst"
    case.save(path)
    is_carved = case.load_copy(path)
    q = np.random.default_rng(19).uniform(case.low, case.high, size=(20_000, case.low.size))
    np.testing.assert_array_equal(is_carved(q), case.carved(q))
    with pytest.raises(FileFormatError):
        case.refuse(path)
    foreign = tmp_path / "foreign.sst"
    foreign.write_bytes(b"PK\x03\x04" + bytes(200))
    with pytest.raises(FileFormatError, match="bad magic"):
        case.load_copy(foreign)
