"""Field validators shared by the world's data classes and options.

Each one returns the value in its canonical type or raises ConfigurationError (a ValueError)
naming the field it was given, so that a bad JSON entry or argument is reported as e.g. ``boxes[3].size``.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Mapping

import numpy as np

from shrink_sampler.errors import ConfigurationError

__all__ = ["finite_float", "float_tuple", "integer", "non_negative_float", "positive_float"]


def finite_float(value: Any, field: str) -> float:
    """``value`` as a float; ValueError unless it is a finite real number (bool refused)."""
    # bool is an int subclass; a True width is a bug at the caller, not 1.0 m.
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigurationError(f"{field} must be a real number, got {value!r}")
    result = float(value)
    if not math.isfinite(result):
        raise ConfigurationError(f"{field} must be finite, got {result!r}")
    return result


def positive_float(value: Any, field: str) -> float:
    """``value`` as a float; ValueError unless it is finite and > 0."""
    result = finite_float(value, field)
    if result <= 0.0:
        raise ConfigurationError(f"{field} must be positive, got {result!r}")
    return result


def non_negative_float(value: Any, field: str) -> float:
    """``value`` as a float; ValueError unless it is finite and >= 0."""
    result = finite_float(value, field)
    if result < 0.0:
        raise ConfigurationError(f"{field} must be non-negative, got {result!r}")
    return result


def integer(value: Any, field: str) -> int:
    """``value`` as an int; ValueError unless it is an integer (numpy integers too, bool refused)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise ConfigurationError(f"{field} must be an integer, got {value!r}")
    return int(value)


def float_tuple(value: Any, length: int, field: str) -> tuple[float, ...]:
    """``value`` (a sequence or array) as a tuple of ``length`` finite floats."""
    if isinstance(value, (str, bytes, Mapping)):
        raise ConfigurationError(f"{field} must be a sequence of {length} numbers, got {value!r}")
    try:
        items = value.tolist() if isinstance(value, np.ndarray) else list(value)
    except TypeError:
        raise ConfigurationError(f"{field} must be a sequence of {length} numbers, got {value!r}") from None
    if len(items) != length:
        raise ConfigurationError(f"{field} must have {length} entries, got {len(items)}")
    return tuple(finite_float(item, f"{field}[{k}]") for k, item in enumerate(items))
