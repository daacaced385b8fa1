"""Carving (pure numpy): turning collision reports into regions that certainly collide."""
