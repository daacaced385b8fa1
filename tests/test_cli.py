"""Smoke tests of every command, their JSON output and their error handling."""

from __future__ import annotations

import json
import subprocess
import sys
from importlib import metadata

import pytest

from shrink_sampler.cli import main
from shrink_sampler.planning.planner_options import PlannerOptions


def _cli(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "shrink_sampler.cli", *args], capture_output=True, text=True,
                          timeout=timeout)


def test_console_script_is_declared():
    scripts = {e.name: e.value for e in metadata.entry_points(group="console_scripts")}
    assert scripts.get("shrink-sampler") == "shrink_sampler.cli:main"


@pytest.mark.slow
def test_world_command_writes_png_json_and_render(tmp_path):
    png, js, render = tmp_path / "w.png", tmp_path / "w.json", tmp_path / "r.png"
    assert main(["world", "--seed", "3", "--rooms", "5", "--out", str(png), "--json", str(js),
                 "--render", str(render)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert render.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    world = json.loads(js.read_text())
    assert len(world["room_points"]) == 5


@pytest.mark.slow
def test_plan_json_is_one_clean_document(tmp_path):
    result = _cli("plan", "--seed", "41", "--goals", "2", "--iterations", "80", "--sampler", "shrink",
                  "--carve", "obstacle", "--json", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr[-2000:]
    document = json.loads(result.stdout)
    assert set(document) >= {"world", "missions"}
    assert len(document["missions"]) == 2
    for mission in document["missions"]:
        for key in ("solved", "first_solution_iteration", "rejected_nodes", "path_length", "iterations",
                    "planning_time_s", "collision_checks", "carved_fraction", "carves", "sampler_time_s",
                    "carve_time_s", "base_collisions", "arm_collisions"):
            assert key in mission
        assert mission["iterations"] == 80
    assert (tmp_path / "shrink_top.png").exists() and (tmp_path / "shrink_render.png").exists()
    assert "mission 2/2" in result.stderr  # progress goes to stderr


def test_plan_table_uniform(capsys):
    assert main(["plan", "--seed", "41", "--goals", "1", "--iterations", "50"]) == 0
    out = capsys.readouterr().out
    assert "rejected" in out and "uniform" in out


@pytest.mark.slow
def test_tree_persists_across_processes_and_is_refused_elsewhere(tmp_path):
    tree = tmp_path / "tree.sst"
    first = _cli("plan", "--seed", "41", "--goals", "1", "--iterations", "150", "--sampler", "shrink",
                 "--save-tree", str(tree), "--json")
    assert first.returncode == 0, first.stderr[-2000:]
    carved = json.loads(first.stdout)["missions"][-1]["carved_fraction"]
    second = _cli("plan", "--seed", "41", "--goals", "1", "--iterations", "20", "--sampler", "shrink",
                  "--load-tree", str(tree), "--json")
    assert second.returncode == 0, second.stderr[-2000:]
    assert json.loads(second.stdout)["missions"][0]["carved_fraction"] >= carved > 0
    other = _cli("plan", "--seed", "42", "--goals", "1", "--iterations", "20", "--sampler", "shrink",
                 "--load-tree", str(tree))
    assert other.returncode == 2
    assert "saved for world seed 41 (6 rooms), this is world seed 42 (6 rooms)" in other.stderr


@pytest.fixture(scope="module")
def bench_world41(tmp_path_factory):
    """The bench's runs of world 41 (6 rooms, 2 goals, 60 iterations), seed 0."""
    from shrink_sampler.experiments.run_files import load_run, run_path
    from shrink_sampler.experiments.runner import run_suite
    from shrink_sampler.experiments.suite import suite_from_dict

    suite = suite_from_dict({"name": "w41", "iterations": 60, "time_limit_s": 120, "seeds": [0],
                             "samplers": ["uniform", "shrink"],
                             "tasks": [{"id": "w41", "rooms": 6, "goals": 2, "world_seed": 41}]})
    out = tmp_path_factory.mktemp("bench41")
    assert not run_suite(suite, out).failed
    return {spec.sampler: load_run(run_path(out, spec), spec) for spec in suite.runs()}


@pytest.mark.parametrize("sampler", ["uniform", "shrink"])
def test_plan_is_the_bench_run_of_its_world_and_seed_0(bench_world41, sampler, capsys):
    """``plan --seed S`` = the bench's run (world seed S, run seed 0), timings aside."""
    assert main(["plan", "--seed", "41", "--goals", "2", "--iterations", "60", "--sampler", sampler, "--json"]) == 0
    plan = json.loads(capsys.readouterr().out)
    bench = bench_world41[sampler]

    def comparable(missions, drop=()):
        return [{k: v for k, v in m.items() if not k.endswith("_s") and k not in drop} for m in missions]

    assert plan["configurations"] == bench["configurations"]
    assert comparable(plan["missions"], drop=("path",)) == comparable(bench["missions"])
    assert plan["spec"]["seed"] == bench["spec"]["seed"] == 0 and plan["seed"] == 41


@pytest.mark.slow
@pytest.mark.parametrize("args,needle", [
    (["plan", "--seed", "1", "--rooms", "1"], "rooms"),
    (["plan", "--seed", "1", "--iterations", "0"], "iterations"),
    (["plan", "--seed", "x"], "seed"),
    (["plan", "--seed", "1", "--width", "-3"], "width"),
    (["plan", "--seed", "1", "--sampler", "gauss"], "sampler"),
    (["world", "--seed", "1", "--rooms", "40", "--width", "2", "--length", "2", "--out", "x.png"], "room"),
    (["plan", "--seed", "1", "--load-tree", "/nonexistent/tree.sst", "--sampler", "shrink"], "tree"),
])
def test_bad_arguments_exit_2_with_a_message(args, needle):
    result = _cli(*args)
    assert result.returncode == 2
    assert needle in result.stderr.lower()
    assert "Traceback" not in result.stderr


@pytest.mark.slow
@pytest.mark.parametrize("name", ["point-2d", "rooms", "arm-shelf"])
def test_scenario_command_plans_with_both_samplers(name):
    """``shrink-sampler scenario NAME``: each ready-made problem plans with either sampler."""
    documents = {}
    for sampler in ("uniform", "shrink"):
        done = subprocess.run([sys.executable, "-m", "shrink_sampler.cli", "scenario", name, "--sampler", sampler,
                               "--goals", "1", "--json"], capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        documents[sampler] = json.loads(done.stdout)
    for sampler, document in documents.items():
        assert document["scenario"] == name and document["sampler"] == sampler
        (mission,) = document["missions"]
        assert mission["iterations"] > 0 and 0 <= mission["rejected_nodes"] <= mission["iterations"]
    # Same seed, same missions: the two samplers plan the same problem.
    assert documents["uniform"]["seed"] == documents["shrink"]["seed"]
    # Without --motion-check each scenario checks motions its own way: the planner's default for
    # rooms, OMPL's discrete check where certificates were measured no faster or have no scene.
    default = {"rooms": PlannerOptions.motion_check, "arm-shelf": "discrete", "point-2d": "discrete"}[name]
    assert all(document["motion_check"] == default for document in documents.values())


@pytest.mark.slow
def test_scenario_command_refuses_unknown_names():
    done = subprocess.run([sys.executable, "-m", "shrink_sampler.cli", "scenario", "moon"], capture_output=True,
                          text=True, timeout=60)
    assert done.returncode == 2 and "moon" in done.stderr


@pytest.mark.slow
@pytest.mark.parametrize("name", ["rooms", "arm-shelf"])
def test_scenario_command_checks_motions_by_certificates(name):
    done = subprocess.run([sys.executable, "-m", "shrink_sampler.cli", "scenario", name, "--sampler", "shrink",
                           "--goals", "1", "--motion-check", "certified", "--json"], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
    document = json.loads(done.stdout)
    (mission,) = document["missions"]
    assert document["motion_check"] == "certified"
    # The certified validator did the motion checks: its queries and certified share are reported.
    assert mission["certified_pybullet_queries"] > 0 and 0.5 < mission["certified_certified_share"] <= 1.0


@pytest.mark.slow
def test_scenario_command_refuses_certified_checks_without_a_scene():
    done = subprocess.run([sys.executable, "-m", "shrink_sampler.cli", "scenario", "point-2d", "--motion-check",
                           "certified"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "point-2d checks motions discretely only" in done.stderr
    assert "Traceback" not in done.stderr
