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

The same projection is also posed as a second-order cone program
(``method="socp"``, :mod:`setmem.projection_socp`), as an independent reference.

Two implementations of the one iteration live here: :func:`secular_multiplier`
vectorised over rows (numpy), and :func:`closest_point_single` for one point
in Python floats (an order of magnitude faster for ``d <= 3``).  They round
differently (``a / den**2`` against ``a * inv * inv``), so they agree to
round-off, not bit for bit; each is kept as it is so that results stay
reproducible across versions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._validation import PROJECTION_METHODS, FloatArray, check_method
from .projection_socp import closest_socp

if TYPE_CHECKING:
    from .ellipsoid import Ellipsoid

__all__ = ["closest_point", "closest_point_single", "secular_multiplier"]

_NEWTON_MAX_ITER = 100
#: Stop once a Newton step is this small relative to t: the iteration converges
#: quadratically, so the point after such a step is exact to round-off.
_NEWTON_RTOL = 1e-12


def secular_multiplier(w: ArrayLike, Z: FloatArray) -> FloatArray:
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


def closest_point_single(E: Ellipsoid, q: FloatArray) -> FloatArray:
    """Closest point of ``E`` to one point ``q`` (``(d,)``), in Python floats.

    The same secular-equation Newton iteration as :func:`secular_multiplier`,
    written for one point: for ``d <= 3`` plain floats beat numpy's per-call
    overhead by an order of magnitude.
    """
    w, V = E.eig
    z = ((q - E.center) @ V).tolist()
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
    return E.center + V @ np.array(y)


def _closest_newton(E: Ellipsoid, Q: FloatArray) -> FloatArray:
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


def closest_point(E: Ellipsoid, Q: FloatArray, *, method: str = "newton") -> FloatArray:
    """Closest points of ``E`` to the rows of ``Q`` (``(m, d)`` -> ``(m, d)``).

    See the module docstring for the methods ``"newton"`` and ``"socp"``.
    """
    if check_method(method, PROJECTION_METHODS) == "newton":
        return _closest_newton(E, Q)
    return closest_socp(E, Q)
