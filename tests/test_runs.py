"""The run pipeline: its seed convention, its spec (keys, old run files, validation) and tree loading."""

from __future__ import annotations

import numpy as np
import pytest

from shrink_sampler.carving.knowledge import ShrinkingSampling, ShrinkingSamplingOptions
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions
from shrink_sampler.planning.missions import mission_configurations
from shrink_sampler.planning.runs import RunSpec, TaskSpec, execute_run
from shrink_sampler.world import WorldOptions, generate_world

TASK = TaskSpec("w", 4, 2, 100)


def _without_timings(missions: list[dict]) -> list[dict]:
    return [{k: v for k, v in m.items() if not k.endswith("_s")} for m in missions]


@pytest.mark.parametrize("sampler", ["uniform", "shrink", "oracle"])
def test_run_follows_the_documented_seed_convention(sampler):
    """execute_run equals the run written out by hand from the convention of the docs."""
    spec = RunSpec(TASK, 3, sampler, 60, 60.0, "contact")
    result = execute_run(spec)

    world = generate_world(100, WorldOptions(rooms=4))
    strategy = None
    if sampler != "uniform":
        rng = np.random.default_rng([100, 3, 2])
        strategy = (ShrinkingSampling(world, ShrinkingSamplingOptions(), rng=rng) if sampler == "shrink"
                    else ShrinkingSampling.oracle(world, ShrinkingSamplingOptions(), rng=rng))
    planner = MissionPlanner(world, PlannerOptions(iterations=60, time_limit_s=60.0), strategy)
    try:
        configurations = mission_configurations(world, 2, np.random.default_rng([100, 1]),
                                                lambda q: not planner.scene.in_collision(q))
        ompl_seed = int(np.random.SeedSequence([100, 3, 3]).generate_state(1)[0])
        expected = planner.plan_sequence(configurations, ompl_seed)
    finally:
        planner.close()

    assert result.world.signature() == world.signature()
    np.testing.assert_array_equal(result.configurations, configurations)
    assert _without_timings([m.to_dict() for m in result.missions]) == \
        _without_timings([m.to_dict() for m in expected])
    assert (result.strategy is None) == (sampler == "uniform")


def test_keys_of_todays_runs_are_unchanged_and_other_settings_get_their_own():
    shrink = RunSpec(TaskSpec("task03", 6, 3, 7), 2, "shrink", 1000, 60.0, "contact")
    assert shrink.key == "task03_seed2_shrink"
    assert RunSpec(shrink.task, 2, "uniform", 1000, 60.0, "obstacle").key == "task03_seed2_uniform"
    assert RunSpec(shrink.task, 2, "oracle", 1000, 60.0, "obstacle").key == "task03_seed2_oracle-obstacle"
    other = RunSpec(shrink.task, 2, "shrink", 1000, 60.0, "obstacle", planner="RRT", max_distance=0.5)
    assert other.key == "task03_seed2_shrink-obstacle-RRT-range0.5"


def test_specs_of_older_run_files_read_as_range_1_5():
    """Files written before planner and range were spec fields were made with RRT* at range 1.5,
    which is no longer the default (OMPL's own range is): they match a range-1.5 run only."""
    spec = RunSpec(TASK, 0, "shrink", 60, 30.0, "contact")
    written = spec.to_dict()
    assert written["planner"] == "RRTstar" and written["max_distance"] is None
    old = {k: v for k, v in written.items() if k not in ("planner", "max_distance")}
    assert not spec.same_run(old)
    at_1_5 = RunSpec(TASK, 0, "shrink", 60, 30.0, "contact", max_distance=1.5)
    assert at_1_5.same_run(old) and RunSpec.from_dict(old) == at_1_5
    assert not at_1_5.same_run({**old, "max_distance": 0.5})
    assert not spec.same_run({**written, "seed": 1})
    uniform = RunSpec(TASK, 0, "uniform", 60, 30.0, "contact")
    assert uniform.same_run({**uniform.to_dict(), "carve": "obstacle"})  # a uniform run carves nothing


@pytest.mark.parametrize("change, field", [
    ({"sampler": "gauss"}, "sampler"), ({"carve": "melt"}, "carve"), ({"planner": "PRM"}, "planner"),
    ({"max_distance": 0.0}, "max_distance"), ({"iterations": 0}, "iterations"),
])
def test_bad_specs_name_the_field(change, field):
    values = {"task": TASK, "seed": 0, "sampler": "shrink", "iterations": 60, "time_limit_s": 30.0,
              "carve": "contact", **change}
    with pytest.raises(ValueError, match=field):
        RunSpec(**values)


def test_tree_loads_only_into_a_learning_sampler(tmp_path):
    learned = execute_run(RunSpec(TaskSpec("w", 4, 1, 100), 0, "shrink", 80, 30.0, "contact"))
    path = tmp_path / "tree.sst"
    learned.strategy.save_tree(path)
    carved = learned.missions[-1].extra["carved_fraction"]
    assert carved > 0
    again = execute_run(RunSpec(TaskSpec("w", 4, 1, 100), 0, "shrink", 1, 30.0, "contact"), tree=path)
    assert again.missions[0].extra["carved_fraction"] >= carved
    with pytest.raises(ValueError, match="uniform"):
        execute_run(RunSpec(TaskSpec("w", 4, 1, 100), 0, "uniform", 1, 30.0, "contact"), tree=path)
