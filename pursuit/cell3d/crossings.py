"""Cut vertices moved onto the TRUE ownership curves ``kappa_a = kappa_b``.

The cut's topology comes from the linearly interpolated ``kappa``
(:mod:`pursuit.cell3d.clipping`, exact for ``Sigma = 0``), which puts a vertex
where the *interpolated* ``kappa`` of two pursuers agree, ``O(h^2)`` off the
true crease.  The flux integrand jumps across the crease, so that offset is
an ``O(h^2)`` flux error (and limits the quadratic triangles): their
placement, not the surface's curvature, limits the flux.  So the vertices are
moved onto the true curves:

* a vertex on an icosphere edge ``u(s) = unit((1 - s) u_lo + s u_hi)`` goes
  to the root of ``g(s) = kappa_a - kappa_b`` along the edge, found once per
  (edge, pair) so that both triangles of the edge and both pieces share it
  (the surface stays closed).  ``g`` is exact at the end points (and at
  ``s = 1/2`` for quadratic triangles, the vertex of the next level); each
  iteration fits the parabola through ``g(0), g(1)`` and the latest
  ``g(s_k)`` and takes its root near ``s_k`` (superlinear, the parabola's
  error vanishes at ``s_k``);
* a triple junction ``kappa_a = kappa_b = kappa_e`` inside a triangle takes
  Newton steps on the two gaps (finite-difference Jacobian in barycentric
  coordinates: the linear model's Jacobian is poor near the rim of a flat
  disc), once per (triangle, triple);
* for quadratic triangles, the midpoint of a crease side takes one Newton
  step onto the crease (:func:`crease_midpoints`).

Both kinds of vertex share one batched evaluation per iteration.  The
default quadratic triangles at level 3 then give ~1e-5 volume and ~1e-4
flux errors (relative), against ~1e-3 for flat triangles at level 4 with
the linear cut, at the same cost.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .bundle import NormalBundle
from .clipping import MixedTriangles, Polygons
from .vectors import unit

__all__ = ["CROSSING_ITERATIONS", "JUNCTION_FD_STEP", "crease_midpoints", "parabola_root", "place_crossings"]

#: Root iterations for the ownership crossings on edges and the triple
#: junctions (together); each is one batched evaluation of the cell data.
#: One iteration takes the crossings from O(h^2) to ~1e-6 relative kappa gaps
#: (more iterations change the measured errors by < 1e-6).
CROSSING_ITERATIONS = 1
#: Barycentric step of the finite-difference Jacobian at triple junctions.
JUNCTION_FD_STEP = 1e-6


class CutVertices(NamedTuple):
    """Polygon vertices of one kind (edge crossings or triple junctions), one per row.

    ``row``, ``col`` locate the vertex (``polys.lam[row, col]``),
    ``tri`` is its triangle (row of the mixed triangles), ``prev`` and
    ``label`` the labels of the polygon sides ending and starting there,
    ``owner`` the polygon's pursuer and ``lam`` (k, 3) its barycentric point.
    """

    row: np.ndarray
    col: np.ndarray
    tri: np.ndarray
    prev: np.ndarray
    label: np.ndarray
    owner: np.ndarray
    lam: np.ndarray


class EdgeRoots(NamedTuple):
    """Crossings on icosphere edges: one unknown ``s`` per (edge, pair ``a < b``).

    ``lo``, ``hi`` are the edge's end vertices, ``a``, ``b`` the pair,
    ``xs``, ``ys`` the parabola's abscissae and gaps (the third one is the
    latest iterate), ``s`` the current root; per cut vertex, ``inverse``
    indexes the unique crossings, ``ka``, ``kb`` are the edge's corners in
    the vertex's triangle and ``lo_first`` says whether ``ka`` is ``lo``.
    """

    lo: np.ndarray
    hi: np.ndarray
    a: np.ndarray
    b: np.ndarray
    xs: list[np.ndarray]
    ys: list[np.ndarray]
    s: np.ndarray
    inverse: np.ndarray
    ka: np.ndarray
    kb: np.ndarray
    lo_first: np.ndarray


class Junctions(NamedTuple):
    """Triple junctions: one unknown ``lambda`` per (triangle, triple ``a < b < e``).

    ``lam`` (j, 3) is the current point, ``X`` (j, 3, 3) the triangle's
    corners, ``triple`` (j, 3) the sorted pursuers and ``inverse`` indexes
    the unique junctions per cut vertex.
    """

    lam: np.ndarray
    X: np.ndarray
    triple: np.ndarray
    inverse: np.ndarray


def parabola_root(xs: list[np.ndarray], ys: list[np.ndarray], s: np.ndarray) -> np.ndarray:
    """Root near ``s`` of the parabola through three points, clipped to [0, 1].

    Parameters
    ----------
    xs, ys : list of three ndarrays, shape (m,)
        Abscissae (distinct) and values.
    s : ndarray, shape (m,)
        Start of the Newton iteration on the parabola (a nearby root).
    """
    (x0, x1, x2), (y0, y1, y2) = xs, ys
    with np.errstate(invalid="ignore", divide="ignore"):
        f01 = (y1 - y0) / (x1 - x0)
        f012 = ((y2 - y1) / (x2 - x1) - f01) / (x2 - x0)
        f012 = np.where(np.isfinite(f012), f012, 0.0)  # x2 at an end point: the chord
        for _ in range(3):
            p = y0 + (s - x0) * (f01 + (s - x1) * f012)
            dp = f01 + (2.0 * s - x0 - x1) * f012
            s = np.clip(s - np.nan_to_num(p / dp), 0.0, 1.0)
    return s


def _cut_vertices(polys: Polygons, N: int) -> tuple[CutVertices, CutVertices]:
    """The cut vertices of all pieces, to be moved: edge crossings and triple junctions."""
    lam, cnt, side = polys.lam, polys.cnt, polys.side
    ar = np.arange(lam.shape[1])
    valid = ar[None, :] < cnt[:, None]
    prev = side[np.arange(len(polys.rows))[:, None], np.where(ar == 0, cnt[:, None] - 1, ar - 1)]
    fresh = valid & (lam.max(axis=2) != 1.0)
    out = []
    for mask in (fresh & ((prev >= N) != (side >= N)), fresh & (prev < N) & (side < N)):
        i, j = np.nonzero(mask)
        out.append(CutVertices(i, j, polys.rows[i], prev[i, j], side[i, j], polys.owner[i], lam[i, j]))
    return out[0], out[1]


def _edge_roots(v: CutVertices, mixed: MixedTriangles, N: int, quadratic: bool) -> EdgeRoots:
    """The crossings on icosphere edges, started at the linear cut (and one parabola step)."""
    kap = mixed.kappa
    k_opp = np.where(v.prev >= N, v.prev, v.label) - N  # on the side lambda_k = 0
    d = np.where(v.prev >= N, v.label, v.prev)  # the other pursuer
    ka, kb = (k_opp + 1) % 3, (k_opp + 2) % 3  # the edge's corners
    va, vb = mixed.tris[v.tri, ka], mixed.tris[v.tri, kb]
    lo, hi = np.minimum(va, vb), np.maximum(va, vb)
    eid = mixed.tri_edges[v.tri, ka]  # side ka joins corners ka, ka + 1
    ec = v.owner
    _, efirst, einv = np.unique(
        (eid * N + np.minimum(ec, d)) * N + np.maximum(ec, d), return_index=True, return_inverse=True
    )
    lo_u, hi_u = lo[efirst], hi[efirst]
    ea, eb = np.minimum(ec, d)[efirst], np.maximum(ec, d)[efirst]
    g0, g1 = kap[lo_u, ea] - kap[lo_u, eb], kap[hi_u, ea] - kap[hi_u, eb]
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.clip(np.nan_to_num(g0 / (g0 - g1), nan=0.5), 0.0, 1.0)
    xs: list[np.ndarray] = [np.zeros_like(s), np.ones_like(s), np.empty(0)]
    ys: list[np.ndarray] = [g0, g1, np.empty(0)]
    if quadratic:  # the next level's vertex is the edge midpoint s = 1/2
        m = len(mixed.verts) + eid[efirst]
        xs[2], ys[2] = np.full_like(s, 0.5), kap[m, ea] - kap[m, eb]
        s = parabola_root(xs, ys, s)
    return EdgeRoots(lo_u, hi_u, ea, eb, xs, ys, s, einv, ka, kb, va == lo)


def _junctions(v: CutVertices, mixed: MixedTriangles, N: int) -> Junctions:
    """The triple junctions, started at the linear cut."""
    trip = np.sort(np.column_stack([v.owner, v.prev, v.label]), axis=1)
    _, jfirst, jinv = np.unique(
        ((v.tri * N + trip[:, 0]) * N + trip[:, 1]) * N + trip[:, 2], return_index=True, return_inverse=True
    )
    X = mixed.verts[mixed.tris[v.tri[jfirst]]]
    return Junctions(v.lam[jfirst], X, trip[jfirst], jinv)


def _junction_step(kj: np.ndarray, junc: Junctions) -> np.ndarray:
    """One Newton step of the junctions from ``kappa`` (3, j, N) at the points and the two FD steps."""
    ar = np.arange(len(junc.lam))
    t3 = junc.triple
    # gaps kappa_a - kappa_b, kappa_a - kappa_e at the point and the two steps
    res = kj[:, ar[:, None], t3[:, :1]] - kj[:, ar[:, None], t3[:, 1:]]  # (3, m, 2)
    J = np.stack([res[1] - res[0], res[2] - res[0]], axis=2) / JUNCTION_FD_STEP
    with np.errstate(invalid="ignore", divide="ignore"):
        det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
        ds = (-J[:, 1, 1] * res[0, :, 0] + J[:, 0, 1] * res[0, :, 1]) / det
        dt = (J[:, 1, 0] * res[0, :, 0] - J[:, 0, 0] * res[0, :, 1]) / det
    ok = np.isfinite(ds) & np.isfinite(dt)  # (degenerate junction: keep it)
    lam = junc.lam + np.where(ok[:, None], np.column_stack([-ds - dt, ds, dt]), 0.0)
    lam = np.maximum(lam, 0.0)
    lam /= lam.sum(axis=1, keepdims=True)
    return lam


def _iterate(
    bundle: NormalBundle, U0: np.ndarray, edge: EdgeRoots, junc: Junctions
) -> tuple[EdgeRoots, Junctions]:
    """One batched evaluation: a parabola step on the edges, a Newton step at the junctions."""
    # barycentric steps of (s, t) for the finite-difference Jacobian
    dlam = JUNCTION_FD_STEP * np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 1.0]])
    s, lam = edge.s, junc.lam
    ne, nj = len(s), len(lam)
    lam3 = np.stack([lam, lam + dlam[0], lam + dlam[1]])  # (3, m, 3)
    U = np.concatenate(
        [
            (1.0 - s)[:, None] * U0[edge.lo] + s[:, None] * U0[edge.hi],
            np.einsum("pms,msk->pmk", lam3, junc.X).reshape(-1, 3),
        ]
    )
    kappa = bundle.kappa(unit(U))
    ke, kj = kappa[:ne], kappa[ne:].reshape(3, nj, kappa.shape[1])
    xs, ys = [*edge.xs[:2], s], [*edge.ys[:2], ke[np.arange(ne), edge.a] - ke[np.arange(ne), edge.b]]
    edge = edge._replace(xs=xs, ys=ys, s=parabola_root(xs, ys, s))
    return edge, junc._replace(lam=_junction_step(kj, junc))


def _write_back(
    polys: Polygons, ev: CutVertices, edge: EdgeRoots, jv: CutVertices, junc: Junctions
) -> Polygons:
    """The polygons with their cut vertices replaced by the moved ones."""
    s, lam = edge.s[edge.inverse], junc.lam[junc.inverse]
    plam = polys.lam.copy()
    new = np.zeros((len(s), 3))
    rr = np.arange(len(new))
    new[rr, edge.ka] = np.where(edge.lo_first, 1.0 - s, s)
    new[rr, edge.kb] = np.where(edge.lo_first, s, 1.0 - s)
    plam[ev.row, ev.col] = new
    plam[jv.row, jv.col] = lam
    return polys._replace(lam=plam)


def place_crossings(
    bundle: NormalBundle, mixed: MixedTriangles, polys: Polygons, quadratic: bool
) -> Polygons:
    """The pieces with their cut vertices on the true ownership curves (module notes).

    Parameters
    ----------
    bundle : NormalBundle
        Evaluates ``kappa``.
    mixed : MixedTriangles
        The triangles the pieces lie in, with the exact ``kappa`` at their
        corners (and edge midpoints when ``quadratic``).
    polys : Polygons
        The pieces of the linear cut (:func:`pursuit.cell3d.clipping.owner_polygons`).
    quadratic : bool
        Whether the edge midpoints are base nodes (quadratic triangles).
    """
    N = mixed.kappa.shape[1]
    ev, jv = _cut_vertices(polys, N)
    edge = _edge_roots(ev, mixed, N, quadratic)
    junc = _junctions(jv, mixed, N)
    for _ in range(CROSSING_ITERATIONS):
        edge, junc = _iterate(bundle, mixed.verts, edge, junc)
    return _write_back(polys, ev, edge, jv, junc)


def crease_midpoints(
    bundle: NormalBundle, mixed: MixedTriangles, lam: np.ndarray, rows: np.ndarray, pair: np.ndarray
) -> np.ndarray:
    """Move the midpoints of the crease sides of quadratic pieces onto the crease.

    Parameters
    ----------
    bundle : NormalBundle
        Evaluates ``kappa``.
    mixed : MixedTriangles
        The triangles, with the exact ``kappa`` at their corners.
    lam : ndarray, shape (m, 3)
        Barycentric midpoints of pieces of the cut ``kappa_a = kappa_b``
        (their end points already on the true crease).
    rows : ndarray of int, shape (m,)
        Their triangles (rows of ``mixed.tris``).
    pair : ndarray of int, shape (m,)
        ``a * N + b`` with ``a < b``.

    Returns
    -------
    ndarray, shape (m, 3)
        The points ``lambda + t v`` with ``kappa_a = kappa_b``, ``v`` the
        direction of steepest ascent of the linear model of the gap on the
        flat triangle (perpendicular to the linear crease), found by a
        Newton step with the linear slope.  Computed once per (triangle,
        pair), so that the pieces of ``a`` and ``b`` share it.
    """
    kap, Tm = mixed.kappa, mixed.tris
    N = kap.shape[1]
    _, first, inv = np.unique(rows * N * N + pair, return_index=True, return_inverse=True)
    lam0, ru = lam[first], rows[first]
    a, b = pair[first] // N, pair[first] % N
    X = mixed.verts[Tm[ru]]
    ar = np.arange(len(ru))
    K = kap[Tm[ru]]
    gc = K[ar, :, a] - K[ar, :, b]  # gap at the corners
    gs, gt = gc[:, 1] - gc[:, 0], gc[:, 2] - gc[:, 0]
    E1, E2 = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    g11, g12, g22 = np.sum(E1 * E1, 1), np.sum(E1 * E2, 1), np.sum(E2 * E2, 1)
    det = g11 * g22 - g12 * g12
    ds, dt = (g22 * gs - g12 * gt) / det, (g11 * gt - g12 * gs) / det  # metric gradient
    v = np.column_stack([-ds - dt, ds, dt])
    slope = ds * gs + dt * gt  # d(gap)/dt along v (linear model)
    f0 = bundle.gap(np.einsum("ms,msk->mk", lam0 + np.zeros(len(ru))[:, None] * v, X), a, b)
    t = -f0 / slope
    out = lam0 + t[:, None] * v
    out = np.maximum(out, 0.0)
    return (out / out.sum(axis=1, keepdims=True))[inv]
