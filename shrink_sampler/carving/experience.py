"""Experience: configurations earlier missions' solutions passed, and draws near them.

Successive missions in one world cross the same gates, and a solution crosses a gate with the
arm in some pose that fits through it. :class:`ExperienceMemory` keeps the states of solved
missions' paths, densified to :data:`SPACING` (so that a long straight segment through a gate
leaves states inside it), bounded to the last :data:`MAX_STATES` states. :class:`ExperienceDraws`
mixes draws near them into the sampler core's uniform draws.

The mixture. With probability ``share`` a draw picks a remembered state uniformly and draws
uniformly in the box of half-widths :data:`HALF_WIDTHS` around it (0.3 m in base x and y,
0.3 rad in every joint; clipped to the bounds, angles wrapped): the first of :data:`TRIES`
proposals that lies outside carved space, or, when none does, the uniform draw. Otherwise
(probability ``1 - share``) it is the core's unchanged draw, uniform over what is left.

Why probabilistic completeness and asymptotic optimality hold. Every draw is uniform over what
is left with probability at least ``1 - share`` (the fallback only adds to it), and ``share``
is below 1, so the mixture's density on the free space is at least ``(1 - share) / vol(free)``,
bounded below by a positive constant everywhere on C-free; the experience part only adds
density. RRT*'s guarantees need i.i.d. samples with a density bounded below on C-free: the
draws are independent given the memory, and the memory only changes between missions, so within
a mission the samples are i.i.d. from such a mixture. No draw lies in carved space (it certainly
collides), so removing it loses no free configuration.

With ``share`` 0 nothing here consumes a random number: the draw streams are those of the core
alone, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from shrink_sampler.robot.model import wrap_angle

__all__ = ["ExperienceMemory", "ExperienceDraws", "SPACING", "MAX_STATES", "HALF_WIDTHS", "TRIES",
           "densify"]

#: Largest distance (max-norm over coordinates, angles wrap-aware) between remembered states
#: along a path: a gate 0.8 m wide crossed by one segment still leaves states inside it.
SPACING = 0.2
#: States remembered; the oldest are forgotten first (the last paths are the nearest guess).
MAX_STATES = 4000
#: Half-widths of the box a draw near a remembered state comes from, per coordinate
#: (JOINT_NAMES order: base x, base y in metres; yaw and the arm joints in radians).
HALF_WIDTHS = np.array([0.3, 0.3, 0.3, 0.3, 0.3, 0.3, 0.3])
#: Proposals in carved space redrawn before an experience draw falls back to the uniform draw.
TRIES = 8


def densify(path: np.ndarray, angles: Sequence[int], spacing: float = SPACING) -> np.ndarray:
    """The states of ``path`` (n, D) with states inserted so that consecutive ones are at most
    ``spacing`` apart in every coordinate (linear interpolation; angles along the shorter arc)."""
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) == 0:
        return np.empty((0, path.shape[-1] if path.ndim == 2 else 0))
    angles = list(angles)
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        step = b - a
        step[angles] = wrap_angle(step[angles])
        pieces = max(1, int(math.ceil(float(np.max(np.abs(step))) / spacing)))
        t = np.arange(1, pieces + 1)[:, None] / pieces
        segment = a + t * step
        segment[:, angles] = wrap_angle(segment[:, angles])
        out.append(segment)
    return np.concatenate(out)


class ExperienceMemory:
    """The last :data:`MAX_STATES` states of solved paths, densified to :data:`SPACING`."""

    def __init__(self, dimension: int, angles: Sequence[int], max_states: int = MAX_STATES,
                 spacing: float = SPACING) -> None:
        self.dimension = int(dimension)
        self.angles = tuple(int(a) for a in angles)
        self.max_states = int(max_states)
        self.spacing = float(spacing)
        self.states = np.empty((0, self.dimension))
        self.paths_remembered = 0

    def __len__(self) -> int:
        return len(self.states)

    def remember(self, path: np.ndarray) -> None:
        """Keep the states of one solution path (n, D), densified; forget the oldest beyond the bound."""
        path = np.asarray(path, dtype=float)
        if path.ndim != 2 or path.shape[1] != self.dimension or len(path) == 0:
            raise ValueError(f"a path must be an array (n, {self.dimension}) with n >= 1, got shape {path.shape}")
        self.states = np.concatenate([self.states, densify(path, self.angles, self.spacing)])[-self.max_states:]
        self.paths_remembered += 1


class ExperienceDraws:
    """Draws near remembered states with probability ``share``, the core's draw otherwise.

    Parameters
    ----------
    core : SamplerCore
        Gives the uniform draw, the bounds, the angles, carved space and the random stream.
    memory : ExperienceMemory
    share : float in [0, 1)
    half_widths : (D,) float array
    """

    def __init__(self, core, memory: ExperienceMemory, share: float,
                 half_widths: np.ndarray = HALF_WIDTHS) -> None:
        self.core = core
        self.memory = memory
        self.share = float(share)
        self.half_widths = np.asarray(half_widths, dtype=float)
        #: Draws that came from the experience part (after any redraws), and those that fell back.
        self.experience_draws = 0
        self.fallbacks = 0
        #: Whether the last draw came from the experience part (tests tag draws by it).
        self.last_was_experience = False

    def draw(self, uniform) -> np.ndarray:
        """One configuration: near a remembered state with probability ``share``, else ``uniform()``."""
        self.last_was_experience = False
        # No random number is drawn unless experience can be used: share 0 keeps the core's stream.
        if self.share > 0.0 and len(self.memory) and self.core.rng.random() < self.share:
            q = self._near_memory()
            if q is not None:
                self.experience_draws += 1
                self.last_was_experience = True
                return q
            self.fallbacks += 1
        return uniform()

    def _near_memory(self) -> np.ndarray | None:
        core = self.core
        rng = core.rng
        center = self.memory.states[rng.integers(len(self.memory))]
        low = np.maximum(center - self.half_widths, core.low)
        high = np.minimum(center + self.half_widths, core.high)
        angles = list(core.angles)
        # Angles wrap: their box is never clipped, only wrapped back into [-pi, pi).
        low[angles] = center[angles] - np.minimum(self.half_widths[angles], math.pi)
        high[angles] = center[angles] + np.minimum(self.half_widths[angles], math.pi)
        # All proposals at once: one vectorised membership test (a rule's test costs far more per
        # call than per row); the first free one is the draw, as if they were tried in turn.
        q = core.into_bounds(rng.uniform(low, high, size=(TRIES, core.dimension)))
        free = np.flatnonzero(~core.is_carved(q))
        return q[free[0]] if free.size else None
