"""Euclidean projection onto an ellipsoid (closest point and distance).

For ``q`` outside ``E(c, Q)``, write ``Q = V diag(w) V^T`` and ``z = V^T (q - c)``.
The KKT conditions of ``min |x - q|^2 s.t. (x-c)^T Q^-1 (x-c) <= 1`` give, in the
eigenbasis, ``y_j = w_j z_j / (w_j + t)`` with the multiplier ``t > 0`` the
unique positive root of the secular equation

.. math::  \\phi(t) = \\sum_j \\frac{w_j z_j^2}{(w_j + t)^2} = 1 .

``phi`` is decreasing and convex on ``t >= 0``; we run Newton on
``F(t) = phi(t)^{-1/2} - 1``, which is exactly linear for one axis and nearly
linear in general, safeguarded by the bracket
``max(0, h - w_max) <= t <= h``, ``h = sqrt(sum_j w_j z_j^2)``.  Axes with
``w_j = 0`` (degenerate shapes) have ``y_j = 0``; when ``phi(0) <= 1`` the
answer is the orthogonal projection on the affine hull (``t = 0``).

The same projection is also posed as a second-order cone program,
``min_u |c + L u - q|  s.t. |u| <= 1``, built once per dimension in cvxpy and
re-solved with Clarabel (``method="socp"``), as an independent reference.
"""

from __future__ import annotations

import functools
import warnings

import cvxpy as cp
import numpy as np

__all__ = ["closest_point", "secular_multiplier"]

_NEWTON_MAX_ITER = 100
#: Stop once a Newton step is this small relative to t: the iteration converges
#: quadratically, so the point after such a step is exact to round-off.
_NEWTON_RTOL = 1e-12
# The optimum is flat along the boundary, so the solution is only accurate to
# ~sqrt(gap): solve at a robust and at a tight gap and keep the better point
# (a tight solve sometimes stalls short of its target).
_TOLERANCES = (
    dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, tol_ktratio=1e-8),
    dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-8, max_iter=200),
)


def secular_multiplier(w, Z):
    """Positive root ``t`` of ``sum_j w_j z_j^2 / (w_j + t)^2 = 1`` per row of ``Z``.

    Parameters
    ----------
    w : ndarray, shape (d,)
        Non-negative eigenvalues of the shape matrix.
    Z : ndarray, shape (m, d)
        Query points in the eigenbasis, relative to the centre.

    Returns
    -------
    ndarray, shape (m,)
        ``t >= 0``; ``t = 0`` where ``phi(0) <= 1`` (the point projects onto
        the affine hull inside the set).
    """
    w = np.asarray(w, dtype=float)
    pos = w > 0
    wz2 = w[pos] * Z[:, pos] ** 2
    t = np.zeros(Z.shape[0])
    if not np.any(pos):
        return t
    phi0 = np.sum(Z[:, pos] ** 2 / w[pos], axis=1)
    active = phi0 > 1.0
    if not np.any(active):
        return t
    wp = w[pos]
    A = wz2[active]
    hi = np.sqrt(np.sum(A, axis=1))
    lo = np.maximum(hi - wp[-1], 0.0)
    x = 0.5 * (lo + hi)
    for _ in range(_NEWTON_MAX_ITER):
        den = wp + x[:, None]
        phi = np.sum(A / den**2, axis=1)
        dphi = -2.0 * np.sum(A / den**3, axis=1)
        F = phi**-0.5 - 1.0
        dF = -0.5 * phi**-1.5 * dphi
        # F increases in t: shrink the bracket by the sign of F
        lo = np.where(F < 0, x, lo)
        hi = np.where(F > 0, x, hi)
        new = x - F / dF
        # inclusive: a converged point whose step rounds to zero sits on its own
        # bracket end, and must not be sent back to the bracket's middle
        new = np.where((new >= lo) & (new <= hi), new, 0.5 * (lo + hi))
        done = np.abs(new - x) <= _NEWTON_RTOL * np.maximum(x, 1e-300)
        x = new
        if np.all(done):
            break
    t[active] = x
    return t


def closest_point_single(E, q):
    """Closest point of ``E`` to one point ``q`` (``(d,)``), in Python floats.

    The same secular-equation Newton iteration as :func:`secular_multiplier`,
    written for one point: for ``d <= 3`` plain floats beat numpy's per-call
    overhead by an order of magnitude.
    """
    w, V = E.eig
    z = ((q - E._center) @ V).tolist()
    wl = w.tolist()
    phi0 = 0.0
    for wj, zj in zip(wl, z):
        if wj > 0:
            phi0 += zj * zj / wj
    if phi0 <= 1.0:
        if all(wj > 0 or zj == 0.0 for wj, zj in zip(wl, z)):
            return np.array(q, dtype=float)  # inside: its own projection
        t = 0.0  # off the affine hull of a flat set, but over its interior
    else:
        a = [wj * zj * zj for wj, zj in zip(wl, z)]
        hi = sum(a) ** 0.5
        lo = max(hi - wl[-1], 0.0)
        x = 0.5 * (lo + hi)
        for _ in range(_NEWTON_MAX_ITER):
            phi = dphi = 0.0
            for wj, aj in zip(wl, a):
                if wj > 0:
                    inv = 1.0 / (wj + x)
                    term = aj * inv * inv
                    phi += term
                    dphi -= 2.0 * term * inv
            F = phi**-0.5 - 1.0
            if F < 0:
                lo = x
            elif F > 0:
                hi = x
            else:
                break
            new = x - F / (-0.5 * phi**-1.5 * dphi)
            if not lo <= new <= hi:
                new = 0.5 * (lo + hi)
            if abs(new - x) <= _NEWTON_RTOL * x:
                x = new
                break
            x = new
        t = x
    y = [wj * zj / (wj + t) if wj > 0 else 0.0 for wj, zj in zip(wl, z)]
    return E._center + V @ np.array(y)


def _closest_newton(E, Q):
    w, V = E.eig
    Z = (Q - E.center) @ V
    t = secular_multiplier(w, Z)
    den = w + t[:, None]
    Y = np.where(w > 0, w * Z / np.where(den > 0, den, 1.0), 0.0)  # flat axes: 0, without 0/0
    P = E.center + Y @ V.T
    # points already inside are their own projection (exactly)
    inside = E.contains(Q, tol=0.0)
    P[inside] = Q[inside]
    return P


@functools.cache
def _projection_socp(dim):
    """Parametrised SOCP ``min |L u + r|^2 s.t. |u| <= 1`` for one dimension (DPP).

    The squared objective keeps the solver accurate when ``q`` is inside (a
    zero optimum of the non-smooth norm is only found to ~sqrt(tolerance)).
    """
    u = cp.Variable(dim)
    L = cp.Parameter((dim, dim))
    r = cp.Parameter(dim)
    problem = cp.Problem(cp.Minimize(cp.sum_squares(L @ u + r)), [cp.norm(u) <= 1])
    assert problem.is_dpp()
    return problem, u, L, r


def _closest_socp(E, Q):
    problem, u, L, r = _projection_socp(E.dim)
    sqrtQ = E.sqrt_shape
    P = np.empty_like(Q)
    for k, q in enumerate(Q):
        # scale the problem to unit size: the solver's tolerances are relative
        s = max(1.0, float(np.linalg.norm(q - E.center)))
        L.value = sqrtQ / s
        r.value = (E.center - q) / s
        best, best_val = None, np.inf
        for tol in _TOLERANCES:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": status checked below
                problem.solve(solver=cp.CLARABEL, **tol)
            if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and u.value is not None:
                uk = u.value / max(1.0, float(np.linalg.norm(u.value)))  # feasible exactly
                val = float(np.sum((L.value @ uk + r.value) ** 2))
                if val < best_val:
                    best, best_val = uk, val
        if best is None:
            raise RuntimeError(f"projection SOCP failed with status {problem.status!r}")
        P[k] = E.center + sqrtQ @ best
    return P


def closest_point(E, Q, method="newton"):
    """Closest points of ``E`` to the rows of ``Q`` (``(m, d)`` -> ``(m, d)``).

    See the module docstring for the methods ``"newton"`` and ``"socp"``.
    """
    if method == "newton":
        return _closest_newton(E, Q)
    if method == "socp":
        return _closest_socp(E, Q)
    raise ValueError(f"method must be 'newton' or 'socp', got {method!r}")
