"""shrink-sampler: OMPL's RRT* with a sample space that shrinks as collisions are found."""

from shrink_sampler.tree.sample_space_tree import SampleSpaceTree

__version__ = "0.1.0"

__all__ = ["SampleSpaceTree", "__version__"]
