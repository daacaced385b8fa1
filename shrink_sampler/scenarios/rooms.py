"""The ``rooms`` scenario: the project's mobile manipulator in Voronoi rooms (``shrink-sampler plan``).

The run is the bench's run (world seed ``seed``, run seed 0, six rooms, OMPL's default range),
planned through the one run pipeline; the summary has the same shape as the other scenarios'.
"""

from __future__ import annotations

from typing import Any

from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run

NAME = "rooms"

#: Missions' fields the summary keeps (the whole MissionResult is in ``shrink-sampler plan --json``).
MISSION_FIELDS = ("mission", "solved", "rejected_nodes", "iterations", "rewires", "planning_time_s",
                  "planning_cpu_s", "collision_checks", "path_length", "carved_fraction")


def run(sampler: str = "shrink", goals: int = 3, seed: int = 41, iterations: int = 1000,
        rooms: int = 6) -> dict[str, Any]:
    """Plan ``goals`` successive missions in the rooms world of ``seed`` with one sampler.

    Returns
    -------
    dict
        JSON-ready: ``scenario``, ``sampler``, ``seed``, ``iterations``, ``missions`` (the
        fields of ``MISSION_FIELDS``) and ``totals``.
    """
    if sampler not in ("uniform", "shrink"):
        raise ValueError(f"sampler must be 'uniform' or 'shrink', got {sampler!r}")
    spec = RunSpec(TaskSpec(f"world{seed}", rooms, goals, seed), 0, sampler, iterations)
    result = execute_run(spec)
    missions = [{key: m.to_dict(include_path=False).get(key) for key in MISSION_FIELDS} for m in result.missions]
    return {
        "scenario": NAME,
        "sampler": sampler,
        "seed": int(seed),
        "iterations": iterations,
        "missions": missions,
        "totals": {"rejected_nodes": sum(m["rejected_nodes"] for m in missions),
                   "solved": sum(bool(m["solved"]) for m in missions), "missions": len(missions),
                   "planning_time_s": sum(m["planning_time_s"] for m in missions),
                   "planning_cpu_s": sum(m["planning_cpu_s"] for m in missions)},
    }
