"""The base rules' regions from collision reports, carved with provenance (pure numpy).

:func:`base_regions` gives the regions the ``contact`` and ``obstacle`` rules carve for a
report (those of :class:`~shrink_sampler.carving.base_carving.BaseCarver`);
:class:`BaseProvenanceCarver` is a collision listener that carves them into a tree through a
:class:`~shrink_sampler.carving.provenance.CarveProvenance`, each justified by the box the
report names (its stable id), and follows world edits (:meth:`BaseProvenanceCarver.follow_world`).
:func:`infer_footprint_provenance` rebuilds the record of a tree the ``obstacle`` rule carved
without one (a knowledge file saved before provenance was kept); :func:`report_name_mapping`
tells caches keyed by report names (``"box:<index>"``) how the names move across an edit.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from shrink_sampler.carving.base_carving import BaseCarvingOptions, CarvingStatistics
from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion
from shrink_sampler.carving.provenance import CarveProvenance
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.tree.regions import Region
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__all__ = ["BaseProvenanceCarver", "base_regions", "infer_footprint_provenance", "record_reports", "report_box_id",
           "report_name_mapping"]


def report_box_id(report: CollisionReport, box_ids: Sequence[str]) -> str | None:
    """The world id of the box a report names (``"box:<index>"`` into ``box_ids``); None for a
    self-collision or a name of another kind."""
    name = report.obstacle
    if not name.startswith("box:"):
        return None
    index = name[4:]
    if not index.isdigit() or int(index) >= len(box_ids):
        return None
    return box_ids[int(index)]


def report_name_mapping(before_ids: Sequence[str], after_ids: Sequence[str],
                        changed: Iterable[str] = ()) -> dict[str, str | None]:
    """How report names ``"box:<index>"`` move across a world edit, for caches keyed by them.

    ``before_ids`` and ``after_ids`` are :attr:`World.box_ids` of the two stages; ``changed``
    the ids whose geometry changed (moved: ``WorldDifference.removed_boxes``). A box that is
    gone or changed maps to None, the others to their new index.
    """
    after = {box_id: index for index, box_id in enumerate(after_ids)}
    changed = set(changed)
    return {f"box:{index}": (f"box:{after[box_id]}" if box_id in after and box_id not in changed else None)
            for index, box_id in enumerate(before_ids)}


def base_regions(report: CollisionReport, options: BaseCarvingOptions,
                 axes: tuple[int, int]) -> list[Region]:
    """The regions the ``contact`` or ``obstacle`` rule carves for one base collision report.

    The same regions :class:`~shrink_sampler.carving.base_carving.BaseCarver` carves (its
    skip of repeated contacts aside): ``contact``, a disc of radius R - m around every contact
    point in the height band [m, H - m]; ``obstacle``, the footprint of the upright box hit
    grown by R - m, when the box reaches into that band. Empty for reports of other links.
    """
    if not report.is_base_collision:
        return []
    margin = options.safety_margin
    radius = options.base_radius - margin
    if options.mode == "contact":
        points = np.asarray(report.points_on_obstacle, dtype=float).reshape(-1, 3)
        in_band = (points[:, 2] >= margin) & (points[:, 2] <= options.base_height - margin)
        return [DiscRegion(center=point[:2], radius=radius, axes=axes) for point in points[in_band]]
    footprint = report.footprint
    if footprint is None:
        return []
    z_low, z_high = footprint.z_range
    if not (z_low < options.base_height - margin and z_high > margin):
        return []
    return [RoundedRectangleRegion(center=footprint.center, half_extents=footprint.half_extents,
                                   yaw=footprint.yaw, radius=radius, axes=axes)]


def record_reports(provenance: CarveProvenance, reports: Sequence[CollisionReport], box_ids: Sequence[str],
                   options: BaseCarvingOptions, axes: tuple[int, int],
                   known: dict[str, int] | None = None) -> int:
    """Carve the base regions of ``reports`` with their boxes as justification; voxels removed.

    ``known`` (box id -> handle), when given, keeps the ``obstacle`` rule to one region per
    box: a box already carved is skipped, and a newly carved one is entered.
    """
    removed = 0
    for report in reports:
        box_id = report_box_id(report, box_ids)
        if box_id is None:
            continue
        if options.mode == "obstacle" and known is not None and box_id in known:
            continue
        for region in base_regions(report, options, axes):
            handle, count = provenance.carve(region, any_of=(box_id,))
            removed += count
            if options.mode == "obstacle" and known is not None:
                known[box_id] = handle
    return removed



class BaseProvenanceCarver:
    """A collision listener carving the base rules' regions with provenance, following world edits.

    What :class:`~shrink_sampler.carving.base_carving.BaseCarver` does, carve for carve (the
    same regions, the same skips, so the same tree), for a world that may change: every region
    is justified by the box the report names (its id in the current world); the ``obstacle``
    rule carves each box once, the ``contact`` rule skips a contact whose cell some box carved
    already, and each skip is remembered with the box it came from, so that a removed box's
    skips go with it; :meth:`follow_world` restores what removed or moved boxes justified.

    Parameters
    ----------
    tree : SampleSpaceTree
    axes : (int, int)
        Tree axes of base x and y.
    world : World
        The world the reports' ``box:<index>`` names refer to.
    options : BaseCarvingOptions, optional
    """

    def __init__(self, tree: SampleSpaceTree, axes: tuple[int, int], world,
                 options: BaseCarvingOptions | None = None) -> None:
        self.tree, self.axes, self.world = tree, (int(axes[0]), int(axes[1])), world
        self.options = options or BaseCarvingOptions()
        self.provenance = CarveProvenance(tree, grid_axes=self.axes)
        #: The same running totals as :class:`BaseCarver`'s.
        self.statistics = CarvingStatistics()
        self._skip_cell = np.maximum(np.asarray(tree.voxel_size, dtype=float)[list(self.axes)], 0.01)
        self._carved: dict[str, set] = {}  # box id -> its skip keys (contact cells; "whole" for obstacle)
        self._cell_owner: dict[tuple, str] = {}  # contact cell -> the box whose contact carved it

    def on_collision(self, reports: Sequence[CollisionReport]) -> int:
        """Carve what the reports of one configuration prove; returns voxels newly removed."""
        removed = 0
        stats = self.statistics
        for report in reports:
            if report.is_self_collision or not report.is_base_collision:
                if report.is_self_collision:
                    stats.self_reports += 1
                else:
                    stats.arm_reports += 1
                continue
            box_id = report_box_id(report, self.world.box_ids)
            if box_id is None:
                continue
            seen = self._carved.setdefault(box_id, set())
            if self.options.mode == "obstacle":
                if ("whole",) in seen:
                    stats.skipped += 1
                    continue  # one footprint per box (before building regions: the common case)
                seen.add(("whole",))  # also for a box out of the base's band: it never carves
                for region in base_regions(report, self.options, self.axes):
                    removed += self.provenance.carve(region, any_of=(box_id,))[1]
                    stats.carves += 1
                continue
            for region in base_regions(report, self.options, self.axes):
                key = tuple(np.floor(np.asarray(region.center) / self._skip_cell).astype(np.int64).tolist())
                if key in self._cell_owner:
                    stats.skipped += 1
                    continue
                self._cell_owner[key] = box_id
                seen.add(key)
                removed += self.provenance.carve(region, any_of=(box_id,))[1]
                stats.carves += 1
        stats.voxels_removed += removed
        return removed

    carve = on_collision  # BaseCarver's name for it

    def carve_footprint(self, footprint: ObstacleFootprint, box_id: str) -> int:
        """Carve a box's grown footprint justified by ``box_id`` (what the oracle carves up front).

        As :meth:`BaseCarver.carve_footprint`, this is no collision: the box's first collision
        still carves (removing nothing new), so the statistics are :class:`BaseCarver`'s."""
        options = BaseCarvingOptions(mode="obstacle", safety_margin=self.options.safety_margin,
                                     base_radius=self.options.base_radius, base_height=self.options.base_height)
        report = CollisionReport(configuration=np.zeros(7), robot_link="base_link", obstacle="box:0",
                                 points_on_obstacle=np.zeros((0, 3)), points_on_robot=np.zeros((0, 3)),
                                 distances=np.zeros(0), footprint=footprint)
        removed = 0
        for region in base_regions(report, options, self.axes):
            removed += self.provenance.carve(region, any_of=(box_id,))[1]
            self.statistics.carves += 1
        self.statistics.voxels_removed += removed
        return removed

    def follow_world(self, world) -> int:
        """Make the knowledge fit ``world``, an edited stage of :attr:`world`; returns voxels freed.

        Every box gone or moved (by id) is forgotten: the space only it justified is free
        again, the rest stays carved. A box that is new or moved carves once collisions
        reveal it, as in a static world.
        """
        from shrink_sampler.world.edits import world_difference

        difference = world_difference(self.world, world)
        freed = 0
        for box_id in difference.removed_boxes:
            freed += self.provenance.forget_box(box_id)
            for key in self._carved.pop(box_id, ()):
                if self._cell_owner.get(key) == box_id:
                    del self._cell_owner[key]
        self.world = world
        return freed


def infer_footprint_provenance(tree: SampleSpaceTree, world, axes: tuple[int, int],
                               options: BaseCarvingOptions | None = None) -> CarveProvenance:
    """The provenance of a tree the ``obstacle`` rule carved in ``world``, from the tree alone.

    A box is taken as known when every voxel inside its carved footprint is removed (a carve
    on a copy of the tree removes nothing). Every removed voxel the rule carved lies inside
    the footprint of a box it knew, so each is justified; a box whose footprint the others
    happen to cover entirely is taken as known too, which changes nothing a removal frees.
    Voxels carved otherwise (no footprint of a box holds them) stay carved, without record.
    """
    options = options or BaseCarvingOptions(mode="obstacle")
    provenance = CarveProvenance(tree, grid_axes=axes)
    probe = SampleSpaceTree.from_bytes(tree.to_bytes())
    for box_id, box in zip(world.box_ids, world.boxes):
        report = CollisionReport(configuration=np.zeros(7), robot_link="base_link", obstacle="box:0",
                                 points_on_obstacle=np.zeros((0, 3)), points_on_robot=np.zeros((0, 3)),
                                 distances=np.zeros(0), footprint=ObstacleFootprint.of_box(box))
        for region in base_regions(report, BaseCarvingOptions(mode="obstacle", safety_margin=options.safety_margin,
                                                              base_radius=options.base_radius,
                                                              base_height=options.base_height), axes):
            if probe.carve_region(region) == 0:
                provenance.record(region, any_of=(box_id,))
            else:  # the probe must stay the tree: carve the next footprint on a fresh copy
                probe = SampleSpaceTree.from_bytes(tree.to_bytes())
    return provenance
