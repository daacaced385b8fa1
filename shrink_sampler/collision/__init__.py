"""Collision checking in pybullet, and the pure-data reports it hands to listeners.

:mod:`shrink_sampler.collision.reports` is plain data (numpy only); pybullet is imported only by
:mod:`shrink_sampler.collision.pybullet_client` (quietly, for every module here that needs it), so
importing this package loads neither.
"""
