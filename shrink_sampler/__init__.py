"""shrink-sampler: OMPL's RRT* with a sample space that shrinks as collisions are found."""

from __future__ import annotations

from typing import Any

from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__version__ = "0.1.0"

__all__ = ["SampleSpaceTree", "load_knowledge", "__version__"]


def __getattr__(name: str) -> Any:
    # load_knowledge lives with the sampler's knowledge (carving, which needs the world room
    # and so scipy); it is imported on first use so that `import shrink_sampler` stays light.
    if name == "load_knowledge":
        from shrink_sampler.carving.knowledge import load_knowledge

        return load_knowledge
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
