r"""Conforming local refinement of the parameter sphere: newest-vertex bisection.

The adaptive surface (:mod:`pursuit.cell3d.adaptive`) starts from an
icosphere and bisects the triangles it marks.  Every triangle is stored with
its *refinement edge* as side 0 (corners 0 and 1) and its newest vertex as
corner 2; bisecting ``(v0, v1, v2)`` at ``m = unit(v0 + v1)`` gives
``(v2, v0, m)`` and ``(v1, v2, m)``, both counter-clockwise like the parent,
with the newest vertex ``m`` opposite their refinement edges.  A triangle
with a bisected edge that is not its refinement edge is bisected first
(closure), so the mesh never has a hanging node and the surface built on it
stays closed; newest-vertex bisection keeps the angles bounded below.  A
marked triangle is bisected twice (about a 4-to-1 split).

``m`` is the same expression as the icosphere's edge midpoint, so the new
vertices are exactly the midpoint nodes of the quadratic triangles that
were already evaluated.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .vectors import unit

__all__ = ["SphereMesh", "bisect_marked", "edge_keys", "from_icosphere"]

#: Edge key ``lo * KEY_BASE + hi`` of the vertices ``lo < hi``.
KEY_BASE = np.int64(1) << 31
#: Bisection passes of one refinement (closure included) before giving up.
MAX_PASSES = 64


class SphereMesh(NamedTuple):
    """A conforming triangulation of the unit sphere, refinement edge first.

    Attributes
    ----------
    verts : ndarray, shape (V, 3)
        Unit vertices.
    tris : ndarray of int, shape (T, 3)
        Counter-clockwise from outside; side 0 (corners 0, 1) is the
        refinement edge, corner 2 the newest vertex.
    """

    verts: np.ndarray
    tris: np.ndarray


def edge_keys(tris: np.ndarray) -> np.ndarray:
    """Keys (T, 3) of the sides ``(s, s + 1)`` of every triangle."""
    a, b = tris, np.roll(tris, -1, axis=1)
    return np.minimum(a, b).astype(np.int64) * KEY_BASE + np.maximum(a, b)


def from_icosphere(verts: np.ndarray, tris: np.ndarray) -> SphereMesh:
    """The icosphere with every triangle rotated so that its longest side is side 0."""
    X = verts[tris]
    length = np.linalg.norm(X - np.roll(X, -1, axis=1), axis=2)
    s = np.argmax(length, axis=1)
    rot = (s[:, None] + np.arange(3)[None, :]) % 3
    return SphereMesh(verts, np.take_along_axis(tris, rot, axis=1))


def _isin_sorted(keys: np.ndarray, table: np.ndarray) -> np.ndarray:
    """``np.isin(keys, table)`` for a sorted ``table``."""
    if table.size == 0:
        return np.zeros(keys.shape, dtype=bool)
    pos = np.clip(np.searchsorted(table, keys), 0, table.size - 1)
    return table[pos] == keys


def _closure(keys: np.ndarray, todo: np.ndarray, bis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles to bisect now (marked or with a bisected side) and the grown set of bisected edges."""
    need = todo.copy()
    for _ in range(MAX_PASSES):
        need |= np.any(_isin_sorted(keys, bis), axis=1)
        grown = np.union1d(bis, keys[need, 0])
        if grown.size == bis.size:
            break
        bis = grown
    return need, bis


def bisect_marked(mesh: SphereMesh, marked: np.ndarray, times: int = 2) -> tuple[SphereMesh, np.ndarray]:
    """Bisect the marked triangles ``times`` times each, plus what conformity requires.

    Parameters
    ----------
    mesh : SphereMesh
        The current mesh.
    marked : ndarray of bool, shape (T,)
        Triangles to refine.
    times : int
        Bisections of each marked triangle.

    Returns
    -------
    mesh : SphereMesh
        The refined conforming mesh (old vertices keep their indices).
    new_keys : ndarray of int64, shape (k,)
        Keys of the bisected edges, in the order of the new vertices
        (vertex ``V + j`` is the midpoint of edge ``new_keys[j]``).
    """
    verts, tris = mesh.verts, mesh.tris
    todo = np.where(marked, times, 0)
    bis = np.empty(0, dtype=np.int64)  # bisected edges (sorted)
    mid_keys, mid_ids = np.empty(0, dtype=np.int64), np.empty(0, dtype=int)  # their vertices
    new_v: list[np.ndarray] = []
    nv = len(verts)
    for _ in range(MAX_PASSES):
        keys = edge_keys(tris)
        need, bis = _closure(keys, todo > 0, bis)
        if not need.any():
            break
        k0 = keys[need, 0]
        fresh = np.unique(k0[~_isin_sorted(k0, mid_keys)])
        if fresh.size:
            lo, hi = fresh // KEY_BASE, fresh % KEY_BASE
            allv = np.concatenate([verts, *new_v]) if new_v else verts
            new_v.append(unit(allv[lo] + allv[hi]))
            ids = nv + np.arange(fresh.size)
            nv += fresh.size
            mid_keys, mid_ids = np.concatenate([mid_keys, fresh]), np.concatenate([mid_ids, ids])
            order = np.argsort(mid_keys)
            mid_keys, mid_ids = mid_keys[order], mid_ids[order]
        m = mid_ids[np.searchsorted(mid_keys, k0)]
        t = tris[need]
        kids = np.concatenate(
            [np.column_stack([t[:, 2], t[:, 0], m]), np.column_stack([t[:, 1], t[:, 2], m])]
        )
        left = np.maximum(todo[need] - 1, 0)
        tris = np.concatenate([tris[~need], kids])
        todo = np.concatenate([todo[~need], left, left])
    out_v = np.concatenate([verts, *new_v]) if new_v else verts
    order = np.argsort(mid_ids)
    return SphereMesh(out_v, tris), mid_keys[order]
