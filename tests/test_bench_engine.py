"""The bench's Dask engine under faults: killed workers, failing runs, signals, clean exits.

The fault tests run on a real 2-worker ``distributed.LocalCluster``, the one ``--workers 2``
starts, and reach it by its address, as ``--scheduler`` does. The clean-exit test uses spawned
workers, as ``dask worker`` starts them. Interrupts are real signals sent to a
``shrink-sampler bench --workers 2`` subprocess.
"""

from __future__ import annotations

import json
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import dask
import psutil
import pytest
from distributed import Client, LocalCluster

from shrink_sampler.cli import main
from shrink_sampler.experiments.run_files import load_run, run_path
from shrink_sampler.experiments.runner import (
    FAILED_RUNS_FILE,
    LOCAL_CLUSTER_CONFIG,
    EngineOptions,
    dask_client,
    execute_run_document,
    run_suite,
    task_key,
)
from shrink_sampler.experiments.suite import suite_from_dict

ROOT = Path(__file__).resolve().parents[1]

#: Runs of a few seconds each: long enough to be killed mid-run.
SUITE = {"name": "faults", "iterations": 100, "time_limit_s": 30, "seeds": [0, 1], "samplers": ["uniform", "shrink"],
         "tasks": [{"id": "k1", "rooms": 4, "goals": 2, "world_seed": 100}]}

#: How a nanny reports a worker process that did not exit with status 0.
WORKER_DEATH = re.compile(r"Worker process \d+ (was killed by|exited with status)")


def deterministic(document: dict) -> dict:
    """A run document without what depends on the clock or the host (timings all end in "_s")."""
    kept = {k: v for k, v in document.items() if k not in {"wall_time_s", "finished_at", "host"}}
    kept["missions"] = [{k: v for k, v in m.items() if not k.endswith("_s")} for m in document["missions"]]
    return kept


class NannyRecords(logging.Handler):
    """What the nannies of a local cluster (they run in this process) log, INFO included."""

    def __init__(self):
        super().__init__(logging.INFO)
        self.messages: list[str] = []
        self.logger = logging.getLogger("distributed.nanny")

    def emit(self, record):
        self.messages.append(record.getMessage())

    def __enter__(self):
        self.level = self.logger.level
        self.logger.setLevel(logging.INFO)
        self.logger.addHandler(self)
        return self

    def __exit__(self, *_exception):
        self.logger.removeHandler(self)
        self.logger.setLevel(self.level)


def spawned_cluster(workers: int) -> LocalCluster:
    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                        silence_logs=logging.ERROR)


#: A cluster like `dask scheduler` + `dask worker` with docs/usage.md's settings: spawned workers.
CLUSTER_SETTINGS = {**LOCAL_CLUSTER_CONFIG, "distributed.worker.multiprocessing-method": "spawn"}


@pytest.fixture(scope="module")
def cluster():
    """The bench's 2-worker local cluster, a client of it and what its nannies log."""
    with NannyRecords() as nannies, dask_client(EngineOptions(workers=2), 2, lambda _message: None) as client:
        yield {"address": client.scheduler.address, "client": client, "nannies": nannies}


def kill_worker_running(client: Client, key: str, stop: threading.Event, killed: set[str]) -> int | None:
    """SIGKILL the worker process that is executing the task ``key`` (waits until one is).

    The worker itself checks that it is executing ``key`` and kills itself in the same call, on
    its event loop, which is also where the end of a run is handled: the run cannot finish between
    the check and the kill, and a worker busy with another run is never hit. ``killed`` holds the
    addresses of workers killed before: the scheduler may list one as running its task for a
    moment after its death (a restarted worker gets a new address).
    """

    def kill_if_executing(dask_worker) -> bool:
        task = dask_worker.state.tasks.get(key)
        if task is None or task.state != "executing":
            return False
        os.kill(os.getpid(), signal.SIGKILL)
        return True  # not reached

    while not stop.is_set():
        for address, keys in client.processing().items():
            if key not in keys or address in killed:
                continue
            pid = client.run(os.getpid, workers=[address], on_error="return").get(address)
            if not isinstance(pid, int):
                continue  # the worker went away meanwhile
            answer = client.run(kill_if_executing, workers=[address], on_error="return").get(address)
            if answer is False:
                continue  # assigned, not started yet
            while not stop.is_set() and not _process_gone(pid):
                time.sleep(0.05)  # polls for the death the call above caused
            killed.add(address)
            return pid
        time.sleep(0.05)
    return None


def _process_gone(pid: int) -> bool:
    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.mark.slow
def test_a_killed_worker_has_its_run_retried_and_a_run_killing_every_worker_is_reported(cluster, tmp_path):
    # More runs than twice the workers' threads: the scheduler queues them (root-ish tasks) and
    # hands each worker one at a time, so a worker's death hits the one run it is running.
    # Runs of a second or more (OMPL's discrete checks), so that the killer's polls find each of
    # them executing; no wall-time cap a loaded machine could reach, which would cut a mission
    # short and make the retried run differ from the one made here.
    suite = suite_from_dict({**SUITE, "motion_checks": ["discrete"], "seeds": [0, 1, 2], "time_limit_s": 3600})
    specs = suite.runs()
    retried, doomed = specs[:2]
    stop = threading.Event()
    killed, addresses = [], set()

    def killer():
        # The retried run loses one worker; the doomed one loses a worker every time it runs.
        for spec in (retried, doomed, doomed):
            killed.append(kill_worker_running(cluster["client"], task_key(spec), stop, addresses))

    thread = threading.Thread(target=killer)
    thread.start()
    try:
        outcome = run_suite(suite, tmp_path, EngineOptions(scheduler=cluster["address"]))
    finally:
        stop.set()
        thread.join()
    assert None not in killed and len(set(killed)) == 3
    # One retry is allowed (allowed-failures = 1): the second death of the doomed run fails it.
    assert list(outcome.failed) == [doomed.key] and outcome.failed[doomed.key].startswith("KilledWorker")
    assert sorted(outcome.done) == sorted(s.key for s in specs if s != doomed)
    recorded = json.loads((tmp_path / FAILED_RUNS_FILE).read_text())
    assert list(recorded) == [doomed.key] and recorded[doomed.key]["error"].startswith("KilledWorker")
    assert not run_path(tmp_path, doomed).exists()
    # The retried run is the very run made in this process.
    reference = execute_run_document(retried.to_dict())
    assert deterministic(load_run(run_path(tmp_path, retried), retried)) == deterministic(reference)
    # The nannies said so: the clean-exit test below relies on them reporting deaths.
    assert len([m for m in cluster["nannies"].messages if "was killed by signal 9" in m]) >= 3


@pytest.mark.parametrize("where", ["in-process", "cluster"])
def test_a_run_that_raises_is_recorded_and_the_sweep_goes_on(where, cluster, tmp_path):
    # 200 rooms do not fit a 10 x 6 m floor: the world generator refuses them.
    data = {**SUITE, "iterations": 40, "seeds": [0],
            "tasks": [{"id": "huge", "rooms": 200, "goals": 1, "world_seed": 1}, SUITE["tasks"][0]]}
    suite = suite_from_dict(data)
    options = EngineOptions() if where == "in-process" else EngineOptions(scheduler=cluster["address"])
    messages = []
    outcome = run_suite(suite, tmp_path, options, progress=messages.append)
    bad = sorted(s.key for s in suite.runs() if s.task.id == "huge")
    assert sorted(outcome.failed) == bad and len(outcome.done) == 2
    assert all(error.startswith("ConfigurationError: world too small for 200 rooms") for error in outcome.failed.values())
    recorded = json.loads((tmp_path / FAILED_RUNS_FILE).read_text())
    assert sorted(recorded) == bad
    assert all("generate_world" in entry["traceback"] for entry in recorded.values())
    assert [m for m in messages if m.startswith("run ") and "failed: ConfigurationError" in m] != []
    # A resume keeps the finished runs and tries the failed ones again.
    again = run_suite(suite, tmp_path, options)
    assert sorted(again.skipped) == sorted(outcome.done) and sorted(again.failed) == bad


@pytest.mark.slow
def test_worker_processes_exit_cleanly(tmp_path):
    """A spawned worker that planned with OMPL exits with status 0 when its cluster closes: it
    imported OMPL through the bindings module (a direct ``import ompl.util`` there makes it
    die at exit, which its nanny reports as killed by a signal)."""
    suite = suite_from_dict({**SUITE, "iterations": 30, "seeds": [0]})
    with dask.config.set(CLUSTER_SETTINGS), NannyRecords() as nannies:
        local = spawned_cluster(1)
        try:
            outcome = run_suite(suite, tmp_path, EngineOptions(scheduler=local.scheduler_address))
        finally:
            local.close()
    assert sorted(outcome.done) == sorted(s.key for s in suite.runs())
    assert any("Nanny at" in m and "closed" in m for m in nannies.messages)  # the nanny was heard
    assert not [m for m in nannies.messages if WORKER_DEATH.search(m)]


def test_workers_and_scheduler_are_one_or_the_other(tmp_path, capsys):
    (tmp_path / "suite.json").write_text(json.dumps(SUITE))
    argv = ["bench", "--suite", str(tmp_path / "suite.json"), "--out", str(tmp_path / "out")]
    assert main([*argv, "--workers", "2", "--scheduler", "tcp://localhost:8786"]) == 2
    assert "not both" in capsys.readouterr().err
    with pytest.raises(ValueError, match="not both"):
        EngineOptions(workers=2, scheduler="tcp://localhost:8786")
    with pytest.raises(ValueError, match="workers"):
        EngineOptions(workers=0)
    with pytest.raises(ValueError, match="scheduler"):
        EngineOptions(scheduler=" ")


# -- signals to `shrink-sampler bench --workers 2` -------------------------------------------------


@pytest.fixture()
def bench_process(tmp_path):
    """Start a bench of 2 local workers; yields (process, out, suite) once a run is finished."""
    data = {**SUITE, "iterations": 60, "seeds": [0, 1, 2, 3],
            "tasks": [{"id": "k1", "rooms": 4, "goals": 1, "world_seed": 100}]}
    (tmp_path / "suite.json").write_text(json.dumps(data))
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    process = subprocess.Popen(
        [sys.executable, "-m", "shrink_sampler.cli", "bench", "--suite", str(tmp_path / "suite.json"),
         "--out", str(out), "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, start_new_session=True)
    suite = suite_from_dict(data)
    deadline = time.monotonic() + 180
    while not any(load_run(run_path(out, s), s) for s in suite.runs()):
        assert process.poll() is None and time.monotonic() < deadline, process.communicate()[1][-3000:]
        time.sleep(0.1)
    children = psutil.Process(process.pid).children(recursive=True)
    assert len(children) >= 2  # the workers, at least
    try:
        yield process, out, suite, children
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()


def alive(processes: list[psutil.Process]) -> list[psutil.Process]:
    return [p for p in processes if p.is_running() and p.status() != psutil.STATUS_ZOMBIE]


def wait_until_gone(processes: list[psutil.Process], limit_s: float) -> float:
    began = time.monotonic()
    while alive(processes) and time.monotonic() - began < limit_s:
        time.sleep(0.05)
    return time.monotonic() - began


@pytest.mark.parametrize("sent, to_group, code", [(signal.SIGINT, True, 130), (signal.SIGTERM, False, 143)])
def test_an_interrupt_stops_the_bench_cleanly(bench_process, sent, to_group, code):
    """Ctrl-C (SIGINT to the whole process group, as a terminal sends it) or SIGTERM: the exit
    code of the signal, one line and no traceback, every finished run kept, no worker left."""
    process, out, suite, children = bench_process
    if to_group:
        os.killpg(process.pid, sent)
    else:
        process.send_signal(sent)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == code, stderr[-3000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    lines = [line.strip() for line in re.split(r"[\r\n]+", stderr) if line.strip()]
    stopped = [line for line in lines if "stopped by" in line]
    assert stopped == [lines[-1]]
    kept = [s for s in suite.runs() if load_run(run_path(out, s), s) is not None]
    assert lines[-1].startswith(f"bench: stopped by {signal.Signals(sent).name}; {len(kept)} run(s) finished")
    assert len(kept) == len(list((out / "runs").iterdir()))  # no partial file
    assert re.search(rf"\d+/{len(suite.runs())} \[", stderr) and "failed=0" in stderr  # the progress bar
    wait_until_gone(children, 10)  # the process ends once its workers are reaped: no wait here
    assert not alive(children)


def test_a_killed_bench_leaves_no_worker_running(bench_process):
    """SIGKILL of the client: each local worker watches a pipe to it and exits at once
    (measured here: well under a second; docs/usage.md)."""
    process, _, _, children = bench_process
    process.send_signal(signal.SIGKILL)
    process.communicate(timeout=60)
    wait_until_gone(children, 30)
    assert not alive(children)
