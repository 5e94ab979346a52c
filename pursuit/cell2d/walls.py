"""The walls of a convex arena as owners of the cell boundary.

In an arena ``A = {q | G q <= h}`` (unit rows ``g_k``) the cell is
``V_E ∩ A``.  When ``E`` lies strictly inside ``A`` (its support
``g_k^T mu + sqrt(g_k^T Sigma g_k) < h_k`` for every wall) every point of the
cell outside ``E`` is still ``q = a + r n`` on a normal ray of ``E``
(:mod:`pursuit.cell2d.rays`), and wall ``k`` cuts that ray at

.. math::  r_k = \\frac{h_k - g_k^T a}{g_k^T n}
           \\quad\\Longleftrightarrow\\quad
           \\kappa_k := \\frac{1}{r_k} = \\frac{g_k^T n}{h_k - g_k^T a}
           \\qquad (s_k := h_k - g_k^T a > 0),

a ray ``g_k^T n <= 0`` never reaches it (``kappa_k <= 0``).  So a wall is one
more owner with inverse ray length ``kappa_k`` and the cell boundary is
``r = 1 / max(max_i kappa_i, max_k kappa_k)``, always bounded (the unit
normals of a bounded polytope leave no direction ``n`` with ``G n <= 0``).
``kappa_k' = (g_k^T n' s_k + g_k^T n \\, g_k^T a') / s_k^2``.

The complete ownership search (:mod:`pursuit.cell2d.search`) holds with
the walls as owners, because its three facts do:

1. *Unimodal.*  On ``g_k^T n > 0`` the hit point runs monotonically along the
   wall's line (normal rays do not cross outside E), where ``r = dist(q, E)``
   is convex with its minimum at the closest point of E to the line, whose
   normal is ``g_k``; so ``kappa_k`` rises to one maximum at
   ``n = g_k`` (:meth:`WalledRays.peak_parameters`) and falls.
2. *At most two crossings.*  Wall ``k`` and pursuer ``i`` tie where the line
   meets ``C_i``, the boundary of a convex set: at most twice.  Two walls tie
   where the ray passes through their lines' intersection: at most once.
3. The certificate itself only uses 1 and 2.

A wall piece is the straight segment between the hit points at its ends, so
its Green term ``1/2 (q_lo - mu) x (q_hi - mu)`` and its normal integral
``int n ds = -i (q_hi - q_lo)`` are exact (:mod:`pursuit.cell2d.walled`, which
also handles an estimate reaching through walls); the walls do not move and
carry no flux.  Owners ``0..N-1`` are the pursuers and
``N + k`` wall ``k`` here; :class:`pursuit.cell2d.Cell2D` reports wall
``k`` as owner ``-1 - k``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .boundary import EllipseBoundary, Frames, SegmentBoundary
from .ownership import BOUNDED_RTOL, POLE_STEP_MAX, Arcs, Scan, certificate_samples, quiet_ratio
from .quadrature import _gauss01
from .rays import Rays

__all__ = [
    "WalledRays",
    "checked_walls",
    "inside_margins",
    "normal_parameters",
    "wall_strip_area",
    "walled_certify",
    "walled_rays",
]


def normal_parameters(bnd: EllipseBoundary | SegmentBoundary, u: np.ndarray) -> np.ndarray:
    """Parameters ``T`` (K,) where the outward normal of E is the unit complex ``u`` (K,).

    Ellipse: ``tan(psi) = tan(phi - theta0) / k`` in the same quadrant
    (:mod:`pursuit.cell2d.boundary`); a point: ``T = phi``.  Segment: the cap
    ``+s`` on ``[0, pi)`` has ``n = -n0 e^{iT}``, the cap ``-s`` on
    ``[j2, j2 + pi)`` has ``n = n0 e^{i(T - j2)}`` (``n0 = i v``); ``u = +-n0``
    is a whole flat side, of which its midpoint is returned.
    """
    if isinstance(bnd, EllipseBoundary):
        if bnd.lam[0] == 0.0:
            return np.angle(u)
        x = np.angle(u) - bnd.theta0
        return np.arctan2(np.sin(x) / bnd.k, np.cos(x))
    n0 = 1j * bnd.v_c
    j1, j2, j3 = bnd.junctions[1:].tolist()
    t1 = np.mod(np.angle(u / -n0), 2.0 * math.pi)
    t2 = np.mod(np.angle(u / n0), 2.0 * math.pi)
    T = np.where(t1 < math.pi, t1, j2 + t2)
    T = np.where(np.abs(u - n0) <= 1e-15, 0.5 * (j1 + j2), T)
    return np.where(np.abs(u + n0) <= 1e-15, 0.5 * (j3 + bnd.period), T)


@dataclass(frozen=True, eq=False)
class WalledRays(Rays):
    """:class:`Rays` with the arena's walls as owners ``N..N+m-1`` (module doc).

    ``normals`` (m,) are the unit wall normals as complex numbers,
    ``heights`` (m,) the offsets ``h_k``; E must lie strictly inside (:func:`inside_margins`).
    """

    normals: np.ndarray
    heights: np.ndarray

    @property
    def n_pursuers(self) -> int:
        return int(self.pursuers.shape[0])

    @functools.cached_property
    def wall_scale(self) -> float:
        """Length scale of the configuration with the walls: pursuers, ``|h - g^T mu|`` and E's size."""
        gm = (np.conj(self.normals) * self.boundary.mu).real
        far = float(np.abs(self.heights - gm).max())
        if self.n_pursuers:
            far = max(far, float(np.abs(self.offsets).max()))
        return far + self.boundary.size

    def clearances(self, fr: Frames) -> np.ndarray:
        """``s_k = h_k - g_k^T a`` at the frames (M,): (M, m)."""
        return self.heights[None, :] - (np.conj(self.normals)[None, :] * fr.a[:, None]).real

    def _walls(self, fr: Frames, slope: bool) -> tuple[np.ndarray, np.ndarray | None]:
        gc = np.conj(self.normals)[None, :]
        s = self.clearances(fr)
        c = (gc * fr.n[:, None]).real
        kap = c / s
        if not slope:
            return kap, None
        dkap = ((gc * fr.dn[:, None]).real + kap * (gc * fr.da[:, None]).real) / s
        return kap, dkap

    def kappa_at(self, fr: Frames) -> np.ndarray:
        """``kappa`` of the pursuers then the walls at the frames (M,): (M, N + m)."""
        kw = self._walls(fr, False)[0]
        if not self.n_pursuers:
            return kw
        return np.concatenate([Rays.kappa_at(self, fr), kw], axis=1)

    def kappa_slope_at(self, fr: Frames) -> tuple[np.ndarray, np.ndarray]:
        """``kappa`` and ``kappa'`` of the pursuers then the walls: (M, N + m) each."""
        kw, dkw = self._walls(fr, True)
        assert dkw is not None
        if not self.n_pursuers:
            return kw, dkw
        kp, dkp = Rays.kappa_slope_at(self, fr)
        return np.concatenate([kp, kw], axis=1), np.concatenate([dkp, dkw], axis=1)

    def peak_parameters(self, owners: np.ndarray) -> np.ndarray:
        """``T*`` of the maxima of ``kappa`` of ``owners`` (K,): closest points / normal ``g_k``."""
        owners = np.asarray(owners, dtype=int)
        N = self.n_pursuers
        out = np.empty(owners.size)
        ip = owners < N
        if ip.any():
            out[ip] = Rays.peak_parameters(self, owners[ip])
        if (~ip).any():
            out[~ip] = normal_parameters(self.boundary, self.normals[owners[~ip] - N])
        return out

    @functools.cached_property
    def validity(self) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`validity_endpoints`, computed once."""
        return self.validity_endpoints()

    def validity_endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """Parameters where some ``D_i`` or ``g_k^T n`` changes sign (V,), and their owners (V,)."""
        # the pursuers as an (N, 2) real array: a view of the complex ones (the same numbers)
        P = np.ascontiguousarray(self.pursuers).view(float).reshape(-1, 2)
        Tp, op = (
            self.boundary.validity_endpoints(P, self.offsets)
            if self.n_pursuers
            else (np.empty(0), np.empty(0, dtype=int))
        )
        g = self.normals
        Tw = normal_parameters(self.boundary, np.concatenate([1j * g, -1j * g]))
        return np.concatenate([Tp, Tw]), np.concatenate([op, _wall_owners(g.size, self.n_pursuers)])

    def points_c(self, T: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """Boundary points ``a + r_owner n`` at ``T`` (M,), owners internal (M,), complex (M,)."""
        fr = self.boundary.frames(np.asarray(T, dtype=float))
        owner = np.asarray(owner, dtype=int)
        N = self.n_pursuers
        r = np.empty(owner.size)
        ip = owner < N
        if ip.any():
            d = self.pursuers[owner[ip]] - fr.a[ip]
            r[ip] = (d.real**2 + d.imag**2) / (2.0 * (d * np.conj(fr.n[ip])).real)
        if (~ip).any():
            g = self.normals[owner[~ip] - N]
            s = self.heights[owner[~ip] - N] - (np.conj(g) * fr.a[~ip]).real
            r[~ip] = s / (np.conj(g) * fr.n[~ip]).real
        return fr.a + r * fr.n

    def points(self, T: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """:meth:`points_c` as an (M, 2) real array."""
        q = self.points_c(T, owner)
        return np.column_stack([q.real, q.imag])


@functools.lru_cache(maxsize=64)
def _wall_owners(m: int, n_pursuers: int) -> np.ndarray:
    """The owners ``N..N+m-1`` of the walls' validity endpoints, twice (read-only)."""
    out = np.tile(np.arange(m) + n_pursuers, 2)
    out.flags.writeable = False
    return out


def walled_rays(rays: Rays, G: np.ndarray, h: np.ndarray) -> WalledRays:
    """The rays of ``rays`` with the walls ``G`` (m, 2) (unit rows), ``h`` (m,)."""
    return WalledRays(rays.boundary, rays.pursuers, G[:, 0] + 1j * G[:, 1], np.asarray(h, dtype=float))


def walled_certify(
    wr: WalledRays, scan_points: int
) -> tuple[bool, Scan, tuple[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The boundedness certificate, the scan and the samples of the search, with the walls as owners.

    As :func:`pursuit.cell2d.ownership.certify`: an owner never bounds its own
    limiting ray, and some other owner must have ``kappa > BOUNDED_RTOL / scale``
    at every validity endpoint and junction.  Also the pursuers' poles (their
    validity endpoints moved by one Newton step onto the zeros of ``kappa``) with
    their pursuers, as ``certify`` gives them, for the plane's quadrature when
    the walls own nothing.
    """
    bnd = wr.boundary
    Tv, own = wr.validity
    scan, (T, K, dK), Kc = certificate_samples(wr, Tv, own, scan_points)  # the plain scan, bit for bit
    rows = np.flatnonzero(own < wr.n_pursuers)  # the pursuers' endpoints come first
    op = own[rows]
    step = quiet_ratio(K[rows, op], dK[rows, op])
    poles = np.where(np.abs(step) <= POLE_STEP_MAX * bnd.period, Tv[rows] - step, Tv[rows])  # NaN fails
    return bool(Kc.max(axis=1).min() > BOUNDED_RTOL / wr.wall_scale), scan, (T, K, dK), (poles, op)


def checked_walls(walls: object) -> tuple[np.ndarray, np.ndarray]:
    """``walls = (G, h)`` as float arrays with unit rows; else a clear error."""
    try:
        G, h = (np.array(x, dtype=float) for x in walls)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        raise ValueError("walls must be a pair (G, h) of arrays of shapes (m, 2) and (m,)") from None
    if G.ndim != 2 or G.shape[1] != 2 or h.shape != (G.shape[0],) or G.shape[0] < 3:
        raise ValueError(f"walls must be (G, h) of shapes (m, 2), (m,), m >= 3; got {G.shape} and {h.shape}")
    if not (np.isfinite(G).all() and np.isfinite(h).all()):
        raise ValueError("walls must be finite (no NaN or inf)")
    norms = np.linalg.norm(G, axis=1)
    if not (norms > 0.0).all():
        raise ValueError("a wall normal is zero")
    return G / norms[:, None], h / norms


def inside_margins(G: np.ndarray, h: np.ndarray, mu: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """``h_k - g_k^T mu - sqrt(g_k^T Sigma g_k)`` (m,): all > 0 iff E is strictly inside the walls."""
    support = np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", G, shape, G), 0.0))
    return h - G @ mu - support


def wall_strip_area(wr: WalledRays, arcs: Arcs, gauss: int, subintervals: int) -> float:
    """``int (r t^T a' + r^2/2 t^T n') dT`` over the wall arcs (internal owners), by Gauss-Legendre.

    The normal-ray strips of the wall pieces: with
    :func:`pursuit.cell2d.integrands.ray_strip_area` on the pursuers' pieces an
    area computed independently of Green's theorem and of the segments' exact terms.
    The integrand is smooth on a wall arc (``s_k > 0``, ``g_k^T n > 0``).
    """
    w = arcs.owner >= wr.n_pursuers
    if not w.any():
        return 0.0
    x01, w01 = _gauss01(2 * gauss)
    m = 4 * subintervals
    lo, width, own = arcs.lo[w], arcs.hi[w] - arcs.lo[w], arcs.owner[w]
    cuts = lo[:, None] + width[:, None] * (np.arange(m) / m)
    T = (cuts[:, :, None] + (width[:, None, None] / m) * x01).ravel()
    W = ((width[:, None, None] / m) * w01 * np.ones((1, m, 1))).ravel()
    owner = np.repeat(own, m * x01.size)
    fr = wr.boundary.frames(T)
    r = np.abs(wr.points_c(T, owner) - fr.a)
    t = 1j * fr.n
    f = r * (fr.da * np.conj(t)).real + 0.5 * r * r * (fr.dn * np.conj(t)).real
    return float(np.dot(W, f))
