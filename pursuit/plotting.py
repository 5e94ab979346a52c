"""Drawing safe-reachable sets (paper Figs. 4, 6, 7).  matplotlib is imported lazily.

The core never imports this module; install the ``plot`` extra to use it.
"""

from __future__ import annotations

import numpy as np

__all__ = ["plot_cell"]


def _colours(n):
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def plot_cell(S, ax=None, velocities=None, arrow_scale=1.0, n=400):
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
        Boundary resolution.

    Returns
    -------
    ax : matplotlib Axes
    """
    import matplotlib.pyplot as plt

    P = S.pursuers
    cols = _colours(len(P))
    if S.dim == 2:
        if ax is None:
            _, ax = plt.subplots(figsize=(5, 5))
        e = S.estimate.boundary_points(200)
        ax.fill(e[:, 0], e[:, 1], color="m", alpha=0.25, lw=0)
        ax.plot(e[:, 0], e[:, 1], color="m", lw=1.2, label="estimate")
        ax.plot(*S.estimate.center, "r+", ms=8)
        if S.bounded:
            for owner, pts in S.cell.piece_points(n):
                ax.plot(pts[:, 0], pts[:, 1], color=cols[owner], lw=2.2)
        for i, p in enumerate(P):
            ax.plot(p[0], p[1], "o", color=cols[i], mec="k", ms=7)
        if velocities is not None:
            V = np.asarray(velocities) * arrow_scale
            ax.quiver(
                P[:, 0],
                P[:, 1],
                V[:, 0],
                V[:, 1],
                color="c",
                angles="xy",
                scale_units="xy",
                scale=1.0,
                width=0.006,
            )
        ax.set_aspect("equal")
        ax.set_title(f"area = {S.area:.4g}" if S.bounded else "unbounded")
        return ax
    if ax is None:
        fig = plt.figure(figsize=(6, 6))
        ax = fig.add_subplot(projection="3d")
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    G = S.estimate.boundary_points(20)
    ax.plot_surface(G[..., 0], G[..., 1], G[..., 2], color="r", alpha=0.6, lw=0)
    if S.bounded:
        verts, tris, owner = S.cell.mesh()
        faces = Poly3DCollection(
            verts[tris], facecolors=[cols[o] for o in owner], edgecolors="none", alpha=0.35
        )
        ax.add_collection3d(faces)
        lo, hi = verts.min(0), verts.max(0)
        c, r = 0.5 * (lo + hi), 0.5 * float(np.max(hi - lo))
        ax.set(xlim=(c[0] - r, c[0] + r), ylim=(c[1] - r, c[1] + r), zlim=(c[2] - r, c[2] + r))
    ax.scatter(P[:, 0], P[:, 1], P[:, 2], c=cols, edgecolors="k", s=40, depthshade=False)
    if velocities is not None:
        V = np.asarray(velocities) * arrow_scale
        ax.quiver(P[:, 0], P[:, 1], P[:, 2], V[:, 0], V[:, 1], V[:, 2], color="c")
    ax.set_title(f"volume = {S.area:.4g}" if S.bounded else "unbounded")
    return ax
