"""Paired statistics against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shrink_sampler.experiments.paired_statistics import (
    PairedSummary,
    bootstrap_median_ci,
    discordant_pairs_p,
    format_p,
    percent_differences,
    summarize_pairs,
    summarize_percentages,
    wilcoxon_p,
)


def test_percent_differences_by_hand():
    pct = percent_differences([90, 110, 0, 5, 150], [100, 100, 0, 0, 200])
    assert pct[:3].tolist() == [-10.0, 10.0, 0.0]
    assert math.isnan(pct[3])  # no baseline to be a percentage of
    assert pct[4] == -25.0


def test_percent_differences_rejects_unequal_lengths():
    with pytest.raises(ValueError, match="equal length"):
        percent_differences([1, 2], [1])


def test_bootstrap_of_two_values_spans_both():
    # Resampled medians of [0, 10]: 0 (p 1/4), 5 (p 1/2), 10 (p 1/4): the 2.5/97.5 percentiles are 0 and 10.
    assert bootstrap_median_ci([0.0, 10.0]) == (0.0, 10.0)


def test_bootstrap_constant_and_deterministic():
    assert bootstrap_median_ci([3.0] * 7) == (3.0, 3.0)
    values = np.random.default_rng(1).normal(size=30)
    first = bootstrap_median_ci(values)
    assert first == bootstrap_median_ci(values)
    assert first[0] <= np.median(values) <= first[1]


def test_bootstrap_undefined_and_bad_input():
    assert bootstrap_median_ci([1.0]) is None
    assert bootstrap_median_ci([1.0, float("nan")]) is None
    with pytest.raises(ValueError, match="confidence"):
        bootstrap_median_ci([1.0, 2.0], confidence=1.5)
    with pytest.raises(ValueError, match="resamples"):
        bootstrap_median_ci([1.0, 2.0], resamples=0)


def test_wilcoxon_exact_by_hand():
    uniform = np.array([10.0, 20.0, 30.0, 40.0, 50.0])
    # All five differences negative: exact two-sided p = 2 / 2**5.
    assert wilcoxon_p(uniform - [1, 2, 3, 4, 5], uniform) == pytest.approx(0.0625)
    # One difference of rank 2 has the other sign: T = 2, P(T <= 2) = 3 / 32, two-sided 6 / 32.
    assert wilcoxon_p(uniform + [-1, 2, -3, -4, -5], uniform) == pytest.approx(0.1875)


def test_wilcoxon_undefined_cases_give_none():
    assert wilcoxon_p([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]) is None  # every difference zero
    assert wilcoxon_p([1.0], [2.0]) is None
    assert wilcoxon_p([], []) is None
    with pytest.raises(ValueError, match="equal length"):
        wilcoxon_p([1.0, 2.0], [1.0])


def test_summaries_and_cells():
    summary = summarize_pairs([90, 150, 400], [100, 200, 400])
    assert summary.n == 3 and summary.median == -10.0
    assert summary.ci[0] <= -10.0 <= summary.ci[1]
    assert summary.p is not None
    assert summary.cell().startswith("-10.0 [")
    empty = PairedSummary(0, None, None, None)
    assert empty.cell() == "n/a" and empty.p_cell() == "n/a"
    pooled = summarize_percentages([-10.0, -20.0, float("nan"), -5.0])
    assert pooled.n == 3 and pooled.median == -10.0
    # +100 % and -50 % are the same factor both ways: their log ratios cancel, no signal.
    assert summarize_percentages([100.0, -50.0] * 4).p == pytest.approx(1.0)
    assert format_p(0.0004) == "<0.001" and format_p(0.0625) == "0.062"


def test_discordant_pairs_p_by_hand():
    # n = 6 discordant pairs, 1 for the first side: P(X <= 1) + P(X >= 5) = (1 + 6 + 6 + 1) / 64.
    assert discordant_pairs_p(1, 5) == pytest.approx(14 / 64)
    assert discordant_pairs_p(5, 1) == pytest.approx(14 / 64)
    assert discordant_pairs_p(0, 2) == pytest.approx(0.5)  # 2 * 0.5**2
    assert discordant_pairs_p(3, 3) == pytest.approx(1.0)
    assert discordant_pairs_p(0, 0) is None
    with pytest.raises(ValueError, match="only_first"):
        discordant_pairs_p(-1, 2)
