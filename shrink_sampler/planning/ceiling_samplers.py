"""Ceiling samplers: measuring sticks for what a shrinking sampler could ever reach, NOT planners to use.

Each ceiling knows, for free, something no sampler can know without paying for it: it checks
every draw in a pybullet scene of its own and hands out only the states its rule accepts. Its
reduction in rejected nodes against uniform is the most that a sampler learning that much
could achieve, so a shrinking sampler's gain can be read as a share of it. Its own checks are
what it knows, not what planning costs: they are kept out of the planner's
``collision_checks`` (another scene) and out of ``planning_time_s`` / ``planning_cpu_s``
(:class:`~shrink_sampler.planning.mission_planner.OffTheClock`), and counted in the mission's
``ceiling_checks``, ``ceiling_time_s`` and ``ceiling_cpu_s`` instead. For the same reason a
ceiling runs on iteration budgets only (the planner refuses a time budget).

The ceilings (``CEILING_RULES``), beside ``oracle`` (the base's whole obstacle region carved up
front, :meth:`shrink_sampler.carving.knowledge.ShrinkingSampling.oracle`):

- ``arm-oracle`` rejects every state whose base, lower arm, forearm or wrist link collides with
  a world box (wall, perimeter wall or lintel): all that a 6-D carving over (x, y, yaw,
  shoulder, elbow, wrist pitch) could ever learn. The hand (moved by the wrist roll as well)
  and self-collisions are ignored: the arm links alone do not prove them.
- ``valid-oracle`` rejects every state that collides at all, self-collisions included:
  perfect knowledge of C-free.

How they draw: by rejection. Proposals come from a :class:`ShrinkingSampling` that carves
nothing and learns nothing, so they are distributed exactly as the shrinking sampler's draws
over an uncarved space (uniform over ``configuration_bounds``; uniform in the box of
``draw_near``, wrapped on angles and clipped to the bounds; normal around the mean for
``draw_gaussian``); a rejected proposal is redrawn. The fallbacks are those of
:class:`ShrinkingSampling`, with "the box holds no free space" read as "``near_tries``
proposals in it were all rejected": ``draw_gaussian`` gives up after ``GAUSSIAN_TRIES``
rejected normal draws and falls back to ``draw_near(mean, 3 * std)``, which falls back to
``draw``. ``draw`` itself never falls back: after ``max_draws`` rejected proposals in a row it
raises :class:`NoAcceptableStateError` (a world that leaves no, or almost no, acceptable state).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from shrink_sampler.carving.knowledge import ShrinkingSampling
from shrink_sampler.carving.sampler_core import GAUSSIAN_TRIES, DrawChain
from shrink_sampler.collision.bullet_scene import BulletScene, BulletSceneOptions
from shrink_sampler.collision.reports import CollisionReport
from shrink_sampler.errors import ConfigurationError
from shrink_sampler.robot.model import LINK_GROUPS, link_group
from shrink_sampler.world import World


@dataclass(frozen=True)
class CeilingRule:
    """Which collisions make a ceiling reject a state.

    Attributes
    ----------
    box_groups : frozenset of str
        Link groups (:func:`shrink_sampler.robot.model.link_group`) whose contact with a world
        box rejects the state.
    self_collisions : bool
        Whether two robot links touching rejects it (the ceiling's scene checks them only then).
    """

    box_groups: frozenset[str]
    self_collisions: bool

    def rejects(self, reports: list[CollisionReport]) -> bool:
        """True when one of the collision reports of a state is one this rule rejects it for."""
        for report in reports:
            if report.is_self_collision:
                if self.self_collisions:
                    return True
            elif link_group(report.robot_link) in self.box_groups:
                return True
        return False


#: The ceiling samplers by name (their names in ``shrink_sampler.planning.runs.SAMPLERS``).
CEILING_RULES: dict[str, CeilingRule] = {
    "arm-oracle": CeilingRule(box_groups=frozenset({"base", "arm"}), self_collisions=False),
    "valid-oracle": CeilingRule(box_groups=frozenset(LINK_GROUPS.values()), self_collisions=True),
}


class NoAcceptableStateError(ValueError):
    """A ceiling found no state its rule accepts in ``max_draws`` uniform draws in a row."""


@dataclass(frozen=True)
class CeilingSamplingOptions:
    """Options of :class:`CeilingSampling`.

    Attributes
    ----------
    max_draws : int
        Uniform proposals rejected in a row after which ``draw`` raises
        :class:`NoAcceptableStateError`. The default is far beyond what a generated world
        needs: about two in three uniform states are accepted in world 41.
    near_tries : int
        Proposals in the box of ``draw_near`` before it falls back to ``draw``.
    """

    max_draws: int = 100_000
    near_tries: int = 100

    def __post_init__(self) -> None:
        for name in ("max_draws", "near_tries"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ConfigurationError(f"{name} must be a positive integer, got {value!r}")


class CeilingSampling(DrawChain):
    """A ceiling sampler: rejection sampling against a pybullet scene of its own (a measuring stick).

    Parameters
    ----------
    world : World
    ceiling : str
        A key of ``CEILING_RULES``: ``"arm-oracle"`` or ``"valid-oracle"``; also its ``name``.
    options : CeilingSamplingOptions, optional
    rng : numpy.random.Generator
        The only source of randomness of every draw.

    Notes
    -----
    Implements the draw protocol of :class:`~shrink_sampler.carving.sampler_core.DrawChain`
    (its fallbacks included), the planner's ``SamplingStrategy`` (plug it in like
    ``ShrinkingSampling``) and
    ``OffTheClock``: ``excluded_time_s`` and ``excluded_cpu_s`` are the wall and CPU seconds of
    its own checks this mission. ``on_collision`` learns nothing. Close it (or use it as a
    context manager) to disconnect its scene early; otherwise that happens when it is collected.
    """

    def __init__(self, world: World, ceiling: str, options: CeilingSamplingOptions | None = None, *,
                 rng: np.random.Generator) -> None:
        if ceiling not in CEILING_RULES:
            raise ConfigurationError(f"ceiling must be one of {list(CEILING_RULES)}, got {ceiling!r}")
        self.name = ceiling
        self.rule = CEILING_RULES[ceiling]
        self.world = world
        self.options = options or CeilingSamplingOptions()
        # Validates rng too; never told of a collision, so it stays uncarved: a plain proposal.
        self.proposal = ShrinkingSampling(world, rng=rng, name=f"{ceiling} proposal")
        self.scene = BulletScene(world, BulletSceneOptions(self_collisions=self.rule.self_collisions))
        self.samplers_allocated = 0
        self.begin_mission()

    # -- the rule ------------------------------------------------------------------------------

    def accepts(self, q: np.ndarray) -> bool:
        """Whether the ceiling hands out configuration q (7,): one check of its own scene, counted."""
        began, cpu_began = time.perf_counter(), time.process_time()
        reports = self.scene.collisions(q)
        self.excluded_cpu_s += time.process_time() - cpu_began
        self.excluded_time_s += time.perf_counter() - began
        self.ceiling_checks += 1
        if self.rule.rejects(reports):
            self.ceiling_rejections += 1
            return False
        return True

    # -- drawing (see the module docstring for the fallbacks) ----------------------------------

    def draw(self) -> np.ndarray:
        """One configuration (7,), uniform over the states the rule accepts.

        Raises
        ------
        NoAcceptableStateError
            After ``max_draws`` rejected proposals in a row.
        """
        for _ in range(self.options.max_draws):
            q = self.proposal.draw().copy()  # a row of the proposal's batch: copied before it is reused
            if self.accepts(q):
                return q
        raise NoAcceptableStateError(
            f"the {self.name} sampler rejected {self.options.max_draws} uniform draws in a row: world "
            f"{self.world.signature()} leaves no (or almost no) state it accepts")

    def _try_near(self, center: np.ndarray, distance: float) -> np.ndarray | None:
        """An accepted configuration (7,) uniform in the box of half-width ``distance`` around
        ``center`` (as ``ShrinkingSampling.draw_near``); None after ``near_tries`` rejections."""
        for _ in range(self.options.near_tries):
            q = self.proposal.draw_near(center, distance)
            if self.accepts(q):
                return q
        return None

    def _try_gaussian(self, mean: np.ndarray, std: float) -> np.ndarray | None:
        """An accepted configuration (7,), normal around ``mean`` (as ``ShrinkingSampling.draw_gaussian``);
        None after ``GAUSSIAN_TRIES`` rejections."""
        for _ in range(GAUSSIAN_TRIES):
            q = self.proposal.draw_gaussian(mean, std)
            if self.accepts(q):
                return q
        return None

    # -- the planner's hooks -------------------------------------------------------------------

    def on_collision(self, reports: list[CollisionReport]) -> None:
        """Learns nothing: a ceiling knows its region from the start."""

    def begin_mission(self) -> None:
        self.sampler_time_s = 0.0
        self.excluded_time_s = 0.0
        self.excluded_cpu_s = 0.0
        self.ceiling_checks = 0
        self.ceiling_rejections = 0

    def on_iteration(self, iteration: int) -> None:
        """Nothing to record per iteration."""

    def mission_metrics(self) -> dict[str, Any]:
        """The ceiling's own work this mission, and the sampler's time without it.

        ``ceiling_checks`` configurations checked in its own scene, ``ceiling_rejections`` of
        them rejected, ``ceiling_time_s`` / ``ceiling_cpu_s`` the wall and CPU seconds of those
        checks; ``sampler_time_s`` is the state samplers' time (as for the shrinking sampler)
        minus ``ceiling_time_s``, so that it stays a part of ``planning_time_s``.
        """
        return {
            "ceiling_checks": self.ceiling_checks,
            "ceiling_rejections": self.ceiling_rejections,
            "ceiling_time_s": self.excluded_time_s,
            "ceiling_cpu_s": self.excluded_cpu_s,
            "sampler_time_s": self.sampler_time_s - self.excluded_time_s,
        }

    def close(self) -> None:
        """Disconnect the ceiling's scene (idempotent)."""
        self.scene.close()

    def __enter__(self) -> CeilingSampling:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
