"""Conditions, arms and the index of a suite's run documents, which every report table reads.

A suite's runs fall into *conditions* (:class:`Condition`): what the compared runs share
besides task and seed, i.e. RRT*'s range and the budget (the iteration budget at each range;
each CPU-time budget at each range). Within a condition each *arm* (:class:`Arm`: a sampler
with its carve rule) is paired with uniform on the same task, seed and mission (same world,
start, goals and OMPL seed, see :mod:`shrink_sampler.planning.runs`).
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from shrink_sampler.experiments.suite import BenchSuite
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import TIME_BUDGET_SAMPLERS, RunSpec, TaskSpec

__all__ = ["Condition", "Arm", "RunIndex", "suite_conditions", "primary_condition", "suite_arms"]


@dataclass(frozen=True)
class Condition:
    """What the runs compared in one table share besides task and seed.

    Attributes
    ----------
    max_distance : float or None
        RRT*'s range (None: OMPL's default).
    iterations : int or None
        Iteration budget per mission (None in an equal-time condition).
    time_budget_s : float or None
        CPU-time budget per mission (equal-time conditions only).
    """

    max_distance: float | None
    iterations: int | None
    time_budget_s: float | None = None

    @property
    def equal_time(self) -> bool:
        return self.time_budget_s is not None

    @property
    def range_text(self) -> str:
        return "OMPL's default range" if self.max_distance is None else f"range {self.max_distance:g}"

    @property
    def label(self) -> str:
        budget = (f"{self.time_budget_s:g} CPU s per mission" if self.equal_time
                  else f"{self.iterations} iterations per mission")
        return f"{self.range_text}, {budget}"

    @property
    def range_cell(self) -> str:
        return "default" if self.max_distance is None else f"{self.max_distance:g}"


@dataclass(frozen=True)
class Arm:
    """A sampler with the carve rule (meaningless for uniform), the motion check it ran with and,
    in a world that changes between missions, what its knowledge does on a change (``on_change``,
    meaningful for shrink only)."""

    sampler: str
    carve: str
    motion_check: str = PlannerOptions.motion_check
    on_change: str = "follow"

    def label(self, suite: BenchSuite) -> str:
        details = [self.carve] if self.sampler == "shrink" and len(suite.carves) > 1 else []
        if len(suite.motion_checks) > 1:
            details.append(self.motion_check)
        if self.sampler == "shrink" and suite.task_changes and len(suite.on_change) > 1:
            details.append(f"{self.on_change} changes")
        return f"{self.sampler} ({', '.join(details)})" if details else self.sampler


def suite_conditions(suite: BenchSuite) -> list[Condition]:
    """Iteration-budget conditions (one per range) first, then the equal-time ones."""
    conditions = [Condition(r, suite.iterations) for r in suite.ranges] if suite.iterations is not None else []
    return conditions + [Condition(r, None, b) for b in suite.time_budgets_s for r in suite.ranges]


def primary_condition(suite: BenchSuite) -> Condition | None:
    """The iteration-budget condition of the plots: OMPL's default range if the suite has it."""
    conditions = [c for c in suite_conditions(suite) if not c.equal_time]
    return next((c for c in conditions if c.max_distance is None), conditions[0] if conditions else None)


def suite_arms(suite: BenchSuite, condition: Condition) -> list[Arm]:
    """Uniform, shrink with every carve rule (and, when tasks change, every ``on_change``), then
    the ceilings (iteration budgets only)."""
    samplers = [s for s in suite.samplers if not condition.equal_time or s in TIME_BUDGET_SAMPLERS]

    def modes(sampler: str) -> tuple[str, ...]:
        return suite.on_change if sampler == "shrink" and suite.task_changes else ("follow",)

    return [Arm(s, c, m, o) for m in suite.motion_checks for s in samplers if m in suite.motion_checks_of(s)
            for c in suite.carves_of(s) for o in modes(s)]


class RunIndex:
    """Run documents of one suite, looked up by condition, arm, task and seed."""

    def __init__(self, suite: BenchSuite, documents: Sequence[Mapping[str, Any]]) -> None:
        self.suite = suite
        self.documents = {RunSpec.from_dict(d["spec"]).key: d for d in documents}
        self.uniform = Arm("uniform", suite.carves[0], suite.motion_checks[0])

    def spec(self, condition: Condition, arm: Arm, task: TaskSpec, seed: int) -> RunSpec | None:
        """The run of ``arm`` on ``task`` and ``seed`` in ``condition``; None when there is none
        (a knowledge mode other than following changes, on a task whose world does not change)."""
        changes = self.suite.task_changes.get(task.id)
        if changes is None and arm.on_change != "follow":
            return None
        return RunSpec(task, seed, arm.sampler, condition.iterations, self.suite.time_limit_s, arm.carve,
                       max_distance=condition.max_distance, time_budget_s=condition.time_budget_s,
                       motion_check=arm.motion_check, changes=changes, on_change=arm.on_change)

    def document(self, condition: Condition, arm: Arm, task: TaskSpec, seed: int) -> Mapping[str, Any] | None:
        spec = self.spec(condition, arm, task, seed)
        return None if spec is None else self.documents.get(spec.key)

    def missions(self, condition: Condition, arm: Arm, task: TaskSpec, seed: int) -> list[dict[str, Any]] | None:
        document = self.document(condition, arm, task, seed)
        return None if document is None else document["missions"]

    def arm_missions(self, condition: Condition, arm: Arm, task: TaskSpec | None = None) -> list[dict[str, Any]]:
        """Every mission of ``arm`` in ``condition`` (of one task, or of all)."""
        tasks = self.suite.tasks if task is None else (task,)
        return [m for t in tasks for seed in self.suite.seeds for m in (self.missions(condition, arm, t, seed) or [])]

    def pairs(self, condition: Condition, task: TaskSpec, arm: Arm,
              base: Arm | None = None) -> Iterator[tuple[int, list[dict[str, Any]], list[dict[str, Any]]]]:
        """(seed, arm's missions, base's missions) for every seed where both runs exist."""
        base = base or self.uniform
        for seed in self.suite.seeds:
            a, b = self.missions(condition, arm, task, seed), self.missions(condition, base, task, seed)
            if a is not None and b is not None:
                yield seed, a, b

    def mission_pairs(self, condition: Condition, arm: Arm, task: TaskSpec | None = None,
                      base: Arm | None = None) -> list[tuple[dict[str, Any], dict[str, Any]]]:
        """(arm's mission, base's mission) of every paired mission (of one task, or of all)."""
        tasks = self.suite.tasks if task is None else (task,)
        return [(a, b) for t in tasks for _seed, ma, mb in self.pairs(condition, t, arm, base) for a, b in zip(ma, mb)]
