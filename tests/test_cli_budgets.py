"""The CLI's planner settings: ``--range`` (OMPL's default), ``--time-budget``, ``--iterations``,
and the rewires column of the plan table."""

from __future__ import annotations

import json

import pytest

from shrink_sampler.cli import OMPL_DEFAULT_RANGE_HELP, build_parser, main, mission_table


def _plan_json(capsys, *args: str) -> dict:
    assert main(["plan", "--seed", "41", "--goals", "1", "--json", *args]) == 0
    return json.loads(capsys.readouterr().out)


def test_help_states_ompl_default_range_as_ompl_computes_it(capsys):
    from shrink_sampler.planning.mission_planner import MissionPlanner
    from shrink_sampler.planning.runs import make_world

    planner = MissionPlanner(make_world(41, 6, 10.0, 6.0))
    try:
        measured = planner.planner_range
    finally:
        planner.close()
    assert f"{measured:.2f}" in OMPL_DEFAULT_RANGE_HELP and "10 x 6 m" in OMPL_DEFAULT_RANGE_HELP
    for command in ("plan", "demo"):
        with pytest.raises(SystemExit):
            build_parser().parse_args([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert f"{measured:.2f}" in text and "--time-budget" in text


def test_default_range_is_ompl_default_and_range_overrides_it(capsys):
    default = _plan_json(capsys, "--iterations", "30")
    assert default["spec"]["max_distance"] is None
    assert f"{default['missions'][0]['range']:.2f}" in OMPL_DEFAULT_RANGE_HELP
    assert _plan_json(capsys, "--iterations", "30", "--range", "0.75")["missions"][0]["range"] == 0.75


def test_time_budget_alone_means_no_iteration_budget(capsys):
    document = _plan_json(capsys, "--time-budget", "0.3")
    assert document["spec"]["iterations"] is None and document["spec"]["time_budget_s"] == 0.3
    mission = document["missions"][0]
    assert mission["planning_cpu_s"] >= 0.3 and mission["iterations"] > 0  # the CPU budget ended it


def test_iterations_and_time_budget_whichever_ends_first(capsys):
    # 20 iterations take far less than 60 CPU seconds: the iteration budget ends the mission.
    document = _plan_json(capsys, "--time-budget", "60", "--iterations", "20")
    assert document["spec"]["iterations"] == 20 and document["spec"]["time_budget_s"] == 60.0
    assert document["missions"][0]["iterations"] == 20
    assert _plan_json(capsys, "--iterations", "20")["spec"]["time_budget_s"] is None


@pytest.mark.parametrize("sampler", ["oracle", "arm-oracle", "valid-oracle"])
def test_time_budget_refused_with_the_oracles(sampler, capsys):
    assert main(["plan", "--seed", "41", "--goals", "1", "--sampler", sampler, "--time-budget", "1"]) == 2
    error = capsys.readouterr().err
    assert "iteration budgets only" in error and "Traceback" not in error


def test_plan_table_shows_rewires():
    row = {"mission": 0, "sampler": "shrink", "solved": True, "first_solution_iteration": 12, "rejected_nodes": 30,
           "path_length": 9.5, "iterations": 100, "rewires": 17, "collision_checks": 4000, "base_collisions": 20,
           "arm_collisions": 10, "carved_fraction": 0.05, "planning_time_s": 1.5}
    header, line = mission_table([row]).splitlines()
    cells = dict(zip(header.split(), line.split()))
    assert cells["rewires"] == "17" and cells["iters"] == "100"
