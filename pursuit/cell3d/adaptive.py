r"""Adaptive surface: refine the parameter sphere until the volume meets a tolerance.

Starting from the icosphere of the requested level, each round meshes the
surface (:func:`pursuit.cell3d.surface.mesh_surface`), estimates the volume
error of every element from its own six nodes and bisects the parameter
triangles that hold most of the estimated error
(:mod:`pursuit.cell3d.refine`, conforming), reusing every evaluated node.

Error indicator.  A quadratic element's contribution to
``V = (1/3) oint q . nu dS`` is compared with the Richardson extrapolation
``(4 V_4 - V_1)/3`` of the flat triangles through the same nodes (``V_1``:
the corner triangle, ``V_4``: its four sub-triangles through the edge
midpoints), which cancels their ``O(h^2)`` error.  Both are of higher order
on smooth pieces, so their difference measures the quadratic element's own
error, and it is large exactly where the radial extent varies fast: near a
nearly unbounded direction (a small hull margin), on narrow pieces and at
the ownership curves.

Narrow pieces.  A pursuer ``i`` at distance ``delta_i`` from ``E`` attains its
smallest ray length ``delta_i / 2`` on the ray through its closest point; if
it owns that ray but no node of the parameter triangle containing it, the
triangle is refined whatever the indicator says, so that a piece of any
width is found.

The rounds stop when the summed indicators are at most ``tol`` times the
volume, or when the refinement cap is hit (then the caller warns).
"""

from __future__ import annotations

import functools
import os
import sys
import warnings
from typing import NamedTuple

import numpy as np

from ..errors import QuadratureWarning
from .bundle import BundlePoints, NormalBundle
from .refine import KEY_BASE, SphereMesh, bisect_marked, edge_keys, from_icosphere
from .sphere import icosphere
from .surface import SurfaceMesh, mesh_surface
from .vectors import cross, unit

__all__ = ["AdaptiveResult", "adaptive_surface", "element_indicator", "warn_outside_package"]

_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Share of the estimated error held by the triangles marked in each round (Doerfler marking).
MARK_FRACTION = 0.7
#: Estimated error = this times the summed indicators (measured true/indicator ratios up to ~1.9).
ERROR_SAFETY = 2.0
#: Rounds of refinement at most.
MAX_ROUNDS = 10
#: A pursuer whose pieces lie in fewer parameter triangles than this has them refined.
NARROW_TRIANGLES = 96
#: Triangles tested for holding a pursuer's closest-point ray (those with the nearest centroids).
CANDIDATES = 6
#: Parameter triangles at most (the cap of the refinement).
MAX_TRIANGLES = 60_000


class AdaptiveResult(NamedTuple):
    """The final surface and how it was reached.

    ``error`` is the estimated relative volume error, ``rounds`` the number
    of refinements done, ``triangles`` the size of the final parameter mesh
    and ``converged`` whether ``error <= tol``.
    """

    surface: SurfaceMesh
    error: float
    rounds: int
    triangles: int
    converged: bool


def _tet(X0: np.ndarray, X1: np.ndarray, X2: np.ndarray) -> np.ndarray:
    """``det(X0, X1, X2) / 6``: the flat triangle's part of ``(1/3) oint q . nu dS``."""
    return np.sum(X0 * cross(X1, X2), axis=1) / 6.0


def element_indicator(m: SurfaceMesh) -> np.ndarray:
    """Estimated volume error of every quadratic element (module notes), shape (T,)."""
    X = m.nodes.q[m.elems]
    p2 = np.sum(m.quad.x * m.quad.J, axis=(1, 2)) / 3.0
    v1 = _tet(X[:, 0], X[:, 1], X[:, 2])
    v4 = sum(_tet(X[:, i], X[:, j], X[:, k]) for i, j, k in ((0, 3, 5), (1, 4, 3), (2, 5, 4), (3, 4, 5)))
    return np.abs(p2 - (4.0 * v4 - v1) / 3.0)


def warn_outside_package(message: str) -> None:
    """A :class:`QuadratureWarning` attributed to the first caller outside :mod:`pursuit`."""
    level = 2  # stacklevel 2 is our caller
    frame = sys._getframe(1)
    skip = (_PACKAGE_DIR, functools.__file__)  # (the surface is a cached property)
    while frame.f_back is not None and frame.f_code.co_filename.startswith(skip):
        frame = frame.f_back
        level += 1
    warnings.warn(message, QuadratureWarning, stacklevel=level)


class _Pool:
    """Evaluated cell data, addressed by vertex index and by edge key (midpoints)."""

    def __init__(self, data: BundlePoints, nv: int, keys: np.ndarray) -> None:
        self.data = data
        self.vert = np.arange(nv)  # pool row of each vertex
        order = np.argsort(keys)
        self.keys, self.rows = keys[order], (nv + np.arange(len(keys)))[order]

    def midpoints(self, bundle: NormalBundle, verts: np.ndarray, keys: np.ndarray) -> np.ndarray:
        """Pool rows of the midpoints of the edges ``keys``, evaluating the missing ones."""
        pos = np.clip(np.searchsorted(self.keys, keys), 0, len(self.keys) - 1)
        have = self.keys[pos] == keys
        miss = np.unique(keys[~have])
        if miss.size:
            ev = bundle.evaluate(unit(verts[miss // KEY_BASE] + verts[miss % KEY_BASE]))
            rows = len(self.data.q) + np.arange(miss.size)
            self.data = BundlePoints(*(np.concatenate([x, y]) for x, y in zip(self.data, ev)))
            allk, allr = np.concatenate([self.keys, miss]), np.concatenate([self.rows, rows])
            order = np.argsort(allk)
            self.keys, self.rows = allk[order], allr[order]
            pos = np.clip(np.searchsorted(self.keys, keys), 0, len(self.keys) - 1)
        return self.rows[pos]

    def add_vertices(self, new_keys: np.ndarray) -> None:
        """New vertices are midpoints of the edges ``new_keys`` (already in the pool)."""
        pos = np.searchsorted(self.keys, new_keys)
        self.vert = np.concatenate([self.vert, self.rows[pos]])


def _surface(bundle: NormalBundle, mesh: SphereMesh, pool: _Pool, exact: bool) -> SurfaceMesh:
    """The quadratic surface on the parameter mesh, from pooled and fresh nodes."""
    keys = edge_keys(mesh.tris)
    ukeys, inv = np.unique(keys, return_inverse=True)
    mids = pool.midpoints(bundle, mesh.verts, ukeys)
    rows = np.concatenate([pool.vert, mids])
    base = BundlePoints(*(x[rows] for x in pool.data))
    return mesh_surface(bundle, mesh.verts, mesh.tris, inv.reshape(-1, 3), base, 2, exact)


def _mark_unseen(
    mesh: SphereMesh, U: np.ndarray, who: np.ndarray, present: np.ndarray, N: int, marked: np.ndarray
) -> None:
    """Mark the triangles whose cone holds ``U[k]`` but that have no element of pursuer ``who[k]``."""
    C = mesh.verts[mesh.tris]  # (T, 3, 3), corners as rows
    near = np.argsort(-(np.sum(C, axis=1) @ U.T), axis=0)[:CANDIDATES].T  # (k, c)
    rhs = np.broadcast_to(U[:, None, :, None], (*near.shape, 3, 1))
    lam = np.linalg.solve(np.swapaxes(C[near], 2, 3), rhs)[..., 0]
    inside = np.min(lam, axis=2) >= -1e-12  # (k, c)
    hit, i = near[inside], np.broadcast_to(who[:, None], near.shape)[inside]
    marked[hit[~np.isin(hit * N + i, present)]] = True


def _narrow_piece_marks(
    mesh: SphereMesh, surf: SurfaceMesh, seeds: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
    """Triangles holding a pursuer's closest-point ray that it owns but none of their elements does."""
    marked = np.zeros(len(mesh.tris), dtype=bool)
    U, owner = seeds
    N = len(surf.nodes.kappa[0])
    present = np.unique(surf.parent * N + surf.owner)
    own = np.flatnonzero(owner == np.arange(len(owner)))
    if own.size:  # candidates: the triangles with the nearest centroids, then the cone test
        _mark_unseen(mesh, U[own], own, present, N, marked)
    # a piece spread[mesh.tris]  # (T, 3, 3), corners as rows
    # over few triangles is narrow for the mesh: refine all of them
    tri_of, own_of = present // N, present % N
    count = np.bincount(own_of, minlength=N)
    small = (count > 0) & (count < NARROW_TRIANGLES)
    marked[tri_of[small[own_of]]] = True
    return marked


def adaptive_surface(bundle: NormalBundle, level: int, tol: float, exact_crossings: bool) -> AdaptiveResult:
    """Refine from the icosphere of ``level`` until the estimated relative volume error is ``<= tol``."""
    U0, tris = icosphere(level).verts, icosphere(level).tris
    mesh = from_icosphere(U0, tris)
    nxt = icosphere(level + 1).verts
    keys0 = np.unique(edge_keys(mesh.tris))
    pool = _Pool(bundle.evaluate(nxt), len(U0), keys0)  # level + 1 = vertices, then midpoints in key order
    seeds = bundle.closest_parameters()
    rounds = 0
    while True:
        surf = _surface(bundle, mesh, pool, exact_crossings)
        eta = np.bincount(surf.parent, element_indicator(surf), minlength=len(mesh.tris))
        err = float(ERROR_SAFETY * eta.sum() / abs(surf.volume))
        narrow = _narrow_piece_marks(mesh, surf, seeds)
        if (err <= tol and not narrow.any()) or rounds >= MAX_ROUNDS or len(mesh.tris) >= MAX_TRIANGLES:
            break
        order = np.argsort(eta)[::-1]
        k = int(np.searchsorted(np.cumsum(eta[order]), MARK_FRACTION * eta.sum())) + 1
        marked = narrow.copy()
        if err > tol:
            marked[order[:k]] = True
        mesh, new_keys = bisect_marked(mesh, marked)
        pool.add_vertices(new_keys)
        rounds += 1
    return AdaptiveResult(surf, err, rounds, len(mesh.tris), err <= tol)
