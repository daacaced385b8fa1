"""Whether a planner used the space's sampler, and why not.

OMPL planners obtain samples in two ways. Most (RRT, RRT*, RRTConnect, PRM, LazyPRM, LBTRRT,
EST, KPIECE, ...) call ``space.allocStateSampler()``, which goes through the allocator set by
``space.setStateSamplerAllocator``. Informed planners (InformedRRTstar, SORRTstar, BIT*,
ABIT*, AIT*, EIT*, and RRT*, RRT# or RRTX with ``setInformedSampling(True)``) draw from an
informed sampler that the optimisation objective builds on ``space.allocDefaultStateSampler()``,
which bypasses the allocator: a custom sampler is then never allocated. Allocation happens
inside ``solve``, so this can only be told after a solve (measured with OMPL 1.7.0: every
planner named here allocated no sampler in a 2-D solve; tests/test_drop_in_planners.py).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Planners whose every sample comes from an informed sampler on the default sampler.
INFORMED_PLANNERS = frozenset({"InformedRRTstar", "SORRTstar", "BITstar", "ABITstar", "AITstar", "EITstar"})

#: What to do instead, said by every message about a bypassed sampler.
INSTEAD = ("plan with RRTstar with informed sampling off (setSampleRejection(True) still rejects samples "
           "that cannot improve the solution, and keeps this sampler), RRT, RRTConnect, PRM, LazyPRM or LBTRRT")


class SamplerNotUsedWarning(UserWarning):
    """Collisions are being carved, yet OMPL never allocated the sampler that would use them."""


@dataclass(frozen=True)
class SamplerCheck:
    """What :meth:`ShrinkingSampler.check` found out about one planner.

    Attributes
    ----------
    planner : str
        The planner's class name.
    used : bool
        A sampler was allocated or a sample drawn since the previous check.
    samplers_allocated, samples_drawn : int
        Since the previous check (or since the sampler was made).
    reason : str
        One sentence saying whether the sampler was used, and if not why and what to do.
    """

    planner: str
    used: bool
    samplers_allocated: int
    samples_drawn: int
    reason: str

    def __str__(self) -> str:
        return self.reason


def bypass_reason(planner: object) -> str | None:
    """Why this planner never allocates the space's sampler, or None if nothing says it won't."""
    kind = type(planner).__name__
    if kind in INFORMED_PLANNERS:
        return (f"{kind} draws every sample from an informed sampler that OMPL builds on the space's default "
                f"sampler (allocDefaultStateSampler), never through the space's sampler allocator")
    informed = getattr(planner, "getInformedSampling", None)
    if callable(informed) and informed():
        return (f"{kind} has informed sampling on (setInformedSampling(True)): its informed sampler is built on "
                f"the space's default sampler, never through the space's sampler allocator")
    return None


def check_planner(planner: object, space_name: str, samplers_allocated: int, samples_drawn: int) -> SamplerCheck:
    """Judge one planner from the allocations and samples counted since the previous check."""
    kind = type(planner).__name__
    used = samplers_allocated > 0 or samples_drawn > 0
    if used:
        drawn = (f"drew {samples_drawn} samples" if samples_drawn
                 else "drew no sample yet (the planner solved without sampling)")
        reason = (f"{kind} used this sampler: {samplers_allocated} sampler(s) allocated, {drawn} since the "
                  "previous check")
        return SamplerCheck(kind, True, samplers_allocated, samples_drawn, reason)
    unused = f"{kind} did not use this sampler since the previous check (no sampler allocated, no sample drawn)"
    bypass = bypass_reason(planner)
    planner_space = _planner_space_name(planner)
    if bypass is not None:
        reason = f"{unused}: {bypass}; {INSTEAD}"
    elif planner_space is not None and planner_space != space_name:
        reason = (f"{unused}: it plans in state space {planner_space!r}, but this sampler was made for "
                  f"{space_name!r}; make the ShrinkingSampler for the planner's space and set its allocator there")
    else:
        reason = (f"{unused}: either it was not solved since, or the allocator is not set on its space: call "
                  f"space.setStateSamplerAllocator(sampler.allocator()) before the planner's first solve (a "
                  f"planner keeps the sampler it allocated until planner.clear())")
    return SamplerCheck(kind, False, samplers_allocated, samples_drawn, reason)


def _planner_space_name(planner: object) -> str | None:
    try:
        return str(planner.getSpaceInformation().getStateSpace().getName())  # type: ignore[attr-defined]
    except (AttributeError, RuntimeError):
        return None
