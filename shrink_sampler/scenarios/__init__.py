"""Scenarios shipped with the package: small, complete uses of the sampler, each a ``run`` function.

Each module's ``run(...)`` plans a sequence of missions with the uniform or the shrinking
sampler and returns a JSON-ready dict (see ``scenarios/`` for what each one shows).
"""

from __future__ import annotations

from collections.abc import Callable
from importlib import import_module
from typing import Any

#: Scenario name -> its module (imported when the scenario runs: OMPL and pybullet load then).
SCENARIOS: dict[str, str] = {
    "rooms": "shrink_sampler.scenarios.rooms",
    "arm-shelf": "shrink_sampler.scenarios.arm_shelf",
    "point-2d": "shrink_sampler.scenarios.point_2d",
}


def scenario_runner(name: str) -> Callable[..., dict[str, Any]]:
    """The ``run`` function of scenario ``name`` (``run(sampler=..., goals=..., seed=...)``)."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; the scenarios are {sorted(SCENARIOS)}")
    return import_module(SCENARIOS[name]).run
