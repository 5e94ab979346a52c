"""Fan triangulation of the ownership pieces, with the nodes of quadratic triangles.

Each clipped polygon (:mod:`pursuit.cell3d.clipping`) is fanned from its
first vertex, all polygons at once.  Corners that are icosphere vertices keep their index; the
other vertices become new nodes, collected as barycentric points of their
parent triangle and evaluated in one batch later.  For quadratic triangles
every polygon side and fan diagonal also gets its midpoint (in ``u``) as a
node; an edge's midpoint depends only on its end points, so the curved
surface is closed.  Midpoints of crease sides are tagged with their pair so
that :func:`pursuit.cell3d.crossings.crease_midpoints` can move them onto
the crease.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .clipping import Polygons

__all__ = ["FanMesh", "NewNodes", "fan_triangulate"]


class NewNodes(NamedTuple):
    """Mesh nodes that are not icosphere vertices, as points of their parent triangles.

    Attributes
    ----------
    lam : ndarray, shape (m, 3)
        Barycentric coordinates in the parent triangle.
    rows : ndarray of int, shape (m,)
        Parent triangle (row of the mixed triangles).
    pair : ndarray of int, shape (m,)
        ``a * N + b`` (``a < b``) for the midpoint of a piece of the crease
        ``kappa_a = kappa_b``, else ``-1``.
    """

    lam: np.ndarray
    rows: np.ndarray
    pair: np.ndarray


class FanMesh(NamedTuple):
    """Triangles of the pieces, their owners and parent triangles, and their new nodes.

    The new nodes are numbered from the ``offset`` given; ``parent`` holds
    the row of the mixed triangle each element lies in.
    """

    elems: list[np.ndarray]
    owner: list[np.ndarray]
    nodes: list[NewNodes]
    parent: list[np.ndarray]


def _vertex_ids(poly: Polygons, tris: np.ndarray, offset: int) -> tuple[np.ndarray, np.ndarray, NewNodes]:
    """Node index of every polygon vertex (M, L) (-1 past the end), where the new nodes are, the new nodes."""
    idx, lam, cnt = poly.rows, poly.lam, poly.cnt
    M, L = lam.shape[:2]
    is_corner = lam.max(axis=2) == 1.0
    corner_id = tris[idx][np.arange(M)[:, None], np.argmax(lam, axis=2)]
    valid = np.arange(L)[None, :] < cnt[:, None]
    fresh = valid & ~is_corner
    vid = np.where(is_corner, corner_id, -1)
    nf = np.count_nonzero(fresh)
    vid[fresh] = offset + np.arange(nf)
    nodes = NewNodes(lam[fresh], np.repeat(idx, np.count_nonzero(fresh, axis=1)), np.full(nf, -1))
    return vid, fresh, nodes


def _midpoint_ids(poly: Polygons, N: int, offset: int) -> tuple[np.ndarray, np.ndarray, list[NewNodes]]:
    """Node indices (M, L) of the side midpoints ``(j, j+1)`` and diagonal midpoints ``(0, k)``."""
    idx, lam, cnt, side, c = poly.rows, poly.lam, poly.cnt, poly.side, poly.owner
    M, L = lam.shape[:2]
    ar = np.arange(L)
    nxt = np.where(ar[None, :] + 1 < cnt[:, None], ar[None, :] + 1, 0)
    side_ok = ar[None, :] < cnt[:, None]
    diag_ok = (ar[None, :] >= 2) & (ar[None, :] <= cnt[:, None] - 2)
    r2 = np.arange(M)[:, None]
    side_id = np.full((M, L), -1)
    diag_id = np.full((M, L), -1)
    ns, nd = np.count_nonzero(side_ok), np.count_nonzero(diag_ok)
    side_id[side_ok] = offset + np.arange(ns)
    diag_id[diag_ok] = offset + ns + np.arange(nd)
    rows = np.broadcast_to(idx[:, None], (M, L))
    # the midpoint of a piece of the cut c = d must lie on the true
    # crease too: tag it with the pair (lo * N + hi) for the correction
    cc = c[:, None]
    crease = np.where(side < N, np.minimum(side, cc) * N + np.maximum(side, cc), -1)
    nodes = [
        NewNodes(0.5 * (lam + lam[r2, nxt])[side_ok], rows[side_ok], crease[side_ok]),
        NewNodes(0.5 * (lam[:, :1] + lam)[diag_ok], rows[diag_ok], np.full(nd, -1)),
    ]
    return side_id, diag_id, nodes


def _fan_elements(
    vid: np.ndarray, cnt: np.ndarray, mids: tuple[np.ndarray, np.ndarray] | None
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Fan triangles ``(0, k, k+1)`` (with their midpoint nodes when ``mids``) and their polygons."""
    L = vid.shape[1]
    out, which = [], []
    for k in range(1, int(cnt.max(initial=0)) - 1):
        ok = k + 1 < cnt
        which.append(np.flatnonzero(ok))
        cols = [vid[ok, 0], vid[ok, k], vid[ok, k + 1]]
        if mids is not None:
            side_id, diag_id = mids
            last = k + 1 == cnt[ok] - 1
            cols += [
                side_id[ok, 0] if k == 1 else diag_id[ok, k],
                side_id[ok, k],
                np.where(last, side_id[ok, k + 1], diag_id[ok, np.minimum(k + 1, L - 1)]),
            ]
        out.append(np.column_stack(cols))
    return out, which


def fan_triangulate(poly: Polygons, tris: np.ndarray, N: int, offset: int, quadratic: bool) -> FanMesh:
    """Triangles of all pieces, each as 3 corners or 6 nodes (corners, midpoints of 01, 12, 20).

    Parameters
    ----------
    poly : Polygons
        The pieces (sorted by pursuer).
    tris : ndarray of int, shape (M, 3)
        Corners of the mixed triangles (the pieces' ``rows`` index them).
    N : int
        Number of pursuers.
    offset : int
        Index of the first new node (the number of base nodes).
    quadratic : bool
        Add the midpoint nodes of quadratic triangles.

    Notes
    -----
    All pieces are done at once; the elements and the new nodes are then
    put in pursuer order (for each pursuer: its vertices, side midpoints,
    diagonal midpoints; its elements fan by fan), the order of meshing the
    pursuers one by one.
    """
    vid, fresh, nodes = _vertex_ids(poly, tris, offset)
    chunks = [nodes]
    owners = [poly.owner[np.nonzero(fresh)[0]]]
    mids = None
    if quadratic:
        side_id, diag_id, mid_nodes = _midpoint_ids(poly, N, offset + len(nodes.lam))
        ar = np.arange(vid.shape[1])[None, :]
        own = np.broadcast_to(poly.owner[:, None], vid.shape)
        owners += [own[ar < poly.cnt[:, None]], own[(ar >= 2) & (ar <= poly.cnt[:, None] - 2)]]
        chunks.extend(mid_nodes)
        mids = (side_id, diag_id)
    # the new nodes in pursuer order (stable: its vertices, side midpoints, diagonal midpoints)
    order = np.argsort(np.concatenate(owners), kind="stable")
    renumber = np.concatenate([np.arange(offset), np.empty_like(order)])
    renumber[offset + order] = offset + np.arange(len(order))
    elems, which = _fan_elements(vid, poly.cnt, mids)
    E = renumber[np.concatenate(elems)] if elems else np.empty((0, 6 if quadratic else 3), dtype=int)
    W = np.concatenate(which) if which else np.empty(0, dtype=int)
    eorder = np.argsort(poly.owner[W], kind="stable")  # fan by fan within each pursuer
    W = W[eorder]
    new = NewNodes(*(np.concatenate([getattr(c, f) for c in chunks])[order] for f in NewNodes._fields))
    return FanMesh([E[eorder]], [poly.owner[W]], [new], [poly.rows[W]])
