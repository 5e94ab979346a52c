"""Drawing: safe-reachable sets (paper Figs. 4, 6, 7), Section 5's figures and an animation.

matplotlib is imported inside the functions; the core never imports this
module (install the ``plot`` extra to use it).

- :func:`plot_cell`: a :class:`pursuit.SafeReachableSet` in 2-D or 3-D;
- :func:`fig_distance` (paper Fig. 8): smallest pursuer-evader distance over
  time, normalised to its initial value, every run and the mean (black);
- :func:`fig_max_eig` (Fig. 9): the largest eigenvalue of ``Sigma``, normalised;
- :func:`fig_snapshots` (Fig. 10): four snapshots of one run with the
  uncertainty-aware cell;
- :func:`plot_episode`: trajectories of one run;
- :func:`animate_episode`: a GIF of one run.

Runs end at capture; for the mean curves each run is held at its last value
afterwards (a captured run stays captured).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from setmem import Ellipsoid

from .errors import InvalidConfigurationError
from .reachable import SafeReachableSet

if TYPE_CHECKING:  # the loop's result type, for annotations only
    from .results import EpisodeResult

__all__ = [
    "STRATEGY_COLOURS",
    "animate_episode",
    "fig_distance",
    "fig_max_eig",
    "fig_snapshots",
    "plot_cell",
    "plot_episode",
]

#: colours of the paper's three evader strategies (Figs. 8, 9)
STRATEGY_COLOURS = {"area_max": "tab:red", "largest_gap": "tab:green", "random_walk": "tab:blue"}


def _colours(n: int) -> list[Any]:
    plt = _plt()
    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def plot_cell(
    S: SafeReachableSet,
    ax: Any = None,
    velocities: np.ndarray | None = None,
    arrow_scale: float = 1.0,
    n: int = 400,
) -> Any:
    """Draw a :class:`pursuit.SafeReachableSet`.

    2-D: the estimate (magenta), each pursuer's boundary piece in its own
    colour, the pursuers, and optional velocity arrows (cyan).  3-D: the
    ellipsoid and the cell's boundary mesh, triangles coloured by owner.

    Parameters
    ----------
    S : SafeReachableSet
    ax : matplotlib Axes, optional
        Created if omitted (a 3-D axes for a 3-D set).
    velocities : ndarray, shape (N, d), optional
        Arrows drawn from the pursuers (e.g. the policy's output).
    arrow_scale : float
        Length of an arrow per unit speed, in data units.
    n : int
        Boundary resolution (2-D).

    Returns
    -------
    ax : matplotlib Axes
    """
    V = None if velocities is None else np.asarray(velocities, dtype=float) * arrow_scale
    if S.dim == 2:
        return _plot_cell_2d(S, ax, V, n)
    return _plot_cell_3d(S, ax, V)


def _plot_cell_2d(S: SafeReachableSet, ax: Any, V: np.ndarray | None, n: int) -> Any:
    P = S.pursuers
    cols = _colours(len(P))
    if ax is None:
        _, ax = _plt().subplots(figsize=(5, 5))
    e = S.estimate.boundary_points(200)
    ax.fill(e[:, 0], e[:, 1], color="m", alpha=0.25, lw=0)
    ax.plot(e[:, 0], e[:, 1], color="m", lw=1.2, label="estimate")
    ax.plot(*S.estimate.center, "r+", ms=8)
    if S.bounded:
        for piece in S.pieces(n):
            pts = piece.vertices
            ax.plot(pts[:, 0], pts[:, 1], color=cols[piece.owner], lw=2.2)
    for i, p in enumerate(P):
        ax.plot(p[0], p[1], "o", color=cols[i], mec="k", ms=7)
    if V is not None:
        ax.quiver(P[:, 0], P[:, 1], V[:, 0], V[:, 1], color="c", angles="xy", scale_units="xy", scale=1.0,
                  width=0.006)  # fmt: skip
    ax.set_aspect("equal")
    ax.set_title(f"area = {S.measure:.4g}" if S.bounded else "unbounded")
    return ax


def _plot_cell_3d(S: SafeReachableSet, ax: Any, V: np.ndarray | None) -> Any:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    P = S.pursuers
    cols = _colours(len(P))
    if ax is None:
        ax = _plt().figure(figsize=(6, 6)).add_subplot(projection="3d")
    G = S.estimate.boundary_points(20)
    ax.plot_surface(G[..., 0], G[..., 1], G[..., 2], color="r", alpha=0.6, lw=0)
    if S.bounded:
        mesh = S.mesh()
        verts = mesh.vertices
        faces = Poly3DCollection(
            verts[mesh.elements], facecolors=[cols[o] for o in mesh.owner], edgecolors="none", alpha=0.35
        )
        ax.add_collection3d(faces)
        lo, hi = verts.min(0), verts.max(0)
        c, r = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
        ax.set(xlim=(c[0] - r, c[0] + r), ylim=(c[1] - r, c[1] + r), zlim=(c[2] - r, c[2] + r))
    ax.scatter(P[:, 0], P[:, 1], P[:, 2], c=cols, edgecolors="k", s=40, depthshade=False)
    if V is not None:
        ax.quiver(P[:, 0], P[:, 1], P[:, 2], V[:, 0], V[:, 1], V[:, 2], color="c")
    ax.set_title(f"volume = {S.measure:.4g}" if S.bounded else "unbounded")
    return ax


def _plt() -> Any:
    # without a display matplotlib selects its Agg backend by itself
    import matplotlib.pyplot as plt

    return plt


def _held(series: np.ndarray, length: int) -> np.ndarray:
    """Pad a 1-D series to ``length`` with its last value."""
    out = np.full(length, series[-1], dtype=float)
    out[: len(series)] = series
    return out


def _normalised_curves(
    episodes: Sequence[EpisodeResult], key: str, ax: Any, ylabel: str, title: str, log: bool = False
) -> Any:
    length = max(len(e.t) for e in episodes)
    curves = []
    for e in episodes:
        y = np.asarray(getattr(e, key), dtype=float)
        y = y / y[0]
        colour = STRATEGY_COLOURS.get(str(e.meta.get("strategy")), "0.5")
        (ax.semilogy if log else ax.plot)(e.t, y, color=colour, lw=0.6, alpha=0.5)
        curves.append(_held(y, length))
    dt = episodes[0].t[1] - episodes[0].t[0] if len(episodes[0].t) > 1 else 1.0
    mean = np.mean(curves, axis=0)
    (ax.semilogy if log else ax.plot)(np.arange(length) * dt, mean, color="black", lw=2.0, label="mean")
    for name, colour in STRATEGY_COLOURS.items():
        if any(e.meta.get("strategy") == name for e in episodes):
            ax.plot([], [], color=colour, label=name)
    ax.set(xlabel="time step", ylabel=ylabel, title=title)
    ax.legend(loc="upper right", fontsize=8)
    return ax


def fig_distance(episodes: Sequence[EpisodeResult], path: str | Path | None = None) -> Any:
    """Paper Fig. 8: smallest distance over time, normalised; saved to ``path`` if given."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    _normalised_curves(
        episodes, "min_distance", ax, "min distance / initial", "Smallest pursuer-evader distance (Fig. 8)"
    )
    return _finish(fig, path)


def fig_max_eig(episodes: Sequence[EpisodeResult], path: str | Path | None = None) -> Any:
    """Paper Fig. 9: largest eigenvalue of Sigma over time, normalised."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    _normalised_curves(
        episodes, "max_eig", ax, "max eigenvalue / initial", "Largest eigenvalue of Sigma (Fig. 9)", log=True
    )
    return _finish(fig, path)


def _finish(fig: Any, path: str | Path | None) -> Any:
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        import matplotlib.pyplot as plt

        plt.close(fig)
    return fig


def _draw_state(result: EpisodeResult, j: int, ax: Any, show_cell: bool = True, trail: bool = True) -> None:
    """One snapshot: trails, estimate, cell, pursuers, evader (2-D)."""
    E = Ellipsoid(result.center[j], result.shape[j])
    P = result.pursuers[j]
    e = result.evader[j]
    if trail:
        for i in range(P.shape[0]):
            ax.plot(
                result.pursuers[: j + 1, i, 0],
                result.pursuers[: j + 1, i, 1],
                color="tab:blue",
                lw=0.8,
                alpha=0.6,
            )
        ax.plot(result.evader[: j + 1, 0], result.evader[: j + 1, 1], color="tab:red", lw=0.8, alpha=0.6)
    if show_cell:
        outside = ~E.contains(P, tol=1e-9)
        try:
            S = SafeReachableSet(E, P[outside]) if np.any(outside) else None
        except InvalidConfigurationError:  # two pursuers met: no cell to draw
            S = None
        if S is not None and S.bounded:
            q, _ = S.boundary(400)
            q = np.vstack([q, q[:1]])
            ax.plot(q[:, 0], q[:, 1], color="black", lw=1.2)
    b = E.boundary_points(200)
    ax.fill(b[:, 0], b[:, 1], color="magenta", alpha=0.25, lw=0)
    ax.plot(b[:, 0], b[:, 1], color="magenta", lw=1.0)
    ax.plot(P[:, 0], P[:, 1], "o", color="tab:blue", ms=5)
    ax.plot(e[0], e[1], "*", color="tab:red", ms=9)
    ax.set_aspect("equal")
    ax.set_title(f"t = {result.t[j]:g}")


def plot_episode(
    result: EpisodeResult, ax: Any = None, snapshot: int | None = None, show_cell: bool = True
) -> Any:
    """Trajectories of one 2-D episode with the estimate (and cell) at ``snapshot``."""
    if result.evader.shape[1] != 2:
        raise ValueError("plot_episode draws 2-D episodes")
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    j = len(result.t) - 1 if snapshot is None else int(snapshot)
    _draw_state(result, j, ax, show_cell=show_cell)
    return ax


def fig_snapshots(result: EpisodeResult, path: str | Path | None = None, count: int = 4) -> Any:
    """Paper Fig. 10: ``count`` snapshots of one 2-D run, evenly spaced in time."""
    plt = _plt()
    idx = np.unique(np.linspace(0, len(result.t) - 1, count).round().astype(int))
    fig, axes = plt.subplots(1, len(idx), figsize=(4 * len(idx), 4))
    lims = _limits(result)
    for ax, j in zip(np.atleast_1d(axes), idx):
        _draw_state(result, j, ax)
        ax.set_xlim(lims[0]), ax.set_ylim(lims[1])
    fig.suptitle(f"{result.meta.get('strategy', '')} evader, {result.meta.get('policy', '')} pursuers")
    return _finish(fig, path)


def _limits(result: EpisodeResult) -> tuple[tuple[float, float], tuple[float, float]]:
    pts = np.vstack([result.pursuers.reshape(-1, 2), result.evader])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.1 * float(np.max(hi - lo)) + 1.0
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def animate_episode(
    result: EpisodeResult, path: str | Path, max_frames: int = 60, fps: int = 8
) -> str | Path:
    """Save a GIF of one 2-D run (Pillow writer, frames subsampled to ``max_frames``)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    frames = np.unique(np.linspace(0, len(result.t) - 1, min(max_frames, len(result.t))).round().astype(int))
    fig, ax = plt.subplots(figsize=(5, 5))
    lims = _limits(result)

    def draw(j: int) -> None:
        ax.clear()
        _draw_state(result, j, ax)
        ax.set_xlim(lims[0]), ax.set_ylim(lims[1])

    anim = FuncAnimation(fig, draw, frames=frames, interval=1000 / fps)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
