"""Point sets on the unit sphere: the geodesic icosphere and the Fibonacci spiral.

The cell's boundary is parametrised by the unit sphere (see
:mod:`pursuit.cell3d.bundle`); an icosphere in that parameter is the
starting mesh of the surface, a golden-angle spiral gives spread-out
sample points.  Every mesh is built once per level and returned read-only.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

__all__ = ["Icosphere", "fibonacci_sphere", "icosphere"]

#: Faces of the icosahedron on :data:`_ICOSAHEDRON_VERTS`, counter-clockwise from outside.
_ICOSAHEDRON_TRIS = (
    (0, 11, 5),
    (0, 5, 1),
    (0, 1, 7),
    (0, 7, 10),
    (0, 10, 11),
    (1, 5, 9),
    (5, 11, 4),
    (11, 10, 2),
    (10, 7, 6),
    (7, 1, 8),
    (3, 9, 4),
    (3, 4, 2),
    (3, 2, 6),
    (3, 6, 8),
    (3, 8, 9),
    (4, 9, 5),
    (2, 4, 11),
    (6, 2, 10),
    (8, 6, 7),
    (9, 8, 1),
)


class Icosphere(NamedTuple):
    """Geodesic triangulation of the unit sphere (read-only arrays).

    Attributes
    ----------
    verts : ndarray, shape (V, 3)
        Unit vertices, ``V = 10 * 4**level + 2``.  The vertices of level
        ``k`` are the first ones of every finer level.
    tris : ndarray of int, shape (T, 3)
        Counter-clockwise seen from outside, ``T = 20 * 4**level``.
    edges : ndarray of int, shape (E, 2)
        Unique edges ``(low, high)``.
    tri_edges : ndarray of int, shape (T, 3)
        Column ``s`` is the edge between corners ``s`` and ``s + 1 (mod 3)``.
    """

    verts: np.ndarray
    tris: np.ndarray
    edges: np.ndarray
    tri_edges: np.ndarray


def _icosahedron() -> tuple[np.ndarray, np.ndarray]:
    """Unit vertices (12, 3) and faces (20, 3) of the regular icosahedron."""
    g = (1.0 + 5.0**0.5) / 2.0
    v = np.array(
        [
            [-1, g, 0],
            [1, g, 0],
            [-1, -g, 0],
            [1, -g, 0],
            [0, -1, g],
            [0, 1, g],
            [0, -1, -g],
            [0, 1, -g],
            [g, 0, -1],
            [g, 0, 1],
            [-g, 0, -1],
            [-g, 0, 1],
        ],
        dtype=float,
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return v, np.array(_ICOSAHEDRON_TRIS)


def _edges(tris: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique sorted edges of a triangle list and the edge index of each side."""
    sides = np.stack([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]], axis=1)
    sides = np.sort(sides, axis=2).reshape(-1, 2)
    edges, inv = np.unique(sides, axis=0, return_inverse=True)
    return edges, inv.reshape(-1, 3)


def _subdivide(v: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One 4-to-1 split: the edge midpoints (projected to the sphere) are appended to ``v``."""
    edges, inv = _edges(t)
    mid = v[edges[:, 0]] + v[edges[:, 1]]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    m = len(v) + inv  # (T, 3): midpoint of side s
    v = np.vstack([v, mid])
    t = np.concatenate(
        [
            np.column_stack([t[:, 0], m[:, 0], m[:, 2]]),
            np.column_stack([t[:, 1], m[:, 1], m[:, 0]]),
            np.column_stack([t[:, 2], m[:, 2], m[:, 1]]),
            m,
        ]
    )
    return v, t


@functools.lru_cache(maxsize=8)
def icosphere(level: int) -> Icosphere:
    """Geodesic triangulation of the unit sphere, built once per level.

    Parameters
    ----------
    level : int
        Number of 4-to-1 subdivisions of the icosahedron, ``>= 0``.

    Returns
    -------
    Icosphere
        ``(verts, tris, edges, tri_edges)``, read-only arrays.
    """
    level = int(level)
    if level < 0:
        raise ValueError(f"level must be >= 0, got {level}")
    v, t = _icosahedron()
    for _ in range(level):
        v, t = _subdivide(v, t)
    edges, inv = _edges(t)
    for arr in (v, t, edges, inv):
        arr.flags.writeable = False
    return Icosphere(v, t, edges, inv)


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors (golden-angle spiral), shape (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])
