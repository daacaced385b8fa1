"""What a mission's metrics say about the sampler's knowledge: carved share, its trace, counts, times.

:class:`KnowledgeMetrics` is the bookkeeping part of
:class:`~shrink_sampler.carving.knowledge.ShrinkingSampling`: started per mission
(:meth:`begin_mission`), fed per iteration (:meth:`on_iteration`), read at the end
(:meth:`mission_metrics`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from shrink_sampler.carving.knowledge import ShrinkingSampling

__all__ = ["KnowledgeMetrics", "TRACE_EVERY", "ESTIMATE_SAMPLES"]

#: Iterations between two points of the per-mission carved-fraction trace.
TRACE_EVERY = 25
#: Proposals drawn at once while estimating the share of proposals a rejecting rule holds.
ESTIMATE_SAMPLES = 2048


class KnowledgeMetrics:
    """Per-mission counters and the carved-volume estimate of one :class:`ShrinkingSampling`."""

    def __init__(self, knowledge: ShrinkingSampling) -> None:
        self.knowledge = knowledge
        # A stream of its own, so that estimating the carved volume changes no draw.
        self._estimate_rng = knowledge.rng.spawn(1)[0] if knowledge.core.rejecting else None
        self._estimate: tuple[int, float] | None = None

    def forget_estimate(self) -> None:
        """Estimate the carved volume afresh (the knowledge was replaced)."""
        self._estimate = None

    def begin_mission(self) -> None:
        k = self.knowledge
        k.sampler_time_s = 0.0
        k.carve_time_s = 0.0
        # Under a rejecting rule: time spent estimating carved_fraction (its trace is a metric).
        k.estimate_time_s = 0.0
        self._statistics_at_start = k.carver.statistics.copy()
        k.carved_trace = [(0, self.carved_fraction)]

    def on_iteration(self, iteration: int) -> None:
        if iteration % TRACE_EVERY == 0:
            self.knowledge.carved_trace.append((iteration, self.carved_fraction))

    @property
    def carved_fraction(self) -> float:
        """Share of the configuration space's volume the sampler never draws (see ShrinkingSampling)."""
        core = self.knowledge.core
        base_free = float(core.tree.free_fraction)
        if not core.rejecting:
            return 1.0 - base_free
        return 1.0 - base_free * (1.0 - self._rejected_share())

    def _rejected_share(self) -> float:
        """Estimated share of the base tree's proposals that a rejecting rule holds."""
        core = self.knowledge.core
        state = sum(rule.mutation_count for rule in core.rules if rule.rejects)
        if self._estimate is not None and self._estimate[0] == state:
            return self._estimate[1]
        began = time.perf_counter()
        rng = self._estimate_rng
        q = rng.uniform(core.low, core.high, size=(ESTIMATE_SAMPLES, core.dimension))
        q[:, core.tracked] = core.tree.sample(ESTIMATE_SAMPLES, rng)
        share = 1.0 - float(core.free_of_rules(q).mean())
        self._estimate = (state, share)
        self.knowledge.estimate_time_s += time.perf_counter() - began
        return share

    def mission_metrics(self) -> dict[str, Any]:
        k = self.knowledge
        now, before = k.carver.statistics, self._statistics_at_start
        metrics = {
            "carved_fraction": self.carved_fraction,
            "carved_trace": [list(point) for point in k.carved_trace],
            "carves": now.carves - before.carves,
            "carves_skipped": now.skipped - before.skipped,
            "voxels_carved": now.voxels_removed - before.voxels_removed,
            "sampler_time_s": k.sampler_time_s,
            "carve_time_s": k.carve_time_s,
            "carve_mode": k.options.carve,
        }
        if k.core.rejecting:
            metrics["base_carved_fraction"] = 1.0 - float(k.core.tree.free_fraction)
            metrics["estimate_time_s"] = k.estimate_time_s
        metrics.update(k.rule.metrics())
        return metrics
