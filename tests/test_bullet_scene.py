"""The pybullet scene and the OMPL validity checker built on it."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pybullet
import pytest
from conftest import random_configurations

from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
from shrink_sampler.ompl_adapter.state_space import array_to_state
from shrink_sampler.planning.mission_planner import MissionPlanner, PlannerOptions


def _upright_at(x: float, y: float) -> np.ndarray:
    q = np.zeros(7)
    q[:2] = x, y
    return q


def _independent_collision(scene: BulletScene, q: np.ndarray) -> bool:
    """Fresh closest-point queries for every pair the collision rule counts."""
    scene.set_configuration(q)
    client = scene.client_id
    for link in scene.geometry_links:
        for body in scene.box_body_ids:
            if any(p[8] < 0 for p in pybullet.getClosestPoints(scene.robot, body, 0.0, link, -1,
                                                               physicsClientId=client)):
                return True
    for a, b in itertools.combinations(scene.geometry_links, 2):
        if (a, b) in scene.neighbour_pairs:
            continue
        if any(p[8] < 0 for p in pybullet.getClosestPoints(scene.robot, scene.robot, 0.0, a, b,
                                                           physicsClientId=client)):
            return True
    return False


def test_upright_robot_at_every_room_point_is_free(world41, scene41):
    for x, y in world41.room_points:
        assert scene41.collisions(_upright_at(x, y)) == []


def test_base_in_a_wall_is_reported_with_points_on_the_wall(world41, scene41):
    index, wall = next((i, b) for i, b in enumerate(world41.boxes) if b.kind == "wall" and b.size[0] > 0.5)
    reports = scene41.collisions(_upright_at(wall.center[0], wall.center[1]))
    base = [r for r in reports if r.robot_link == "base_link"]
    assert base and base[0].obstacle == f"box:{index}" and base[0].is_base_collision
    assert (base[0].distances < 0).all()
    # Every reported point lies on the wall's surface (footprint distance about 0 or inside).
    assert (wall.footprint_distance(base[0].points_on_obstacle[:, :2]) < 1e-6).all()
    assert base[0].footprint is not None
    assert base[0].footprint.half_extents == pytest.approx((0.5 * wall.size[0], 0.5 * wall.size[1]))


def test_upright_arm_hits_a_low_lintel_but_not_the_base(world41, scene41):
    gates = [g for g in world41.gates if g.lintel_height < 1.45]
    assert gates, "seed 41 should have a gate lower than the upright arm"
    gate = gates[0]
    reports = scene41.collisions(_upright_at(*gate.center))
    assert reports
    assert all(not r.is_base_collision for r in reports)
    assert any(world41.boxes[int(r.obstacle.split(":")[1])].kind == "lintel" for r in reports)
    folded = _upright_at(*gate.center)
    folded[3] = math.pi / 2  # shoulder down: the arm lies flat below every lintel
    folded[2] = gate.yaw  # ... and along the gate, so it does not reach into the wall
    assert scene41.collisions(folded) == []


def test_self_collision_of_non_neighbouring_links_counts(scene41):
    # Beyond the joint limits (pybullet allows it) the forearm folds into the base.
    q = np.array([0.0, 0.0, 0.0, 2.782, -1.167, -0.475, 0.0])
    scene = scene41
    room = scene.world.room_points[3]
    reports = scene.collisions(q + np.array([room[0], room[1], 0, 0, 0, 0, 0]))
    assert any(r.is_self_collision for r in reports)
    assert all(not r.is_base_collision for r in reports if r.is_self_collision)


def test_neighbouring_links_do_not_count(scene41):
    # Shoulder links touch by construction (the lower arm starts on the base's axis).
    names = {scene41.link_names[a]: a for a in scene41.geometry_links}
    pair = (names["base_link"], names["lower_arm_link"])
    assert (min(pair), max(pair)) in scene41.neighbour_pairs


def test_agrees_with_independent_closest_point_queries(world41, scene41):
    rng = np.random.default_rng(11)
    configurations = random_configurations(rng, 400, world41.bounds)
    answers = [bool(scene41.collisions(q)) for q in configurations]
    truth = [_independent_collision(scene41, q) for q in configurations]
    assert answers == truth
    assert 0.05 < np.mean(answers) < 0.95


def test_results_do_not_depend_on_query_history(world41):
    rng = np.random.default_rng(5)
    points = np.asarray(world41.room_points)
    walks = []
    for a, b in [(0, 2), (1, 4), (3, 5)]:
        # Straight lines between rooms cross walls; tiny steps are where cached contact
        # points would survive from one query to the next.
        t = np.linspace(0.0, 1.0, 120)[:, None]
        walk = np.zeros((120, 7))
        walk[:, :2] = (1 - t) * points[a] + t * points[b]
        walk[:, 2:] = rng.uniform(-1.2, 1.2, 5)
        walks.append(walk)
    walk = np.concatenate(walks)
    with BulletScene(world41) as forward, BulletScene(world41) as backward:
        ahead = [bool(forward.collisions(q)) for q in walk]
        behind = [bool(backward.collisions(q)) for q in walk[::-1]][::-1]
        shuffled_order = rng.permutation(len(walk))
        shuffled = np.empty(len(walk), dtype=bool)
        shuffled[shuffled_order] = [bool(backward.collisions(walk[i])) for i in shuffled_order]
    assert ahead == behind == shuffled.tolist()
    assert any(ahead) and not all(ahead)


def test_broken_urdf_is_refused_with_a_clear_error(world41, tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/>")
    with pytest.raises(ValueError, match="broken.urdf"):
        BulletScene(world41, BulletSceneOptions(urdf=broken))


def test_validity_checker_counts_and_reports(world41):
    planner = MissionPlanner(world41, PlannerOptions(iterations=10))
    seen = []
    planner.checker.add_collision_listener(seen.append)
    try:
        wall = next(b for b in world41.boxes if b.kind == "wall" and b.size[0] > 0.5)
        inside = array_to_state(planner.space, _upright_at(wall.center[0], wall.center[1]))
        free = array_to_state(planner.space, _upright_at(*world41.room_points[0]))
        checker = planner.space_information.getStateValidityChecker()
        assert checker.isValid(free()) is True
        assert checker.isValid(inside()) is False
        assert planner.space_information.isValid(inside()) is False
        counts = planner.checker.counters
        assert counts.checks == 3 and counts.collisions == 2 and counts.base_collisions == 2
        assert len(seen) == 2
        base = [r for r in seen[0] if r.robot_link == "base_link"]
        assert base and all(r.is_base_collision for r in base)
    finally:
        planner.close()


def test_robot_copy_is_drawn_but_never_collides(world41, scene41):
    rng = np.random.default_rng(12)
    configurations = random_configurations(rng, 150, world41.bounds)
    wall = next(b for b in world41.boxes if b.kind == "wall" and b.size[0] > 0.5)
    room = _upright_at(*world41.room_points[0])
    with BulletScene(world41, BulletSceneOptions(visual_floor=True)) as scene:
        plain = scene.render(160, 120)
        # One copy exactly where the scene's robot stands and one inside a wall: a copy that
        # collided would be hit at `room` and by every configuration reaching into that wall.
        copies = [scene.add_robot_copy(room), scene.add_robot_copy(_upright_at(*wall.center[:2]))]
        assert scene.robot_copies == copies and scene.robot not in copies
        assert scene.collisions(room) == []
        assert [bool(scene.collisions(q)) for q in configurations] == [
            bool(scene41.collisions(q)) for q in configurations]
        drawn = scene.render(160, 120)
    assert (drawn != plain).any(axis=-1).sum() > 50  # the copies are in the picture


@pytest.mark.parametrize("q", [np.zeros(6), np.full(7, np.nan), [[0.0] * 7]])
def test_robot_copy_needs_seven_finite_numbers(world41, q):
    with BulletScene(world41) as scene:
        with pytest.raises(ValueError, match="7 finite numbers"):
            scene.add_robot_copy(q)
        assert scene.robot_copies == []


def test_close_disconnects_the_client_once(world41):
    scene = BulletScene(world41)
    client = scene.client_id
    assert pybullet.isConnected(physicsClientId=client)
    scene.close()
    assert not pybullet.isConnected(physicsClientId=client)
    scene.close()  # idempotent
    # A scene dropped without close() disconnects when collected.
    dropped = BulletScene(world41)
    client = dropped.client_id
    del dropped
    assert not pybullet.isConnected(physicsClientId=client)


def _looking_down_at(x: float, y: float) -> dict:
    return {"target": (x, y, 0.0), "distance": 2.0, "yaw": 0.0, "pitch": -89.0}


def test_floor_line_is_drawn_where_its_points_are_and_never_collides(world41, scene41):
    x, y = world41.room_points[2]
    # The room point keeps 0.4 m from every wall face: a 0.3 m line from it lies on open floor.
    points = np.array([[x, y], [x + 0.3, y], [x + 0.3, y + 0.2]])
    rng = np.random.default_rng(21)
    configurations = np.concatenate([random_configurations(rng, 150, world41.bounds),
                                     [_upright_at(*p) for p in points]])
    with BulletScene(world41, BulletSceneOptions(visual_floor=True)) as scene:
        ids = scene.add_floor_line(points, (1.0, 0.0, 0.0, 1.0), width=0.05, height=0.02)
        assert len(ids) == 2
        assert [bool(scene.collisions(q)) for q in configurations] == [
            bool(scene41.collisions(q)) for q in configurations]
        scene.set_configuration(_upright_at(*world41.room_points[0]))  # out of the way
        image = scene.camera_image(200, 200, **_looking_down_at(x + 0.15, y + 0.1))
    middles = np.column_stack([0.5 * (points[:-1] + points[1:]), np.full(2, 0.01)])
    for (column, row), body in zip(image.pixels(middles), ids):
        assert image.bodies[int(row), int(column)] == body
        red, green, blue = image.rgb[int(row), int(column)].astype(int)
        assert red > 2 * green and red > 2 * blue
    assert np.isin(image.bodies, ids).sum() > 100


def test_camera_image_pixels_find_the_robot_from_any_side(world41):
    x, y = world41.room_points[1]
    with BulletScene(world41, BulletSceneOptions(visual_floor=True)) as scene:
        scene.set_configuration(_upright_at(x, y))
        for yaw, pitch in ((0.0, -89.0), (90.0, -60.0), (225.0, -45.0)):
            image = scene.camera_image(160, 120, target=(x, y, 0.3), distance=1.5, yaw=yaw, pitch=pitch)
            column, row = image.pixels([(x + 0.1, y, 0.3)])[0]
            assert image.bodies[int(row), int(column)] == scene.robot
            # The point the camera looks at is the image's centre.
            np.testing.assert_allclose(image.pixels([(x, y, 0.3)])[0], (80.0, 60.0), atol=1e-3)


def test_robot_copy_takes_the_colour_it_is_given(world41):
    x, y = world41.room_points[3]
    with BulletScene(world41, BulletSceneOptions(visual_floor=True)) as scene:
        scene.set_configuration(_upright_at(*world41.room_points[0]))
        plain = scene.add_robot_copy(_upright_at(x - 0.25, y))
        green = scene.add_robot_copy(_upright_at(x + 0.25, y), rgba=(0.0, 1.0, 0.0, 1.0))
        image = scene.camera_image(200, 200, **_looking_down_at(x, y))
        with pytest.raises(ValueError, match="colour"):
            scene.add_robot_copy(_upright_at(x, y), rgba=(0.0, 2.0, 0.0, 1.0))
    for body, dominant in ((green, 1), (plain, None)):
        pixels = image.rgb[image.bodies == body].astype(float)
        assert len(pixels) > 100
        if dominant is not None:
            mean = pixels.mean(axis=0)
            assert mean[1] > 2 * mean[0] and mean[1] > 2 * mean[2]
        else:  # the URDF's own dark grey base dominates an uncoloured copy seen from above
            assert abs(pixels.mean(axis=0)[1] - pixels.mean(axis=0)[0]) < 40


@pytest.mark.parametrize("points", [np.zeros((1, 2)), np.zeros((3, 3)), [[0.0, 0.0], [np.nan, 1.0]]])
def test_floor_line_needs_two_finite_floor_points(world41, points):
    with BulletScene(world41) as scene:
        with pytest.raises(ValueError, match="floor line"):
            scene.add_floor_line(points, (1, 0, 0, 1))


def _on_a_terminal(code: str) -> str:
    """What ``python -c code`` writes to its stdout when that is a terminal (pybullet's banner
    goes to stdout only then), with stderr merged in."""
    import os
    import pty
    import subprocess
    import sys

    leader, follower = pty.openpty()
    try:
        process = subprocess.Popen([sys.executable, "-c", code], stdout=follower, stderr=follower,
                                   env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
        os.close(follower)
        chunks = []
        while True:
            try:
                chunk = os.read(leader, 4096)
            except OSError:  # the terminal closes once the child is gone
                break
            if not chunk:
                break
            chunks.append(chunk)
        assert process.wait(timeout=60) == 0
    finally:
        os.close(leader)
    return b"".join(chunks).decode(errors="replace")


def test_pybullet_banner_never_reaches_a_terminal():
    # The reference: pybullet itself prints its build time on a terminal.
    assert "pybullet build time" in _on_a_terminal("import pybullet")
    output = _on_a_terminal("import shrink_sampler.collision.bullet_scene as b\n"
                            "b.BulletScene(__import__('shrink_sampler.world', fromlist=['x']).generate_world(1))\n"
                            "print('done')")
    assert "pybullet build time" not in output and "argv[0]" not in output
    assert output.strip() == "done"


def test_a_query_where_the_robot_stands_skips_the_reset_and_answers_the_same(world41, monkeypatch):
    """The scene's checker is the robot's sole mover: it resets the joints only when q changes,
    and every answer equals fresh queries at a freshly set configuration."""
    resets = []
    reset = pybullet.resetJointStatesMultiDof

    def counting_reset(*args, **kwargs):
        resets.append(args[0])
        return reset(*args, **kwargs)

    scene, reference = BulletScene(world41), BulletScene(world41)
    try:
        monkeypatch.setattr(pybullet, "resetJointStatesMultiDof", counting_reset)
        rng = np.random.default_rng(12)
        collided = 0
        for q in random_configurations(rng, 60):
            before = len(resets)
            first = bool(scene.collisions(q))
            clearances = scene.link_clearances(list(q), 0.5)
            again = bool(scene.collisions(q.tolist()))
            assert len(resets) - before == 1  # three queries at one configuration: one reset
            expected = _independent_collision(reference, q)
            reference.set_configuration(np.zeros(7))  # move away, so the next set is a real one
            assert first == again == expected
            np.testing.assert_array_equal(clearances, reference.link_clearances(q, 0.5))
            collided += expected
        assert 5 < collided < 55
    finally:
        scene.close()
        reference.close()
