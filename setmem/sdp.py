"""Minimum-volume outer ellipsoids by the S-procedure, as SDPs in cvxpy + Clarabel.

One problem covers every outer bound of the package.  Let ``z in R^m`` satisfy
``K`` quadratic inequalities ``f_k(z) = z^T P_k z - 2 q_k^T z + s_k <= 0`` and
look for the smallest ellipsoid ``{y | |G y + h| <= 1}`` containing the image
``y = T z`` (``T`` is ``r x m``).  By the S-procedure (Boyd & Vandenberghe,
Sec. 8.4; Polyak et al.) it suffices that some ``tau >= 0`` gives
``|G T z + h|^2 - 1 <= sum_k tau_k f_k(z)`` for all ``z``, i.e. the LMI

.. math::
    \\begin{bmatrix} \\sum_k \\tau_k P_k & -\\sum_k \\tau_k q_k & (G T)^T \\\\
    \\cdot & 1 + \\sum_k \\tau_k s_k & h^T \\\\ G T & h & I \\end{bmatrix} \\succeq 0,

and we maximise ``log det G``.  Minkowski sums take ``z = (u_1, ..., u_K)``
with ``f_k = |u_k|^2 - 1`` and ``T = [L_1 ... L_K]``; intersections take
``z = u`` in the first set's own coordinates; the fused predict-update step
takes ``z = (u_E, u_W)`` and pulls each measurement back to ``z``.

**The guarantee does not rest on the solver.**  For *any* ``tau >= 0`` the set
``Z_tau = {z | sum_k tau_k f_k(z) <= 0}`` contains every feasible ``z``; when
``X = sum tau_k P_k`` is positive definite it is the ellipsoid
``{(z - z0)^T X (z - z0) <= kappa}``, ``z0 = X^-1 sum tau_k q_k``,
``kappa = z0^T X z0 - sum tau_k s_k``, and its image ``T Z_tau`` contains the
true set.  We return that image, computed in closed form from the solver's
multipliers: at the optimum it equals the SDP's ellipsoid, and a solver that
stops at its tolerance can only make it slightly larger, never wrong.
``kappa < 0`` certifies that the constraints have no common point.

Each problem is built once per size ``(m, r, K)`` with cvxpy ``Parameter``s
(it is DPP) and re-solved.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

__all__ = ["OuterImageSDP", "outer_image_problem", "certified_image", "SDPResult"]


@dataclass(frozen=True)
class SDPResult:
    """Outcome of one S-procedure solve.

    Attributes
    ----------
    status : str
        cvxpy status string.
    tau : ndarray or None, shape (K,)
        S-procedure multipliers (clipped at 0) if the solver returned any.
    """

    status: str
    tau: np.ndarray | None

    @property
    def optimal(self):
        return self.status == cp.OPTIMAL


class OuterImageSDP:
    """The parametrised S-procedure SDP for ``K`` quadrics in ``R^m`` imaged into ``R^r``.

    Parameters
    ----------
    m : int
        Dimension of the constraint space ``z``.
    r : int
        Dimension of the image ``y = T z``.
    K : int
        Number of quadratic constraints.
    """

    def __init__(self, m, r, K):
        self.m, self.r, self.K = m, r, K
        self.T = cp.Parameter((r, m), name="T")
        self.P = [cp.Parameter((m, m), symmetric=True, name=f"P{k}") for k in range(K)]
        self.q = [cp.Parameter(m, name=f"q{k}") for k in range(K)]
        self.s = cp.Parameter(K, name="s")
        self.G = cp.Variable((r, r), symmetric=True, name="G")
        self.h = cp.Variable(r, name="h")
        self.tau = cp.Variable(K, nonneg=True, name="tau")
        tau = self.tau
        X = sum(tau[k] * self.P[k] for k in range(K))
        bq = sum(tau[k] * self.q[k] for k in range(K))
        GT = self.G @ self.T
        corner = cp.reshape(1 + self.s @ tau, (1, 1), order="C")
        bq_col = cp.reshape(bq, (m, 1), order="C")
        h_col = cp.reshape(self.h, (r, 1), order="C")
        M = cp.bmat(
            [
                [X, -bq_col, GT.T],
                [-bq_col.T, corner, h_col.T],
                [GT, h_col, np.eye(r)],
            ]
        )
        self.problem = cp.Problem(cp.Maximize(cp.log_det(self.G)), [M >> 0])

    def solve(self, T, quadrics):
        """Solve for the image under ``T`` of ``{z | f_k(z) <= 0}``; quadrics as ``(P, q, s)``."""
        self.T.value = T
        s = np.empty(self.K)
        for k, (P, q, sk) in enumerate(quadrics):
            self.P[k].value = 0.5 * (P + P.T)
            self.q[k].value = q
            s[k] = sk
        self.s.value = s
        try:
            with warnings.catch_warnings():
                # the status is mapped on purpose by the caller; cvxpy's own warning is noise here
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            return SDPResult(f"solver_error: {exc}", None)
        tau = None if self.tau.value is None else np.maximum(np.asarray(self.tau.value, dtype=float), 0.0)
        return SDPResult(self.problem.status, tau)


@functools.lru_cache(maxsize=64)
def outer_image_problem(m, r, K):
    """The cached :class:`OuterImageSDP` of one size (built once, re-solved)."""
    return OuterImageSDP(m, r, K)


def certified_image(T, quadrics, tau):
    """The ellipsoid ``T Z_tau`` (see module doc) as ``(center, shape)`` in ``R^r``.

    Returns ``None`` when ``sum tau_k P_k`` is not positive definite, and
    raises nothing: ``kappa < 0`` (empty constraint set) is returned as a
    negative ``kappa`` for the caller to report, i.e. the result is
    ``(center, shape, kappa)``.
    """
    m = T.shape[1]
    X = np.zeros((m, m))
    bq = np.zeros(m)
    s = 0.0
    scale = 0.0
    for tk, (P, q, sk) in zip(tau, quadrics):
        X += tk * P
        bq += tk * q
        s += tk * sk
        scale += tk * (1.0 + abs(sk))
    X = 0.5 * (X + X.T)
    try:
        Lc = np.linalg.cholesky(X)
    except np.linalg.LinAlgError:
        return None
    if np.min(np.diag(Lc)) <= 1e-12 * np.max(np.diag(Lc)):
        return None
    z0 = np.linalg.solve(X, bq)
    kappa = float(z0 @ bq - s)
    # rounding allowance on kappa, so that the outer bound holds in floating point
    kappa_safe = kappa + 16 * np.finfo(float).eps * (abs(float(z0 @ bq)) + scale)
    W = np.linalg.solve(Lc, T.T)  # Lc^-1 T^T, so T X^-1 T^T = W^T W
    return T @ z0, kappa_safe * (W.T @ W), kappa
