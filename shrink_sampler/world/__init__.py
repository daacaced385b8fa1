"""Worlds (numpy and scipy): boxes, gates, the Voronoi room generator and JSON persistence.

``model`` holds the data (:class:`Box`, :class:`Gate`, :class:`World` and its JSON),
``voronoi_rooms`` the generator (:class:`WorldOptions`, :func:`generate_world`),
``floor_geometry`` the planar geometry both use, ``fields`` the validators of their fields.
Nothing here imports OMPL, pybullet or matplotlib: it is the data that the planner, the
pybullet scene and the drawings all read.
"""

from shrink_sampler.world.model import Box, Gate, World, base_obstacle_boxes
from shrink_sampler.world.voronoi_rooms import WorldOptions, generate_world

__all__ = ["Box", "Gate", "World", "WorldOptions", "base_obstacle_boxes", "generate_world"]
