"""Results of the closed loop: one episode's arrays, a batch of episodes, their statistics.

:class:`EpisodeResult` holds the recorded arrays of one episode
(:func:`pursuit.simulate`), :class:`BatchResult` the episodes of
:func:`pursuit.run_batch` with the settings that made them.  Both are data:
strict JSON and NPZ files that read back exactly (:mod:`pursuit.results_io`),
tidy pandas frames (:mod:`pursuit.results_pandas`) and plots;
:meth:`BatchResult.summary` gives the statistics of ``summary.json``
(:class:`~pursuit.results_summary.BatchSummary`, :func:`summarize`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from setmem import Ellipsoid

from . import _json
from . import results_io as _io
from .results_summary import BatchSummary, summarize

if TYPE_CHECKING:
    from .simulation import PursuitConfig

__all__ = ["BatchResult", "BatchSummary", "EpisodeResult", "summarize"]


def _no_fallback() -> np.ndarray:
    return np.zeros(0, dtype=bool)


@dataclass
class EpisodeResult:
    """Recorded arrays of one episode (``T`` steps, ``N`` pursuers, dimension ``d``).

    Attributes
    ----------
    t : (T+1,) times
    evader : (T+1, d) true evader positions
    pursuers : (T+1, N, d)
    center, shape : (T+1, d), (T+1, d, d) the estimate ``E(mu, Sigma)``
    area : (T+1,) uncertainty-aware cell measure ``A_E`` (area in 2-D, volume
        in 3-D; inf if unbounded, nan at capture)
    min_distance : (T+1,) smallest true pursuer-evader distance
    max_eig : (T+1,) largest eigenvalue of ``Sigma``
    inside : (T+1,) bool, truth inside the estimate
    area_increase : (T,) relative growth of ``A_E`` from the pursuers' move
        alone, estimate held fixed (nan where undefined)
    fallback : (T+1,) bool, the policy acted through its fallback (cell
        undefined or unbounded) for the move from this record; all False
        when not given
    captured : bool
    capture_time : float or None
    meta : dict (strategy, policy, filter labels, seed, scenario index, ...)
    """

    t: np.ndarray
    evader: np.ndarray
    pursuers: np.ndarray
    center: np.ndarray
    shape: np.ndarray
    area: np.ndarray
    min_distance: np.ndarray
    max_eig: np.ndarray
    inside: np.ndarray
    area_increase: np.ndarray
    captured: bool
    capture_time: float | None
    meta: dict[str, Any] = field(default_factory=dict)
    fallback: np.ndarray = field(default_factory=_no_fallback)

    #: Names of the recorded arrays (exported and compared).
    ARRAYS: ClassVar[tuple[str, ...]] = (
        "t", "evader", "pursuers", "center", "shape", "area", "min_distance", "max_eig", "inside",
        "area_increase", "fallback",
    )  # fmt: skip

    def __post_init__(self) -> None:
        if self.fallback.size == 0 and len(self.t):
            self.fallback = np.zeros(len(self.t), dtype=bool)

    @property
    def steps(self) -> int:
        """Number of measurement intervals ``T``."""
        return len(self.t) - 1

    @property
    def containment_violations(self) -> int:
        """Number of recorded times at which the truth was outside the estimate."""
        return int(np.sum(~self.inside))

    @property
    def max_area_increase(self) -> float:
        """Largest relative ``A_E`` growth from one pursuer move (Theorem 1 check)."""
        a = self.area_increase[~np.isnan(self.area_increase)]  # inf (a move that unbounds the cell) counts
        return float(a.max()) if a.size else float("nan")

    def estimate(self, j: int) -> Ellipsoid:
        """The estimate at record ``j`` as a :class:`setmem.Ellipsoid`."""
        return Ellipsoid(self.center[j], self.shape[j])

    def summary(self) -> dict[str, Any]:
        """Scalars of the episode (JSON-ready)."""
        return {
            "captured": bool(self.captured),
            "capture_time": self.capture_time,
            "steps": self.steps,
            "containment_violations": self.containment_violations,
            "max_area_increase": self.max_area_increase,
            "fallback_fraction": float(np.mean(self.fallback)),
            **{k: v for k, v in self.meta.items() if k != "config"},
        }

    def __repr__(self) -> str:
        labels = "".join(f"{k}={self.meta[k]!r}, " for k in ("policy", "strategy") if k in self.meta)
        return (
            f"EpisodeResult({labels}steps={self.steps}, captured={bool(self.captured)}, "
            f"capture_time={self.capture_time!r})"
        )

    # -- export ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The arrays as (nested) lists, the outcome and the labels (inverse: :meth:`from_dict`).

        Non-finite values stay Python floats here; :meth:`to_json` writes them as strict JSON.
        """
        out: dict[str, Any] = {k: getattr(self, k).tolist() for k in self.ARRAYS}
        out.update(captured=bool(self.captured), capture_time=self.capture_time, meta=self.meta)
        return out

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeResult:
        """The episode of a :meth:`to_dict` export, or of a parsed :meth:`to_json` text.

        Strict-JSON ``_nonfinite`` entries are folded back; a header, if any, is checked.
        """
        return cls(
            **_io.episode_fields(_io.check_header(data, _io.EPISODE_FORMAT, legacy_ok=True), cls.ARRAYS)
        )

    def to_json(self, path: str | Path | None = None) -> str:
        """Strict JSON (RFC 8259) of the episode, written to ``path`` if given; returns the text.

        A header (``format``, ``format_version``, the package ``version``) and
        :meth:`to_dict`; inf and nan are ``null`` with a sibling
        ``"<key>_nonfinite"`` entry (:mod:`pursuit._json`).  Labels in ``meta``
        must be JSON data (numpy scalars become numbers, tuples lists).
        """
        data = {**_io.header(_io.EPISODE_FORMAT), **_io.episode_strict(self, self.ARRAYS)}
        return _io.write_text(_io.dumps_strict(data), path)

    @classmethod
    def from_json(cls, path_or_text: str | Path) -> EpisodeResult:
        """The episode of a :meth:`to_json` export: a file path or the JSON text itself.

        ``from_json(r.to_json())`` equals ``r`` array by array (dtypes, inf and nan included).
        """
        return cls.from_dict(_io.loads(_io.read_text(path_or_text)))

    def to_npz(self, path: str | Path) -> None:
        """Write the arrays as arrays and the outcome and labels as JSON (``metadata``) to a ``.npz``.

        Compressed, no pickles: read it with :meth:`from_npz` or ``numpy.load(path)``.
        """
        meta = {**_io.header(_io.EPISODE_FORMAT), "captured": bool(self.captured)}
        meta.update(capture_time=self.capture_time, meta=self.meta)
        np.savez_compressed(path, **{k: getattr(self, k) for k in self.ARRAYS}, metadata=_io.dumps(meta))

    @classmethod
    def from_npz(cls, path: str | Path) -> EpisodeResult:
        """Read a :meth:`to_npz` file (also the older layout with ``captured``/``capture_time``/``meta``)."""
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in cls.ARRAYS if k in z.files}
            if "meta" not in z.files:
                m = _io.metadata_from_npz(z, _io.EPISODE_FORMAT)
            else:  # the layout before the header
                ct = float(z["capture_time"])
                m = {"captured": bool(z["captured"]), "capture_time": None if np.isnan(ct) else ct}
                m["meta"] = _json.from_strict(_io.loads(str(z["meta"])))
        return cls(**arrays, captured=bool(m["captured"]), capture_time=m["capture_time"], meta=m["meta"])

    def to_pandas(self) -> Any:
        """A tidy :class:`pandas.DataFrame`, one row per record ``j = 0..T`` (needs the pandas extra).

        Columns: ``step``, ``t``, ``evader_x``, ``evader_y`` (``evader_z``),
        ``pursuer{i}_x``, ... for every pursuer, ``center_x``, ...,
        ``shape_xx``, ``shape_xy``, ... (upper triangle of ``Sigma``),
        ``area`` (``A_E``: area in 2-D, volume in 3-D), ``min_distance``,
        ``max_eig``, ``inside``, ``fallback`` and ``area_increase`` (row ``j``:
        the move from record ``j``; nan in the last row).
        """
        from .results_pandas import episode_frame

        return episode_frame(self)

    def plot(self, ax: Any = None, snapshot: int | None = None, show_cell: bool = True) -> Any:
        """Trajectories and the estimate at ``snapshot`` (default: the last record); needs matplotlib."""
        from .plot import plot_episode

        return plot_episode(self, ax=ax, snapshot=snapshot, show_cell=show_cell)


@dataclass
class BatchResult:
    """Episodes of a batch, in task order, with the settings that made them.

    Attributes
    ----------
    episodes : list of EpisodeResult
        Policy-major, then scenario, then strategy.
    config : PursuitConfig or dict
        The configuration (each policy's episodes ran it with that policy).
        A batch read from a file has a :class:`PursuitConfig` again when
        every part of it was given by name (filter, policy, fallback, a
        :class:`~pursuit.sensing.Sensing`); with parts given as objects it
        keeps their labels, ``config.to_dict()``, as a dict.
    seed : int
        The root seed of the per-episode generators.
    policies, strategies : tuple of str
        Their labels, in the order given.
    extra : dict
        Further settings for :meth:`summary` (e.g. the scenario distribution).
    """

    episodes: list[EpisodeResult]
    config: PursuitConfig | dict[str, Any]
    seed: int
    policies: tuple[str, ...]
    strategies: tuple[str, ...]
    extra: dict[str, Any] = field(default_factory=dict)

    def __repr__(self) -> str:
        return (
            f"BatchResult({len(self.episodes)} episodes: policies={self.policies}, "
            f"strategies={self.strategies}, seed={self.seed})"
        )

    def select(self, policy: str | None = None, strategy: str | None = None) -> list[EpisodeResult]:
        """Episodes of one policy and/or strategy (by label)."""
        return [
            e
            for e in self.episodes
            if (policy is None or e.meta["policy"] == policy)
            and (strategy is None or e.meta["strategy"] == strategy)
        ]

    def config_dict(self) -> dict[str, Any]:
        """The configuration as JSON-ready data (``PursuitConfig.to_dict()``)."""
        return dict(self.config) if isinstance(self.config, dict) else self.config.to_dict()

    def summary(self, main_policy: str = "area_min") -> BatchSummary:
        """Statistics per policy and strategy (:class:`BatchSummary`; ``to_dict()`` is ``summary.json``).

        ``strategies`` holds :func:`summarize` of ``main_policy`` per
        strategy, ``baselines`` the same for every other policy, ``config``
        the configuration, the root seed and :attr:`extra`.  ``str()`` of it
        is the README table.
        """
        strategies: dict[str, Any] = {}
        baselines: dict[str, Any] = {}
        for pol in self.policies:
            group = {s: summarize(self.select(pol, s)) for s in self.strategies}
            if pol == main_policy:
                strategies = group
            else:
                baselines[pol] = group
        config = {**self.config_dict(), "seed": self.seed, **self.extra}
        return BatchSummary(strategies, baselines, config, main_policy)

    def plot(self, ax: Any = None) -> Any:
        """Capture-time distributions per policy and strategy with 95 % intervals (needs matplotlib).

        Drawn by :func:`pursuit.plot.plot_batch`; returns its axes (one panel per strategy).
        """
        from .plot import plot_batch

        return plot_batch(self, ax=ax)

    # -- export ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Header, settings and every episode's :meth:`EpisodeResult.to_dict` (inverse: :meth:`from_dict`)."""
        episodes = [e.to_dict() for e in self.episodes]
        return {**_io.header(_io.BATCH_FORMAT), **self._settings(), "episodes": episodes}

    def _settings(self) -> dict[str, Any]:
        return {
            "seed": self.seed,
            "policies": list(self.policies),
            "strategies": list(self.strategies),
            "config": self.config_dict(),
            # whether the config's parts were all names, so that reading rebuilds a PursuitConfig
            "config_named": not isinstance(self.config, dict) and _io.config_named(self.config),
            "extra": self.extra,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BatchResult:
        """The batch of a :meth:`to_dict` export or of a parsed :meth:`to_json` text (header checked)."""
        _io.check_header(data, _io.BATCH_FORMAT)
        settings = _json.from_strict({k: v for k, v in data.items() if k != "episodes"})
        return cls._from_parts(settings, [EpisodeResult.from_dict(e) for e in data["episodes"]])

    @classmethod
    def _from_parts(cls, data: dict[str, Any], episodes: list[EpisodeResult]) -> BatchResult:
        return cls(
            episodes,
            _io.config_from(data["config"], bool(data.get("config_named", False))),
            int(data["seed"]),
            tuple(data["policies"]),
            tuple(data["strategies"]),
            dict(data.get("extra") or {}),
        )

    def to_json(self, path: str | Path | None = None) -> str:
        """Strict JSON (RFC 8259) of :meth:`to_dict`, written to ``path`` if given; returns the text.

        ``from_json(b.to_json())`` equals ``b``: every episode array by array,
        the seed, labels and config; tuples in :attr:`extra` come back as lists.
        """
        data = _json.to_strict({**_io.header(_io.BATCH_FORMAT), **self._settings()})
        data["episodes"] = [_io.episode_strict(e, EpisodeResult.ARRAYS) for e in self.episodes]
        return _io.write_text(_io.dumps_strict(data), path)

    @classmethod
    def from_json(cls, path_or_text: str | Path) -> BatchResult:
        """The batch of a :meth:`to_json` export: a file path or the JSON text itself."""
        return cls.from_dict(_io.loads(_io.read_text(path_or_text)))

    def to_npz(self, path: str | Path) -> None:
        """Every episode's arrays stacked (:mod:`pursuit.results_io`), the rest as JSON ``metadata``."""
        arrays: dict[str, Any] = {}
        for k in EpisodeResult.ARRAYS:
            arrays.update(_io.stack([getattr(e, k) for e in self.episodes], k))
        meta = {**_io.header(_io.BATCH_FORMAT), **self._settings()}
        meta["episodes"] = [
            {"captured": bool(e.captured), "capture_time": e.capture_time, "meta": e.meta}
            for e in self.episodes
        ]
        np.savez_compressed(path, **arrays, metadata=_io.dumps(meta))

    @classmethod
    def from_npz(cls, path: str | Path) -> BatchResult:
        """Read a :meth:`to_npz` file."""
        with np.load(path, allow_pickle=False) as z:
            m = _io.metadata_from_npz(z, _io.BATCH_FORMAT)
            per: dict[str, Any] = {k: _io.unstack(z[k], z[f"{k}_shapes"]) for k in EpisodeResult.ARRAYS}
        outcomes = m["episodes"]
        if any(len(v) != len(outcomes) for v in per.values()):
            raise ValueError(f"{path}: the stacked arrays do not hold {len(outcomes)} episodes")
        episodes = [EpisodeResult(**{k: per[k][j] for k in per}, **outcomes[j]) for j in range(len(outcomes))]
        return cls._from_parts(m, episodes)

    def to_pandas(self, steps: bool = False) -> Any:
        """A tidy :class:`pandas.DataFrame` of the batch (needs the pandas extra).

        ``steps=False``: one row per episode, in task order: ``episode``
        (index in :attr:`episodes`), ``policy``, ``strategy``, ``filter``,
        ``scenario``, ``seed`` (the root seed), ``captured``,
        ``capture_time`` (nan for a timeout), ``timeout``, ``steps``,
        ``containment_violations``, ``max_area_increase``,
        ``fallback_fraction``, then any further labels.  ``steps=True``: the
        per-record frames of :meth:`EpisodeResult.to_pandas` of every
        episode, concatenated, behind the keys ``episode``, ``policy``,
        ``strategy``, ``filter``, ``scenario``, ``seed``.
        """
        from .results_pandas import batch_frame, batch_steps_frame

        return batch_steps_frame(self) if steps else batch_frame(self)
