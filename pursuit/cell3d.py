"""The 3-D uncertainty-aware safe-reachable cell and its volume flux.

The cell of an evader known to lie in the ellipsoid ``E = E(mu, Sigma)``,
chased by pursuers ``p_1 .. p_N``, is (paper eq. 3, Fig. 6)

.. math::  V_E = \\{q \\mid \\operatorname{dist}(q, E) \\le \\min_i |q - p_i|\\}.

Normal-bundle parametrisation
-----------------------------
Every point outside the convex set ``E`` is ``q = a + t n`` for a unique pair
``(a, n)`` of the normal bundle of ``E`` (``a`` the closest point of ``E``,
``n`` a unit outward normal there) and ``t = dist(q, E) > 0``.  Along such a
ray ``|q - p_i| >= t`` holds exactly for ``t <= r_i`` with

.. math::  r_i = \\frac{|p_i - a|^2}{2 (p_i - a)^T n}
           = \\frac{1}{\\kappa_i},\\qquad
           \\kappa_i = \\frac{2 (p_i - a)^T n}{|p_i - a|^2},

and for every ``t`` when ``kappa_i <= 0`` (pursuer ``i`` never bounds the
ray).  The cell is ``E`` plus the segments ``0 <= t <= r = 1 / max_i kappa_i``;
the pursuer attaining the maximum owns that point of the boundary.  Working
with ``kappa`` keeps every quantity finite.

The normal bundle is parametrised by the unit sphere through the nearest-point
map of a sphere around ``mu``: for a unit vector ``u``, ``z = mu + R u`` with
``R = 2 sqrt(lambda_max(Sigma))`` lies outside ``E``, ``a = proj_E(z)`` and
``n = (z - a)/|z - a|``.  This is a bijection ``S^2 -> normal bundle`` for
every positive semidefinite ``Sigma``: for a full ellipsoid, for flat discs
and segments (whose faces carry a whole family of ``a`` with one normal, which
the classic parametrisation by ``n`` alone misses) and for ``Sigma = 0``
(``a = mu``, ``n = u``: the ordinary Voronoi cell of ``mu``).

Boundedness
-----------
The ray of ``(a, n)`` is unbounded iff ``(p_i - a)^T n <= 0`` for all ``i``,
i.e. ``p_i^T n <= h_E(n)`` with the support function
``h_E(n) = mu^T n + sqrt(n^T Sigma n)``.  So ``V_E`` is unbounded iff some
direction has ``h_P(n) <= h_E(n)`` with ``P = conv{p_i}``; by compactness this
is the negation of ``E subset int P``.  With the facets ``a_k^T x <= b_k``
(unit ``a_k``) of ``P`` the exact certificate is the margin

.. math::  m = \\min_k \\; b_k - h_E(a_k) = \\min_{|n|=1} \\; h_P(n) - h_E(n)

(the distance from ``E`` to the boundary of ``P``), and ``V_E`` is bounded iff
``m > 0``.  Fewer than four or coplanar pursuers give an empty interior.

Volume and flux
---------------
An icosphere in ``u`` is mapped to the boundary surface; triangles whose
vertices have different owners are cut along the ownership curves
``kappa_i = kappa_j``, so that every piece is meshed on its own and the
surface stays closed.  The cut's topology comes from the linearly
interpolated ``kappa`` (exact for ``Sigma = 0``); its vertices are then moved
onto the TRUE curves: the crossings on icosphere edges by a root search on
``kappa_i - kappa_j`` along the edge (once per edge, so neighbours share the
point), the triple junctions by Newton steps, and, for quadratic triangles,
the midpoints of the crease sides too.  The flux integrand jumps across the
curves, so their placement, not the surface's curvature, limits the flux
(the linear cut is ``O(h^2)`` off).  The default quadratic triangles at level
3 then give ~1e-5 volume and ~1e-4 flux errors (relative), against ~1e-3 for
flat triangles at level 4 with the linear cut, at the same cost.  The volume
follows from the divergence theorem over the meshed surface.  On the piece of
pursuer ``i`` (``dS`` surface area, ``nu`` the unit outward normal of the cell
surface, ``w = (q - p_i)/|q - p_i|``):

explicit (Prop. 1, the boundary moves with ``dq/dp_i = n (dr_i/dp_i)^T``)
    ``dV/dp_i = int (p_i - q)/((p_i - a)^T n) (n^T nu) dS``
implicit (Prop. 2 with ``f_i = dist(q, E) - |q - p_i|``)
    ``dV/dp_i = - int w / |n - w| dS``

and ``dV/dmu = int n / |n - w| dS = - sum_i dV/dp_i`` (Lemma 1).  As
``Sigma -> 0`` these tend to ``A_i (p_i - c_i)/|p_i - mu|`` with the area
``A_i`` and centroid ``c_i`` of the shared Voronoi face (move-to-centroid).
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from setmem.ellipsoid import rank_tolerance
from setmem.projection import secular_multiplier

from .errors import UnboundedCellError


__all__ = ["Cell3D", "containment_margin", "icosphere"]

#: Default icosphere subdivision level (10 * 4**level + 2 vertices); with the
#: default quadratic triangles its cost is that of flat ones at level 4.
DEFAULT_LEVEL = 3
#: Root iterations for the ownership crossings on edges and the triple
#: junctions (together), and for the crease midpoints of quadratic pieces;
#: each is one batched evaluation of the cell data.
#: One iteration takes the crossings from O(h^2) to ~1e-6 relative kappa gaps
#: (more iterations change the measured errors by < 1e-6); the crease
#: midpoints take one Newton step with the linear model's slope.
CROSSING_ITERATIONS = 1
CREASE_ITERATIONS = 0
#: Barycentric step of the finite-difference Jacobian at triple junctions.
JUNCTION_FD_STEP = 1e-6


# ----------------------------------------------------------------------
# geometry helpers
@functools.lru_cache(maxsize=8)
def icosphere(level):
    """Geodesic triangulation of the unit sphere, built once per level.

    Parameters
    ----------
    level : int
        Number of 4-to-1 subdivisions of the icosahedron.

    Returns
    -------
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
    level = int(level)
    if level < 0:
        raise ValueError(f"level must be >= 0, got {level}")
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
    t = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ]
    )
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for _ in range(level):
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
    edges, inv = _edges(t)
    for arr in (v, t, edges, inv):
        arr.flags.writeable = False
    return v, t, edges, inv


def _edges(tris):
    """Unique sorted edges of a triangle list and the edge index of each side."""
    sides = np.stack([tris[:, [0, 1]], tris[:, [1, 2]], tris[:, [2, 0]]], axis=1)
    sides = np.sort(sides, axis=2).reshape(-1, 2)
    edges, inv = np.unique(sides, axis=0, return_inverse=True)
    return edges, inv.reshape(-1, 3)


def containment_margin(center, shape, pursuers):
    """Exact boundedness certificate ``min_k b_k - h_E(a_k)`` (see module notes).

    Parameters
    ----------
    center : ndarray, shape (3,)
    shape : ndarray, shape (3, 3)
    pursuers : ndarray, shape (N, 3)

    Returns
    -------
    float
        The distance from ``E`` to the boundary of ``conv{p_i}`` when ``E``
        lies inside it (the cell is bounded iff the margin is positive), a
        value ``<= 0`` otherwise, ``-inf`` when the hull is flat or has fewer
        than four points.
    """
    P = np.asarray(pursuers, dtype=float)
    if P.shape[0] < 4:
        return -np.inf
    try:
        hull = ConvexHull(P)
    except QhullError:  # coplanar or collinear pursuers: flat hull
        return -np.inf
    A, b = hull.equations[:, :3], -hull.equations[:, 3]  # A x <= b, |A_k| = 1
    h = A @ center + np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", A, shape, A), 0.0))
    return float(np.min(b - h))


def _fibonacci_sphere(n):
    """``n`` nearly uniform unit vectors (golden-angle spiral), shape (n, 3)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _clip_polygons(G, c):
    """Region ``{lambda : G[:, :, d] . lambda >= 0 for all d}`` of each triangle.

    Parameters
    ----------
    G : ndarray, shape (M, 3, N)
        Corner values of the linear functions ``kappa_c - kappa_d``; column
        ``c`` (identically zero) is skipped.
    c : int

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
    """
    M, _, N = G.shape
    L = 3 + N
    lam = np.zeros((M, L, 3))
    lam[:, :3] = np.eye(3)
    side = np.zeros((M, L), dtype=int)
    side[:, :3] = [N + 2, N, N + 1]  # 0->1 lies on lambda_2 = 0, 1->2 on lambda_0 = 0, ...
    cnt = np.full(M, 3)
    ar = np.arange(L)
    cuts = np.min(G, axis=1) < 0.0  # (M, N): d beats c at some corner, so it may cut
    for d in range(N):
        if d == c:
            continue
        rows = np.flatnonzero(cuts[:, d] & (cnt >= 3))
        if rows.size == 0:
            continue
        m = rows.size
        P = lam[rows]
        S = side[rows]
        k = cnt[rows]
        h = P @ G[rows, :, d][:, :, None]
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
        lam[rows] = cand[r2, order]
        side[rows] = cand_side[r2, order]
        cnt[rows] = np.minimum(np.count_nonzero(flag, axis=1), L)
    return lam, cnt, side


def _parabola_root(xs, ys, s):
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


def _cross(x, y):
    """Row-wise cross product of (m, 3) arrays (faster than ``np.cross``)."""
    return np.column_stack(
        [
            x[:, 1] * y[:, 2] - x[:, 2] * y[:, 1],
            x[:, 2] * y[:, 0] - x[:, 0] * y[:, 2],
            x[:, 0] * y[:, 1] - x[:, 1] * y[:, 0],
        ]
    )


# ----------------------------------------------------------------------
# curved (isoparametric) triangles
def _p2_basis(lam):
    """Quadratic Lagrange basis on the reference triangle and its derivatives.

    Parameters
    ----------
    lam : ndarray, shape (Q, 3)
        Barycentric points ``(1 - s - t, s, t)``.

    Returns
    -------
    N, Ns, Nt : ndarray, shape (Q, 6)
        Values and ``d/ds``, ``d/dt`` of the shape functions of the nodes
        ``0, 1, 2`` (corners) and ``01, 12, 20`` (edge midpoints):
        ``l_i (2 l_i - 1)`` and ``4 l_i l_j``.
    """
    l0, l1, l2 = lam.T
    N = np.column_stack(
        [l0 * (2 * l0 - 1), l1 * (2 * l1 - 1), l2 * (2 * l2 - 1), 4 * l0 * l1, 4 * l1 * l2, 4 * l2 * l0]
    )
    z = np.zeros_like(l0)
    Ns = np.column_stack([1 - 4 * l0, 4 * l1 - 1, z, 4 * (l0 - l1), 4 * l2, -4 * l2])
    Nt = np.column_stack([1 - 4 * l0, z, 4 * l2 - 1, -4 * l1, 4 * l1, 4 * (l0 - l2)])
    return N, Ns, Nt


def _dunavant4():
    """Symmetric 6-point rule on the triangle, exact for degree 4 (Dunavant 1985).

    Returns barycentric points (6, 3) and weights (6,) summing to one.
    """
    pts, wts = [], []
    for a, w in ((0.445948490915965, 0.223381589678011), (0.091576213509771, 0.109951743655322)):
        for k in range(3):
            p = np.full(3, a)
            p[k] = 1.0 - 2.0 * a
            pts.append(p)
            wts.append(w)
    return np.array(pts), np.array(wts)


_QUAD_LAM, _QUAD_W = _dunavant4()
_P2_N, _P2_NS, _P2_NT = _p2_basis(_QUAD_LAM)


def _element_quadrature(data, elems):
    """Quadrature points of the surface elements, for the volume and the flux.

    Parameters
    ----------
    data : dict
        Node arrays ``q``, ``a``, ``n`` of shape (V, 3) (exact cell data).
    elems : ndarray of int, shape (T, 3) or (T, 6)
        Flat triangles (corners) or quadratic ones (corners, then the
        midpoints of the sides 01, 12, 20).

    Returns
    -------
    dict
        ``x``, ``a``, ``n`` and ``J`` of shape (T, Q, 3): the surface point,
        the closest point of ``E`` and its unit normal, and the weighted area
        vector ``J = w_k nu dS`` of each quadrature point, so that
        ``int f nu dS ~= sum_k f(x_k) J_k`` per element.

    Notes
    -----
    Flat triangles use their three corners (weights 1/3) with the exact
    nodal data: the mesh of the original method.  Quadratic triangles
    ``x(s, t) = sum_k N_k(s, t) X_k`` use the 6-point degree-4 rule with
    ``J = w x_s x x_t / 2``, and ``a`` interpolated like ``x`` and
    ``n = (x - a)/|x - a|``.  For ``Sigma = 0`` every piece is planar,
    ``x . nu`` is constant on it and the flux integrands are linear in
    ``x`` (with ``a = 0``, ``n = x/|x|``), so the degree-4 rule integrates
    ``x . (x_s x x_t)`` (degree 4) and the fluxes (degree 3) exactly.
    """
    X = data["q"][elems]  # (T, k, 3)
    if elems.shape[1] == 3:
        A = 0.5 * _cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]) / 3.0
        return {
            "x": X,
            "a": data["a"][elems],
            "n": data["n"][elems],
            "J": np.broadcast_to(A[:, None, :], X.shape),
        }
    x = _P2_N @ X  # (T, Q, 3)
    xs, xt = _P2_NS @ X, _P2_NT @ X
    T, Q = x.shape[:2]
    J = _cross(xs.reshape(-1, 3), xt.reshape(-1, 3)).reshape(T, Q, 3)
    J *= 0.5 * _QUAD_W[None, :, None]
    a = _P2_N @ data["a"][elems]
    return {"x": x, "a": a, "n": _unit(x - a), "J": J}


# ----------------------------------------------------------------------
class Cell3D:
    """Uncertainty-aware safe-reachable cell of an ellipsoid in 3-D.

    Parameters
    ----------
    center : ndarray, shape (3,)
        Centre ``mu`` of the evader's uncertainty ellipsoid.
    shape : ndarray, shape (3, 3)
        Symmetric positive semidefinite shape ``Sigma`` (singular allowed,
        ``0`` is the point ``mu``).
    pursuers : ndarray, shape (N, 3)
        Pursuer positions, all outside the ellipsoid.
    level : int, optional
        Icosphere level of the surface mesh (default :data:`DEFAULT_LEVEL`).
    order : {1, 2}, optional
        1: flat triangles (volume error ``O(h^2)``).  2 (default): quadratic
        triangles through the exactly mapped edge midpoints, 6-point
        degree-4 rule (exact for ``Sigma = 0``).
    exact_crossings : bool, optional
        Place the ownership curves on the true ``kappa_i = kappa_j`` (default)
        instead of the crossing of the linearly interpolated ``kappa``.  With
        ``order = 2`` this takes the level-3 errors from ~3e-4 (volume) and
        ~6e-3 (flux) to ~1e-5 and ~1e-4; for flat triangles it helps the
        flux a little and not the volume (their ``O(h^2)`` shape error
        dominates).

    Attributes
    ----------
    bounded : bool
        Exact certificate ``E subset int conv{p_i}`` (see :attr:`margin`).
    margin : float
        ``min_k b_k - h_E(a_k)`` over the facets of the pursuers' hull.
    area : float
        The VOLUME of the cell (``inf`` when unbounded); named like the 2-D
        area for a common interface.

    Notes
    -----
    Inputs are trusted (the facade :class:`pursuit.SafeReachableSet`
    validates).  The work happens in the eigenbasis of ``Sigma`` relative to
    ``mu``; results are rotated back.  The default (level 3, quadratic
    triangles, exact crossings) is accurate to ~1e-5 in the volume and
    ~1e-4 in the flux (relative to the largest pursuer flux) on generic and
    flat ellipsoids, measured against Richardson-extrapolated flat meshes of
    level 6 and 7 (``benchmarks/bench_pursuit.py``); flat triangles at level
    4 have ~1e-3.
    """

    def __init__(self, center, shape, pursuers, level=None, order=2, exact_crossings=True):
        self.center = np.array(center, dtype=float)
        self.shape = np.array(shape, dtype=float)
        self.pursuers = np.array(pursuers, dtype=float)
        self.level = DEFAULT_LEVEL if level is None else int(level)
        self.order = int(order)
        self.exact_crossings = bool(exact_crossings)
        if self.order not in (1, 2):
            raise ValueError(f"order must be 1 (flat) or 2 (quadratic triangles), got {order!r}")
        w, V = np.linalg.eigh(0.5 * (self.shape + self.shape.T))
        wmax = max(float(w[-1]), 0.0)
        self._w = np.where(w <= rank_tolerance(wmax, 3), 0.0, w)  # setmem's round-off zero
        self._V = V
        self._R = 2.0 * np.sqrt(wmax)  # radius of the parametrising sphere
        self._P = (self.pursuers - self.center) @ V  # pursuers in the eigenframe
        self._Psq = np.sum(self._P**2, axis=1)
        self.margin = containment_margin(self.center, self.shape, self.pursuers)
        self.bounded = bool(self.margin > 0.0)
        self._mesh = self._build() if self.bounded else None
        self.area = self._mesh["volume"] if self.bounded else float("inf")
        self._flux_cache = {}

    # ------------------------------------------------------------------
    # pointwise evaluation (eigenframe, relative to mu)
    def _bundle(self, U):
        """Normal-bundle pairs ``(a, n)`` of the unit parameters ``U`` (m, 3)."""
        if self._R == 0.0:
            return np.zeros_like(U), U
        w = self._w
        Z = self._R * U
        t = secular_multiplier(w, Z)
        pos = w > 0
        A = np.zeros_like(Z)
        A[:, pos] = w[pos] * Z[:, pos] / (w[pos] + t[:, None])  # zero on null axes
        return A, _unit(Z - A)

    def _evaluate(self, U):
        """Pointwise cell data at unit parameters ``U``, shape (m, 3).

        Returns a dict with ``a``, ``n``, ``q`` (m, 3), ``kappa`` (m, N),
        ``owner`` (m,) and ``r`` (m,).
        """
        a, n = self._bundle(U)
        Pn = n @ self._P.T  # p_i^T n
        an = np.sum(a * n, axis=1)
        nsq = self._Psq[None, :] - 2.0 * (a @ self._P.T) + np.sum(a * a, axis=1)[:, None]
        kappa = 2.0 * (Pn - an[:, None]) / nsq
        owner = np.argmax(kappa, axis=1)
        kmax = kappa[np.arange(len(owner)), owner]
        # a bounded cell has kmax > 0 everywhere; guard round-off near-critical
        r = 1.0 / np.maximum(kmax, 1e-300)
        return {"a": a, "n": n, "q": a + r[:, None] * n, "kappa": kappa, "owner": owner, "r": r}

    # ------------------------------------------------------------------
    def _build(self):
        """Mesh the boundary surface piece by piece; volume by divergence.

        Triangles of the icosphere whose corners have one owner are kept.  In
        a mixed triangle the ``kappa_c`` are interpolated linearly in
        barycentric coordinates and the region of each pursuer, the convex
        polygon ``{kappa_c >= kappa_d for all d}``, is cut out (vectorised
        Sutherland-Hodgman) and fanned into triangles.  This also finds a
        piece that crosses an edge between two other owners.  On an edge
        the cut depends only on the edge's end values, so neighbouring
        triangles agree and the surface is closed.  The cut vertices are
        then mapped exactly, ``q = a + n / max_i kappa_i``; for ``Sigma = 0``
        the ``kappa_i`` are linear in ``u`` and the cut is exact.  Otherwise
        (``exact_crossings``) the cut vertices are moved onto the true
        ownership curves before anything is evaluated, see
        :meth:`_place_crossings`; the side labels of the clipped polygons
        tell which pursuers meet at each vertex.

        With ``order = 2`` every triangle also gets its three edge midpoints
        (midpoints in ``u``, mapped exactly) as nodes of a quadratic
        triangle.  For the icosphere triangles these are the vertices of the
        next level, evaluated in one batch; the fan triangles get their own.
        An edge's midpoint depends only on its end points, so the curved
        surface is closed too; the midpoint of a crease side is moved onto
        the crease (:meth:`_crease_midpoints`, once per triangle and pair).
        The volume is ``(1/3) oint q . nu dS`` integrated exactly (see
        :func:`_element_quadrature`).
        """
        U0, tris, _, tri_edges = icosphere(self.level)
        nv = len(U0)
        quadratic = self.order == 2
        # the vertices of level + 1 are those of level followed by the edge midpoints
        base = self._evaluate(icosphere(self.level + 1)[0] if quadratic else U0)
        own, kap = base["owner"], base["kappa"]
        o = own[tris]
        pure = (o[:, 0] == o[:, 1]) & (o[:, 1] == o[:, 2])
        pure_e = tris[pure]
        if quadratic:  # node order: corners 0, 1, 2, then midpoints of 01, 12, 20
            pure_e = np.column_stack([pure_e, nv + tri_edges[pure]])
        out_e, out_o = [pure_e], [o[pure, 0]]

        Tm = tris[~pure]
        K = kap[Tm]  # (M, 3 corners, N)
        N = K.shape[2]
        polys, owners = [], []
        # the region of c can be nonempty only if c beats each d at some corner
        best = np.max(K[:, :, :, None] - K[:, :, None, :], axis=1)  # (M, c, d)
        best[:, np.arange(N), np.arange(N)] = 1.0
        cand_all = np.all(best > 0.0, axis=2)  # (M, c)
        for c in range(N):
            idx = np.flatnonzero(cand_all[:, c])
            if idx.size == 0:
                continue
            G = K[idx, :, c : c + 1] - K[idx]  # kappa_c - kappa_d at corners
            lam, cnt, side = _clip_polygons(G, c)
            keep = cnt >= 3
            polys.append((idx[keep], lam[keep], cnt[keep], side[keep]))
            owners.append(c)
        if self.exact_crossings and self._R > 0.0 and polys:
            # (for Sigma = 0 the kappa_i are linear in u and the linear cut is exact)
            self._place_crossings(polys, owners, Tm, tri_edges[~pure], kap, nv, quadratic)

        # fan triangulation; corners that are original vertices keep their index.
        # New nodes are collected as barycentric points of their parent triangle
        # and evaluated in one batch at the end.
        new_lam, new_rows, new_pair = [], [], []
        offset = len(own)
        for (idx, lam, cnt, side), c in zip(polys, owners):
            M, L = lam.shape[:2]
            is_corner = np.isclose(lam.max(axis=2), 1.0, rtol=0.0, atol=0.0)
            corner_id = Tm[idx][np.arange(M)[:, None], np.argmax(lam, axis=2)]
            valid = np.arange(L)[None, :] < cnt[:, None]
            fresh = valid & ~is_corner
            vid = np.where(is_corner, corner_id, -1)
            vid[fresh] = offset + np.arange(np.count_nonzero(fresh))
            offset += np.count_nonzero(fresh)
            new_lam.append(lam[fresh])
            new_rows.append(np.repeat(idx, np.count_nonzero(fresh, axis=1)))
            new_pair.append(np.full(np.count_nonzero(fresh), -1))
            if quadratic:
                # midpoints of the polygon sides (j, j+1) and of the fan diagonals (0, k)
                ar = np.arange(L)
                nxt = np.where(ar[None, :] + 1 < cnt[:, None], ar[None, :] + 1, 0)
                side_ok = valid
                diag_ok = (ar[None, :] >= 2) & (ar[None, :] <= cnt[:, None] - 2)
                r2 = np.arange(M)[:, None]
                side_id = np.full((M, L), -1)
                diag_id = np.full((M, L), -1)
                ns, nd = np.count_nonzero(side_ok), np.count_nonzero(diag_ok)
                side_id[side_ok] = offset + np.arange(ns)
                diag_id[diag_ok] = offset + ns + np.arange(nd)
                offset += ns + nd
                new_lam += [0.5 * (lam + lam[r2, nxt])[side_ok], 0.5 * (lam[:, :1] + lam)[diag_ok]]
                new_rows += [
                    np.broadcast_to(idx[:, None], (M, L))[side_ok],
                    np.broadcast_to(idx[:, None], (M, L))[diag_ok],
                ]
                # the midpoint of a piece of the cut c = d must lie on the true
                # crease too: tag it with the pair (lo * N + hi) for the correction
                crease = np.where(side < N, np.minimum(side, c) * N + np.maximum(side, c), -1)
                new_pair += [crease[side_ok], np.full(nd, -1)]
            for k in range(1, L - 1):
                ok = k + 1 < cnt
                cols = [vid[ok, 0], vid[ok, k], vid[ok, k + 1]]
                if quadratic:
                    last = k + 1 == cnt[ok] - 1
                    cols += [
                        side_id[ok, 0] if k == 1 else diag_id[ok, k],
                        side_id[ok, k],
                        np.where(last, side_id[ok, k + 1], diag_id[ok, np.minimum(k + 1, L - 1)]),
                    ]
                out_e.append(np.column_stack(cols))
                out_o.append(np.full(np.count_nonzero(ok), c))
        if new_lam:
            lam = np.concatenate(new_lam)
            rows = np.concatenate(new_rows)
            pair = np.concatenate(new_pair)
            if quadratic and self.exact_crossings and self._R > 0.0 and np.any(pair >= 0):
                sel = np.flatnonzero(pair >= 0)
                lam[sel] = self._crease_midpoints(lam[sel], rows[sel], pair[sel], Tm, kap)
            Unew = _unit(np.einsum("ms,msk->mk", lam, U0[Tm[rows]]))
        else:
            Unew = np.empty((0, 3))
        extra = self._evaluate(Unew)
        data = {key: np.concatenate([base[key], extra[key]]) for key in ("a", "n", "q", "kappa")}
        elems = np.concatenate(out_e)
        owner = np.concatenate(out_o)
        quad = _element_quadrature(data, elems)
        volume = float(np.sum(quad["x"] * quad["J"])) / 3.0
        data.update(elems=elems, owner=owner, volume=volume, **quad)
        return data

    # ------------------------------------------------------------------
    # ownership boundaries on the true crease kappa_a = kappa_b
    def _gap(self, U, a, b):
        """``kappa_a - kappa_b`` at the unit parameters ``U`` (m, 3), pairs (m,)."""
        kappa = self._evaluate(_unit(U))["kappa"]
        r = np.arange(len(U))
        return kappa[r, a] - kappa[r, b]

    def _place_crossings(self, polys, owners, Tm, Tedge, kap, nv, quadratic):
        """Move the cut vertices of the pieces onto the true ownership curves.

        The linear cut puts a vertex where the *interpolated* ``kappa`` of two
        pursuers agree, ``O(h^2)`` off the true crease; the flux integrand
        jumps across the crease, so that offset is an ``O(h^2)`` flux error
        (and limits the quadratic triangles).  Here, in place on the
        polygons' barycentric vertices:

        * a vertex on an icosphere edge ``u(s) = unit((1 - s) u_lo + s u_hi)``
          is moved to the root of ``g(s) = kappa_a - kappa_b`` along the
          edge, found once per (edge, pair) so that both triangles of the
          edge and both pieces share it (the surface stays closed).  ``g`` is
          exact at the end points (and at ``s = 1/2`` for ``order = 2``, the
          vertex of the next level); each iteration fits the parabola
          through ``g(0), g(1)`` and the latest ``g(s_k)`` and takes its root
          near ``s_k`` (superlinear, the parabola's error vanishes at ``s_k``);
        * a triple junction ``kappa_a = kappa_b = kappa_e`` inside a triangle
          takes Newton steps on the two gaps (finite-difference Jacobian in
          barycentric coordinates: the linear model's Jacobian is poor near
          the rim of a flat disc), once per (triangle, triple).

        Both kinds share one batched evaluation per iteration.
        """
        N = kap.shape[1]
        U0 = icosphere(self.level)[0]
        rows_all = np.concatenate([pp[0] for pp in polys])
        starts = np.cumsum([0] + [len(pp[0]) for pp in polys])
        found = {"edge": [], "junc": []}  # (poly, row in poly, column, prev label, label, owner)
        for p, ((idx, lam, cnt, side), c) in enumerate(zip(polys, owners)):
            ar = np.arange(lam.shape[1])
            valid = ar[None, :] < cnt[:, None]
            prev = side[np.arange(len(idx))[:, None], np.where(ar == 0, cnt[:, None] - 1, ar - 1)]
            fresh = valid & (lam.max(axis=2) != 1.0)
            for kind, mask in (
                ("edge", fresh & ((prev >= N) != (side >= N))),
                ("junc", fresh & (prev < N) & (side < N)),
            ):
                i, j = np.nonzero(mask)
                found[kind].append((np.full(i.size, p), i, j, prev[i, j], side[i, j], np.full(i.size, c)))
        ep, ei, ej, e1, e2, ec = [np.concatenate(x) for x in zip(*found["edge"])]
        jp, ji, jj, j1, j2, jc = [np.concatenate(x) for x in zip(*found["junc"])]

        # --- crossings on icosphere edges: unknown s per (edge, pair a < b)
        r = rows_all[starts[ep] + ei]  # triangle (row of Tm)
        k_opp = np.where(e1 >= N, e1, e2) - N  # on the side lambda_k = 0
        d = np.where(e1 >= N, e2, e1)  # the other pursuer
        ka, kb = (k_opp + 1) % 3, (k_opp + 2) % 3  # the edge's corners
        va, vb = Tm[r, ka], Tm[r, kb]
        lo, hi = np.minimum(va, vb), np.maximum(va, vb)
        eid = Tedge[r, ka]  # side ka joins corners ka, ka + 1
        _, efirst, einv = np.unique(
            (eid * N + np.minimum(ec, d)) * N + np.maximum(ec, d), return_index=True, return_inverse=True
        )
        lo_u, hi_u = lo[efirst], hi[efirst]
        ea, eb = np.minimum(ec, d)[efirst], np.maximum(ec, d)[efirst]
        g0, g1 = kap[lo_u, ea] - kap[lo_u, eb], kap[hi_u, ea] - kap[hi_u, eb]
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.clip(np.nan_to_num(g0 / (g0 - g1), nan=0.5), 0.0, 1.0)
        xs, ys = [np.zeros_like(s), np.ones_like(s), None], [g0, g1, None]
        if quadratic:  # the next level's vertex is the edge midpoint s = 1/2
            m = nv + eid[efirst]
            xs[2], ys[2] = np.full_like(s, 0.5), kap[m, ea] - kap[m, eb]
            s = _parabola_root(xs, ys, s)

        # --- triple junctions: unknown lambda per (triangle, triple a < b < e)
        r = rows_all[starts[jp] + ji]
        trip = np.sort(np.column_stack([jc, j1, j2]), axis=1)
        _, jfirst, jinv = np.unique(
            ((r * N + trip[:, 0]) * N + trip[:, 1]) * N + trip[:, 2], return_index=True, return_inverse=True
        )
        lam = np.array([polys[p][1][i, j] for p, i, j in zip(jp[jfirst], ji[jfirst], jj[jfirst])])
        lam = lam.reshape(-1, 3)
        ru, t3 = r[jfirst], trip[jfirst]
        X = U0[Tm[ru]]
        ar = np.arange(len(ru))
        # barycentric steps of (s, t) for the finite-difference Jacobian
        dlam = JUNCTION_FD_STEP * np.array([[-1.0, 1.0, 0.0], [-1.0, 0.0, 1.0]])

        ne, nj = len(s), len(ru)
        for _ in range(CROSSING_ITERATIONS):
            lam3 = np.stack([lam, lam + dlam[0], lam + dlam[1]])  # (3, m, 3)
            U = np.concatenate(
                [
                    (1.0 - s)[:, None] * U0[lo_u] + s[:, None] * U0[hi_u],
                    np.einsum("pms,msk->pmk", lam3, X).reshape(-1, 3),
                ]
            )
            kappa = self._evaluate(_unit(U))["kappa"]
            ke, kj = kappa[:ne], kappa[ne:].reshape(3, nj, N)
            xs[2], ys[2] = s, ke[np.arange(ne), ea] - ke[np.arange(ne), eb]
            s = _parabola_root(xs, ys, s)
            # gaps kappa_a - kappa_b, kappa_a - kappa_e at the point and the two steps
            res = kj[:, ar[:, None], t3[:, :1]] - kj[:, ar[:, None], t3[:, 1:]]  # (3, m, 2)
            J = np.stack([res[1] - res[0], res[2] - res[0]], axis=2) / JUNCTION_FD_STEP
            with np.errstate(invalid="ignore", divide="ignore"):
                det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
                ds = (-J[:, 1, 1] * res[0, :, 0] + J[:, 0, 1] * res[0, :, 1]) / det
                dt = (J[:, 1, 0] * res[0, :, 0] - J[:, 0, 0] * res[0, :, 1]) / det
            ok = np.isfinite(ds) & np.isfinite(dt)  # (degenerate junction: keep it)
            lam = lam + np.where(ok[:, None], np.column_stack([-ds - dt, ds, dt]), 0.0)
            lam = np.maximum(lam, 0.0)
            lam /= lam.sum(axis=1, keepdims=True)

        # --- write back into every piece that has the point
        s, lam = s[einv], lam[jinv]
        lo_first = va == lo
        for q in range(len(polys)):
            sel = ep == q
            new = np.zeros((np.count_nonzero(sel), 3))
            rr = np.arange(len(new))
            new[rr, ka[sel]] = np.where(lo_first[sel], 1.0 - s[sel], s[sel])
            new[rr, kb[sel]] = np.where(lo_first[sel], s[sel], 1.0 - s[sel])
            polys[q][1][ei[sel], ej[sel]] = new
            sel = jp == q
            polys[q][1][ji[sel], jj[sel]] = lam[sel]

    def _crease_midpoints(self, lam, rows, pair, Tm, kap):
        """Move the midpoints of the crease sides of quadratic pieces onto the crease.

        Parameters
        ----------
        lam : ndarray, shape (m, 3)
            Barycentric midpoints of pieces of the cut ``kappa_a = kappa_b``
            (their end points already on the true crease).
        rows : ndarray of int, shape (m,)
            Their triangles (rows of ``Tm``).
        pair : ndarray of int, shape (m,)
            ``a * N + b`` with ``a < b``.

        Returns
        -------
        ndarray, shape (m, 3)
            The points ``lambda + t v`` with ``kappa_a = kappa_b``, ``v`` the
            direction of steepest ascent of the linear model of the gap on the
            flat triangle (perpendicular to the linear crease), found by a
            Newton step with the linear slope and secant steps.  Computed once
            per (triangle, pair), so that the pieces of ``a`` and ``b`` share it.
        """
        N = kap.shape[1]
        U0 = icosphere(self.level)[0]
        key = rows * N * N + pair
        _, first, inv = np.unique(key, return_index=True, return_inverse=True)
        lam0, ru = lam[first], rows[first]
        a, b = pair[first] // N, pair[first] % N
        X = U0[Tm[ru]]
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
        at = lambda t: np.einsum("ms,msk->mk", lam0 + t[:, None] * v, X)
        t_old, f_old = np.zeros(len(ru)), self._gap(at(np.zeros(len(ru))), a, b)
        t = -f_old / slope
        for _ in range(CREASE_ITERATIONS):
            f = self._gap(at(t), a, b)
            with np.errstate(invalid="ignore", divide="ignore"):
                step = np.where(f != f_old, f * (t - t_old) / (f - f_old), 0.0)
            t_old, f_old, t = t, f, t - np.nan_to_num(step)
        out = lam0 + t[:, None] * v
        out = np.maximum(out, 0.0)
        return (out / out.sum(axis=1, keepdims=True))[inv]

    # ------------------------------------------------------------------
    @property
    def owners_present(self):
        """Sorted indices of the pursuers owning part of the boundary, shape (k,)."""
        if not self.bounded:
            return np.arange(0, dtype=int)
        return np.unique(self._mesh["owner"])

    def _require_bounded(self, what):
        if not self.bounded:
            raise UnboundedCellError(
                f"the safe-reachable cell is unbounded (the ellipsoid is not inside the "
                f"interior of the pursuers' convex hull, margin {self.margin:.3g}): "
                f"{what} is undefined"
            )

    def _quadrature(self, sel):
        """Quadrature data of the selected elements and their owners' positions.

        Returns ``x, a, n, J`` (m, Q, 3) (see :func:`_element_quadrature`)
        and ``p`` (m, 1, 3), the owning pursuer of each element.
        """
        m = self._mesh
        return (m["x"][sel], m["a"][sel], m["n"][sel], m["J"][sel], self._P[m["owner"][sel]][:, None, :])

    def _triangle_terms(self, sel, method):
        """Per-element flux integrands of the owning pursuer, eigenframe.

        The integrands are evaluated at the quadrature points of each element
        and summed against the weighted area vectors ``J = w nu dS``.

        Returns
        -------
        F : ndarray, shape (m, 3)
            Each element's contribution to ``dV/dp_owner``.
        A : ndarray, shape (m, 3)
            Its area vector ``int nu dS``.
        """
        x, a, n, J, p = self._quadrature(sel)
        if method == "explicit":
            den = np.sum((p - a) * n, axis=2)  # (p - a)^T n > 0
            F = np.sum((p - x) * (np.sum(n * J, axis=2) / den)[:, :, None], axis=1)
        elif method == "implicit":
            wv = _unit(x - p)
            dS = np.linalg.norm(J, axis=2)
            F = -np.sum(wv * (dS / np.linalg.norm(n - wv, axis=2))[:, :, None], axis=1)
        else:
            raise ValueError(f"method must be 'explicit' or 'implicit', got {method!r}")
        return F, np.sum(J, axis=1)

    def flux(self, method="explicit"):
        """Volume flux ``dV/dp_i`` of every pursuer.

        Parameters
        ----------
        method : {"explicit", "implicit"}
            Paper Prop. 1 (boundary Jacobian) or Prop. 2 (implicit boundary).

        Returns
        -------
        ndarray, shape (N, 3)
            Row ``i`` is zero when pursuer ``i`` owns no boundary.
        """
        self._require_bounded("the flux")
        if method not in self._flux_cache:
            F, _ = self._triangle_terms(slice(None), method)
            own = self._mesh["owner"]
            N = len(self._P)
            out = np.column_stack([np.bincount(own, F[:, k], minlength=N) for k in range(3)])
            self._flux_cache[method] = out @ self._V.T
        return self._flux_cache[method].copy()

    def flux_pursuer(self, i, method="explicit"):
        """``dV/dp_i`` from pursuer ``i``'s own boundary piece only, shape (3,)."""
        self._require_bounded("the flux")
        i = int(i)
        if not 0 <= i < len(self._P):
            raise IndexError(f"pursuer index {i} out of range for {len(self._P)} pursuers")
        F, _ = self._triangle_terms(self._mesh["owner"] == i, method)
        return np.sum(F, axis=0) @ self._V.T

    def flux_center(self, method="explicit"):
        """``dV/dmu``, shape (3,).

        ``"explicit"``: ``int (I - n (dr/dp)^T)^T nu dS = oint nu dS - sum_i
        dV/dp_i``; ``"implicit"``: ``int n / |n - w| dS``.  Both equal
        ``-sum_i dV/dp_i`` (Lemma 1) up to the mesh error.
        """
        self._require_bounded("the flux")
        if method == "explicit":
            F, A = self._triangle_terms(slice(None), method)
            return (np.sum(A, axis=0) - np.sum(F, axis=0)) @ self._V.T
        if method == "implicit":
            x, a, n, J, p = self._quadrature(slice(None))
            wv = _unit(x - p)
            dS = np.linalg.norm(J, axis=2)
            G = np.sum(n * (dS / np.linalg.norm(n - wv, axis=2))[:, :, None], axis=(0, 1))
            return G @ self._V.T
        raise ValueError(f"method must be 'explicit' or 'implicit', got {method!r}")

    # ------------------------------------------------------------------
    def boundary(self, n=500):
        """``n`` points of the cell boundary and their owners.

        The parameters are a golden-angle spiral on the unit sphere mapped
        through the normal bundle (module notes), so the points are spread
        over the whole surface but not uniformly in area.

        Returns
        -------
        points : ndarray, shape (n, 3)
        owner : ndarray of int, shape (n,)
        """
        self._require_bounded("the boundary")
        ev = self._evaluate(_fibonacci_sphere(int(n)))
        return self.center + ev["q"] @ self._V.T, ev["owner"]

    def mesh(self):
        """Triangulated outer boundary surface, for plotting.

        Returns
        -------
        vertices : ndarray, shape (V, 3)
        triangles : ndarray of int, shape (T, 3)
            Counter-clockwise seen from outside.
        owner : ndarray of int, shape (T,)
            The pursuer that owns each triangle.
        """
        self._require_bounded("the boundary mesh")
        m = self._mesh
        E = m["elems"]
        if E.shape[1] == 6:  # each quadratic triangle as four flat ones through its nodes
            E = np.concatenate([E[:, [0, 3, 5]], E[:, [1, 4, 3]], E[:, [2, 5, 4]], E[:, [3, 4, 5]]])
            owner = np.tile(m["owner"], 4)
        else:
            owner = m["owner"].copy()
        return self.center + m["q"] @ self._V.T, E, owner

    def __repr__(self):
        return (
            f"Cell3D(bounded={self.bounded}, volume={self.area:.6g}, "
            f"pursuers={len(self._P)}, level={self.level}, order={self.order})"
        )
