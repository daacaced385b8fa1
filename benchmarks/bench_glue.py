"""CPU inside pybullet against CPU outside it, per planning iteration, and the per-call cost of the glue.

Usage: python benchmarks/bench_glue.py [--seed 41] [--goals 2] [--iterations 1000]
                                       [--samplers uniform shrink] [--time-limit 600]
                                       [--known-interior N] [--no-wrap] [--json]

Plans the same missions as ``shrink-sampler plan --seed S --goals G --iterations N --sampler X``
(certified motion checks, OMPL's default range) and accounts for its CPU time (process time):

- *pybullet*: every call of a pybullet function (each wrapped by a process-time counter);
- *outside*: the rest of the planning CPU (OMPL, the motion validator's walk, the validity
  checker's Python, the sampler, carving);
- per iteration, and separately for rejected iterations (their first motion check failed) and
  for the others, timed from one ``begin_iteration`` to the next;
- per call: ``checkMotion`` and ``isValid`` as OMPL calls them (CPU including what they call),
  the sampler's ``is_carved`` as the certified walk consults it (``--known-interior``),
  and the state space's ``distance`` and ``interpolate`` from a C++ loop
  (``PathGeometric.length`` and ``PathGeometric.interpolate`` over 20,000 random states).

The wrappers add their own cost (about a microsecond per wrapped call) to the outside share;
``--no-wrap`` plans without them to show the planning CPU they add. The world, the missions and
the plan are deterministic (seeded); the times vary with the machine's load, the call counts not.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from dataclasses import replace

import numpy as np

from shrink_sampler.carving.knowledge import ShrinkingSampling
from shrink_sampler.cli import PLAN_RUN_SEED
from shrink_sampler.collision import pybullet_client
from shrink_sampler.ompl_adapter.bindings import ob, og
from shrink_sampler.ompl_adapter.certified_motion_validator import (
    CertifiedMotionOptions,
    CertifiedMotionValidator,
)
from shrink_sampler.ompl_adapter.motion_validator import InstrumentedMotionValidator
from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, make_state_space
from shrink_sampler.ompl_adapter.validity_checker import PybulletValidityChecker
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run

clock = time.process_time_ns


class Accounts:
    """Process-time counters: pybullet's share, per-method calls, and per-iteration costs."""

    def __init__(self) -> None:
        self.pybullet_ns = 0
        self.pybullet_calls = 0
        self.calls: dict[str, list[int]] = defaultdict(lambda: [0, 0])  # name -> [calls, ns]
        self.iterations: list[tuple[int, bool]] = []  # (ns, rejected)
        self._iteration_began: int | None = None
        self._rejected_before = 0

    def wrap_pybullet(self) -> list[tuple[object, str, object]]:
        """Wrap every function of the pybullet module the collision room uses; the originals to restore."""
        module = pybullet_client.pybullet
        saved = []
        for name in dir(module):
            original = getattr(module, name)
            if name.startswith("_") or not callable(original) or isinstance(original, type):
                continue

            def wrapped(*args, _original=original, **kwargs):
                began = clock()
                try:
                    return _original(*args, **kwargs)
                finally:
                    self.pybullet_ns += clock() - began
                    self.pybullet_calls += 1

            saved.append((module, name, original))
            setattr(module, name, wrapped)
        return saved

    def wrap_method(self, cls: type, name: str, label: str) -> tuple[object, str, object]:
        original = getattr(cls, name)
        account = self.calls[label]

        def wrapped(*args, _original=original):
            began = clock()
            try:
                return _original(*args)
            finally:
                account[0] += 1
                account[1] += clock() - began

        setattr(cls, name, wrapped)
        return cls, name, original

    def wrap_iterations(self) -> list[tuple[object, str, object]]:
        """Time each RRT* iteration from one ``begin_iteration`` to the next; note whether it was rejected."""
        original = InstrumentedMotionValidator.begin_iteration
        accounts = self

        def begin_iteration(validator):
            now = clock()
            counters = validator.counters
            rejected = counters.extensions_rejected_state + counters.extensions_rejected_motion
            if accounts._iteration_began is not None and counters.motion_checks:
                accounts.iterations.append((now - accounts._iteration_began, rejected > accounts._rejected_before))
            accounts._rejected_before = rejected
            accounts._iteration_began = now
            original(validator)

        original_reset = InstrumentedMotionValidator.reset

        def reset(validator):
            accounts._iteration_began = None
            accounts._rejected_before = 0
            original_reset(validator)

        InstrumentedMotionValidator.reset = reset
        InstrumentedMotionValidator.begin_iteration = begin_iteration
        return [(InstrumentedMotionValidator, "begin_iteration", original),
                (InstrumentedMotionValidator, "reset", original_reset)]


def space_call_costs(bounds: tuple[float, float, float, float], states: int = 20000) -> dict[str, float]:
    """Microseconds per ``distance`` and per ``interpolate`` of the planner's space, called from C++ loops."""
    space = make_state_space(StateSpaceOptions(bounds=bounds))
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(ob.StateValidityCheckerFn(lambda state: True))
    si.setup()
    path = og.PathGeometric(si)
    sampler = space.allocStateSampler()
    state = ob.State(space)
    for _ in range(states):
        sampler.sampleUniform(state())
        path.append(state())
    best = {"distance_us": np.inf, "interpolate_us": np.inf}
    for _ in range(3):  # the least of three: the machine's load only ever adds
        began = time.process_time()
        path.length()
        best["distance_us"] = min(best["distance_us"], (time.process_time() - began) / (states - 1) * 1e6)
        copy = og.PathGeometric(path)
        began = time.process_time()
        copy.interpolate(2 * states)
        best["interpolate_us"] = min(best["interpolate_us"], (time.process_time() - began) / states * 1e6)
    return best


def known_interior(states: int) -> tuple[object, str, object]:
    """Build every certified validator with ``known_interior=states`` (0: never consult the knowledge)."""
    original = CertifiedMotionValidator.__init__

    def init(validator, space_information, clearances, options=None, known_collision=None):
        options = replace(options or CertifiedMotionOptions(), known_interior=states)
        original(validator, space_information, clearances, options, known_collision)

    CertifiedMotionValidator.__init__ = init
    return CertifiedMotionValidator, "__init__", original


def run(spec: RunSpec, wrap: bool, interior: int | None = None) -> dict[str, object]:
    accounts = Accounts()
    saved = [] if interior is None else [known_interior(interior)]
    if wrap:
        saved = accounts.wrap_pybullet()
        saved.append(accounts.wrap_method(CertifiedMotionValidator, "checkMotion", "checkMotion"))
        saved.append(accounts.wrap_method(PybulletValidityChecker, "isValid", "isValid"))
        saved.append(accounts.wrap_method(ShrinkingSampling, "is_carved", "known_collision"))
        saved.extend(accounts.wrap_iterations())
    try:
        result = execute_run(spec)
    finally:
        for owner, name, original in reversed(saved):
            setattr(owner, name, original)
    missions = result.missions
    iterations = sum(m.iterations for m in missions)
    cpu = sum(m.planning_cpu_s for m in missions)
    out: dict[str, object] = {
        "sampler": spec.sampler, "iterations": iterations, "planning_cpu_s": cpu,
        "cpu_per_iteration_ms": 1e3 * cpu / iterations,
        "rejected_nodes": [m.rejected_nodes for m in missions],
        "path_length": [m.path_length for m in missions],
        "known_rejections": [m.extra.get("certified_known_rejections", 0) for m in missions],
        "pybullet_queries": [m.extra.get("certified_pybullet_queries") for m in missions],
    }
    if wrap:
        inside = accounts.pybullet_ns * 1e-9
        out.update(pybullet_cpu_s=inside, pybullet_calls=accounts.pybullet_calls, outside_cpu_s=cpu - inside,
                   outside_over_inside=(cpu - inside) / inside)
        for label, (calls, ns) in accounts.calls.items():
            out[f"{label}_calls"] = calls
            out[f"{label}_us"] = ns * 1e-3 / calls if calls else float("nan")
        rejected = [ns for ns, was in accounts.iterations if was]
        kept = [ns for ns, was in accounts.iterations if not was]
        out["rejected_iteration_ms"] = float(np.mean(rejected)) * 1e-6 if rejected else float("nan")
        out["other_iteration_ms"] = float(np.mean(kept)) * 1e-6 if kept else float("nan")
        out["rejected_iterations"] = len(rejected)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=41)
    parser.add_argument("--goals", type=int, default=2)
    parser.add_argument("--iterations", type=int, default=1000)
    parser.add_argument("--samplers", nargs="+", default=["uniform", "shrink"])
    parser.add_argument("--time-limit", type=float, default=600.0)
    parser.add_argument("--no-wrap", action="store_true", help="plan without the counting wrappers")
    parser.add_argument("--json", action="store_true", help="print one JSON document")
    parser.add_argument("--known-interior", type=int, default=None,
                        help="states along an extension asked of the sampler's knowledge (0: none; "
                             "default: CertifiedMotionOptions')")
    args = parser.parse_args()
    task = TaskSpec(f"world{args.seed}", 6, args.goals, args.seed)
    report = {"space": space_call_costs(task.build_world().bounds), "runs": []}
    for sampler in args.samplers:
        spec = RunSpec(task, PLAN_RUN_SEED, sampler, args.iterations, args.time_limit)
        report["runs"].append(run(spec, not args.no_wrap, args.known_interior))
    if args.json:
        print(json.dumps(report, indent=1))
        return
    space = report["space"]
    print(f"space: distance {space['distance_us']:.2f} us, interpolate {space['interpolate_us']:.2f} us "
          f"(C++ loops over 20,000 states, least of 3)")
    for r in report["runs"]:
        print(f"{r['sampler']}: {r['iterations']} iterations, planning CPU {r['planning_cpu_s']:.2f} s "
              f"({r['cpu_per_iteration_ms']:.3f} ms/iteration); rejected nodes {r['rejected_nodes']}, "
              f"path lengths {[round(v, 3) for v in r['path_length']]}, known rejections {r['known_rejections']}, "
              f"pybullet queries {r['pybullet_queries']}")
        if "pybullet_cpu_s" in r:
            print(f"  pybullet {r['pybullet_cpu_s']:.2f} s in {r['pybullet_calls']} calls; outside "
                  f"{r['outside_cpu_s']:.2f} s; outside/inside {r['outside_over_inside']:.2f}")
            print(f"  checkMotion {r['checkMotion_us']:.0f} us x {r['checkMotion_calls']}, "
                  f"isValid {r.get('isValid_us', float('nan')):.0f} us x {r.get('isValid_calls', 0)}, "
                  f"known_collision {r.get('known_collision_us', float('nan')):.0f} us x "
                  f"{r.get('known_collision_calls', 0)}; "
                  f"iteration: rejected {r['rejected_iteration_ms']:.3f} ms x {r['rejected_iterations']}, "
                  f"other {r['other_iteration_ms']:.3f} ms")


if __name__ == "__main__":
    main()
