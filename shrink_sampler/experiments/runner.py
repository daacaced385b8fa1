"""Running a benchmark suite: every run that has no valid file yet, resumable, on Dask.

What a suite holds is :mod:`shrink_sampler.experiments.suite`; how one run is planned and
seeded is :mod:`shrink_sampler.planning.runs`, the same pipeline as ``shrink-sampler plan``.

**Where runs execute** (:class:`EngineOptions`): in this process (``workers=1``, the default),
on a ``distributed.LocalCluster`` started for the sweep (``workers=N``: N worker processes of
one thread each, so one pybullet client and one OMPL planner per process at any time), or on the
workers of a running Dask scheduler (``scheduler="tcp://host:8786"``). Dask distributed is the
one engine; the in-process loop is the same client code with no cluster under it. A run is the
pure function :func:`execute_run_document` of its spec: it returns the run's document and
writes nothing, so results are identical wherever they ran (timings and host aside, tested).

**Resume**: the client (this process) writes each document atomically to
``<out>/runs/<key>.json`` the moment it arrives (:mod:`shrink_sampler.experiments.run_files`).
A re-run skips every run whose file exists, parses and was made for the very same run spec; the
files that exist but no longer match (suite edited, code changed, partial file) are named in one
line before anything is overwritten, then redone.

**Faults**: a run that raises is recorded with its error and traceback in
``<out>/failed_runs.json`` and the sweep goes on; a worker process that dies mid-run (crash, OOM
kill) has its run retried on another worker once, then reported failed (``KilledWorker``);
never is a run lost silently. SIGINT and SIGTERM raise :class:`SweepInterrupted` after the
cluster is closed; every finished run is already on disk. When the client is SIGKILLed, the
local workers exit at once: each worker process watches a pipe to its parent (distributed's own
mechanism, ``distributed.process.AsyncProcess``).
"""

from __future__ import annotations

import importlib.util
import json
import logging
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shrink_sampler.atomic_files import atomic_write_text, check_writable, check_writable_folder
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.experiments.results_report import ReportOptions, write_report
from shrink_sampler.experiments.run_files import load_run, load_suite_results, run_document, run_path
from shrink_sampler.experiments.suite import BenchSuite, load_suite
from shrink_sampler.planning.runs import RunSpec, execute_run

if TYPE_CHECKING:
    from distributed import Client

#: Dask settings of the clusters this module starts (an existing scheduler keeps its own; see
#: docs/usage.md for setting them there).
LOCAL_CLUSTER_CONFIG = {
    # A run whose worker dies under it is retried once elsewhere; if that worker dies too the
    # run is reported failed (KilledWorker) instead of killing worker after worker.
    "distributed.scheduler.allowed-failures": 1,
    # One run per single-thread worker at a time once the runs are queued on the scheduler (more
    # runs than twice the threads): a second one waiting on a worker buys nothing and would be
    # counted against it if that worker dies.
    "distributed.scheduler.worker-saturation": 1.0,
    # Workers forked by a fork server that ignores SIGINT (see _start_fork_server).
    "distributed.worker.multiprocessing-method": "forkserver",
}

#: How many keys of mismatching run files the resume line names.
NAMED_KEYS = 5

FAILED_RUNS_FILE = "failed_runs.json"

#: The lock file a bench holds in its ``--out`` folder while it runs or reports.
LOCK_FILE = ".bench.lock"


def execute_run_document(spec_data: Mapping[str, Any]) -> dict[str, Any]:
    """The run of a spec (``RunSpec.to_dict()``) as its run document: what a worker executes.

    Pure: it writes no file and depends on the spec only (timings and host aside). OMPL's Info
    lines are off while it plans, and the process's log level is restored after.
    """
    from shrink_sampler.ompl_adapter.bindings import quiet_ompl_logs

    with quiet_ompl_logs():
        return run_document(execute_run(RunSpec.from_dict(spec_data)))


def summarize_run(document: Mapping[str, Any]) -> dict[str, Any]:
    missions = document["missions"]
    return {"key": document["key"], "solved": sum(bool(m["solved"]) for m in missions), "missions": len(missions),
            "rejected": sum(int(m["rejected_nodes"] or 0) for m in missions),
            "wall_time_s": float(document["wall_time_s"])}


@dataclass(frozen=True)
class EngineOptions:
    """Where the runs of a sweep execute.

    Attributes
    ----------
    workers : int
        1: in this process. N > 1: a local Dask cluster of N worker processes, one thread each.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``): the runs go to its workers.
        Not together with ``workers`` > 1 (the cluster's size is its own).

    Raises
    ------
    ConfigurationError
        For ``workers`` that is not a positive integer, an empty ``scheduler``, or both.
    """

    workers: int = 1
    scheduler: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.workers, bool) or not isinstance(self.workers, int) or self.workers < 1:
            raise ConfigurationError(f"workers must be a positive integer, got {self.workers!r}")
        if self.scheduler is not None:
            if not isinstance(self.scheduler, str) or not self.scheduler.strip():
                raise ConfigurationError(f"scheduler must be an address such as tcp://host:8786, got "
                                         f"{self.scheduler!r}")
            if self.workers > 1:
                raise ConfigurationError(f"give either workers ({self.workers}) or a scheduler ({self.scheduler}), "
                                         "not both: an existing cluster has its own workers")


@dataclass
class SuiteOutcome:
    """What :func:`run_suite` did.

    Attributes
    ----------
    skipped : list of str
        Keys of runs whose valid file was kept.
    redone : list of str
        Keys of runs whose file existed but no longer matched (they were run again).
    done : list of str
        Keys of runs finished in this sweep, files written.
    failed : dict of str to str
        Key -> ``"ErrorType: message"`` of runs that failed in this sweep (tracebacks in
        ``<out>/failed_runs.json``).
    """

    skipped: list[str] = field(default_factory=list)
    redone: list[str] = field(default_factory=list)
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0


class SweepInterrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped a sweep; every run finished before it is on disk.

    A KeyboardInterrupt, so that it passes the handlers that record a failing run.
    """

    def __init__(self, signal_number: int, outcome: SuiteOutcome | None = None):
        super().__init__(signal.Signals(signal_number).name)
        self.signal_number = signal_number
        self.outcome = outcome


def _raise_interrupted(signal_number: int, _frame: Any) -> None:
    raise SweepInterrupted(signal_number)


def _duration(seconds: float) -> str:
    seconds = max(int(round(seconds)), 0)
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _error_text(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}"


# -- engines: each yields (spec, document or None, (error, traceback) or None) as runs finish --

RunResultItem = tuple[RunSpec, dict[str, Any] | None, tuple[str, str] | None]


def _in_process(specs: list[RunSpec]) -> Iterator[RunResultItem]:
    for spec in specs:
        try:
            document = execute_run_document(spec.to_dict())
        except Exception as error:  # noqa: BLE001 - one bad run must not sink the sweep
            yield spec, None, (_error_text(error), traceback.format_exc())
        else:
            yield spec, document, None


def task_key(spec: RunSpec) -> str:
    """The Dask key of a run: ``bench_run-<token of the spec>``.

    A token of the whole spec, not the file stem, so that two sweeps sharing a scheduler share a
    run only when it is the very same run; the dashboard groups them all under ``bench_run``.
    """
    from dask.base import tokenize

    return f"bench_run-{tokenize(spec.to_dict())}"


def _on_dask(client: Client, specs: list[RunSpec]) -> Iterator[RunResultItem]:
    from distributed import as_completed

    # One graph for the whole sweep: with more runs than twice the cluster's threads the scheduler
    # then queues them (root-ish tasks) and hands each worker one run at a time.
    submitted = client.map(execute_run_document, [spec.to_dict() for spec in specs],
                           key=[task_key(spec) for spec in specs], pure=False)
    futures = dict(zip(submitted, specs))
    for future in as_completed(futures):
        spec = futures.pop(future)
        if future.status == "finished":
            yield spec, future.result(), None
        elif future.status == "error":
            error = future.exception()
            trace = "".join(traceback.format_tb(future.traceback())) + _error_text(error)
            yield spec, None, (_error_text(error), trace)
        else:  # cancelled: the scheduler dropped it (restarted, or this client lost it)
            yield spec, None, (f"CancelledError: the cluster dropped the run (status {future.status})", "")
        future.release()


@contextmanager
def _signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block is done, then raise :class:`SweepInterrupted`.

    Starting and closing a cluster must not be cut short: an interrupted start or close would
    leave worker processes behind; both are bounded in time. Main thread only.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = {number: signal.signal(number, lambda number, _frame: received.append(number))
                for number in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
    if received:
        raise SweepInterrupted(received[0])


def _start_fork_server() -> None:
    """Start multiprocessing's fork server, which forks the local workers, ignoring SIGINT.

    The server and every worker it forks (restarted ones too) inherit that: a Ctrl-C sent to
    the terminal's process group then stops this process alone, which closes the cluster,
    instead of raising KeyboardInterrupt in each worker. A fork server that was already running
    is kept as it is.
    """
    import multiprocessing
    import multiprocessing.forkserver

    multiprocessing.get_context("forkserver").set_forkserver_preload(["distributed"])
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if threading.current_thread() is threading.main_thread() \
        else None
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


@contextmanager
def dask_client(options: EngineOptions, workers: int, say: Callable[[str], None]) -> Iterator[Client]:
    """A client of ``options.scheduler``, or of a local cluster of ``workers`` processes
    started here and closed on leaving (on an exception, runs in flight are abandoned).
    """
    import dask
    from distributed import Client, LocalCluster

    if options.scheduler is not None:
        try:
            client = Client(options.scheduler, timeout=20)
        except (OSError, TimeoutError) as error:
            raise ConfigurationError(f"cannot reach the Dask scheduler at {options.scheduler}: {error}") from None
        try:
            count = len(client.scheduler_info()["workers"])
            say(f"bench: scheduler {options.scheduler} with {count} worker(s) now"
                f"{'' if count else ' (runs start when workers join)'}; dashboard {client.dashboard_link}")
            yield client
        finally:
            with _signals_deferred():
                client.close()
        return
    dashboard = importlib.util.find_spec("bokeh") is not None
    # For the cluster's whole life: its nannies read the settings again to restart a worker.
    with dask.config.set(LOCAL_CLUSTER_CONFIG):
        _start_fork_server()
        cluster = client = None
        try:
            with _signals_deferred():
                # dashboard_address: any free port (its address is printed), the scheduler's
                # HTTP server runs even without bokeh. silence_logs: distributed's warnings
                # (event loop blocked while a run holds the GIL, workers killed when a sweep
                # stops) are no news to a bench user; errors still show.
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=":0", silence_logs=logging.ERROR)
                client = Client(cluster)
            say(f"bench: local Dask cluster {cluster.scheduler_address}, {workers} worker processes; "
                + (f"dashboard {client.dashboard_link}" if dashboard else "no dashboard (install bokeh)"))
            yield client
        except BaseException:
            if cluster is not None:
                with _signals_deferred():
                    _kill_workers(cluster)
                    if client is not None:
                        client.close()
                    cluster.close()
            raise
        else:
            with _signals_deferred():
                client.close()
                cluster.close()  # the workers are idle: they exit on their own


def _kill_workers(cluster: Any) -> None:
    """Stop the local workers without waiting for their runs, which are lost anyway (an
    interrupted sweep redoes them on resume): a run can hold its worker for minutes."""
    import asyncio

    async def kill() -> None:
        nannies = list(cluster.workers.values())
        for nanny in nannies:
            nanny.close_gracefully(reason="sweep-interrupted")  # do not restart the worker when it dies
        for nanny in nannies:
            if nanny.pid is not None:
                os.kill(nanny.pid, signal.SIGKILL)
        # Each nanny then sees its worker's exit and waits for it: none is left unreaped.
        await asyncio.gather(*(nanny.close(timeout=5) for nanny in nannies), return_exceptions=True)

    cluster.sync(kill)


# -- the sweep -------------------------------------------------------------------------------


class _Progress:
    """Counts, ETA and failures: a tqdm bar on stderr, or one line per finished run without it."""

    def __init__(self, say: Callable[[str], None], total: int, initial: int, name: str, bar: bool):
        from tqdm import tqdm

        self.say, self.total, self.initial = say, total, initial
        self.finished_now = self.failures = 0
        self.began = time.perf_counter()
        self.bar = (tqdm(total=total, initial=initial, desc=f"bench {name}", unit="run", file=sys.stderr,
                         dynamic_ncols=True, postfix={"failed": 0}) if bar else None)

    def finished(self, spec: RunSpec, summary: Mapping[str, Any] | None, error: str | None) -> None:
        self.finished_now += 1
        if error is not None:
            self.failures += 1
            self.say(f"run {spec.key} failed: {error}")
        if self.bar is not None:
            self.bar.set_postfix(failed=self.failures, refresh=False)
            self.bar.update(1)
            return
        count = self.initial + self.finished_now
        elapsed = time.perf_counter() - self.began
        eta = elapsed / self.finished_now * (self.total - count)
        status = (f"{summary['solved']}/{summary['missions']} solved, rejected {summary['rejected']}, "
                  f"{summary['wall_time_s']:.0f} s" if summary is not None else "FAILED")
        self.say(f"[{count}/{self.total}] {spec.key}: {status} | elapsed {_duration(elapsed)}, "
                 f"ETA {_duration(eta)}, {self.failures} failed")

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _name_keys(keys: list[str]) -> str:
    named = ", ".join(keys[:NAMED_KEYS])
    return named + (f" and {len(keys) - NAMED_KEYS} more" if len(keys) > NAMED_KEYS else "")


def run_suite(suite: BenchSuite, out: str | os.PathLike, options: EngineOptions = EngineOptions(), *,
              progress: Callable[[str], None] | None = None, bar: bool = False) -> SuiteOutcome:
    """Run every run of ``suite`` that has no valid file under ``out/runs`` yet.

    Parameters
    ----------
    options : EngineOptions
        Where the runs execute.
    progress : callable, optional
        Gets the sweep's lines: what is to do, the run files that no longer match, the
        cluster, each failed run; without ``bar`` also one line per finished run.
    bar : bool
        Show a progress bar (tqdm) with counts, ETA and failures on stderr.

    Raises
    ------
    SweepInterrupted
        On SIGINT (also when it arrives as a KeyboardInterrupt) or SIGTERM, once the cluster is
        closed; its ``outcome`` holds what was finished.
    """
    out = Path(out)
    say = progress or (lambda _message: None)
    outcome = SuiteOutcome()
    pending = []
    for spec in suite.runs():
        path = run_path(out, spec)
        if load_run(path, spec) is not None:
            outcome.skipped.append(spec.key)
        else:
            pending.append(spec)
            if path.exists():
                outcome.redone.append(spec.key)
    if outcome.redone:
        say(f"bench: {len(outcome.redone)} run file(s) no longer match their run (suite or code changed, or the "
            f"file is partial) and will be redone: {_name_keys(outcome.redone)}")
    (out / "runs").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "suite.json", json.dumps(suite.to_dict(), indent=1))
    local_workers = min(options.workers, len(pending))  # a cluster for one run would only cost its start
    where = (f"scheduler {options.scheduler}" if options.scheduler is not None
             else f"{local_workers} local worker processes" if local_workers > 1 else "this process")
    say(f"bench {suite.name}: {len(outcome.skipped) + len(pending)} runs, {len(outcome.skipped)} already done, "
        + (f"{len(pending)} to do in {where}" if pending else "nothing to do") + f"; output {out}")
    failures: dict[str, dict[str, str]] = {}
    failures_path = out / FAILED_RUNS_FILE
    began = time.perf_counter()

    def record(spec: RunSpec, document: dict[str, Any] | None, error: tuple[str, str] | None) -> None:
        if error is None:
            atomic_write_text(run_path(out, spec), json.dumps(document))
            outcome.done.append(spec.key)
        else:
            outcome.failed[spec.key] = error[0]
            failures[spec.key] = {"error": error[0], "traceback": error[1]}
            atomic_write_text(failures_path, json.dumps(failures, indent=1))
        meter.finished(spec, summarize_run(document) if document is not None else None,
                       None if error is None else error[0])

    on_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGTERM)
    meter = _Progress(say, len(outcome.skipped) + len(pending), len(outcome.skipped), suite.name, bar)
    try:
        if on_main_thread:
            signal.signal(signal.SIGTERM, _raise_interrupted)
        if pending and (options.scheduler is not None or local_workers > 1):
            with dask_client(options, local_workers, say) as client:
                for item in _on_dask(client, pending):
                    record(*item)
        else:
            for item in _in_process(pending):
                record(*item)
    except KeyboardInterrupt as interrupt:
        number = interrupt.signal_number if isinstance(interrupt, SweepInterrupted) else signal.SIGINT
        raise SweepInterrupted(number, outcome) from None
    finally:
        meter.close()
        if on_main_thread:
            signal.signal(signal.SIGTERM, previous)
        outcome.wall_time_s = time.perf_counter() - began
    if not failures and failures_path.exists():
        failures_path.unlink()  # an earlier sweep's: every run of it is done or failed again by now
    return outcome


#: Loggers of distributed (children of "distributed") that report a stopped sweep's lost workers.
_DISTRIBUTED_LOGGERS = ("batched", "comm", "core", "nanny", "scheduler", "worker", "client", "deploy")


def command_bench(args: Any) -> int:
    """``shrink-sampler bench``: run (or resume) a suite, then write tables, plots and logs.

    SIGINT or SIGTERM at any point ends it with 130 or 143 and one line, no traceback.
    """
    on_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_interrupted) if on_main_thread else None
    state: dict[str, Any] = {"phase": "setup"}
    try:
        return _bench(args, state)
    except KeyboardInterrupt as interrupt:
        number = interrupt.signal_number if isinstance(interrupt, SweepInterrupted) else signal.SIGINT
        outcome = interrupt.outcome if isinstance(interrupt, SweepInterrupted) else None
        name = signal.Signals(number).name
        # A plain print: the bar is closed by now, and tqdm may have been interrupted mid-write.
        if state["phase"] == "report":
            line = (f"bench: stopped by {name} while writing the report; every finished run is kept in "
                    f"{Path(args.out) / 'runs'}, and the same command writes the report again")
        else:
            kept = len(outcome.done) if outcome is not None else 0
            line = (f"bench: stopped by {name}; {kept} run(s) finished in this sweep are kept, the same command "
                    "resumes the suite")
        print(line, file=sys.stderr, flush=True)
        return 128 + number
    finally:
        if on_main_thread:
            signal.signal(signal.SIGTERM, previous)


def _check_bench_outputs(args: Any, suite: BenchSuite) -> None:
    """Refuse, before the first run, what the bench could not write at its end (naming the option)."""
    out = Path(args.out)
    if args.report_only and args.docs is not None and not load_suite_results(suite, out):
        raise ConfigurationError(f"--report-only: {out} holds no finished run of suite {suite.name}, so --docs "
                                 f"{args.docs} is left as it is (run the suite first, or drop --docs)")
    check_writable_folder(out, "--out folder")
    for folder in ("runs", "report", "report/images", "logs"):
        check_writable_folder(out / folder, "--out folder")
    for name in ("suite.json", "bench_command.txt", FAILED_RUNS_FILE, "report/results.md", "logs/results.db"):
        check_writable(out / name, "--out file")
    if args.docs is not None:
        docs = Path(args.docs)
        check_writable_folder(docs, "--docs folder")
        check_writable_folder(docs / "images", "--docs folder")
        check_writable(docs / "results.md", "--docs file")


@contextmanager
def out_folder_lock(out: Path) -> Iterator[None]:
    """Hold ``<out>/.bench.lock`` (an exclusive ``flock``) so that a second bench on ``out`` refuses.

    The lock goes with the process: a bench that is killed leaves the file, never the lock.
    """
    import fcntl

    path = out / LOCK_FILE
    with open(path, "a+", encoding="utf-8") as handle:
        try:
            fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "another process"
            raise ConfigurationError(f"--out {out} is in use by another bench ({holder}; lock file {path}): wait "
                                     "for it to end, or give another --out") from None
        handle.seek(0)
        handle.truncate()
        handle.write(f"pid {os.getpid()}\n")
        handle.flush()
        try:
            yield
        finally:
            handle.seek(0)
            handle.truncate()


def _bench(args: Any, state: dict[str, Any]) -> int:
    from tqdm import tqdm

    suite = load_suite(args.suite)
    if getattr(args, "carve", None):
        suite = suite.with_carve(args.carve)
    options = EngineOptions(workers=args.workers, scheduler=args.scheduler)
    _check_bench_outputs(args, suite)
    with out_folder_lock(Path(args.out)):
        return _locked_bench(args, state, suite, options, tqdm)


def _locked_bench(args: Any, state: dict[str, Any], suite: BenchSuite, options: EngineOptions, tqdm: Any) -> int:
    # Errors only from distributed in this process, also once a local cluster is closed (its
    # workers' exits are reported then): the bench reports every run itself.
    import distributed  # noqa: F401 - importing it configures its loggers; the levels go after that

    # The children too: a closing local cluster restores the parent's level, and at an interrupt
    # its scheduler logs the comms it loses (with a traceback) at INFO level.
    for name in ("distributed", *(f"distributed.{child}" for child in _DISTRIBUTED_LOGGERS)):
        logging.getLogger(name).setLevel(logging.ERROR)

    def progress(message: str) -> None:
        tqdm.write(message, file=sys.stderr)

    outcome = SuiteOutcome()
    if not args.report_only:
        state["phase"] = "runs"
        outcome = run_suite(suite, args.out, options, progress=progress, bar=True)
        progress(f"bench: {len(outcome.done)} runs done in {_duration(outcome.wall_time_s)}, "
                 f"{len(outcome.skipped)} skipped, {len(outcome.failed)} failed"
                 + (f" (errors in {Path(args.out) / FAILED_RUNS_FILE})" if outcome.failed else ""))
    command = "shrink-sampler " + " ".join(sys.argv[1:])
    record = Path(args.out) / "bench_command.txt"
    shown = f"`{command}`"
    if not args.report_only:
        atomic_write_text(record, command + "\n")
    elif record.exists():
        # The report names the command that ran the suite, not the one that only re-read it.
        shown = f"`{record.read_text(encoding='utf-8').strip()}` (report rebuilt with `{command}`)"
    state["phase"] = "report"
    written = write_report(suite, args.out, ReportOptions(docs=args.docs, command=shown))
    for path in written:
        print(f"wrote {path}")
    return 1 if outcome.failed else 0
