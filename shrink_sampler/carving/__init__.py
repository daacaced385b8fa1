"""Carving (pure numpy): collision reports turned into regions that certainly collide, and the
knowledge the shrinking sampler draws from."""
