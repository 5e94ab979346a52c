"""Files of results: the strict-JSON and NPZ layouts of episodes and batches.

Every export carries a header, ``{"format": "pursuit.EpisodeResult" or
"pursuit.BatchResult", "format_version": 1, "version": <package version>}``.
JSON is strict (RFC 8259, :mod:`pursuit._json`): a non-finite number is
``null`` with a sibling ``"<key>_nonfinite"`` entry, restored on reading.
JSON floats are written with ``repr``, so every float64 comes back exactly.

NPZ files hold arrays as arrays and everything else as one JSON string under
the key ``metadata`` (read with ``allow_pickle=False``).  In a batch file the
episodes' records are stacked: ``z[name]`` is the concatenation of every
episode's array along axis 0 (raveled when their trailing shapes differ) and
``z[name + "_shapes"]``, of shape (episodes, ndim), the shape of each.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from . import _json

if TYPE_CHECKING:
    from .simulation import PursuitConfig

__all__ = ["BATCH_FORMAT", "EPISODE_FORMAT", "FORMAT_VERSION", "header", "package_version"]

#: The layout version written; files with a larger one are refused.
FORMAT_VERSION = 1
EPISODE_FORMAT = "pursuit.EpisodeResult"
BATCH_FORMAT = "pursuit.BatchResult"
#: Recorded arrays holding booleans (the others hold float64).
BOOL_ARRAYS = ("inside", "fallback")


def package_version() -> str:
    """``pursuit.__version__``: the installed version of ``setmem-pursuit``."""
    from . import __version__  # at call time: the package is initialised by then

    return str(__version__)


def header(kind: str) -> dict[str, Any]:
    """The header of an export of ``kind`` (:data:`EPISODE_FORMAT` or :data:`BATCH_FORMAT`)."""
    return {"format": kind, "format_version": FORMAT_VERSION, "version": package_version()}


def check_header(data: Any, kind: str, *, legacy_ok: bool = False) -> dict[str, Any]:
    """``data`` if it is a dict holding an export of ``kind`` of a readable version, else a ValueError.

    ``legacy_ok``: a dict without a header (an episode written before headers existed) passes.
    """
    if not isinstance(data, dict):
        raise ValueError(f"expected a {kind} export (a JSON object), got {type(data).__name__}")
    fmt = data.get("format")
    if fmt is None and legacy_ok:
        return data
    if fmt != kind:
        raise ValueError(f"expected a {kind} export, got format {fmt!r}")
    version = data.get("format_version")
    if not isinstance(version, int) or not 1 <= version <= FORMAT_VERSION:
        raise ValueError(
            f"{kind} format_version {version!r} is not readable by this version "
            f"({package_version()}, reads 1..{FORMAT_VERSION})"
        )
    return data


def read_text(path_or_text: str | Path) -> str:
    """JSON text given as it is (a string starting with ``{``) or the content of a file."""
    if isinstance(path_or_text, str) and path_or_text.lstrip().startswith("{"):
        return path_or_text
    if not isinstance(path_or_text, (str, Path)):
        raise TypeError(f"expected a path or JSON text, got {type(path_or_text).__name__}")
    return Path(path_or_text).read_text()


def write_text(text: str, path: str | Path | None) -> str:
    """Write ``text`` to ``path`` (if given) and return it."""
    if path is not None:
        Path(path).write_text(text)
    return text


def strict_arrays(arrays: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The arrays as nested lists in the layout of :func:`pursuit._json.to_strict`, found with numpy.

    A non-finite float becomes None and is listed in the sibling key
    ``"<name>_nonfinite"`` as ``[flat row-major index, kind]``; the same
    text as ``_json.to_strict`` gives, without visiting every number in Python.
    """
    out: dict[str, Any] = {}
    for name, a in arrays.items():
        a = np.asarray(a)
        bad = ~np.isfinite(a) if a.dtype.kind == "f" else np.zeros(a.shape, dtype=bool)
        if not bad.any():
            out[name] = a.tolist()
            continue
        obj = a.astype(object)  # Python floats, so that None can take the non-finite places
        obj[bad] = None
        out[name] = obj.tolist()
        index = np.flatnonzero(bad)
        flat = a.reshape(-1)
        out[name + _json.SUFFIX] = [[int(i), _json.kind_of(float(flat[i]))] for i in index]
    return out


def array_from(data: Mapping[str, Any], name: str, dtype: type) -> np.ndarray:
    """Inverse of :func:`strict_arrays` for one array: ``None`` and its sibling entries restored."""
    out: np.ndarray = np.array(data[name], dtype=dtype)  # None -> nan (overwritten below with its kind)
    for i, kind in data.get(name + _json.SUFFIX) or ():
        out.reshape(-1)[int(i)] = _json.KINDS[kind]
    return out


def episode_strict(e: Any, names: Sequence[str]) -> dict[str, Any]:
    """Strict-JSON-ready dict of an episode: its arrays (:func:`strict_arrays`), outcome and labels."""
    rest = {"captured": bool(e.captured), "capture_time": e.capture_time, "meta": e.meta}
    return {**strict_arrays({k: getattr(e, k) for k in names}), **_json.to_strict(rest)}


def episode_fields(data: dict[str, Any], names: Sequence[str]) -> dict[str, Any]:
    """Constructor arguments of an episode from its exported dict (non-finite values restored).

    Arrays are float64, :data:`BOOL_ARRAYS` bool; ``fallback`` may be missing (older exports).
    """
    missing = [k for k in (*names, "captured", "capture_time") if k not in data and k != "fallback"]
    if missing:
        raise ValueError(f"not an EpisodeResult export: missing {', '.join(missing)}")
    out: dict[str, Any] = {
        k: array_from(data, k, bool if k in BOOL_ARRAYS else float) for k in names if k in data
    }
    skip = {*names, *(k + _json.SUFFIX for k in names)}
    rest = _json.from_strict({k: v for k, v in data.items() if k not in skip})
    ct = rest["capture_time"]
    out.update(
        captured=bool(rest["captured"]),
        capture_time=None if ct is None else float(ct),
        meta=dict(rest.get("meta") or {}),
    )
    return out


def dumps(data: Any) -> str:
    """Strict JSON text of ``data`` (:func:`pursuit._json.dumps`)."""
    return _json.dumps(data)


def dumps_strict(data: Any) -> str:
    """JSON text of data already in the strict layout (``allow_nan=False`` guards it)."""
    return json.dumps(data, allow_nan=False)


def loads(text: str) -> Any:
    """Parse JSON text as it is (``_nonfinite`` entries not yet folded back).

    Bare ``NaN``/``Infinity`` (files written before the output was strict) are read too.
    """
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not valid JSON: {exc}") from None


# -- configuration ------------------------------------------------------------------
def config_named(config: PursuitConfig) -> bool:
    """Whether ``config`` is all names and built-in settings, so its ``to_dict()`` rebuilds it exactly."""
    from .sensing import Sensing

    parts = (config.filter, config.policy, config.fallback)
    return all(isinstance(p, str) for p in parts) and type(config.sensing) is Sensing


def config_from(data: Any, named: bool) -> PursuitConfig | dict[str, Any]:
    """The :class:`PursuitConfig` of an exported ``config.to_dict()`` if it was all names, else the dict."""
    from .sensing import Sensing
    from .simulation import PursuitConfig

    if not (named and isinstance(data, dict) and isinstance(data.get("sensing"), dict)):
        return data
    try:
        return PursuitConfig(**{**data, "sensing": Sensing(**data["sensing"])})
    except (TypeError, ValueError):  # written by another version with other settings: keep the data
        return data


# -- stacked arrays (batch NPZ) ------------------------------------------------------
def stack(arrays: Sequence[np.ndarray], name: str) -> dict[str, np.ndarray]:
    """``{name: stacked data, name_shapes: (n, ndim) shapes}`` of one recorded array of every episode."""
    if not arrays:
        return {name: np.zeros(0), f"{name}_shapes": np.zeros((0, 1), dtype=np.int64)}
    shapes = np.array([a.shape for a in arrays], dtype=np.int64)
    if len({a.shape[1:] for a in arrays}) == 1:
        data = np.concatenate(arrays, axis=0)
    else:  # e.g. 2-D and 3-D episodes in one batch
        data = np.concatenate([a.ravel() for a in arrays])
    return {name: data, f"{name}_shapes": shapes}


def unstack(data: np.ndarray, shapes: np.ndarray) -> list[np.ndarray]:
    """Inverse of :func:`stack`: the arrays of the episodes, in order."""
    flat = data.ravel()
    sizes = [int(np.prod(s)) for s in shapes]
    if sum(sizes) != flat.size:
        raise ValueError(
            f"stacked data of {flat.size} values does not match the shapes ({sum(sizes)} values)"
        )
    bounds = np.cumsum([0, *sizes])
    return [flat[a:b].reshape(tuple(int(n) for n in s)) for a, b, s in zip(bounds[:-1], bounds[1:], shapes)]


def metadata_from_npz(z: Any, kind: str) -> dict[str, Any]:
    """The checked ``metadata`` JSON of an NPZ export."""
    if "metadata" not in z.files:
        raise ValueError(f"not a {kind} NPZ export: no 'metadata' entry (keys {sorted(z.files)})")
    return check_header(_json.from_strict(loads(str(z["metadata"]))), kind)
