"""Tidy pandas frames of results (the optional ``pandas`` extra).

- :func:`episode_frame`: one row per record ``j = 0..T`` of an episode;
- :func:`batch_frame`: one row per episode of a batch;
- :func:`batch_steps_frame`: the per-record frames of every episode, with
  the episode's keys in front.

Coordinates are split into columns by axis, ``x``, ``y`` (and ``z``):
``evader_x``, ``pursuer0_x``, ``center_x``, and the upper triangle of the
estimate's shape matrix ``Sigma``, ``shape_xx``, ``shape_xy``, ...
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

    from .results import BatchResult, EpisodeResult

__all__ = ["batch_frame", "batch_steps_frame", "episode_frame"]

#: Columns of the per-episode frame taken from the episode's labels, in front of the outcomes.
KEY_COLUMNS = ("policy", "strategy", "filter", "scenario", "seed")


def _pandas() -> Any:
    try:
        import pandas
    except ImportError as exc:
        raise ImportError(
            "to_pandas needs pandas, the optional 'pandas' extra: pip install setmem-pursuit[pandas]"
        ) from exc
    return pandas


def _axes(d: int) -> list[str]:
    return list("xyz") if d <= 3 else [f"x{k}" for k in range(d)]


def _step_columns(e: EpisodeResult) -> dict[str, np.ndarray]:
    """The per-record columns of one episode, each of length ``T + 1``."""
    n_rec, n_pursuers, d = e.pursuers.shape
    ax = _axes(d)[:d]
    cols: dict[str, np.ndarray] = {"step": np.arange(n_rec), "t": e.t}
    cols.update({f"evader_{a}": e.evader[:, k] for k, a in enumerate(ax)})
    for i in range(n_pursuers):
        cols.update({f"pursuer{i}_{a}": e.pursuers[:, i, k] for k, a in enumerate(ax)})
    cols.update({f"center_{a}": e.center[:, k] for k, a in enumerate(ax)})
    for k in range(d):
        cols.update({f"shape_{ax[k]}{ax[m]}": e.shape[:, k, m] for m in range(k, d)})
    increase = np.full(n_rec, np.nan)
    increase[: len(e.area_increase)] = e.area_increase  # row j: the move from record j to j + 1
    cols.update(
        area=e.area,
        min_distance=e.min_distance,
        max_eig=e.max_eig,
        inside=e.inside,
        fallback=e.fallback,
        area_increase=increase,
    )
    return cols


def episode_frame(e: EpisodeResult) -> pd.DataFrame:
    """One row per record of ``e`` (see :meth:`pursuit.EpisodeResult.to_pandas`)."""
    return _pandas().DataFrame(_step_columns(e))


def _episode_row(k: int, e: EpisodeResult) -> dict[str, Any]:
    s = e.summary()
    row: dict[str, Any] = {"episode": k, **{c: s.pop(c) for c in KEY_COLUMNS if c in s}}
    ct = s.pop("capture_time")
    row.update(
        captured=s.pop("captured"),
        capture_time=np.nan if ct is None else float(ct),
        timeout=not e.captured,
    )
    return {**row, **s}  # steps, violations, max increase, fallback fraction, further labels


def batch_frame(batch: BatchResult) -> pd.DataFrame:
    """One row per episode of ``batch`` (see :meth:`pursuit.BatchResult.to_pandas`)."""
    return _pandas().DataFrame([_episode_row(k, e) for k, e in enumerate(batch.episodes)])


def batch_steps_frame(batch: BatchResult) -> pd.DataFrame:
    """The per-record frames of every episode, concatenated, with the episode's keys in front.

    Columns missing from some episodes (fewer pursuers, a lower dimension) are nan there.
    """
    pd = _pandas()
    parts = [_step_columns(e) for e in batch.episodes]
    lengths = [len(c["t"]) for c in parts]
    cols: dict[str, Any] = {"episode": np.repeat(np.arange(len(parts), dtype=np.int64), lengths)}
    for key in KEY_COLUMNS:
        if any(key in e.meta for e in batch.episodes):
            values = [e.meta.get(key) for e in batch.episodes]
            cols[key] = [v for v, n in zip(values, lengths) for _ in range(n)]
    for name in dict.fromkeys(c for p in parts for c in p):  # every column, in first-seen order
        chunks = [p[name] if name in p else np.full(n, np.nan) for p, n in zip(parts, lengths)]
        cols[name] = np.concatenate(chunks) if chunks else np.zeros(0)
    return pd.DataFrame(cols)
