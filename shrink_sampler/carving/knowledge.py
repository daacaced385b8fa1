"""What the shrinking sampler knows, in numpy: where the robot certainly collides, and draws from the rest.

Data flow: the validity checker reports every collision to :meth:`ShrinkingSampling.on_collision`;
the carve rule (:mod:`shrink_sampler.carving.carve_rules`, one table of them) carves base
collisions into a :class:`SampleSpaceTree` over the tracked dimensions (the *base tree*) and may
keep a region of its own (``arm``: configurations that certainly put an arm link into a known
box). Every draw goes through the :class:`~shrink_sampler.carving.sampler_core.SamplerCore`
(tracked dimensions from the tree, the others uniformly, rejected while a rule's region holds
them). The tree belongs to the :class:`ShrinkingSampling` object, not to a sampler or a planner,
so it outlives both and carries over between missions. OMPL sees this object through
:mod:`shrink_sampler.ompl_adapter.state_sampler`, which only converts states to arrays and back;
nothing here imports OMPL or pybullet.

The pieces: learning dispatch (the rule), the draws (the core), metrics and trace
(:mod:`~shrink_sampler.carving.knowledge_metrics`), files
(:mod:`~shrink_sampler.carving.knowledge_store`), the plotting mask
(:mod:`~shrink_sampler.carving.base_mask`); this module wires them.
"""

from __future__ import annotations

import dataclasses
import os
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from shrink_sampler.carving.arm_obstacles import MAX_ARM_SAFETY_MARGIN
from shrink_sampler.carving.base_carving import ARM_CARVE_MODES, BASE_CARVE_MODES, BaseCarvingOptions
from shrink_sampler.carving.base_mask import carved_base_mask
from shrink_sampler.carving.carve_rules import RuleContext, carve_rule_names, make_rule
from shrink_sampler.carving.experience import ExperienceDraws, ExperienceMemory
from shrink_sampler.carving.knowledge_metrics import ESTIMATE_SAMPLES, TRACE_EVERY, KnowledgeMetrics
from shrink_sampler.carving.knowledge_store import (
    BASE_TREE_NAME,
    RETIRED_CARVE,
    RETIRED_MESSAGE,
    SavedKnowledge,
    checked_configurations,
    load_into,
    load_knowledge,
    robot_signature,
    save_knowledge,
    signature_fields,
    signature_mismatch,
)
from shrink_sampler.carving.sampler_core import GAUSSIAN_TRIES, NEAR_BATCH, NEAR_TRIES, SamplerCore
from shrink_sampler.collision.reports import CollisionReport, ObstacleFootprint
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.robot.model import CONTINUOUS_JOINT_INDICES, JOINT_NAMES, STATE_DIMENSION, configuration_bounds
from shrink_sampler.tree.buffered_sampler import EMPTY_BATCHES
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.validation import require_number
from shrink_sampler.world import World
from shrink_sampler.world.changes import Changes

__all__ = ["ShrinkingSampling", "ShrinkingSamplingOptions", "SavedKnowledge", "load_knowledge", "robot_signature",
           "signature_fields", "signature_mismatch", "BASE_TREE_NAME", "GAUSSIAN_TRIES", "NEAR_TRIES",
           "NEAR_BATCH", "EMPTY_BATCHES", "TRACE_EVERY", "ESTIMATE_SAMPLES"]


@dataclass(frozen=True)
class ShrinkingSamplingOptions:
    """Options of :class:`ShrinkingSampling`.

    Attributes
    ----------
    carve : str
        What a collision removes: a rule of :data:`~shrink_sampler.carving.carve_rules.CARVE_RULES`.
        Built in: ``contact`` and ``obstacle`` (base rules of
        :mod:`shrink_sampler.carving.base_carving`); ``arm``: base collisions by ``obstacle``, and
        every configuration that certainly puts an arm link into a box any collision revealed
        (:mod:`shrink_sampler.carving.arm_obstacles`). The default, ``obstacle``, was chosen by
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
    experience_share : float in [0, 1)
        Probability that a draw comes from near a state an earlier mission's solution passed
        (:mod:`shrink_sampler.carving.experience`; the states are given by
        :meth:`ShrinkingSampling.remember_path`); the rest are uniform over what is left, which
        keeps probabilistic completeness and asymptotic optimality. 0 (the default): off, and
        the draws are exactly those without the feature.
    """

    carve: str = "obstacle"
    tracked: tuple[str, ...] = ("base_x", "base_y")
    depth: int = 9
    batch_size: int = 2048
    safety_margin: float = 0.005
    experience_share: float = 0.0

    def __post_init__(self) -> None:
        share = require_number("experience_share", self.experience_share)
        if not 0.0 <= share < 1.0:
            raise ConfigurationError(f"experience_share must lie in [0, 1) (a uniform share must remain), "
                                     f"got {self.experience_share!r}")
        unknown = [name for name in self.tracked if name not in JOINT_NAMES]
        if unknown:
            raise ConfigurationError(f"tracked dimensions {unknown} do not exist; the space has {list(JOINT_NAMES)}")
        if len(set(self.tracked)) != len(self.tracked):
            raise ConfigurationError(f"tracked dimensions repeat: {list(self.tracked)}")
        if "base_x" not in self.tracked or "base_y" not in self.tracked:
            raise ConfigurationError(f"tracked dimensions must include base_x and base_y (base collisions are "
                                     f"carved in them), got {list(self.tracked)}")
        if isinstance(self.batch_size, bool) or not isinstance(self.batch_size, int) or self.batch_size < 1:
            raise ConfigurationError(f"batch_size must be a positive integer, got {self.batch_size!r}")
        if self.carve == RETIRED_CARVE:
            raise ConfigurationError(RETIRED_MESSAGE)
        if self.carve not in carve_rule_names():
            raise ConfigurationError(f"carve mode must be one of {carve_rule_names()}, got {self.carve!r}")
        BaseCarvingOptions(mode=self.base_carve, safety_margin=self.safety_margin)
        if self.carve in ARM_CARVE_MODES and self.safety_margin >= MAX_ARM_SAFETY_MARGIN:
            raise ConfigurationError(f"safety_margin must stay below {MAX_ARM_SAFETY_MARGIN} m for arm certificates "
                                     f"(walls are 0.1 m thick), got {self.safety_margin}")

    @property
    def base_carve(self) -> str:
        """The base rule closest to ``carve`` (``obstacle`` for every rule but ``contact``)."""
        return self.carve if self.carve in BASE_CARVE_MODES else "obstacle"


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
            raise ConfigurationError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        self.world = world
        self.options = options or ShrinkingSamplingOptions()
        self.rng = rng
        self.tracked_dimensions = np.array([JOINT_NAMES.index(n) for n in self.options.tracked])
        self.low, self.high = configuration_bounds(world.bounds)
        tree = SampleSpaceTree(self.low[self.tracked_dimensions], self.high[self.tracked_dimensions],
                               self.options.depth,
                               periodic=[int(d) in CONTINUOUS_JOINT_INDICES for d in self.tracked_dimensions])
        self.experience_memory = ExperienceMemory(STATE_DIMENSION, CONTINUOUS_JOINT_INDICES)
        self.rule, self.core = self._make_rule(tree)
        self.samplers_allocated = 0
        self._metrics = KnowledgeMetrics(self)
        self.begin_mission()

    def _make_rule(self, tree: SampleSpaceTree, state: dict[str, Any] | None = None, where: str = ""):
        """A rule (given ``state``) and a core bound to ``tree``; nothing of self changes."""
        context = RuleContext(tree, tuple(self.options.tracked), self.world, self.options.safety_margin)
        rule = make_rule(self.options.carve, context)
        if state is not None:
            rule.from_state(state, where)
        core = SamplerCore(tree, self.low, self.high, self.tracked_dimensions, CONTINUOUS_JOINT_INDICES,
                           self.rng, self.options.batch_size, [rule])
        if self.options.experience_share > 0.0:
            core.experience = ExperienceDraws(core, self.experience_memory, self.options.experience_share)
        return rule, core

    @property
    def tree(self) -> SampleSpaceTree:
        """The base tree (replaced by :meth:`load_tree`: never hold on to it across that)."""
        return self.core.tree

    @property
    def carver(self):
        """The rule's :class:`~shrink_sampler.carving.base_carving.BaseCarver` (base collisions)."""
        return self.rule.carver

    @property
    def arm_obstacles(self):
        """The ``arm`` rule's known boxes (None under the other rules)."""
        return getattr(self.rule, "arm_obstacles", None)

    @property
    def samples_drawn(self) -> int:
        return self.core.samples_drawn

    @classmethod
    def oracle(cls, world: World, options: ShrinkingSamplingOptions | None = None, *,
               rng: np.random.Generator) -> ShrinkingSampling:
        """The ceiling of the base rules: the base's whole obstacle region carved up front.

        Every box that reaches below the base's top is carved from the world's known
        geometry (``obstacle`` rule, same safety margin) before the first mission. Under a rule
        with a region of its own, that region then learns as usual.
        """
        knowledge = cls(world, options, rng=rng, name="oracle")
        knowledge.carve_known_obstacles()
        knowledge.knows_world = True
        return knowledge

    #: Whether the whole base obstacle region is carved from the world's geometry (the oracle):
    #: :meth:`follow_world` then carves the boxes an edit adds at once.
    knows_world = False

    def carve_known_obstacles(self, box_ids: tuple[str, ...] | None = None) -> int:
        """Carve the footprint of every base obstacle of the world (or of those ``box_ids``), each
        justified by its box; returns voxels removed."""
        removed = 0
        height = self.carver.options.base_height
        wanted = None if box_ids is None else set(box_ids)
        for box_id, box in zip(self.world.box_ids, self.world.boxes):
            # The boxes reaching below the base's top (base_obstacle_boxes), in the world's order.
            if box.z_min < height and (wanted is None or box_id in wanted):
                removed += self.carver.carve_footprint(ObstacleFootprint.of_box(box), box_id)
        self.begin_mission()
        return removed

    # -- world edits ---------------------------------------------------------------------------

    def follow_world(self, world: World) -> int:
        """Make the knowledge fit ``world``, an edited stage of :attr:`world` (boxes matched by id).

        What a removed or moved box alone justified is free again (the base tree's restore);
        every other carved region stays; the arm rule forgets the boxes that are gone or moved
        and renames the rest to their indices in ``world``. Buffered draws are drawn afresh
        when anything was freed (the tree's and the known boxes' ``grow_count``), so freed
        space is drawn again from the next draw on. New and moved boxes are learnt from their
        collisions, as in a static world (the oracle carves them at once). A registered rule
        with a region of its own follows through its ``follow_world(world)``, called before the
        knowledge moves on. Returns the base voxels freed.

        Raises
        ------
        ConfigurationError
            For a world with other bounds (another floor), or a rule with a region of its own
            and no ``follow_world``.
        """
        from shrink_sampler.carving.base_provenance import report_name_mapping
        from shrink_sampler.world.edits import world_difference

        if not isinstance(world, World):
            raise ConfigurationError(f"world must be a World, got {type(world).__name__}")
        if tuple(world.bounds) != tuple(self.world.bounds):
            raise ConfigurationError(f"an edited world keeps its floor: bounds {tuple(self.world.bounds)}, "
                                     f"got {tuple(world.bounds)}")
        if self.rule.rejects and self.arm_obstacles is None and not hasattr(self.rule, "follow_world"):
            raise ConfigurationError(f"the {self.options.carve} rule keeps a region of its own and has no "
                                     f"follow_world(world): its knowledge cannot follow a world edit")
        difference = world_difference(self.world, world)
        before_ids = self.world.box_ids
        freed = self.carver.follow_world(world)
        if self.arm_obstacles is not None:
            self.arm_obstacles.follow_renames(report_name_mapping(before_ids, world.box_ids,
                                                                  difference.removed_boxes))
        if hasattr(self.rule, "follow_world"):
            self.rule.follow_world(world)
        self.world = world
        if hasattr(self.rule, "context"):
            self.rule.context = dataclasses.replace(self.rule.context, world=world)
        self._metrics.forget_estimate()
        if self.knows_world and difference.added_boxes:
            self.carve_known_obstacles(difference.added_boxes)
        self.begin_mission()
        return freed

    def forget_all(self, world: World) -> None:
        """Throw every learnt region away and start afresh in ``world`` (the baseline to
        :meth:`follow_world`; the oracle carves the new world's obstacles again)."""
        if not isinstance(world, World):
            raise ConfigurationError(f"world must be a World, got {type(world).__name__}")
        if tuple(world.bounds) != tuple(self.world.bounds):
            raise ConfigurationError(f"an edited world keeps its floor: bounds {tuple(self.world.bounds)}, "
                                     f"got {tuple(world.bounds)}")
        self.world = world
        old = self.tree
        tree = SampleSpaceTree(old.low, old.high, self.options.depth, periodic=list(old.periodic))
        self.experience_memory = ExperienceMemory(STATE_DIMENSION, CONTINUOUS_JOINT_INDICES)  # paths too
        rule, core = self._make_rule(tree)
        core.samples_drawn = self.core.samples_drawn
        self.rule, self.core = rule, core
        self._metrics.forget_estimate()
        if self.knows_world:
            self.carve_known_obstacles()
        self.begin_mission()

    # -- learning ------------------------------------------------------------------------------

    def on_collision(self, reports: list[CollisionReport]) -> None:
        """Collision listener: the rule learns what the reports prove."""
        began = time.perf_counter()
        self.rule.learn(reports)
        self.carve_time_s += time.perf_counter() - began

    def flush(self) -> None:
        """Nothing is queued: every rule learns at once (kept for callers that read final trees)."""

    def remember_path(self, configurations: np.ndarray) -> None:
        """Remember the states of a solved mission's path (n, 7) for experience draws (kept in
        memory only, not in knowledge files; without ``experience_share`` nothing draws from them)."""
        self.experience_memory.remember(checked_configurations(configurations))

    # -- drawing (SamplerCore) -----------------------------------------------------------------

    def draw(self) -> np.ndarray:
        """One configuration (7,), uniform over what the tree and the rule leave.

        Without a rejecting rule the tracked coordinates come from the tree's buffered sampler,
        which re-checks its batch after every carve, and the untracked ones from a batch of plain
        uniform draws; with one, batches of such proposals, less those the rule holds.
        """
        return self.core.draw()

    def draw_near(self, center: np.ndarray, distance: float) -> np.ndarray:
        """One configuration (7,) uniform over the free part of the box of half-width ``distance``.

        Tracked dimensions come from :meth:`SampleSpaceTree.sample_near` (the axis-aligned box
        [center - distance, center + distance], clipped to the bounds, wrapped on angles); the
        others uniformly from the same box; under a rejecting rule, proposals it holds are
        rejected (``NEAR_TRIES`` rounds of ``NEAR_BATCH``). When that box holds no free space
        (or no proposal was free) the sample is drawn uniformly from all free space instead.
        """
        return self.core.draw_near(self._configuration(center, "center"), float(distance))

    def draw_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray:
        """One configuration (7,), normal around ``mean`` with standard deviation ``std`` in every coordinate.

        Draws that fall in carved space are redrawn, up to ``GAUSSIAN_TRIES`` times; then the
        sample falls back to :meth:`draw_near` with distance 3 * std. Coordinates are clipped to
        the bounds, angles wrapped.
        """
        return self.core.draw_gaussian(self._configuration(mean, "mean"), float(std))

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        """Which configurations the sampler will never draw (they certainly collide).

        Parameters
        ----------
        q : (n, 7) float array
            Configurations in ``JOINT_NAMES`` order, inside the bounds (angles may wrap).

        Returns
        -------
        (n,) bool array
            True where the tree or the rule's region has carved the configuration.
        """
        return self.core.is_carved(checked_configurations(q))

    @staticmethod
    def _configuration(q: np.ndarray, what: str) -> np.ndarray:
        """q as a float array (7,); the draws take configurations from outside (any adapter)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (STATE_DIMENSION,):
            raise ConfigurationError(f"{what} must be a configuration of shape ({STATE_DIMENSION},), "
                                     f"got shape {q.shape}")
        return q

    # -- metrics (KnowledgeMetrics) ------------------------------------------------------------

    def begin_mission(self) -> None:
        self._metrics.begin_mission()

    def on_iteration(self, iteration: int) -> None:
        """Record the carved fraction every ``TRACE_EVERY`` iterations (for plots)."""
        self._metrics.on_iteration(iteration)

    @property
    def carved_fraction(self) -> float:
        """Share of the configuration space's volume the sampler never draws.

        Base rules: exactly the base tree's removed share. A rejecting rule: one minus the base
        tree's free share times the share of its proposals that the rule leaves, the latter
        estimated from ``ESTIMATE_SAMPLES`` proposals of a random stream of its own (standard
        error at most 0.011, about 0.002-0.008 at the shares seen; re-estimated after the rule's
        region changed, not after each base carve, which moves it far less).
        """
        return self._metrics.carved_fraction

    @property
    def base_carved_fraction(self) -> float:
        """Share of the volume the base tree has carved (exact)."""
        return 1.0 - float(self.tree.free_fraction)

    def mission_metrics(self) -> dict[str, Any]:
        return self._metrics.mission_metrics()

    def carved_base_mask(self, resolution: int = 400) -> np.ndarray:
        """Which base positions are carved, on a grid over the floor (see :func:`carved_base_mask`)."""
        return carved_base_mask(self.tree, tuple(self.options.tracked), self.world.bounds, resolution)

    # -- files (knowledge_store) ---------------------------------------------------------------

    def signature(self) -> str:
        """What saved knowledge must match: world, robot, tracked dimensions, depth, carve rule
        and margin.

        ``key=value`` fields joined by ``;``. The world's seed and room count are there for
        the message that refuses a tree (its hash already tells worlds apart).
        """
        o = self.options
        return (f"world={self.world.signature()};world_seed={self.world.seed};rooms={self.world.room_count};"
                f"robot={robot_signature()};tracked={','.join(o.tracked)};"
                f"depth={o.depth};carve={o.carve};margin={o.safety_margin}")

    def save_tree(self, path: str | os.PathLike) -> None:
        """Write what was learned atomically, stamped with :meth:`signature`: the base tree as
        a plain tree file when the rule keeps no state, the tree and the rule's state (the known
        boxes) in one knowledge file (:mod:`shrink_sampler.carving.knowledge_files`) otherwise."""
        save_knowledge(self, path)

    def load_tree(self, path: str | os.PathLike, changes: Changes | None = None) -> None:
        """Replace the tree (and the rule's state) by those saved for this very world, robot,
        resolution and rule, or, given ``changes`` (relative to the current world), for the
        world of one of its stages (:meth:`Changes.stage_of`).

        The carved regions' justifications are rebuilt from the file's world
        (:func:`~shrink_sampler.carving.base_provenance.infer_footprint_provenance`, base rules
        ``obstacle`` and ``arm``), and knowledge saved in another stage then follows the edits
        from that stage's world to the current one (:meth:`follow_world`), so what only a box
        absent here justified is free.

        Raises
        ------
        FileFormatError
            When the file is damaged or was saved for something else (the message says what,
            e.g. "saved for world seed 41 (6 rooms), this is world seed 42 (6 rooms)", or a base
            rule's file for an arm rule); the current knowledge is then left untouched.
        ConfigurationError
            For ``changes`` under the ``contact`` rule, whose regions (discs around contact
            points) cannot be told apart by box from the tree alone.
        """
        from shrink_sampler.carving.base_provenance import infer_footprint_provenance

        stages: dict[str, World] = {}
        if changes is not None:
            if self.options.base_carve == "contact":
                raise ConfigurationError("knowledge of the contact rule cannot follow world changes: which box "
                                         "justified each carved disc is not in the file (use --carve obstacle)")
            for mission in (0, *changes.missions):
                stage = changes.world_before(self.world, mission)
                stages.setdefault(stage.signature(), stage)
        tree, state, saved_world = load_into(self, path, tuple(stages))
        world = stages.get(saved_world, self.world) if saved_world != self.world.signature() else self.world
        current = self.world
        self.world = world  # the rule (and its box names) belong to the file's world first
        try:
            rule, core = self._make_rule(tree, state, str(path))
        finally:
            self.world = current
        if self.options.base_carve == "obstacle":
            rule.carver.provenance = infer_footprint_provenance(tree, world, rule.carver.axes, rule.carver.options)
        core.samples_drawn = self.core.samples_drawn
        self.rule, self.core = rule, core
        self._metrics.forget_estimate()
        if world is not current:
            self.world = world
            self.follow_world(current)
        self.begin_mission()
