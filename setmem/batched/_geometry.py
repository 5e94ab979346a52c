r"""Membership, volume and Euclidean projection of ``K`` ellipsoids at once.

Each member ``E(c_k, Q_k)``, ``Q_k = V_k diag(w_k) V_k^T``, is treated as
:class:`setmem.Ellipsoid` treats one: the gauge ``sqrt(sum_j z_j^2 / w_j)``, ``z = V^T (x - c)``,
the log-volume ``(1/2) sum_j log w_j + (n/2) log pi - log Gamma(n/2 + 1)``, and the closest
point ``c + V y``, ``y_j = w_j z_j / (w_j + t)``, with ``t`` the root of the secular equation
``sum_j w_j z_j^2 / (w_j + t)^2 = 1`` (:mod:`setmem.projection`), here found by the same
safeguarded Newton iteration on ``phi^{-1/2} - 1`` for all members together.  These kernels
cover full-dimensional members; flat ones are left to the single-set code by the caller.
"""

from __future__ import annotations

import math

import numpy as np

from .._validation import FloatArray

__all__ = ["closest_rows", "gauge2_rows", "log_volume_rows", "volume_rows"]

_NEWTON_MAX_ITER = 100
_NEWTON_RTOL = 1e-12


def gauge2_rows(c: FloatArray, w: FloatArray, V: FloatArray, X: FloatArray) -> FloatArray:
    """Squared gauges ``(K,)`` of one point ``X[k]`` per full-dimensional member (``w > 0``)."""
    Z = np.einsum("kn,knj->kj", X - c, V)
    return np.sum((Z / np.sqrt(w)) ** 2, axis=1)  # scaled before squaring: no underflow


def log_volume_rows(w: FloatArray) -> FloatArray:
    """``log vol`` per member (``-inf`` for a flat one), from eigenvalues ``(K, n)``."""
    from scipy import special  # imported when first needed: `import setmem` stays light

    n = w.shape[1]
    with np.errstate(divide="ignore"):
        out = 0.5 * np.log(np.maximum(w, 1e-300)).sum(axis=1) - float(special.gammaln(n / 2 + 1))
    out += 0.5 * n * math.log(math.pi)
    return np.where(w[:, 0] <= 0.0, -np.inf, out)


def volume_rows(w: FloatArray) -> FloatArray:
    """Volumes ``(K,)``: ``exp`` of :func:`log_volume_rows`, ``inf`` beyond the float range."""
    lv = log_volume_rows(w)
    with np.errstate(over="ignore"):
        return np.where(lv < 709.0, np.exp(np.minimum(lv, 709.0)), np.inf)


def _secular_rows(w: FloatArray, A: FloatArray) -> FloatArray:
    """Root ``t (K,)`` of ``sum_j A_j / (w_j + t)^2 = 1`` per row (``A = w z^2``, ``phi(0) > 1``)."""
    hi = np.sqrt(np.sum(A, axis=1))
    lo = np.maximum(hi - w[:, -1], 0.0)
    x = 0.5 * (lo + hi)
    active = np.ones(len(x), dtype=bool)
    for _ in range(_NEWTON_MAX_ITER):
        den = w + x[:, None]
        phi = np.sum(A / den**2, axis=1)
        dphi = -2.0 * np.sum(A / den**3, axis=1)
        F = phi**-0.5 - 1.0
        dF = -0.5 * phi**-1.5 * dphi
        lo = np.where(F < 0, x, lo)
        hi = np.where(F > 0, x, hi)
        new = x - F / dF
        new = np.where((new >= lo) & (new <= hi), new, 0.5 * (lo + hi))
        done = np.abs(new - x) <= _NEWTON_RTOL * np.maximum(x, 1e-300)
        x = np.where(active, new, x)
        active &= ~done
        if not np.any(active):
            break
    return x


def closest_rows(c: FloatArray, w: FloatArray, V: FloatArray, X: FloatArray) -> FloatArray:
    """Closest points ``(K, n)`` of full-dimensional members to one point ``X[k]`` each.

    Points inside (gauge ``<= 1``) are their own projection, exactly.
    """
    Z = np.einsum("kn,knj->kj", X - c, V)
    phi0 = np.sum(Z**2 / w, axis=1)
    t = np.zeros(len(c))
    act = phi0 > 1.0
    if np.any(act):
        t[act] = _secular_rows(w[act], w[act] * Z[act] ** 2)
    P = c + np.einsum("knj,kj->kn", V, w * Z / (w + t[:, None]))
    inside = np.sum((Z / np.sqrt(w)) ** 2, axis=1) <= 1.0  # the rule of Ellipsoid.contains(tol=0)
    P[inside] = X[inside]
    return P
