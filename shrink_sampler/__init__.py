"""shrink-sampler: OMPL's RRT* with a sample space that shrinks as collisions are found.

``import shrink_sampler`` loads neither OMPL nor pybullet; ``ShrinkingSampler`` (the drop-in
sampler allocator for any OMPL state space) imports OMPL when first asked for.
"""

from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__version__ = "0.1.0"

__all__ = ["SampleSpaceTree", "ShrinkingSampler", "__version__"]


def __getattr__(name: str):
    # Lazy: the OMPL door (and libompl) is loaded only by code that uses the sampler.
    if name == "ShrinkingSampler":
        from shrink_sampler.ompl_adapter.drop_in_sampler import ShrinkingSampler

        return ShrinkingSampler
    raise AttributeError(f"module 'shrink_sampler' has no attribute {name!r}")
