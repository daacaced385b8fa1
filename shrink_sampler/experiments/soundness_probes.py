"""Soundness probes of learned knowledge: configurations drawn inside removed voxels, checked in pybullet.

Every voxel a shrinking sampler removes must hold colliding configurations only. A probe
draws configurations uniformly from the removed voxels of the base tree, fills in the joints
the tree does not span uniformly
(the wrist roll always), and checks each against the world in a :class:`BulletScene` of its
own, which shares nothing with the planner's. The removed voxels are read from the tree's file
bytes (the documented format of :mod:`shrink_sampler.tree.persistence`), not through the
tree's own queries, and each probe is then confirmed carved through ``is_carved``.

The ``arm`` rule's known boxes (``"arm-boxes"``) hold no voxels: their probes are drawn by
rejection, the base coordinates from the base tree's *free* part and the other joints
uniformly, keeping those the known boxes hold, so that each probe must collide through an arm
link (the base stands where nothing was carved).

The negative control draws configurations in the neighbourhood of the removed blocks (each
grown by twice its size on every side; for the known boxes: the rejected proposals' base
positions, the arm joints drawn anew) that nothing has carved: among them the same check must
find free configurations, or a check that calls everything a collision would pass.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass

import numpy as np

from shrink_sampler.carving.knowledge import ShrinkingSampling
from shrink_sampler.collision.bullet_scene import BulletScene
from shrink_sampler.robot.model import STATE_DIMENSION
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree
from shrink_sampler.world import World

__all__ = ["ProbeResult", "removed_blocks", "draw_removed", "draw_known_box_hits", "probe_knowledge"]

_PREFIX = struct.Struct("<8sII")  # magic, format version, header length (tree file format v1)
_FREE, _REMOVED = -1, -2


def removed_blocks(tree: SampleSpaceTree) -> tuple[np.ndarray, np.ndarray]:
    """The tree's removed voxels as maximal blocks, read from its file bytes.

    Returns
    -------
    levels : (b,) int array
        Level of each block (``depth``: a single voxel).
    keys : (b, d) int array
        Key of each block at its level.
    """
    data = tree.to_bytes()
    _, _, header_length = _PREFIX.unpack_from(data)
    header = json.loads(data[_PREFIX.size:_PREFIX.size + header_length])
    d, depth, counts = int(header["d"]), int(header["depth"]), [int(c) for c in header["level_nodes"]]
    offset = _PREFIX.size + header_length
    offsets = ((np.arange(1 << d)[:, None] >> np.arange(d)) & 1).astype(np.int64)
    keys_of_nodes = np.zeros((1, d), dtype=np.int64)  # level 0: the root
    levels, keys = [], []
    for level, count in enumerate(counts):
        child_keys = (keys_of_nodes[:, None, :] * 2 + offsets[None]).reshape(-1, d)
        if level == depth - 1:
            masks = np.frombuffer(data, dtype="<u8", count=count, offset=offset).astype(np.uint64)
            bits = ((masks[:, None] >> np.arange(1 << d, dtype=np.uint64)) & np.uint64(1)).astype(bool).reshape(-1)
            levels.append(np.full(int(bits.sum()), depth))
            keys.append(child_keys[bits])
            break
        slots = np.frombuffer(data, dtype="<i4", count=count << d, offset=offset).reshape(-1)
        offset += 4 * slots.size
        removed = slots == _REMOVED
        levels.append(np.full(int(removed.sum()), level + 1))
        keys.append(child_keys[removed])
        keys_of_nodes = child_keys[slots >= 0]  # breadth-first: the next level's rows in this order
    return np.concatenate(levels).astype(np.int64), np.concatenate(keys).astype(np.int64)


def _block_bounds(tree: SampleSpaceTree, levels: np.ndarray, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    shift = (tree.depth - levels)[:, None]
    lo, _ = tree.voxel_bounds(keys << shift)
    _, hi = tree.voxel_bounds(((keys + 1) << shift) - 1)
    return lo, hi


def draw_removed(tree: SampleSpaceTree, columns: np.ndarray, low: np.ndarray, high: np.ndarray, n: int,
                 rng: np.random.Generator, grow: float = 0.0) -> np.ndarray:
    """n configurations (n, 7), uniform over the tree's removed volume, other joints uniform.

    Parameters
    ----------
    tree : SampleSpaceTree
        Its axes are the configuration's ``columns``.
    low, high : (7,) float arrays
        Bounds of every joint (the uncovered joints are drawn within them).
    grow : float
        Draw instead in each block grown by ``grow`` times its size on every side (clipped to
        the tree), for the negative control.
    """
    levels, keys = removed_blocks(tree)
    if levels.size == 0:
        return np.empty((0, STATE_DIMENSION))
    lo, hi = _block_bounds(tree, levels, keys)
    size = hi - lo
    lo, hi = np.maximum(lo - grow * size, tree.low), np.minimum(hi + grow * size, tree.high)
    weights = np.prod(hi - lo, axis=1)
    block = rng.choice(levels.size, size=n, p=weights / weights.sum())
    q = rng.uniform(low, high, size=(n, STATE_DIMENSION))
    q[:, columns] = rng.uniform(lo[block], hi[block])
    return q


def draw_known_box_hits(knowledge: ShrinkingSampling, n: int, rng: np.random.Generator,
                        max_proposals: int = 200_000_000) -> tuple[np.ndarray, np.ndarray]:
    """n configurations the ``arm`` rule's known boxes hold, with the base where its tree is free.

    Returns
    -------
    hits : (n, 7) float array
        Uniform over {base free in the base tree} x {other joints} restricted to the known
        boxes' region (rejection from proposals uniform over the former).
    misses : (n, 7) float array
        The negative control's pool: the hits' base positions with the other joints drawn anew
        (not filtered: the caller keeps those nothing holds).

    Raises
    ------
    ValueError
        Without known boxes, or when ``max_proposals`` proposals did not yield n hits.
    """
    known = knowledge.arm_obstacles
    if known is None or not len(known):
        raise ValueError("no known boxes to probe (the arm rule learns them from collisions)")
    hits, proposed, count = [], 0, 0
    while count < n:
        if proposed >= max_proposals:
            raise ValueError(f"{proposed} proposals yielded {count} of the {n} probes asked for")
        q = rng.uniform(knowledge.low, knowledge.high, size=(65_536, STATE_DIMENSION))
        q[:, knowledge.tracked_dimensions] = knowledge.tree.sample(q.shape[0], rng)
        proposed += q.shape[0]
        inside = q[known.collides(q)]
        hits.append(inside)
        count += inside.shape[0]
    hits_array = np.concatenate(hits)[:n]
    misses = rng.uniform(knowledge.low, knowledge.high, size=hits_array.shape)
    misses[:, knowledge.tracked_dimensions] = hits_array[:, knowledge.tracked_dimensions]
    return hits_array, misses


@dataclass(frozen=True)
class ProbeResult:
    """What the probes of one tree found.

    Attributes
    ----------
    tree : str
        Which tree (``"base"``, ``"arm4"``, ...), or ``"arm-boxes"``: the known boxes.
    probes, colliding : int
        Configurations drawn inside its removed voxels, and how many collide with a world box.
    control, control_free : int
        Configurations drawn near its removed blocks but outside all carved space, and how
        many of them the same check finds collision-free.
    """

    tree: str
    probes: int
    colliding: int
    control: int
    control_free: int

    def to_dict(self) -> dict[str, object]:
        return {"tree": self.tree, "probes": self.probes, "colliding": self.colliding,
                "control": self.control, "control_free": self.control_free}


def _collides_with_world(scene: BulletScene, q: np.ndarray) -> bool:
    return any(not report.is_self_collision for report in scene.collisions(q))


def probe_knowledge(knowledge: ShrinkingSampling, world: World, n: int, rng: np.random.Generator,
                    control: int = 2000, trees: tuple[str, ...] | None = None) -> list[ProbeResult]:
    """Probe the base tree of ``knowledge`` and its known boxes (or those named in ``trees``) with n configurations.

    Raises
    ------
    AssertionError
        If a probe is not carved by ``knowledge.is_carved`` (the block reading and the tree
        disagree), which would make the probe meaningless.
    """
    named = [("base", knowledge.tree, knowledge.tracked_dimensions)]
    results = []
    with BulletScene(world) as scene:
        for name, tree, columns in named:
            if trees is not None and name not in trees:
                continue
            q = draw_removed(tree, columns, knowledge.low, knowledge.high, n, rng)
            if len(q) and not knowledge.is_carved(q).all():
                raise AssertionError(f"probes of tree {name} drawn in removed blocks are not carved")
            colliding = sum(_collides_with_world(scene, x) for x in q)
            near = draw_removed(tree, columns, knowledge.low, knowledge.high, 5 * control, rng, grow=2.0)
            near = near[~knowledge.is_carved(near)][:control] if len(near) else near
            free = sum(not scene.collisions(x) for x in near)
            results.append(ProbeResult(name, len(q), int(colliding), len(near), int(free)))
        if knowledge.arm_obstacles is not None and (trees is None or "arm-boxes" in trees):
            q, near = draw_known_box_hits(knowledge, n, rng)
            if not knowledge.is_carved(q).all():
                raise AssertionError("probes drawn in the known boxes' region are not carved")
            colliding = sum(_collides_with_world(scene, x) for x in q)
            near = near[~knowledge.is_carved(near)][:control]
            free = sum(not scene.collisions(x) for x in near)
            results.append(ProbeResult("arm-boxes", len(q), int(colliding), len(near), int(free)))
    return results
