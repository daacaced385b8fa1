"""Collision checking in pybullet, and the pure-data reports it hands to listeners.

:mod:`shrink_sampler.collision.reports` is plain data (numpy only); pybullet is imported only by
:mod:`shrink_sampler.collision.bullet_scene`, so importing this package loads neither.
"""
