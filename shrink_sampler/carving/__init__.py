"""Carving (pure numpy): turning collision reports into regions that certainly collide, and the knowledge the shrinking sampler draws from."""
