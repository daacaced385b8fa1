"""From collision reports to carved base regions (pure numpy: no ompl, no pybullet).

Only collisions of the base link with world boxes are carved. The base is a vertical cylinder
of radius R and height H standing on the floor, so whether it collides depends on (x, y)
alone; every region here is a set of base positions, extruded over yaw and the arm joints.

Why each region is certainly in collision (so RRT* loses no free configuration):

``contact`` (the paper's): a contact point p on the obstacle's surface with
  m <= p_z <= H - m. Any base centre c with |c - p_xy| < R puts p strictly inside the
  cylinder; a point of the obstacle's boundary strictly inside the base means the two solids
  overlap in volume, i.e. penetrate. The carved disc has radius R - m.
``obstacle``: the box that was hit, when it is upright (rotated about z only) and reaches into
  the base's height band [m, H - m]. Any base centre closer than R to the box's footprint
  makes the cylinder overlap the box in volume. The carved region is the footprint grown by
  R - m (a rounded rectangle).

The safety margin m (default 5 mm) absorbs bullet's rounded shape margins (measured: 0.4 mm
at a box corner) and float noise. The tree then removes only voxels that lie entirely inside
the region.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shrink_sampler.carving.base_regions import DiscRegion, RoundedRectangleRegion
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.model import BASE_HEIGHT, BASE_RADIUS
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

#: What a base collision removes (the rules of this module).
BASE_CARVE_MODES = ("contact", "obstacle")
#: The rules that learn the arm too, carving the base by ``obstacle``: ``arm`` removes every
#: configuration that certainly puts an arm link into a box some collision revealed
#: (:mod:`shrink_sampler.carving.arm_obstacles`).
ARM_CARVE_MODES = ("arm",)
#: Every carve rule of the shrinking sampler.
CARVE_MODES = BASE_CARVE_MODES + ARM_CARVE_MODES


@dataclass(frozen=True)
class BaseCarvingOptions:
    """How base collisions are turned into carved regions.

    Attributes
    ----------
    mode : {"contact", "obstacle"}
        See the module docstring.
    safety_margin : float
        Metres taken off the base radius and the height band (m in the module docstring).
    base_radius, base_height : float
        The base cylinder.
    """

    mode: str = "contact"
    safety_margin: float = 0.005
    base_radius: float = BASE_RADIUS
    base_height: float = BASE_HEIGHT

    def __post_init__(self) -> None:
        if self.mode not in BASE_CARVE_MODES:
            raise ValueError(f"base carve mode must be one of {BASE_CARVE_MODES}, got {self.mode!r}")
        if not (0.0 <= self.safety_margin < self.base_radius):
            raise ValueError(f"safety_margin must lie in [0, base_radius), got {self.safety_margin}")


@dataclass
class CarvingStatistics:
    """Running totals of one :class:`BaseCarver`."""

    carves: int = 0
    skipped: int = 0
    voxels_removed: int = 0
    arm_reports: int = 0
    self_reports: int = 0

    def copy(self) -> CarvingStatistics:
        return CarvingStatistics(self.carves, self.skipped, self.voxels_removed, self.arm_reports, self.self_reports)


class BaseCarver:
    """Carves the base regions of collision reports into a tree.

    Parameters
    ----------
    tree : SampleSpaceTree
        Its axes ``axes[0]`` and ``axes[1]`` are the base's x and y.
    axes : (int, int)
        Tree axes of base x and base y.
    options : BaseCarvingOptions, optional
    """

    def __init__(self, tree: SampleSpaceTree, axes: tuple[int, int],
                 options: BaseCarvingOptions | None = None) -> None:
        self.tree = tree
        self.axes = (int(axes[0]), int(axes[1]))
        self.options = options or BaseCarvingOptions()
        self.statistics = CarvingStatistics()
        # Contacts repeat: the planner runs into the same stretch of wall many times. A disc
        # whose centre falls in an already carved cell of this size would remove almost
        # nothing new, so it is skipped (skipping only ever keeps free space).
        cell = np.asarray(tree.voxel_size, dtype=float)[list(self.axes)]
        self._skip_cell = np.maximum(cell, 0.01)
        self._carved_cells: set[tuple[int, int]] = set()
        self._carved_obstacles: set[str] = set()

    def carve(self, reports: list[CollisionReport]) -> int:
        """Carve what the reports of one configuration prove; returns voxels newly removed."""
        removed = 0
        for report in reports:
            if report.is_self_collision:
                self.statistics.self_reports += 1
                continue
            if not report.is_base_collision:
                # Arm links: counted; the arm rule learns from them elsewhere (arm_obstacles),
                # the base rules not at all.
                self.statistics.arm_reports += 1
                continue
            if self.options.mode == "contact":
                removed += self._carve_contacts(report)
            else:
                removed += self._carve_obstacle(report)
        return removed

    def _carve_contacts(self, report: CollisionReport) -> int:
        margin = self.options.safety_margin
        points = np.asarray(report.points_on_obstacle, dtype=float).reshape(-1, 3)
        in_band = (points[:, 2] >= margin) & (points[:, 2] <= self.options.base_height - margin)
        removed = 0
        radius = self.options.base_radius - margin
        for point in points[in_band]:
            cell = tuple(np.floor(point[:2] / self._skip_cell).astype(np.int64).tolist())
            if cell in self._carved_cells:
                self.statistics.skipped += 1
                continue
            self._carved_cells.add(cell)
            removed += self.tree.carve_region(DiscRegion(center=point[:2], radius=radius, axes=self.axes))
            self.statistics.carves += 1
        self.statistics.voxels_removed += removed
        return removed

    def _carve_obstacle(self, report: CollisionReport) -> int:
        if report.obstacle in self._carved_obstacles:
            self.statistics.skipped += 1
            return 0
        self._carved_obstacles.add(report.obstacle)
        if report.footprint is None:
            return 0
        return self.carve_footprint(report.footprint)

    def carve_footprint(self, footprint: ObstacleFootprint) -> int:
        """Carve the base positions closer than R - m to an upright box's footprint.

        Boxes that do not reach into the base's height band [m, H - m] (lintels) carve
        nothing. Returns the number of voxels newly removed.
        """
        margin = self.options.safety_margin
        z_low, z_high = footprint.z_range
        if not (z_low < self.options.base_height - margin and z_high > margin):
            return 0
        region = RoundedRectangleRegion(center=footprint.center, half_extents=footprint.half_extents,
                                        yaw=footprint.yaw, radius=self.options.base_radius - margin,
                                        axes=self.axes)
        self.statistics.carves += 1
        removed = self.tree.carve_region(region)
        self.statistics.voxels_removed += removed
        return removed
