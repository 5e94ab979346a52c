"""One episode's state at a record: trails, estimate, cell, agents, capture radius (2-D).

Used by :func:`plot_episode`, :func:`fig_snapshots` (paper Fig. 10) and the
animation.  The cell drawn at record ``j`` is the one the policy saw: the
uncertainty-aware cell of the estimate ``E_j`` and the pursuers ``P_j``,
defined only when no pursuer is inside ``E_j``, the pursuers are distinct
and the run is not over; a panel without a cell says which of these failed.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from setmem import Ellipsoid

from ..errors import InvalidConfigurationError
from ..reachable import SafeReachableSet
from ._base import XLABEL, YLABEL, capture_radius_of, circle, colours, finish, frame, note, plt_, set_frame
from .planar import draw_estimate, draw_unbounded, mark_exits

if TYPE_CHECKING:
    from ..results import EpisodeResult

__all__ = ["Snapshot", "draw_snapshot", "fig_snapshots", "plot_episode", "snapshot_frame", "take_snapshot"]

#: tolerance of "pursuer inside E" (the simulation's)
INSIDE_TOL = 1e-9


@dataclass(frozen=True)
class Snapshot:
    """Record ``j`` of an episode: estimate, pursuers, truth and the cell's boundary or why there is none.

    Attributes
    ----------
    j : int
    estimate : setmem.Ellipsoid
    pursuers : ndarray, shape (N, 2)
    evader : ndarray, shape (2,)
    boundary : ndarray, shape (n, 2) or None
        Closed polyline of a bounded cell.
    reason : str or None
        Why no bounded cell is drawn (None when there is one).
    unbounded : bool
        The cell exists but is unbounded (drawn from its definition).
    """

    j: int
    estimate: Ellipsoid
    pursuers: np.ndarray
    evader: np.ndarray
    boundary: np.ndarray | None
    reason: str | None
    unbounded: bool = False


def take_snapshot(result: EpisodeResult, j: int, show_cell: bool = True) -> Snapshot:
    """The :class:`Snapshot` of record ``j`` (negative ``j`` counts from the end)."""
    T = len(result.t)
    if not -T <= j < T:
        raise IndexError(f"snapshot index {j} out of range for an episode with {T} records")
    j = j % T
    E, P, e = result.estimate(j), np.asarray(result.pursuers[j]), np.asarray(result.evader[j])
    if not show_cell:
        return Snapshot(j, E, P, e, None, None)
    if result.captured and j == T - 1:
        return Snapshot(j, E, P, e, None, f"captured at t = {result.t[j]:g} s: no cell")
    if np.any(E.contains(P, tol=INSIDE_TOL)):
        return Snapshot(j, E, P, e, None, "pursuer inside E: no cell (fallback)")
    try:
        S = SafeReachableSet(E, P)
    except InvalidConfigurationError:
        return Snapshot(j, E, P, e, None, "two pursuers coincide: no cell")
    if not S.bounded:
        return Snapshot(j, E, P, e, None, "cell unbounded: fallback", unbounded=True)
    q, _ = S.boundary(400)
    return Snapshot(j, E, P, e, np.vstack([q, q[:1]]), None)


def snapshot_frame(
    result: EpisodeResult, shots: list[Snapshot], radius: float, whole_cells: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    """A square frame holding every trajectory point and the shots' estimates and capture circles.

    With ``whole_cells`` it also holds every shot's cell; otherwise (an
    animation, where one long thin cell would shrink every frame) it is the
    agents' frame grown by 15 % on each side, and cells reaching beyond it
    are marked where they leave it.
    """
    ring = radius * np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    pts = [result.pursuers.reshape(-1, 2), result.evader]
    for s in shots:
        pts += [s.estimate.boundary_points(100), s.evader + ring]
        if s.boundary is not None and whole_cells:
            pts.append(s.boundary)
    return frame(np.vstack(pts), pad=0.03 if whole_cells else 0.15)


def draw_snapshot(
    result: EpisodeResult,
    s: Snapshot,
    ax: Any,
    lo: np.ndarray,
    hi: np.ndarray,
    radius: float,
    trail: bool = True,
) -> None:
    """Draw one :class:`Snapshot` in the frame ``[lo, hi]`` with legend labels on every artist."""
    j, P = s.j, s.pursuers
    cols = colours(P.shape[0])
    if trail:
        for i in range(P.shape[0]):
            ax.plot(result.pursuers[: j + 1, i, 0], result.pursuers[: j + 1, i, 1], color=cols[i], lw=0.8,
                    alpha=0.6, label="pursuer trails" if i == 0 else None)  # fmt: skip
        ax.plot(result.evader[: j + 1, 0], result.evader[: j + 1, 1], color="tab:red", lw=0.8, ls=":",
                label="evader trail")  # fmt: skip
    if s.boundary is not None:
        ax.plot(s.boundary[:, 0], s.boundary[:, 1], color="black", lw=1.2, label="uncertainty-aware cell")
        if np.any(s.boundary < lo) or np.any(s.boundary > hi):
            mark_exits(ax, s.estimate, P, lo, hi)
    elif s.unbounded:
        draw_unbounded(ax, s.estimate, P, lo, hi)
    set_frame(ax, lo, hi)  # the inset placement reads the limits
    # what the zoom inset must not hide: the trails, the cell and (weighted most) the agents now
    now = np.repeat(np.vstack([P, s.evader[None, :]]), 50, axis=0)
    trails = [result.pursuers[: j + 1].reshape(-1, 2), result.evader[: j + 1], now]
    agents = np.vstack(trails if s.boundary is None else [*trails, s.boundary[::8]])
    draw_estimate(ax, s.estimate, float(hi[0] - lo[0]), truth=s.evader, avoid=agents)
    circle(ax, s.evader, radius, ec="tab:red", ls="--", lw=1.0, gid="capture_radius",
           label=f"capture radius {radius:g} m")  # fmt: skip
    ax.scatter(P[:, 0], P[:, 1], c=cols, edgecolors="k", s=30, zorder=3, label="pursuers")
    ax.plot(s.evader[0], s.evader[1], "*", color="tab:red", mec="k", ms=11, zorder=3, label="evader (truth)")
    if s.reason is not None:
        note(ax, s.reason)
    set_frame(ax, lo, hi)
    ax.set(xlabel=XLABEL, ylabel=YLABEL, title=f"t = {result.t[j]:g} s")


def _check_2d(result: EpisodeResult, what: str) -> None:
    if result.evader.ndim != 2 or result.evader.shape[1] != 2:
        raise ValueError(f"{what} draws 2-D episodes, got dimension {result.evader.shape[-1]}")
    if len(result.t) == 0:
        raise ValueError(f"{what}: the episode has no records")


def plot_episode(
    result: EpisodeResult,
    ax: Any = None,
    snapshot: int | None = None,
    show_cell: bool = True,
    capture_radius: float | None = None,
) -> Any:
    """Trajectories of one 2-D episode with the estimate, capture radius and cell at one record.

    Parameters
    ----------
    result : EpisodeResult
        A 2-D episode (``evader`` of shape (T+1, 2)).
    ax : matplotlib Axes, optional
        Created (with room for the legend on the right) if omitted.
    snapshot : int, optional
        The record drawn (default: the last); negative counts from the end.
    show_cell : bool
        Draw the uncertainty-aware cell (or the note saying why there is none).
    capture_radius : float, optional
        Radius of the circle around the true evader; default the episode's
        (its meta, else ``PursuitConfig().capture_radius``).

    Returns
    -------
    ax : matplotlib Axes
        Its limits hold every trajectory point, the estimate, the capture
        circle and the whole bounded cell.
    """
    _check_2d(result, "plot_episode")
    r = capture_radius_of(result, capture_radius)
    if ax is None:
        _, ax = plt_().subplots(figsize=(8.0, 5.5), layout="constrained")
    s = take_snapshot(result, len(result.t) - 1 if snapshot is None else int(snapshot), show_cell)
    lo, hi = snapshot_frame(result, [s], r)
    draw_snapshot(result, s, ax, lo, hi, r)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7, frameon=False)
    return ax


def fig_snapshots(
    result: EpisodeResult, path: str | Path | None = None, count: int = 4, capture_radius: float | None = None
) -> Any:
    """Paper Fig. 10: ``count`` snapshots of one 2-D run, evenly spaced in time, in one shared frame.

    Parameters
    ----------
    result : EpisodeResult
    path : str or Path, optional
        Where to save the PNG (the figure is then closed).
    count : int
        Number of panels (records ``round(linspace(0, T, count))``, duplicates dropped).
    capture_radius : float, optional
        As in :func:`plot_episode`.

    Returns
    -------
    fig : matplotlib Figure
        One panel per snapshot, all with the same limits (holding every
        trajectory point and every panel's estimate, capture circle and
        cell), one legend below them.
    """
    _check_2d(result, "fig_snapshots")
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    r = capture_radius_of(result, capture_radius)
    idx = np.unique(np.linspace(0, len(result.t) - 1, count).round().astype(int))
    shots = [take_snapshot(result, int(j)) for j in idx]
    lo, hi = snapshot_frame(result, shots, r)
    fig, axes = plt_().subplots(1, len(idx), figsize=(3.6 * len(idx), 4.4), squeeze=False)
    for ax, s in zip(axes[0], shots):
        draw_snapshot(result, s, ax, lo, hi, r)
    for ax in axes[0][1:]:
        ax.set_ylabel("")
    handles, labels = _unique_legend(axes[0])
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 5), fontsize=8, frameon=False)
    fig.suptitle(f"{result.meta.get('strategy', '')} evader, {result.meta.get('policy', '')} pursuers")
    return finish(fig, path, rect=(0.0, 0.1, 1.0, 1.0))


def _unique_legend(axes: Any) -> tuple[list[Any], list[str]]:
    """Legend entries of several panels, each label once."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    return list(seen.values()), list(seen.keys())
