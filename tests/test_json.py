"""Strict JSON of results: parses with non-finite constants refused, and round-trips."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pursuit import _json


def _refuse(name):
    raise AssertionError(f"bare {name} in the output")


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(map(_same, a, b))
    return a == b


floats = st.floats(allow_nan=True, allow_infinity=True)
leaves = st.none() | st.booleans() | st.integers(-10, 10) | floats | st.text(max_size=3)
values = st.recursive(
    leaves,
    lambda inner: (
        st.lists(inner, max_size=4)
        | st.dictionaries(st.sampled_from(["a", "b", "median"]), inner, max_size=3)
    ),
    max_leaves=20,
)


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(st.sampled_from(["x", "y", "z"]), values, max_size=3))
def test_round_trip_and_strict(data):
    text = _json.dumps(data)
    json.loads(text, parse_constant=_refuse)  # RFC 8259: no NaN / Infinity tokens
    assert _same(_json.loads(text), data)


def test_documented_form():
    data = {"t": math.inf, "series": np.array([[1.0, -np.inf], [np.nan, 2.0]]), "n": np.int64(3)}
    strict = _json.to_strict(data)
    assert strict == {
        "t": None,
        "t_nonfinite": "inf",
        "series": [[1.0, None], [None, 2.0]],
        "series_nonfinite": [[1, "-inf"], [2, "nan"]],
        "n": 3,
    }


def test_loads_refuses_bare_constants():
    with pytest.raises(ValueError, match="not strict JSON"):
        _json.loads('{"a": Infinity}')
