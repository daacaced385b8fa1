"""shrink-sampler: OMPL's RRT* with a sample space that shrinks as collisions are found.

``import shrink_sampler`` loads neither OMPL nor pybullet; ``ShrinkingSampler`` (the drop-in
sampler allocator for any OMPL state space) imports OMPL when first asked for.
"""

from __future__ import annotations

from typing import Any

from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__version__ = "0.1.0"

__all__ = ["SampleSpaceTree", "ShrinkingSampler", "load_knowledge", "__version__"]


def __getattr__(name: str) -> Any:
    # Lazy, so that `import shrink_sampler` stays light: ShrinkingSampler loads the OMPL door
    # (and libompl); load_knowledge the carving room (which needs the world room, so scipy).
    if name == "ShrinkingSampler":
        from shrink_sampler.ompl_adapter.drop_in_sampler import ShrinkingSampler

        return ShrinkingSampler
    if name == "load_knowledge":
        from shrink_sampler.carving.knowledge import load_knowledge

        return load_knowledge
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
