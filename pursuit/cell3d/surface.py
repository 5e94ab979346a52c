"""The cell's boundary surface, meshed piece by piece, and its volume.

An icosphere in the parameter ``u`` (:mod:`pursuit.cell3d.sphere`) is mapped
to the boundary surface, ``q = a + n / max_i kappa_i``
(:mod:`pursuit.cell3d.bundle`).  Triangles whose corners have one owner are
kept; triangles whose vertices have different owners are cut along the
ownership curves ``kappa_i = kappa_j`` (:mod:`pursuit.cell3d.clipping`), so
that every piece is meshed on its own and the surface stays closed.  The
cut vertices are then moved onto the true curves
(:mod:`pursuit.cell3d.crossings`) before anything is evaluated, and the
pieces are fanned into triangles (:mod:`pursuit.cell3d.fan`).

With ``order = 2`` every triangle also gets its three edge midpoints
(midpoints in ``u``, mapped exactly) as nodes of a quadratic triangle.  For
the icosphere triangles these are the vertices of the next level, evaluated
in one batch with the corners.  The volume follows from the divergence
theorem over the meshed surface (:mod:`pursuit.cell3d.quadrature`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .bundle import BundlePoints, NormalBundle
from .clipping import MixedTriangles, owner_polygons
from .crossings import crease_midpoints, place_crossings
from .fan import NewNodes, fan_triangulate
from .quadrature import ElementQuadrature, element_quadrature, volume
from .sphere import icosphere
from .vectors import unit

__all__ = ["SurfaceMesh", "build_surface", "mesh_surface"]


@dataclass(frozen=True)
class SurfaceMesh:
    """The meshed boundary surface in the eigenframe, relative to ``mu``.

    Attributes
    ----------
    nodes : BundlePoints
        Exact cell data at the mesh nodes.
    elems : ndarray of int, shape (T, 3) or (T, 6)
        Flat triangles, or quadratic ones (corners, then the midpoints of the
        sides 01, 12, 20), counter-clockwise seen from outside.
    owner : ndarray of int, shape (T,)
        The pursuer owning each element.
    parent : ndarray of int, shape (T,)
        The triangle of the parameter mesh each element lies in.
    quad : ElementQuadrature
        Quadrature points of the elements.
    volume : float
        The cell's volume.
    """

    nodes: BundlePoints
    elems: np.ndarray
    owner: np.ndarray
    parent: np.ndarray
    quad: ElementQuadrature
    volume: float


def _new_nodes(
    bundle: NormalBundle, mixed: MixedTriangles, chunks: list[NewNodes], crease: bool
) -> BundlePoints:
    """Cell data at the new nodes; ``crease``: move the crease midpoints onto the crease first."""
    if not chunks:
        return bundle.evaluate(np.empty((0, 3)))
    lam = np.concatenate([c.lam for c in chunks])
    rows = np.concatenate([c.rows for c in chunks])
    pair = np.concatenate([c.pair for c in chunks])
    if crease and np.any(pair >= 0):
        sel = np.flatnonzero(pair >= 0)
        lam[sel] = crease_midpoints(bundle, mixed, lam[sel], rows[sel], pair[sel])
    return bundle.evaluate(unit(np.einsum("ms,msk->mk", lam, mixed.verts[mixed.tris[rows]])))


def build_surface(bundle: NormalBundle, level: int, order: int, exact_crossings: bool) -> SurfaceMesh:
    """Mesh the boundary surface of a bounded cell on the icosphere of ``level`` (module notes).

    Parameters
    ----------
    bundle : NormalBundle
        The estimate and the pursuers.
    level : int
        Icosphere level.
    order : {1, 2}
        Flat or quadratic triangles.
    exact_crossings : bool
        Move the cut onto the true ownership curves (for ``Sigma = 0`` the
        ``kappa_i`` are linear in ``u`` and the linear cut is exact already).
    """
    U0, tris, _, tri_edges = icosphere(level)
    # the vertices of level + 1 are those of level followed by the edge midpoints
    base = bundle.evaluate(icosphere(level + 1).verts if order == 2 else U0)
    return mesh_surface(bundle, U0, tris, tri_edges, base, order, exact_crossings)


def mesh_surface(
    bundle: NormalBundle,
    U0: np.ndarray,
    tris: np.ndarray,
    tri_edges: np.ndarray,
    base: BundlePoints,
    order: int,
    exact_crossings: bool,
) -> SurfaceMesh:
    """Mesh the boundary surface on any conforming triangulation of the parameter sphere.

    Parameters
    ----------
    bundle : NormalBundle
        The estimate and the pursuers.
    U0 : ndarray, shape (V, 3)
        Unit vertices of the parameter mesh.
    tris : ndarray of int, shape (T, 3)
        Its triangles, counter-clockwise from outside.
    tri_edges : ndarray of int, shape (T, 3)
        Edge index of side ``s`` (corners ``s``, ``s + 1``), edges numbered ``0 .. E - 1``.
    base : BundlePoints
        Cell data at the vertices, followed (``order = 2``) by the data at
        the edge midpoints ``unit(u_lo + u_hi)`` in edge order.
    order, exact_crossings
        As in :func:`build_surface`.
    """
    nv = len(U0)
    quadratic = order == 2
    o = base.owner[tris]
    pure = (o[:, 0] == o[:, 1]) & (o[:, 1] == o[:, 2])
    pure_e = tris[pure]
    if quadratic:  # node order: corners 0, 1, 2, then midpoints of 01, 12, 20
        pure_e = np.column_stack([pure_e, nv + tri_edges[pure]])

    mixed = MixedTriangles(U0, tris[~pure], tri_edges[~pure], base.kappa)
    N = base.kappa.shape[1]
    polys = owner_polygons(mixed.kappa[mixed.tris])
    exact = exact_crossings and bundle.radius > 0.0
    if exact and len(polys.rows):
        polys = place_crossings(bundle, mixed, polys, quadratic)
    fan = fan_triangulate(polys, mixed.tris, N, len(base.owner), quadratic)
    extra = _new_nodes(bundle, mixed, fan.nodes, quadratic and exact)
    nodes = BundlePoints(*(np.concatenate([x, y]) for x, y in zip(base, extra)))
    elems = np.concatenate([pure_e, *fan.elems])
    owner = np.concatenate([o[pure, 0], *fan.owner])
    parent = np.concatenate([np.flatnonzero(pure), *(np.flatnonzero(~pure)[p] for p in fan.parent)])
    quad = element_quadrature(nodes, elems)
    return SurfaceMesh(nodes, elems, owner, parent, quad, volume(quad))
