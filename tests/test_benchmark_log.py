"""The OMPL benchmark log writer and parser."""

from __future__ import annotations

import math

import pytest

from shrink_sampler.experiments.benchmark_log import (
    PLANNER_STATUS,
    RUN_PROPERTIES,
    BenchmarkLog,
    PlannerLog,
    format_benchmark_log,
    parse_benchmark_log,
    read_benchmark_log,
    task_log,
    write_benchmark_database,
    write_benchmark_log,
)

# Hand-written in the layout ompl::tools::Benchmark::saveResultsToFile produces (OMPL 1.x),
# with a progress block as RRT* reports one and a planner without runs.
OFFICIAL_SNIPPET = """\
OMPL version 1.6.0
Experiment my experiment
2 experiment properties
num_dofs INTEGER = 6
num_obstacles INTEGER = 10
Running on myhost
Starting at 2024-Jan-05 10:11:12.123456
<<<|
Settings for the state space 'RealVectorSpace0'
  - state validity check resolution: 1%
|>>>
<<<|
Intel(R) Core(TM) i7 CPU
|>>>
42 is the random seed
5 seconds per run
100 MB per run
2 runs per planner
10.25 seconds spent to collect the data
1 enum type
status|Unknown status|Invalid start|Invalid goal|Unrecognized goal type|Timeout|Approximate solution|Exact solution|Crash|Unknown status|Unknown status
2 planners
geometric_RRTstar
2 common properties
goal_bias = 0.05
range = 0
5 properties for each run
approximate solution BOOLEAN
solution length REAL
solved BOOLEAN
status ENUM
time REAL
2 runs
0; 12.5; 1; 6; 5.0001; 
1; inf; 1; 5; 5.0002; 
3 progress properties for each run
time REAL
best cost REAL
iterations INTEGER
2 runs
0.1,inf,10,;0.2,12.5,20,;
0.1,nan,5,;
.
geometric_RRT
0 common properties
1 properties for each run
time REAL
0 runs
.
"""


def test_official_snippet_parses():
    log = parse_benchmark_log(OFFICIAL_SNIPPET)
    assert (log.library, log.version, log.experiment) == ("OMPL", "1.6.0", "my experiment")
    assert log.parameters == {"num_dofs INTEGER": 6, "num_obstacles INTEGER": 10}
    assert log.host == "myhost" and log.seed == 42 and log.time_limit_s == 5.0 and log.runs_per_planner == 2
    assert log.setup.startswith("Settings for the state space") and log.cpuinfo == "Intel(R) Core(TM) i7 CPU"
    assert log.enums["status"] == PLANNER_STATUS
    rrtstar, rrt = log.planners
    assert rrtstar.common == {"goal_bias": "0.05", "range": "0"}
    assert rrtstar.runs[0] == {"approximate solution BOOLEAN": False, "solution length REAL": 12.5,
                               "solved BOOLEAN": True, "status ENUM": 6, "time REAL": 5.0001}
    assert math.isinf(rrtstar.runs[1]["solution length REAL"])
    assert rrtstar.progress[0] == [[0.1, math.inf, 10], [0.2, 12.5, 20]]
    assert math.isnan(rrtstar.progress[1][0][1])
    assert rrt.name == "geometric_RRT" and rrt.runs == []


def test_planner_status_matches_the_bindings():
    from shrink_sampler.ompl_adapter.bindings import ob

    count = int(ob.PlannerStatus.StatusType.TYPE_COUNT)
    names = tuple(ob.PlannerStatus(ob.PlannerStatus.StatusType(i)).asString() for i in range(count))
    assert names == PLANNER_STATUS


def test_written_log_round_trips(tmp_path):
    runs = [{"time REAL": 0.1 + 0.2, "solved BOOLEAN": True, "rejected nodes INTEGER": 17, "solution length REAL": None},
            {"time REAL": float("nan"), "solved BOOLEAN": False, "rejected nodes INTEGER": 0,
             "solution length REAL": 1e-300}]
    log = BenchmarkLog(experiment="task01", host="h", date="2026-01-01T00:00:00", setup="line 1\nline 2", seed=3,
                       time_limit_s=60.0, memory_limit_mb=4096.0, total_time_s=12.75, cpuinfo="cpu",
                       parameters={"rooms INTEGER": 4}, runs_per_planner=2,
                       planners=[PlannerLog("geometric_RRTstar_uniform", {"range": "1.5"}, [], runs,
                                            ["time REAL", "carved fraction REAL"], [[[0.0, 0.1], [1.0, 0.25]], []])])
    path = tmp_path / "task01.log"
    write_benchmark_log(path, log)
    back = read_benchmark_log(path)
    assert back.parameters == {"rooms INTEGER": 4} and back.setup == "line 1\nline 2" and back.total_time_s == 12.75
    got = back.planners[0].runs
    assert got[0] == runs[0]  # repr-exact floats: 0.30000000000000004 survives
    assert math.isnan(got[1]["time REAL"]) and got[1]["solution length REAL"] == 1e-300
    assert back.planners[0].progress == [[[0.0, 0.1], [1.0, 0.25]], []]
    # Properties are written sorted, as OMPL does.
    assert back.planners[0].properties == sorted(runs[0])


def _spec(task: dict, seed: int, sampler: str, **settings) -> dict:
    from shrink_sampler.planning.runs import RunSpec, TaskSpec

    return RunSpec(TaskSpec(**task), seed, sampler, **settings).to_dict()


def test_task_log_holds_every_mission():
    def mission(k, solved, rejected):
        return {"mission": k, "solved": solved, "rejected_nodes": rejected, "path_length": 3.5 if solved else None,
                "iterations": 1000, "planning_time_s": 4.25, "planning_cpu_s": 4.0, "collision_checks": 12345,
                "first_solution_iteration": 321 if solved else None, "first_solution_time_s": 1.5 if solved else None,
                "first_solution_cpu_s": 1.25 if solved else None, "carved_fraction": 0.125, "range": 4.36,
                "rewires": 7 + k}

    task = {"id": "t1", "rooms": 4, "goals": 2, "world_seed": 7, "width": 10.0, "length": 6.0}
    documents = [{"spec": _spec(task, seed, sampler, time_limit_s=60.0), "wall_time_s": 9.0,
                  "missions": [mission(0, True, 400 + seed), mission(1, False, 500)]}
                 for seed in (0, 1) for sampler in ("uniform", "shrink")]
    log = parse_benchmark_log(format_benchmark_log(task_log(task, documents, host="h", date="d")))
    assert [p.name for p in log.planners] == ["geometric_RRTstar_uniform-wall60", "geometric_RRTstar_shrink-wall60"]
    runs = log.planners[1].runs
    assert set(runs[0]) == set(RUN_PROPERTIES)
    assert [(r["seed INTEGER"], r["mission INTEGER"], r["rejected nodes INTEGER"], r["rewires INTEGER"])
            for r in runs] == [(0, 0, 400, 7), (0, 1, 500, 8), (1, 0, 401, 7), (1, 1, 500, 8)]
    assert runs[1]["solved BOOLEAN"] is False and runs[1]["solution length REAL"] is None
    assert runs[0]["status ENUM"] == PLANNER_STATUS.index("Exact solution")
    assert runs[1]["status ENUM"] == PLANNER_STATUS.index("Timeout")
    assert runs[0]["graph states INTEGER"] == 1000 - 400 + 1
    assert runs[0]["cpu time REAL"] == 4.0 and runs[0]["first solution cpu time REAL"] == 1.25
    assert runs[1]["first solution cpu time REAL"] is None


def test_one_planner_per_variant_with_its_settings():
    """Runs of one task that differ in carve rule, range or budget are separate planners."""
    task = {"id": "t", "rooms": 4, "goals": 1, "world_seed": 1, "width": 10.0, "length": 6.0}
    variants = [("uniform", {}, 4.36), ("shrink", {}, 4.36), ("shrink", {"carve": "contact"}, 4.36),
                ("shrink", {"max_distance": 0.5}, 0.5), ("uniform", {"iterations": None, "time_budget_s": 4.0}, 4.36)]
    documents = []
    for sampler, settings, used in variants:
        mission = {"mission": 0, "solved": False, "rejected_nodes": 3, "path_length": None, "iterations": 10,
                   "planning_time_s": 0.1, "planning_cpu_s": 0.1, "collision_checks": 5,
                   "first_solution_iteration": None, "range": used, "rewires": 0}
        documents.append({"spec": _spec(task, 0, sampler, **settings), "wall_time_s": 1.0, "missions": [mission]})
    log = task_log(task, documents, host="h", date="d")
    planners = {p.name: p.common for p in log.planners}
    assert list(planners) == ["geometric_RRTstar_uniform", "geometric_RRTstar_uniform-itnone-cpu4",
                              "geometric_RRTstar_shrink", "geometric_RRTstar_shrink-contact",
                              "geometric_RRTstar_shrink-range0.5"]
    assert planners["geometric_RRTstar_shrink-contact"]["carve"] == "contact"
    assert planners["geometric_RRTstar_shrink"]["carve"] == "obstacle"
    assert planners["geometric_RRTstar_uniform"]["carve"] == "none"
    assert planners["geometric_RRTstar_shrink-range0.5"]["range"] == "0.5"
    timed = planners["geometric_RRTstar_uniform-itnone-cpu4"]
    assert (timed["iteration_budget"], timed["time_budget_s"]) == ("none", "4.0")
    assert (planners["geometric_RRTstar_shrink"]["iteration_budget"],
            planners["geometric_RRTstar_shrink"]["time_budget_s"]) == ("1000", "none")


@pytest.mark.parametrize("broken, message", [
    (OFFICIAL_SNIPPET.replace("Running on myhost\n", ""), "Running on"),
    (OFFICIAL_SNIPPET.replace("0; 12.5; 1; 6; 5.0001; ", "0; 12.5; 1; 6; "), "cells"),
    (OFFICIAL_SNIPPET.replace("42 is the random seed", "42 is a random seed"), "line 15"),
    (OFFICIAL_SNIPPET[:-3], "ends early"),
])
def test_broken_logs_name_the_problem(broken, message):
    with pytest.raises(ValueError, match=message):
        parse_benchmark_log(broken)


def test_writer_refuses_values_that_break_the_format():
    log = BenchmarkLog(experiment="x", host="h", date="d", setup="s", seed=0, time_limit_s=1.0, memory_limit_mb=1.0,
                       total_time_s=1.0, planners=[PlannerLog("p", runs=[{"note STRING": "a; b"}])])
    with pytest.raises(ValueError, match="cannot contain"):
        format_benchmark_log(log)
    log.planners[0].runs = [{"untyped": 1}]
    with pytest.raises(ValueError, match="name TYPE"):
        format_benchmark_log(log)


def test_database_in_the_planner_arena_schema(tmp_path):
    import sqlite3

    log = parse_benchmark_log(OFFICIAL_SNIPPET)
    path = tmp_path / "results.db"
    write_benchmark_database(path, [log, log])
    with sqlite3.connect(path) as connection:
        tables = {r[0] for r in connection.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        assert {"experiments", "plannerConfigs", "enums", "runs", "progress"} <= tables
        assert connection.execute("SELECT count(*) FROM experiments").fetchone() == (2,)
        assert connection.execute("SELECT count(*) FROM plannerConfigs").fetchone() == (2,)  # same configs shared
        rows = connection.execute("SELECT solution_length, solved, status, time FROM runs ORDER BY id").fetchall()
        assert rows[:2] == [(12.5, 1, 6, 5.0001), (None, 1, 5, 5.0002)]  # inf stored as NULL, as OMPL's script
        assert connection.execute("SELECT num_dofs FROM experiments").fetchall() == [(6,), (6,)]
        assert connection.execute("SELECT count(*) FROM progress").fetchone() == (6,)
        assert connection.execute("SELECT description FROM enums WHERE value = 6").fetchone() == ("Exact solution",)


def test_logged_planner_settings_are_what_the_missions_used():
    """The logs say the range each mission recorded and PlannerOptions' goal bias."""
    from shrink_sampler.planning.mission_planner import PlannerOptions

    task = {"id": "t", "rooms": 4, "goals": 1, "world_seed": 1, "width": 10.0, "length": 6.0}
    spec = _spec(task, 0, "uniform", iterations=10, time_limit_s=1.0)
    mission = {"mission": 0, "solved": False, "rejected_nodes": 3, "path_length": None, "iterations": 10,
               "planning_time_s": 0.1, "planning_cpu_s": 0.1, "collision_checks": 5, "first_solution_iteration": None,
               "range": 4.25, "rewires": 0}
    log = task_log(task, [{"spec": spec, "wall_time_s": 1.0, "missions": [mission]}], host="h", date="d")
    defaults = PlannerOptions()
    assert float(log.planners[0].common["range"]) == 4.25
    assert float(log.planners[0].common["goal_bias"]) == defaults.goal_bias
