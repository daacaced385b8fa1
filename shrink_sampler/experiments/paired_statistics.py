"""Paired comparisons of two samplers: % differences, bootstrap intervals, Wilcoxon tests.

Conventions (the paper's): the % difference of a pair is ``100 * (shrink - uniform) / uniform``,
negative when the shrinking sampler scores lower (better for every metric compared here).
A summary over pairs is the median, its 95 % percentile-bootstrap confidence interval
(``BOOTSTRAP_RESAMPLES`` resamples drawn by a numpy Generator with a fixed seed, so the same
data always gives the same interval) and the two-sided Wilcoxon signed-rank p-value
(``scipy.stats.wilcoxon``) of the paired values (pooled over tasks: of the log ratios, see
:func:`summarize_percentages`). Where a statistic is undefined (too few pairs,
every difference zero) it is None, printed "n/a", never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.validation import require_integer

#: Bootstrap resamples per confidence interval.
BOOTSTRAP_RESAMPLES = 10_000
#: Seed of the bootstrap Generator (fixed: intervals are reproducible).
BOOTSTRAP_SEED = 20240605
CONFIDENCE = 0.95


def percent_differences(shrink: Sequence[float], uniform: Sequence[float]) -> np.ndarray:
    """``100 * (shrink - uniform) / uniform`` per pair, shape (n,).

    A pair with ``uniform == 0`` gives 0 when ``shrink == 0`` too and nan otherwise (no
    baseline to be a percentage of); callers drop the nans.

    Raises
    ------
    ConfigurationError
        When the two sequences differ in length or are not 1-D.
    """
    s = np.asarray(shrink, dtype=float)
    u = np.asarray(uniform, dtype=float)
    if s.ndim != 1 or s.shape != u.shape:
        raise ConfigurationError(f"shrink and uniform must be 1-D of equal length, got {s.shape} and {u.shape}")
    out = np.full(s.shape, np.nan)
    nonzero = u != 0
    out[nonzero] = 100.0 * (s[nonzero] - u[nonzero]) / u[nonzero]
    out[~nonzero & (s == 0)] = 0.0
    return out


def bootstrap_median_ci(values: Sequence[float], *, resamples: int = BOOTSTRAP_RESAMPLES,
                        confidence: float = CONFIDENCE, seed: int = BOOTSTRAP_SEED) -> tuple[float, float] | None:
    """Percentile-bootstrap confidence interval of the median of ``values`` (n,).

    Returns None for fewer than 2 finite values (a single value has no spread to resample).
    """
    if not 0.0 < confidence < 1.0:
        raise ConfigurationError(f"confidence must lie in (0, 1), got {confidence}")
    resamples = require_integer("resamples", resamples, minimum=1)
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 2:
        return None
    rng = np.random.default_rng(seed)
    medians = np.median(x[rng.integers(0, len(x), size=(resamples, len(x)))], axis=1)
    tail = 50.0 * (1.0 - confidence)
    low, high = np.percentile(medians, [tail, 100.0 - tail])
    return float(low), float(high)


def wilcoxon_p(shrink: Sequence[float], uniform: Sequence[float]) -> float | None:
    """Two-sided Wilcoxon signed-rank p-value of paired values (n,) each, or None.

    None when fewer than 2 pairs remain after dropping non-finite ones, or when every
    difference is zero (the test is undefined). Zero differences are dropped (``zero_method=
    "wilcox"``). With n <= 50 and no ties scipy computes the exact distribution, so 5 pairs
    can never give p below 0.0625.
    """
    s = np.asarray(shrink, dtype=float)
    u = np.asarray(uniform, dtype=float)
    if s.shape != u.shape or s.ndim != 1:
        raise ConfigurationError(f"shrink and uniform must be 1-D of equal length, got {s.shape} and {u.shape}")
    keep = np.isfinite(s) & np.isfinite(u)
    d = s[keep] - u[keep]
    if len(d) < 2 or np.all(d == 0):
        return None
    try:
        result = stats.wilcoxon(s[keep], u[keep], zero_method="wilcox", alternative="two-sided")
    except ValueError:
        return None
    p = float(result.pvalue)
    return p if math.isfinite(p) else None


@dataclass(frozen=True)
class PairedSummary:
    """Summary of one metric over n pairs.

    Attributes
    ----------
    n : int
        Pairs summarised (after exclusions).
    median : float or None
        Median % difference.
    ci : (float, float) or None
        95 % bootstrap interval of that median.
    p : float or None
        Wilcoxon signed-rank p-value of the paired raw values.
    """

    n: int
    median: float | None
    ci: tuple[float, float] | None
    p: float | None

    def cell(self, digits: int = 1) -> str:
        """``-12.3 [-20.1, -4.0]`` style text; "n/a" when there is nothing to show."""
        if self.median is None:
            return "n/a"
        text = f"{self.median:+.{digits}f}"
        if self.ci is not None:
            text += f" [{self.ci[0]:+.{digits}f}, {self.ci[1]:+.{digits}f}]"
        return text

    def p_cell(self) -> str:
        return format_p(self.p)


def format_p(p: float | None) -> str:
    if p is None:
        return "n/a"
    return f"{p:.2g}" if p >= 0.001 else "<0.001"


def summarize_pairs(shrink: Sequence[float], uniform: Sequence[float]) -> PairedSummary:
    """Median % difference, its bootstrap CI and the Wilcoxon p of paired values (n,) each.

    Pairs whose % difference is undefined (nan, see :func:`percent_differences`) are dropped
    from the median and the interval but kept in the test (a signed rank needs no baseline).
    """
    s = np.asarray(shrink, dtype=float)
    u = np.asarray(uniform, dtype=float)
    pct = percent_differences(s, u)
    finite = pct[np.isfinite(pct)]
    median = float(np.median(finite)) if len(finite) else None
    return PairedSummary(n=int(len(finite)), median=median, ci=bootstrap_median_ci(finite), p=wilcoxon_p(s, u))


def summarize_percentages(values: Sequence[float]) -> PairedSummary:
    """Median and bootstrap CI of % differences (n,), with a Wilcoxon p of their log ratios.

    Used to pool pairs of different tasks: the % difference is scale-free where the raw
    values of a 4-room and a 12-room task are not. The test is the one-sample signed-rank test
    of ``log(shrink / uniform) = log(1 + pct / 100)`` against 0, because the % difference itself
    is lopsided (twice as many is +100 %, half as many only -50 %), which would push a
    signed-rank test of the raw percentages towards "shrinking is worse". A ratio of 0
    (pct = -100) is clipped to 1e-9: it stays the most negative rank.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    median = float(np.median(x)) if len(x) else None
    log_ratio = np.log(np.maximum(1.0 + x / 100.0, 1e-9))
    return PairedSummary(n=int(len(x)), median=median, ci=bootstrap_median_ci(x),
                         p=wilcoxon_p(log_ratio, np.zeros_like(log_ratio)))


def discordant_pairs_p(only_first: int, only_second: int) -> float | None:
    """Two-sided exact sign test (McNemar's exact test) of paired successes, or None.

    ``only_first``: pairs where only the first sampler succeeded; ``only_second``: only the
    second. Pairs where both or neither succeeded carry no information about which is better
    and are not counted. Under the null each discordant pair is a fair coin. None without any
    discordant pair.
    """
    only_first = require_integer("only_first", only_first, minimum=0)
    only_second = require_integer("only_second", only_second, minimum=0)
    n = only_first + only_second
    if n == 0:
        return None
    return float(stats.binomtest(int(only_first), n, 0.5, alternative="two-sided").pvalue)
