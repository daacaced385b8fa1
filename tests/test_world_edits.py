"""World edits: stable ids, remove / add / move boxes and gates, signatures, changes files."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.world import Box, World, WorldOptions, generate_world
from shrink_sampler.world.changes import Changes, load_changes
from shrink_sampler.world.edits import AddBox, AddGate, MoveObstacle, RemoveObstacle, edited_signature, world_difference


@pytest.fixture(scope="module")
def world() -> World:
    return generate_world(41)


def solid_at(world: World, points: np.ndarray) -> np.ndarray:
    """Reference occupancy: which 3-D points (n, 3) lie strictly inside some box."""
    inside = np.zeros(len(points), dtype=bool)
    for box in world.boxes:
        flat = box.footprint_distance(points[:, :2]) < -1e-7
        inside |= flat & (points[:, 2] > box.z_min + 1e-7) & (points[:, 2] < box.z_max - 1e-7)
    return inside


def wall_plane_points(gate, world: World, rng: np.random.Generator, n: int = 4000) -> tuple[np.ndarray, np.ndarray]:
    """Points on the centreline plane of the gate's wall, within 1.5 gate widths of its centre; and
    their coordinate along the wall (0 at the gate's centre)."""
    direction = np.array([math.cos(gate.yaw), math.sin(gate.yaw)])
    along = rng.uniform(-1.5 * gate.width, 1.5 * gate.width, n)
    z = rng.uniform(0.0, world.wall_height, n)
    xy = np.array(gate.center) + along[:, None] * direction
    return np.column_stack([xy, z]), along


def test_generated_worlds_name_boxes_by_kind_and_ordinal(world):
    assert len(set(world.box_ids + world.gate_ids)) == len(world.boxes) + len(world.gates)
    for kind in ("wall", "lintel", "perimeter"):
        ids = [i for i, box in zip(world.box_ids, world.boxes) if box.kind == kind]
        assert ids == [f"{kind}-{k}" for k in range(len(ids))]
    assert world.gate_ids == tuple(f"gate-{k}" for k in range(len(world.gates)))
    assert world.box_by_id("wall-3") == world.boxes[world.box_index("wall-3")]
    with pytest.raises(KeyError, match="wall-999"):
        world.box_index("wall-999")


def test_json_shows_ids_and_unedited_signatures_hash_the_geometry_only(world, tmp_path):
    data = world.to_dict()
    assert [entry["id"] for entry in data["boxes"]] == list(world.box_ids)
    assert [entry["id"] for entry in data["gates"]] == list(world.gate_ids)
    for entry in data["boxes"] + data["gates"]:
        del entry["id"]
    expected = hashlib.sha256(json.dumps(data, sort_keys=True, separators=(",", ":")).encode()).hexdigest()
    assert world.signature() == expected
    # A file without ids (written before ids existed) loads with the default ids.
    assert World.from_dict(data) == world
    path = world.save(tmp_path / "w.json")
    assert '"id": "wall-0"' in path.read_text()
    assert World.load(path) == world
    data["boxes"][0]["id"] = "x"
    with pytest.raises(ValueError, match=r"boxes\[1\] has no id"):
        World.from_dict(data)


def test_removing_a_box_and_closing_and_reopening_a_gate(world):
    removed = world.with_edits(RemoveObstacle("wall-3"))
    assert "wall-3" not in removed.box_ids and len(removed.boxes) == len(world.boxes) - 1
    gate = world.gates[1]
    closed = world.with_edits([RemoveObstacle("gate-1")])
    assert "gate-1" not in closed.gate_ids and "gate-1-door" in closed.box_ids
    rng = np.random.default_rng(0)
    points, along = wall_plane_points(gate, world, rng)
    opening = (np.abs(along) < 0.5 * gate.width - 1e-3) & (points[:, 2] < gate.lintel_height - 1e-3)
    assert not solid_at(world, points[opening]).any()
    assert solid_at(closed, points[opening]).all()
    reopened = closed.with_edits(AddGate(gate, "gate-1"))
    assert sorted(zip(reopened.box_ids, reopened.boxes)) == sorted(zip(world.box_ids, world.boxes))
    assert sorted(zip(reopened.gate_ids, reopened.gates)) == sorted(zip(world.gate_ids, world.gates))
    assert np.array_equal(solid_at(reopened, points), solid_at(world, points))


def test_a_gate_cut_into_a_wall_opens_exactly_the_opening(world):
    wall_id = max((i for i in world.box_ids if i.startswith("wall-")), key=lambda i: world.box_by_id(i).size[0])
    wall = world.box_by_id(wall_id)
    assert wall.size[0] > 1.4
    centre = np.array(wall.center[:2])
    gate_cls = type(world.gates[0])
    gate = gate_cls(rooms=world.gates[0].rooms, center=centre, width=0.8, lintel_height=1.2, yaw=wall.yaw)
    cut = world.with_edits(AddGate(gate))
    assert cut.gate_ids[-1] == "gate-7" and {f"{wall_id}-a", f"{wall_id}-b", "gate-7-lintel"} <= set(cut.box_ids)
    points, along = wall_plane_points(gate, world, np.random.default_rng(1))
    on_wall = np.abs(along) < 0.5 * wall.size[0] - 1e-3
    points, along = points[on_wall], along[on_wall]
    opening = (np.abs(along) < 0.4) & (points[:, 2] < 1.2)
    assert solid_at(world, points).all()
    solid = solid_at(cut, points)
    margin = (np.abs(np.abs(along) - 0.4) < 1e-6) | (np.abs(points[:, 2] - 1.2) < 1e-6)
    assert not solid[opening & ~margin].any()
    assert solid[~opening & ~margin].all()
    with pytest.raises(ConfigurationError, match=r"edits\[0\] \(add gate g\): gate 'g' .* cuts no wall"):
        world.with_edits(AddGate(gate_cls(rooms=(0, 1), center=(0.01, 0.02), width=0.5, lintel_height=1.2,
                                          yaw=0.3), "g"))


def test_moving_a_box_and_a_gate(world):
    moved = world.with_edits(MoveObstacle("wall-2", (0.5, 0.25), yaw=0.7))
    box = moved.box_by_id("wall-2")
    assert box.center[:2] == (0.5, 0.25) and box.yaw == 0.7 and box.size == world.box_by_id("wall-2").size
    assert box.center[2] == world.box_by_id("wall-2").center[2]
    gate = world.gates[2]
    shift = 0.05 * np.array([math.cos(gate.yaw), math.sin(gate.yaw)])
    slid = world.with_edits(MoveObstacle("gate-2", tuple(np.array(gate.center) + shift)))
    new_gate = slid.gates[slid.gate_ids.index("gate-2")]
    assert np.allclose(new_gate.center, np.array(gate.center) + shift) and new_gate.width == gate.width
    points, along = wall_plane_points(new_gate, world, np.random.default_rng(2))
    opening = (np.abs(along) < 0.5 * gate.width - 1e-3) & (points[:, 2] < gate.lintel_height - 1e-3)
    assert not solid_at(slid, points[opening]).any()
    above = (np.abs(along) < 0.5 * gate.width - 1e-3) & (points[:, 2] > gate.lintel_height + 1e-3)
    assert solid_at(slid, points[above]).all()
    difference = world_difference(world, slid)
    assert difference.removed_gates == difference.added_gates == ("gate-2",)
    assert "gate-2-door-a" in difference.added_boxes


def test_bad_edits_name_the_edit_and_what_is_wrong(world):
    with pytest.raises(ConfigurationError, match=r"edits\[1\] \(remove wall-99\): no box or gate has the id 'wall-99'"):
        world.with_edits([RemoveObstacle("wall-3"), RemoveObstacle("wall-99")])
    with pytest.raises(ConfigurationError, match=r"edits\[0\] \(move wall-2\): .*reaches outside the 10 x 6 m floor"):
        world.with_edits(MoveObstacle("wall-2", (50.0, 0.0)))
    crate = Box((0.0, 0.0, 0.3), (0.4, 0.4, 0.6), 0.0, "wall")
    with pytest.raises(ConfigurationError, match=r"edits\[0\] \(add box wall-1\): id 'wall-1' is taken"):
        world.with_edits(AddBox(crate, "wall-1"))
    with pytest.raises(ConfigurationError, match="id must be an id"):
        RemoveObstacle("no spaces")
    with pytest.raises(ConfigurationError, match="center must be 2 or 3 numbers"):
        MoveObstacle("wall-1", (1.0,))
    assert world.with_edits(AddBox(crate)).box_ids[-1] == "box-0"
    assert world.with_edits(()) is world


def test_an_edited_signature_follows_from_the_original_signature_and_the_edits(world):
    crate = Box((0.0, 0.0, 0.3), (0.4, 0.4, 0.6), 0.0, "wall")
    first, second = [RemoveObstacle("wall-3"), AddBox(crate, "crate")], [MoveObstacle("crate", (0.2, 0.1))]
    stepwise = world.with_edits(first).with_edits(second)
    assert stepwise == world.with_edits(first + second)
    assert stepwise.signature() == edited_signature(world.signature(), first + second)
    assert stepwise.original_signature == world.signature()
    assert len({world.signature(), world.with_edits(first).signature(), stepwise.signature()}) == 3
    again = World.from_json(stepwise.to_json())
    assert again == stepwise and again.signature() == stepwise.signature()


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(["remove", "move", "add"]), st.integers(0, 10**6),
                          st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)), min_size=1, max_size=8))
def test_random_edit_sequences_keep_ids_unique_and_round_trip(world, steps):
    current = world
    applied = []
    for action, pick, u, v in steps:
        ids = [i for i, b in zip(current.box_ids, current.boxes) if b.kind != "perimeter"] + list(current.gate_ids)
        target = ids[pick % len(ids)]
        if action == "remove":
            edit = RemoveObstacle(target)
        elif action == "add":
            edit = AddBox(Box((3.0 * u, 2.0 * v, 0.3), (0.3, 0.2, 0.6), u, "wall"))
        elif target in current.gate_ids:
            continue  # a gate moves only along its wall (tested above)
        else:
            edit = MoveObstacle(target, (3.0 * u, 2.0 * v))
        try:
            current = current.with_edits(edit)
        except ConfigurationError as error:
            assert "reaches outside" in str(error)
            continue
        applied.append(edit)
        assert len(set(current.box_ids + current.gate_ids)) == len(current.boxes) + len(current.gates)
    assert current.signature() == edited_signature(world.signature(), applied)
    assert World.from_json(current.to_json()) == current


def test_changes_files_round_trip_and_name_what_is_wrong(world, tmp_path):
    crate = Box((0.0, 0.0, 0.3), (0.4, 0.4, 0.6), 0.0, "wall")
    changes = Changes(((1, (RemoveObstacle("wall-3"),)), (3, (AddBox(crate, "crate"), RemoveObstacle("gate-0")))))
    path = changes.save(tmp_path / "changes.json")
    assert load_changes(path, world) == changes
    assert changes.edits_before(2) == () and changes.edits_through(2) == (RemoveObstacle("wall-3"),)
    assert changes.world_before(world, 0) is world
    after = changes.world_before(world, 5)
    assert "crate" in after.box_ids and "wall-3" not in after.box_ids
    assert changes.signature_before(world.signature(), 5) == after.signature()
    assert changes.signature_before(world.signature(), 0) == world.signature()
    assert changes.stage_of(world.signature(), world.signature()) == 0
    assert changes.stage_of(changes.world_before(world, 2).signature(), world.signature()) == 1
    assert changes.stage_of(after.signature(), world.signature()) == 3
    assert changes.stage_of(generate_world(3).signature(), world.signature()) is None

    def broken(change) -> str:
        data = changes.to_dict()
        change(data)
        (tmp_path / "bad.json").write_text(json.dumps(data))
        return str(tmp_path / "bad.json")

    with pytest.raises(ConfigurationError, match=r"changes\[1\] \(mission 3\): edits\[1\] \(remove gate-9\)"):
        load_changes(broken(lambda d: d["changes"][1]["edits"][1].update(id="gate-9")), world)
    with pytest.raises(ConfigurationError, match=r"changes\[1\]\.mission = 1 must be greater"):
        load_changes(broken(lambda d: d["changes"][1].update(mission=1)))
    with pytest.raises(ConfigurationError, match=r"changes\[0\]\.edits\[0\] \(mission 1\)\.action must be one of"):
        load_changes(broken(lambda d: d["changes"][0]["edits"][0].update(action="paint")))
    with pytest.raises(ConfigurationError, match=r"changes\[1\]\.edits\[0\] \(mission 3\)\.box\.size\.x must be "
                                                 r"positive"):
        load_changes(broken(lambda d: d["changes"][1]["edits"][0]["box"].update(size=[-1, 1, 1])))
    with pytest.raises(ConfigurationError, match=r"changes\[0\]\.mission must be a mission index >= 0"):
        load_changes(broken(lambda d: d["changes"][0].update(mission=-1)))
    with pytest.raises(ConfigurationError, match=r"changes\[0\] has unexpected field\(s\): when"):
        load_changes(broken(lambda d: d["changes"][0].update(when=1)))
    with pytest.raises(FileFormatError, match="format must be"):
        load_changes(broken(lambda d: d.update(format="other")))
    (tmp_path / "junk.json").write_bytes(b"\xff{")
    with pytest.raises(FileFormatError, match="UTF-8 JSON"):
        load_changes(tmp_path / "junk.json")


def test_the_top_down_drawing_labels_boxes_and_gates_by_id(world):
    from shrink_sampler.drawing.world_drawing import draw_world_top_down

    edited = world.with_edits(RemoveObstacle("gate-1"))
    texts = {text.get_text() for text in draw_world_top_down(edited, show_ids=True).texts}
    expected = {i for i, box in zip(edited.box_ids, edited.boxes) if box.kind != "lintel"} | set(edited.gate_ids)
    assert expected <= texts and "gate-1-door" in texts and "gate-1" not in texts
    assert not expected & {text.get_text() for text in draw_world_top_down(edited).texts}
    with pytest.raises(ConfigurationError, match="show_ids must be true or false"):
        draw_world_top_down(edited, show_ids=1)


def _answers(scene, q) -> list:
    return sorted((r.obstacle, r.robot_link, r.footprint) for r in scene.collisions(q))


def test_a_scene_that_follows_the_edits_answers_as_a_scene_built_from_the_edited_world(world):
    from conftest import random_configurations

    from shrink_sampler.collision.bullet_scene import BulletScene

    gate = world.gates[3]
    crate = Box((1.0, -0.5, 0.35), (0.6, 0.4, 0.7), 0.4, "wall")
    wall = world.box_by_id("wall-5")
    edited = world.with_edits([RemoveObstacle("wall-3"), RemoveObstacle("gate-1"), AddBox(crate, "crate"),
                               MoveObstacle("wall-5", (wall.center[0] + 0.3, wall.center[1] - 0.2), yaw=wall.yaw + 0.2),
                               MoveObstacle("gate-3", tuple(np.array(gate.center) + 0.1 * np.array(
                                   [math.cos(gate.yaw), math.sin(gate.yaw)])))])
    rng = np.random.default_rng(5)
    uniform = random_configurations(rng, 1500)
    # Half the configurations stand within a metre of an edited box, where the answers change.
    changed = world_difference(world, edited)
    centres = np.array([(world if i in world.box_ids else edited).box_by_id(i).center[:2]
                        for i in changed.removed_boxes + changed.added_boxes])
    near = random_configurations(rng, 1500)
    near[:, :2] = np.clip(centres[rng.integers(len(centres), size=1500)] + rng.uniform(-1.0, 1.0, (1500, 2)),
                          [-4.9, -2.9], [4.9, 2.9])
    configurations = np.concatenate([uniform, near])
    with BulletScene(world) as followed, BulletScene(edited) as fresh:
        before = [bool(followed.collisions(q)) for q in near[:300]]
        followed.link_clearances(near[0], 0.5)  # builds the clearance body of the old boxes
        wall_body = followed.box_body_ids[world.box_index("wall-5")]
        difference = followed.follow_world(edited)
        assert difference == changed and followed.world is edited
        assert followed.box_body_ids[edited.box_index("wall-5")] == wall_body  # moved, not rebuilt
        for q in configurations:
            assert _answers(followed, q) == _answers(fresh, q)
        for q in configurations[::10]:
            assert np.array_equal(followed.link_clearances(q, 0.5), fresh.link_clearances(q, 0.5))
        after = [bool(followed.collisions(q)) for q in near[:300]]
        disagreements = sum(a != b for a, b in zip(before, after))
        assert disagreements > 10  # the edits change what collides: the comparison is not vacuous
        with pytest.raises(ConfigurationError, match="keeps its floor"):
            followed.follow_world(generate_world(3, WorldOptions(width=8.0)))


def test_certified_clearances_near_an_added_box_are_forgotten_and_the_rest_still_hold(world):
    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.ompl_adapter.bindings import ob
    from shrink_sampler.ompl_adapter.certified_motion_validator import CertifiedMotionValidator
    from shrink_sampler.ompl_adapter.motion_clearances import RoomsClearances
    from shrink_sampler.ompl_adapter.state_space import StateSpaceOptions, array_to_state, make_state_space
    from shrink_sampler.ompl_adapter.validity_checker import PybulletValidityChecker
    from shrink_sampler.robot.model import ARM_REACH, BASE_RADIUS, configuration_bounds

    crate = Box((0.5, 0.5, 0.4), (0.8, 0.6, 0.8), 0.3, "wall")
    edited = world.with_edits(AddBox(crate, "crate"))
    with BulletScene(world) as scene, BulletScene(edited) as fresh:
        space = make_state_space(StateSpaceOptions(bounds=world.bounds))
        si = ob.SpaceInformation(space)
        checker = PybulletValidityChecker(si, scene)
        si.setStateValidityChecker(checker)
        validator = CertifiedMotionValidator(si, RoomsClearances(scene, checker))
        si.setup()
        rng = np.random.default_rng(11)
        low, high = configuration_bounds(world.bounds)
        for _ in range(150):
            a, b = rng.uniform(low, high), rng.uniform(low, high)
            b = a + 0.3 * (b - a)
            s1, s2 = array_to_state(space, a), array_to_state(space, b)  # alive while OMPL reads them
            validator.checkMotion(s1(), s2())
        cached = len(validator._cache)
        # What a planner does at the change: forget what the boxes new in the edited world may shrink.
        from shrink_sampler.planning.world_changes import forget_clearances_near

        assert forget_clearances_near(validator, world, world_difference(world, world)) == 0
        forgotten = forget_clearances_near(validator, edited, world_difference(world, edited))
        assert 0 < forgotten < cached and len(validator._cache) == cached - forgotten
        # Every point of the robot lies within BASE_RADIUS + ARM_REACH of its base axis (the
        # shoulder stands on it); the box's half-diagonal reaches the rest: what is kept is far.
        radius = BASE_RADIUS + ARM_REACH + 0.5 * math.hypot(*crate.size[:2])
        for key, (cap, _, _) in validator._cache.items():
            assert math.hypot(key[0] - crate.center[0], key[1] - crate.center[1]) >= radius + cap
        for key, (cap, links, _) in validator._cache.items():
            q = np.array(key, dtype=float)
            assert np.array_equal(np.minimum(fresh.link_clearances(q, cap), cap), np.minimum(links, cap))
