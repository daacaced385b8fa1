"""Carve provenance: removing a box restores what only it justified, against dense voxel references."""

from __future__ import annotations

import json

import numpy as np
import pytest
from dense_tree_model import DenseModel
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from shrink_sampler.carving.arm_obstacles import KnownArmObstacles
from shrink_sampler.carving.base_carving import BaseCarver, BaseCarvingOptions
from shrink_sampler.carving.base_provenance import (
    BaseProvenanceCarver,
    base_regions,
    infer_footprint_provenance,
    record_reports,
    report_box_id,
    report_name_mapping,
)
from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion
from shrink_sampler.carving.provenance import CarveProvenance
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.robot.model import configuration_bounds
from shrink_sampler.tree.regions import BoxRegion
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world import generate_world

BOXES = ("b0", "b1", "b2", "b3", "b4")


def small_tree(periodic_third: bool = False) -> SampleSpaceTree:
    if periodic_third:
        return SampleSpaceTree([0.0, 0.0, -np.pi], [4.0, 4.0, np.pi], 4, periodic=[False, False, True])
    return SampleSpaceTree([0.0, 0.0], [4.0, 4.0], 6)


region_spec = st.one_of(
    st.tuples(st.just("disc"), st.floats(-0.5, 4.5), st.floats(-0.5, 4.5), st.floats(0.0, 1.5)),
    st.tuples(st.just("rect"), st.floats(-0.5, 4.5), st.floats(-0.5, 4.5), st.floats(0.0, 1.2),
              st.floats(0.0, 0.4), st.floats(-3.2, 3.2), st.floats(0.0, 0.5)),
    st.tuples(st.just("box"), st.floats(-0.5, 4.0), st.floats(-0.5, 4.0), st.floats(0.05, 2.0), st.floats(0.05, 2.0)),
)
justification = st.tuples(st.lists(st.sampled_from(BOXES), max_size=2, unique=True),
                          st.lists(st.sampled_from(BOXES), max_size=2, unique=True)).filter(lambda j: j[0] or j[1])
operation = st.one_of(st.tuples(st.just("carve"), region_spec, justification),
                      st.tuples(st.just("remove"), st.sampled_from(BOXES)))


def build_region(spec, d: int):
    kind = spec[0]
    if kind == "disc":
        return DiscRegion(center=spec[1:3], radius=spec[3])
    if kind == "rect":
        return RoundedRectangleRegion(center=spec[1:3], half_extents=spec[3:5], yaw=spec[5], radius=spec[6])
    lo = np.full(d, -np.inf)
    hi = np.full(d, np.inf)
    lo[:2], hi[:2] = spec[1:3], np.add(spec[1:3], spec[3:5])
    return BoxRegion(lo, hi)


def run_against_the_reference(tree: SampleSpaceTree, operations, cell_size=None) -> None:
    """Apply the operations through a provenance and check, after each, that the removed voxels
    are exactly the union of the voxels inside the live regions (dense reference)."""
    provenance = CarveProvenance(tree, cell_size=cell_size)
    model = DenseModel(tree)
    live: list[tuple[np.ndarray, list[frozenset[str]]]] = []
    for op in operations:
        if op[0] == "carve":
            region = build_region(op[1], tree.d)
            any_of, all_of = op[2]
            provenance.carve(region, any_of=any_of, all_of=all_of)
            alternatives = [frozenset((b,)) for b in any_of] + ([frozenset(all_of)] if all_of else [])
            live.append((model.voxel_mask_region(region), alternatives))
        else:
            provenance.forget_box(op[1])
            live = [(mask, [a for a in alts if op[1] not in a]) for mask, alts in live]
            live = [(mask, alts) for mask, alts in live if alts]
        expected = np.zeros(model.removed.shape, dtype=bool)
        for mask, _ in live:
            expected |= mask
        removed = ~tree.is_free_voxel(model.keys).reshape(model.removed.shape)
        assert np.array_equal(removed, expected)
        assert len(provenance) == len(live)
        assert provenance.boxes == frozenset(b for _, alts in live for a in alts for b in a)
    tree.check_invariants()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(operation, min_size=1, max_size=14), st.sampled_from([None, 0.3, 5.0]))
@example([("carve", ("disc", 0.0, 0.0, 0.0), (["b0", "b1"], ["b0", "b3"])), ("remove", "b0"),
          ("carve", ("disc", 0.0, 0.0, 0.0), ([], ["b0"])), ("remove", "b1"),
          ("carve", ("disc", 0.0, 0.0, 0.0), ([], ["b0"])), ("remove", "b3")], None)
def test_removals_leave_exactly_the_voxels_of_regions_a_standing_box_justifies(operations, cell_size):
    run_against_the_reference(small_tree(), operations, cell_size)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(operation, min_size=1, max_size=10))
def test_the_same_holds_for_planar_regions_extruded_over_a_periodic_axis(operations):
    run_against_the_reference(small_tree(periodic_third=True), operations)


def _three_regions():
    tree = small_tree()
    provenance = CarveProvenance(tree)
    shared, _ = provenance.carve(DiscRegion(center=(2.0, 2.0), radius=1.0), any_of=("b0", "b1"))
    own, carved = provenance.carve(RoundedRectangleRegion(center=(2.6, 2.0), half_extents=(0.5, 0.1), yaw=0.0,
                                                          radius=0.2), any_of=("b2",))
    together, _ = provenance.carve(DiscRegion(center=(0.5, 0.5), radius=0.4), all_of=("b3", "b4"))
    assert carved > 0
    return tree, provenance, shared, own, together


def test_a_region_justified_by_two_boxes_stays_while_either_stands():
    tree, provenance, shared, own, together = _three_regions()
    before = tree.removed_voxels
    assert provenance.forget_box("b0") == 0 and tree.removed_voxels == before
    grow = tree.grow_count
    assert provenance.forget_box("b1") > 0
    assert tree.grow_count > grow and provenance.handles_of("b1") == frozenset()
    assert not tree.is_free(np.array([[2.6, 2.0]]))[0] and tree.is_free(np.array([[1.2, 2.0]]))[0]
    assert provenance.remove("b4").restore == (together,)
    assert provenance.remove("b3").restore == ()
    assert len(provenance) == 1  # the rectangle
    provenance.justify(own, "b0")
    assert provenance.remove("b2").restore == ()
    assert provenance.remove("b0").restore == (own,)
    with pytest.raises(ConfigurationError, match="needs a justification"):
        provenance.carve(DiscRegion(center=(1.0, 1.0), radius=0.1))
    with pytest.raises(ConfigurationError, match="grid_axes"):
        CarveProvenance(tree, grid_axes=(0, 5))


def test_a_removal_plan_names_the_regions_to_restore_and_the_overlapping_ones_to_keep():
    tree, provenance, shared, own, together = _three_regions()
    before = tree.removed_voxels
    first = provenance.remove("b0")
    assert first.restore == () and first.recarve == ()
    second = provenance.remove("b1")
    assert second.restore == (shared,) and second.recarve == (own,)  # the rectangle meets the disc
    assert tree.removed_voxels == before  # a plan only: the tree is not touched


def _reports(world, box_ids, base_link=True):
    """One base collision report per box, with contact points along its footprint at mid-height."""
    reports = []
    for box_id in box_ids:
        index = world.box_index(box_id)
        box = world.boxes[index]
        corners = box.footprint_corners()
        points = np.column_stack([np.concatenate([corners, 0.5 * (corners + np.roll(corners, 1, axis=0))]),
                                  np.full(8, 0.1)])
        reports.append(CollisionReport(configuration=np.zeros(7), robot_link="base_link" if base_link else "forearm",
                                       obstacle=f"box:{index}", points_on_obstacle=points,
                                       points_on_robot=points, distances=np.full(8, -0.01),
                                       footprint=ObstacleFootprint.of_box(box)))
    return reports


def _rooms_tree(world) -> SampleSpaceTree:
    low, high = configuration_bounds(world.bounds)
    return SampleSpaceTree(low[:3], high[:3], 7, periodic=[False, False, True])


@pytest.mark.parametrize("mode", ["obstacle", "contact"])
def test_base_rules_carve_what_the_base_carver_carves_and_removals_match_a_fresh_tree(mode):
    world = generate_world(41)
    walls = [i for i, box in zip(world.box_ids, world.boxes) if box.kind in ("wall", "perimeter")]
    options = BaseCarvingOptions(mode=mode)
    reports = _reports(world, walls)
    carver_tree, provenance_tree = _rooms_tree(world), _rooms_tree(world)
    carver = BaseCarver(carver_tree, (0, 1), options)
    for report in reports:
        carver._carved_cells.clear()  # the carver skips repeated contact cells; compare the regions
        carver.carve([report])
    provenance = CarveProvenance(provenance_tree)
    known: dict[str, int] = {}
    record_reports(provenance, reports, world.box_ids, options, (0, 1), known)
    record_reports(provenance, reports[:3], world.box_ids, options, (0, 1), known)  # repeats
    assert provenance_tree == carver_tree
    assert report_box_id(reports[0], world.box_ids) == walls[0]
    assert base_regions(_reports(world, walls[:1], base_link=False)[0], options, (0, 1)) == []

    gone = set(walls[4:9])
    for box_id in sorted(gone):
        provenance.forget_box(box_id)
    fresh = _rooms_tree(world)
    record_reports(CarveProvenance(fresh), [r for r, w in zip(reports, walls) if w not in gone], world.box_ids,
                   options, (0, 1))
    assert provenance_tree == fresh  # the canonical node tables are equal: same voxels, same tree
    assert provenance_tree.free_voxels > carver_tree.free_voxels


def test_report_names_follow_an_edit_and_the_arm_rule_forgets_boxes_that_went():
    world = generate_world(41)
    from shrink_sampler.world.edits import RemoveObstacle, world_difference

    wall = world.box_by_id("wall-5")
    from shrink_sampler.world.edits import MoveObstacle

    edited = world.with_edits([RemoveObstacle("wall-3"), MoveObstacle("wall-5", (wall.center[0] + 0.1, wall.center[1]))])
    mapping = report_name_mapping(world.box_ids, edited.box_ids, world_difference(world, edited).removed_boxes)
    assert mapping[f"box:{world.box_index('wall-3')}"] is None and mapping[f"box:{world.box_index('wall-5')}"] is None
    assert mapping[f"box:{world.box_index('wall-7')}"] == f"box:{edited.box_index('wall-7')}"
    known = KnownArmObstacles(0.005, {name: ObstacleFootprint.of_box(world.boxes[int(name[4:])])
                                      for name in mapping})
    rng = np.random.default_rng(3)
    low, high = configuration_bounds(world.bounds)
    q = rng.uniform(low, high, (4000, 7))
    grow = known.grow_count
    assert known.follow_renames(mapping) == 2 and known.grow_count == grow + 1
    reference = KnownArmObstacles(0.005, {f"box:{k}": ObstacleFootprint.of_box(box) for k, box in enumerate(edited.boxes)
                                          if edited.box_ids[k] != "wall-5"})
    assert set(known.footprints) == set(reference.footprints)
    assert np.array_equal(known.collides(q), reference.collides(q))


def _collisions(scene, rng, n, world):
    from conftest import random_configurations

    found = []
    for q in random_configurations(rng, n, world.bounds):
        reports = scene.collisions(q)
        if reports:
            found.append(reports)
    return found


@pytest.mark.parametrize("mode", ["obstacle", "contact"])
def test_after_edits_what_stays_carved_collides_in_the_changed_world_and_nothing_is_lost(mode):
    _edit_and_probe(mode, 20_000)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["obstacle", "contact"])
def test_a_hundred_thousand_probes_in_what_stays_carved_collide_in_the_changed_world(mode):
    _edit_and_probe(mode, 100_000)


def _edit_and_probe(mode: str, probes: int) -> None:
    """Learn from collisions in world 41, edit it (remove walls, close a gate, move a wall, add
    a box), learn in the changed world, then check the tree against one learnt only from the
    standing boxes' reports (complete) and ``probes`` configurations in what stays carved
    against an independent base check of the changed world (sound)."""
    from conftest import BaseOnlyChecker

    from shrink_sampler.collision.bullet_scene import BulletScene
    from shrink_sampler.world import Box
    from shrink_sampler.world.edits import AddBox, MoveObstacle, RemoveObstacle

    world = generate_world(41)
    wall = world.box_by_id("wall-5")
    edited = world.with_edits([RemoveObstacle("wall-3"), RemoveObstacle("wall-8"), RemoveObstacle("gate-1"),
                               MoveObstacle("wall-5", (wall.center[0] + 0.25, wall.center[1] - 0.1)),
                               AddBox(Box((1.0, -0.5, 0.3), (0.6, 0.4, 0.6), 0.4, "wall"), "crate")])
    options = BaseCarvingOptions(mode=mode)
    rng = np.random.default_rng(8)
    tree = _rooms_tree(world)
    carver = BaseProvenanceCarver(tree, (0, 1), world, options)
    with BulletScene(world) as scene:
        before = _collisions(scene, rng, 3000, world)
        for reports in before:
            carver.on_collision(reports)
        carved_before = tree.removed_voxels
        scene.follow_world(edited)
        assert carver.follow_world(edited) > 0 and tree.removed_voxels < carved_before
        after = _collisions(scene, rng, 1500, edited)
        for reports in after:
            carver.on_collision(reports)
    # Sound: configurations drawn inside what stays carved all collide in the changed world.
    checker = BaseOnlyChecker(edited)
    try:
        low, high = tree.low, tree.high
        carved = np.zeros((0, 2))
        while len(carved) < probes:
            points = rng.uniform(low, high, (400_000, 3))
            carved = np.concatenate([carved, points[~tree.is_free(points)][:, :2]])
        carved = carved[:probes]
        assert checker.collides(carved).all()
    finally:
        checker.close()
    # Complete: the same as knowledge built from the reports on boxes that still stand, unchanged.
    gone = {"wall-3", "wall-8", "wall-5"}
    fresh_tree = _rooms_tree(world)
    fresh = BaseProvenanceCarver(fresh_tree, (0, 1), world, options)
    for reports in before:
        fresh.on_collision([r for r in reports if report_box_id(r, world.box_ids) not in gone])
    fresh.follow_world(edited)
    for reports in after:
        fresh.on_collision(reports)
    assert tree == fresh_tree


def test_provenance_round_trips_through_json_and_can_be_inferred_for_the_obstacle_rule():
    world = generate_world(41)
    walls = [i for i, box in zip(world.box_ids, world.boxes) if box.kind in ("wall", "perimeter")]
    options = BaseCarvingOptions(mode="obstacle")
    tree = _rooms_tree(world)
    carver = BaseProvenanceCarver(tree, (0, 1), world, options)
    for report in _reports(world, walls[::2]):
        carver.on_collision([report])
    box = BoxRegion(np.array([0.0, 0.0, -np.inf]), np.array([0.5, 0.5, np.inf]))
    carver.provenance.carve(box, any_of=("wall-1", "crate"), all_of=("a", "b"))
    records = json.loads(json.dumps(carver.provenance.to_json(), allow_nan=False))
    again = CarveProvenance.from_json(tree, records)
    assert again.to_json() == carver.provenance.to_json()
    with pytest.raises(FileFormatError, match=r"provenance\[0\] is malformed"):
        CarveProvenance.from_json(tree, [{"region": {"kind": "blob"}, "alternatives": [["x"]]}])
    # A tree saved without its record: the boxes whose footprints are carved whole are found.
    inferred = infer_footprint_provenance(SampleSpaceTree.from_bytes(tree.to_bytes()), world, (0, 1), options)
    assert set(inferred.boxes) >= set(walls[::2]) and len(inferred.boxes) < len(walls)
    plain = SampleSpaceTree.from_bytes(tree.to_bytes())
    inferred = infer_footprint_provenance(plain, world, (0, 1), options)
    removed = walls[2]
    inferred.forget_box(removed)
    fresh = _rooms_tree(world)
    record_reports(CarveProvenance(fresh), [r for r in _reports(world, walls[::2]) if report_box_id(r, world.box_ids)
                                            != removed], world.box_ids, options, (0, 1))
    fresh.carve_region(box)
    assert plain == fresh


def test_the_provenance_carver_counts_as_the_base_carver_and_carves_the_oracle_footprints():
    world = generate_world(41)
    walls = [i for i, box in zip(world.box_ids, world.boxes) if box.kind in ("wall", "perimeter")]
    reports = _reports(world, walls[:6])
    self_report = CollisionReport(configuration=np.zeros(7), robot_link="forearm", obstacle="self:base_link",
                                  points_on_obstacle=np.zeros((0, 3)), points_on_robot=np.zeros((0, 3)),
                                  distances=np.zeros(0))
    plain, tracked = _rooms_tree(world), _rooms_tree(world)
    carver = BaseCarver(plain, (0, 1), BaseCarvingOptions(mode="obstacle"))
    listener = BaseProvenanceCarver(tracked, (0, 1), world, BaseCarvingOptions(mode="obstacle"))
    for batch in (reports, reports[:2], [self_report], _reports(world, walls[:1], base_link=False)):
        assert carver.carve(batch) == listener.carve(batch)
    assert carver.statistics == listener.statistics and plain == tracked
    oracle = BaseProvenanceCarver(_rooms_tree(world), (0, 1), world)
    for box_id in walls:
        oracle.carve_footprint(ObstacleFootprint.of_box(world.box_by_id(box_id)), box_id)
    assert oracle.provenance.boxes == frozenset(walls)


def test_discs_asked_together_answer_as_each_disc_alone():
    """classify_discs over (disc, box) pairs against DiscRegion.classify one disc at a time,
    on boxes inside, on the rim of (where the margin decides) and outside the discs, of every size."""
    from shrink_sampler.carving.base_regions import DiscRegion, classify_discs

    rng = np.random.default_rng(3)
    discs = [DiscRegion(center=rng.uniform(-2, 2, 2), radius=float(r), axes=(1, 2))
             for r in np.r_[rng.uniform(0, 0.5, 30), 0.0, 1e-12]]
    which = rng.integers(len(discs), size=5000)
    centers = np.array([discs[i].center for i in which])
    radii = np.array([discs[i].radius for i in which])
    angle = rng.uniform(0, 2 * np.pi, 5000)
    scale = rng.choice([0.0, 0.5, 1.0, 1.0, 1.5, 3.0], size=5000)  # inside, on the rim, outside
    rim = centers + (scale * radii)[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    half = rng.choice([0.0, 1e-10, 0.01, 0.3], size=(5000, 2))
    lo, hi = rng.uniform(-3, 3, (5000, 4)), rng.uniform(-3, 3, (5000, 4))
    lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
    lo[:, 1:3], hi[:, 1:3] = rim - half, rim + half
    expected = np.array([discs[i].classify(lo[k:k + 1], hi[k:k + 1])[0] for k, i in enumerate(which)])
    got = classify_discs(discs, which, lo, hi)
    assert set(expected) == {0, 1, 2}
    assert np.array_equal(got, expected)
    with pytest.raises(ValueError, match="same axes"):
        classify_discs([discs[0], DiscRegion(center=(0, 0), radius=1.0)], which[:1] * 0, lo[:1], hi[:1])
