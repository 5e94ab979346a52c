"""Paper Figs. 8 and 9: a normalised quantity of every run over time, with its spread.

Each run is drawn faint in its evader strategy's colour; over the runs the
mean is bold black (as in the paper), the median dashed and the band
between the 25 % and 75 % quantiles grey.  Runs end at capture; for the
statistics each run is held at its last value afterwards (a captured run
stays captured), so every time has all ``n`` runs.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._base import STRATEGY_COLOURS, TLABEL, finish, plt_

if TYPE_CHECKING:
    from ..results import EpisodeResult

__all__ = ["band_statistics", "fig_distance", "fig_max_eig"]


def _held(series: np.ndarray, length: int) -> np.ndarray:
    """Pad a 1-D series to ``length`` with its last value."""
    out = np.full(length, series[-1], dtype=float)
    out[: len(series)] = series
    return out


def band_statistics(curves: np.ndarray) -> dict[str, np.ndarray]:
    """Mean, median and quartiles over runs of ``curves`` (n, T): each shape (T,)."""
    q25, q50, q75 = np.quantile(curves, [0.25, 0.5, 0.75], axis=0)
    return {"mean": np.mean(curves, axis=0), "median": q50, "q25": q25, "q75": q75}


def _normalised_curves(
    episodes: Sequence[EpisodeResult], key: str, ax: Any, ylabel: str, title: str, log: bool = False
) -> Any:
    if len(episodes) == 0:
        raise ValueError("no episodes to plot")
    length = max(len(e.t) for e in episodes)
    curves = []
    draw = ax.semilogy if log else ax.plot
    alpha = float(np.clip(8.0 / len(episodes), 0.08, 0.5))  # many runs: fainter, so the spread reads
    for e in episodes:
        y = np.asarray(getattr(e, key), dtype=float)
        y = y / y[0]
        draw(e.t, y, color=STRATEGY_COLOURS.get(str(e.meta.get("strategy")), "0.5"), lw=0.6, alpha=alpha)
        curves.append(_held(y, length))
    longest = max(episodes, key=lambda e: len(e.t))
    dt = longest.t[1] - longest.t[0] if len(longest.t) > 1 else 1.0
    t = np.arange(length) * dt
    st = band_statistics(np.array(curves))
    ax.fill_between(t, st["q25"], st["q75"], color="0.35", alpha=0.3, lw=0, label="25-75 % of runs")
    draw(t, st["median"], color="0.15", lw=1.6, ls="--", label="median")
    draw(t, st["mean"], color="black", lw=2.4, label=f"mean of {len(episodes)} runs")
    for name, colour in STRATEGY_COLOURS.items():
        if any(e.meta.get("strategy") == name for e in episodes):
            ax.plot([], [], color=colour, lw=1.5, label=f"one run, {name} evader")
    ax.set(xlabel=TLABEL, ylabel=ylabel, title=title, xlim=(0.0, float(t[-1]) or 1.0))
    ax.legend(loc="upper right", fontsize=8)
    return ax


def fig_distance(episodes: Sequence[EpisodeResult], path: str | Path | None = None) -> Any:
    """Paper Fig. 8: smallest pursuer-evader distance ``min_i |p_i - x|`` over time over its initial value.

    Parameters
    ----------
    episodes : sequence of EpisodeResult
        At least one; each run's ``min_distance`` (T_k+1,) is drawn against its ``t``.
    path : str or Path, optional
        Where to save the PNG (the figure is then closed).

    Returns
    -------
    fig : matplotlib Figure
        Runs faint (by strategy), mean bold, median dashed, 25-75 % band (module doc).
    """
    fig, ax = plt_().subplots(figsize=(6.4, 4.2))
    _normalised_curves(
        episodes,
        "min_distance",
        ax,
        "min distance / initial (-)",
        "Smallest pursuer-evader distance (Fig. 8)",
    )
    ax.set_ylim(bottom=0.0)
    return finish(fig, path)


def fig_max_eig(episodes: Sequence[EpisodeResult], path: str | Path | None = None) -> Any:
    """Paper Fig. 9: largest eigenvalue of ``Sigma`` over time, divided by its initial value (log scale).

    Parameters and return as :func:`fig_distance` (the runs' ``max_eig``).
    """
    fig, ax = plt_().subplots(figsize=(6.4, 4.2))
    _normalised_curves(
        episodes, "max_eig", ax, "max eigenvalue of Sigma / initial (-)",
        "Largest eigenvalue of Sigma (Fig. 9)", log=True,
    )  # fmt: skip
    return finish(fig, path)
