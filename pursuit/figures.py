"""The paper's Section 5 figures and an animation, from episode results.

matplotlib is imported inside the functions: install the ``plot`` extra.

- :func:`fig_distance` (paper Fig. 8): smallest pursuer-evader distance over
  time, normalised to its initial value, every run and the mean (black);
- :func:`fig_max_eig` (Fig. 9): the largest eigenvalue of ``Sigma``, normalised;
- :func:`fig_snapshots` (Fig. 10): four snapshots of one run with the
  uncertainty-aware cell;
- :func:`animate_episode`: a GIF of one run.

Runs end at capture; for the mean curves each run is held at its last value
afterwards (a captured run stays captured).
"""

from __future__ import annotations

import numpy as np

from setmem import Ellipsoid

__all__ = [
    "STRATEGY_COLOURS",
    "animate_episode",
    "fig_distance",
    "fig_max_eig",
    "fig_snapshots",
    "plot_episode",
]

#: colours of the paper's three evader strategies (Figs. 8, 9)
STRATEGY_COLOURS = {"area_max": "tab:red", "largest_gap": "tab:green", "random_walk": "tab:blue"}


def _plt():
    # without a display matplotlib selects its Agg backend by itself
    import matplotlib.pyplot as plt

    return plt


def _held(series, length):
    """Pad a 1-D series to ``length`` with its last value."""
    out = np.full(length, series[-1], dtype=float)
    out[: len(series)] = series
    return out


def _normalised_curves(episodes, key, ax, ylabel, title, log=False):
    length = max(len(e.t) for e in episodes)
    curves = []
    for e in episodes:
        y = np.asarray(getattr(e, key), dtype=float)
        y = y / y[0]
        colour = STRATEGY_COLOURS.get(e.meta.get("strategy"), "0.5")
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


def fig_distance(episodes, path=None):
    """Paper Fig. 8: smallest distance over time, normalised; saved to ``path`` if given."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    _normalised_curves(
        episodes, "min_distance", ax, "min distance / initial", "Smallest pursuer-evader distance (Fig. 8)"
    )
    return _finish(fig, path)


def fig_max_eig(episodes, path=None):
    """Paper Fig. 9: largest eigenvalue of Sigma over time, normalised."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    _normalised_curves(
        episodes, "max_eig", ax, "max eigenvalue / initial", "Largest eigenvalue of Sigma (Fig. 9)", log=True
    )
    return _finish(fig, path)


def _finish(fig, path):
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
        import matplotlib.pyplot as plt

        plt.close(fig)
    return fig


def _draw_state(result, j, ax, show_cell=True, trail=True):
    """One snapshot: trails, estimate, cell, pursuers, evader (2-D)."""
    from .reachable import SafeReachableSet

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
        except ValueError:
            S = None
        if S is not None and S.bounded:
            q, owner = S.boundary(400)
            q = np.vstack([q, q[:1]])
            ax.plot(q[:, 0], q[:, 1], color="black", lw=1.2)
    b = E.boundary_points(200)
    ax.fill(b[:, 0], b[:, 1], color="magenta", alpha=0.25, lw=0)
    ax.plot(b[:, 0], b[:, 1], color="magenta", lw=1.0)
    ax.plot(P[:, 0], P[:, 1], "o", color="tab:blue", ms=5)
    ax.plot(e[0], e[1], "*", color="tab:red", ms=9)
    ax.set_aspect("equal")
    ax.set_title(f"t = {result.t[j]:g}")


def plot_episode(result, ax=None, snapshot=None, show_cell=True):
    """Trajectories of one 2-D episode with the estimate (and cell) at ``snapshot``."""
    if result.evader.shape[1] != 2:
        raise ValueError("plot_episode draws 2-D episodes")
    plt = _plt()
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 5))
    j = len(result.t) - 1 if snapshot is None else int(snapshot)
    _draw_state(result, j, ax, show_cell=show_cell)
    return ax


def fig_snapshots(result, path=None, count=4):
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


def _limits(result):
    pts = np.vstack([result.pursuers.reshape(-1, 2), result.evader])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.1 * float(np.max(hi - lo)) + 1.0
    return (lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad)


def animate_episode(result, path, max_frames=60, fps=8):
    """Save a GIF of one 2-D run (Pillow writer, frames subsampled to ``max_frames``)."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation, PillowWriter

    frames = np.unique(np.linspace(0, len(result.t) - 1, min(max_frames, len(result.t))).round().astype(int))
    fig, ax = plt.subplots(figsize=(5, 5))
    lims = _limits(result)

    def draw(j):
        ax.clear()
        _draw_state(result, j, ax)
        ax.set_xlim(lims[0]), ax.set_ylim(lims[1])

    anim = FuncAnimation(fig, draw, frames=frames, interval=1000 / fps)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
