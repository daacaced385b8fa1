"""Experience draws: near earlier solutions with a stated share, uniform over what is left otherwise."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from shrink_sampler.carving.base_regions import DiscRegion
from shrink_sampler.carving.experience import HALF_WIDTHS, MAX_STATES, ExperienceMemory, densify
from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run
from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES

PERIODIC = list(CONTINUOUS_JOINT_INDICES)
CENTER = np.array([1.0, 0.5, 0.2, 0.3, -0.4, 0.5, 3.0])  # wrist roll's box wraps past pi


def _wrapped(d: np.ndarray) -> np.ndarray:
    return (d + np.pi) % (2 * np.pi) - np.pi


def _in_box(q: np.ndarray, center: np.ndarray, half_widths: np.ndarray) -> np.ndarray:
    """Independent of the sampler: within the half-widths, angles compared along the circle."""
    d = q - center
    d[:, PERIODIC] = _wrapped(d[:, PERIODIC])
    return np.all(np.abs(d) <= half_widths + 1e-12, axis=1)


def _carved_knowledge(world, share: float, seed: int = 3) -> ShrinkingSampling:
    knowledge = ShrinkingSampling(world, ShrinkingSamplingOptions(depth=6, experience_share=share),
                                  rng=np.random.default_rng(seed))
    # Carved discs, one cutting into the experience box, so that its rejection is exercised.
    for center, radius in (((1.25, 0.5), 0.2), ((-2.0, 1.0), 0.8), ((3.0, -1.5), 0.6)):
        knowledge.tree.carve_region(DiscRegion(center=np.array(center), radius=radius, axes=(0, 1)))
    return knowledge


def _draws(knowledge: ShrinkingSampling, n: int) -> tuple[np.ndarray, np.ndarray]:
    draws, tags = np.empty((n, 7)), np.zeros(n, dtype=bool)
    experience = knowledge.core.experience
    for i in range(n):
        draws[i] = knowledge.draw()
        tags[i] = experience is not None and experience.last_was_experience
    return draws, tags


def test_share_zero_draws_exactly_what_the_sampler_draws_without_the_feature(world41):
    def stream(options: ShrinkingSamplingOptions, remember: bool) -> np.ndarray:
        knowledge = ShrinkingSampling(world41, options, rng=np.random.default_rng(11))
        if remember:
            knowledge.remember_path(np.array([CENTER, CENTER + 0.5]))
        first = np.array([knowledge.draw().copy() for _ in range(500)])
        knowledge.tree.carve_region(DiscRegion(center=first[0, :2], radius=1.0, axes=(0, 1)))
        return np.concatenate([first, [knowledge.draw().copy() for _ in range(2500)],
                               [knowledge.draw_near(CENTER, 0.4) for _ in range(50)]])

    plain = stream(ShrinkingSamplingOptions(), False)
    assert np.array_equal(plain, stream(ShrinkingSamplingOptions(experience_share=0.0), True))
    assert ShrinkingSampling(world41, rng=np.random.default_rng(0)).core.experience is None
    # On, with nothing remembered yet (a first mission): no random number is spent either.
    assert np.array_equal(plain, stream(ShrinkingSamplingOptions(experience_share=0.3), False))
    # On and remembered: the stream differs (the test can fail).
    assert not np.array_equal(plain, stream(ShrinkingSamplingOptions(experience_share=0.3), True))


@pytest.mark.parametrize("share", [0.1, 0.4])
def test_share_of_draws_in_the_experience_box_is_the_stated_mixture(world41, share):
    knowledge = _carved_knowledge(world41, share)
    knowledge.remember_path(CENTER[None, :])
    # A wider box than the default, so that the uniform part also lands in it measurably often.
    wide = (knowledge.high - knowledge.low) / 4
    knowledge.core.experience.half_widths = wide
    n = 20_000
    draws, tags = _draws(knowledge, n)
    assert not knowledge.is_carved(draws).any()
    inside = _in_box(draws, CENTER, wide)
    assert inside[tags].all()
    # The box's share of the free volume, from an independent count of uniform points.
    rng = np.random.default_rng(99)
    points = rng.uniform(knowledge.low, knowledge.high, size=(400_000, 7))
    points = points[~knowledge.is_carved(points)]
    volume_share = _in_box(points, CENTER, wide).mean()
    assert 0.001 < volume_share < 0.02
    expected = share + (1.0 - share) * volume_share
    sigma = np.sqrt(expected * (1 - expected) / n + ((1 - share) ** 2) * volume_share / len(points))
    assert abs(inside.mean() - expected) < 4 * sigma
    # The tag is a Bernoulli(share) per draw (no fallbacks here: the box is mostly free).
    assert knowledge.core.experience.fallbacks == 0
    assert abs(tags.mean() - share) < 4 * np.sqrt(share * (1 - share) / n)


def test_draws_not_tagged_as_experience_stay_uniform_over_what_is_left(world41):
    knowledge = _carved_knowledge(world41, 0.4, seed=5)
    knowledge.remember_path(np.array([CENTER, CENTER + np.array([2.0, -1.0, 0, 0, 0, 0, 0])]))
    n = 30_000
    draws, tags = _draws(knowledge, n)
    uniform = draws[~tags]
    tree = knowledge.tree
    bins = 8
    keys = np.stack(np.meshgrid(np.arange(64), np.arange(64), indexing="ij"), -1).reshape(-1, 2)
    expected = np.zeros((bins, bins))
    np.add.at(expected, (keys[:, 0] // 8, keys[:, 1] // 8), tree.is_free_voxel(keys))
    cells = np.floor((uniform[:, :2] - tree.low) / (tree.high - tree.low) * bins).astype(int)
    observed = np.zeros((bins, bins))
    np.add.at(observed, (cells[:, 0], cells[:, 1]), 1)
    mask = expected > 0
    assert observed[~mask].sum() == 0
    _, p = stats.chisquare(observed[mask], expected[mask] * observed[mask].sum() / expected[mask].sum())
    assert p > 0.001
    for d in range(2, 7):
        lo, hi = knowledge.low[d], knowledge.high[d]
        assert stats.kstest(uniform[:, d], stats.uniform(lo, hi - lo).cdf).pvalue > 0.001
    # The mixture as a whole concentrates where it should: far more draws in the box than uniform.
    assert _in_box(draws, CENTER, HALF_WIDTHS).mean() > 10 * _in_box(uniform, CENTER, HALF_WIDTHS).mean()


def test_experience_draws_are_uniform_in_the_free_part_of_their_box(world41):
    knowledge = _carved_knowledge(world41, 0.9, seed=8)
    knowledge.remember_path(CENTER[None, :])
    draws, tags = _draws(knowledge, 8000)
    near = draws[tags]
    assert not knowledge.is_carved(near).any()
    # Reference: independent uniform points of the box, less the carved ones, on a 6 x 6 grid of x, y.
    rng = np.random.default_rng(123)
    low, high = CENTER - HALF_WIDTHS, CENTER + HALF_WIDTHS
    reference = rng.uniform(low, high, size=(200_000, 7))
    reference[:, PERIODIC] = _wrapped(reference[:, PERIODIC])
    reference = reference[~knowledge.is_carved(reference)]

    def histogram(q: np.ndarray) -> np.ndarray:
        cells = np.clip(np.floor((q[:, :2] - low[:2]) / (high[:2] - low[:2]) * 6).astype(int), 0, 5)
        counts = np.zeros((6, 6))
        np.add.at(counts, (cells[:, 0], cells[:, 1]), 1)
        return counts.ravel()

    observed, expected = histogram(near), histogram(reference)
    assert observed[expected == 0].sum() == 0
    keep = expected > 0
    _, p = stats.chisquare(observed[keep], expected[keep] * observed[keep].sum() / expected[keep].sum())
    assert p > 0.001


def test_no_draw_lies_in_space_carved_after_the_path_was_remembered(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(experience_share=0.5),
                                  rng=np.random.default_rng(4))
    knowledge.remember_path(CENTER[None, :])
    knowledge.draw()
    knowledge.tree.carve_region(DiscRegion(center=CENTER[:2], radius=0.25, axes=(0, 1)))
    draws, tags = _draws(knowledge, 4000)
    assert tags.any()
    assert not knowledge.is_carved(draws).any()
    # Independent of the tree: nothing deeper in the disc than one voxel diagonal.
    diagonal = np.linalg.norm((knowledge.tree.high - knowledge.tree.low) / 2 ** knowledge.options.depth)
    assert np.linalg.norm(draws[:, :2] - CENTER[:2], axis=1).min() > 0.25 - diagonal


def test_a_fully_carved_box_falls_back_to_the_uniform_draw(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(experience_share=0.5),
                                  rng=np.random.default_rng(4))
    knowledge.remember_path(CENTER[None, :])
    knowledge.tree.carve_region(DiscRegion(center=CENTER[:2], radius=1.0, axes=(0, 1)))
    draws, tags = _draws(knowledge, 400)
    assert not tags.any() and knowledge.core.experience.fallbacks > 100
    assert not knowledge.is_carved(draws).any()


def test_densify_keeps_the_states_and_bounds_the_spacing():
    rng = np.random.default_rng(0)
    path = rng.uniform(-3, 3, size=(6, 7))
    path[:, PERIODIC] = _wrapped(path[:, PERIODIC])
    dense = densify(path, PERIODIC, 0.2)
    step = np.diff(dense, axis=0)
    step[:, PERIODIC] = _wrapped(step[:, PERIODIC])
    assert np.abs(step).max() <= 0.2 + 1e-12
    for state in path:  # every original state is among the dense ones
        d = dense - state
        d[:, PERIODIC] = _wrapped(d[:, PERIODIC])
        assert np.abs(d).max(axis=1).min() < 1e-9
    assert np.all(np.abs(dense[:, PERIODIC]) <= np.pi)
    # Across the seam an angle takes the short way (3.0 -> -3.0 is 0.28 rad, two steps).
    seam = densify(np.array([[0, 0, 3.0, 0, 0, 0, 0], [0, 0, -3.0, 0, 0, 0, 0]]), PERIODIC, 0.2)
    assert len(seam) == 3


def test_memory_keeps_the_last_states_only():
    memory = ExperienceMemory(7, PERIODIC, max_states=50, spacing=0.2)
    for k in range(10):
        memory.remember(np.array([[k, 0, 0, 0, 0, 0, 0], [k + 1.0, 0, 0, 0, 0, 0, 0]]))
    assert len(memory) == 50 and memory.paths_remembered == 10
    # 6 states a path, 60 in all: the first 10 (path 0 and most of path 1) are forgotten.
    assert memory.states[-1, 0] == 10.0 and memory.states[0, 0] == pytest.approx(1.8)
    assert ExperienceMemory(7, PERIODIC).max_states == MAX_STATES
    with pytest.raises(ValueError, match="shape"):
        memory.remember(np.zeros((3, 6)))


@pytest.mark.parametrize("share", [1.0, -0.1, float("nan"), True, "0.1"])
def test_a_share_outside_zero_to_one_is_refused(share):
    with pytest.raises(ConfigurationError, match="experience_share"):
        ShrinkingSamplingOptions(experience_share=share)


def test_run_keys_and_files_without_experience_are_unchanged():
    task = TaskSpec("w", 4, 2, 100)
    plain = RunSpec(task, 0, "shrink")
    assert plain.key == "w_seed0_shrink" and "experience_share" not in plain.to_dict()
    assert RunSpec.from_dict(plain.to_dict()) == plain
    on = RunSpec(task, 0, "shrink", experience_share=0.25)
    assert on.key == "w_seed0_shrink-exp0.25" and RunSpec.from_dict(on.to_dict()) == on
    assert not plain.same_run(on.to_dict())
    # The uniform sampler ignores it, as it ignores the carve rule.
    assert RunSpec(task, 0, "uniform", experience_share=0.25).key == "w_seed0_uniform"
    with pytest.raises(ConfigurationError, match="experience_share"):
        RunSpec(task, 0, "shrink", experience_share=1.5)


def test_solved_missions_paths_are_remembered_and_drawn_near():
    spec = RunSpec(TaskSpec("w", 4, 3, 100), 0, "shrink", iterations=300, experience_share=0.25)
    result = execute_run(spec)
    solved = [m for m in result.missions if m.solved]
    assert solved
    memory = result.strategy.experience_memory
    assert memory.paths_remembered == len(solved)
    last = np.array(solved[-1].path)
    d = memory.states[:, None, :] - last[None, :, :]
    d[..., PERIODIC] = _wrapped(d[..., PERIODIC])
    assert np.abs(d).max(axis=2).min(axis=0).max() < 1e-9  # every state of the last path is remembered
    assert result.strategy.core.experience.experience_draws > 0


def test_plan_takes_the_share_and_refuses_it_where_it_does_not_apply(capsys):
    import json

    from shrink_sampler.cli import main

    assert main(["plan", "--seed", "41", "--goals", "2", "--iterations", "60", "--sampler", "shrink",
                 "--experience-share", "0.25", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert document["spec"]["experience_share"] == 0.25
    assert main(["plan", "--seed", "41", "--goals", "1", "--sampler", "uniform", "--experience-share", "0.25"]) == 2
    assert "--experience-share applies to --sampler shrink" in capsys.readouterr().err
    assert main(["plan", "--seed", "41", "--goals", "1", "--sampler", "shrink", "--experience-share", "1"]) == 2
    assert "experience_share must lie in [0, 1)" in capsys.readouterr().err


def test_forgetting_everything_forgets_the_remembered_paths(world41):
    knowledge = ShrinkingSampling(world41, ShrinkingSamplingOptions(experience_share=0.5),
                                  rng=np.random.default_rng(2))
    knowledge.remember_path(CENTER[None, :])
    knowledge.forget_all(world41)
    assert len(knowledge.experience_memory) == 0
    _, tags = _draws(knowledge, 200)
    assert not tags.any()
