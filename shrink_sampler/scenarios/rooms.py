"""The ``rooms`` scenario: the project's mobile manipulator in Voronoi rooms (``shrink-sampler plan``).

The run is the bench's run (world seed ``seed``, run seed 0, six rooms, OMPL's default range),
planned through the one run pipeline; the summary has the same shape as the other scenarios'.

``changing=True`` (``scenario rooms --changing``) plans in a world that changes between
missions (:func:`changing_rooms`): one gate is closed from the start; before mission 2 a second
gate closes and the first opens again; before mission 3 the second gate's door moves into the
first gate's opening, the doorway mission 2 could use. The knowledge follows the edits
(``on_change="follow"``) or is thrown away at each change (``"forget"``).
"""

from __future__ import annotations

from typing import Any

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.planning.planner_options import PlannerOptions
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run
from shrink_sampler.planning.world_changes import ON_CHANGE_MODES
from shrink_sampler.validation import require_bool, require_choice, require_integer
from shrink_sampler.world import World
from shrink_sampler.world.changes import Changes
from shrink_sampler.world.edits import AddGate, MoveObstacle, RemoveObstacle
from shrink_sampler.world.voronoi_rooms import MAX_SEED

NAME = "rooms"

#: Missions' fields the summary keeps (the whole MissionResult is in ``shrink-sampler plan --json``).
MISSION_FIELDS = ("mission", "solved", "rejected_nodes", "iterations", "rewires", "planning_time_s",
                  "planning_cpu_s", "collision_checks", "path_length", "carved_fraction", "certified_pybullet_queries",
                  "certified_certified_share")
#: The missions' extra fields in a changing world.
CHANGING_FIELDS = ("world_signature", "edits_applied", "unsolvable")


def changing_rooms(world: World) -> Changes:
    """The edits of ``--changing`` for ``world``: its widest gate (A) and its narrowest other one (B).

    Before mission 1: A is closed. Before mission 2: B is closed (its door ``"<B>-door"``
    fills it) and A opens again where it was. Before mission 3: B's door moves into the
    middle of A's opening (A's centre and yaw; B is the narrower, so its door fits there).

    Raises
    ------
    ConfigurationError
        For a world with fewer than two gates.
    """
    if len(world.gate_ids) < 2:
        raise ConfigurationError(f"a changing rooms world needs two gates, this one has {len(world.gate_ids)}")
    by_width = sorted(zip(world.gates, world.gate_ids), key=lambda pair: (-pair[0].width, pair[1]))
    (gate, first), second = by_width[0], by_width[-1][1]
    return Changes(((0, (RemoveObstacle(first),)),
                    (1, (RemoveObstacle(second), AddGate(gate, id=first))),
                    (2, (MoveObstacle(f"{second}-door", center=tuple(gate.center), yaw=gate.yaw),))))


def run(sampler: str = "shrink", goals: int = 3, seed: int = 41, iterations: int = 1000,
        rooms: int = 6, motion_check: str = PlannerOptions.motion_check, changing: bool = False,
        on_change: str = "follow") -> dict[str, Any]:
    """Plan ``goals`` successive missions in the rooms world of ``seed`` with one sampler.

    ``motion_check`` is one of ``MOTION_CHECKS`` (the certified one's statistics are the
    missions' ``certified_*`` fields, None with discrete checks). ``changing``: the world
    changes between missions (:func:`changing_rooms`), and ``on_change`` (one of
    ``ON_CHANGE_MODES``) says what the knowledge does then; the missions then also carry
    ``CHANGING_FIELDS``.

    Returns
    -------
    dict
        JSON-ready: ``scenario``, ``sampler``, ``seed``, ``iterations``, ``motion_check``,
        ``missions`` (the fields of ``MISSION_FIELDS``) and ``totals``.
    """
    if sampler not in ("uniform", "shrink"):
        raise ConfigurationError(f"sampler must be 'uniform' or 'shrink', got {sampler!r}")
    seed = require_integer("seed", seed, 0, MAX_SEED)
    changing = require_bool("changing", changing)
    on_change = require_choice("on_change", on_change, ON_CHANGE_MODES)
    task = TaskSpec(f"world{seed}", rooms, goals, seed)
    changes = changing_rooms(task.build_world()) if changing else None
    spec = RunSpec(task, 0, sampler, iterations, motion_check=motion_check, changes=changes,
                   on_change=on_change if changing and sampler == "shrink" else "follow")
    result = execute_run(spec)
    fields = MISSION_FIELDS + (CHANGING_FIELDS if changing else ())
    missions = [{key: m.to_dict(include_path=False).get(key) for key in fields} for m in result.missions]
    return {
        "scenario": NAME,
        "sampler": sampler,
        "seed": int(seed),
        "iterations": iterations,
        "motion_check": motion_check,
        **({"changes": changes.to_dict(), "on_change": spec.on_change} if changing else {}),
        "missions": missions,
        "totals": {"rejected_nodes": sum(m["rejected_nodes"] or 0 for m in missions),
                   "solved": sum(bool(m["solved"]) for m in missions), "missions": len(missions),
                   "planning_time_s": sum(m["planning_time_s"] for m in missions),
                   "planning_cpu_s": sum(m["planning_cpu_s"] for m in missions)},
    }
