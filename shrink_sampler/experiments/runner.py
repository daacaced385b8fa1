"""Running a benchmark suite: every run that has no valid file yet, resumable.

What a suite holds is :mod:`shrink_sampler.experiments.suite`; how one run is planned and
seeded (world, start and goals from the task; OMPL's seed and the sampler's generator from the
world seed and the run seed) is :mod:`shrink_sampler.planning.runs`, the same pipeline as
``shrink-sampler plan``.

Resume: each finished run is written atomically to ``<out>/runs/<key>.json`` the moment it
finishes (:mod:`shrink_sampler.experiments.run_files`). A re-run skips every run whose file
exists, parses and was made for the very same run specification (suite changes invalidate
it); a missing, partial or corrupt file is redone. Tables are built from these files only
(:mod:`shrink_sampler.experiments.results_report`).

Workers: ``--workers N`` runs N spawn-started worker processes; each run builds (and closes)
its own :class:`MissionPlanner`, hence one pybullet client per worker at any time. Workers
import OMPL only through :mod:`shrink_sampler.ompl_adapter.bindings`, so they exit cleanly.
"""

from __future__ import annotations

import concurrent.futures
import json
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shrink_sampler.atomic_files import atomic_write_text
from shrink_sampler.experiments.results_report import ReportOptions, write_report
from shrink_sampler.experiments.run_files import load_run, run_document, run_path
from shrink_sampler.experiments.suite import BenchSuite, load_suite
from shrink_sampler.planning.runs import RunSpec, execute_run


def _run_in_worker(spec_data: dict[str, Any], path: str) -> dict[str, Any]:
    """Worker entry point: run, write the file atomically, return a short summary."""
    document = run_document(execute_run(RunSpec.from_dict(spec_data)))
    atomic_write_text(path, json.dumps(document))
    return summarize_run(document)


def summarize_run(document: Mapping[str, Any]) -> dict[str, Any]:
    missions = document["missions"]
    return {"key": document["key"], "solved": sum(bool(m["solved"]) for m in missions), "missions": len(missions),
            "rejected": sum(int(m["rejected_nodes"] or 0) for m in missions),
            "wall_time_s": float(document["wall_time_s"])}


@dataclass
class SuiteOutcome:
    """What :func:`run_suite` did: keys of runs skipped (valid file), done now, and failed."""

    skipped: list[str] = field(default_factory=list)
    done: list[str] = field(default_factory=list)
    failed: dict[str, str] = field(default_factory=dict)
    wall_time_s: float = 0.0


def _duration(seconds: float) -> str:
    seconds = max(int(round(seconds)), 0)
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


def _terminate_as_interrupt(_signum: int, _frame: Any) -> None:
    """SIGTERM handler: stop a suite the way Ctrl-C does (workers terminated, files intact)."""
    raise KeyboardInterrupt


def run_suite(suite: BenchSuite, out: str | os.PathLike, *, workers: int = 1,
              progress: Callable[[str], None] | None = None) -> SuiteOutcome:
    """Run every run of ``suite`` that has no valid file under ``out/runs`` yet.

    Parameters
    ----------
    workers : int
        1 runs in this process; more use a spawn-context process pool of that size.
    progress : callable, optional
        Gets one line per finished run: count/total, the run, elapsed time and ETA.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a positive integer, got {workers!r}")
    out = Path(out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "suite.json", json.dumps(suite.to_dict(), indent=1))
    outcome = SuiteOutcome()
    pending = []
    for spec in suite.runs():
        if load_run(run_path(out, spec), spec) is not None:
            outcome.skipped.append(spec.key)
        else:
            pending.append(spec)
    total = len(outcome.skipped) + len(pending)
    say = progress or (lambda _message: None)
    say(f"bench {suite.name}: {total} runs, {len(outcome.skipped)} already done, {len(pending)} to do, "
        f"{workers} worker(s), output {out}")
    began = time.perf_counter()

    def finished(spec: RunSpec, summary: dict[str, Any] | None, error: BaseException | None) -> None:
        if error is None:
            outcome.done.append(spec.key)
            status = (f"{summary['solved']}/{summary['missions']} solved, rejected {summary['rejected']}, "
                      f"{summary['wall_time_s']:.0f} s")
        else:
            outcome.failed[spec.key] = f"{type(error).__name__}: {error}"
            status = f"FAILED {type(error).__name__}: {error}"
        count = len(outcome.done) + len(outcome.failed)
        elapsed = time.perf_counter() - began
        eta = elapsed / count * (len(pending) - count)
        say(f"[{len(outcome.skipped) + count}/{total}] {spec.key}: {status} | elapsed {_duration(elapsed)}, "
            f"ETA {_duration(eta)}")

    if workers == 1:
        for spec in pending:
            try:
                summary = _run_in_worker(spec.to_dict(), str(run_path(out, spec)))
            except Exception as error:  # noqa: BLE001 - one bad run must not sink the suite
                finished(spec, None, error)
            else:
                finished(spec, summary, None)
    elif pending:
        context = multiprocessing.get_context("spawn")
        with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(_run_in_worker, spec.to_dict(), str(run_path(out, spec))): spec for spec in pending}
            previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
            try:
                for future in concurrent.futures.as_completed(futures):
                    error = future.exception()
                    finished(futures[future], None if error else future.result(), error)
            except KeyboardInterrupt:
                # Workers would otherwise finish their current run as orphans; their half-done
                # runs leave no file (writes are atomic) and are redone on resume.
                pool.shutdown(wait=False, cancel_futures=True)
                for process in list(getattr(pool, "_processes", {}).values()):
                    process.terminate()
                raise
            finally:
                signal.signal(signal.SIGTERM, previous)
    outcome.wall_time_s = time.perf_counter() - began
    return outcome


def command_bench(args: Any) -> int:
    """``shrink-sampler bench``: run (or resume) a suite, then write tables, plots and logs."""
    suite = load_suite(args.suite)
    if getattr(args, "carve", None):
        suite = suite.with_carve(args.carve)

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    outcome = SuiteOutcome()
    if not args.report_only:
        try:
            outcome = run_suite(suite, args.out, workers=args.workers, progress=progress)
        except KeyboardInterrupt:
            progress("bench: interrupted; every finished run is kept, the same command resumes the suite")
            return 130
        progress(f"bench: {len(outcome.done)} runs done in {_duration(outcome.wall_time_s)}, "
                 f"{len(outcome.skipped)} skipped, {len(outcome.failed)} failed")
    command = "shrink-sampler " + " ".join(sys.argv[1:])
    record = Path(args.out) / "bench_command.txt"
    shown = f"`{command}`"
    if not args.report_only:
        atomic_write_text(record, command + "\n")
    elif record.exists():
        # The report names the command that ran the suite, not the one that only re-read it.
        shown = f"`{record.read_text(encoding='utf-8').strip()}` (report rebuilt with `{command}`)"
    written = write_report(suite, args.out, ReportOptions(docs=args.docs, command=shown))
    for path in written:
        print(f"wrote {path}")
    for key, message in outcome.failed.items():
        print(f"run {key} failed: {message}", file=sys.stderr)
    return 1 if outcome.failed else 0
