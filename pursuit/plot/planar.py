"""2-D drawing pieces: the estimate (visible however small), a cell's boundary, an unbounded cell.

The unbounded cell has no finite boundary to sample, so it is drawn from
its definition, ``V_E = {q : dist(q, E) <= min_i |q - p_i|}`` (pursuers
outside ``E`` only), as the zero level of
``f(q) = dist(q, E) - min_i |q - p_i|`` on a grid over the frame, and the
parts of the frame's edge where ``f <= 0`` (the cell leaves the frame) are
drawn thick.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from setmem import Ellipsoid

from ._base import ESTIMATE_COLOUR, SMALL_ESTIMATE, set_frame

__all__ = ["cell_function", "draw_estimate", "draw_unbounded", "frame_exits", "mark_exits"]


def cell_function(E: Ellipsoid, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """``f(q) = dist(q, E) - min_i |q - p_i|`` at points ``Q`` (m, 2); ``f <= 0`` inside the cell.

    ``P`` (N, 2) are the pursuers outside ``E`` (N >= 1).
    """
    d_p = np.min(np.linalg.norm(Q[:, None, :] - P[None, :, :], axis=2), axis=1)
    return np.asarray(E.distance(Q), dtype=float) - d_p


def frame_exits(
    E: Ellipsoid, P: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int = 400
) -> list[np.ndarray]:
    """Polylines (k, 2) along the frame's edge where the cell (``f <= 0``) reaches it."""
    s = np.linspace(0.0, 1.0, n)
    corners = [(lo[0], lo[1]), (hi[0], lo[1]), (hi[0], hi[1]), (lo[0], hi[1]), (lo[0], lo[1])]
    runs: list[np.ndarray] = []
    for a, b in itertools.pairwise(corners):
        edge = np.array(a)[None, :] + s[:, None] * (np.array(b) - np.array(a))[None, :]
        inside = cell_function(E, P, edge) <= 0
        # split the edge into maximal runs of inside points
        cuts = np.flatnonzero(np.diff(inside.astype(int))) + 1
        for part, flag in zip(np.split(edge, cuts), np.split(inside, cuts)):
            if flag[0] and len(part) > 1:
                runs.append(part)
    return runs


def draw_unbounded(
    ax: Any, E: Ellipsoid, P: np.ndarray, lo: np.ndarray, hi: np.ndarray, n: int = 160
) -> None:
    """Draw an unbounded cell inside the frame ``[lo, hi]`` and mark where it leaves it."""
    x = np.linspace(lo[0], hi[0], n)
    y = np.linspace(lo[1], hi[1], n)
    X, Y = np.meshgrid(x, y)
    F = cell_function(E, P, np.column_stack([X.ravel(), Y.ravel()])).reshape(X.shape)
    ax.contourf(X, Y, F, levels=[-np.inf, 0.0], colors=["0.6"], alpha=0.15)
    ax.contour(X, Y, F, levels=[0.0], colors=["k"], linewidths=1.0, linestyles="--")
    ax.plot([], [], "k--", lw=1.0, label="cell boundary (unbounded)")
    mark_exits(ax, E, P, lo, hi)


def mark_exits(ax: Any, E: Ellipsoid, P: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Draw thick the parts of the frame's edge that the cell of ``E`` and ``P`` (outside E) reaches."""
    for k, run in enumerate(frame_exits(E, P, lo, hi)):
        ax.plot(run[:, 0], run[:, 1], color="tab:orange", lw=5, solid_capstyle="butt", clip_on=False,
                label="cell leaves the frame" if k == 0 else None)  # fmt: skip


def draw_estimate(
    ax: Any, E: Ellipsoid, span: float, truth: np.ndarray | None = None, avoid: np.ndarray | None = None
) -> None:
    """The estimate ``E(mu, Sigma)``: filled ellipse and centre; a ring marker and an inset when it is small.

    ``span`` is the frame's side in data units: an estimate whose largest
    semi-axis is below ``SMALL_ESTIMATE * span`` would be a dot, so its
    centre also gets a ring marker, and, when ``truth`` (2,) is given, a
    zoomed inset (its title giving the size) shows it with the truth, in
    the corner of the panel holding the fewest of the points ``avoid`` (m, 2).
    """
    b = E.boundary_points(200)
    a = float(np.max(E.semi_axes))
    ax.fill(b[:, 0], b[:, 1], color=ESTIMATE_COLOUR, alpha=0.25, lw=0)
    ax.plot(b[:, 0], b[:, 1], color=ESTIMATE_COLOUR, lw=1.2, label="estimate E(mu, Sigma)")
    if a >= SMALL_ESTIMATE * span:
        return
    ax.plot(
        *E.center,
        "o",
        mfc="none",
        mec=ESTIMATE_COLOUR,
        ms=11,
        mew=1.5,
        label="small estimate (ring)" if truth is None else "small estimate (ring; zoom inset)",
    )
    if truth is None:
        return
    sub = ax.inset_axes(_free_corner(ax, np.vstack([b, truth[None, :]]) if avoid is None else avoid))
    sub.fill(b[:, 0], b[:, 1], color=ESTIMATE_COLOUR, alpha=0.3, lw=0)
    sub.plot(b[:, 0], b[:, 1], color=ESTIMATE_COLOUR, lw=1.0)
    sub.plot(*E.center, "+", color="r", ms=6)
    sub.plot(truth[0], truth[1], "*", color="tab:red", ms=8)
    pts = np.vstack([b, np.asarray(truth)[None, :2]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    c, half = 0.5 * (lo + hi), 0.6 * float(np.max(hi - lo)) + 1e-12
    set_frame(sub, c - half, c + half)
    sub.set_xticks([])  # the title gives the scale; tick labels would crowd the panel
    sub.set_yticks([])
    sub.set_title(f"zoom: E, semi-axis {a:.2g} m", fontsize=6)


#: candidate inset boxes in axes coordinates (x0, y0, width, height), by preference: the corners and
#: edge middles, except the top left (the panel's note) and the top middle
_CORNERS = tuple(
    (x, y, 0.28, 0.28)
    for x, y in ((0.70, 0.02), (0.02, 0.02), (0.70, 0.66), (0.36, 0.02), (0.70, 0.34), (0.02, 0.34))
)


def _free_corner(ax: Any, points: np.ndarray) -> tuple[float, float, float, float]:
    """The inset box of :data:`_CORNERS` covering the fewest ``points`` (m, 2) (data coordinates)."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    u = (points[:, 0] - x0) / (x1 - x0)
    v = (points[:, 1] - y0) / (y1 - y0)
    # the box grown by a margin and the inset's title (above)
    counts = [
        np.sum((u >= bx - 0.03) & (u <= bx + w + 0.03) & (v >= by - 0.03) & (v <= by + h + 0.07))
        for bx, by, w, h in _CORNERS
    ]
    return _CORNERS[int(np.argmin(counts))]
