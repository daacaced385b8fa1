"""The ``rooms`` scenario: the project's mobile manipulator in Voronoi rooms (``shrink-sampler plan``).

The run is the bench's run (world seed ``seed``, run seed 0, six rooms, OMPL's default range),
planned through the one run pipeline; the summary has the same shape as the other scenarios'.
"""

from __future__ import annotations

from typing import Any

from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.validation import require_integer
from shrink_sampler.world.voronoi_rooms import MAX_SEED

NAME = "rooms"

#: Missions' fields the summary keeps (the whole MissionResult is in ``shrink-sampler plan --json``).
MISSION_FIELDS = ("mission", "solved", "rejected_nodes", "iterations", "rewires", "planning_time_s",
                  "planning_cpu_s", "collision_checks", "path_length", "carved_fraction", "certified_pybullet_queries",
                  "certified_certified_share")


def run(sampler: str = "shrink", goals: int = 3, seed: int = 41, iterations: int = 1000,
        rooms: int = 6, motion_check: str = PlannerOptions.motion_check) -> dict[str, Any]:
    """Plan ``goals`` successive missions in the rooms world of ``seed`` with one sampler.

    ``motion_check`` is one of ``MOTION_CHECKS`` (the certified one's statistics are the
    missions' ``certified_*`` fields, None with discrete checks).

    Returns
    -------
    dict
        JSON-ready: ``scenario``, ``sampler``, ``seed``, ``iterations``, ``motion_check``,
        ``missions`` (the fields of ``MISSION_FIELDS``) and ``totals``.
    """
    if sampler not in ("uniform", "shrink"):
        raise ConfigurationError(f"sampler must be 'uniform' or 'shrink', got {sampler!r}")
    seed = require_integer("seed", seed, 0, MAX_SEED)
    spec = RunSpec(TaskSpec(f"world{seed}", rooms, goals, seed), 0, sampler, iterations, motion_check=motion_check)
    result = execute_run(spec)
    missions = [{key: m.to_dict(include_path=False).get(key) for key in MISSION_FIELDS} for m in result.missions]
    return {
        "scenario": NAME,
        "sampler": sampler,
        "seed": int(seed),
        "iterations": iterations,
        "motion_check": motion_check,
        "missions": missions,
        "totals": {"rejected_nodes": sum(m["rejected_nodes"] for m in missions),
                   "solved": sum(bool(m["solved"]) for m in missions), "missions": len(missions),
                   "planning_time_s": sum(m["planning_time_s"] for m in missions),
                   "planning_cpu_s": sum(m["planning_cpu_s"] for m in missions)},
    }
