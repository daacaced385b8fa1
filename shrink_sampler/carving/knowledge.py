"""What the shrinking sampler knows, in numpy: where the robot certainly collides, and draws from the rest.

Data flow: the validity checker reports every collision to :meth:`ShrinkingSampling.on_collision`;
base collisions are carved into a :class:`SampleSpaceTree` over the tracked dimensions (the
*base tree*); every draw takes the tracked dimensions from that tree and the others uniformly.
The trees belong to the :class:`ShrinkingSampling` object, not to a sampler or a planner, so
they outlive both and carry over between missions. OMPL sees this object through
:mod:`shrink_sampler.ompl_adapter.state_sampler`, which only converts states to arrays and back;
nothing here imports OMPL or pybullet.

The arm rules add *arm regions* over the first joints of (x, y, yaw, shoulder, elbow, wrist
pitch). Under ``arm`` it is one: the configurations that certainly put an arm link into a box
some collision revealed (:class:`~shrink_sampler.carving.arm_obstacles.KnownArmObstacles`,
decided per configuration). Under ``arm-cells`` they are *arm trees*, by default one over the
first four joints (the lower arm moves with them) and one over all six (forearm and wrist
link), into which :mod:`shrink_sampler.carving.arm_carving` carves certified cells around the
arm's collisions, never the base's. A draw then proposes as the base rules do (base tree times
uniform) and is rejected while an arm region holds it: rejection from i.i.d. proposals uniform
over (base-free x the other joints' box) leaves draws uniform over what every region leaves.
Proposing from the base tree rather than the six-joint one gives the same distribution with
fewer rejections (the base tree carves the most), and keeps the base rules' draws exactly as
they were.

Samples are drawn in batches (numpy is fast per batch, slow per call). A batch drawn before a
carve is re-checked against the trees before its next sample is handed out, so no sample lies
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

from shrink_sampler.carving.arm_carving import (
    MAX_ARM_SAFETY_MARGIN,
    ArmCarver,
    ArmCarvingOptions,
    ArmCarvingStatistics,
    arm_tree_links,
)
from shrink_sampler.carving.arm_obstacles import KnownArmObstacles
from shrink_sampler.carving.base_carving import ARM_CARVE_MODES, CARVE_MODES, BaseCarver, BaseCarvingOptions
from shrink_sampler.carving.knowledge_files import NamedTree, is_knowledge_file, load_trees, save_trees
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.errors import FileFormatError
from shrink_sampler.robot.model import (
    CONTINUOUS_JOINT_INDICES,
    JOINT_NAMES,
    STATE_DIMENSION,
    configuration_bounds,
    urdf_path,
    wrap_angle,
)
from shrink_sampler.tree.sample_space_tree import NoFreeSpaceError, SampleSpaceTree
from shrink_sampler.world import World, base_obstacle_boxes

#: Iterations between two points of the per-mission carved-fraction trace.
TRACE_EVERY = 25

#: Tries before a Gaussian draw gives up on landing in free space and falls back (documented
#: in :meth:`ShrinkingSampling.draw_gaussian`).
GAUSSIAN_TRIES = 100

#: The arm-cells rule's trees: the lower arm learnt over (x, y, yaw, shoulder), where cells coarse
#: enough to hold volume certify (searched from level 3 of 8); forearm and wrist link over all
#: six joints, where only cells of ~1e-11 of the space certify, so only the 64 finest cells
#: around each hit are tried (``docs/performance.md``, arm carving, has the measurements).
ARM_TREES = (
    ArmCarvingOptions(dimension=4, depth=8, budget=160, levels=6),
    ArmCarvingOptions(dimension=6, depth=6, budget=0, levels=1),
)

#: Proposals drawn at once while estimating the share of proposals the arm trees reject.
ESTIMATE_SAMPLES = 2048
#: Rounds of :data:`NEAR_BATCH` proposals before an arm-rule ``draw_near`` falls back.
NEAR_TRIES = 8
NEAR_BATCH = 16
#: Proposal batches in a row without one free configuration before a draw gives up.
EMPTY_BATCHES = 64


@dataclass(frozen=True)
class ShrinkingSamplingOptions:
    """Options of :class:`ShrinkingSampling`.

    Attributes
    ----------
    carve : {"obstacle", "contact", "arm", "arm-cells"}
        What a collision removes: a base rule of :mod:`shrink_sampler.carving.base_carving`;
        ``arm``: base collisions by ``obstacle``, and every configuration that certainly puts
        an arm link into a box any collision revealed
        (:mod:`shrink_sampler.carving.arm_obstacles`); ``arm-cells``: base collisions by
        ``obstacle`` and certified cells around arm-link collisions in the arm trees
        (:mod:`shrink_sampler.carving.arm_carving`). The default, ``obstacle``, was chosen by
        measurement at OMPL's default range (``docs/results.md``, "Choosing the defaults"):
        fewer rejected nodes than ``contact`` and, at equal time, earlier first solutions.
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
        Metres of the base radius that carving never removes (see BaseCarvingOptions), and
        the depth inside a box an arm certificate demands.
    arm_trees : tuple of ArmCarvingOptions
        The arm trees of the ``arm-cells`` rule (distinct dimensions); the other rules have none.
    """

    carve: str = "obstacle"
    tracked: tuple[str, ...] = ("base_x", "base_y")
    depth: int = 9
    batch_size: int = 2048
    safety_margin: float = 0.005
    arm_trees: tuple[ArmCarvingOptions, ...] = ARM_TREES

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
        if self.carve not in CARVE_MODES:
            raise ValueError(f"carve mode must be one of {CARVE_MODES}, got {self.carve!r}")
        BaseCarvingOptions(mode=self.base_carve, safety_margin=self.safety_margin)
        if any(not isinstance(t, ArmCarvingOptions) for t in self.arm_trees):
            raise ValueError(f"arm_trees must be ArmCarvingOptions, got {self.arm_trees!r}")
        arm_tree_links(tuple(t.dimension for t in self.arm_trees))
        if self.carve == "arm-cells" and not self.arm_trees:
            raise ValueError("the arm-cells carve rule needs at least one arm tree")
        if self.carve in ARM_CARVE_MODES and self.safety_margin >= MAX_ARM_SAFETY_MARGIN:
            raise ValueError(f"safety_margin must stay below {MAX_ARM_SAFETY_MARGIN} m for arm certificates "
                             f"(walls are 0.1 m thick), got {self.safety_margin}")

    @property
    def base_carve(self) -> str:
        """The rule base collisions are carved by."""
        return "obstacle" if self.carve in ARM_CARVE_MODES else self.carve

    @property
    def active_arm_trees(self) -> tuple[ArmCarvingOptions, ...]:
        """The arm trees this rule keeps: ``arm_trees`` for ``arm-cells``, none otherwise."""
        return self.arm_trees if self.carve == "arm-cells" else ()


def robot_signature() -> str:
    """sha256 of the packaged URDF: a saved tree is only valid for the robot it was learned with."""
    return hashlib.sha256(urdf_path().read_bytes()).hexdigest()


#: Signature fields that describe the world to people; the world's hash decides on its own.
_DESCRIPTIVE_FIELDS = ("world_seed", "rooms")


def _world_words(fields: dict[str, str]) -> str:
    return f"world seed {fields['world_seed']} ({fields['rooms']} rooms)"


def signature_mismatch(saved: str, expected: str) -> str | None:
    """None when a tree saved with signature ``saved`` fits ``expected``, else what it was saved for.

    Only the identity fields count, so trees saved before the descriptive fields existed
    still load. The answer reads after "saved for": "world seed 41 (6 rooms), this is world
    seed 42 (6 rooms)", or "carve=obstacle, this sampler has carve=contact", ...
    """
    theirs, ours = signature_fields(saved), signature_fields(expected)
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
    """Knowledge of where the robot certainly collides, and uniform draws from the rest.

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
        self.arm_trees = [self._empty_arm_tree(t) for t in self.options.active_arm_trees]
        self.arm_obstacles = (KnownArmObstacles(self.options.safety_margin) if self.options.carve == "arm"
                              else None)
        if self.options.carve in ARM_CARVE_MODES:
            # A stream of its own, so that estimating the carved volume changes no draw.
            self._estimate_rng = rng.spawn(1)[0]
        self._make_carver()
        self.samplers_allocated = 0
        self.samples_drawn = 0
        self.begin_mission()

    def _empty_arm_tree(self, options: ArmCarvingOptions) -> SampleSpaceTree:
        d = options.dimension
        return SampleSpaceTree(self.low[:d], self.high[:d], options.depth,
                               periodic=[i in CONTINUOUS_JOINT_INDICES for i in range(d)])

    def _make_carver(self) -> None:
        """(Re)bind everything that refers to the trees: carvers and batched samplers."""
        self._tracked_sampler = self.tree.sampler(self.rng, self.options.batch_size)
        self._untracked = np.empty((0, STATE_DIMENSION))
        self._next = 0
        tracked = list(self.options.tracked)
        base_options = BaseCarvingOptions(mode=self.options.base_carve, safety_margin=self.options.safety_margin)
        self.carver = BaseCarver(self.tree, (tracked.index("base_x"), tracked.index("base_y")), base_options)
        arm_options = self.options.active_arm_trees
        links = arm_tree_links(tuple(t.dimension for t in arm_options))
        self.arm_carvers = [ArmCarver(tree, group, t, self.options.safety_margin)
                            for tree, group, t in zip(self.arm_trees, links, arm_options)]
        self._arm_regions = [(region, np.arange(region.d)) for region in self.arm_trees] + (
            [(self.arm_obstacles, np.arange(self.arm_obstacles.d))] if self.arm_obstacles is not None else [])
        self._membership = [(self.tree, self.tracked_dimensions)] + self._arm_regions
        self._free_draws = (_FreeDraws(self._propose, self._membership, self.options.batch_size)
                            if self._arm_regions else None)
        self._estimate: tuple[tuple[int, ...], float] | None = None

    @classmethod
    def oracle(cls, world: World, options: ShrinkingSamplingOptions | None = None, *,
               rng: np.random.Generator) -> "ShrinkingSampling":
        """The ceiling of the base rules: the base's whole obstacle region carved up front.

        Every box that reaches below the base's top is carved from the world's known
        geometry (``obstacle`` rule, same safety margin) before the first mission. Under the
        arm rules the arm regions then learn as usual.
        """
        knowledge = cls(world, options, rng=rng, name="oracle")
        knowledge.carve_known_obstacles()
        return knowledge

    def carve_known_obstacles(self) -> int:
        """Carve the footprint of every base obstacle of the world; returns voxels removed."""
        removed = 0
        for box in base_obstacle_boxes(self.world, self.carver.options.base_height):
            removed += self.carver.carve_footprint(ObstacleFootprint.of_box(box))
        self.begin_mission()
        return removed

    # -- learning ------------------------------------------------------------------------------

    def on_collision(self, reports: list[CollisionReport]) -> None:
        """Collision listener: carve what the reports prove (arm collisions are searched in
        batches, see :class:`ArmCarver`; under ``arm`` every box hit becomes known)."""
        began = time.perf_counter()
        self.carver.carve(reports)
        for carver in self.arm_carvers:
            carver.carve(reports)
        if self.arm_obstacles is not None:
            self.arm_obstacles.learn(reports)
        self.carve_time_s += time.perf_counter() - began

    def flush(self) -> None:
        """Search the arm collisions still queued now (before the trees are read as final)."""
        if any(carver.pending for carver in self.arm_carvers):
            began = time.perf_counter()
            for carver in self.arm_carvers:
                carver.flush()
            self.carve_time_s += time.perf_counter() - began

    # -- drawing -------------------------------------------------------------------------------

    def draw(self) -> np.ndarray:
        """One configuration (7,), uniform over the free part of the trees.

        Base rules: the tracked coordinates come from the tree's :class:`BufferedSampler`,
        which re-checks its batch after every carve; the untracked ones from a batch of plain
        uniform draws. Arm rules: batches of such proposals, less those an arm region holds,
        re-checked against every region after a carve (module docstring).
        """
        if self._free_draws is not None:
            q = self._free_draws.draw()
            self.samples_drawn += 1
            return q
        if self._next >= len(self._untracked):
            self._untracked = self.rng.uniform(self.low, self.high, size=(self.options.batch_size, STATE_DIMENSION))
            self._next = 0
        q = self._untracked[self._next]
        self._next += 1
        q[self.tracked_dimensions] = self._tracked_sampler.draw()
        self.samples_drawn += 1
        return q

    def _propose(self, n: int) -> np.ndarray:
        """n configurations (n, 7) uniform over the base tree's free part times the other joints."""
        q = self.rng.uniform(self.low, self.high, size=(n, STATE_DIMENSION))
        q[:, self.tracked_dimensions] = self.tree.sample(n, self.rng)
        return q

    def draw_near(self, center: np.ndarray, distance: float) -> np.ndarray:
        """One configuration (7,) uniform over the free part of the box of half-width ``distance``.

        Tracked dimensions come from :meth:`SampleSpaceTree.sample_near` (the axis-aligned box
        [center - distance, center + distance], clipped to the bounds, wrapped on angles); the
        others uniformly from the same box; under the arm rules, proposals an arm region holds
        are rejected (``NEAR_TRIES`` rounds of ``NEAR_BATCH``). When that box holds no
        free space (or no proposal was free) the sample is drawn uniformly from all free space
        instead (:meth:`draw`).
        """
        center = self._configuration(center, "center")
        distance = float(distance)
        tracked = self.tracked_dimensions
        if self._free_draws is not None:
            for _ in range(NEAR_TRIES):
                q = self._uniform_boxes(center, distance, NEAR_BATCH)
                try:
                    q[:, tracked] = self.tree.sample_near(center[tracked], distance, NEAR_BATCH, self.rng)
                except NoFreeSpaceError:
                    break
                free = np.flatnonzero(self._free_of_arm_regions(q))
                if free.size:
                    return q[free[0]]
            return self.draw().copy()
        q = self._uniform_box(center, distance)
        try:
            q[tracked] = self.tree.sample_near(center[tracked], distance, 1, self.rng)[0]
        except NoFreeSpaceError:
            q = self.draw().copy()
        return q

    def draw_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray:
        """One configuration (7,), normal around ``mean`` with standard deviation ``std`` in every coordinate.

        Draws that fall in carved space (of any tree) are redrawn, up to ``GAUSSIAN_TRIES``
        times; then the sample falls back to :meth:`draw_near` with distance 3 * std.
        Coordinates are clipped to the bounds, angles wrapped.
        """
        mean = self._configuration(mean, "mean")
        std = float(std)
        draws = mean + self.rng.normal(0.0, std, size=(GAUSSIAN_TRIES, STATE_DIMENSION))
        draws = self._into_bounds(draws)
        free = self.tree.is_free(draws[:, self.tracked_dimensions])
        if self._arm_regions:
            free &= self._free_of_arm_regions(draws)
        free = np.flatnonzero(free)
        if len(free):
            return draws[free[0]]
        return self.draw_near(mean, 3.0 * std)

    def _free_of_arm_regions(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: configurations q (n, 7) no arm region holds."""
        free = np.ones(q.shape[0], dtype=bool)
        for region, columns in self._arm_regions:
            free &= region.is_free(q[:, columns])
        return free

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        """Which configurations the sampler will never draw (they certainly collide).

        Parameters
        ----------
        q : (n, 7) float array
            Configurations in ``JOINT_NAMES`` order, inside the bounds (angles may wrap).

        Returns
        -------
        (n,) bool array
            True where a tree or arm region has carved the configuration (collisions still
            queued are searched first).
        """
        self.flush()
        return _carved_in_any(self._membership, q)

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

    def _uniform_boxes(self, center: np.ndarray, distance: float, n: int) -> np.ndarray:
        """n configurations (n, 7) as :meth:`_uniform_box` draws one."""
        low = np.maximum(center - distance, self.low)
        high = np.minimum(center + distance, self.high)
        angles = list(CONTINUOUS_JOINT_INDICES)
        low[angles] = center[angles] - min(distance, math.pi)
        high[angles] = center[angles] + min(distance, math.pi)
        return self._into_bounds(self.rng.uniform(low, high, size=(n, STATE_DIMENSION)))

    # -- metrics and persistence ---------------------------------------------------------------

    def begin_mission(self) -> None:
        self.sampler_time_s = 0.0
        self.carve_time_s = 0.0
        # Under the arm rules: time spent estimating carved_fraction (its trace is a metric).
        self.estimate_time_s = 0.0
        self._statistics_at_start = self.carver.statistics.copy()
        self._arm_statistics_at_start = [carver.statistics.copy() for carver in self.arm_carvers]
        self.carved_trace: list[tuple[int, float]] = [(0, self.carved_fraction)]

    def on_iteration(self, iteration: int) -> None:
        """Record the carved fraction every ``TRACE_EVERY`` iterations (for plots)."""
        if iteration % TRACE_EVERY == 0:
            self.carved_trace.append((iteration, self.carved_fraction))

    @property
    def carved_fraction(self) -> float:
        """Share of the configuration space's volume the sampler never draws.

        Base rules: exactly the base tree's removed share. Arm rules: one minus the base tree's
        free share times the share of its proposals that no arm region holds, the latter
        estimated from ``ESTIMATE_SAMPLES`` proposals of a random stream of its own (standard
        error at most 0.011, about 0.002-0.008 at the shares seen; re-estimated after an arm
        region changed, not after each base carve, which moves it far less).
        """
        if not self._arm_regions:
            return 1.0 - float(self.tree.free_fraction)
        return 1.0 - float(self.tree.free_fraction) * (1.0 - self._arm_rejected_share())

    @property
    def base_carved_fraction(self) -> float:
        """Share of the volume the base tree has carved (exact)."""
        return 1.0 - float(self.tree.free_fraction)

    def _arm_rejected_share(self) -> float:
        """Estimated share of the base tree's proposals that an arm region holds."""
        state = tuple(region.mutation_count for region, _ in self._arm_regions)
        if self._estimate is not None and self._estimate[0] == state:
            return self._estimate[1]
        began = time.perf_counter()
        rng = self._estimate_rng
        q = rng.uniform(self.low, self.high, size=(ESTIMATE_SAMPLES, STATE_DIMENSION))
        q[:, self.tracked_dimensions] = self.tree.sample(ESTIMATE_SAMPLES, rng)
        share = 1.0 - float(self._free_of_arm_regions(q).mean())
        self._estimate = (state, share)
        self.estimate_time_s += time.perf_counter() - began
        return share

    def mission_metrics(self) -> dict[str, Any]:
        self.flush()
        now = self.carver.statistics
        before = self._statistics_at_start
        metrics = {
            "carved_fraction": self.carved_fraction,
            "carved_trace": [list(point) for point in self.carved_trace],
            "carves": now.carves - before.carves,
            "carves_skipped": now.skipped - before.skipped,
            "voxels_carved": now.voxels_removed - before.voxels_removed,
            "sampler_time_s": self.sampler_time_s,
            "carve_time_s": self.carve_time_s,
            "carve_mode": self.options.carve,
        }
        if self._arm_regions:
            metrics["base_carved_fraction"] = self.base_carved_fraction
            metrics["estimate_time_s"] = self.estimate_time_s
        if self.arm_obstacles is not None:
            metrics["known_boxes"] = len(self.arm_obstacles)
        if self.arm_trees:
            metrics["arm_trees"] = [
                {"joints": list(carver.options.joints), "links": list(carver.links),
                 **_statistics_since(carver.statistics, start),
                 "removed_fraction": 1.0 - float(carver.tree.free_fraction),
                 "nodes": carver.tree.node_count, "bytes": carver.tree.nbytes}
                for carver, start in zip(self.arm_carvers, self._arm_statistics_at_start)]
        return metrics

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
        """What saved knowledge must match: world, robot, tracked dimensions, depth, carve rule
        and margin, and under ``arm-cells`` each arm tree's dimension and depth.

        ``key=value`` fields joined by ``;``. The world's seed and room count are there for
        the message that refuses a tree (its hash already tells worlds apart).
        """
        o = self.options
        signature = (f"world={self.world.signature()};world_seed={self.world.seed};rooms={self.world.room_count};"
                     f"robot={robot_signature()};tracked={','.join(o.tracked)};"
                     f"depth={o.depth};carve={o.carve};margin={o.safety_margin}")
        if o.active_arm_trees:
            signature += ";arm=" + ",".join(f"{t.dimension}x{t.depth}" for t in o.active_arm_trees)
        return signature

    def save_tree(self, path: str | os.PathLike) -> None:
        """Write what was learned atomically, stamped with :meth:`signature`: the base tree as
        a plain tree file under the base rules, every tree (and the known boxes) in one
        knowledge file (:mod:`shrink_sampler.carving.knowledge_files`) under the arm rules."""
        self.flush()
        if not self._arm_regions:
            self.tree.save(path, signature=self.signature())
            return
        boxes = self.arm_obstacles.to_json() if self.arm_obstacles is not None else None
        save_trees(path, self.signature(), self._named_trees(), boxes)

    def _named_trees(self) -> list[NamedTree]:
        arm = zip(self.options.active_arm_trees, self.arm_trees)
        return [NamedTree(BASE_TREE_NAME, tuple(self.options.tracked), self.tree)] + [
            NamedTree(_arm_tree_name(t), t.joints, tree) for t, tree in arm]

    def load_tree(self, path: str | os.PathLike) -> None:
        """Replace the trees by those saved for this very world, robot, resolution and rule.

        Raises
        ------
        ValueError
            When the file is damaged or was saved for something else (the message says what,
            e.g. "saved for world seed 41 (6 rooms), this is world seed 42 (6 rooms)", or a base
            rule's file for an arm rule); the current trees are then left untouched.
        """
        knowledge_file = is_knowledge_file(path)
        carve = self.options.carve
        if self._arm_regions and not knowledge_file:
            raise FileFormatError(f"{path} holds a base-only sample space (one tree over base x and y, saved with "
                             f"--carve contact or obstacle); --carve {carve} needs a knowledge file saved with "
                             f"--carve {carve}, which holds what it learnt of the arm too")
        if not self._arm_regions and knowledge_file:
            raise FileFormatError(f"{path} is a knowledge file of an arm carve rule (it learnt the arm too); "
                             f"--carve {carve} loads the base tree files that rule saves")
        boxes = None
        if not self._arm_regions:
            tree = SampleSpaceTree.load(path)
            saved, trees = tree.signature, [tree]
        else:
            saved, named, boxes = load_trees(path)
        mismatch = signature_mismatch(saved, self.signature())
        if mismatch is not None:
            raise FileFormatError(f"the sample space in {path} was saved for {mismatch}")
        known = None
        if self._arm_regions:
            expected = [(n.name, n.joints) for n in self._named_trees()]
            if [(n.name, n.joints) for n in named] != expected:
                raise FileFormatError(f"{path} holds the trees {[(n.name, n.joints) for n in named]}, not {expected}")
            trees = [n.tree for n in named]
            if (boxes is not None) != (self.arm_obstacles is not None):
                raise FileFormatError(f"{path} {'holds' if boxes is not None else 'lacks'} the known boxes of the arm "
                                 f"rule; --carve {carve} {'keeps none' if boxes is not None else 'needs them'}")
            if boxes is not None:
                known = KnownArmObstacles.from_json(boxes, self.options.safety_margin, str(path))
        for tree, current in zip(trees, [self.tree] + self.arm_trees):
            if not (np.array_equal(tree.low, current.low) and np.array_equal(tree.high, current.high)
                    and tree.depth == current.depth):
                raise FileFormatError(f"the sample space in {path} covers {tree.low.tolist()}..{tree.high.tolist()} at "
                                 f"depth {tree.depth}, not {current.low.tolist()}..{current.high.tolist()} at depth "
                                 f"{current.depth}")
        if trees[0].free_volume <= 0:
            raise FileFormatError(f"the sample space in {path} has no free space left")
        self.tree, self.arm_trees = trees[0], trees[1:]
        if known is not None:
            self.arm_obstacles = known
        self._make_carver()
        self.begin_mission()


#: Name of the base tree in a knowledge file.
BASE_TREE_NAME = "base"


class SavedKnowledge:
    """What a saved file of learned knowledge says: which configurations are carved.

    Made by :func:`load_knowledge`; holds the file's trees, each over some joints, and under
    the ``arm`` rule the boxes it knows.

    Attributes
    ----------
    signature : str
        What the knowledge was saved for (world, robot, resolution, carve rule).
    trees : list of NamedTree
    arm_obstacles : KnownArmObstacles or None
        The ``arm`` rule's known boxes (None under the other rules).
    """

    def __init__(self, signature: str, trees: list[NamedTree], arm_obstacles: KnownArmObstacles | None = None) -> None:
        self.signature = signature
        self.trees = trees
        self.arm_obstacles = arm_obstacles
        self._membership = [(named.tree, np.array([JOINT_NAMES.index(j) for j in named.joints]))
                            for named in trees]
        if arm_obstacles is not None:
            self._membership.append((arm_obstacles, np.arange(arm_obstacles.d)))

    @property
    def carve(self) -> str:
        """The carve rule the knowledge was learnt with."""
        return signature_fields(self.signature).get("carve", "?")

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        """Which configurations q (n, 7) the sampler that saved this will never draw; (n,) bool.

        Raises
        ------
        ValueError
            For a wrong shape, or a configuration outside the trees' bounds (the message names
            the row).
        """
        return _carved_in_any(self._membership, q)


def signature_fields(signature: str) -> dict[str, str]:
    """The ``key=value`` fields of a :meth:`ShrinkingSampling.signature`."""
    return dict(part.split("=", 1) for part in signature.split(";") if "=" in part)


def load_knowledge(path: str | os.PathLike) -> SavedKnowledge:
    """Read what a shrinking sampler saved (``--save-tree``), under any carve rule.

    Parameters
    ----------
    path : path-like
        A base tree file (rules ``contact``, ``obstacle``) or a knowledge file (``arm``,
        ``arm-cells``).

    Returns
    -------
    SavedKnowledge
        ``load_knowledge(path).is_carved(q)`` says, for configurations q (n, 7), which the
        sampler will never draw.

    Raises
    ------
    ValueError
        When the file is damaged or is no saved knowledge.
    """
    if is_knowledge_file(path):
        signature, trees, boxes = load_trees(path)
        known = None
        if boxes is not None:
            margin = signature_fields(signature).get("margin", "")
            try:
                margin_m = float(margin)
            except ValueError:
                raise ValueError(f"{path} holds known boxes but its signature has no valid safety margin "
                                 f"(margin={margin!r})") from None
            known = KnownArmObstacles.from_json(boxes, margin_m, str(path))
        return SavedKnowledge(signature, trees, known)
    tree = SampleSpaceTree.load(path)
    joints = signature_fields(tree.signature).get("tracked")
    if joints is None or any(j not in JOINT_NAMES for j in joints.split(",")) or len(joints.split(",")) != tree.d:
        raise ValueError(f"{path} is a sample space tree, but not one a shrinking sampler saved "
                         f"(its signature {tree.signature!r} names no tracked joints)")
    return SavedKnowledge(tree.signature, [NamedTree(BASE_TREE_NAME, tuple(joints.split(",")), tree)])


def _arm_tree_name(options: ArmCarvingOptions) -> str:
    return f"arm{options.dimension}"


def _statistics_since(now: ArmCarvingStatistics, before: ArmCarvingStatistics) -> dict[str, int]:
    return {name: getattr(now, name) - getattr(before, name) for name in now.__dataclass_fields__}


def _carved_in_any(membership: list[tuple[SampleSpaceTree, np.ndarray]], q: np.ndarray) -> np.ndarray:
    """(n,) bool: configurations q (n, 7) that some tree has carved (over its columns)."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != STATE_DIMENSION:
        raise ValueError(f"configurations must have shape (n, {STATE_DIMENSION}) in the order {JOINT_NAMES}, "
                         f"got shape {q.shape}")
    carved = np.zeros(q.shape[0], dtype=bool)
    for tree, columns in membership:
        carved |= ~tree.is_free(q[:, columns])
    return carved


class _FreeDraws:
    """Configurations free in every tree, handed out one at a time from proposal batches.

    Like :class:`BufferedSampler` for several trees: ``propose(n)`` gives n configurations
    (n, 7), i.i.d. uniform over the first tree's free part times a box; those another tree
    has carved are dropped, which leaves the rest uniform over what every tree leaves. After
    a carve the remaining rows are re-checked, against the trees that changed since the batch
    was proposed, before they are handed out, in chunks of ``check_size``; after a restore
    they are discarded.
    """

    def __init__(self, propose, membership: list[tuple[SampleSpaceTree, np.ndarray]], batch_size: int,
                 check_size: int = 128) -> None:
        self._propose = propose
        self._membership = membership
        self.batch_size = int(batch_size)
        self.check_size = int(check_size)
        self._rows: list[np.ndarray] = []  # remaining configurations, next one last
        self._fresh = 0  # how many rows at the end of _rows were checked since the last carve
        self._changed: set[int] = set()  # trees carved since the batch was proposed
        self._trees = [tree for tree, _ in membership]
        self._state = self._tree_state()
        self._mutations = self._mutation_total()

    def _mutation_total(self) -> int:
        # Counts only grow, so their sum changes exactly when one does: the cheap test per draw.
        total = 0
        for tree in self._trees:
            total += tree.mutation_count
        return total

    def _tree_state(self) -> list[tuple[int, int]]:
        return [(tree.mutation_count, tree.grow_count) for tree, _ in self._membership]

    def _free(self, q: np.ndarray, trees) -> np.ndarray:
        free = np.ones(q.shape[0], dtype=bool)
        for k in trees:
            tree, columns = self._membership[k]
            free &= tree.is_free(q[:, columns])
        return free

    def draw(self) -> np.ndarray:
        """One configuration (7,), a fresh array. Raises NoFreeSpaceError when nothing is free."""
        mutations = self._mutation_total()
        if mutations != self._mutations:
            self._mutations = mutations
            state = self._tree_state()
            changed = [k for k, (now, then) in enumerate(zip(state, self._state)) if now != then]
            if any(state[k][1] != self._state[k][1] for k in changed):
                self._rows = []  # restored space must become reachable: start afresh
            self._changed.update(changed)
            self._fresh = 0
            self._state = state
        rows = self._rows
        empty = 0
        while self._fresh == 0:
            if not rows:
                batch = self._propose(self.batch_size)
                # Fresh proposals are free in the first tree by construction.
                rows = self._rows = list(batch[self._free(batch, range(1, len(self._membership)))][::-1])
                self._fresh = len(rows)
                self._changed = set()
                empty = empty + 1 if not rows else 0
                if empty >= EMPTY_BATCHES:
                    raise NoFreeSpaceError(f"{EMPTY_BATCHES} batches of {self.batch_size} proposals held no "
                                           "configuration free in every tree")
                continue
            chunk = np.array(rows[-self.check_size:])
            del rows[-self.check_size:]
            keep = chunk[self._free(chunk, sorted(self._changed))]
            rows.extend(keep)
            self._fresh = len(keep)
        self._fresh -= 1
        return rows.pop()
