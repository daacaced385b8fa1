"""Worlds (numpy and scipy): boxes, gates, the Voronoi room generator and JSON persistence."""

from shrink_sampler.world.generator import Box, Gate, World, base_obstacle_boxes, generate_world

__all__ = ["Box", "Gate", "World", "base_obstacle_boxes", "generate_world"]
