"""What the shrinking sampler knows, in numpy: where the base certainly collides, and draws from the rest.

Data flow: the validity checker reports every collision to :meth:`ShrinkingSampling.on_collision`;
base collisions are carved into a :class:`SampleSpaceTree` over the tracked dimensions; every
draw takes the tracked dimensions from that tree and the others uniformly. The tree belongs to
the :class:`ShrinkingSampling` object, not to a sampler or a planner, so it outlives both and
carries over between missions. OMPL sees this object through
:mod:`shrink_sampler.ompl_adapter.state_sampler`, which only converts states to arrays and back;
nothing here imports OMPL or pybullet.

Samples are drawn in batches (numpy is fast per batch, slow per call). A batch drawn before a
carve is re-checked against the tree before its next sample is handed out, so no sample lies
in a voxel that was carved before it was handed out; dropping the now-removed samples of a
uniform batch leaves it uniform over the new free set.
"""

from __future__ import annotations

import hashlib
import math
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from shrink_sampler.carving.base_carving import BaseCarver, BaseCarvingOptions
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.robot.model import (
    CONTINUOUS_JOINT_INDICES, JOINT_NAMES, STATE_DIMENSION, configuration_bounds, urdf_path, wrap_angle,
)
from shrink_sampler.tree.sample_space_tree import NoFreeSpaceError, SampleSpaceTree
from shrink_sampler.world import World, base_obstacle_boxes

#: Iterations between two points of the per-mission carved-fraction trace.
TRACE_EVERY = 25

#: Tries before a Gaussian draw gives up on landing in free space and falls back (documented
#: in :meth:`ShrinkingSampling.draw_gaussian`).
GAUSSIAN_TRIES = 100


@dataclass(frozen=True)
class ShrinkingSamplingOptions:
    """Options of :class:`ShrinkingSampling`.

    Attributes
    ----------
    carve : {"contact", "obstacle"}
        What a base collision removes, see :mod:`shrink_sampler.carving.base_carving`.
    tracked : tuple of str
        Joint names (``JOINT_NAMES``) the tree tracks; must include base_x and base_y. The
        base's obstacle region does not depend on yaw (the base is a cylinder), so tracking
        (base_x, base_y) loses nothing and buys resolution; add base_yaw to draw yaw from the
        tree too (it is then extruded like every other untracked joint).
    depth : int
        Tree depth: 2**depth voxels per tracked axis.
    batch_size : int
        Samples drawn from the tree at once.
    safety_margin : float
        Metres of the base radius that carving never removes (see BaseCarvingOptions).
    """

    carve: str = "contact"
    tracked: tuple[str, ...] = ("base_x", "base_y")
    depth: int = 9
    batch_size: int = 2048
    safety_margin: float = 0.005

    def __post_init__(self) -> None:
        unknown = [name for name in self.tracked if name not in JOINT_NAMES]
        if unknown:
            raise ValueError(f"tracked dimensions {unknown} do not exist; the space has {list(JOINT_NAMES)}")
        if len(set(self.tracked)) != len(self.tracked):
            raise ValueError(f"tracked dimensions repeat: {list(self.tracked)}")
        if "base_x" not in self.tracked or "base_y" not in self.tracked:
            raise ValueError(f"tracked dimensions must include base_x and base_y (base collisions are "
                             f"carved in them), got {list(self.tracked)}")
        if not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise ValueError(f"batch_size must be a positive integer, got {self.batch_size!r}")
        BaseCarvingOptions(mode=self.carve, safety_margin=self.safety_margin)


def robot_signature() -> str:
    """sha256 of the packaged URDF: a saved tree is only valid for the robot it was learned with."""
    return hashlib.sha256(urdf_path().read_bytes()).hexdigest()


#: Signature fields that describe the world to people; the world's hash decides on its own.
_DESCRIPTIVE_FIELDS = ("world_seed", "rooms")


def _signature_fields(signature: str) -> dict[str, str]:
    return dict(part.split("=", 1) for part in signature.split(";") if "=" in part)


def _world_words(fields: dict[str, str]) -> str:
    return f"world seed {fields['world_seed']} ({fields['rooms']} rooms)"


def signature_mismatch(saved: str, expected: str) -> str | None:
    """None when a tree saved with signature ``saved`` fits ``expected``, else what it was saved for.

    Only the identity fields count, so trees saved before the descriptive fields existed
    still load. The answer reads after "saved for": "world seed 41 (6 rooms), this is world
    seed 42 (6 rooms)", or "carve=obstacle, this sampler has carve=contact", ...
    """
    theirs, ours = _signature_fields(saved), _signature_fields(expected)
    identity = [name for name in ours if name not in _DESCRIPTIVE_FIELDS]
    if not theirs or any(name not in theirs for name in identity):
        return f"something else (signature {saved!r}, this sampler has {expected!r})"
    differences = []
    for name in identity:
        if theirs[name] == ours[name]:
            continue
        if name == "world":
            if all(field in theirs for field in _DESCRIPTIVE_FIELDS):
                saved_world, this_world = _world_words(theirs), _world_words(ours)
                if saved_world != this_world:
                    differences.append(f"{saved_world}, this is {this_world}")
                else:
                    differences.append(f"another {saved_world}: another floor, walls or gates "
                                       f"(world signature {theirs[name][:12]}..., this is {ours[name][:12]}...)")
            else:
                differences.append(f"another world (world signature {theirs[name][:12]}..., "
                                   f"this is {ours[name][:12]}...)")
        elif name == "robot":
            differences.append(f"another robot (URDF sha256 {theirs[name][:12]}..., this is {ours[name][:12]}...)")
        else:
            differences.append(f"{name}={theirs[name]}, this sampler has {name}={ours[name]}")
    return "; ".join(differences) if differences else None


class ShrinkingSampling:
    """Knowledge of where the base certainly collides, and uniform draws from the rest.

    Parameters
    ----------
    world : World
        Gives the bounds of base x and y, and the signature a saved tree must match.
    options : ShrinkingSamplingOptions, optional
    rng : numpy.random.Generator
        The only source of randomness of every draw.

    Notes
    -----
    Configurations are arrays (7,) in ``JOINT_NAMES`` order. To plan with OMPL, pass
    ``state_sampler_allocator(knowledge)`` (:mod:`shrink_sampler.ompl_adapter.state_sampler`,
    wrapped in ``ob.StateSamplerAllocator``) to ``space.setStateSamplerAllocator`` of any OMPL
    setup over the SE2 x R^3 x SO2 space, and ``on_collision`` to the validity checker's
    collision listeners. ``sampler_time_s`` and ``samplers_allocated`` are counted by that
    adapter: the time its samplers spend (conversions included) and how many it made.
    """

    def __init__(self, world: World, options: ShrinkingSamplingOptions | None = None, *,
                 rng: np.random.Generator, name: str = "shrink") -> None:
        self.name = name
        if not isinstance(rng, np.random.Generator):
            raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.world = world
        self.options = options or ShrinkingSamplingOptions()
        self.rng = rng
        self.tracked_dimensions = np.array([JOINT_NAMES.index(n) for n in self.options.tracked])
        self.low, self.high = configuration_bounds(world.bounds)
        self.tree = SampleSpaceTree(self.low[self.tracked_dimensions], self.high[self.tracked_dimensions],
                                    self.options.depth,
                                    periodic=[int(d) in CONTINUOUS_JOINT_INDICES for d in self.tracked_dimensions])
        self._make_carver()
        self.samplers_allocated = 0
        self.samples_drawn = 0
        self.begin_mission()

    def _make_carver(self) -> None:
        """(Re)bind everything that refers to the tree: carver and batched samplers."""
        self._tracked_sampler = self.tree.sampler(self.rng, self.options.batch_size)
        self._untracked = np.empty((0, STATE_DIMENSION))
        self._next = 0
        tracked = list(self.options.tracked)
        self.carver = BaseCarver(self.tree, (tracked.index("base_x"), tracked.index("base_y")),
                                 BaseCarvingOptions(mode=self.options.carve, safety_margin=self.options.safety_margin))

    @classmethod
    def oracle(cls, world: World, options: ShrinkingSamplingOptions | None = None, *,
               rng: np.random.Generator) -> "ShrinkingSampling":
        """The ceiling of the approach: the base's whole obstacle region carved up front.

        Every box that reaches below the base's top is carved from the world's known
        geometry (``obstacle`` rule, same safety margin) before the first mission.
        """
        knowledge = cls(world, options, rng=rng, name="oracle")
        knowledge.carve_known_obstacles()
        return knowledge

    def carve_known_obstacles(self) -> int:
        """Carve the footprint of every base obstacle of the world; returns voxels removed."""
        removed = 0
        for box in base_obstacle_boxes(self.world, self.carver.options.base_height):
            removed += self.carver.carve_footprint(ObstacleFootprint(
                center=(box.center[0], box.center[1]), half_extents=(0.5 * box.size[0], 0.5 * box.size[1]),
                yaw=box.yaw, z_range=(box.z_min, box.z_max)))
        self.begin_mission()
        return removed

    # -- learning ------------------------------------------------------------------------------

    def on_collision(self, reports: list[CollisionReport]) -> None:
        """Collision listener: carve what the reports prove."""
        began = time.perf_counter()
        self.carver.carve(reports)
        self.carve_time_s += time.perf_counter() - began

    # -- drawing -------------------------------------------------------------------------------

    def draw(self) -> np.ndarray:
        """One configuration (7,), uniform over the free part of the tree times the rest.

        The tracked coordinates come from the tree's :class:`BufferedSampler`, which re-checks
        its batch after every carve; the untracked ones from a batch of plain uniform draws.
        """
        if self._next >= len(self._untracked):
            self._untracked = self.rng.uniform(self.low, self.high, size=(self.options.batch_size, STATE_DIMENSION))
            self._next = 0
        q = self._untracked[self._next]
        self._next += 1
        q[self.tracked_dimensions] = self._tracked_sampler.draw()
        self.samples_drawn += 1
        return q

    def draw_near(self, center: np.ndarray, distance: float) -> np.ndarray:
        """One configuration (7,) uniform over the free part of the box of half-width ``distance``.

        Tracked dimensions come from :meth:`SampleSpaceTree.sample_near` (the axis-aligned box
        [center - distance, center + distance], clipped to the bounds, wrapped on angles); the
        others uniformly from the same box. When that box holds no free space the sample is
        drawn uniformly from all free space instead (:meth:`draw`).
        """
        center = self._configuration(center, "center")
        distance = float(distance)
        q = self._uniform_box(center, distance)
        tracked = self.tracked_dimensions
        try:
            q[tracked] = self.tree.sample_near(center[tracked], distance, 1, self.rng)[0]
        except NoFreeSpaceError:
            q = self.draw().copy()
        return q

    def draw_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray:
        """One configuration (7,), normal around ``mean`` with standard deviation ``std`` in every coordinate.

        Draws whose tracked coordinates fall in carved space are redrawn, up to
        ``GAUSSIAN_TRIES`` times; then the sample falls back to :meth:`draw_near` with distance
        3 * std. Coordinates are clipped to the bounds, angles wrapped.
        """
        mean = self._configuration(mean, "mean")
        std = float(std)
        draws = mean + self.rng.normal(0.0, std, size=(GAUSSIAN_TRIES, STATE_DIMENSION))
        draws = self._into_bounds(draws)
        free = np.flatnonzero(self.tree.is_free(draws[:, self.tracked_dimensions]))
        if len(free):
            return draws[free[0]]
        return self.draw_near(mean, 3.0 * std)

    @staticmethod
    def _configuration(q: np.ndarray, what: str) -> np.ndarray:
        """q as a float array (7,); the draws take configurations from outside (any adapter)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (STATE_DIMENSION,):
            raise ValueError(f"{what} must be a configuration of shape ({STATE_DIMENSION},), got shape {q.shape}")
        return q

    def _into_bounds(self, q: np.ndarray) -> np.ndarray:
        """Wrap angles into [-pi, pi) and clip the other coordinates of q (n, 7) to the bounds."""
        q = np.array(q, dtype=float)
        for d in CONTINUOUS_JOINT_INDICES:
            q[..., d] = wrap_angle(q[..., d])
        # The voxel grid is half-open, so the upper bound itself is stepped just inside.
        return np.clip(q, self.low, np.nextafter(self.high, -np.inf))

    def _uniform_box(self, center: np.ndarray, distance: float) -> np.ndarray:
        """Uniform in the box around center (7,), wrapped on angles, clipped elsewhere."""
        low = np.maximum(center - distance, self.low)
        high = np.minimum(center + distance, self.high)
        q = self.rng.uniform(low, high)
        for d in CONTINUOUS_JOINT_INDICES:
            q[d] = center[d] + self.rng.uniform(-min(distance, math.pi), min(distance, math.pi))
        return self._into_bounds(q[None, :])[0]

    # -- metrics and persistence ---------------------------------------------------------------

    def begin_mission(self) -> None:
        self.sampler_time_s = 0.0
        self.carve_time_s = 0.0
        self._statistics_at_start = self.carver.statistics.copy()
        self.carved_trace: list[tuple[int, float]] = [(0, self.carved_fraction)]

    def on_iteration(self, iteration: int) -> None:
        """Record the carved fraction every ``TRACE_EVERY`` iterations (for plots)."""
        if iteration % TRACE_EVERY == 0:
            self.carved_trace.append((iteration, self.carved_fraction))

    @property
    def carved_fraction(self) -> float:
        """Fraction of the tracked volume removed so far."""
        return 1.0 - float(self.tree.free_fraction)

    def mission_metrics(self) -> dict[str, Any]:
        now = self.carver.statistics
        before = self._statistics_at_start
        return {
            "carved_fraction": self.carved_fraction,
            "carved_trace": [list(point) for point in self.carved_trace],
            "carves": now.carves - before.carves,
            "carves_skipped": now.skipped - before.skipped,
            "voxels_carved": now.voxels_removed - before.voxels_removed,
            "sampler_time_s": self.sampler_time_s,
            "carve_time_s": self.carve_time_s,
            "carve_mode": self.options.carve,
        }

    def carved_base_mask(self, resolution: int = 400) -> np.ndarray:
        """Which base positions are carved, on a grid over the floor.

        Parameters
        ----------
        resolution : int
            Cells along x; y gets as many as keep the cells square.

        Returns
        -------
        (ny, resolution) bool array
            Row 0 at ymin, column 0 at xmin; True where the cell centre's base position is
            removed. With yaw tracked too, the answer for yaw 0 (carving never depends on yaw).
        """
        if not isinstance(resolution, (int, np.integer)) or resolution < 1:
            raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
        xmin, xmax, ymin, ymax = self.world.bounds
        ny = max(int(resolution * (ymax - ymin) / (xmax - xmin)), 1)
        xs = xmin + (np.arange(resolution) + 0.5) * (xmax - xmin) / resolution
        ys = ymin + (np.arange(ny) + 0.5) * (ymax - ymin) / ny
        grid_x, grid_y = np.meshgrid(xs, ys)
        points = np.zeros((grid_x.size, len(self.tracked_dimensions)))
        tracked = list(self.options.tracked)
        points[:, tracked.index("base_x")] = grid_x.ravel()
        points[:, tracked.index("base_y")] = grid_y.ravel()
        return ~self.tree.is_free(points).reshape(grid_x.shape)

    def signature(self) -> str:
        """What a saved tree must match: world, robot, tracked dimensions, depth and carve rule.

        ``key=value`` fields joined by ``;``. The world's seed and room count are there for
        the message that refuses a tree (its hash already tells worlds apart).
        """
        o = self.options
        return (f"world={self.world.signature()};world_seed={self.world.seed};rooms={self.world.room_count};"
                f"robot={robot_signature()};tracked={','.join(o.tracked)};"
                f"depth={o.depth};carve={o.carve};margin={o.safety_margin}")

    def save_tree(self, path: str | os.PathLike) -> None:
        """Write the learned tree atomically, stamped with :meth:`signature`."""
        self.tree.save(path, signature=self.signature())

    def load_tree(self, path: str | os.PathLike) -> None:
        """Replace the tree by one saved for this very world, robot and resolution.

        Raises
        ------
        ValueError
            When the file is damaged or was saved for something else (the message says what,
            e.g. "saved for world seed 41 (6 rooms), this is world seed 42 (6 rooms)"); the
            current tree is then left untouched.
        """
        tree = SampleSpaceTree.load(path)
        mismatch = signature_mismatch(tree.signature, self.signature())
        if mismatch is not None:
            raise ValueError(f"the sample space tree in {path} was saved for {mismatch}")
        if not (np.array_equal(tree.low, self.tree.low) and np.array_equal(tree.high, self.tree.high)
                and tree.depth == self.tree.depth):
            raise ValueError(f"the sample space in {path} covers {tree.low.tolist()}..{tree.high.tolist()} at depth "
                             f"{tree.depth}, not {self.tree.low.tolist()}..{self.tree.high.tolist()} at depth "
                             f"{self.tree.depth}")
        if tree.free_volume <= 0:
            raise ValueError(f"the sample space in {path} has no free space left")
        self.tree = tree
        self._make_carver()
        self.begin_mission()
