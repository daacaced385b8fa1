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
        options = ShrinkingSamplingOptions(carve="contact")  # the spec's rule
        strategy = (ShrinkingSampling(world, options, rng=rng) if sampler == "shrink"
                    else ShrinkingSampling.oracle(world, options, rng=rng))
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


def test_key_names_every_field_off_its_default():
    task = TaskSpec("task03", 6, 3, 7)
    assert RunSpec(task, 2, "shrink").key == "task03_seed2_shrink"
    assert RunSpec(task, 2, "shrink", 1000, 120.0, "obstacle", motion_check="certified").key == \
        "task03_seed2_shrink"  # the defaults spelled out
    assert RunSpec(task, 2, "uniform", carve="contact").key == "task03_seed2_uniform"  # uniform carves nothing
    assert RunSpec(task, 2, "oracle", carve="contact").key == "task03_seed2_oracle-contact"
    every = RunSpec(task, 2, "shrink", None, 30.0, "contact", planner="RRT", max_distance=0.5, time_budget_s=4.0,
                    motion_check="discrete")
    assert every.key == "task03_seed2_shrink-contact-RRT-range0.5-itnone-cpu4-wall30-discrete"
    assert every.variant == "shrink-contact-RRT-range0.5-itnone-cpu4-wall30-discrete"
    assert RunSpec(task, 2, "uniform", 100, max_distance=25, time_budget_s=0.25).key == \
        "task03_seed2_uniform-range25-it100-cpu0.25"
    # A number whose short form would read back as another number keeps every digit.
    assert RunSpec(task, 2, "uniform", max_distance=1.0000001).key == "task03_seed2_uniform-range1.0000001"


def test_distinct_specs_get_distinct_keys_and_equal_specs_equal_ones():
    """Every field changes the key: one spec per field value, all keys distinct."""
    task = TaskSpec("t", 4, 2, 100)
    variants = [RunSpec(task, 0, "shrink"), RunSpec(task, 1, "shrink"), RunSpec(TaskSpec("u", 4, 2, 100), 0, "shrink"),
                RunSpec(task, 0, "uniform"), RunSpec(task, 0, "oracle"), RunSpec(task, 0, "shrink", carve="contact"),
                RunSpec(task, 0, "shrink", max_distance=1.5), RunSpec(task, 0, "shrink", max_distance=1.50001),
                RunSpec(task, 0, "shrink", 999), RunSpec(task, 0, "shrink", None, time_budget_s=4.0),
                RunSpec(task, 0, "shrink", 1000, time_budget_s=4.0), RunSpec(task, 0, "shrink", time_limit_s=60.0),
                RunSpec(task, 0, "shrink", planner="RRT"), RunSpec(task, 0, "shrink", motion_check="discrete")]
    assert len({v.key for v in variants}) == len(variants)
    for v in variants:
        assert RunSpec.from_dict(v.to_dict()) == v and v.same_run(v.to_dict())
        assert [w for w in variants if w.same_run(v.to_dict())] == [v]


def test_older_run_specs_no_longer_match():
    """Specs of the range-1.5 era lack the CPU budget and the motion check: they are redone."""
    spec = RunSpec(TASK, 0, "shrink", 60, 30.0, "contact")
    written = spec.to_dict()
    assert written["planner"] == "RRTstar" and written["max_distance"] is None and written["motion_check"] == "certified"
    old = {k: v for k, v in written.items() if k not in ("time_budget_s", "motion_check")}
    old["max_distance"] = 1.5
    with pytest.raises(ValueError, match="lacks field"):
        spec.same_run(old)
    with pytest.raises(ValueError, match="unknown field"):
        RunSpec.from_dict({**written, "colour": "red"})
    assert not spec.same_run({**written, "seed": 1})
    assert not spec.same_run({**written, "max_distance": 4.36})  # the default's value is not the default
    uniform = RunSpec(TASK, 0, "uniform", 60, 30.0, "contact")
    assert uniform.same_run({**uniform.to_dict(), "carve": "obstacle"})  # a uniform run carves nothing


@pytest.mark.parametrize("change, field", [
    ({"sampler": "gauss"}, "sampler"), ({"carve": "melt"}, "carve"), ({"planner": "PRM"}, "planner"),
    ({"max_distance": 0.0}, "max_distance"), ({"iterations": 0}, "iterations"), ({"seed": -1}, "seed"),
    ({"time_budget_s": -1.0}, "time_budget_s"), ({"time_limit_s": 0.0}, "time_limit_s"),
    ({"motion_check": "continuous"}, "motion_check"), ({"iterations": None}, "budget"),
    ({"sampler": "oracle", "time_budget_s": 4.0}, "time_budget_s"),
    ({"seed": True}, "seed"), ({"task": {"id": "t"}}, "task"),
])
def test_bad_specs_name_the_field(change, field):
    values = {"task": TASK, "seed": 0, "sampler": "shrink", "iterations": 60, "time_limit_s": 30.0,
              "carve": "contact", **change}
    with pytest.raises(ValueError, match=field):
        RunSpec(**values)


@pytest.mark.parametrize("change, field", [
    ({"id": "a b"}, "id"), ({"rooms": 1}, "rooms"), ({"goals": 0}, "goals"), ({"world_seed": -2}, "world_seed"),
    ({"width": 0.0}, "width"), ({"length": float("nan")}, "length"), ({"rooms": 4.0}, "rooms"),
])
def test_bad_tasks_name_the_field(change, field):
    values = {"id": "t", "rooms": 4, "goals": 2, "world_seed": 1, **change}
    with pytest.raises(ValueError, match=field):
        TaskSpec(**values)


def test_only_uniform_and_shrink_take_a_time_budget():
    assert RunSpec(TASK, 0, "uniform", None, time_budget_s=1.0).planner_options().iterations is None
    assert RunSpec(TASK, 0, "shrink", 500, time_budget_s=1.0).planner_options().time_budget_s == 1.0
    with pytest.raises(ValueError, match="iteration budgets only"):
        RunSpec(TASK, 0, "oracle", time_budget_s=1.0)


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
