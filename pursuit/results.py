"""Results of the closed loop: one episode's arrays, a batch of episodes, their statistics.

:class:`EpisodeResult` holds the recorded arrays of one episode
(:func:`pursuit.simulate`) with JSON/NPZ export and a plot;
:class:`BatchResult` the episodes of :func:`pursuit.run_batch` with the
settings that made them; :func:`summarize` the statistics of
``summary.json``.
"""

from __future__ import annotations

import json
import math
import statistics
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, is_dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from setmem import Ellipsoid

if TYPE_CHECKING:
    from .simulation import PursuitConfig

__all__ = ["BatchResult", "EpisodeResult", "summarize"]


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

    # -- export ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready export (inverse: :meth:`from_dict`)."""
        out: dict[str, Any] = {k: getattr(self, k).tolist() for k in self.ARRAYS}
        out.update(captured=bool(self.captured), capture_time=self.capture_time, meta=self.meta)
        return out

    def to_json(self, path: str | Path) -> None:
        """Write :meth:`to_dict` as JSON to ``path``."""
        Path(path).write_text(json.dumps(self.to_dict(), default=_json_default))

    def to_npz(self, path: str | Path) -> None:
        """Write the arrays, outcome and meta (as JSON) to a compressed ``.npz`` (no pickles)."""
        np.savez_compressed(
            path,
            **{k: getattr(self, k) for k in self.ARRAYS},
            captured=self.captured,
            capture_time=np.nan if self.capture_time is None else self.capture_time,
            meta=json.dumps(self.meta, default=_json_default),
        )

    @classmethod
    def from_npz(cls, path: str | Path) -> EpisodeResult:
        """Read a :meth:`to_npz` file."""
        with np.load(path, allow_pickle=False) as z:
            ct = float(z["capture_time"])
            return cls(
                **{k: z[k] for k in cls.ARRAYS if k in z.files},
                captured=bool(z["captured"]),
                capture_time=None if np.isnan(ct) else ct,
                meta=json.loads(str(z["meta"])),
            )

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> EpisodeResult:
        """The result of a :meth:`to_dict` export."""
        arrays = {
            k: np.asarray(data[k], dtype=bool if k in ("inside", "fallback") else float)
            for k in cls.ARRAYS
            if k in data
        }
        return cls(**arrays, captured=data["captured"], capture_time=data["capture_time"], meta=data["meta"])

    def plot(self, ax: Any = None, snapshot: int | None = None, show_cell: bool = True) -> Any:
        """Trajectories and the estimate at ``snapshot`` (default: the last record); needs matplotlib."""
        from .plot import plot_episode

        return plot_episode(self, ax=ax, snapshot=snapshot, show_cell=show_cell)


def _json_default(o: Any) -> Any:
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if is_dataclass(o) and not isinstance(o, type):
        return asdict(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def summarize(episodes: Sequence[EpisodeResult]) -> dict[str, Any]:
    """Aggregate statistics of a list of :class:`EpisodeResult` (one ``summary.json`` block)."""
    n = len(episodes)
    times = [e.capture_time for e in episodes if e.captured and e.capture_time is not None]
    incs = [x for x in (e.max_area_increase for e in episodes) if not math.isnan(x)]
    return {
        "episodes": n,
        "captured": len(times),
        "capture_rate": len(times) / n if n else float("nan"),
        "median_capture_time": statistics.median(times) if times else None,
        "timeouts": n - len(times),
        "containment_violations": int(sum(e.containment_violations for e in episodes)),
        "max_area_increase_between_updates": max(incs) if incs else None,
        # share of pursuer decisions taken by the fallback (cell undefined or unbounded)
        "fallback_fraction": float(np.mean(np.concatenate([e.fallback for e in episodes]))) if n else None,
    }


@dataclass
class BatchResult:
    """Episodes of a batch, in task order, with the settings that made them.

    Attributes
    ----------
    episodes : list of EpisodeResult
        Policy-major, then scenario, then strategy.
    config : PursuitConfig
        The configuration (each policy's episodes ran it with that policy).
    seed : int
        The root seed of the per-episode generators.
    policies, strategies : tuple of str
        Their labels, in the order given.
    extra : dict
        Further settings for :meth:`summary` (e.g. the scenario distribution).
    """

    episodes: list[EpisodeResult]
    config: PursuitConfig
    seed: int
    policies: tuple[str, ...]
    strategies: tuple[str, ...]
    extra: dict[str, Any] = field(default_factory=dict)

    def select(self, policy: str | None = None, strategy: str | None = None) -> list[EpisodeResult]:
        """Episodes of one policy and/or strategy (by label)."""
        return [
            e
            for e in self.episodes
            if (policy is None or e.meta["policy"] == policy)
            and (strategy is None or e.meta["strategy"] == strategy)
        ]

    def summary(self, main_policy: str = "area_min") -> dict[str, Any]:
        """The ``summary.json`` content: main policy per strategy, baselines, config."""
        out: dict[str, Any] = {
            "strategies": {},
            "baselines": {},
            "config": {**self.config.to_dict(), "seed": self.seed, **self.extra},
        }
        for pol in self.policies:
            group = {s: summarize(self.select(pol, s)) for s in self.strategies}
            if pol == main_policy:
                out["strategies"] = group
            else:
                out["baselines"][pol] = group
        return out
