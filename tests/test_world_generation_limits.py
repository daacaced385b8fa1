"""World generation: a stop request ends it between draws, progress is reported, seeds are bounded."""

from __future__ import annotations

import pytest

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.world import WorldOptions, generate_world
from shrink_sampler.world.voronoi_rooms import MAX_SEED, GenerationStopped

#: 40 rooms on the default floor: every draw fails (the points jam), so generation runs long.
CROWDED = WorldOptions(rooms=40, max_attempts=100)


def test_should_stop_ends_generation_within_a_few_hundred_candidates():
    calls = []

    def stop_on_the_tenth_question() -> bool:
        calls.append(1)
        return len(calls) >= 10

    with pytest.raises(GenerationStopped):
        generate_world(41, CROWDED, should_stop=stop_on_the_tenth_question)
    assert len(calls) == 10  # asked again and again while drawing, and never after it answered True


def test_progress_counts_the_failed_draws():
    seen = []
    with pytest.raises(ConfigurationError, match="no valid draw in 5 attempts"):
        generate_world(41, WorldOptions(rooms=40, max_attempts=5), progress=lambda k, n: seen.append((k, n)))
    assert seen == [(1, 5), (2, 5), (3, 5), (4, 5)]


def test_a_stop_request_is_not_a_users_mistake_but_is_the_packages_error_type():
    from shrink_sampler.errors import ShrinkSamplerError

    assert issubclass(GenerationStopped, ShrinkSamplerError) and not issubclass(GenerationStopped, ValueError)


@pytest.mark.parametrize("seed", [-1, MAX_SEED + 1, 2**64])
def test_seeds_outside_what_numpy_and_sqlite_take_are_refused(seed):
    with pytest.raises(ConfigurationError, match=r"seed must be an integer in \[0, 9223372036854775807\]"):
        generate_world(seed)


def test_the_largest_seed_makes_a_world():
    assert generate_world(MAX_SEED).seed == MAX_SEED
