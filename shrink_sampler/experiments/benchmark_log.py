"""OMPL benchmark log files: a writer of the ``ompl::tools::Benchmark`` text format and a parser.

The format is the one ``Benchmark::saveResultsToFile`` writes and ``ompl_benchmark_statistics.py``
reads into the SQLite database Planner Arena shows (grammar: OMPL's "How to Benchmark Planners",
section "The benchmark logfile format"). In short::

    OMPL version 1.7.0
    Experiment <name>
    <k> experiment properties          (optional; "name TYPE = number" lines)
    Running on <host>
    Starting at <date>
    <<<|  setup text  |>>>              (required multi-line string)
    <<<|  cpu info  |>>>                (optional multi-line string)
    <int> is the random seed
    <float> seconds per run
    <float> MB per run
    <int> runs per planner              (optional)
    <float> seconds spent to collect the data
    <k> enum type                       (optional; "name|value0|value1..." lines)
    <k> planners
    per planner: name, "<k> common properties" + "name = value" lines,
                 "<k> properties for each run" + "name TYPE" lines,
                 "<k> runs" + one line per run of "value; " cells (empty = missing),
                 optionally "<k> progress properties for each run" ... , then "."

How shrink-sampler maps onto it (:func:`suite_logs`): one log per task (experiment = task), one
"planner" per run variant (:attr:`RunSpec.variant`: the sampler with every setting off its
default, e.g. ``geometric_RRTstar_uniform``, ``geometric_RRTstar_shrink-obstacle-range0.5``,
``geometric_RRTstar_uniform-itnone-cpu4``; its common properties state sampler, carve rule,
range, budgets and motion check) and one log run per mission of every seed (run properties
``seed`` and ``mission`` say which).
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from shrink_sampler.atomic_files import atomic_write_text, file_mode
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.planning.runs import SAMPLERS, TREE_SAMPLERS, RunSpec

#: ``ompl::base::PlannerStatus::asString`` for StatusType 0 .. TYPE_COUNT - 1, exactly as OMPL 1.7.0
#: writes them into the enum line (its asString has no case for ABORT and INFEASIBLE, so those
#: two print "Unknown status"; checked against the bindings in the tests).
PLANNER_STATUS = ("Unknown status", "Invalid start", "Invalid goal", "Unrecognized goal type", "Timeout",
                  "Approximate solution", "Exact solution", "Crash", "Unknown status", "Unknown status")
STATUS_TIMEOUT = PLANNER_STATUS.index("Timeout")
STATUS_EXACT = PLANNER_STATUS.index("Exact solution")

PROPERTY_TYPES = ("BOOLEAN", "INTEGER", "REAL", "STRING", "ENUM")


@dataclass
class PlannerLog:
    """One planner configuration's block of a log.

    Attributes
    ----------
    name : str
    common : dict of str to str
        Planner settings ("range" -> "1.5"); written sorted by name, as OMPL does.
    properties : list of str
        Run property names with their type, e.g. ``"time REAL"``; sorted when written.
    runs : list of dict
        One dict per run: property (with type) -> value (None or missing = empty cell).
    progress_properties : list of str
        Optional progress property names with type (``"time REAL"`` first, by OMPL's habit).
    progress : list of list of list
        Per run, a list of samples, each a list of values in ``progress_properties`` order.
    """

    name: str
    common: dict[str, str] = field(default_factory=dict)
    properties: list[str] = field(default_factory=list)
    runs: list[dict[str, Any]] = field(default_factory=list)
    progress_properties: list[str] = field(default_factory=list)
    progress: list[list[list[Any]]] = field(default_factory=list)


@dataclass
class BenchmarkLog:
    """A whole log: the preamble fields of the grammar and the planners."""

    experiment: str
    host: str
    date: str
    setup: str
    seed: int
    time_limit_s: float
    memory_limit_mb: float
    total_time_s: float
    planners: list[PlannerLog] = field(default_factory=list)
    library: str = "OMPL"
    version: str = "1.7.0"
    parameters: dict[str, Any] = field(default_factory=dict)
    cpuinfo: str | None = None
    runs_per_planner: int | None = None
    enums: dict[str, tuple[str, ...]] = field(default_factory=lambda: {"status": PLANNER_STATUS})


def _split_typed(name_and_type: str, where: str) -> tuple[str, str]:
    parts = name_and_type.rsplit(" ", 1)
    if len(parts) != 2 or parts[1] not in PROPERTY_TYPES or not parts[0]:
        raise ConfigurationError(f"{where}: property {name_and_type!r} must be 'name TYPE' with TYPE one of "
                                 f"{PROPERTY_TYPES}")
    return parts[0], parts[1]


def format_value(value: Any) -> str:
    """One cell: '' for None, 0/1 for booleans, repr-exact floats, 'nan'/'inf' as OMPL writes."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    text = str(value)
    if any(c in text for c in ";,\n"):
        raise ConfigurationError(f"a log value cannot contain ';', ',' or a newline, got {text!r}")
    return text


def format_benchmark_log(log: BenchmarkLog) -> str:
    """The text of ``log`` in the OMPL benchmark log format (see the module docstring)."""
    lines = [f"{log.library} version {log.version}", f"Experiment {log.experiment or 'NO_NAME'}"]
    if log.parameters:
        lines.append(f"{len(log.parameters)} experiment properties")
        for name, value in log.parameters.items():
            _split_typed(name, "experiment property")
            if " " in name.rsplit(" ", 1)[0]:
                # ompl_benchmark_statistics.py splits these lines on spaces: one-word names only.
                raise ConfigurationError(f"experiment property names must be one word, got {name!r}")
            lines.append(f"{name} = {format_value(value)}")
    lines += [f"Running on {log.host or 'UNKNOWN'}", f"Starting at {log.date}"]
    for block in (log.setup, log.cpuinfo):
        if block is None:
            continue
        if "|>>>" in block:
            raise ConfigurationError("setup and cpuinfo text cannot contain '|>>>'")
        lines += ["<<<|", *block.rstrip("\n").split("\n"), "|>>>"]
    lines += [f"{int(log.seed)} is the random seed", f"{format_value(float(log.time_limit_s))} seconds per run",
              f"{format_value(float(log.memory_limit_mb))} MB per run"]
    if log.runs_per_planner is not None:
        lines.append(f"{int(log.runs_per_planner)} runs per planner")
    lines.append(f"{format_value(float(log.total_time_s))} seconds spent to collect the data")
    if log.enums:
        lines.append(f"{len(log.enums)} enum type")
        lines += ["|".join([name, *values]) for name, values in log.enums.items()]
    lines.append(f"{len(log.planners)} planners")
    for planner in log.planners:
        if not planner.name or "\n" in planner.name:
            raise ConfigurationError(f"planner names must be one non-empty line, got {planner.name!r}")
        lines.append(planner.name)
        lines.append(f"{len(planner.common)} common properties")
        lines += [f"{name} = {planner.common[name]}" for name in sorted(planner.common)]
        properties = sorted(set(planner.properties) | {p for run in planner.runs for p in run})
        for p in properties:
            _split_typed(p, f"planner {planner.name}")
        lines.append(f"{len(properties)} properties for each run")
        lines += properties
        lines.append(f"{len(planner.runs)} runs")
        lines += ["".join(f"{format_value(run.get(p))}; " for p in properties) for run in planner.runs]
        if planner.progress_properties:
            for p in planner.progress_properties:
                _split_typed(p, f"planner {planner.name} progress")
            lines.append(f"{len(planner.progress_properties)} progress properties for each run")
            lines += planner.progress_properties
            lines.append(f"{len(planner.progress)} runs")
            lines += ["".join("".join(f"{format_value(v)}," for v in sample) + ";" for sample in run)
                      for run in planner.progress]
        lines.append(".")
    return "\n".join(lines) + "\n"


def write_benchmark_log(path: str | os.PathLike, log: BenchmarkLog) -> None:
    """Write ``log`` to ``path`` atomically."""
    atomic_write_text(path, format_benchmark_log(log))


# ---------------------------------------------------------------------------------------------
# Parser
# ---------------------------------------------------------------------------------------------


def parse_value(text: str, kind: str) -> Any:
    """A cell of type ``kind`` as Python: None for '', float for REAL (nan/inf allowed)."""
    text = text.strip()
    if text == "":
        return None
    if kind == "REAL":
        return float(text)
    if kind in ("INTEGER", "ENUM"):
        return int(text)
    if kind == "BOOLEAN":
        lowered = text.lower()
        if lowered in ("1", "true"):
            return True
        if lowered in ("0", "false"):
            return False
        raise FileFormatError(f"not a BOOLEAN: {text!r}")
    return text


class _Lines:
    def __init__(self, text: str) -> None:
        self.lines = text.split("\n")
        if self.lines and self.lines[-1] == "":
            self.lines.pop()
        self.index = 0

    def peek(self) -> str | None:
        return self.lines[self.index] if self.index < len(self.lines) else None

    def take(self, what: str) -> str:
        if self.index >= len(self.lines):
            raise FileFormatError(f"benchmark log ends early: expected {what}")
        self.index += 1
        return self.lines[self.index - 1]

    def error(self, what: str, line: str) -> FileFormatError:
        return FileFormatError(f"benchmark log line {self.index}: expected {what}, got {line!r}")

    def match(self, pattern: str, what: str) -> re.Match:
        line = self.take(what)
        found = re.fullmatch(pattern, line.rstrip("\r"))
        if found is None:
            raise self.error(what, line)
        return found

    def optional(self, pattern: str) -> re.Match | None:
        line = self.peek()
        found = None if line is None else re.fullmatch(pattern, line.rstrip("\r"))
        if found is not None:
            self.index += 1
        return found

    def multiline(self, what: str) -> str:
        self.match(r"<<<\|", f"'<<<|' opening the {what}")
        block = []
        while True:
            line = self.take(f"'|>>>' closing the {what}")
            if line.rstrip("\r") == "|>>>":
                return "\n".join(block)
            block.append(line)


_INT = r"([+-]?\d+)"
_NUM = r"([+-]?(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|inf|nan))"


def parse_benchmark_log(text: str) -> BenchmarkLog:
    """Parse an OMPL benchmark log (official or written by :func:`format_benchmark_log`).

    Cells are converted by their declared type (:func:`parse_value`); runs come back as dicts
    keyed by the typed property names ("time REAL").

    Raises
    ------
    FileFormatError
        Naming the line that breaks the grammar.
    """
    lines = _Lines(text)
    library, version = "OMPL", ""
    found = lines.optional(r"(\S+) version (\S+)")
    if found:
        library, version = found.group(1), found.group(2)
    experiment = lines.match(r"Experiment (.*)", "'Experiment <name>'").group(1)
    parameters: dict[str, Any] = {}
    found = lines.optional(_INT + r" experiment properties")
    if found:
        for _ in range(int(found.group(1))):
            entry = lines.match(r"(.+?) (\w+) ?= ?(.*)", "'name TYPE = value'")
            name = f"{entry.group(1)} {entry.group(2)}"
            parameters[name] = parse_value(entry.group(3), _split_typed(name, "experiment property")[1])
    host = lines.match(r"Running on (.*)", "'Running on <host>'").group(1)
    date = lines.match(r"Starting at (.*)", "'Starting at <date>'").group(1)
    setup = lines.multiline("setup")
    cpuinfo = lines.multiline("cpu info") if lines.peek() == "<<<|" else None
    seed = int(lines.match(_INT + r" is the random seed", "'<int> is the random seed'").group(1))
    time_limit = float(lines.match(_NUM + r" seconds per run", "'<float> seconds per run'").group(1))
    memory_limit = float(lines.match(_NUM + r" MB per run", "'<float> MB per run'").group(1))
    found = lines.optional(_INT + r" runs per planner")
    runs_per_planner = int(found.group(1)) if found else None
    total_time = float(lines.match(_NUM + r" seconds spent to collect the data",
                                   "'<float> seconds spent to collect the data'").group(1))
    enums: dict[str, tuple[str, ...]] = {}
    found = lines.optional(_INT + r" enum types?")
    if found:
        for _ in range(int(found.group(1))):
            parts = lines.take("an enum line 'name|value|...'").rstrip("\r").split("|")
            enums[parts[0]] = tuple(parts[1:])
    planner_count = int(lines.match(_INT + r" planners", "'<int> planners'").group(1))
    planners = []
    for _ in range(planner_count):
        planner = PlannerLog(name=lines.take("a planner name").rstrip("\r"))
        for _ in range(int(lines.match(_INT + r" common properties", "'<int> common properties'").group(1))):
            entry = lines.match(r"(.*?) = (.*)", "'name = value'")
            planner.common[entry.group(1)] = entry.group(2)
        count = int(lines.match(_INT + r" properties for each run", "'<int> properties for each run'").group(1))
        planner.properties = [lines.take("a run property").rstrip("\r") for _ in range(count)]
        kinds = [_split_typed(p, f"planner {planner.name}")[1] for p in planner.properties]
        for _ in range(int(lines.match(_INT + r" runs", "'<int> runs'").group(1))):
            line = lines.take("a run line").rstrip("\r")
            cells = line.split("; ")
            if cells[-1].strip() != "" or len(cells) - 1 != len(kinds):
                raise lines.error(f"{len(kinds)} cells each ending in '; '", line)
            planner.runs.append({p: parse_value(c, k) for p, c, k in zip(planner.properties, cells, kinds)})
        found = lines.optional(_INT + r" progress properties for each run")
        if found:
            planner.progress_properties = [lines.take("a progress property").rstrip("\r")
                                           for _ in range(int(found.group(1)))]
            progress_kinds = [_split_typed(p, f"planner {planner.name} progress")[1]
                              for p in planner.progress_properties]
            for _ in range(int(lines.match(_INT + r" runs", "'<int> runs' of progress data").group(1))):
                line = lines.take("a progress line").rstrip("\r")
                samples = []
                for sample in line.split(";")[:-1]:
                    values = sample.split(",")[:-1]
                    if len(values) != len(progress_kinds):
                        raise lines.error(f"{len(progress_kinds)} progress values per sample", line)
                    samples.append([parse_value(v, k) for v, k in zip(values, progress_kinds)])
                planner.progress.append(samples)
        lines.match(r"\.", "'.' closing the planner")
        planners.append(planner)
    if lines.peek() is not None and any(line.strip() for line in lines.lines[lines.index:]):
        raise lines.error("the end of the log", lines.peek())
    return BenchmarkLog(experiment=experiment, host=host, date=date, setup=setup, seed=seed,
                        time_limit_s=time_limit, memory_limit_mb=memory_limit, total_time_s=total_time,
                        planners=planners, library=library, version=version, parameters=parameters,
                        cpuinfo=cpuinfo, runs_per_planner=runs_per_planner, enums=enums)


def read_benchmark_log(path: str | os.PathLike) -> BenchmarkLog:
    with open(path, encoding="utf-8") as stream:
        return parse_benchmark_log(stream.read())


# ---------------------------------------------------------------------------------------------
# From run documents to logs
# ---------------------------------------------------------------------------------------------

#: Run properties of every log run, with how each is taken from a mission dict.
RUN_PROPERTIES = (
    "time REAL", "solved BOOLEAN", "status ENUM", "approximate solution BOOLEAN", "solution length REAL",
    "iterations INTEGER", "graph states INTEGER", "collision checks INTEGER", "rejected nodes INTEGER",
    "first solution iteration INTEGER", "first solution time REAL", "carved fraction REAL",
    "seed INTEGER", "mission INTEGER", "rewires INTEGER", "cpu time REAL", "first solution cpu time REAL",
)


def mission_run(seed: int, mission: Mapping[str, Any]) -> dict[str, Any]:
    """Log run properties of one mission dict (``MissionResult.to_dict``)."""
    solved = bool(mission["solved"])
    rejected = mission["rejected_nodes"]
    return {
        "time REAL": float(mission["planning_time_s"]),
        "solved BOOLEAN": solved,
        "status ENUM": STATUS_EXACT if solved else STATUS_TIMEOUT,
        "approximate solution BOOLEAN": False,
        "solution length REAL": mission["path_length"],
        "iterations INTEGER": int(mission["iterations"]),
        # RRT*'s vertices: every iteration that was not rejected added one, plus the start.
        "graph states INTEGER": None if rejected is None else int(mission["iterations"]) - int(rejected) + 1,
        "collision checks INTEGER": int(mission["collision_checks"]),
        "rejected nodes INTEGER": rejected,
        "first solution iteration INTEGER": mission["first_solution_iteration"],
        "first solution time REAL": mission.get("first_solution_time_s"),
        "carved fraction REAL": mission.get("carved_fraction"),
        "seed INTEGER": int(seed),
        "mission INTEGER": int(mission["mission"]),
        "rewires INTEGER": int(mission["rewires"]),
        "cpu time REAL": float(mission["planning_cpu_s"]),
        "first solution cpu time REAL": mission.get("first_solution_cpu_s"),
    }


def _shared_setting(documents: Sequence[Mapping[str, Any]], key: str) -> str:
    """The value of the mission field ``key`` that every mission of ``documents`` shares."""
    values = {m[key] for d in documents for m in d["missions"]}
    if len(values) != 1:
        raise ConfigurationError(f"missions of one logged planner must share one {key}, got {sorted(values)}")
    return format_value(values.pop())


def _budget(value: float | int | None) -> str:
    return "none" if value is None else format_value(value)


def task_log(task: Mapping[str, Any], documents: Sequence[Mapping[str, Any]], *, host: str, date: str,
             cpuinfo: str | None = None, seed: int = 0) -> BenchmarkLog:
    """The benchmark log of one task from its run documents (all variants, all seeds).

    Parameters
    ----------
    task : dict
        ``TaskSpec`` as a dict (id, rooms, goals, world_seed, width, length).
    documents : sequence of dict
        Run documents (:func:`shrink_sampler.experiments.run_files.run_document`) of this task.
    """
    if not documents:
        raise ConfigurationError(f"task {task['id']} has no finished runs to log")
    by_variant: dict[str, tuple[RunSpec, list[Mapping[str, Any]]]] = {}
    for document in documents:
        spec = RunSpec.from_dict(document["spec"])
        by_variant.setdefault(spec.variant, (spec, []))[1].append(document)
    planners = []
    for variant in sorted(by_variant, key=lambda v: (SAMPLERS.index(by_variant[v][0].sampler), v)):
        spec, variant_documents = by_variant[variant]
        options = spec.planner_options()
        planner = PlannerLog(name=f"geometric_{options.planner}_{variant}", properties=list(RUN_PROPERTIES),
                             common={"range": _shared_setting(variant_documents, "range"),
                                     "goal_bias": f"{options.goal_bias:g}", "sampler": spec.sampler,
                                     "iteration_budget": _budget(spec.iterations),
                                     "time_budget_s": _budget(spec.time_budget_s),
                                     "time_limit_s": format_value(float(spec.time_limit_s)),
                                     "motion_check": spec.motion_check,
                                     "carve": spec.carve if spec.sampler in TREE_SAMPLERS else "none"})
        for document in sorted(variant_documents, key=lambda d: d["spec"]["seed"]):
            planner.runs += [mission_run(document["spec"]["seed"], m) for m in document["missions"]]
        planners.append(planner)
    setup = (f"shrink-sampler benchmark task {task['id']}: Voronoi world seed {task['world_seed']}, "
             f"{task['rooms']} rooms, floor {task['width']} x {task['length']} m\n"
             f"{task['goals']} successive goals per run; one log run = one mission of one seed\n"
             f"state space SE2 x R^3 x SO2 (7 DOF); one planner per run variant, its budgets and range "
             f"in its common properties")
    return BenchmarkLog(
        experiment=str(task["id"]), host=host, date=date, setup=setup, cpuinfo=cpuinfo, seed=seed,
        time_limit_s=max(float(d["spec"]["time_limit_s"]) for d in documents), memory_limit_mb=4096.0,
        total_time_s=float(sum(d["wall_time_s"] for d in documents)),
        runs_per_planner=max(len(p.runs) for p in planners), planners=planners,
        parameters={"rooms INTEGER": int(task["rooms"]), "goals INTEGER": int(task["goals"]),
                    "world_seed INTEGER": int(task["world_seed"])})


def suite_logs(documents: Iterable[Mapping[str, Any]], *, host: str, date: str,
               cpuinfo: str | None = None) -> dict[str, BenchmarkLog]:
    """One :class:`BenchmarkLog` per task id of the run documents."""
    by_task: dict[str, list[Mapping[str, Any]]] = {}
    tasks: dict[str, Mapping[str, Any]] = {}
    for document in documents:
        task = document["spec"]["task"]
        by_task.setdefault(task["id"], []).append(document)
        tasks[task["id"]] = task
    return {task_id: task_log(tasks[task_id], docs, host=host, date=date, cpuinfo=cpuinfo)
            for task_id, docs in by_task.items()}


# ---------------------------------------------------------------------------------------------
# SQLite database in the schema ompl_benchmark_statistics.py writes (what Planner Arena reads)
# ---------------------------------------------------------------------------------------------


def _column(name_and_type: str) -> tuple[str, str]:
    """SQL column of a typed property: spaces become underscores; ENUM and BOOLEAN are integers."""
    name, kind = name_and_type.rsplit(" ", 1)
    return name.replace(" ", "_").replace("-", "_"), {"REAL": "REAL", "STRING": "TEXT"}.get(kind, "INTEGER")


def write_benchmark_database(path: str | os.PathLike, logs: Iterable[BenchmarkLog]) -> None:
    """Write ``logs`` into a fresh SQLite file with the tables experiments, plannerConfigs,
    enums, runs and progress, as ``ompl_benchmark_statistics.py log ... -d path`` would.

    The file is built beside ``path`` and renamed over it, so a reader never sees half of it.
    """
    import sqlite3
    import tempfile

    path = os.fspath(path)
    handle, temporary = tempfile.mkstemp(prefix=".benchmark.", suffix=".db", dir=os.path.dirname(path) or ".")
    os.close(handle)
    try:
        connection = sqlite3.connect(temporary)
        try:
            _fill_database(connection, list(logs))
            connection.commit()
        finally:
            connection.close()
        os.chmod(temporary, file_mode(path))  # mkstemp's 0600 would make the database the one private output
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def _fill_database(connection, logs: list[BenchmarkLog]) -> None:
    cursor = connection.cursor()
    experiment_columns = sorted({_column(p) for log in logs for p in log.parameters})
    cursor.execute("CREATE TABLE experiments (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512), "
                   "totaltime REAL, timelimit REAL, memorylimit REAL, runcount INTEGER, version VARCHAR(128), "
                   "hostname VARCHAR(1024), cpuinfo TEXT, date DATETIME, seed INTEGER, setup TEXT"
                   + "".join(f", {name} {kind}" for name, kind in experiment_columns) + ")")
    cursor.execute("CREATE TABLE plannerConfigs (id INTEGER PRIMARY KEY AUTOINCREMENT, name VARCHAR(512) NOT NULL, "
                   "settings TEXT)")
    cursor.execute("CREATE TABLE enums (name VARCHAR(512), value INTEGER, description TEXT, PRIMARY KEY (name, value))")
    run_columns = sorted({_column(p) for log in logs for planner in log.planners for p in planner.properties})
    cursor.execute("CREATE TABLE runs (id INTEGER PRIMARY KEY AUTOINCREMENT, experimentid INTEGER, plannerid INTEGER"
                   + "".join(f", {name} {kind}" for name, kind in run_columns)
                   + ", FOREIGN KEY(experimentid) REFERENCES experiments(id) ON DELETE CASCADE"
                   ", FOREIGN KEY(plannerid) REFERENCES plannerConfigs(id) ON DELETE CASCADE)")
    progress_columns = sorted({_column(p) for log in logs for planner in log.planners
                               for p in planner.progress_properties} - {("time", "REAL")})
    cursor.execute("CREATE TABLE progress (runid INTEGER, time REAL"
                   + "".join(f", {name} {kind}" for name, kind in progress_columns)
                   + ", PRIMARY KEY (runid, time), FOREIGN KEY(runid) REFERENCES runs(id) ON DELETE CASCADE)")
    enums: dict[str, tuple[str, ...]] = {}
    for log in logs:
        enums.update(log.enums)
    for name, values in enums.items():
        cursor.executemany("INSERT INTO enums VALUES (?, ?, ?)", [(name, i, v) for i, v in enumerate(values)])
    planner_ids: dict[tuple[str, str], int] = {}
    for log in logs:
        names = ["name", "totaltime", "timelimit", "memorylimit", "runcount", "version", "hostname", "cpuinfo",
                 "date", "seed", "setup"] + [_column(p)[0] for p in log.parameters]
        values = [log.experiment, log.total_time_s, log.time_limit_s, log.memory_limit_mb, log.runs_per_planner,
                  f"{log.library} {log.version}", log.host, log.cpuinfo, log.date, log.seed, log.setup,
                  *log.parameters.values()]
        cursor.execute(f"INSERT INTO experiments ({', '.join(names)}) VALUES ({', '.join('?' * len(names))})", values)
        experiment_id = cursor.lastrowid
        for planner in log.planners:
            settings = ";".join(f"{k} = {planner.common[k]}" for k in sorted(planner.common))
            key = (planner.name, settings)
            if key not in planner_ids:
                cursor.execute("INSERT INTO plannerConfigs (name, settings) VALUES (?, ?)", key)
                planner_ids[key] = cursor.lastrowid
            columns = [_column(p)[0] for p in planner.properties]
            for i, run in enumerate(planner.runs):
                cells = [experiment_id, planner_ids[key]] + [_sql_value(run.get(p)) for p in planner.properties]
                cursor.execute(f"INSERT INTO runs (experimentid, plannerid{''.join(', ' + c for c in columns)}) "
                               f"VALUES ({', '.join('?' * len(cells))})", cells)
                run_id = cursor.lastrowid
                if i < len(planner.progress):
                    progress_names = [_column(p)[0] for p in planner.progress_properties]
                    for sample in planner.progress[i]:
                        cursor.execute(f"INSERT OR REPLACE INTO progress (runid, {', '.join(progress_names)}) "
                                       f"VALUES ({', '.join('?' * (len(sample) + 1))})",
                                       [run_id] + [_sql_value(v) for v in sample])


def _sql_value(value: Any) -> Any:
    """None for missing and non-finite cells (as the OMPL script stores nan/inf), ints for booleans."""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
