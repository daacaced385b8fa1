"""benchmarks/bench_drop_in_demos.py: its mazes, its PPM reader, and the pairing of its runs."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_drop_in_demos.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_drop_in_demos", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_generated_maze_is_one_corridor_tree_from_the_top_border_to_the_right_one(bench):
    light = bench.generated_maze(0)
    assert light.shape == (bench.MAZE_SIZE, bench.MAZE_SIZE)
    assert np.array_equal(light, bench.generated_maze(0)) and not np.array_equal(light, bench.generated_maze(1))
    labels, count = ndimage.label(light)
    assert count == 1  # every corridor is reachable
    (sx, sy), (gx, gy) = bench.border_runs(light)
    assert sy == 0.5 and gx == bench.MAZE_SIZE - 0.5
    assert light[int(sy), int(sx)] and light[int(gy), int(gx)]
    # A perfect maze of n cells has n - 1 openings: cells plus openings, in corridor squares.
    cells = bench.MAZE_CELLS ** 2
    squares = light[bench.BORDER:-bench.BORDER, bench.BORDER:-bench.BORDER].sum() / bench.CORRIDOR ** 2
    assert squares == pytest.approx(cells + cells - 1, abs=1.5)


@pytest.mark.parametrize("magic", ["P6", "P3"])
def test_read_ppm_reads_what_was_written(bench, tmp_path, magic):
    light = bench.generated_maze(3)[:40, :30]
    rgb = np.where(light[..., None], 255, 0).astype(np.uint8).repeat(3, axis=2)
    rgb[0, 0] = (255, 255, 100)  # one channel dark: a dark pixel for the demo's test
    header = f"{magic}\n# a comment\n{light.shape[1]} {light.shape[0]}\n255\n".encode()
    body = rgb.tobytes() if magic == "P6" else " ".join(map(str, rgb.reshape(-1))).encode()
    path = tmp_path / "maze.ppm"
    path.write_bytes(header + body)
    expected = light.copy()
    expected[0, 0] = False
    assert np.array_equal(bench.read_ppm(path), expected)


def test_while_nothing_is_carved_a_shrink_run_repeats_the_uniform_run(bench):
    """Depth 8 over the 450-pixel maze: a pixel holds no voxel, so nothing is ever removed, and
    the drop-in sampler must then hand out OMPL's own draws: the same search, check for check."""
    problem = bench.maze_problem(bench.generated_maze(0), "maze")
    uniform = bench.run_once(problem, "RRTConnect", "uniform", 2, 20.0, 8, False)
    shrink = bench.run_once(problem, "RRTConnect", "shrink", 2, 20.0, 8, False)
    assert uniform["solved"] and shrink["solved"] and shrink["carves"] > 0 and shrink["free_fraction"] == 1.0
    assert shrink["checks"] == uniform["checks"] and shrink["path_length"] == uniform["path_length"]


@pytest.mark.parametrize("which", ["maze", "optimal"])
def test_the_oracle_hands_out_valid_states_only_uniformly_over_them(bench, which):
    """The ceiling sampler: every state it writes passes the problem's own checker, and its
    draws spread over the valid states as uniform ones do (chi-square over a coarse grid)."""
    from scipy import stats

    from shrink_sampler.ompl_adapter import ob

    problem = bench.maze_problem(bench.generated_maze(0), "maze") if which == "maze" else bench.optimal_problem()
    space = problem.make_space()
    space.setup()
    rng = np.random.default_rng(5)
    oracle = bench.OracleSampler(space, problem.valid_points, rng, problem.valid_points(rng, 100).tolist())
    checker = problem.make_checker(None, {"checks": 0})
    state = ob.State(space)
    drawn = []
    for _ in range(3000):  # past the 100 pre-drawn points: refilled from the rng
        oracle.sampleUniform(state())
        assert checker(state())
        drawn.append((state()[0], state()[1]))
    drawn = np.array(drawn)
    # Reference: plain uniform draws over the space, kept where the checker accepts them.
    high = np.array([space.getBounds().high[0], space.getBounds().high[1]])
    reference = rng.uniform(0.0, 1.0, size=(60_000, 2)) * high
    state_ok = []
    for x, y in reference:
        state()[0], state()[1] = float(x), float(y)
        state_ok.append(checker(state()))
    reference = reference[np.array(state_ok)]
    edges = [np.linspace(0.0, high[a], 5) for a in range(2)]
    observed = np.histogram2d(drawn[:, 0], drawn[:, 1], bins=edges)[0].reshape(-1)
    expected = np.histogram2d(reference[:, 0], reference[:, 1], bins=edges)[0].reshape(-1)
    keep = expected > 0
    expected = expected[keep] / expected[keep].sum() * observed[keep].sum()
    assert observed[~keep].sum() == 0
    assert stats.chisquare(observed[keep], expected).pvalue > 1e-3


def test_the_crossing_sampler_repeats_the_uniform_search(bench):
    """The floor: uniform's own draws through a Python sampleUniform, so the same checks and path."""
    problem = bench.optimal_problem()
    for planner in ("RRT", "RRTConnect"):
        uniform = bench.run_once(problem, planner, "uniform", 3, 20.0, 8, False)
        crossing = bench.run_once(problem, planner, "crossing", 3, 20.0, 8, False)
        assert uniform["solved"] and crossing["solved"]
        assert crossing["checks"] == uniform["checks"] and crossing["path_length"] == uniform["path_length"]


def test_call_costs_measure_every_part_of_the_recipe(bench):
    rows = dict(bench.call_costs(repeats=1))
    assert len(rows) == 10 and all(np.isfinite(v) and v > 0 for v in rows.values())
    assert any(name.startswith("sampleUniform: ShrinkingSampler, one box carved") for name in rows)
