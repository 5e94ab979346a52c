r"""Closed-form outer ellipsoids of Minkowski sums, vectorised over ``K`` member pairs.

The family ``Q(p) = (1 + 1/p) Q_1 + (1 + p) Q_2``, ``p > 0``, contains ``E_1 + E_2`` for
every ``p`` (:mod:`setmem.closed_form`).  The trace-optimal parameter is
``p = sqrt(tr Q_1 / tr Q_2)``.  The determinant-optimal one: with ``lambda_j`` the
eigenvalues of ``Q_2^{-1/2} Q_1 Q_2^{-1/2}``,
``log det Q(p) = log det Q_2 + sum_j log(lambda_j + p) + n log((1 + p) / p)``, whose
derivative vanishes where

.. math:: \sum_j \frac{p}{\lambda_j + p} = \frac{n}{1 + p},

the left side increasing and the right decreasing in ``p``: one root, between
``sqrt(lambda_min)`` and ``sqrt(lambda_max)``.  We find it by Newton's method in ``s = log p``,
safeguarded by bisection of that bracket, to full precision.  The single-set code finds the
same minimiser by a grid zoom to a relative ``~1e-6`` in ``p``, so the two shapes agree to that
(their volumes, stationary at the optimum, to ``~1e-12``); see ``tests/test_batched.py``.
"""

from __future__ import annotations

import numpy as np

from .._validation import FloatArray
from ._guard import guarded_rows

__all__ = ["minkowski_rows", "volume_parameter"]

#: as :data:`setmem.closed_form._WHITEN_RCOND`: a shape whitens the other when better conditioned
_WHITEN_RCOND = 1e-12
_NEWTON_MAX_ITER = 100
#: stop once a step in ``log p`` is below this: ``p`` is then exact to a few ulps
_STEP_TOL = 4.0 * float(np.finfo(float).eps)


def _root(lam: FloatArray) -> FloatArray:
    """The root ``p (K,)`` of ``sum_j p / (lam_j + p) = n / (1 + p)`` per row of ``lam (K, n)``."""
    n = lam.shape[1]
    lam_max = np.maximum(lam[:, -1], 1e-300)
    lo = 0.5 * np.log(np.maximum(lam[:, 0], 1e-300 * lam_max + 1e-300))
    hi = 0.5 * np.log(lam_max)
    s = 0.5 * (lo + hi)
    active = np.ones(len(s), dtype=bool)
    for _ in range(_NEWTON_MAX_ITER):
        p = np.exp(s[:, None])
        den = lam + p
        h = np.sum(p / den, axis=1) - n / (1.0 + p[:, 0])
        dh = p[:, 0] * (np.sum(lam / den**2, axis=1) + n / (1.0 + p[:, 0]) ** 2)
        lo = np.where(h < 0, s, lo)
        hi = np.where(h > 0, s, hi)
        new = s - h / np.where(dh > 0, dh, 1.0)
        new = np.where((new >= lo) & (new <= hi) & (dh > 0), new, 0.5 * (lo + hi))
        new = np.where(h == 0, s, new)
        done = np.abs(new - s) <= _STEP_TOL * np.maximum(np.abs(s), 1.0)
        s = np.where(active, new, s)
        active &= ~done
        if not np.any(active):
            break
    return np.exp(s)


def _eigh_shared(Q: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``np.linalg.eigh`` of stacked shapes, decomposed once when all members share one shape."""
    if len(Q) > 1 and np.array_equal(Q, np.broadcast_to(Q[0], Q.shape)):
        w, V = np.linalg.eigh(Q[0])
        return np.tile(w, (len(Q), 1)), np.tile(V, (len(Q), 1, 1))
    w, V = np.linalg.eigh(Q)
    return w, V


def volume_parameter(Q1: FloatArray, Q2: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Determinant-optimal ``p (K,)`` and a mask of the members it covers.

    As the single-set code, the generalised eigenvalues are taken against a shape whose
    eigenvalue ratio exceeds ``1e-12`` (``Q_2`` first, else ``Q_1`` with ``p -> 1/p``, the
    family's symmetry); members with both shapes worse conditioned are left out (mask False).
    """
    w2, V2 = _eigh_shared(Q2)
    use2 = w2[:, 0] > _WHITEN_RCOND * w2[:, -1]
    w1, V1 = w2.copy(), V2.copy()  # Q1's decomposition is needed only where Q2 cannot whiten
    if not np.all(use2):
        w1[~use2], V1[~use2] = np.linalg.eigh(Q1[~use2])
    use1 = ~use2 & (w1[:, 0] > _WHITEN_RCOND * w1[:, -1])
    ok = use2 | use1
    # whiten by the chosen shape B, the other A: lam = eig(B^-1/2 A B^-1/2)
    wb = np.where(use2[:, None], w2, w1)
    Vb = np.where(use2[:, None, None], V2, V1)
    A = np.where(use2[:, None, None], Q1, Q2)
    W = Vb / np.sqrt(np.where(ok[:, None], wb, 1.0))[:, None, :]
    lam = np.maximum(np.linalg.eigvalsh(np.swapaxes(W, 1, 2) @ A @ W), 0.0)
    lam[~ok] = 1.0  # placeholders, never used
    p = _root(lam)
    return np.where(use2, p, 1.0 / p), ok


def minkowski_rows(
    c1: FloatArray, Q1: FloatArray, c2: FloatArray, Q2: FloatArray, criterion: str
) -> tuple[FloatArray, FloatArray, np.ndarray]:
    """Guarded outer bounds ``(c (K, n), Q (K, n, n), ok (K,))`` of ``E1_k + E2_k``.

    ``ok`` is False for the members this kernel leaves to the single-set code: a point
    summand (zero trace: the sum is a translate), two singular shapes (volume criterion), a
    non-finite result.
    """
    c = c1 + c2
    t1 = np.trace(Q1, axis1=1, axis2=2)
    t2 = np.trace(Q2, axis1=1, axis2=2)
    cs = np.maximum(np.max(np.abs(c1), axis=1), np.max(np.abs(c2), axis=1))
    ok = (t1 != 0.0) & (t2 != 0.0)
    safe1, safe2 = np.where(ok, t1, 1.0), np.where(ok, t2, 1.0)
    if criterion == "trace":
        p = np.sqrt(safe1 / safe2)
    else:
        p, covered = volume_parameter(Q1, Q2)
        ok &= covered
    p = np.where(ok, p, 1.0)
    a, b = 1.0 + 1.0 / p, 1.0 + p
    with np.errstate(over="ignore", invalid="ignore"):
        S = a[:, None, None] * Q1 + b[:, None, None] * Q2  # exactly symmetric, as Q1 and Q2 are
        c, S, fin = guarded_rows(c, S, trace=a * t1 + b * t2, center_scale=cs, symmetric=True)
    return c, S, ok & fin
