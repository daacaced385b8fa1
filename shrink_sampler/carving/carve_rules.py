"""Carve rules as plug-ins: what a collision teaches the sampler, one table of them.

A carve rule is made per sampler by a factory ``factory(context) -> rule`` from the
:class:`RuleContext` (the base tree, which joints it tracks, the world, the safety margin). It
learns in two ways, either or both:

- it carves certainly-colliding base positions into ``context.tree`` (``contact`` and
  ``obstacle`` do only this, through :class:`BaseRule`); draws then come from the tree's free
  voxels directly;
- it keeps a region of its own, answered by ``is_carved(q)`` for configurations (n, 7), and sets
  ``rejects = True``: draws then propose from the tree and reject what ``is_carved`` holds
  (``arm`` adds the configurations that certainly put an arm link into a box a collision
  revealed).

The protocol (:class:`CarveRule`): ``learn(reports) -> bool`` (whether anything changed),
``is_carved(q)`` over (n, 7) batches (what the rule removes beyond the base tree),
``mutation_count`` (grows whenever ``is_carved`` may answer True for more configurations; it
must never answer True for fewer without ``grow_count`` growing), ``to_state()`` /
``from_state(state, where)`` (a JSON object saved in the knowledge file; None: nothing beyond the
tree, which is then saved as a plain tree file) and ``metrics()`` (extra mission fields).

Register your own with :func:`register_carve_rule`; ``--carve NAME`` of the CLI then accepts it
(the choices are read from this table when the parser is built)::

    import numpy as np
    from shrink_sampler.carving.carve_rules import BaseRule, register_carve_rule

    class NoHighShoulder(BaseRule):
        '''The obstacle rule, and never a shoulder above 1.2 rad once anything collided.'''
        rejects = True

        def __init__(self, context):
            super().__init__(context, "obstacle")
            self.mutation_count, self.grow_count, self.active = 0, 0, False

        def learn(self, reports):
            changed = super().learn(reports)
            if reports and not self.active:
                self.active, self.mutation_count = True, self.mutation_count + 1
                return True
            return changed

        def is_carved(self, q):
            return np.asarray(q)[:, 3] > 1.2 if self.active else np.zeros(len(q), dtype=bool)

        def to_state(self):
            return {"active": self.active}

        def from_state(self, state, where):
            self.active = bool(state["active"])
            self.mutation_count += 1

    register_carve_rule("no-high-shoulder", NoHighShoulder)

A rule's ``is_carved`` must be sound for the draws to be: every configuration it holds must
certainly collide (or be one you never want drawn).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from shrink_sampler.carving.arm_obstacles import KnownArmObstacles
from shrink_sampler.carving.base_carving import BASE_CARVE_MODES, BaseCarvingOptions
from shrink_sampler.carving.base_provenance import BaseProvenanceCarver
from shrink_sampler.collision.reports import CollisionReport
from shrink_sampler.errors import ConfigurationError, FileFormatError
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world import World

__all__ = ["CarveRule", "RuleContext", "BaseRule", "ArmRule", "CARVE_RULES", "register_carve_rule",
           "carve_rule_names", "make_rule"]


@dataclass(frozen=True)
class RuleContext:
    """What a carve rule is made for.

    Attributes
    ----------
    tree : SampleSpaceTree
        The base tree, over ``tracked`` (the rule may carve it).
    tracked : tuple of str
        The joints (``JOINT_NAMES``) the tree's axes are, in order; base_x and base_y among them.
    world : World
    safety_margin : float
        Metres every certificate keeps from the boundary of what collides.
    """

    tree: SampleSpaceTree
    tracked: tuple[str, ...]
    world: World
    safety_margin: float

    @property
    def base_axes(self) -> tuple[int, int]:
        """The tree axes of base x and base y."""
        return self.tracked.index("base_x"), self.tracked.index("base_y")


class CarveRule(Protocol):
    """What a carve rule offers the sampler (see the module docstring)."""

    rejects: bool
    mutation_count: int

    def learn(self, reports: list[CollisionReport]) -> bool:
        """Learn from the collision reports of one configuration; whether anything changed."""

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        """(n,) bool: configurations q (n, 7) the rule removes beyond the base tree."""

    def to_state(self) -> dict[str, Any] | None:
        """A JSON object of what the rule knows beyond the tree (None: nothing)."""

    def from_state(self, state: dict[str, Any], where: str) -> None:
        """Take over what :meth:`to_state` wrote (``where`` names the file in errors)."""

    def metrics(self) -> dict[str, Any]:
        """Extra fields for a mission's metrics."""


class BaseRule:
    """``contact`` or ``obstacle``: base collisions carved into the tree (:mod:`base_carving`),
    each region recorded with the box that justifies it (:class:`BaseProvenanceCarver`, so that
    the knowledge can follow world edits).

    Subclass it to keep the base carving and add a region of your own (module docstring).
    """

    rejects = False

    def __init__(self, context: RuleContext, mode: str) -> None:
        self.context = context
        self.carver = BaseProvenanceCarver(context.tree, context.base_axes, context.world,
                                           BaseCarvingOptions(mode=mode, safety_margin=context.safety_margin))
        self.mutation_count = 0
        self.grow_count = 0

    def learn(self, reports: list[CollisionReport]) -> bool:
        return self.carver.carve(reports) > 0

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        return np.zeros(np.asarray(q).shape[0], dtype=bool)

    def to_state(self) -> dict[str, Any] | None:
        return None

    def from_state(self, state: dict[str, Any], where: str) -> None:
        raise FileFormatError(f"{where} holds a rule state, which the base rules keep none of")

    def metrics(self) -> dict[str, Any]:
        return {}


class ArmRule(BaseRule):
    """``arm``: the base by ``obstacle``, and every box a collision names becomes known
    (:class:`KnownArmObstacles`): configurations that certainly put an arm link into one are
    removed."""

    rejects = True

    def __init__(self, context: RuleContext) -> None:
        super().__init__(context, "obstacle")
        self.arm_obstacles = KnownArmObstacles(context.safety_margin)

    @property
    def mutation_count(self) -> int:  # type: ignore[override]
        return self.arm_obstacles.mutation_count

    @mutation_count.setter
    def mutation_count(self, value: int) -> None:
        pass  # the known boxes count their own changes

    @property
    def grow_count(self) -> int:  # type: ignore[override]
        """Grows when a world edit made the known boxes forget some (buffered draws start afresh)."""
        return self.arm_obstacles.grow_count

    @grow_count.setter
    def grow_count(self, value: int) -> None:
        pass

    @property
    def change_log(self):
        """Where new known boxes can remove configurations (base positions within reach)."""
        return self.arm_obstacles.change_log

    def learn(self, reports: list[CollisionReport]) -> bool:
        carved = super().learn(reports)
        return self.arm_obstacles.learn(reports) > 0 or carved

    def is_carved(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q)
        return ~self.arm_obstacles.is_free(q[:, :self.arm_obstacles.d])

    def to_state(self) -> dict[str, Any]:
        return {"boxes": self.arm_obstacles.to_json()}

    def from_state(self, state: dict[str, Any], where: str) -> None:
        boxes = state.get("boxes")
        if not isinstance(boxes, list):
            raise FileFormatError(f"{where} lacks the known boxes of the arm rule")
        known = KnownArmObstacles.from_json(boxes, self.context.safety_margin, where)
        # Carry the count on, so that buffered draws see the change.
        known.mutation_count += self.arm_obstacles.mutation_count + 1
        known.grow_count += self.arm_obstacles.grow_count + 1
        self.arm_obstacles = known

    def metrics(self) -> dict[str, Any]:
        return {"known_boxes": len(self.arm_obstacles)}


def _base_rule(mode: str) -> Callable[[RuleContext], BaseRule]:
    def make(context: RuleContext) -> BaseRule:
        return BaseRule(context, mode)

    make.__doc__ = f"The {mode} rule."
    return make


#: Every carve rule by name: the one table ``--carve`` reads.
CARVE_RULES: dict[str, Callable[[RuleContext], CarveRule]] = {
    **{mode: _base_rule(mode) for mode in BASE_CARVE_MODES},
    "arm": ArmRule,
}


def register_carve_rule(name: str, factory: Callable[[RuleContext], CarveRule], *, replace: bool = False) -> None:
    """Add a carve rule to :data:`CARVE_RULES` (see the module docstring for an example).

    Raises
    ------
    ConfigurationError
        For a name that is not a plain word (letters, digits, ``-``, ``_``), one taken already
        (unless ``replace``), or a factory that is not callable.
    """
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ConfigurationError(f"a carve rule's name must be a plain word (letters, digits, - and _), got {name!r}")
    if name in CARVE_RULES and not replace:
        raise ConfigurationError(f"carve rule {name!r} is registered already (pass replace=True to replace it)")
    if not callable(factory):
        raise ConfigurationError(f"a carve rule's factory must be callable(context) -> rule, got {factory!r}")
    CARVE_RULES[name] = factory


def carve_rule_names() -> tuple[str, ...]:
    """The names ``--carve`` accepts, built-in rules first."""
    return tuple(CARVE_RULES)


def make_rule(name: str, context: RuleContext) -> CarveRule:
    """The rule ``name`` made for ``context``."""
    if name not in CARVE_RULES:
        raise ConfigurationError(f"carve rule must be one of {carve_rule_names()}, got {name!r}")
    return CARVE_RULES[name](context)
