"""Ownership pieces of the mixed icosphere triangles, by polygon clipping.

In a triangle whose corners have different owners the ``kappa_c`` are
interpolated linearly in barycentric coordinates, and the region of each
pursuer, the convex polygon ``{kappa_c >= kappa_d for all d}``, is cut out
(vectorised Sutherland-Hodgman).  The candidate pieces of all pursuers are
clipped together, one pass per cutting pursuer ``d`` (``N`` passes, not one
per pair), each polygon by ``d = 0, 1, ..`` in turn as if it were alone.
This also finds a piece that crosses an edge between two other owners.  On an edge the cut depends only on the
edge's end values, so neighbouring triangles agree and the surface is
closed.  For ``Sigma = 0`` the ``kappa_i`` are linear in ``u`` and the cut is
exact; otherwise :mod:`pursuit.cell3d.crossings` moves its vertices onto the
true ownership curves, guided by the side labels of the polygons.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["MixedTriangles", "Polygons", "clip_polygons", "owner_polygons"]


class MixedTriangles(NamedTuple):
    """The icosphere triangles whose corners have different owners.

    Attributes
    ----------
    verts : ndarray, shape (V, 3)
        All icosphere vertices (unit parameters).
    tris : ndarray of int, shape (M, 3)
        Corners of the mixed triangles.
    tri_edges : ndarray of int, shape (M, 3)
        Their icosphere edges (column ``s`` joins corners ``s`` and ``s + 1``).
    kappa : ndarray, shape (V', N)
        Exact ``kappa`` at the base nodes: the icosphere vertices, followed by
        the edge midpoints (the next level's vertices) for quadratic triangles.
    """

    verts: np.ndarray
    tris: np.ndarray
    tri_edges: np.ndarray
    kappa: np.ndarray


class Polygons(NamedTuple):
    """The pieces of all pursuers in the mixed triangles (see :func:`clip_polygons`).

    One row per nonempty (pursuer, triangle) piece, sorted by pursuer, then
    by triangle.

    Attributes
    ----------
    owner : ndarray of int, shape (m,)
        The pursuer ``c`` of each piece.
    rows : ndarray of int, shape (m,)
        The triangles (rows of :attr:`MixedTriangles.tris`).
    lam : ndarray, shape (m, L, 3)
        Barycentric polygon vertices, counter-clockwise (padded).
    cnt : ndarray of int, shape (m,)
        Number of vertices, ``>= 3``.
    side : ndarray of int, shape (m, L)
        Side labels (see :func:`clip_polygons`).
    """

    owner: np.ndarray
    rows: np.ndarray
    lam: np.ndarray
    cnt: np.ndarray
    side: np.ndarray


def _clip_by(
    P: np.ndarray, S: np.ndarray, k: np.ndarray, g: np.ndarray, d: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip polygons ``P`` (m, L, 3) with side labels ``S`` and counts ``k`` to ``g . lambda >= 0``.

    ``g`` (m, 3) holds the corner values of ``kappa_c - kappa_d``; the new
    sides along the cut get the label ``d``.
    """
    m, L = S.shape
    ar = np.arange(L)
    h = P @ g[:, :, None]
    h = h[:, :, 0]
    valid = ar[None, :] < k[:, None]
    nxt = np.where(ar[None, :] + 1 < k[:, None], ar[None, :] + 1, 0)
    r2 = np.arange(m)[:, None]
    Pn, hn = P[r2, nxt], h[r2, nxt]
    keep = valid & (h >= 0)
    cross = valid & ((h >= 0) != (hn >= 0))
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(cross, h / (h - hn), 0.0)
    hit = P + t[:, :, None] * (Pn - P)
    # each old vertex emits (itself if kept, then the crossing if any); a
    # kept vertex starts a piece of its old side, a crossing that leaves
    # the region starts a piece of the cut d, one that enters it a piece
    # of the old side
    cand = np.stack([P, hit], axis=2).reshape(m, 2 * L, 3)
    cand_side = np.stack([S, np.where(h >= 0, d, S)], axis=2).reshape(m, 2 * L)
    flag = np.stack([keep, cross], axis=2).reshape(m, 2 * L)
    order = np.argsort(~flag, axis=1, kind="stable")[:, :L]
    return cand[r2, order], cand_side[r2, order], np.minimum(np.count_nonzero(flag, axis=1), L)


def clip_polygons(G: np.ndarray, c: int | np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Region ``{lambda : G[:, :, d] . lambda >= 0 for all d}`` of each triangle.

    Parameters
    ----------
    G : ndarray, shape (M, 3, N)
        Corner values of the linear functions ``kappa_c - kappa_d``; column
        ``c`` (identically zero) is skipped.
    c : int or ndarray of int, shape (M,)
        The pursuer whose region is cut out (one per triangle).

    Returns
    -------
    lam : ndarray, shape (M, L, 3)
        Barycentric polygon vertices in counter-clockwise order (padded).
    cnt : ndarray of int, shape (M,)
        Number of vertices; below 3 means empty.
    side : ndarray of int, shape (M, L)
        Label of the polygon side from vertex ``j`` to ``j + 1``: ``d < N``
        for a piece of the cut ``kappa_c = kappa_d``, ``N + k`` for a piece
        of the triangle's side ``lambda_k = 0``.  A vertex is then a corner
        (two side labels ``>= N``), an edge crossing (one of each) or a
        triple junction (two cut labels).

    Notes
    -----
    Each polygon is clipped by ``d = 0, 1, ..`` in turn (all polygons at
    once per ``d``), so a triangle's result does not depend on the others.
    """
    M, _, N = G.shape
    L = 3 + N
    lam = np.zeros((M, L, 3))
    lam[:, :3] = np.eye(3)
    side = np.zeros((M, L), dtype=int)
    side[:, :3] = [N + 2, N, N + 1]  # 0->1 lies on lambda_2 = 0, 1->2 on lambda_0 = 0, ...
    cnt = np.full(M, 3)
    cuts = np.min(G, axis=1) < 0.0  # (M, N): d beats c at some corner, so it may cut
    cuts[np.arange(M), np.broadcast_to(c, (M,))] = False
    for d in range(N):
        rows = np.flatnonzero(cuts[:, d] & (cnt >= 3))
        if rows.size == 0:
            continue
        lam[rows], side[rows], cnt[rows] = _clip_by(lam[rows], side[rows], cnt[rows], G[rows, :, d], d)
    return lam, cnt, side


def owner_polygons(K: np.ndarray) -> Polygons:
    """The nonempty pieces of every pursuer in the mixed triangles.

    Parameters
    ----------
    K : ndarray, shape (M, 3, N)
        ``kappa`` at the corners of the mixed triangles.

    Returns
    -------
    Polygons
        One row per nonempty piece, sorted by pursuer, then by triangle.
    """
    N = K.shape[2]
    # the region of c can be nonempty only if c beats each d at some corner
    best = np.max(K[:, :, :, None] - K[:, :, None, :], axis=1)  # (M, c, d)
    best[:, np.arange(N), np.arange(N)] = 1.0
    c, idx = np.nonzero(np.all(best > 0.0, axis=2).T)  # sorted by pursuer, then triangle
    G = K[idx, :, c][:, :, None] - K[idx]  # kappa_c - kappa_d at corners
    lam, cnt, side = clip_polygons(G, c)
    keep = cnt >= 3
    return Polygons(c[keep], idx[keep], lam[keep], cnt[keep], side[keep])
