"""Tests of the world generator: data model, JSON, reachability, clearance, no slivers."""

from __future__ import annotations

import ast
import dataclasses
import hashlib
import json
import math
import os
import pathlib
import re
import subprocess
import sys
from collections import deque
from collections.abc import Callable

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

import shrink_sampler.world as world_package
from shrink_sampler.robot.model import BASE_HEIGHT, BASE_RADIUS
from shrink_sampler.world import Box, Gate, World, WorldOptions, base_obstacle_boxes, generate_world

SEEDS = range(50)
GRID_RESOLUTION = 0.025

# sha256 of World.to_json() for worlds made by the generator before it took a WorldOptions
# (commit e6035a0, where every option was a keyword argument of generate_world): refactoring
# the generator must not change one byte of a world, or saved trees and results stop matching.
REFERENCE_WORLD_SHA256 = [
    (0, {}, "99fda0b1570c3c11cc4f31b66ab796f5df7aa59f4b0987da5265f6c7a193693c"),
    (1, {}, "4963f97d860a6ba064429ddb4bda75d028970bfb25c29c47a837d56ebae34388"),
    (2, {}, "61dcbf2632b89f7988974722af79308a5f2a42ccf87fd6e1dcb6491e66287041"),
    (3, {}, "71e1e914a3808a76d6dbb0bd95392aaae9a97431bfa811f6a9e14da073542973"),
    (7, {}, "48b01edbed4f6896e3b4567ef3519fe8320248ebcaeddb4bb849f912b61c2eea"),
    (41, {}, "e8193f1dbe6112fdaa3517f9ee28c59be4cf2811419caaad9986e8bad48ac371"),
    (42, {}, "8811f1a0fee2313223a96f4b60b563dab3644bc7e6eb1643baed350017f1c97d"),
    (123, {}, "b07f5582c5b7a61fa4b4d51ba65737f9ec06b177dd8f8d72f77e501d6d6d9e43"),
    (5, {"rooms": 4, "clearance": 0.7}, "54094fe03ca100c27927bedb821549cef83cdffff5eec12203de5a0d0fc2e85b"),
    (3, {"rooms": 2, "width": 3.0, "length": 2.0}, "ba9c1850d32a117972f077ad6423168134c53ea2077defcdca3f070221375a7c"),
    (11, {"rooms": 9, "width": 12.0, "length": 8.0},
     "9d49b92810fc7f142d4bd868dc7fc23646f2c178605ee473728cca77a16743bd"),
    (
        9,
        {"rooms": 3, "wall_height": 2.5, "wall_thickness": 0.15, "gate_min_width": 0.7,
         "lintel_height_range": (1.0, 1.5), "passage_clearance": 0.08, "check_resolution": 0.03},
        "4f5615f4a1a8e9bbfddf94437477d877a77183058bb4b47b93f6509ed7792e39",
    ),
]


@pytest.fixture(scope="module")
def worlds() -> dict[int, World]:
    return {seed: generate_world(seed) for seed in SEEDS}


# ---- independent geometry (deliberately not the module's own helpers) -----------------------


def footprint_distance(points: np.ndarray, box: Box) -> np.ndarray:
    """Euclidean distance (0 inside) from points (..., 2) to a box's rotated footprint."""
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    d = points - np.array(box.center[:2])
    u = np.abs(d[..., 0] * c + d[..., 1] * s) - box.size[0] / 2
    v = np.abs(-d[..., 0] * s + d[..., 1] * c) - box.size[1] / 2
    return np.hypot(np.maximum(u, 0), np.maximum(v, 0))


CellOf = Callable[[tuple[float, float]], tuple[int, int]]


def free_grid(world: World, boxes, inflation: float) -> tuple[np.ndarray, CellOf]:
    """Cells (ny, nx) whose centre is farther than `inflation` from every box footprint."""
    xmin, xmax, ymin, ymax = world.bounds
    xs = np.arange(xmin + GRID_RESOLUTION / 2, xmax, GRID_RESOLUTION)
    ys = np.arange(ymin + GRID_RESOLUTION / 2, ymax, GRID_RESOLUTION)
    gx, gy = np.meshgrid(xs, ys)
    points = np.stack([gx, gy], axis=-1)
    free = np.ones(gx.shape, dtype=bool)
    for box in boxes:
        # Only cells within the box's bounding circle (+ inflation) can be blocked by it.
        reach = math.hypot(box.size[0], box.size[1]) / 2 + inflation + GRID_RESOLUTION
        columns = np.abs(xs - box.center[0]) <= reach
        rows = np.abs(ys - box.center[1]) <= reach
        window = np.ix_(rows, columns)
        free[window] &= footprint_distance(points[window], box) > inflation

    def cell_of(xy) -> tuple[int, int]:
        return int((xy[1] - ymin) / GRID_RESOLUTION), int((xy[0] - xmin) / GRID_RESOLUTION)

    return free, cell_of


def reachable_rooms(world: World, start: int = 0) -> set[int]:
    neighbours = {room: set() for room in range(world.room_count)}
    for a, b in world.adjacency:
        neighbours[a].add(b)
        neighbours[b].add(a)
    seen, queue = {start}, deque([start])
    while queue:
        for other in neighbours[queue.popleft()]:
            if other not in seen:
                seen.add(other)
                queue.append(other)
    return seen


def wall_segment(box: Box) -> np.ndarray:
    """Centreline ends of a wall box, shape (2, 2)."""
    direction = np.array([math.cos(box.yaw), math.sin(box.yaw)])
    centre = np.array(box.center[:2])
    return np.stack([centre - box.size[0] / 2 * direction, centre + box.size[0] / 2 * direction])


# ---- data model and JSON ----------------------------------------------------------------------


def test_default_world_has_the_documented_shape(worlds):
    world = worlds[41]
    assert world.bounds == (-5.0, 5.0, -3.0, 3.0)
    assert world.room_count == 6
    assert world.room_points_array().shape == (6, 2)
    assert (world.wall_height, world.wall_thickness) == (2.0, 0.1)
    centers, sizes, yaws = world.box_arrays()
    assert centers.shape == sizes.shape == (len(world.boxes), 3) and yaws.shape == (len(world.boxes),)
    assert world.box_arrays("lintel")[0].shape == (len(world.gates), 3)
    assert set(world.neighbours()) == set(range(6))


def test_json_round_trip_is_exact(worlds, tmp_path):
    for world in worlds.values():
        assert World.from_json(world.to_json()) == world
        assert World.from_json(world.to_json(indent=2)) == world
        assert World.from_dict(json.loads(json.dumps(world.to_dict()))) == world
    path = worlds[3].save(tmp_path / "world.json")
    assert World.load(path) == worlds[3]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["world.json"]  # no temp file left


def test_save_replaces_an_existing_file(worlds, tmp_path):
    path = tmp_path / "world.json"
    worlds[1].save(path)
    worlds[2].save(path)
    assert World.load(path) == worlds[2]


def test_dataclasses_are_frozen_and_coerce_arrays_to_tuples(worlds):
    box = Box(center=np.array([1.0, 2.0, 1.0]), size=[0.5, 0.1, 2.0], yaw=np.float64(0.3), kind="wall")
    assert box == Box((1.0, 2.0, 1.0), (0.5, 0.1, 2.0), 0.3, "wall")
    assert isinstance(box.center, tuple) and hash(box) == hash(Box((1.0, 2.0, 1.0), (0.5, 0.1, 2.0), 0.3, "wall"))
    gate = Gate(rooms=(4, 1), center=np.array([0.0, 0.0]), width=0.7, lintel_height=1.2, yaw=0.0)
    assert gate.rooms == (1, 4)
    with pytest.raises(dataclasses.FrozenInstanceError):
        worlds[0].width = 3.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        box.kind = "lintel"  # type: ignore[misc]


def _mutated(world: World, change) -> dict:
    data = json.loads(world.to_json())
    change(data)
    return data


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (lambda d: d.pop("gates"), "gates"),
        (lambda d: d.update(extra=1), "extra"),
        (lambda d: d.update(format="something else"), "format"),
        (lambda d: d.update(version=99), "version"),
        (lambda d: d.update(seed=1.5), "seed"),
        (lambda d: d.update(width=float("nan")), "width"),
        (lambda d: d.update(length=-6.0), "length"),
        (lambda d: d.update(wall_height="2"), "wall_height"),
        (lambda d: d.update(room_points=[[0.0, 0.0, 0.0]]), "room_points[0]"),
        (lambda d: d.update(room_points=[[99.0, 0.0], [0.0, 0.0]]), "room_points[0]"),
        (lambda d: d["boxes"][3].update(size=[1.0, -0.1, 2.0]), "boxes[3].size"),
        (lambda d: d["boxes"][2].update(kind="door"), "boxes[2].kind"),
        (lambda d: d["boxes"][0].pop("yaw"), "boxes[0]"),
        (lambda d: d["boxes"][1].update(center=[0.0, float("inf"), 1.0]), "boxes[1].center"),
        (lambda d: d["gates"][0].update(rooms=[0, 0]), "gates[0].rooms"),
        (lambda d: d["gates"][0].update(rooms=[0, 17]), "gates[0].rooms"),
        (lambda d: d["gates"][1].update(width=0.0), "gates[1].width"),
        (lambda d: d["gates"][1].update(lintel_height=None), "gates[1].lintel_height"),
        (lambda d: d.update(boxes={}), "boxes"),
    ],
)
def test_from_dict_names_the_bad_field(worlds, change, field):
    with pytest.raises(ValueError, match=re.escape(field)):
        World.from_dict(_mutated(worlds[0], change))


def test_load_of_malformed_files_raises_value_error(worlds, tmp_path):
    cases = {
        "truncated.json": worlds[0].to_json()[:-20].encode(),
        "not_utf8.json": b"\xff\xfe\x00garbage",
        "list.json": b"[1, 2, 3]",
        "bad_field.json": json.dumps(_mutated(worlds[0], lambda d: d.update(width=0))).encode(),
        "empty.json": b"",
    }
    for name, payload in cases.items():
        path = tmp_path / name
        path.write_bytes(payload)
        with pytest.raises(ValueError, match=name):
            World.load(path)
    with pytest.raises(FileNotFoundError):
        World.load(tmp_path / "missing.json")


@pytest.mark.parametrize(("seed", "options", "digest"), REFERENCE_WORLD_SHA256)
def test_worlds_are_byte_identical_to_the_reference_generator(seed, options, digest):
    world = generate_world(seed, WorldOptions(**options))
    assert world.signature() == digest  # the geometry JSON (without the default ids)


def test_same_seed_same_world_and_different_seeds_differ(worlds):
    assert generate_world(41) == worlds[41]
    assert generate_world(41).signature() == worlds[41].signature()
    signatures = {world.signature() for world in worlds.values()}
    assert len(signatures) == len(worlds)
    room_points = {world.room_points for world in worlds.values()}
    assert len(room_points) == len(worlds)


def test_signature_is_sha256_of_canonical_json_and_stable_across_processes(worlds):
    signature = worlds[7].signature()
    # The geometry is hashed: the JSON without the (default) ids of boxes and gates.
    geometry = worlds[7].to_dict()
    for entry in geometry["boxes"] + geometry["gates"]:
        del entry["id"]
    canonical = json.dumps(geometry, sort_keys=True, separators=(",", ":"), allow_nan=False)
    assert signature == hashlib.sha256(canonical.encode("utf-8")).hexdigest()
    assert re.fullmatch(r"[0-9a-f]{64}", signature)
    assert dataclasses.replace(worlds[7], wall_height=worlds[7].wall_height + 1e-9).signature() != signature
    code = "from shrink_sampler.world import generate_world; print(generate_world(7).signature())"
    environment = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p), PYTHONHASHSEED="123")
    output = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, env=environment
    )
    assert output.stdout.strip() == signature
    assert World.from_json(worlds[7].to_json(indent=3)).signature() == signature


# ---- geometry ---------------------------------------------------------------------------------


def test_walls_and_perimeter_are_as_specified(worlds):
    for world in worlds.values():
        xmin, xmax, ymin, ymax = world.bounds
        perimeter = world.boxes_of_kind("perimeter")
        assert len(perimeter) == 4
        for box in perimeter:
            # Centred on the border: the centre line of each perimeter wall is a border line.
            on_vertical = math.isclose(abs(box.center[0]), xmax) and box.size[0] == world.wall_thickness
            on_horizontal = math.isclose(abs(box.center[1]), ymax) and box.size[1] == world.wall_thickness
            assert on_vertical or on_horizontal
        for box in world.boxes_of_kind("wall", "perimeter"):
            assert box.z_min == 0.0 and box.z_max == 2.0
        for box in world.boxes_of_kind("wall"):
            assert box.size[1] == 0.1
            ends = wall_segment(box)
            assert np.all(ends[:, 0] >= xmin - 1e-12) and np.all(ends[:, 0] <= xmax + 1e-12)
            assert np.all(ends[:, 1] >= ymin - 1e-12) and np.all(ends[:, 1] <= ymax + 1e-12)


def test_no_wall_slivers_and_no_interior_wall_on_the_border(worlds):
    for world in worlds.values():
        xmin, xmax, ymin, ymax = world.bounds
        for box in world.boxes_of_kind("wall"):
            assert box.size[0] >= 0.05, f"seed {world.seed}: {box.size[0] * 1000:.1f} mm wall piece"
            ends = wall_segment(box)
            for limit, axis in ((xmin, 0), (xmax, 0), (ymin, 1), (ymax, 1)):
                assert not np.all(np.abs(ends[:, axis] - limit) < 0.01), f"seed {world.seed}: wall on border"


def test_gates_follow_the_reference_rules(worlds):
    for world in worlds.values():
        walls = world.boxes_of_kind("wall")
        lintels = world.boxes_of_kind("lintel")
        assert len(lintels) == len(world.gates)
        for gate in world.gates:
            assert 0.6 <= gate.width and 0.9 <= gate.lintel_height <= 1.75
            ends = gate.endpoints()
            # The two wall pieces either side of the gate: collinear, touching its ends.
            pieces = []
            for end in ends:
                touching = [
                    box for box in walls
                    if math.isclose(math.sin(box.yaw - gate.yaw), 0.0, abs_tol=1e-9)
                    and np.min(np.hypot(*(wall_segment(box) - end).T)) < 1e-9
                ]
                assert len(touching) == 1
                pieces.append(touching[0])
            assert all(piece.size[0] >= 0.1 - 1e-9 for piece in pieces)  # >= 0.1 m from the ends
            edge_length = pieces[0].size[0] + pieces[1].size[0] + gate.width
            assert gate.width <= 0.8 * (edge_length - 0.2) + 1e-9
            lintel = [box for box in lintels if np.allclose(box.center[:2], gate.center, atol=1e-9)]
            assert len(lintel) == 1
            assert math.isclose(lintel[0].z_min, gate.lintel_height) and math.isclose(lintel[0].z_max, 2.0)
            assert math.isclose(lintel[0].size[0], gate.width)
            # The gate lies on the bisector of its two rooms' points.
            a, b = world.room_points_array()[list(gate.rooms)]
            assert math.isclose(np.hypot(*(gate.center - a)), np.hypot(*(gate.center - b)), abs_tol=1e-6)


def test_every_room_is_reachable_through_gates(worlds):
    for world in worlds.values():
        assert reachable_rooms(world) == set(range(world.room_count)), f"seed {world.seed}"


def test_base_can_drive_from_every_room_point_to_every_other(worlds):
    # Cell centres at least base radius + half a cell from every wall make every 4-connected
    # step collision-free for the base disc: a conservative flood fill.
    for world in worlds.values():
        free, cell_of = free_grid(world, base_obstacle_boxes(world), BASE_RADIUS + GRID_RESOLUTION / 2)
        labels, _ = ndimage.label(free)
        seed_labels = {int(labels[cell_of(point)]) for point in world.room_points}
        assert 0 not in seed_labels and len(seed_labels) == 1, f"seed {world.seed}: {seed_labels}"


def test_rooms_are_sealed_except_through_gates(worlds):
    # Closing every gate (its lintel down to the floor) must separate every room from the others,
    # so the reachability above really comes from the gates, not from leaks at wall junctions.
    for world in list(worlds.values())[:20]:
        closed = [
            dataclasses.replace(box, center=(box.center[0], box.center[1], 1.0), size=(box.size[0], box.size[1], 2.0))
            if box.kind == "lintel" else box
            for box in world.boxes
        ]
        free, cell_of = free_grid(world, closed, 0.0)
        labels, _ = ndimage.label(free)
        seed_labels = [int(labels[cell_of(point)]) for point in world.room_points]
        assert len(set(seed_labels)) == world.room_count and 0 not in seed_labels


def test_each_gate_joins_its_two_rooms_for_the_base(worlds):
    for world in list(worlds.values())[:20]:
        free, cell_of = free_grid(world, base_obstacle_boxes(world), BASE_RADIUS + GRID_RESOLUTION / 2)
        xmin, _, ymin, _ = world.bounds
        ny, nx = free.shape
        gx, gy = np.meshgrid(xmin + (np.arange(nx) + 0.5) * GRID_RESOLUTION,
                             ymin + (np.arange(ny) + 0.5) * GRID_RESOLUTION)
        room = world.room_of(np.stack([gx.ravel(), gy.ravel()], axis=1)).reshape(free.shape)
        for gate in world.gates:
            a, b = gate.rooms
            labels, _ = ndimage.label(free & ((room == a) | (room == b)))
            points = world.room_points
            assert labels[cell_of(points[a])] == labels[cell_of(points[b])] != 0


def test_room_points_keep_clear_of_every_wall_face(worlds):
    for world in worlds.values():
        points = world.room_points_array()
        for box in world.boxes:
            assert np.all(footprint_distance(points, box) >= 0.4 - 1e-9), f"seed {world.seed}"


def test_clearance_option_is_honoured():
    world = generate_world(5, WorldOptions(rooms=4, clearance=0.7))
    points = world.room_points_array()
    assert min(float(footprint_distance(points, box).min()) for box in world.boxes) >= 0.7 - 1e-9


def test_base_obstacle_boxes_are_walls_and_perimeter_only(worlds):
    world = worlds[41]
    obstacles = base_obstacle_boxes(world)
    assert set(obstacles) == set(world.boxes_of_kind("wall", "perimeter"))
    assert set(obstacles) == {box for box in world.boxes if box.z_min < BASE_HEIGHT}
    assert not any(box.kind == "lintel" for box in obstacles)
    tall = base_obstacle_boxes(world, base_height=1.8)
    assert set(tall) == set(world.boxes)
    with pytest.raises(ValueError, match="base_height"):
        base_obstacle_boxes(world, base_height=0.0)


def test_other_sizes_and_room_counts_work():
    for rooms, width, length in ((2, 2.0, 2.0), (3, 4.0, 3.0), (15, 10.0, 6.0)):
        world = generate_world(11, WorldOptions(rooms=rooms, width=width, length=length))
        assert world.room_count == rooms and world.bounds == (-width / 2, width / 2, -length / 2, length / 2)
        assert reachable_rooms(world) == set(range(rooms))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**63 - 1), rooms=st.integers(2, 9))
def test_any_seed_gives_a_connected_round_tripping_world(seed, rooms):
    world = generate_world(seed, WorldOptions(rooms=rooms))
    assert World.from_json(world.to_json()) == world
    assert reachable_rooms(world) == set(range(rooms))
    assert all(box.size[0] >= 0.05 for box in world.boxes_of_kind("wall"))


# ---- bad input --------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"rooms": 1}, "rooms"),
        ({"rooms": 0}, "rooms"),
        ({"rooms": 2.0}, "rooms"),
        ({"width": 0.0}, "width"),
        ({"width": -10.0}, "width"),
        ({"length": 0.0}, "length"),
        ({"width": float("nan")}, "width"),
        ({"length": float("inf")}, "length"),
        ({"seed": 1.5}, "seed"),
        ({"seed": "7"}, "seed"),
        ({"seed": True}, "seed"),
        ({"seed": -1}, "seed"),
        ({"seed": None}, "seed"),
        ({"rooms": 40, "width": 2.0, "length": 2.0}, "too small for 40 rooms"),
        ({"width": 0.5}, "too small"),
        ({"clearance": 0.1}, "clearance"),
        ({"lintel_height_range": (0.3, 1.0)}, "lintel_height_range"),
        ({"lintel_height_range": (1.7, 1.2)}, "lintel_height_range"),
        ({"lintel_height_range": (1.0, 2.0)}, "lintel_height_range"),
        ({"gate_min_width": 0.4}, "gate_min_width"),
        ({"max_attempts": 0}, "max_attempts"),
        ({"wall_thickness": float("nan")}, "wall_thickness"),
    ],
)
def test_bad_input_raises_value_error_naming_it(arguments, message):
    options = dict(arguments)
    seed = options.pop("seed", 0)
    with pytest.raises(ValueError, match=message):
        generate_world(seed, WorldOptions(**options))


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"gate_width_fraction": 1.5}, "gate_width_fraction"),
        ({"gate_end_margin": 0.0}, "gate_end_margin"),
        ({"passage_clearance": -0.01}, "passage_clearance"),
        ({"min_wall_length": float("inf")}, "min_wall_length"),
        ({"check_resolution": 0.0}, "check_resolution"),
        ({"max_attempts": 2.5}, "max_attempts"),
        ({"wall_height": True}, "wall_height"),
        ({"lintel_height_range": (1.0,)}, "lintel_height_range"),
        ({"lintel_height_range": "1.0"}, "lintel_height_range"),
    ],
)
def test_world_options_name_the_bad_field(arguments, message):
    with pytest.raises(ValueError, match=message):
        WorldOptions(**arguments)


def test_world_options_are_frozen_canonical_and_keyword_only():
    options = WorldOptions(rooms=np.int64(3), width=8, lintel_height_range=np.array([1.0, 1.5]))
    assert (options.rooms, options.width, options.lintel_height_range) == (3, 8.0, (1.0, 1.5))
    assert type(options.rooms) is int and type(options.width) is float
    assert options == WorldOptions(rooms=3, width=8.0, lintel_height_range=(1.0, 1.5))
    assert hash(options) == hash(WorldOptions(rooms=3, width=8.0, lintel_height_range=(1.0, 1.5)))
    with pytest.raises(dataclasses.FrozenInstanceError):
        options.rooms = 4  # type: ignore[misc]
    with pytest.raises(TypeError):
        WorldOptions(3)  # type: ignore[misc]
    assert generate_world(41, WorldOptions()) == generate_world(41)


def test_generate_world_refuses_options_that_are_not_world_options():
    with pytest.raises(ValueError, match="options must be a WorldOptions"):
        generate_world(0, {"rooms": 3})  # type: ignore[arg-type]


def test_crowded_floor_gives_up_after_bounded_attempts():
    # Passes the area and random-packing bounds (42 % cover), but forty points 0.9 m apart are
    # not placed at random on 10 x 6 m.
    with pytest.raises(ValueError, match="too small for 40 rooms.*3 attempts"):
        generate_world(0, WorldOptions(rooms=40, width=10.0, length=6.0, max_attempts=3))
    # Twelve such points in a 3 m square would cover 85 %: refused before any draw.
    with pytest.raises(ValueError, match="too small for 12 rooms.*jam before 54.7%"):
        generate_world(0, WorldOptions(rooms=12, width=3.0, length=3.0, max_attempts=3))


def test_numpy_integer_seed_is_accepted(worlds):
    assert generate_world(np.int64(41)) == worlds[41]


def test_world_modules_import_no_simulator_planner_or_plotting():
    modules = sorted(pathlib.Path(world_package.__file__).parent.glob("*.py"))
    assert {module.name for module in modules} >= {"__init__.py", "model.py", "voronoi_rooms.py"}
    for module in modules:
        imported = set()
        for node in ast.walk(ast.parse(module.read_text())):
            if isinstance(node, ast.Import):
                imported |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module:
                imported.add(node.module.split(".")[0])
        assert not imported & {"ompl", "pybullet", "matplotlib"}, module.name


# ---- limits: memory, and boxes and gates on the floor ------------------------------------------


@pytest.mark.parametrize(("rooms", "width", "length", "resolution"),
                         [(6, 10.0, 6.0, 0.02), (6, 24.0, 16.0, 0.02), (3, 20.0, 5.0, 0.05)])
def test_generator_memory_estimate_bounds_what_it_takes(rooms, width, length, resolution):
    import tracemalloc

    options = WorldOptions(rooms=rooms, width=width, length=length, check_resolution=resolution)
    tracemalloc.start()
    try:
        generate_world(1, options)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= options.generator_bytes <= 1.5 * peak


def test_a_floor_beyond_the_memory_limit_is_refused_with_the_estimate():
    from shrink_sampler.world.voronoi_rooms import GATE_CHECK_BYTES_PER_CELL, MEMORY_LIMIT_BYTES

    assert MEMORY_LIMIT_BYTES == 2 * 2**30
    cells = 10_000 * 10_000  # 200 m at 0.02 m
    gib = cells * GATE_CHECK_BYTES_PER_CELL / 2**30
    with pytest.raises(ValueError, match=rf"200 x 200 m floor needs about {gib:.1f}"
                                         r" GiB .* 10,000 x 10,000 cells.* limit of 2 GiB"):
        WorldOptions(width=200.0, length=200.0)
    with pytest.raises(ValueError, match="GiB"):
        WorldOptions(length=1e6)
    # The same floor with cells 8 times the area stays under the limit.
    assert WorldOptions(width=200.0, length=200.0, check_resolution=0.06).generator_bytes <= MEMORY_LIMIT_BYTES


def _moved(world: World, kind: str, index: int, **change) -> dict:
    data = world.to_dict()
    data[kind][index].update(change)
    return data


@pytest.mark.parametrize(("kind", "change", "message"), [
    ("boxes", {"center": [500.0, 0.0, 1.0]},
     r"boxes\[7\] \(wall centred at \[500.0, 0.0\]\) reaches outside the 10 x 6 m"),
    ("boxes", {"center": [0.0, -3.2, 1.0]}, r"boxes\[7\] .* reaches outside"),
    ("boxes", {"size": [30.0, 0.1, 2.0]}, r"boxes\[7\] .* reaches outside"),
    ("gates", {"center": [0.0, 30.0]}, r"gates\[0\] .* reaches outside the 10 x 6 m floor"),
    ("gates", {"width": 40.0}, r"gates\[0\] .* reaches outside"),
])
def test_boxes_and_gates_outside_the_floor_are_refused(worlds, kind, change, message):
    world = worlds[41]
    assert world.boxes[7].kind == "wall"
    with pytest.raises(ValueError, match=message):
        World.from_dict(_moved(world, kind, 0 if kind == "gates" else 7, **change))


def test_perimeter_walls_may_reach_half_a_thickness_beyond_the_border(worlds):
    world = worlds[41]
    perimeter = world.boxes_of_kind("perimeter")
    corners = np.concatenate([box.footprint_corners() for box in perimeter])
    half = 0.5 * world.wall_thickness
    assert np.isclose(np.abs(corners[:, 0]).max(), 0.5 * world.width + half)
    assert np.isclose(np.abs(corners[:, 1]).max(), 0.5 * world.length + half)
    # A hair more than half a thickness beyond is refused.
    index = world.boxes.index(perimeter[0])
    y = world.boxes[index].center[1]
    with pytest.raises(ValueError, match="reaches outside"):
        World.from_dict(_moved(world, "boxes", index, center=[0.0, y + 1e-3 * np.sign(y), 1.0]))
