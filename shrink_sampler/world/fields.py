"""Field validators shared by the world's data classes and options.

Each one returns the value in its canonical type or raises
:class:`~shrink_sampler.errors.ConfigurationError` naming the field it was given, so that a bad
JSON entry or argument is reported as e.g. ``boxes[3].size``. The number checks are those of
:mod:`shrink_sampler.validation` (bools refused: a True width is a bug at the caller, not 1.0 m).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from shrink_sampler.errors import ConfigurationError
from shrink_sampler.validation import require_integer, require_number

__all__ = ["finite_float", "float_tuple", "integer", "non_negative_float", "positive_float"]


def finite_float(value: Any, field: str) -> float:
    """``value`` as a float; refused unless it is a finite real number (bool refused)."""
    return require_number(field, value)


def positive_float(value: Any, field: str) -> float:
    """``value`` as a float; refused unless it is finite and > 0."""
    return require_number(field, value, positive=True)


def non_negative_float(value: Any, field: str) -> float:
    """``value`` as a float; refused unless it is finite and >= 0."""
    return require_number(field, value, minimum=0.0)


def integer(value: Any, field: str) -> int:
    """``value`` as an int; refused unless it is an integer (numpy integers too, bool refused)."""
    return require_integer(field, value)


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
