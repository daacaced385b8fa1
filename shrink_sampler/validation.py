"""Checks of user-given values, each raising :class:`ConfigurationError` naming the value.

One family of helpers for the whole package: options dataclasses, run specifications, suites
and the drop-in API call these rather than writing ``isinstance(x, bool)`` guards by hand
(``True`` is an ``int`` in Python, and no option here means a count by a boolean).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from numbers import Integral, Real
from typing import Any

from shrink_sampler.errors import ConfigurationError

__all__ = ["require_integer", "require_number", "require_bool", "require_choice", "require_fields"]


def require_integer(name: str, value: Any, minimum: int | None = None, maximum: int | None = None) -> int:
    """``value`` as an int, refused unless it is an integer (not a bool) within [minimum, maximum]."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise ConfigurationError(f"{name} must be an integer{_range_words(minimum, maximum)}, got {value!r}")
    value = int(value)
    if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
        raise ConfigurationError(f"{name} must be an integer{_range_words(minimum, maximum)}, got {value!r}")
    return value


def require_number(name: str, value: Any, *, positive: bool = False, minimum: float | None = None,
                   maximum: float | None = None) -> float:
    """``value`` as a finite float (not a bool), refused outside the stated range.

    ``positive`` demands ``value > 0``; ``minimum`` and ``maximum`` are inclusive.
    """
    words = " positive" if positive else ""
    bounds = _range_words(minimum, maximum)
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(float(value)):
        raise ConfigurationError(f"{name} must be a{words} finite number{bounds}, got {value!r}")
    value = float(value)
    if (positive and value <= 0) or (minimum is not None and value < minimum) or \
            (maximum is not None and value > maximum):
        raise ConfigurationError(f"{name} must be a{words} finite number{bounds}, got {value!r}")
    return value


def require_bool(name: str, value: Any) -> bool:
    """``value`` itself, refused unless it is True or False."""
    if not isinstance(value, bool):
        raise ConfigurationError(f"{name} must be true or false, got {value!r}")
    return value


def require_choice(name: str, value: Any, choices: tuple[str, ...] | list[str]) -> str:
    """``value`` itself, refused unless it is one of ``choices``."""
    if not isinstance(value, str) or value not in choices:
        raise ConfigurationError(f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value


def require_fields(entry: Any, required: Sequence[str], where: str, optional: Sequence[str] = (),
                   error: type[Exception] = ConfigurationError) -> Mapping[str, Any]:
    """``entry`` itself, refused (``error``, naming ``where``) unless it is a mapping with every
    ``required`` field and no field outside ``required`` and ``optional``.

    ``error`` is :class:`~shrink_sampler.errors.FileFormatError` where the entry comes from a file
    the package reads as its own format, the default where it is the user's specification.
    """
    if not isinstance(entry, Mapping):
        raise error(f"{where} must be a JSON object, got {type(entry).__name__}")
    missing = [name for name in required if name not in entry]
    if missing:
        raise error(f"{where} is missing field(s): {', '.join(missing)}")
    unexpected = sorted(str(name) for name in entry if name not in required and name not in optional)
    if unexpected:
        raise error(f"{where} has unexpected field(s): {', '.join(unexpected)}")
    return entry


def _range_words(minimum: float | None, maximum: float | None) -> str:
    if minimum is not None and maximum is not None:
        return f" in [{minimum}, {maximum}]"
    if minimum is not None:
        return f" >= {minimum}"
    if maximum is not None:
        return f" <= {maximum}"
    return ""
