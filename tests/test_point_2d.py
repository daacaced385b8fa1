"""The point-2d scenario plans with both samplers, soundly."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shrink_sampler.scenarios.point_2d import SIDE, Point2dOptions, inside_any, make_waypoints, run


@pytest.fixture(scope="module")
def runs():
    options = Point2dOptions(iterations=400)
    return {sampler: run(sampler, goals=2, seed=4, options=options) for sampler in ("uniform", "shrink")}


def test_both_samplers_plan_the_same_missions(runs):
    uniform, shrink = runs["uniform"], runs["shrink"]
    assert uniform["boxes"] == shrink["boxes"] and uniform["waypoints"] == shrink["waypoints"]
    for result in runs.values():
        json.dumps(result)
        assert result["totals"]["solved"] == result["totals"]["missions"] == 2
        for mission in result["missions"]:
            assert mission["planning_time_s"] > 0 and mission["iterations"] > 0
            assert 0 <= mission["rejected_nodes"] <= mission["iterations"]
    assert all(m["sampler_used"] for m in shrink["missions"])
    assert shrink["missions"][-1]["free_fraction"] < 1.0


def test_paths_stay_out_of_the_boxes(runs):
    """Dense points along every segment, against boxes shrunk by the motion-check step."""
    for result in runs.values():
        boxes = np.array(result["boxes"])
        step = result["options"]["resolution"] * SIDE * np.sqrt(2)
        shrunk = np.hstack([boxes[:, :2] + step, boxes[:, 2:] - step])
        for mission in result["missions"]:
            path = np.array(mission["path"])
            assert np.allclose(path[0], result["waypoints"][mission["mission"]])
            assert np.allclose(path[-1], result["waypoints"][mission["mission"] + 1])
            t = np.linspace(0.0, 1.0, 200)[:, None]
            points = np.vstack([a + t * (b - a) for a, b in zip(path[:-1], path[1:])])
            assert not inside_any(shrunk, points).any()
            assert inside_any(boxes, path).sum() == 0


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="sampler must be one of"):
        run("informed")
    with pytest.raises(ValueError, match="goals"):
        run("shrink", goals=0)
    with pytest.raises(ValueError, match="planner"):
        Point2dOptions(planner="BITstar")


def test_a_square_full_of_boxes_is_refused():
    with pytest.raises(ValueError, match="found only 0 of 3 free waypoints"):
        make_waypoints(np.array([[0.0, 0.0, SIDE, SIDE]]), 2, np.random.default_rng(0))
