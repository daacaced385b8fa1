"""Run files: a finished run as the bench stores it, ``<out>/runs/<key>.json``.

The runner writes them (:mod:`shrink_sampler.experiments.runner`), the report reads them
(:mod:`shrink_sampler.experiments.results_report`). A file is valid for a run spec when it
parses, has this schema, was made for that very spec and holds every mission; anything else is
redone.
"""

from __future__ import annotations

import base64
import json
import os
import platform
from collections.abc import Mapping
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from shrink_sampler.experiments.suite import BenchSuite
from shrink_sampler.planning.runs import TREE_SAMPLERS, RunResult, RunSpec

#: Version of the run-file layout; files of another version are redone. Version 2's run key holds
#: every spec field, the range and the CPU budget included.
RUN_SCHEMA = 2

#: Side of the carved-region grid stored in each shrink/oracle run file (cells along x).
CARVED_MASK_RESOLUTION = 200

_MISSION_KEYS = ("solved", "first_solution_iteration", "rejected_nodes", "path_length", "iterations",
                 "planning_time_s", "collision_checks")


def encode_mask(mask: np.ndarray) -> dict[str, Any]:
    """A 2-D bool array as ``{"shape": [ny, nx], "bits": base64 of numpy.packbits}``."""
    mask = np.asarray(mask, dtype=bool)
    return {"shape": list(mask.shape), "bits": base64.b64encode(np.packbits(mask.ravel())).decode("ascii")}


def decode_mask(data: Mapping[str, Any]) -> np.ndarray:
    """Inverse of :func:`encode_mask`; shape (ny, nx) bool."""
    shape = tuple(int(v) for v in data["shape"])
    bits = np.frombuffer(base64.b64decode(data["bits"]), dtype=np.uint8)
    return np.unpackbits(bits)[: int(np.prod(shape))].astype(bool).reshape(shape)


def run_document(result: RunResult) -> dict[str, Any]:
    """The JSON-ready document of a finished run.

    It holds the spec, the world signature, the configurations, every mission's metrics
    (``MissionResult.to_dict`` without the path) and, for shrink and oracle (``TREE_SAMPLERS``),
    the carved base region at the end of the run (see :func:`encode_mask`).
    """
    spec, strategy = result.spec, result.strategy
    return {
        "schema": RUN_SCHEMA,
        "key": spec.key,
        "spec": spec.to_dict(),
        "world_signature": result.world.signature(),
        "configurations": np.asarray(result.configurations).tolist(),
        "missions": [m.to_dict(include_path=False) for m in result.missions],
        "carved_mask": (encode_mask(strategy.carved_base_mask(CARVED_MASK_RESOLUTION))
                        if spec.sampler in TREE_SAMPLERS else None),
        "wall_time_s": result.wall_time_s,
        "host": platform.node(),
        "finished_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def run_path(out: str | os.PathLike, spec: RunSpec) -> Path:
    return Path(out) / "runs" / f"{spec.key}.json"


def load_run(path: str | os.PathLike, spec: RunSpec) -> dict[str, Any] | None:
    """The run document at ``path`` if it is complete and made for ``spec``; else None.

    None (redo the run) for a missing, unreadable, truncated or foreign file: wrong schema,
    another spec (suite edited since), or the wrong number of missions.
    """
    try:
        document = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    try:
        if document["schema"] != RUN_SCHEMA or not spec.same_run(document["spec"]):
            return None
        missions = document["missions"]
        if len(missions) != spec.task.goals or any(k not in m for m in missions for k in _MISSION_KEYS):
            return None
        if spec.sampler in TREE_SAMPLERS and not isinstance(document.get("carved_mask"), dict):
            return None
    except (KeyError, TypeError, ValueError):
        return None
    return document


def load_suite_results(suite: BenchSuite, out: str | os.PathLike) -> list[dict[str, Any]]:
    """Valid run documents of ``suite`` under ``out`` (missing runs are simply absent)."""
    documents = []
    for spec in suite.runs():
        document = load_run(run_path(out, spec), spec)
        if document is not None:
            documents.append(document)
    return documents
