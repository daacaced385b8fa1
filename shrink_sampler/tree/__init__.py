"""The sample-space tree (pure numpy): a sparse 2^d-ary occupancy tree of the free sample space.

The door is :class:`SampleSpaceTree` with the regions it carves (:mod:`shrink_sampler.tree.regions`).
"""

from shrink_sampler.tree.regions import BoxRegion, Region
from shrink_sampler.tree.sample_space_tree import BufferedSampler, NoFreeSpaceError, SampleSpaceTree

__all__ = ["BoxRegion", "BufferedSampler", "NoFreeSpaceError", "Region", "SampleSpaceTree"]
