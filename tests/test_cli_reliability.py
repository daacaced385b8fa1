"""The command line as a new user meets it: errors before work, interrupts, limits, numbering.

Interrupt tests send real SIGINT / SIGTERM to a subprocess while it plans.
"""

from __future__ import annotations

import json
import os
import re
import resource
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shrink_sampler.cli import Interruption, SignalStop, build_parser, main, mission_table

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str, timeout: float = 300, memory_limit: int | None = None) -> subprocess.CompletedProcess:
    def limit() -> None:  # a safety net: a regression must fail, not exhaust the machine
        if memory_limit is not None:
            resource.setrlimit(resource.RLIMIT_AS, (memory_limit, memory_limit))

    return subprocess.run([sys.executable, "-m", "shrink_sampler.cli", *args], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=limit)


def _refused_before_work(result: subprocess.CompletedProcess, *needles: str) -> None:
    assert result.returncode == 2, result.stderr[-2000:]
    assert "Traceback" not in result.stderr and ".tmp" not in result.stderr
    assert "mission" not in result.stderr  # no planning started
    assert result.stdout == ""
    for needle in needles:
        assert needle in result.stderr, result.stderr


# ---- 1. output paths are checked before any planning -----------------------------------------


@pytest.fixture
def a_file(tmp_path) -> Path:
    """A regular file: a path under it can be neither a folder nor created."""
    path = tmp_path / "plain.txt"
    path.write_text("x")
    return path


@pytest.mark.slow
def test_plan_refuses_a_save_tree_path_before_planning(a_file):
    bad = a_file / "t.sst"
    _refused_before_work(_cli("plan", "--seed", "41", "--goals", "2", "--iterations", "100000", "--sampler", "shrink",
                              "--save-tree", str(bad), "--json"), str(bad), "--save-tree")


@pytest.mark.slow
def test_plan_refuses_an_out_folder_that_cannot_be_made(a_file):
    bad = a_file / "pictures"
    _refused_before_work(_cli("plan", "--seed", "41", "--iterations", "100000", "--out", str(bad)),
                         str(bad), "--out folder", "cannot be created")


@pytest.mark.slow
def test_plan_refuses_an_out_folder_where_a_picture_is_a_folder(tmp_path):
    (tmp_path / "uniform_top.png").mkdir()
    _refused_before_work(_cli("plan", "--seed", "41", "--iterations", "100000", "--out", str(tmp_path)),
                         str(tmp_path / "uniform_top.png"), "is a folder")


@pytest.mark.slow
def test_plan_refuses_an_out_folder_it_may_not_write(tmp_path):
    if os.geteuid() == 0:
        bad = Path("/proc/shrink-sampler-test")  # not even root may make a folder there
    else:
        bad = tmp_path / "locked"
        bad.mkdir(mode=0o500)
    _refused_before_work(_cli("plan", "--seed", "41", "--iterations", "100000", "--out", str(bad)), str(bad))


@pytest.mark.slow
def test_demo_refuses_its_out_folder_before_planning(a_file):
    bad = a_file / "demo"
    _refused_before_work(_cli("demo", "--out", str(bad)), str(bad))


@pytest.mark.slow
@pytest.mark.parametrize("option", ["--out", "--json", "--render"])
def test_world_refuses_each_output_path_naming_it(tmp_path, a_file, option):
    paths = {"--out": tmp_path / "w.png", "--json": tmp_path / "w.json", "--render": tmp_path / "r.png"}
    paths[option] = a_file / "x"
    result = _cli("world", "--seed", "3", *[a for o, p in paths.items() for a in (o, str(p))])
    _refused_before_work(result, str(paths[option]), option)
    assert not any(p.exists() for p in paths.values())  # nothing was written, the good ones neither


def test_missing_output_folders_are_made(tmp_path):
    out = tmp_path / "new" / "w.png"
    assert main(["world", "--seed", "3", "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"


# ---- 3. options that do not apply are refused --------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("args", "needles"), [
    (["--carve", "obstacle"], ["--carve applies to --sampler shrink", "uniform sampler carves nothing"]),
    (["--save-tree", "{tmp}/t.sst"], ["--save-tree needs --sampler shrink", "uniform sampler learns nothing"]),
    (["--load-tree", "{tree}"], ["--load-tree needs --sampler shrink", "uniform"]),
    (["--sampler", "oracle", "--save-tree", "{tmp}/t.sst"], ["--save-tree needs --sampler shrink", "oracle sampler"]),
    (["--sampler", "oracle", "--load-tree", "{tree}"], ["--load-tree needs --sampler shrink", "oracle sampler"]),
    (["--sampler", "shrink", "--load-tree", "{tmp}/none.sst"], ["--load-tree", "none.sst does not exist"]),
    (["--sampler", "shrink", "--load-tree", "{tmp}"], ["is not a file"]),
])
def test_options_that_would_be_ignored_are_refused(tmp_path, args, needles):
    tree = tmp_path / "tree.sst"
    tree.write_bytes(b"")
    args = [a.format(tmp=tmp_path, tree=tree) for a in args]
    _refused_before_work(_cli("plan", "--seed", "41", "--iterations", "100000", *args), *needles)
    assert not (tmp_path / "t.sst").exists()


def test_carve_defaults_to_the_samplers_own_rule_and_the_demo_takes_it():
    from shrink_sampler.carving.knowledge import ShrinkingSamplingOptions

    parser = build_parser()
    assert parser.parse_args(["plan", "--seed", "1"]).carve is None
    from shrink_sampler.cli import plan_run_spec

    assert plan_run_spec(parser.parse_args(["plan", "--seed", "1"]), "shrink").carve == ShrinkingSamplingOptions.carve
    assert plan_run_spec(parser.parse_args(["demo", "--carve", "obstacle"]), "shrink").carve == "obstacle"


# ---- 4. limits before allocating ---------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("size", [["--length", "1e6"], ["--width", "200", "--length", "200"]])
def test_a_floor_too_large_for_memory_is_refused_with_the_estimate(size):
    result = _cli("world", "--seed", "1", *size, "--out", "/tmp/never-written.png", memory_limit=2 * 2**30)
    _refused_before_work(result, "GiB to generate", "limit of 2 GiB")
    assert not Path("/tmp/never-written.png").exists()


# ---- 6. pybullet only where it is needed -------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["--help"], ["world", "--seed", "3", "--out", "{tmp}/w.png", "--json", "{tmp}/w.json"],
    ["bench", "--report-only", "--out", "{tmp}/bench"], ["plan", "--help"],
])
def test_commands_that_need_no_pybullet_do_not_load_it(tmp_path, argv):
    argv = [a.format(tmp=tmp_path) for a in argv]
    code = ("import sys\nfrom shrink_sampler.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print('LOADED' if 'pybullet' in sys.modules else 'NOT LOADED', 'ompl' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().splitlines()[-1] == "NOT LOADED False"
    assert "pybullet build time" not in result.stdout + result.stderr


@pytest.mark.slow
def test_plan_json_is_clean_and_pybullet_says_nothing():
    result = _cli("plan", "--seed", "41", "--goals", "1", "--iterations", "20", "--json")
    assert result.returncode == 0, result.stderr[-2000:]
    json.loads(result.stdout)  # one document, nothing after it
    assert "pybullet build time" not in result.stdout + result.stderr


# ---- 7. one mission numbering ------------------------------------------------------------------


def test_tables_and_progress_number_missions_from_one(capsys):
    assert main(["plan", "--seed", "41", "--goals", "2", "--iterations", "30"]) == 0
    captured = capsys.readouterr()
    rows = captured.out.strip().splitlines()
    assert rows[0].split()[0] == "mission"
    assert [row.split()[0] for row in rows[1:]] == ["1", "2"]
    assert "uniform: mission 1/2" in captured.err and "uniform: mission 2/2" in captured.err
    assert "mission 0" not in captured.err


def test_mission_table_shows_the_internal_index_plus_one():
    row = {"mission": 0, "sampler": "uniform", "solved": False, "first_solution_iteration": None,
           "rejected_nodes": 3, "path_length": None, "iterations": 5, "collision_checks": 9,
           "base_collisions": 1, "arm_collisions": 2, "planning_time_s": 0.1}
    assert mission_table([row, {**row, "mission": 4}]).splitlines()[1].split()[0] == "1"
    assert mission_table([row, {**row, "mission": 4}]).splitlines()[2].split()[0] == "5"


@pytest.mark.slow
def test_demo_pictures_differ_per_sampler_and_the_film_is_written(tmp_path, capsys):
    assert main(["demo", "--goals", "1", "--iterations", "150", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "uniform" in out and "shrink" in out and str(tmp_path) in out
    assert "shrink-sampler demo --planner LazyPRMstar" in out  # the measured recommendation
    demo = json.loads((tmp_path / "demo.json").read_text())
    solved = [m for run in demo.values() for m in run["missions"] if m["solved"]]
    assert solved, "the film needs a solved mission: pick a demo that solves one"
    from PIL import Image

    film = Image.open(tmp_path / "demo_path.gif")
    assert film.n_frames > 10 and "demo_path.gif" in out
    from matplotlib.image import imread

    uniform, shrink = imread(tmp_path / "uniform_render.png"), imread(tmp_path / "shrink_render.png")
    assert uniform.shape == shrink.shape
    # Beyond their titles (the top 46 pixels): each shows its own paths.
    assert (uniform[46:] != shrink[46:]).any()


# ---- 2. interrupts: real signals to a planning subprocess --------------------------------------


def _interrupted(args: list[str], after: str, signal_number: int, tmp_path: Path) -> subprocess.CompletedProcess:
    """Start the CLI, wait until its stderr shows ``after``, send the signal, collect the output."""
    stderr_path = tmp_path / "stderr.txt"
    with open(stderr_path, "w") as stderr:
        process = subprocess.Popen([sys.executable, "-m", "shrink_sampler.cli", *args], stdout=subprocess.PIPE,
                                   stderr=stderr, text=True)
        try:
            deadline = time.monotonic() + 240
            while after not in stderr_path.read_text():
                assert process.poll() is None, f"ended before {after!r}: {stderr_path.read_text()[-2000:]}"
                assert time.monotonic() < deadline, "never got there"
                time.sleep(0.1)
            process.send_signal(signal_number)
            stdout, _ = process.communicate(timeout=120)
        finally:
            if process.poll() is None:
                process.kill()
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr_path.read_text())


# A first mission capped by the wall-time limit, then a second that runs until the signal.
LONG_MISSIONS = ["--seed", "41", "--goals", "3", "--iterations", "1000000", "--time-limit", "2"]


@pytest.mark.slow
@pytest.mark.parametrize(("signal_number", "code", "name"), [(signal.SIGINT, 130, "SIGINT"),
                                                             (signal.SIGTERM, 143, "SIGTERM")])
def test_plan_interrupted_saves_the_tree_and_prints_what_finished(tmp_path, signal_number, code, name):
    tree, out = tmp_path / "tree.sst", tmp_path / "pictures"
    result = _interrupted(["plan", *LONG_MISSIONS, "--sampler", "shrink", "--save-tree", str(tree),
                           "--out", str(out), "--json"], "shrink: mission 1/3", signal_number, tmp_path)
    assert result.returncode == code, result.stderr[-2000:]
    assert "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert re.fullmatch(rf"shrink-sampler plan: interrupted by {name} during mission [23] of 3; kept: [12] of 3 "
                        rf"missions \(printed\), the tree learned so far in {re.escape(str(tree))}, no pictures written",
                        last), last
    document = json.loads(result.stdout)
    assert document["interrupted"] == name and 1 <= len(document["missions"]) <= 2
    assert [m["mission"] for m in document["missions"]] == list(range(len(document["missions"])))
    assert not list(out.glob("*.png"))
    # The tree holds at least what the finished missions carved, and is a valid tree of this world.
    from shrink_sampler.carving.knowledge import ShrinkingSampling
    from shrink_sampler.world import World

    knowledge = ShrinkingSampling(World.from_dict(document["world"]), rng=np.random.default_rng(0))
    knowledge.load_tree(tree)
    assert knowledge.carved_fraction >= document["missions"][-1]["carved_fraction"] > 0
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.slow
def test_plan_interrupted_prints_the_table_of_what_finished(tmp_path):
    result = _interrupted(["plan", *LONG_MISSIONS], "uniform: mission 1/3", signal.SIGINT, tmp_path)
    assert result.returncode == 130 and "Traceback" not in result.stderr
    rows = result.stdout.strip().splitlines()
    assert rows[0].split()[0] == "mission" and rows[1].split()[0] == "1"
    assert result.stderr.strip().splitlines()[-1].startswith("shrink-sampler plan: interrupted by SIGINT during mission")


@pytest.mark.slow
def test_demo_interrupted_reports_each_run(tmp_path):
    out = tmp_path / "demo"
    result = _interrupted(["demo", "--goals", "2", "--iterations", "1000000", "--time-limit", "2", "--out", str(out)],
                          "uniform: mission 1/2", signal.SIGTERM, tmp_path)
    assert result.returncode == 143 and "Traceback" not in result.stderr
    last = result.stderr.strip().splitlines()[-1]
    assert re.fullmatch(r"shrink-sampler demo: interrupted by SIGTERM during the (uniform|shrink) run, mission \d of 2; "
                        r"kept: uniform [12] of 2 missions \(printed\)(, shrink \w+ of 2 missions( \(printed\))?)?, "
                        r"no pictures written", last), last
    assert "uniform" in result.stdout and not list(out.glob("*"))


def test_signal_stop_defers_only_the_first_signal_inside_its_block():
    with SignalStop() as stop:
        with stop.deferred():
            with pytest.raises(Interruption):
                os.kill(os.getpid(), signal.SIGINT)  # nothing has polled yet: at once
    with SignalStop() as stop:
        with stop.deferred():
            assert not stop()  # the planner's first poll
            os.kill(os.getpid(), signal.SIGINT)
            assert stop() and stop.signal_name == "SIGINT" and stop.exit_code == 130
            with pytest.raises(Interruption):
                os.kill(os.getpid(), signal.SIGTERM)  # a second signal does not wait
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with SignalStop() as stop:
        stop.kept.append("something")
        with pytest.raises(Interruption) as raised:
            os.kill(os.getpid(), signal.SIGTERM)  # outside the block: at once
        assert raised.value.signal_number == signal.SIGTERM and raised.value.kept == ["something"]


# ---- 8. the README's bench command -------------------------------------------------------------


def test_readme_bench_command_writes_to_out_and_says_how_long_it_takes():
    readme = (ROOT / "README.md").read_text()
    commands = [line for line in readme.splitlines() if line.startswith("shrink-sampler bench")]
    assert commands
    parser = build_parser()
    for line in commands:
        args = parser.parse_args(shlex.split(line.split("#")[0])[1:])
        if "--docs" not in line:
            assert args.docs is None and args.out.parts[0] == "out"
    assert any("--docs" not in line for line in commands)
    assert parser.parse_args(["bench"]).out == Path("out/bench") and parser.parse_args(["bench"]).docs is None
    assert re.search(r"about \d+(\.\d+)? hours? on 2 cores", readme)


# ---- signals from the first line on: world generation, mission placement, scenarios -------------


@pytest.mark.parametrize(("args", "after"), [
    # 40 rooms on the default floor: 100 draws that all fail, 3.3 CPU s (measured), all before planning.
    (["plan", "--seed", "41", "--rooms", "40", "--goals", "1"], "plan: world seed 41"),
    # A million goals: placing them takes minutes before the first mission.
    (["plan", "--seed", "41", "--goals", "1000000", "--iterations", "1"], "plan: world seed 41"),
])
def test_a_signal_before_planning_ends_plan_at_once(tmp_path, args, after):
    result = _interrupted(args, after, signal.SIGINT, tmp_path)
    assert result.returncode == 130 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[-1] == "shrink-sampler plan: interrupted by SIGINT; kept: nothing"
    assert "mission 1/" not in result.stderr


def test_world_generation_polls_the_stop_request(tmp_path):
    out = tmp_path / "w.png"
    result = _interrupted(["world", "--seed", "41", "--rooms", "40", "--out", str(out)],
                          "draws gave no valid world", signal.SIGTERM, tmp_path)
    assert result.returncode == 143, result.stderr[-2000:]
    assert result.stderr.strip().splitlines()[-1] == ("shrink-sampler world: interrupted by SIGTERM while generating "
                                                      "the world; kept: nothing")
    assert not out.exists()


def test_scenario_is_interrupted_like_plan(tmp_path):
    stderr_path = tmp_path / "stderr.txt"
    with open(stderr_path, "w") as stderr:
        process = subprocess.Popen([sys.executable, "-m", "shrink_sampler.cli", "scenario", "point-2d", "--goals",
                                    "100000", "--json"], stdout=subprocess.PIPE, stderr=stderr, text=True)
        try:
            # The scenario prints nothing while it plans: wait until it holds OMPL (its planner is loaded).
            deadline = time.monotonic() + 240
            while "libompl" not in Path(f"/proc/{process.pid}/maps").read_text():
                assert process.poll() is None and time.monotonic() < deadline, stderr_path.read_text()
                time.sleep(0.1)
            process.send_signal(signal.SIGINT)
            stdout, _ = process.communicate(timeout=120)
        finally:
            if process.poll() is None:
                process.kill()
    assert process.returncode == 130 and stdout == ""
    assert stderr_path.read_text().strip().splitlines()[-1] == ("shrink-sampler scenario: interrupted by SIGINT; "
                                                                "kept: nothing")


def test_an_unusable_world_is_refused_up_front_with_the_estimate(tmp_path):
    # 60 discs of radius 0.45 m on the 10 x 6 m floor: pi * 0.45**2 * 60 / (10 * 6) = 64 % cover.
    result = _cli("world", "--seed", "41", "--rooms", "60", "--out", str(tmp_path / "w.png"))
    assert result.returncode == 2 and "jam before 54.7%" in result.stderr and "cover 64%" in result.stderr
    assert "draws gave no valid world" not in result.stderr  # refused before the first draw
