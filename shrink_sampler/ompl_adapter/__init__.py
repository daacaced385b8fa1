"""The OMPL edge: the one import door for OMPL, the state space, and every subclass of an OMPL class.

``from shrink_sampler.ompl_adapter import ob, og, ou`` is the way to import OMPL's modules
(see :mod:`shrink_sampler.ompl_adapter.bindings` for why).
"""

from shrink_sampler.ompl_adapter.bindings import ob, og, ou

__all__ = ["ob", "og", "ou"]
