"""Saved knowledge: signatures, the files a shrinking sampler writes and reads, and what they say.

What was learned is saved stamped with :meth:`ShrinkingSampling.signature` (world, robot, tracked
joints, depth, carve rule, margin): a base rule's as a plain tree file, a rule with state of its
own (``arm``, or a user's rule) as a knowledge file (:mod:`shrink_sampler.carving.knowledge_files`).
Both are containers of :mod:`shrink_sampler.tree.file_container`, so a damaged or foreign file is
refused by its header before its payload is read. :func:`load_knowledge` reads either without
the world, OMPL or pybullet.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Collection
from typing import TYPE_CHECKING

import numpy as np

from shrink_sampler.carving.arm_obstacles import KnownArmObstacles
from shrink_sampler.carving.knowledge_files import NamedTree, is_knowledge_file, load_trees, save_trees
from shrink_sampler.errors import FileFormatError
from shrink_sampler.robot.model import JOINT_NAMES, STATE_DIMENSION, urdf_path
from shrink_sampler.tree.file_container import peek_magic
from shrink_sampler.tree.persistence import MAGIC as TREE_MAGIC
from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

if TYPE_CHECKING:
    from shrink_sampler.carving.knowledge import ShrinkingSampling

__all__ = ["BASE_TREE_NAME", "RETIRED_CARVE", "SavedKnowledge", "load_knowledge", "robot_signature",
           "signature_fields", "signature_mismatch", "save_knowledge", "load_into"]

#: Name of the base tree in a knowledge file.
BASE_TREE_NAME = "base"

#: A carve rule that is no longer offered: cells certified in arm trees, which the ``arm`` rule
#: beats on every measured axis (rejected nodes, overhead, carved volume).
RETIRED_CARVE = "arm-cells"
RETIRED_MESSAGE = ("the arm-cells carve rule was retired (the arm rule learns more of the arm at less cost); "
                   "use --carve arm (carve=\"arm\") and re-learn the knowledge with it")


def refuse_retired(signature: str, path: str | os.PathLike) -> None:
    """Refuse knowledge saved by a retired carve rule, saying how to proceed."""
    if signature_fields(signature).get("carve") == RETIRED_CARVE:
        raise FileFormatError(f"{path} was saved with --carve {RETIRED_CARVE}: {RETIRED_MESSAGE} "
                              f"(plan with --carve arm --save-tree to write a file this version reads)")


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


def signature_fields(signature: str) -> dict[str, str]:
    """The ``key=value`` fields of a :meth:`ShrinkingSampling.signature`."""
    return dict(part.split("=", 1) for part in signature.split(";") if "=" in part)


def save_knowledge(knowledge: ShrinkingSampling, path: str | os.PathLike) -> None:
    """Write what ``knowledge`` learned atomically, stamped with its signature: the base tree as a
    plain tree file when the rule keeps no state, else one knowledge file."""
    state = knowledge.rule.to_state()
    if state is None:
        knowledge.tree.save(path, signature=knowledge.signature())
        return
    named = [NamedTree(BASE_TREE_NAME, tuple(knowledge.options.tracked), knowledge.tree)]
    save_trees(path, knowledge.signature(), named, state)


def load_into(knowledge: ShrinkingSampling, path: str | os.PathLike,
              worlds: Collection[str] = ()) -> tuple[SampleSpaceTree, dict | None, str]:
    """The tree (and rule state) in ``path`` if it was saved for this very knowledge, and the
    world signature it was saved for.

    ``worlds``: signatures of other worlds (stages of a changing world) whose knowledge is
    accepted too, when everything else of the signature matches.

    Raises
    ------
    FileFormatError
        When the file is damaged or was saved for something else (the message says what,
        e.g. "saved for world seed 41 (6 rooms), this is world seed 42 (6 rooms)", or a base
        rule's file for an arm rule); nothing is changed.
    """
    knowledge_file = is_knowledge_file(path)
    if not knowledge_file and peek_magic(path) != TREE_MAGIC:
        SampleSpaceTree.load(path)  # neither kind: refused, with what its first bytes are
    carve = knowledge.options.carve
    keeps_state = knowledge.rule.to_state() is not None
    if keeps_state and not knowledge_file:
        raise FileFormatError(f"{path} holds a base-only sample space (one tree over base x and y, saved with "
                              f"--carve contact or obstacle); --carve {carve} needs a knowledge file saved with "
                              f"--carve {carve}, which holds what it learnt of the arm too")
    if not keeps_state and knowledge_file:
        refuse_retired(load_trees(path)[0], path)
        raise FileFormatError(f"{path} is a knowledge file of an arm carve rule (it learnt the arm too); "
                              f"--carve {carve} loads the base tree files that rule saves")
    state = None
    if not keeps_state:
        tree = SampleSpaceTree.load(path)
        saved = tree.signature
    else:
        saved, named, state = load_trees(path)
    refuse_retired(saved, path)
    expected = knowledge.signature()
    saved_world = signature_fields(saved).get("world", "")
    ours = signature_fields(expected)["world"]
    if saved_world != ours and saved_world in set(worlds):
        expected = expected.replace(f"world={ours};", f"world={saved_world};", 1)
    mismatch = signature_mismatch(saved, expected)
    if mismatch is not None:
        raise FileFormatError(f"the sample space in {path} was saved for {mismatch}")
    if keeps_state:
        expected = [(BASE_TREE_NAME, tuple(knowledge.options.tracked))]
        if [(n.name, n.joints) for n in named] != expected:
            raise FileFormatError(f"{path} holds the trees {[(n.name, n.joints) for n in named]}, not {expected}")
        tree = named[0].tree
        if state is None:
            raise FileFormatError(f"{path} lacks the state of the {carve} rule (its known boxes)")
    current = knowledge.tree
    if not (np.array_equal(tree.low, current.low) and np.array_equal(tree.high, current.high)
            and tree.depth == current.depth):
        raise FileFormatError(f"the sample space in {path} covers {tree.low.tolist()}..{tree.high.tolist()} at "
                              f"depth {tree.depth}, not {current.low.tolist()}..{current.high.tolist()} at depth "
                              f"{current.depth}")
    if tree.free_volume <= 0:
        raise FileFormatError(f"the sample space in {path} has no free space left")
    return tree, state, signature_fields(saved).get("world", ours)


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
        q = checked_configurations(q)
        carved = np.zeros(q.shape[0], dtype=bool)
        for tree, columns in self._membership:
            carved |= ~tree.is_free(q[:, columns])
        return carved


def checked_configurations(q: np.ndarray) -> np.ndarray:
    """q as a float array (n, 7), or a ValueError naming the shape."""
    q = np.asarray(q, dtype=float)
    if q.ndim != 2 or q.shape[1] != STATE_DIMENSION:
        raise ValueError(f"configurations must have shape (n, {STATE_DIMENSION}) in the order {JOINT_NAMES}, "
                         f"got shape {q.shape}")
    return q


def load_knowledge(path: str | os.PathLike) -> SavedKnowledge:
    """Read what a shrinking sampler saved (``--save-tree``), under the built-in carve rules.

    Parameters
    ----------
    path : path-like
        A base tree file (rules ``contact``, ``obstacle``) or a knowledge file (``arm``).

    Returns
    -------
    SavedKnowledge
        ``load_knowledge(path).is_carved(q)`` says, for configurations q (n, 7), which the
        sampler will never draw.

    Raises
    ------
    FileFormatError
        When the file is damaged, is no saved knowledge, or was saved by a retired rule.
    """
    if is_knowledge_file(path):
        signature, trees, state = load_trees(path)
        refuse_retired(signature, path)
        known = None
        boxes = state.get("boxes") if state is not None else None
        if state is not None and boxes is None:
            carve = signature_fields(signature).get("carve", "?")
            raise FileFormatError(f"{path} was saved by the carve rule {carve!r}, whose state only that rule reads: "
                                  f"load it with ShrinkingSampling(world, ShrinkingSamplingOptions(carve={carve!r}))"
                                  f".load_tree(path) and ask its is_carved(q)")
        if boxes is not None:
            margin = signature_fields(signature).get("margin", "")
            try:
                margin_m = float(margin)
            except ValueError:
                raise FileFormatError(f"{path} holds known boxes but its signature has no valid safety margin "
                                      f"(margin={margin!r})") from None
            known = KnownArmObstacles.from_json(boxes, margin_m, str(path))
        return SavedKnowledge(signature, trees, known)
    tree = SampleSpaceTree.load(path)
    joints = signature_fields(tree.signature).get("tracked")
    if joints is None or any(j not in JOINT_NAMES for j in joints.split(",")) or len(joints.split(",")) != tree.d:
        raise FileFormatError(f"{path} is a sample space tree, but not one a shrinking sampler saved "
                              f"(its signature {tree.signature!r} names no tracked joints)")
    return SavedKnowledge(tree.signature, [NamedTree(BASE_TREE_NAME, tuple(joints.split(",")), tree)])
