"""The package's error types and its one family of value checks: exact messages, bools refused, ranges."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from shrink_sampler.errors import ConfigurationError, FileFormatError, ShrinkSamplerError
from shrink_sampler.validation import require_bool, require_choice, require_integer, require_number


def test_the_user_facing_errors_share_one_base_and_stay_value_errors():
    for kind in (ConfigurationError, FileFormatError):
        assert issubclass(kind, ShrinkSamplerError) and issubclass(kind, ValueError)
    assert not issubclass(ConfigurationError, FileFormatError) and not issubclass(FileFormatError, ConfigurationError)
    assert not issubclass(ShrinkSamplerError, ValueError)  # the base also covers errors of other kinds


# -- require_integer -----------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, 7, -3, np.int64(5), np.uint8(2)])
def test_integers_come_back_as_int(value):
    result = require_integer("n", value)
    assert result == int(value) and type(result) is int


@pytest.mark.parametrize("value", [True, False, 1.0, 2.5, "3", None, np.float64(4.0), [1]])
def test_non_integers_and_bools_are_refused_naming_the_value(value):
    with pytest.raises(ConfigurationError) as raised:
        require_integer("goals", value)
    assert str(raised.value) == f"goals must be an integer, got {value!r}"


@pytest.mark.parametrize(("minimum", "maximum", "words"), [(1, None, " >= 1"), (None, 10, " <= 10"),
                                                             (1, 10, " in [1, 10]")])
def test_integer_ranges_are_inclusive(minimum, maximum, words):
    low = minimum if minimum is not None else -(10**6)
    high = maximum if maximum is not None else 10**6
    assert require_integer("seeds", low, minimum, maximum) == low
    assert require_integer("seeds", high, minimum, maximum) == high
    outside = [v for v in (minimum - 1 if minimum is not None else None, maximum + 1 if maximum is not None else None)
               if v is not None]
    for value in outside:
        with pytest.raises(ConfigurationError) as raised:
            require_integer("seeds", value, minimum, maximum)
        assert str(raised.value) == f"seeds must be an integer{words}, got {value}"
    # A bool in range is still refused (True == 1).
    if minimum is not None and minimum <= 1 <= high:
        with pytest.raises(ConfigurationError, match=re.escape("got True")):
            require_integer("seeds", True, minimum, maximum)


# -- require_number ------------------------------------------------------------------------------


@pytest.mark.parametrize("value", [0, 0.0, -2.5, 3, np.float32(1.5), np.int32(4), 1e300])
def test_finite_numbers_come_back_as_float(value):
    result = require_number("x", value)
    assert result == float(value) and type(result) is float


@pytest.mark.parametrize("value", [True, False, "1.0", None, math.nan, math.inf, -math.inf, np.float64("nan"), 1j])
def test_non_numbers_bools_and_non_finite_values_are_refused(value):
    with pytest.raises(ConfigurationError) as raised:
        require_number("range", value)
    assert str(raised.value) == f"range must be a finite number, got {value!r}"


def test_positive_refuses_zero_and_negatives():
    assert require_number("time_budget_s", 1e-12, positive=True) == 1e-12
    for value in (0, 0.0, -1.0):
        with pytest.raises(ConfigurationError) as raised:
            require_number("time_budget_s", value, positive=True)
        assert str(raised.value) == f"time_budget_s must be a positive finite number, got {float(value)!r}"


def test_number_bounds_are_inclusive_and_named():
    assert require_number("p", 0.0, minimum=0.0, maximum=1.0) == 0.0
    assert require_number("p", 1.0, minimum=0.0, maximum=1.0) == 1.0
    for value in (-1e-9, 1.0 + 1e-9):
        with pytest.raises(ConfigurationError) as raised:
            require_number("p", value, minimum=0.0, maximum=1.0)
        assert str(raised.value) == f"p must be a finite number in [0.0, 1.0], got {value!r}"
    with pytest.raises(ConfigurationError) as raised:
        require_number("margin", -0.5, minimum=0.0)
    assert str(raised.value) == "margin must be a finite number >= 0.0, got -0.5"
    with pytest.raises(ConfigurationError) as raised:
        require_number("margin", 2, maximum=1)
    assert str(raised.value) == "margin must be a finite number <= 1, got 2.0"


# -- require_bool and require_choice -------------------------------------------------------------


def test_bools_only():
    assert require_bool("resume", True) is True and require_bool("resume", False) is False
    for value in (0, 1, "true", None, np.bool_(True)):
        with pytest.raises(ConfigurationError) as raised:
            require_bool("resume", value)
        assert str(raised.value) == f"resume must be true or false, got {value!r}"


def test_choices_name_every_allowed_value():
    assert require_choice("carve", "arm", ("contact", "obstacle", "arm")) == "arm"
    for value in ("Arm", "", None, 1):
        with pytest.raises(ConfigurationError) as raised:
            require_choice("carve", value, ["contact", "obstacle", "arm"])
        assert str(raised.value) == f"carve must be one of contact, obstacle, arm; got {value!r}"


# -- the checks as the modules use them ---------------------------------------------------------


def test_the_world_refuses_bad_fields_as_configuration_and_bad_files_as_format_errors(tmp_path):
    from shrink_sampler.world import Box, World, generate_world

    with pytest.raises(ConfigurationError, match=re.escape("yaw must be a finite number, got True")):
        Box(center=(0.0, 0.0, 1.0), size=(1.0, 0.1, 2.0), yaw=True, kind="wall")
    data = generate_world(7).to_dict()
    data["boxes"][0]["size"] = [1.0, "thick", 2.0]
    with pytest.raises(FileFormatError, match=re.escape("boxes[0].size[1] must be a finite number, got 'thick'")):
        World.from_dict(data)
    path = tmp_path / "world.json"
    path.write_text('{"format": "something else"', encoding="utf-8")
    with pytest.raises(FileFormatError, match=re.escape(f"{path}: world JSON is malformed")):
        World.load(path)


def test_require_fields_names_what_is_missing_or_unexpected_and_raises_the_given_type():
    from shrink_sampler.errors import FileFormatError
    from shrink_sampler.validation import require_fields

    entry = {"a": 1, "b": 2}
    assert require_fields(entry, ("a",), "spec", optional=("b",)) is entry
    with pytest.raises(ConfigurationError, match=r"^spec is missing field\(s\): c$"):
        require_fields(entry, ("a", "c"), "spec", optional=("b",))
    with pytest.raises(ConfigurationError, match=r"^spec has unexpected field\(s\): b$"):
        require_fields(entry, ("a",), "spec")
    with pytest.raises(FileFormatError, match=r"^boxes\[3\] must be a JSON object, got list$"):
        require_fields([], ("a",), "boxes[3]", error=FileFormatError)
