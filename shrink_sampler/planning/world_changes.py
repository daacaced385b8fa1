"""Worlds that change between missions: what a :class:`MissionPlanner` does before a mission whose
world was edited.

Before mission i, :meth:`MissionPlanner.plan_sequence` applies ``changes.edits_before(i)``
(:class:`~shrink_sampler.world.changes.Changes`) through :func:`follow_world`: the pybullet scene
follows the edit (:meth:`BulletScene.follow_world`, so the validity checker answers for the
edited world), the sampling knowledge follows it (:meth:`ShrinkingSampling.follow_world`: what
a removed or moved box alone justified is free again, the rest stays carved) or is thrown away
(``on_change="forget"``), the certified motion check forgets every cached end-state clearance
(an added box may shrink any of them; forgetting all is simple and sound), and a kept roadmap
is dropped (its edges were checked in the old world).

A start or goal that an edit puts in collision makes that mission unsolvable: it is reported
(``solved`` False, 0 iterations, ``unsolvable`` saying why) instead of planned.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.world import World
from shrink_sampler.world.edits import WorldDifference

if TYPE_CHECKING:
    from shrink_sampler.planning.mission_planner import MissionPlanner, MissionResult

__all__ = ["ON_CHANGE_MODES", "follow_world", "forget_clearances_near", "blocked_endpoint", "unsolvable_result",
           "world_fields"]

#: What the sampling knowledge does when the world changes: ``follow`` the edit (keep what
#: still holds), or ``forget`` everything learnt (start afresh in the edited world).
ON_CHANGE_MODES = ("follow", "forget")


def follow_world(planner: MissionPlanner, world: World, on_change: str = "follow") -> WorldDifference:
    """Make ``planner`` (its scene, knowledge and caches) plan in ``world``, an edited stage of its own.

    Raises
    ------
    ConfigurationError
        For an unknown ``on_change``, or a sampling strategy that cannot follow a world edit
        (the ceiling samplers, whose own scenes are built once).
    """
    if on_change not in ON_CHANGE_MODES:
        raise ConfigurationError(f"on_change must be one of {ON_CHANGE_MODES}, got {on_change!r}")
    strategy = planner.strategy
    if strategy is not None and not hasattr(strategy, "follow_world"):
        raise ConfigurationError(f"the {planner.sampler_name} sampler cannot follow a world that changes "
                                 f"(plan it without changes)")
    difference = planner.scene.follow_world(world)
    planner.world = world
    if strategy is not None:
        if on_change == "forget":
            strategy.forget_all(world)
        else:
            strategy.follow_world(world)
    if planner.certified_validator is not None:
        forget_clearances_near(planner.certified_validator, world, difference)
    if planner.keeps_roadmap:
        planner.planner = None  # the next mission builds a roadmap in the edited world
    return difference


def forget_clearances_near(validator: Any, world: World, difference: WorldDifference) -> int:
    """Make ``validator`` forget the clearances every box new in ``world`` may shrink; returns how many.

    Every point of the robot lies within ``BASE_RADIUS + ARM_REACH`` of its base axis (the
    shoulder stands on it), and a box reaches ``half its footprint's diagonal`` from its centre,
    so a box farther than their sum plus a clearance's cap from the base cannot change it
    (:meth:`CertifiedMotionValidator.forget_near`). A moved box is new at its new place.
    """
    from shrink_sampler.robot.model import ARM_REACH, BASE_RADIUS

    forgotten = 0
    for box_id in difference.added_boxes:
        box = world.box_by_id(box_id)
        radius = BASE_RADIUS + ARM_REACH + 0.5 * float(np.hypot(box.size[0], box.size[1]))
        forgotten += validator.forget_near(box.center[:2], radius)
    return forgotten


def blocked_endpoint(planner: MissionPlanner, start: np.ndarray, goal: np.ndarray) -> str | None:
    """Why the mission from ``start`` to ``goal`` cannot be planned in the planner's world (None: it can)."""
    for label, q in (("start", start), ("goal", goal)):
        reports = planner.scene.collisions(np.asarray(q, dtype=float))
        if reports:
            hits = ", ".join(sorted({f"{r.robot_link} hits {r.obstacle}" for r in reports}))
            return f"the {label} configuration collides in the edited world ({hits})"
    return None


def unsolvable_result(planner: MissionPlanner, start: np.ndarray, goal: np.ndarray, reason: str) -> MissionResult:
    """The result of a mission not planned because ``reason`` (``solved`` False, nothing counted)."""
    from shrink_sampler.planning.mission_planner import MissionResult

    strategy = planner.strategy
    if strategy is not None:
        strategy.begin_mission()
    metrics = strategy.mission_metrics() if strategy is not None else {}
    result = MissionResult(
        mission=planner.missions_planned, sampler=planner.sampler_name, solved=False,
        first_solution_iteration=None, rejected_nodes=None, path_length=None, iterations=0,
        planning_time_s=0.0, planning_cpu_s=0.0, collision_checks=0, collisions=0, base_collisions=0,
        arm_collisions=0, self_collisions=0, start=[float(v) for v in start], goal=[float(v) for v in goal],
        range=planner.planner_range, extra={**metrics, "unsolvable": reason})
    planner.missions_planned += 1
    return result


def world_fields(world: World, difference: WorldDifference | None) -> dict[str, Any]:
    """The mission fields of a run with changes: the world's signature and the ids an edit
    before the mission changed (removed, added or moved boxes and gates)."""
    ids: set[str] = set()
    if difference is not None:
        ids.update(difference.removed_boxes, difference.added_boxes, difference.removed_gates,
                   difference.added_gates)
    return {"world_signature": world.signature(), "edits_applied": sorted(ids)}
