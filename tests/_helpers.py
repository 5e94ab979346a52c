"""Shared helpers of the test suite: random shapes and exact-set samplers.

Nothing here calls setmem's outer approximations: the exact sets are sampled
from their definitions only.

Every test ellipsoid is built from an explicit factor ``L`` whose entries lie
on the dyadic grid ``2^-24 Z`` with ``|L_ij| <= 1`` (then scaled by a power of
two).  Then ``Q = L L^T`` is computed *exactly* in floating point, so points
``c + L u`` are on the exact set up to a few ulps of ``|L u|`` -- also for
thin shapes (axis ratio 1e-4), where any re-factorisation of ``Q`` (eigh or
Cholesky) would put the points off the boundary by ``eps * cond(Q) ~ 1e-8``,
far above the 1e-9 containment tolerance.

Exact sets are described in a *lifted* form: a variable ``z`` (the stacked
unit-ball coordinates ``u_i`` of the ellipsoids involved), the constraints
``|H_j z + h_j| <= 1`` (the unit balls themselves plus, for intersections and
measurements, the pulled-back other sets) and an affine output map
``x = o + M z``.  The exact set is the image of the feasible ``z``.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from setmem import Ellipsoid

#: grid of the dyadic factors (see module docstring)
GRID_BITS = 24
#: allowance of the lifted feasibility test (round-off of |u|^2 on the unit sphere)
FEASIBLE_ULPS = 1e-15


# ----------------------------------------------------------------------------
# random shapes
def random_rotation(d, rng):
    A = rng.standard_normal((d, d))
    R, Rr = np.linalg.qr(A)
    return R * np.sign(np.diag(Rr))


def dyadic(a, bits=GRID_BITS):
    s = 2.0**-bits
    return np.round(np.asarray(a, dtype=float) / s) * s


def dyadic_factor(d, axes, rng):
    """Factor ``L`` (d x d) on the dyadic grid with semi-axes ~ ``axes`` (columns may be 0)."""
    axes = np.asarray(axes, dtype=float)
    L = random_rotation(d, rng) * (axes / np.max(axes)) if np.max(axes) > 0 else np.zeros((d, d))
    L = dyadic(L)
    return L


def scaled(L, log2_scale):
    """``L * 2^k`` (exact)."""
    return L * 2.0 ** int(log2_scale)


def make_ellipsoid(c, L):
    """The ellipsoid ``c + L B`` with exact shape ``L L^T``."""
    return Ellipsoid(c, L @ L.T)


def random_center(d, rng, spread=2.0):
    return dyadic(spread * rng.standard_normal(d))


def axes_for(kind, d, rng):
    """Semi-axis pattern (unnormalised) for a shape kind."""
    if kind == "generic":
        return 10 ** rng.uniform(-1.0, 0.0, d)
    if kind == "round":
        return np.ones(d)
    if kind == "thin":  # axis ratio 1e-3 .. 1e-4
        a = 10 ** rng.uniform(-0.5, 0.0, d)
        a[0] = 10 ** rng.uniform(-4.0, -3.0)
        return a
    if kind == "needle":  # 3-D: two thin axes
        a = 10 ** rng.uniform(-4.0, -3.0, d)
        a[-1] = 1.0
        return a
    if kind == "near_degenerate":  # axis ratio 1e-5 .. 1e-6
        a = 10 ** rng.uniform(-0.5, 0.0, d)
        a[0] = 10 ** rng.uniform(-6.0, -5.0)
        return a
    if kind == "point":
        return np.zeros(d)
    if kind == "segment":
        a = np.zeros(d)
        a[-1] = 1.0
        return a
    if kind == "disc":  # rank d-1 (a flat ellipse in 3-D)
        a = 10 ** rng.uniform(-1.0, 0.0, d)
        a[0] = 0.0
        return a
    raise ValueError(kind)


def random_factor(kind, d, rng, log2_scale=0):
    return scaled(dyadic_factor(d, axes_for(kind, d, rng), rng), log2_scale)


# ----------------------------------------------------------------------------
# unit ball / sphere
def unit_sphere(n, d, rng):
    g = rng.standard_normal((n, d))
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def unit_ball(n, d, rng):
    return unit_sphere(n, d, rng) * rng.random((n, 1)) ** (1.0 / d)


# ----------------------------------------------------------------------------
# lifted exact sets
class LiftedSet:
    """``{o + M z | |H_j z + h_j| <= 1 for all j}`` (see module docstring).

    Parameters
    ----------
    blocks : list of int
        Sizes of the unit-ball blocks of ``z`` (each block is a ball constraint).
    o, M : output map.
    extra : list of (H, h)
        Extra constraints ``|H z + h| <= 1``.
    tight_output : list of int
        Indices (into the full constraint list: balls first, then extras) of
        the constraints whose tightness puts the image on the boundary of the
        exact set (used only for documentation/diagnostics).
    """

    def __init__(self, blocks, o, M, extra=()):
        self.blocks = list(blocks)
        self.m = int(sum(self.blocks))
        self.o = np.asarray(o, dtype=float)
        self.M = np.asarray(M, dtype=float)
        cons = []
        start = 0
        for b in self.blocks:
            H = np.zeros((b, self.m))
            H[:, start : start + b] = np.eye(b)
            cons.append((H, np.zeros(b)))
            start += b
        cons.extend((np.asarray(H, float), np.asarray(h, float)) for H, h in extra)
        self.cons = cons

    # -- membership in z-space -------------------------------------------------
    def slack(self, Z):
        """``max_j |H_j z + h_j|^2 - 1`` per row."""
        vals = [np.sum((Z @ H.T + h) ** 2, axis=1) for H, h in self.cons]
        return np.max(np.stack(vals, axis=1), axis=1) - 1.0

    def feasible(self, Z):
        # a few ulps: points on a unit sphere computed as g/|g| have |u|^2 = 1 +- 2e-16
        return self.slack(Z) <= FEASIBLE_ULPS

    def image(self, Z):
        return self.o + Z @ self.M.T

    # -- samplers ------------------------------------------------------------
    def sample_product(self, n, rng):
        parts = [unit_ball(n, b, rng) for b in self.blocks]
        return np.hstack(parts)

    def interior(self, n, rng):
        Z = self.sample_product(n, rng)
        return Z[self.feasible(Z)]

    def _exit(self, Z0, V):
        """Exit parameter along ``z0 + t v`` and the index of the tight constraint."""
        ts = []
        for H, h in self.cons:
            a = Z0 @ H.T + h
            b = V @ H.T
            bb = np.sum(b * b, axis=1)
            ab = np.sum(a * b, axis=1)
            slack = np.maximum(1.0 - np.sum(a * a, axis=1), 0.0)
            disc = np.sqrt(ab * ab + bb * slack)
            with np.errstate(divide="ignore", invalid="ignore"):
                t_pos = np.where(ab > 0, slack / (ab + disc), (disc - ab) / bb)
            t = np.where(bb > 0, t_pos, np.inf)
            ts.append(t)
        T = np.stack(ts, axis=1)
        j = np.argmin(T, axis=1)
        return T[np.arange(len(j)), j], j

    def ray_exits(self, starts, n, rng):
        """``n`` exit points of rays from random feasible ``starts`` (rows)."""
        Z0 = starts[rng.integers(0, len(starts), n)]
        V = unit_sphere(n, self.m, rng)
        t, _ = self._exit(Z0, V)
        ok = np.isfinite(t)
        return Z0[ok] + t[ok, None] * V[ok]

    def switch_points(self, starts, n, rng, iters=60):
        """Points where two constraints are tight at once (corners), by bisection.

        Random direction pairs from one start whose exit is governed by
        different constraints are bisected along their great arc.
        """
        Z0 = starts[rng.integers(0, len(starts), n)]
        Va = unit_sphere(n, self.m, rng)
        Vb = unit_sphere(n, self.m, rng)
        _, ja = self._exit(Z0, Va)
        _, jb = self._exit(Z0, Vb)
        keep = (ja != jb) & (np.sum(Va * Vb, axis=1) > -0.99)
        Z0, Va, Vb, ja = Z0[keep], Va[keep], Vb[keep], ja[keep]
        for _ in range(iters):
            Vm = Va + Vb
            Vm /= np.linalg.norm(Vm, axis=1, keepdims=True)
            _, jm = self._exit(Z0, Vm)
            same = jm == ja
            Va = np.where(same[:, None], Vm, Va)
            Vb = np.where(same[:, None], Vb, Vm)
        t, _ = self._exit(Z0, Va)
        ok = np.isfinite(t)
        return Z0[ok] + t[ok, None] * Va[ok]

    def support_points(self, n, rng):
        """Maximisers of ``d^T M z`` over the product of balls, for random output ``d``.

        These are on the boundary of the image of the product (a Minkowski
        sum); rows infeasible for the extra constraints are dropped.
        """
        D = unit_sphere(n, self.M.shape[0], rng)
        parts = []
        start = 0
        for b in self.blocks:
            Mi = self.M[:, start : start + b]
            G = D @ Mi  # (n, b) = (M_i^T d)^T
            nrm = np.linalg.norm(G, axis=1, keepdims=True)
            parts.append(np.where(nrm > 0, G / np.where(nrm > 0, nrm, 1.0), 0.0))
            start += b
        Z = np.hstack(parts)
        return Z[self.feasible(Z)]

    def points(self, rng, z_feasible, n_interior=3000, n_rays=3000, n_switch=2000, n_support=0):
        """A point cloud of the exact set (``(k, d)``), boundary-heavy.

        ``z_feasible`` (rows) are known feasible lifted points used as ray starts.
        """
        Zi = self.interior(n_interior, rng)
        starts = np.vstack([np.atleast_2d(z_feasible), Zi]) if len(Zi) else np.atleast_2d(z_feasible)
        Zs = [Zi, self.ray_exits(starts, n_rays, rng)]
        if n_switch:
            Zs.append(self.switch_points(starts, n_switch, rng))
        if n_support:
            Zs.append(self.support_points(n_support, rng))
        Z = np.vstack(Zs)
        assert np.all(self.slack(Z) <= 1e-9), "sampler produced an infeasible lifted point"
        return self.image(Z)


# ----------------------------------------------------------------------------
# constructors of lifted sets for the operations under test
def sum_set(factors, centers):
    """Lifted ``sum_i (c_i + L_i B)``."""
    d = factors[0].shape[0]
    return LiftedSet([d] * len(factors), np.sum(centers, axis=0), np.hstack(factors))


def image_sum_set(maps, factors, centers):
    """Lifted ``sum_i A_i (c_i + L_i B)`` (predict: ``A E + B W``)."""
    o = sum(A @ c for A, c in zip(maps, centers))
    M = np.hstack([A @ L for A, L in zip(maps, factors)])
    return LiftedSet([L.shape[1] for L in factors], o, M)


def with_constraints(S, extra):
    """``S`` with more constraints ``|H z + h| <= 1`` in its lifted variable."""
    out = LiftedSet.__new__(LiftedSet)
    out.blocks, out.m, out.o, out.M = S.blocks, S.m, S.o, S.M
    out.cons = list(S.cons) + [(np.asarray(H, float), np.asarray(h, float)) for H, h in extra]
    return out


def ellipsoid_constraint(S, c2, L2):
    """Constraint ``o + M z in c2 + L2 B`` (``L2`` invertible) in the lifted variable of ``S``."""
    Linv = np.linalg.inv(L2)
    return Linv @ S.M, Linv @ (S.o - c2)


def measurement_constraint(S, y, C, Ln):
    """Constraint ``y - C (o + M z) in Ln B`` (``Ln`` invertible)."""
    Linv = np.linalg.inv(Ln)
    return -Linv @ C @ S.M, Linv @ (y - C @ S.o)


# ----------------------------------------------------------------------------
# exact (rational) membership, to tell containment failures from round-off of contains()

#: points whose float gauge^2 exceeds 1 + tol - ROUNDOFF_FACTOR * eps * cond(Q) are rechecked exactly
ROUNDOFF_FACTOR = 64.0
#: at most this many points per call are rechecked in rational arithmetic (the largest float gauges)
EXACT_RECHECK_MAX = 1500


def _exact_inverse(Q):
    """``Q^-1`` of a float matrix in exact rational arithmetic (None if singular)."""
    F = [[Fraction(float(v)) for v in row] for row in Q]
    d = len(F)
    if d == 2:
        det = F[0][0] * F[1][1] - F[0][1] * F[1][0]
        adj = [[F[1][1], -F[0][1]], [-F[1][0], F[0][0]]]
    elif d == 3:
        a = F
        adj = [
            [
                a[1][1] * a[2][2] - a[1][2] * a[2][1],
                a[0][2] * a[2][1] - a[0][1] * a[2][2],
                a[0][1] * a[1][2] - a[0][2] * a[1][1],
            ],
            [
                a[1][2] * a[2][0] - a[1][0] * a[2][2],
                a[0][0] * a[2][2] - a[0][2] * a[2][0],
                a[0][2] * a[1][0] - a[0][0] * a[1][2],
            ],
            [
                a[1][0] * a[2][1] - a[1][1] * a[2][0],
                a[0][1] * a[2][0] - a[0][0] * a[2][1],
                a[0][0] * a[1][1] - a[0][1] * a[1][0],
            ],
        ]
        det = a[0][0] * adj[0][0] + a[0][1] * adj[1][0] + a[0][2] * adj[2][0]
    else:
        raise ValueError("exact inverse implemented for d = 2, 3")
    if det <= 0:
        return None
    return [[v / det for v in row] for row in adj]


def exact_gauge2(E, X):
    """``(x-c)^T Q^-1 (x-c)`` in exact rational arithmetic (Q, c, x taken as their floats)."""
    inv = _exact_inverse(E.shape)
    if inv is None:
        return None
    c = [Fraction(float(v)) for v in E.center]
    d = len(c)
    out = np.empty(len(X))
    for i, x in enumerate(X):
        r = [Fraction(float(x[j])) - c[j] for j in range(d)]
        s = Fraction(0)
        for j in range(d):
            t = Fraction(0)
            for k in range(d):
                t += inv[j][k] * r[k]
            s += r[j] * t
        out[i] = float(s)
    return out


def outside_points(E, X, tol):
    """Indices of the rows of ``X`` outside ``E`` (gauge^2 > 1 + tol), decided robustly.

    ``E.contains`` decides where its float gauge is clear of the threshold by
    its own round-off bound (``ROUNDOFF_FACTOR * eps * cond(Q)``); the rows
    near the threshold are decided in exact rational arithmetic.  Returns
    ``(idx, max_excess, n_contains_disagree)`` where the last counts rows
    where ``E.contains`` and the exact answer differ.
    """
    inside = E.contains(X, tol=tol)
    w = np.linalg.eigvalsh(E.shape)
    if w[0] <= 0:
        idx = np.flatnonzero(~inside)
        g = E.gauge(X[idx]) if len(idx) else np.zeros(0)
        return idx, float(np.max(g * g) - 1.0) if len(idx) else 0.0, 0
    band = ROUNDOFF_FACTOR * np.finfo(float).eps * w[-1] / w[0]
    g2 = E.gauge(X) ** 2
    if band < 1e-3 * tol:
        idx = np.flatnonzero(~inside)
        return idx, float(np.max(g2[idx]) - 1.0) if len(idx) else 0.0, 0
    near = np.flatnonzero(g2 > 1.0 + tol - band)
    near = near[np.argsort(-g2[near])][:EXACT_RECHECK_MAX]
    sure_out = np.flatnonzero(g2 > 1.0 + tol + band)
    ge = exact_gauge2(E, X[near])
    if ge is None:  # numerically singular shape: only the float answer is available
        idx = np.flatnonzero(~inside)
        return idx, float(np.max(g2[idx]) - 1.0) if len(idx) else 0.0, 0
    bad = near[ge > 1.0 + tol]
    disagree = int(np.sum((ge > 1.0 + tol) != ~inside[near]))
    idx = np.union1d(bad, sure_out)
    exc = max([float(np.max(ge) - 1.0)] if len(near) else [0.0])
    return idx, exc if len(idx) else 0.0, disagree


# ----------------------------------------------------------------------------
# 60-digit judges (mpmath), for flat sets and dimensions beyond 3

#: digits of the mpmath judges
MP_DPS = 60


def _mp():
    import mpmath

    mpmath.mp.dps = MP_DPS
    return mpmath


def mp_membership(E, X):
    """``(g2, off, allowance)`` per point of ``X`` under the float set ``E``, at 60 digits.

    The shape's float entries are taken as exact; its eigen-decomposition is
    computed at 60 digits (independent of numpy's ``eigh``).  Eigenvalues at or
    below ``RANK_EPS * d * eps * w_max`` are the flat directions (the package's
    documented rank rule); ``g2`` is the pseudo-gauge squared on the kept axes,
    ``off`` the distance from the hull and ``allowance`` the documented hull
    allowance (``setmem._tolerances.hull_allowance``: rounding of centre and
    point, eigen-solver tilt of the hull).  A point is in ``E`` when
    ``g2 <= 1 + tol`` and ``off <= allowance``.  ``X`` rows may be floats or mpf.
    """
    from setmem._tolerances import EPS, RANK_EPS, hull_allowance, hull_tilt

    mp = _mp()
    d = E.dim
    Q = mp.matrix([[mp.mpf(float(v)) for v in row] for row in E.shape])
    w, V = mp.eigsy(Q)
    wl = [w[i] for i in range(d)]
    wmax = max(wl)
    thr = RANK_EPS * d * EPS * max(wmax, 0)
    keep = [i for i in range(d) if wl[i] > thr]
    c = [mp.mpf(float(v)) for v in E.center]
    flat = len(keep) < d
    size = float(mp.sqrt(wmax)) if flat and wmax > 0 else 0.0
    tilt = hull_tilt(float(wmax), float(min(wl[i] for i in keep)), d) if flat and keep else 0.0
    out = []
    for x in X:
        r = [mp.mpf(x[j]) - c[j] for j in range(d)]
        z = [mp.fsum(V[j, i] * r[j] for j in range(d)) for i in range(d)]
        g2 = mp.fsum(z[i] ** 2 / wl[i] for i in keep)
        off = mp.sqrt(mp.fsum(z[i] ** 2 for i in range(d) if i not in keep))
        if flat:
            in_hull = float(mp.sqrt(mp.fsum(z[i] ** 2 for i in keep)))
            xs = float(max(abs(mp.mpf(v)) for v in x))
            allow = hull_allowance(size, float(max(abs(v) for v in c)), xs, tilt, in_hull)
        else:
            allow = 0.0
        out.append((float(g2), float(off), allow))
    return out


def mp_inside(E, X, tol):
    """Rows of ``X`` in ``E`` by the 60-digit judge (:func:`mp_membership`)."""
    return np.array([g2 <= 1.0 + tol and off <= allow for g2, off, allow in mp_membership(E, X)])


def exact_gauge2_nd(E, X):
    """``(x-c)^T Q^-1 (x-c)`` in exact rational arithmetic for any ``d`` (``None`` if ``Q`` is singular).

    Solves ``Q z = x - c`` by fraction-exact Gaussian elimination (one
    factorisation for all rows).
    """
    d = E.dim
    A = [[Fraction(float(v)) for v in row] for row in E.shape]
    piv = list(range(d))
    for k in range(d):  # LU without pivoting on a PSD matrix; a zero pivot means singular
        p = next((i for i in range(k, d) if A[i][k] != 0), None)
        if p is None:
            return None
        A[k], A[p] = A[p], A[k]
        piv[k], piv[p] = piv[p], piv[k]
        for i in range(k + 1, d):
            f = A[i][k] / A[k][k]
            A[i][k] = f
            for j in range(k + 1, d):
                A[i][j] -= f * A[k][j]
    c = [Fraction(float(v)) for v in E.center]
    out = np.empty(len(X))
    for n, x in enumerate(X):
        r = [Fraction(float(x[j])) - c[j] for j in range(d)]
        b = [r[piv[i]] for i in range(d)]
        for i in range(d):
            b[i] -= sum((A[i][j] * b[j] for j in range(i)), Fraction(0))
        z = [Fraction(0)] * d
        for i in reversed(range(d)):
            z[i] = (b[i] - sum((A[i][j] * z[j] for j in range(i + 1, d)), Fraction(0))) / A[i][i]
        out[n] = float(sum((r[j] * z[j] for j in range(d)), Fraction(0)))
    return out


# ----------------------------------------------------------------------------
# exactly consistent exact-sensor families (issue 8.1): data whose exact set is known at 60 digits


def on_grid(v, step):
    """``v`` rounded to multiples of ``step`` (a power of 2: products with 12-bit data stay exact)."""
    return np.round(np.asarray(v, dtype=float) / step) * step


def consistent_prior(d, rng, r, thin=(-6, -1)):
    """A thin prior far from the origin (28-bit grid) and a gridded truth ``c + L (r u)``, ``|u| = 1``.

    ``(E, L, c, x, size)``: semi-axes ``10^U(-0.5, 0)`` but the first, ``10^U(thin)``; the
    centre at ``10^U(0, 5)`` from the origin; ``size`` the largest semi-axis.
    """
    from setmem import Ellipsoid

    axes = 10 ** rng.uniform(-0.5, 0, d)
    axes[0] = 10 ** rng.uniform(*thin)
    far = 10 ** rng.uniform(0, 5)
    step = 2.0 ** (np.floor(np.log2(far)) - 27)
    L = dyadic_factor(d, axes, rng)
    c = on_grid(far * rng.standard_normal(d), step)
    E = Ellipsoid(c, L @ L.T)
    x = on_grid(c + L @ (r * unit_sphere(1, d, rng)[0]), step)
    return E, L, c, x, float(np.sqrt(axes.max()))


def _exact(C, x):
    from setmem import Ellipsoid, Measurement

    return Measurement([float(C @ x)], Ellipsoid.point([0.0]), C[None])  # 12-bit C, 28-bit x: C x is exact


def chain_case(d, rng):
    """``(prior, [batches], [truth])``: 1..d exact sensors, each plane nearly parallel to the last.

    The truth is near the prior's edge and satisfies every equation exactly; half the
    batches carry a (wide) strip the truth is inside of.  ``None`` if the gridded truth fell outside.
    """
    from setmem import Ellipsoid, Measurement

    E, _, _, x, size = consistent_prior(d, rng, 1 - 10 ** rng.uniform(-6, -1))
    if exact_gauge2_nd(E, x[None])[0] > 1.0:
        return None
    k = int(rng.integers(1, d + 1))
    Cs = [on_grid(rng.standard_normal(d), 2.0**-10)]
    for _ in range(1, k):
        Cs.append(on_grid(Cs[-1] + 2.0 ** -rng.uniform(4, 10) * rng.standard_normal(d), 2.0**-10))
    batches = []
    for C in Cs:
        batch = [_exact(C, x)]
        if rng.random() < 0.5:
            S, w = rng.standard_normal(d), 10 ** rng.uniform(-3, 0) * size
            batch.append(
                Measurement([float(S @ x) + w * rng.uniform(-1, 1)], Ellipsoid([0.0], [[w * w]]), S[None])
            )
        batches.append(batch)
    return E, batches, [x]


def segment_case(d, rng):
    """``(prior, [exact sensors, thin strips], [end points])``: segment ∩ strips, end points exact (mpf).

    ``d - 1`` exact sensors through a gridded truth make the exact set a segment
    ``p0 + s v``, ``|s| <= r``; each of 1-3 strips (half-width 1e-9..1e-1 of the prior)
    has a boundary within 1e-12..1e-3 (relative) of an end of the segment.  ``None``
    if the truth fell outside or the strips leave nothing.
    """
    from setmem import Ellipsoid, Measurement

    mp = _mp()
    E, L, c, x, size = consistent_prior(d, rng, 0.9)
    if exact_gauge2_nd(E, x[None])[0] > 1.0:
        return None
    Cs = on_grid(rng.standard_normal((d - 1, d)), 2.0**-10)
    Lm, cm, Cm = (
        mp.matrix([[mp.mpf(float(v)) for v in row] for row in np.atleast_2d(A)]) for A in (L, c[:, None], Cs)
    )
    A = Cm * Lm
    Gi = mp.inverse(A * A.T)
    u0 = A.T * (Gi * (mp.matrix([[mp.mpf(float(v))] for v in Cs @ x]) - Cm * cm))
    g = mp.matrix([[mp.mpf(float(v))] for v in rng.standard_normal(d)])
    n = g - A.T * (Gi * (A * g))
    r2 = 1 - mp.fsum(u0[i] ** 2 for i in range(d))
    if r2 <= 0:
        return None
    r, p0, v = mp.sqrt(r2), cm + Lm * u0, Lm * (n / mp.norm(n))
    lo, hi, strips = -r, r, []
    for _ in range(int(rng.integers(1, 4))):
        S, w = rng.standard_normal(d), 10 ** rng.uniform(-9, -1) * size
        alpha, beta = (mp.fsum(mp.mpf(float(S[i])) * P[i] for i in range(d)) for P in (p0, v))
        end = r * rng.choice([-1, 1]) * (1 - mp.mpf(10) ** rng.uniform(-12, -3))
        inward = -mp.sign(end) * mp.sign(beta) * (1 if rng.random() < 0.8 else -1)
        y = float(alpha + beta * end + inward * w)
        a1, a2 = ((mp.mpf(y) + sgn * w - alpha) / beta for sgn in (-1, 1))
        lo, hi = max(lo, min(a1, a2)), min(hi, max(a1, a2))
        strips.append(Measurement([y], Ellipsoid([0.0], [[w * w]]), S[None]))
    if lo > hi:
        return None
    ends = [[(p0 + s * v)[i] for i in range(d)] for s in (lo, hi)]
    exact = [_exact(C, x) for C in Cs]
    return E, [exact, strips] if rng.random() < 0.5 else [exact + strips], ends
