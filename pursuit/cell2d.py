"""The 2-D uncertainty-aware safe-reachable cell and its area flux.

The cell of an estimate ``E = E(mu, Sigma)`` against pursuers ``p_1..p_N`` is

.. math::  V_E = \\{q \\mid \\operatorname{dist}(q, E) \\le \\min_i |q - p_i|\\}.

Parametrisation
---------------
Every point outside ``E`` is ``q = a + r n`` with ``a`` the closest point of
``E`` and ``n`` the outward unit normal of ``E`` at ``a``; then
``dist(q, E) = r``.  Along that ray ``|q - p_i| = r`` at

.. math::  r_i = \\frac{|p_i - a|^2}{2 (p_i - a)^T n}
           \\quad\\Longleftrightarrow\\quad
           \\kappa_i := \\frac{1}{r_i} = \\frac{2 (p_i - a)^T n}{|p_i - a|^2},

valid where ``D_i = (p_i - a)^T n > 0``.  The cell boundary is
``r = 1 / max_i kappa_i`` and the pursuer attaining the maximum owns that
point.  Working with ``kappa`` keeps everything finite: the cell is bounded
exactly when ``max_i kappa_i > 0`` on the whole boundary of ``E``.

The boundary of ``E`` is traversed counter-clockwise by one periodic
parameter ``T``:

* full-rank or zero ``Sigma``: ``T = psi`` with normal angle ``phi(psi)``,
  ``tan(phi - theta0) = k tan(psi)``, ``k = (alpha/beta)^(1/4)`` for semi-axes
  ``alpha >= beta`` along the major axis at angle ``theta0`` (``k = 1`` for a
  circle or a point).  The substitution spreads nodes evenly between the
  flat sides of a thin ellipse, where the support point ``a`` moves fast, and
  its ends, where the normal turns fast.  ``a = mu + Sigma n / sqrt(n^T Sigma n)``
  and ``da/dphi = rho t`` with the radius of curvature
  ``rho = det(Sigma) / (n^T Sigma n)^(3/2)`` and tangent ``t = J n``.
* rank-1 ``Sigma = s s^T`` (a segment): four arcs, the two end caps
  (``a = mu +- s`` fixed, ``n`` turning by ``pi``) and the two flat sides
  (``n`` fixed, ``a`` sliding along the segment at unit speed).

Area (Green's theorem, ``' = d/dT``):
``A = 1/2 \\oint (q - mu) x q' dT``; equivalently
``A = area(E) + \\int (r\\, t^T a' + r^2/2\\, t^T n') dT``.

Area flux on the piece owned by pursuer ``i``:

* explicit (paper eq. 6): ``dA/dp_i = \\int (p_i - q)/D_i \\; (n x q') dT``,
  from ``dq/dp_i = n (dr_i/dp_i)^T``, ``dr_i/dp_i = (p_i - q)/D_i`` and
  ``n_cell ds = -J q' dT`` (outward for counter-clockwise traversal);
* implicit (paper eq. 8, ``f_i = dist(q,E) - |q - p_i|``):
  ``dA/dp_i = -\\int w/|n - w| ds``, ``w = (q - p_i)/|q - p_i|``.

Centre flux: ``dA/dmu = \\oint n_cell ds - \\sum_i dA/dp_i`` (explicit, from
``dq/dmu = I - dq/dp_i``) or ``\\sum_i \\int n/|n - w| ds`` (implicit); by
Lemma 1 both equal ``-\\sum_i dA/dp_i``.

Numerics: the boundedness certificate checks the finitely many parameters
where some ``D_i`` changes sign (closed form).  Ownership changes are
bracketed by a scan of ``SCAN_POINTS`` parameter values (evaluated in
the same pass as the certificate, with ``kappa'``), started from the root of
the cubic Hermite interpolant of the scan and refined by a vectorised,
bracket-safeguarded Newton iteration on ``kappa_a - kappa_b`` with analytic
derivatives, so every piece is exact up to round-off (a sliver owned by a
third pursuer at a root is detected and split off).  When the area or flux
is asked for first (the simulation's path), the one Newton step the Hermite
guess needs shares its evaluation with the quadrature nodes, which are then
corrected to first order in the step (see :meth:`Cell2D._fused_nodes`); so a
typical cell costs two boundary evaluations.  Each
piece is split into sub-intervals no longer than ``L / MIN_SUBINTERVALS``
and integrated by Gauss-Legendre with ``GAUSS_NODES`` nodes; sub-intervals
whose Legendre tail is large (sharp peaks of ``r`` in nearly unbounded
cells) are halved adaptively.  All plane vectors are complex numbers
internally, to keep the number of numpy calls per evaluation small.
"""

from __future__ import annotations

import bisect
import functools
import math
import warnings

import numpy as np

from setmem.ellipsoid import rank_tolerance

from .errors import UnboundedCellError

__all__ = ["Cell2D"]

#: Parameter values of the ownership scan (a piece shorter than the spacing,
#: ``L / SCAN_POINTS``, with the same owner on both sides could be missed).
SCAN_POINTS = 96
#: Gauss-Legendre nodes per sub-interval.
GAUSS_NODES = 8
#: Each piece is split so that no sub-interval is longer than L / MIN_SUBINTERVALS.
MIN_SUBINTERVALS = 12
#: Relative tolerance (times the configuration's length scale) of the
#: boundedness certificate: a pursuer bounds a ray when kappa > tol / scale.
BOUNDED_RTOL = 1e-12
#: Stop refining a breakpoint when its bracket is this small (parameter units).
ROOT_XTOL = 1e-14
#: A Newton step shorter than this ends the iteration (its error is ~ step^2).
ROOT_STEP_TOL = 1e-6
_ROOT_MAX_ITER = 60

#: Threshold on the (very conservative) Legendre-tail error estimate of a sub-interval,
#: relative to the area; observed errors are ~1e-10 at the default.
QUAD_RTOL = 1e-3
_MAX_REFINE = 30


@functools.lru_cache(maxsize=16)
def _legendre_tail(m):
    """Rows mapping values at ``m`` Gauss nodes to Legendre coefficients 0, m-2, m-1: (3, m)."""
    x, w = np.polynomial.legendre.leggauss(m)
    rows = []
    for k in (0, m - 2, m - 1):
        Pk = np.polynomial.legendre.Legendre.basis(k)(x)
        rows.append((2 * k + 1) / 2 * w * Pk)
    return np.array(rows)


@functools.lru_cache(maxsize=16)
def _unit_grid(m):
    """``m`` evenly spaced points ``j / m`` of [0, 1) (read-only; a constant of ``m``)."""
    x = np.arange(m) / m
    x.flags.writeable = False
    return x


@functools.lru_cache(maxsize=16)
def _gauss01(m):
    """Gauss-Legendre nodes and weights of order ``m`` mapped to [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (x + 1.0), 0.5 * w


#: Signs of the two roots ``2 phi = gamma +- beta`` of a validity endpoint equation.
_PLUS_MINUS = np.array([1.0, -1.0])


def _cross(u, v):
    """z-component of the 2-D cross product, row-wise."""
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


def _rot(u):
    """Rotate rows by +90 degrees: (x, y) -> (-y, x)."""
    return np.stack([-u[..., 1], u[..., 0]], axis=-1)


class Cell2D:
    """Uncertainty-aware safe-reachable cell of an ellipse against point pursuers.

    Parameters
    ----------
    center : ndarray, shape (2,)
        Centre ``mu`` of the estimate.
    shape : ndarray, shape (2, 2)
        Symmetric positive semidefinite shape ``Sigma`` (rank 0, 1 or 2).
    pursuers : ndarray, shape (N, 2)
        Pursuer positions, all strictly outside the estimate and pairwise
        distinct.  The inputs are trusted: validation is done once by
        :class:`pursuit.SafeReachableSet`.
    gauss_nodes, subintervals, scan_points : int, optional
        Resolution: Gauss-Legendre nodes per sub-interval, the minimum
        number of sub-intervals per period, and the ownership scan size
        (defaults ``GAUSS_NODES``, ``MIN_SUBINTERVALS``, ``SCAN_POINTS``).

    Attributes
    ----------
    bounded : bool
        Exact certificate (up to ``BOUNDED_RTOL``) that every normal ray of
        ``E`` is bounded by some pursuer.
    """

    dim = 2

    def __init__(
        self,
        center,
        shape,
        pursuers,
        gauss_nodes=GAUSS_NODES,
        subintervals=MIN_SUBINTERVALS,
        scan_points=SCAN_POINTS,
    ):
        self._gauss = int(gauss_nodes)
        self._subintervals = int(subintervals)
        self._scan_points = int(scan_points)
        self.center = np.asarray(center, dtype=float)
        self.shape = np.asarray(shape, dtype=float)
        self.pursuers = np.asarray(pursuers, dtype=float)
        self._mu_c = complex(self.center[0], self.center[1])
        self._P_c = self.pursuers[:, 0] + 1j * self.pursuers[:, 1]
        self._dP_c = self._P_c - self._mu_c
        self._setup_boundary()
        self._scale = float(np.abs(self._dP_c).max()) + self._size
        self.bounded = self._certify_bounded()
        self._pieces = None
        self._nodes = None
        self._fluxes = {}

    # ------------------------------------------------------------------
    # the boundary of E as periodic counter-clockwise arcs
    def _setup_boundary(self):
        # closed-form eigen-decomposition of the symmetric 2x2 shape
        (sxx, sxy), (_, syy) = self.shape.tolist()
        self._sig = (sxx, sxy, syy)
        mid = 0.5 * (sxx + syy)
        rad = math.hypot(0.5 * (sxx - syy), sxy)
        wmax = max(mid + rad, 0.0)
        wmin = mid - rad
        wmin = 0.0 if wmin <= rank_tolerance(wmax, 2) else wmin  # setmem's round-off zero
        w = (wmin, wmax)
        self._lam = (wmax, wmin)
        self._size = math.sqrt(wmax)
        self._theta0 = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
        self._rot0 = complex(math.cos(self._theta0), math.sin(self._theta0))
        major = np.array([self._rot0.real, self._rot0.imag])
        self._det = float(w[0] * w[1])
        if w[0] > 0.0 or wmax == 0.0:
            # full rank (smooth ellipse) or a point: one smooth arc
            self._rank1 = False
            self._k = (w[1] / w[0]) ** 0.25 if w[0] > 0.0 else 1.0
            self._period = 2.0 * math.pi
            self._junctions = np.array([0.0])
            self._area_E = math.pi * math.sqrt(self._det)
        else:
            # rank 1: a segment mu +- s, s = sqrt(w_max) v
            self._rank1 = True
            self._v = major.copy()
            self._v_c = complex(major[0], major[1])
            self._half = math.sqrt(wmax)
            L = self._half
            self._period = 2.0 * math.pi + 4.0 * L
            # arcs: cap(+s) [0, pi), flat(n0) [pi, pi+2L), cap(-s) [pi+2L, 2pi+2L), flat(-n0)
            self._junctions = np.array([0.0, math.pi, math.pi + 2 * L, 2 * math.pi + 2 * L])
            self._area_E = 0.0

    def _frames(self, T):
        """Support point, normal and their T-derivatives at parameters ``T`` (m,).

        Returns complex arrays ``a, da, n, dn`` of shape (m,): a plane vector
        ``(x, y)`` is stored as ``x + iy`` (fewer array operations in the hot
        loop: ``u^T v = Re(u conj(v))``, ``u x v = Im(conj(u) v)``, rotation
        by +90 degrees is multiplication by ``i``).
        """
        mu = self._mu_c
        if not self._rank1:
            # one smooth 2 pi-periodic arc: no reduction of T needed
            if self._size == 0.0:
                e = np.exp(1j * T)
                return np.full(T.shape, mu), np.zeros(T.shape, complex), e, 1j * e
            # in the eigenframe (major axis first): n ∝ (cos psi, k sin psi)
            c = np.cos(T)
            ks = self._k * np.sin(T)
            c2, ks2 = c * c, ks * ks
            den = c2 + ks2
            rot0 = self._rot0
            n = (rot0 * c + (1j * rot0) * ks) * den**-0.5
            dn = n * ((1j * self._k) / den)  # dphi/dpsi = k / den, dn/dphi = i n
            l1, l2 = self._lam
            # Sigma n / sqrt(n^T Sigma n) in the eigenframe, then rotated back
            sig_den = l1 * c2 + l2 * ks2  # = den * n^T Sigma n
            a = ((rot0 * l1) * c + (1j * rot0 * l2) * ks) * sig_den**-0.5 + mu
            # da/dpsi = rho dn/dpsi with rho = det / (n^T Sigma n)^(3/2)
            da = dn * (self._det * (den / sig_den) ** 1.5)
            return a, da, n, dn
        T = np.mod(T, self._period)
        # rank 1
        v = self._v_c
        L = self._half
        n0 = 1j * v
        m = T.shape[0]
        a = np.empty(m, complex)
        da = np.zeros(m, complex)
        n = np.empty(m, complex)
        dn = np.zeros(m, complex)
        j1, j2, j3 = self._junctions[1:]
        cap1 = T < j1
        flat1 = (T >= j1) & (T < j2)
        cap2 = (T >= j2) & (T < j3)
        flat2 = T >= j3
        for mask, end, start in ((cap1, 1.0, 0.0), (cap2, -1.0, j2)):
            # cap(+s) starts at normal -n0, cap(-s) at +n0; both turn by pi
            nm = (-n0 * end) * np.exp(1j * (T[mask] - start))
            n[mask] = nm
            dn[mask] = 1j * nm
            a[mask] = mu + end * L * v
        a[flat1] = mu + (L - (T[flat1] - j1)) * v
        da[flat1] = -v
        n[flat1] = n0
        a[flat2] = mu + ((T[flat2] - j3) - L) * v
        da[flat2] = v
        n[flat2] = -n0
        return a, da, n, dn

    def _kappa(self, T, deriv=False):
        """``kappa_i = 2 D_i / |p_i - a|^2`` of every pursuer at ``T`` (m,): (m, N).

        With ``deriv`` also ``dkappa_i/dT`` (m, N), from ``D' = (p - a)^T n'``
        and ``|p - a|^2' = -2 (p - a)^T a'`` (one frame evaluation for both).
        """
        return self._kappa_of_frames(*self._frames(T), deriv=deriv)

    def _kappa_of_frames(self, a, da, n, dn, deriv=False):
        """:meth:`_kappa` from already evaluated frames (m,)."""
        d = self._P_c[None, :] - a[:, None]  # p_i - a, (m, N)
        dc = np.conj(d)
        N2 = (dc * d).real
        kap = 2.0 * (dc * n[:, None]).real / N2
        if not deriv:
            return kap
        # kappa' = (2 D' - kappa |d|^2') / |d|^2
        dkap = (2.0 * (dc * dn[:, None]).real + 2.0 * kap * (dc * da[:, None]).real) / N2
        return kap, dkap

    def _kappa_diff(self, T, ia, ib):
        """``f = kappa_ia - kappa_ib`` and ``df/dT`` at ``T`` (m,)."""
        K, dK = self._kappa(T, deriv=True)
        idx = np.arange(K.shape[0])
        return K[idx, ia] - K[idx, ib], dK[idx, ia] - dK[idx, ib]

    # ------------------------------------------------------------------
    # boundedness certificate
    def _validity_endpoints(self):
        """Parameters where some ``D_i`` changes sign, and the pursuer ``i``.

        Full rank / point: ``D_i = (p_i - mu)^T n - sqrt(n^T Sigma n) = 0``
        implies ``n^T (d d^T - Sigma) n = 0``, ``d = p_i - mu``, a quadratic
        form on the circle, ``A + B cos 2phi + C sin 2phi = 0``, solved in
        closed form; spurious roots (``d^T n < 0``) only add test points.
        Rank 1 caps: ``D_i = (p_i - a)^T n`` vanishes at ``n ⟂ p_i - a``.
        """
        P = self.pursuers
        mu = self.center
        if not self._rank1:
            dc = self._dP_c  # p_i - mu as complex numbers
            sxx, sxy, syy = self._sig
            # A + B cos 2phi + C sin 2phi = A + Re(conj(Z) e^{2 i phi}), Z = B + iC
            Z = 0.5 * (dc * dc - complex(sxx - syy, 2.0 * sxy))
            A = 0.5 * ((dc * dc.conj()).real - (sxx + syy))
            gam = np.arctan2(Z.imag, Z.real)
            beta = np.arccos(np.clip(-A / np.maximum(np.abs(Z), 1e-300), -1.0, 1.0))
            # roots 2 phi = gam +- beta (mod 2 pi); x = phi - theta0 in the eigenframe
            x = 0.5 * (gam[:, None] + beta[:, None] * _PLUS_MINUS) - self._theta0
            # psi from phi: tan(psi) = tan(phi - theta0) / k, same quadrant (k > 0);
            # the roots phi + pi give psi + pi
            psi = np.arctan2(np.sin(x) * (1.0 / self._k), np.cos(x)).ravel()
            owner = np.arange(P.shape[0]).repeat(2)
            return np.concatenate([psi, psi + math.pi]), np.concatenate([owner, owner])
        v, L = self._v, self._half
        phiv = math.atan2(v[1], v[0])
        Ts, owners = [], []
        for end, start in ((1.0, 0.0), (-1.0, math.pi + 2 * L)):
            phi0 = phiv - math.pi / 2 + (math.pi if end < 0 else 0.0)
            e = P - (mu + end * L * v)
            ang = np.arctan2(e[:, 1], e[:, 0])
            for sgn in (1.0, -1.0):
                rel = np.mod(ang + sgn * math.pi / 2 - phi0, 2 * math.pi)
                inside = rel <= math.pi
                Ts.append(start + rel[inside])
                owners.append(np.nonzero(inside)[0])
        return np.concatenate(Ts), np.concatenate(owners)

    def _certify_bounded(self):
        """Bounded iff at every sign change of some ``D_i`` another pursuer bounds the ray.

        The set of unbounded rays is closed; if it is not empty, one of its
        boundary points is an endpoint of some validity interval (or the
        whole boundary of E is uncovered, caught at the junctions), so
        checking those finitely many points is an exact certificate.  The
        ownership scan is evaluated in the same pass (one vectorised call).
        """
        Tv, own = self._validity_endpoints()
        self._scan_T = _unit_grid(self._scan_points) * self._period
        T = np.concatenate([Tv, self._junctions, self._scan_T])
        # the scan's derivatives give the breakpoints' Hermite starting guesses
        K, dK = self._kappa(T, deriv=True)
        self._scan_K = K[-self._scan_points :]
        self._scan_dK = dK[-self._scan_points :]
        nv = Tv.size
        K = K[: nv + self._junctions.size]
        K[np.arange(nv), own] = -np.inf  # a pursuer never bounds its own limiting ray
        return bool(K.max(axis=1).min() > BOUNDED_RTOL / self._scale)

    # ------------------------------------------------------------------
    # exact ownership pieces
    def _breakpoints(self, lo, hi, ia, ib, flo, fhi, x=None):
        """Roots of ``f = kappa_ia - kappa_ib`` bracketed in ``[lo, hi]``, shape (K,).

        ``flo``, ``fhi``: ``f`` at the bracket ends (opposite signs); ``x``:
        starting guesses inside the brackets (default: the secant root).
        Newton's method with the analytic ``df/dT``, safeguarded by bisection
        (vectorised over all brackets).

        Returns
        -------
        root : ndarray, shape (K,)
        x_last, K_last : ndarray, shapes (K,) and (K, N)
            The last point evaluated (within ``ROOT_STEP_TOL`` of the root
            unless the bracket collapsed) and every pursuer's ``kappa`` there,
            for the sliver check without another evaluation.
        """
        with np.errstate(divide="ignore", invalid="ignore"):
            if x is None:
                x = lo - flo * (hi - lo) / (fhi - flo)
            x = np.where((x > lo) & (x < hi), x, 0.5 * (lo + hi))  # NaN fails the test
            pos = flo > 0.0
            idx = np.arange(x.size)
            for _ in range(_ROOT_MAX_ITER):
                K, dK = self._kappa(x, deriv=True)
                f = K[idx, ia] - K[idx, ib]
                # keep the sign change inside [lo, hi]
                same = (f > 0.0) == pos
                lo = np.where(same, x, lo)
                hi = np.where(same, hi, x)
                new = x - f / (dK[idx, ia] - dK[idx, ib])
                out = ~((new >= lo) & (new <= hi))
                new = np.where(out, 0.5 * (lo + hi), new)
                # quadratic convergence: after a Newton step of size h the error is ~h^2
                done = (np.abs(new - x) <= ROOT_STEP_TOL) & ~out | (hi - lo <= ROOT_XTOL) | (f == 0.0)
                if done.all():
                    return new, x, K
                x = new
        return x, x, self._kappa(x)

    @staticmethod
    def _hermite_guess(lo, hi, flo, fhi, dlo, dhi):
        """Root of the cubic Hermite interpolant of ``f`` on each bracket, shape (K,).

        ``f`` and ``f'`` are known at both ends from the scan, so the cubic
        locates a simple root to ``O(h^4)`` (``h`` the scan spacing) and one
        Newton step on the true ``f`` usually meets ``ROOT_STEP_TOL``.  Plain
        floats: there are only about as many brackets as pursuers, and the
        guess needs no accuracy guarantee (``_breakpoints`` is safeguarded).
        """
        out = []
        for a, b, y0, y1, g0, g1 in zip(
            lo.tolist(), hi.tolist(), flo.tolist(), fhi.tolist(), dlo.tolist(), dhi.tolist()
        ):
            h = b - a
            d0, d1 = g0 * h, g1 * h
            # H(s) = y0 + d0 s + c2 s^2 + c3 s^3 on s in [0, 1]
            c2 = 3.0 * (y1 - y0) - 2.0 * d0 - d1
            c3 = 2.0 * (y0 - y1) + d0 + d1
            s = y0 / (y0 - y1) if y0 != y1 else 0.5  # the secant root
            for _ in range(4):
                dH = (3.0 * c3 * s + 2.0 * c2) * s + d0
                if dH == 0.0:
                    break
                step = (((c3 * s + c2) * s + d0) * s + y0) / dH
                s -= step
                if not 0.0 < s < 1.0:
                    s = y0 / (y0 - y1) if y0 != y1 else 0.5
                    break
                if abs(step) <= 1e-12:
                    break
            out.append(a + s * h)
        return np.array(out)

    def _brackets(self):
        """Ownership changes of the scan and their Hermite starting guesses.

        Returns
        -------
        lo, hi, x0 : ndarray, shape (K,)
            Brackets ``[lo, hi]`` (neighbouring scan points, periodic) and
            the starting guesses inside them.
        oa, ob : ndarray of int, shape (K,)
            Owners at ``lo`` and at ``hi``.
        flo, fhi : ndarray, shape (K,)
            ``kappa_oa - kappa_ob`` at ``lo`` and ``hi`` (opposite signs).
        owner0 : int
            Owner of the first scan point (used when there is no bracket).
        """
        K, dK = self._scan_K, self._scan_dK
        owner = np.argmax(K, axis=1)
        nxt = np.concatenate([owner[1:], owner[:1]])  # periodic: the last point's successor is T = 0
        change = np.flatnonzero(owner != nxt)
        j = change + 1
        j[j == owner.size] = 0
        lo = self._scan_T[change]
        hi = lo + self._period / owner.size
        oa, ob = owner[change], owner[j]
        flo = K[change, oa] - K[change, ob]
        fhi = K[j, oa] - K[j, ob]
        x0 = self._hermite_guess(lo, hi, flo, fhi, dK[change, oa] - dK[change, ob], dK[j, oa] - dK[j, ob])
        return lo, hi, x0, oa, ob, flo, fhi, int(owner[0])

    def _assemble_pieces(self, roots, right, owner0):
        """Pieces ``(lo, hi, owner)`` from breakpoints ``roots`` and the owners right of them.

        The period is cut at the breakpoints and the arc junctions; a piece's
        owner is the right owner of the last breakpoint at or before its
        start (cyclically).  Plain Python: about as many breakpoints as pursuers.
        """
        per = self._period
        pairs = sorted(zip(np.mod(roots, per).tolist(), right.tolist()))
        if not pairs:  # one owner all round (possible only in exotic cases)
            pairs = [(0.0, owner0)]
        rts = [t for t, _ in pairs]
        cuts = sorted(set(rts).union(self._junctions.tolist()))
        ends = cuts[1:] + [cuts[0] + per]
        keep = [i for i in range(len(cuts)) if ends[i] > cuts[i]]
        return (
            np.array([cuts[i] for i in keep]),
            np.array([ends[i] for i in keep]),
            # bisect_right - 1 == -1 wraps to the last breakpoint
            np.array([pairs[bisect.bisect_right(rts, cuts[i]) - 1][1] for i in keep], dtype=int),
        )

    @staticmethod
    def _no_sliver(Kx, oa, ob):
        """True where no third pursuer beats both ``oa`` and ``ob`` in ``Kx`` (K, N), and the winner.

        ``Kx`` is evaluated near (within ``ROOT_STEP_TOL`` of) the root, so
        the better of ``oa`` and ``ob`` is the reference, not ``oa``.
        """
        best = np.argmax(Kx, axis=1)
        idx = np.arange(best.size)
        kab = np.maximum(Kx[idx, oa], Kx[idx, ob])
        return Kx[idx, best] <= kab + 1e-12 * np.abs(kab), best

    def _compute_pieces(self, brackets=None):
        """Pieces ``(lo, hi, owner)`` covering one period, split at arc junctions."""
        lo, hi, x0, oa, ob, flo, fhi, owner0 = self._brackets() if brackets is None else brackets
        roots, right = [np.empty(0)], [np.empty(0, dtype=int)]
        # refine; if a third pursuer beats both near a root it owns a sliver: split the bracket
        for _ in range(8):
            if lo.size == 0:
                break
            x, xs, Kx = self._breakpoints(lo, hi, oa, ob, flo, fhi, x0)
            x0 = None
            ok, best = self._no_sliver(Kx, oa, ob)
            if ok.all():
                roots.append(x)
                right.append(ob)
                break
            roots.append(x[ok])
            right.append(ob[ok])
            bad = ~ok
            c = best[bad]
            xs = xs[bad]
            # c beats both a and b at xs: brackets [lo, xs] for (a, c) and [xs, hi] for (c, b)
            lo, hi, oa, ob = (
                np.concatenate([lo[bad], xs]),
                np.concatenate([xs, hi[bad]]),
                np.concatenate([oa[bad], c]),
                np.concatenate([c, ob[bad]]),
            )
            Ke = self._kappa(np.concatenate([lo[: c.size], hi[c.size :]]))
            fx = Kx[bad, oa[: c.size]] - Kx[bad, c]  # < 0
            j = np.arange(c.size)
            flo = np.concatenate([Ke[j, oa[: c.size]] - Ke[j, c], Kx[bad, c] - Kx[bad, ob[c.size :]]])
            fhi = np.concatenate([fx, Ke[j + c.size, c] - Ke[j + c.size, ob[c.size :]]])
        self._pieces = self._assemble_pieces(np.concatenate(roots), np.concatenate(right), owner0)

    @property
    def pieces(self):
        """``(lo, hi, owner)`` arrays of the boundary pieces in parameter ``T``."""
        self._require_bounded()
        if self._pieces is None:
            self._compute_pieces()
        return self._pieces

    @property
    def owners_present(self):
        """Sorted indices of the pursuers that own a piece of the boundary, shape (k,)."""
        if not self.bounded:
            return np.arange(0, dtype=int)
        return np.unique(self.pieces[2])

    def _require_bounded(self):
        if not self.bounded:
            raise UnboundedCellError(
                "the safe-reachable set is unbounded (some normal ray of the estimate "
                "is bounded by no pursuer): area is infinite and the flux is undefined"
            )

    # ------------------------------------------------------------------
    # quadrature
    def _eval_nodes(self, sub_lo, width, sub_owner, extra_T=None, extra_owner=None):
        """Boundary geometry at the Gauss nodes of sub-intervals, flat arrays (S * G,).

        Also the Green integrand ``(q - mu) x q'`` (key ``green``), which both
        the area and the adaptive accuracy check use.  ``extra_T``,
        ``extra_owner`` (e,): further points evaluated in the same pass,
        appended after the Gauss nodes with zero weight.
        """
        x01, w01 = _gauss01(self._gauss)
        T = (sub_lo[:, None] + x01 * width[:, None]).ravel()
        W = (w01 * width[:, None]).ravel()
        owner = sub_owner.repeat(self._gauss)
        if extra_T is not None:
            T = np.concatenate([T, extra_T])
            W = np.concatenate([W, np.zeros(extra_T.size)])
            owner = np.concatenate([owner, extra_owner])
        a, da, n, dn = self._frames(T)
        p = self._P_c[owner]
        dc = np.conj(p - a)
        D = (dc * n).real
        r = (dc * (p - a)).real / (2.0 * D)
        # r = |d|^2 / (2 D), d = p - a: r' = (-d^T a' - r D') / D
        dr = -((dc * da).real + r * (dc * dn).real) / D
        q = a + r * n
        dq = da + dr * n + r * dn
        green = (np.conj(q - self._mu_c) * dq).imag
        return dict(T=T, W=W, owner=owner, a=a, da=da, n=n, dn=dn, p=p, D=D, r=r, q=q, dq=dq, green=green)

    def _split_pieces(self, pieces):
        """Split pieces into sub-intervals of at most ``period / subintervals``.

        Returns ``sub_lo``, ``width`` (float) and ``sub_owner`` (int) arrays (S,).
        Plain Python: a few pieces, a dozen or two sub-intervals.
        """
        lo, hi, own = pieces
        hmax = self._period / self._subintervals
        sub_lo, width, sub_owner = [], [], []
        for start, stop, o in zip(lo.tolist(), hi.tolist(), own.tolist()):
            m = max(math.ceil((stop - start) / hmax), 1)
            w = (stop - start) / m
            sub_lo += [start + j * w for j in range(m)]
            width += [w] * m
            sub_owner += [o] * m
        return np.array(sub_lo), np.array(width), np.array(sub_owner, dtype=int)

    def _fused_nodes(self):
        """Breakpoints and quadrature nodes from one evaluation (smooth arc only), or None.

        The quadrature nodes are laid out with the Hermite guesses ``x0`` as
        breakpoints, and the same evaluation also gives ``kappa`` at ``x0``,
        hence one Newton step ``delta``.  When every step meets
        ``ROOT_STEP_TOL`` (so ``x0 + delta`` is the root up to ``~delta^2``)
        and no third pursuer beats the pair at ``x0`` (the sliver check of
        :meth:`_compute_pieces`), the roots are ``x0 + delta`` and the
        quadrature is corrected to first order: the integral over
        ``[x0, x0 + delta]`` belongs to the left owner ``a``, not the right
        owner ``b``, which adds ``delta (g_a(x0) - g_b(x0))`` to any
        integrand ``g``, i.e. two extra nodes with weights ``+-delta``.  The
        remaining error is ``O(delta^2)``, as for the Newton root itself.
        Otherwise returns None and the caller refines the roots in full.
        Needs a smooth periodic arc (``T = 0`` is no kink): full-rank or
        zero ``Sigma``.

        Returns
        -------
        nodes : dict or None
            Node data of the Gauss nodes followed by the ``2K`` correction
            nodes (their weights set).
        n_gauss : int
            Number of Gauss nodes (the leading entries of ``nodes``).
        sub : tuple
            The sub-intervals ``(sub_lo, width, sub_owner)`` of the Gauss nodes.
        brackets : tuple
            The output of :meth:`_brackets` (for the fallback).
        """
        brackets = self._brackets()
        lo, hi, x0, oa, ob, _, _, owner0 = brackets
        if self._rank1 or lo.size == 0:
            return None, 0, None, brackets
        pieces0 = self._assemble_pieces(x0, ob, owner0)
        sub = self._split_pieces(pieces0)
        nd = self._eval_nodes(*sub, extra_T=np.concatenate([x0, x0]), extra_owner=np.concatenate([oa, ob]))
        nb = x0.size
        M = nd["T"].size - 2 * nb
        # kappa of every pursuer at x0, from the frames already evaluated
        Kx, dKx = self._kappa_of_frames(
            nd["a"][M : M + nb], nd["da"][M : M + nb], nd["n"][M : M + nb], nd["dn"][M : M + nb], deriv=True
        )
        idx = np.arange(nb)
        with np.errstate(divide="ignore", invalid="ignore"):
            delta = -(Kx[idx, oa] - Kx[idx, ob]) / (dKx[idx, oa] - dKx[idx, ob])
        x1 = x0 + delta
        ok = bool(
            (np.abs(delta) <= ROOT_STEP_TOL).all()  # False for NaN
            and ((x1 >= lo) & (x1 <= hi)).all()
            and self._no_sliver(Kx, oa, ob)[0].all()
        )
        if not ok:
            return None, 0, None, brackets
        pieces = self._assemble_pieces(x1, ob, owner0)
        # the same owners in the same order: x0 -> x1 moved no breakpoint past another
        if pieces[2].tolist() != pieces0[2].tolist():
            return None, 0, None, brackets
        self._pieces = pieces
        nd["W"][M : M + nb] = delta
        nd["W"][M + nb :] = -delta
        return nd, M, sub, brackets

    def _node_data(self):
        """Quadrature nodes and the boundary geometry there (cached), flat arrays (m,).

        Each piece is split into sub-intervals of at most ``period /
        subintervals``; a sub-interval whose Green integrand has Legendre
        tail coefficients above ``QUAD_RTOL`` (relative to the area) is
        halved, up to ``_MAX_REFINE`` times.  This resolves the sharp peaks
        of ``r`` in nearly unbounded cells without cost in the common case.
        """
        if self._nodes is not None:
            return self._nodes
        self._require_bounded()
        todo = None
        if self._pieces is None:
            todo, n_gauss, sub, brackets = self._fused_nodes()
            if todo is None:
                self._compute_pieces(brackets)
        if todo is None:
            sub = self._split_pieces(self._pieces)
            todo = self._eval_nodes(*sub)
            n_gauss = todo["T"].size
        sub_lo, width, sub_owner = sub
        G = self._gauss
        tail = _legendre_tail(G)
        done = []
        # (tail error of a sub-interval) > QUAD_RTOL * area * width / period
        thresh = QUAD_RTOL * abs(0.5 * np.dot(todo["W"], todo["green"])) / self._period
        for level in range(_MAX_REFINE + 1):
            f = todo["green"][:n_gauss].reshape(-1, G)
            # Legendre coefficients decay like c_k ~ c_0 rho^k and the Gauss rule
            # is exact to degree 2G - 1, so its error is ~ c_0 rho^(2G) ~ c_tail^2 / c_0
            # (times the width, which cancels against the threshold's)
            coef = np.abs(f @ tail.T)
            c_tail = np.maximum(coef[:, 1], coef[:, 2])
            c0 = np.maximum(np.maximum(coef[:, 0], np.abs(f).sum(axis=1) * (1.0 / G)), 1e-300)
            bad = c_tail * c_tail > thresh * c0
            if level == _MAX_REFINE or not bad.any():
                if bad.any():
                    warnings.warn(
                        f"2-D cell quadrature did not reach its accuracy after {_MAX_REFINE} halvings "
                        "(a nearly unbounded cell); area and flux may be inaccurate",
                        RuntimeWarning,
                        stacklevel=3,
                    )
                done.append(todo)
                break
            # keep the good sub-intervals (and any nodes after the Gauss nodes)
            keep = np.ones(todo["T"].size, dtype=bool)
            keep[:n_gauss] = np.repeat(~bad, G)
            done.append({key: val[keep] for key, val in todo.items()})
            half = 0.5 * width[bad]
            sub_lo = np.concatenate([sub_lo[bad], sub_lo[bad] + half])
            width = np.concatenate([half, half])
            sub_owner = np.concatenate([sub_owner[bad], sub_owner[bad]])
            todo = self._eval_nodes(sub_lo, width, sub_owner)
            n_gauss = todo["T"].size
        if len(done) == 1:
            self._nodes = done[0]
        else:
            self._nodes = {key: np.concatenate([blk[key] for blk in done]) for key in done[0]}
        return self._nodes

    @property
    def n_nodes(self):
        """Number of quadrature nodes (boundary evaluations) used."""
        return int(self._node_data()["T"].size) if self.bounded else 0

    @property
    def area(self):
        """Area by Green's theorem, ``1/2 \\oint (q - mu) x q' dT``; ``inf`` if unbounded."""
        if not self.bounded:
            return math.inf
        nd = self._node_data()
        return float(0.5 * np.dot(nd["W"], nd["green"]))

    @property
    def area_by_rays(self):
        """Area as ``area(E) + \\int (r t^T a' + r^2/2 t^T n') dT`` (sum of normal-ray strips)."""
        if not self.bounded:
            return math.inf
        nd = self._node_data()
        t = 1j * nd["n"]
        r = nd["r"]
        integrand = r * (nd["da"] * np.conj(t)).real + 0.5 * r * r * (nd["dn"] * np.conj(t)).real
        return float(self._area_E + np.dot(nd["W"], integrand))

    @property
    def perimeter(self):
        """Length of the cell boundary, ``\\oint |q'| dT``."""
        self._require_bounded()
        nd = self._node_data()
        return float(np.dot(nd["W"], np.abs(nd["dq"])))

    def _flux_integrands(self, method):
        """Per-node flux integrand of the owner times the weight, complex (m,)."""
        if method in self._fluxes:
            return self._fluxes[method]
        nd = self._node_data()
        W = nd["W"]
        if method == "explicit":
            # (p - q)/D * (n x q')
            val = (nd["p"] - nd["q"]) * (W * (np.conj(nd["n"]) * nd["dq"]).imag / nd["D"])
        elif method == "implicit":
            diff = nd["q"] - nd["p"]
            w = diff / np.abs(diff)
            val = w * (-W * np.abs(nd["dq"]) / np.abs(nd["n"] - w))
        else:
            raise ValueError(f"method must be 'explicit' or 'implicit', got {method!r}")
        self._fluxes[method] = val
        return val

    def flux(self, method="explicit"):
        """Area flux ``dA/dp_i`` of every pursuer, shape (N, 2) (zero for non-owners).

        Raises
        ------
        UnboundedCellError
            If the cell is unbounded.
        """
        self._require_bounded()
        val = self._flux_integrands(method)
        owner = self._node_data()["owner"]
        N = self.pursuers.shape[0]
        out = np.empty((N, 2))
        out[:, 0] = np.bincount(owner, val.real, minlength=N)
        out[:, 1] = np.bincount(owner, val.imag, minlength=N)
        return out

    def flux_pursuer(self, i, method="explicit"):
        """Flux ``dA/dp_i`` of one pursuer, shape (2,).

        Integrates over pursuer ``i``'s own pieces only: the integrand
        involves ``p_i`` and the estimate, and the piece ends involve only the
        neighbours that share an endpoint with it (the distributed policy).
        """
        self._require_bounded()
        val = self._flux_integrands(method)
        z = val[self._node_data()["owner"] == int(i)].sum()
        return np.array([z.real, z.imag])

    def flux_center(self, method="explicit"):
        """Centre flux ``dA/dmu``, shape (2,).

        ``explicit``: ``\\oint n_cell ds - \\sum_i dA/dp_i`` (the closed-curve
        term vanishes up to quadrature error); ``implicit``:
        ``\\sum_i \\int n/|n - w| ds``.
        """
        self._require_bounded()
        nd = self._node_data()
        if method == "explicit":
            ring = np.dot(nd["W"], -1j * nd["dq"])  # n_cell ds = -i dq
            z = ring - self._flux_integrands("explicit").sum()
        elif method == "implicit":
            diff = nd["q"] - nd["p"]
            w = diff / np.abs(diff)
            z = np.dot(nd["W"] * np.abs(nd["dq"]) / np.abs(nd["n"] - w), nd["n"])
        else:
            raise ValueError(f"method must be 'explicit' or 'implicit', got {method!r}")
        return np.array([z.real, z.imag])

    # ------------------------------------------------------------------
    def boundary(self, n=200):
        """``n`` boundary points, evenly spaced in the parameter, and their owners.

        Returns
        -------
        points : ndarray, shape (n, 2)
        owner : ndarray of int, shape (n,)
        """
        self._require_bounded()
        T = np.linspace(0.0, self._period, int(n), endpoint=False)
        return self._points_at(T)

    def _points_at(self, T):
        lo, hi, own = self.pieces
        Tm = np.mod(T - lo[0], self._period) + lo[0]
        k = np.clip(np.searchsorted(lo, Tm, side="right") - 1, 0, lo.size - 1)
        owner = own[k]
        return self._ray_points(Tm, owner), owner

    def _ray_points(self, T, owner):
        """``q = a + r_owner n`` at parameters ``T`` (m,), as an (m, 2) real array."""
        a, _, nrm, _ = self._frames(T)
        d = self._P_c[owner] - a
        q = a + (d.real**2 + d.imag**2) / (2.0 * (d * np.conj(nrm)).real) * nrm
        return np.column_stack([q.real, q.imag])

    def piece_points(self, n=200):
        """Boundary polylines per piece, for drawing: list of ``(owner, points (m, 2))``."""
        lo, hi, own = self.pieces
        out = []
        for start, stop, o in zip(lo, hi, own):
            m = max(int(n * (stop - start) / self._period) + 2, 2)
            T = np.linspace(start, stop, m)
            # the piece's own owner also at its ends (shared with the neighbours)
            out.append((int(o), self._ray_points(T, np.full(m, o))))
        return out
