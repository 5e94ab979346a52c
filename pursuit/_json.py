"""Strict (RFC 8259) JSON for results: no bare ``Infinity`` or ``NaN``.

JSON has no non-finite numbers, so :func:`to_strict` writes each as ``null``
and records what it was in a sibling key ``"<key>_nonfinite"``:

- a scalar ``"median_capture_time": inf`` becomes ``"median_capture_time": null,
  "median_capture_time_nonfinite": "inf"``;
- a list (any nesting) keeps ``null`` in place, and the sibling key holds
  ``[[index, "inf"], ...]`` with the flat (row-major) index of each.

The kinds are ``"inf"``, ``"-inf"`` and ``"nan"``.  :func:`from_strict`
restores them, so ``from_strict(json.loads(json.dumps(to_strict(x))))``
equals ``x`` up to numpy arrays becoming lists.  A ``null`` without a sibling
entry stays ``None`` (it was ``None``).  Numpy scalars and arrays become
Python numbers and lists; dataclasses become dicts.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, is_dataclass
from typing import Any

import numpy as np

#: suffix of the sibling key that records non-finite values
SUFFIX = "_nonfinite"
#: the recorded kinds and the floats they stand for
KINDS = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan}
_SCALARS = (float, int, str, bool, type(None))


def kind_of(x: float) -> str:
    """The recorded kind of a non-finite float: ``"inf"``, ``"-inf"`` or ``"nan"``."""
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _plain(value: Any) -> Any:
    """Numpy and dataclass values as plain Python ones (containers recursed later)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if is_dataclass(value) and not isinstance(value, type):
        return asdict(value)
    if isinstance(value, tuple):
        return list(value)
    return value


def _strict_list(values: list[Any], found: list[list[Any]], start: int) -> tuple[list[Any], int]:
    """``values`` with non-finite floats as ``None``; appends ``[flat index, kind]`` to ``found``."""
    out: list[Any] = []
    index = start
    for v in values:
        if type(v) in _SCALARS:  # the common case, without the conversions below
            if v != v or v in (math.inf, -math.inf):
                found.append([index, kind_of(v)])
                v = None
            out.append(v)
            index += 1
            continue
        v = _plain(v)
        if isinstance(v, list):
            inner, index = _strict_list(v, found, index)
            out.append(inner)
            continue
        if isinstance(v, float) and not math.isfinite(v):
            found.append([index, kind_of(v)])
            v = None
        elif isinstance(v, dict):
            v = to_strict(v)
        out.append(v)
        index += 1
    return out, index


def to_strict(value: Any) -> Any:
    """``value`` as strict-JSON-ready data (see the module docstring for the rule)."""
    value = _plain(value)
    if isinstance(value, list):
        return _strict_list(value, [], 0)[0]  # a top-level list has no key to record in
    if not isinstance(value, dict):
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError("a non-finite top-level number has no key to record it in")
        return value
    out: dict[str, Any] = {}
    for key, v in value.items():
        key = str(key)
        v = _plain(v)
        if isinstance(v, float) and not math.isfinite(v):
            out[key], out[key + SUFFIX] = None, kind_of(v)
        elif isinstance(v, list):
            found: list[list[Any]] = []
            out[key] = _strict_list(v, found, 0)[0]
            if found:
                out[key + SUFFIX] = found
        else:
            out[key] = to_strict(v) if isinstance(v, dict) else v
    return out


def _restore_list(values: list[Any], kinds: dict[int, float], start: int) -> tuple[list[Any], int]:
    out: list[Any] = []
    index = start
    for v in values:
        if isinstance(v, list):
            inner, index = _restore_list(v, kinds, index)
            out.append(inner)
            continue
        out.append(kinds.get(index, from_strict(v) if isinstance(v, dict) else v))
        index += 1
    return out, index


def from_strict(value: Any) -> Any:
    """Inverse of :func:`to_strict`: sibling ``_nonfinite`` keys folded back into their values."""
    if isinstance(value, list):
        return [from_strict(v) for v in value]
    if not isinstance(value, dict):
        return value
    out: dict[str, Any] = {}
    for key, v in value.items():
        if key.endswith(SUFFIX) and key[: -len(SUFFIX)] in value:
            continue
        note = value.get(key + SUFFIX)
        if note is not None and isinstance(v, list):
            v = _restore_list(v, {int(i): KINDS[k] for i, k in note}, 0)[0]
        elif note is not None:
            v = KINDS[note]
        else:
            v = from_strict(v)
        out[key] = v
    return out


def _refuse(name: str) -> Any:
    raise ValueError(f"not strict JSON: {name}")


def dumps(value: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``value`` (``allow_nan=False`` guards the rule)."""
    return json.dumps(to_strict(value), allow_nan=False, **kwargs)


def loads(text: str) -> Any:
    """Parse strict JSON (a bare ``NaN``/``Infinity`` is an error) and restore non-finite values."""
    return from_strict(json.loads(text, parse_constant=_refuse))
