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

Flux.  The explicit and implicit flux integrands agree pointwise on the exact
surface (:mod:`pursuit.cell3d.flux`); their mismatch per element is the flux
indicator.  A pursuer whose summed mismatch exceeds ``FLUX_FACTOR * tol``
(``FLUX_FACTOR_NEAR * tol`` when it is near ``E``) times its flux norm has
the triangles holding most of it refined: the piece
of a pursuer close to ``E`` is narrow in the parameter and its rays grow fast
across it, which the volume indicator hardly sees (its volume is small) but
its flux does.  Generic cells do not trigger it.

Walls.  The walls of an arena are owners like the pursuers
(:mod:`pursuit.cell3d.bundle`): the volume indicator treats their pieces
alike, so a wall's crease with a pursuer's surface is refined like a crease
between two pursuers (and a pursuer's piece cut small by walls is narrow).
A wall's own piece is planar, which the quadratic triangles represent
exactly, and carries no flux: no narrow-piece rule and no flux indicator.

Round 0 is the fixed mesh of ``level`` (``tol=None``) bit for bit; the
bisection's triangle rotation and the node pool are only set up when a
refinement is needed, so a cell that needs none costs the fixed mesh plus
the indicators.  The explicit flux the indicator computes is kept for the
cell (:attr:`AdaptiveResult.flux`).

The rounds stop when the summed indicators are at most ``tol`` times the
volume, no piece is narrow and no flux indicator is too large, or when the
refinement cap is hit (then the caller warns if the volume has not converged).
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
from .flux import flux_indicator
from .refine import KEY_BASE, SphereMesh, bisect_marked, edge_keys, from_icosphere
from .sphere import icosphere
from .surface import SurfaceMesh, mesh_surface
from .vectors import cross, unit

__all__ = ["AdaptiveResult", "adaptive_surface", "element_indicator", "warn_outside_package"]

_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Share of the estimated error held by the triangles marked in each round (Doerfler marking).
MARK_FRACTION = 0.7
#: Estimated error = this times the summed indicators (measured true/indicator ratios up to ~2.6,
#: on thin estimates at the default tolerance).
ERROR_SAFETY = 3.0
#: Rounds of refinement at most.
MAX_ROUNDS = 10
#: A pursuer whose pieces lie in fewer parameter triangles than this has them refined
#: (from a start below level 3, ``NARROW_TRIANGLES / 4**(3 - level)``: the same share of the sphere).
NARROW_TRIANGLES = 96
#: Triangles tested for holding a pursuer's closest-point ray (those with the nearest centroids).
CANDIDATES = 6
#: Parameter triangles at most (the cap of the refinement).
MAX_TRIANGLES = 60_000
#: A pursuer's piece is refined while its summed flux indicator exceeds ``FLUX_FACTOR * tol``
#: times its flux norm (on generic pieces the indicator overestimates the flux error 3-20 times).
FLUX_FACTOR = 10.0
#: ... and ``FLUX_FACTOR_NEAR * tol`` for a pursuer within ``NEAR_DISTANCE * R`` of ``E``
#: (``R = 2 sqrt(lambda_max)``), whose flux error the indicator can underestimate ~2 times.
FLUX_FACTOR_NEAR = 3.0
NEAR_DISTANCE = 0.02
#: Flux norms below this share of the largest are measured against it (tiny pieces, tiny flux).
FLUX_FLOOR = 0.1


class AdaptiveResult(NamedTuple):
    """The final surface and how it was reached.

    ``error`` is the estimated relative volume error, ``rounds`` the number
    of refinements done, ``triangles`` the size of the final parameter mesh,
    ``converged`` whether ``error <= tol`` and ``flux`` (N, 3) the explicit
    flux ``dV/dp_i`` on the final surface (eigenframe), computed by the flux
    indicator anyway.
    """

    surface: SurfaceMesh
    error: float
    rounds: int
    triangles: int
    converged: bool
    flux: np.ndarray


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
    score = -(np.sum(C, axis=1) @ U.T)  # (T, k)
    c = min(CANDIDATES, len(C))
    near = np.argpartition(score, c - 1, axis=0)[:c].T  # (k, c), the nearest centroids in any order
    rhs = np.broadcast_to(U[:, None, :, None], (*near.shape, 3, 1))
    lam = np.linalg.solve(np.swapaxes(C[near], 2, 3), rhs)[..., 0]
    inside = np.min(lam, axis=2) >= -1e-12  # (k, c)
    hit, i = near[inside], np.broadcast_to(who[:, None], near.shape)[inside]
    marked[hit[~np.isin(hit * N + i, present)]] = True


def _narrow_piece_marks(
    mesh: SphereMesh, surf: SurfaceMesh, seeds: tuple[np.ndarray, np.ndarray], narrow: int = NARROW_TRIANGLES
) -> np.ndarray:
    """Triangles holding a pursuer's closest-point ray that it owns but none of their elements does."""
    marked = np.zeros(len(mesh.tris), dtype=bool)
    U, owner = seeds
    N = len(surf.nodes.kappa[0])
    present = np.unique(surf.parent * N + surf.owner)
    own = np.flatnonzero(owner == np.arange(len(owner)))
    if own.size:  # candidates: the triangles with the nearest centroids, then the cone test
        _mark_unseen(mesh, U[own], own, present, N, marked)
    # a pursuer's piece spread over few triangles is narrow for the mesh: refine all of them
    # (not a wall's: planar, exact on quadratic triangles, no flux; its creases are the pursuers')
    tri_of, own_of = present // N, present % N
    count = np.bincount(own_of, minlength=N)
    small = (count > 0) & (count < narrow)
    small[len(owner) :] = False
    marked[tri_of[small[own_of]]] = True
    return marked


def _doerfler(eta: np.ndarray, marked: np.ndarray) -> None:
    """Mark the fewest triangles holding ``MARK_FRACTION`` of the indicators ``eta`` (T,)."""
    order = np.argsort(eta)[::-1]
    k = int(np.searchsorted(np.cumsum(eta[order]), MARK_FRACTION * eta.sum())) + 1
    marked[order[:k]] = True


def _flux_marks(
    surf: SurfaceMesh, pursuers: np.ndarray, tols: np.ndarray, T: int
) -> tuple[np.ndarray, np.ndarray]:
    """Triangles to refine for the flux (Doerfler marking on each piece whose indicator is too large).

    ``tols`` (N,) are the pursuers' relative flux tolerances.  Returns the
    marks (T,) and the explicit flux (N, 3) of every pursuer.
    """
    eta, flux = flux_indicator(surf, pursuers)
    scale = np.linalg.norm(flux, axis=1)
    scale = np.maximum(scale, FLUX_FLOOR * scale.max())
    N = len(pursuers)
    bad = np.bincount(surf.owner, eta, minlength=N)[:N] > tols * scale  # (walls: eta = 0)
    marked = np.zeros(T, dtype=bool)
    for i in np.flatnonzero(bad):
        mine = surf.owner == i
        _doerfler(np.bincount(surf.parent[mine], eta[mine], minlength=T), marked)
    return marked, flux


def adaptive_surface(bundle: NormalBundle, level: int, tol: float, exact_crossings: bool) -> AdaptiveResult:
    """Refine from the icosphere of ``level`` until the estimated relative volume error is ``<= tol``.

    Round 0 is the fixed mesh of ``level`` itself (``tol=None``, bit for bit):
    the rotation of the triangles for the bisection and the node pool are
    only set up when a refinement is needed.
    """
    ico = icosphere(level)
    base = bundle.evaluate(icosphere(level + 1).verts)  # the vertices, then the midpoints in edge order
    mesh = SphereMesh(ico.verts, ico.tris)
    surf = mesh_surface(bundle, ico.verts, ico.tris, ico.tri_edges, base, 2, exact_crossings)
    seeds = bundle.closest_parameters()
    near = bundle.distances() < NEAR_DISTANCE * bundle.radius
    flux_tols = tol * np.where(near, FLUX_FACTOR_NEAR, FLUX_FACTOR)
    pool: _Pool | None = None
    narrow = NARROW_TRIANGLES // 4 ** max(3 - level, 0)
    rounds = 0
    while True:
        eta = np.bincount(surf.parent, element_indicator(surf), minlength=len(mesh.tris))
        err = float(ERROR_SAFETY * eta.sum() / abs(surf.volume))
        marked, flux = _flux_marks(surf, bundle.pursuers, flux_tols, len(eta))
        marked |= _narrow_piece_marks(mesh, surf, seeds, narrow)
        if (err <= tol and not marked.any()) or rounds >= MAX_ROUNDS or len(mesh.tris) >= MAX_TRIANGLES:
            break
        if err > tol:
            _doerfler(eta, marked)
        if pool is None:  # first refinement: refinement edges first; the edges are sorted like their keys
            mesh = from_icosphere(ico.verts, ico.tris)
            pool = _Pool(base, len(ico.verts), ico.edges[:, 0] * KEY_BASE + ico.edges[:, 1])
        mesh, new_keys = bisect_marked(mesh, marked)
        pool.add_vertices(new_keys)
        rounds += 1
        surf = _surface(bundle, mesh, pool, exact_crossings)
    return AdaptiveResult(surf, err, rounds, len(mesh.tris), err <= tol, flux)
