"""Where each real of an OMPL state lives: the layout of ``StateSpace.copyToReals``.

``copyToReals`` lists a state's doubles in the order of its subspaces, depth first (a
compound space concatenates its subspaces' lists). :func:`real_layout` walks the same tree of
subspaces and says, for every position of that list, which leaf subspace it belongs to, what
kind of coordinate it is and its bounds, so that a tracked index can be checked and mapped
onto a tree axis. Only two kinds can be tracked: the coordinates of a ``RealVectorStateSpace``
(also the positions inside SE(2), SE(3), Dubins and Reeds-Shepp spaces) and the angle of an
``SO2StateSpace`` (periodic, [-pi, pi]). Quaternion reals (``SO3StateSpace``) and every other
leaf are listed so that an error can name them, never tracked.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shrink_sampler.ompl_adapter.bindings import ob, ou

#: Kinds of real that :class:`ShrinkingSampler` can track.
REAL_VECTOR = "real_vector"
SO2_ANGLE = "so2"
#: Kinds listed only to be refused by name.
QUATERNION = "quaternion"
OTHER = "other"

#: OMPL's CompoundStateSampler samples a subspace whose weight share is below this uniformly
#: in sampleUniformNear / sampleGaussian (``std::numeric_limits<double>::epsilon()``).
_WEIGHT_EPSILON = 2.220446049250313e-16


@dataclass(frozen=True)
class RealCoordinate:
    """One position of a state's ``copyToReals`` list.

    Attributes
    ----------
    index : int
        Position in the list.
    path : str
        The chain of subspace names from the space down to the leaf, and the coordinate
        within the leaf, e.g. ``"CompoundSpace7/SE2CompoundSpace1/RealVectorSpace2[1]"``.
    kind : str
        ``REAL_VECTOR``, ``SO2_ANGLE``, ``QUATERNION`` or ``OTHER``.
    low, high : float
        The leaf's bounds on this coordinate ([-pi, pi] for SO(2); NaN when not known).
    periodic : bool
        The coordinate wraps (SO(2) angles).
    near_scale : float
        Factor by which OMPL's default sampler of the whole space scales the ``distance`` of
        ``sampleUniformNear`` and the ``stdDev`` of ``sampleGaussian`` on this coordinate:
        the product of the weight shares ``weight_i / sum(weights)`` along the path (a
        CompoundStateSampler hands each subspace its share). 0 when some share is below
        machine epsilon: OMPL then samples that subspace uniformly.
    """

    index: int
    path: str
    kind: str
    low: float
    high: float
    periodic: bool
    near_scale: float

    @property
    def trackable(self) -> bool:
        return self.kind in (REAL_VECTOR, SO2_ANGLE)


def real_layout(space: ob.StateSpace) -> tuple[RealCoordinate, ...]:
    """Every real of the space's states, in ``copyToReals`` order.

    Raises
    ------
    ValueError
        When the space is not set up (``copyToReals`` lists nothing before ``space.setup()``)
        or when its subspaces do not add up to the reals ``copyToReals`` lists (a space
        whose layout this walk cannot follow).
    """
    count = _real_count(space)
    if count == 0:
        raise ValueError(f"state space {space.getName()!r} lists no reals: call space.setup() before "
                         "making a ShrinkingSampler (copyToReals is empty until then), or the space has "
                         "no real coordinates at all")
    coordinates: list[RealCoordinate] = []
    _walk(space, space.getName(), 1.0, coordinates)
    if len(coordinates) != count:
        raise ValueError(f"the subspaces of {space.getName()!r} add up to {len(coordinates)} reals but copyToReals "
                         f"lists {count}; this layout cannot be mapped")
    return tuple(coordinates)


def _real_count(space: ob.StateSpace) -> int:
    reals = ou.vectorDouble()
    state = ob.State(space)
    space.copyToReals(reals, state())
    return len(reals)


def _walk(space: ob.StateSpace, path: str, scale: float, out: list[RealCoordinate]) -> None:
    kind = space.getType()
    if space.isCompound():
        weights = [float(space.getSubspaceWeight(i)) for i in range(space.getSubspaceCount())]
        total = sum(weights)
        if total < _WEIGHT_EPSILON:  # OMPL's own rule in CompoundStateSpace::allocDefaultStateSampler
            total = 1.0
        for i, weight in enumerate(weights):
            share = weight / total
            child = space.getSubspace(i)
            _walk(child, f"{path}/{child.getName()}", scale * share if share > _WEIGHT_EPSILON else 0.0, out)
        return
    if kind == ob.STATE_SPACE_REAL_VECTOR and hasattr(space, "getBounds"):
        bounds = space.getBounds()
        for j in range(space.getDimension()):
            out.append(RealCoordinate(len(out), f"{path}[{j}]", REAL_VECTOR, float(bounds.low[j]),
                                      float(bounds.high[j]), False, scale))
        return
    if kind == ob.STATE_SPACE_SO2:
        out.append(RealCoordinate(len(out), path, SO2_ANGLE, -math.pi, math.pi, True, scale))
        return
    leaf_kind = QUATERNION if kind == ob.STATE_SPACE_SO3 else OTHER
    for j in range(_real_count(space)):
        out.append(RealCoordinate(len(out), f"{path}[{j}]", leaf_kind, math.nan, math.nan, False, scale))
