"""Strict JSON everywhere: a non-finite figure is written as null, and nothing else changes."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from preempt_base.json_output import finite_or_null, to_json

# Any JSON-like value, floats including NaN and +-inf.
VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(),
    lambda children: st.lists(children, max_size=4)
    | st.dictionaries(st.text(max_size=5), children, max_size=4),
    max_leaves=20)


def _reference(value: object) -> object:
    """What the strict file must read back as: the value with every non-finite float None."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _reference(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_reference(v) for v in value]
    return value


def _strict_loads(text: str) -> object:
    def refuse(name: str) -> float:
        raise ValueError(f"non-standard JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


@given(VALUES)
def test_every_value_is_written_as_strict_json_with_null_for_non_finite(value):
    text = to_json(value, indent=1, sort_keys=True)
    assert _strict_loads(text) == _reference(value)


@pytest.mark.parametrize("value,expected", [
    (math.nan, None), (math.inf, None), (-math.inf, None), (1.5, 1.5), (True, True), (0, 0),
    (np.float64("nan"), None), (np.float32(2.5), 2.5), (np.int64(7), 7),
    (np.array([1.0, np.inf]), [1.0, None]),
    ((math.nan, "a"), [None, "a"]), ({1: math.inf}, {"1": None}),
])
def test_numbers_arrays_and_keys(value, expected):
    assert finite_or_null(value) == expected
    assert _strict_loads(to_json({"x": value})) == {"x": expected}


def test_dataclasses_and_the_default_hook():
    @dataclass(frozen=True)
    class Figure:
        name: str
        value_m: float

    assert _strict_loads(to_json([Figure("gap", math.nan)])) == [{"name": "gap", "value_m": None}]
    # What a default hook returns is made strict as well.
    assert _strict_loads(to_json({"o": object()}, default=lambda _: math.inf)) == {"o": None}
    with pytest.raises(TypeError, match="not JSON serializable"):
        to_json({"o": object()})
