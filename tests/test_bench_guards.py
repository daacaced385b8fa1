"""The bench refuses, before its first run, what it could not finish: outputs, seeds, a busy --out."""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from shrink_sampler.cli import main
from shrink_sampler.experiments import runner
from shrink_sampler.experiments.runner import SweepInterrupted, out_folder_lock

ROOT = Path(__file__).resolve().parents[1]


def _suite(tmp_path: Path, **fields) -> Path:
    data = {"name": "guards", "tasks": [{"id": "t", "rooms": 2, "goals": 1, "world_seed": 1}], "seeds": [0],
            "iterations": 20, **fields}
    path = tmp_path / "suite.json"
    path.write_text(json.dumps(data))
    return path


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in captured.err, captured.err
    return lines[0]


def test_report_only_over_an_empty_out_folder_leaves_the_docs_byte_identical(tmp_path, capsys):
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "results.md").write_bytes((ROOT / "docs" / "results.md").read_bytes())
    (docs / "images").mkdir()
    (docs / "images" / "a.png").write_bytes(b"\x89PNG committed")
    before = _snapshot(docs)
    code = main(["bench", "--suite", str(ROOT / "scenarios" / "range_study.json"), "--out", str(tmp_path / "empty"),
                 "--report-only", "--docs", str(docs)])
    assert code == 2
    line = _one_error_line(capsys)
    assert "--report-only" in line and "no finished run" in line and str(docs) in line
    assert _snapshot(docs) == before
    assert not (tmp_path / "empty").exists()


@pytest.mark.parametrize("what", ["a file", "under a file"])
def test_an_unusable_docs_folder_is_refused_before_the_first_run(tmp_path, capsys, what):
    blocker = tmp_path / "plain"
    blocker.write_text("x")
    docs = blocker if what == "a file" else blocker / "docs"
    out = tmp_path / "out"
    assert main(["bench", "--suite", str(_suite(tmp_path)), "--out", str(out), "--docs", str(docs)]) == 2
    line = _one_error_line(capsys)
    assert "--docs folder" in line and str(docs) in line
    assert not list((out / "runs").glob("*.json"))  # no run was made


def test_a_seed_past_int64_is_refused_before_any_run(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["bench", "--suite", str(_suite(tmp_path, seeds=[0, 2**63])), "--out", str(out)]) == 2
    line = _one_error_line(capsys)
    assert "suite.seeds[1]" in line and str(2**63) in line
    assert not out.exists()


def test_a_world_seed_past_int64_is_refused_naming_the_field(tmp_path, capsys):
    suite = _suite(tmp_path, tasks=[{"id": "t", "rooms": 2, "goals": 1, "world_seed": 2**64}])
    assert main(["bench", "--suite", str(suite), "--out", str(tmp_path / "out")]) == 2
    assert "suite.tasks[0].world_seed" in _one_error_line(capsys)


def test_a_suite_of_random_bytes_is_refused_naming_the_file(tmp_path, capsys):
    suite = tmp_path / "noise.json"
    suite.write_bytes(bytes(range(256)) * 4)
    assert main(["bench", "--suite", str(suite), "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys)
    assert str(suite) in line and "UTF-8" in line


def test_a_second_bench_on_the_same_out_folder_refuses(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with out_folder_lock(out):
        result = subprocess.run([sys.executable, "-m", "shrink_sampler.cli", "bench", "--suite", str(_suite(tmp_path)),
                                 "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 2, result.stderr
    assert f"pid {os.getpid()}" in result.stderr and "in use by another bench" in result.stderr
    assert not (out / "runs").exists() or not list((out / "runs").iterdir())
    with out_folder_lock(out):  # released with its holder: the next bench may take it
        pass


def test_the_results_database_gets_the_mode_of_every_other_output(tmp_path):
    code = ("import os, sys; os.umask(0o022); from shrink_sampler.experiments.benchmark_log import "
            "write_benchmark_database; write_benchmark_database(sys.argv[1], [])")
    database = tmp_path / "results.db"
    subprocess.run([sys.executable, "-c", code, str(database)], check=True)
    assert stat.S_IMODE(database.stat().st_mode) == 0o644


def test_a_signal_during_the_report_says_every_run_is_kept(tmp_path, capsys, monkeypatch):
    def interrupted(*_args, **_kwargs):
        raise SweepInterrupted(signal.SIGTERM)

    monkeypatch.setattr(runner, "write_report", interrupted)
    out = tmp_path / "out"
    code = main(["bench", "--suite", str(_suite(tmp_path)), "--out", str(out), "--report-only"])
    assert code == 143
    line = capsys.readouterr().err.strip().splitlines()[-1]
    assert line == (f"bench: stopped by SIGTERM while writing the report; every finished run is kept in "
                    f"{out / 'runs'}, and the same command writes the report again")
