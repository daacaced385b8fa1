"""``plan --probes N``: the learned knowledge probed against a separate pybullet scene of the world
the last mission was planned in (after every change of a changes file).

N configurations are drawn in what the knowledge carves (its base tree's removed blocks, and
the known boxes' regions of the ``arm`` rule) and each is checked in a scene built from that
world alone; a sound knowledge has every one collide. A control of configurations just outside
the carved blocks, many of them free, shows that the same check does find free configurations
(:func:`shrink_sampler.experiments.soundness_probes.probe_knowledge`).
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

__all__ = ["add_probes_option", "refuse_probes_that_do_not_apply", "probes_document", "probes_line"]


#: The most probes one plan checks (about 20 us each: a few minutes).
MAX_PROBES = 10_000_000


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= value <= MAX_PROBES:
        raise argparse.ArgumentTypeError(f"expected a whole number from 0 to {MAX_PROBES:,}, got {value}")
    return value


def add_probes_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--probes", type=_count, default=0, metavar="N",
                        help="after the last mission, check N configurations drawn in what the knowledge carves in "
                             "a separate pybullet scene of the last mission's world (after --changes) and report "
                             "them in the JSON document and on stderr; with a sampler that learns (default 0: off)")


def refuse_probes_that_do_not_apply(args: argparse.Namespace, learning_samplers: tuple[str, ...]) -> str | None:
    """Why ``--probes`` does not apply to these arguments (None: it does)."""
    if args.probes and args.sampler not in learning_samplers:
        return (f"--probes needs --sampler {'|'.join(learning_samplers)}: the {args.sampler} sampler carves "
                f"nothing to probe")
    return None


def probes_document(result: Any, n: int, seed: int) -> dict[str, Any]:
    """Probe ``result``'s knowledge with ``n`` configurations (rng seeded by ``seed``).

    Returns ``{"world_signature", "probes", "colliding", "free", "control", "control_free",
    "trees": [per tree ...]}`` for the world of the run's last mission.
    """
    from shrink_sampler.experiments.soundness_probes import probe_knowledge

    spec, world = result.spec, result.world
    if spec.changes is not None and result.missions:
        world = spec.changes.world_before(world, len(result.missions) - 1)
    trees = probe_knowledge(result.strategy, world, n, np.random.default_rng(seed))
    probes = sum(t.probes for t in trees)
    colliding = sum(t.colliding for t in trees)
    return {"world_signature": world.signature(), "probes": probes, "colliding": colliding,
            "free": probes - colliding, "control": sum(t.control for t in trees),
            "control_free": sum(t.control_free for t in trees), "trees": [t.to_dict() for t in trees]}


def probes_line(document: dict[str, Any]) -> str:
    """The line ``plan`` prints on stderr for :func:`probes_document`'s answer."""
    return ("plan: probes in what stays carved, checked in a separate scene of the last mission's world: "
            f"{document['probes']} probes, {document['free']} free; control {document['control_free']} of "
            f"{document['control']} free")
