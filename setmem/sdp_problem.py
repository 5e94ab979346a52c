"""The S-procedure SDP in cvxpy: the readable reference problem and the result of a solve.

For ``K`` quadrics ``f_k(z) = z^T P_k z - 2 q_k^T z + s_k <= 0`` on ``z in R^m``
and an image ``y = T z`` in ``R^r``, :class:`OuterImageSDP` maximises
``log det G`` subject to the LMI of :mod:`setmem.sdp`; ``T``, the ``P_k``,
``q_k`` and ``s`` are cvxpy ``Parameter``s (the problem is DPP), so one
problem of each size ``(m, r, K)`` is built and re-solved.

A solve assigns the ``Parameter`` values: the problem is mutable state, owned
by one :class:`setmem.sdp.SDPProblems` (never shared between threads).

cvxpy is imported when a problem is built, not with :mod:`setmem` (it costs
most of ``import setmem``, and the closed-form methods never need it).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validation import FloatArray

__all__ = ["OuterImageSDP", "Quadric", "SDPResult", "n_params", "parameter_vector"]

#: ``(P, q, s)`` of ``f(z) = z^T P z - 2 q^T z + s``.
Quadric = tuple[ArrayLike, ArrayLike, float]


def n_params(m: int, r: int, K: int) -> int:
    """Length of the parameter vector of size ``(m, r, K)`` (see :func:`parameter_vector`)."""
    return r * m + K * (m * (m + 1) // 2) + K * m + K


def parameter_vector(
    T: ArrayLike, quadrics: Sequence[Quadric], iu: tuple[NDArray[np.intp], NDArray[np.intp]]
) -> FloatArray:
    """``[1; p]``: ``T`` row-major, the upper triangles ``iu`` of the symmetrised ``P_k``, ``q_k``, ``s``.

    ``T`` is ``(r, m)``, each quadric ``(P_k (m, m), q_k (m,), s_k)``; the
    result has length ``1 + n_params(m, r, K)``.  Built with one stacked
    array per kind (not per quadric): it is on the path of every solve.
    """
    Tm = np.asarray(T, dtype=float)
    try:
        P = np.asarray([Pk for Pk, _, _ in quadrics], dtype=float)
        q = np.asarray([qk for _, qk, _ in quadrics], dtype=float)
        s = np.asarray([sk for _, _, sk in quadrics], dtype=float)
    except (TypeError, ValueError) as exc:  # ragged or non-numeric input
        raise ValueError(f"malformed quadrics (P, q, s) of one size m: {exc}") from None
    m = q.shape[-1] if q.ndim == 2 else -1
    if P.shape != (len(s), m, m) or q.shape != (len(s), m) or len(iu[0]) != m * (m + 1) // 2:
        raise ValueError(f"quadrics must be (P (m, m), q (m,), s) triples of one size m, got P {P.shape}")
    tri = (0.5 * (P + P.transpose(0, 2, 1)))[:, iu[0], iu[1]]
    return np.concatenate([np.ones(1), Tm.ravel(), tri.ravel(), q.ravel(), s])


@dataclass(frozen=True)
class SDPResult:
    """Outcome of one S-procedure solve.

    Attributes
    ----------
    status : str
        cvxpy status string.
    tau : ndarray or None, shape (K,)
        S-procedure multipliers (clipped at 0) if the solver returned any.
    iterate : ndarray or None, shape (K,)
        The multipliers of the solver's last iterate (clipped at 0) when it
        stopped without a solution (a numerical failure): no optimality
        claim, but like any ``tau >= 0`` a valid certificate, and the frame
        of a re-solve (:func:`setmem.sdp_route.conditioned_solve`).
    """

    status: str
    tau: FloatArray | None
    iterate: FloatArray | None = None

    @property
    def optimal(self) -> bool:
        """True only for a solve certified optimal (``"optimal"``)."""
        import cvxpy as cp  # a result comes from a solve: cvxpy is imported already

        return self.status == cp.OPTIMAL

    @property
    def multipliers(self) -> FloatArray | None:
        """``tau`` if the solver returned a solution, else the last ``iterate`` (or ``None``)."""
        return self.tau if self.tau is not None else self.iterate

    def scaled(self, alpha: FloatArray) -> SDPResult:
        """The result for the constraints ``f_k`` of a problem solved with ``alpha_k f_k``."""
        tau = None if self.tau is None else alpha * self.tau
        iterate = None if self.iterate is None else alpha * self.iterate
        return SDPResult(self.status, tau, iterate)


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

    Attributes
    ----------
    problem : cvxpy.Problem
        The DPP problem.
    n_params : int
        Length of the parameter vector ``p`` (``T`` row-major, the upper
        triangles of the ``P_k``, the ``q_k``, ``s``; :func:`parameter_vector`).
    """

    def __init__(self, m: int, r: int, K: int) -> None:
        import cvxpy as cp  # lazy: see the module docstring

        self.m, self.r, self.K = m, r, K
        self.T = cp.Parameter((r, m), name="T")
        self.P = [cp.Parameter((m, m), symmetric=True, name=f"P{k}") for k in range(K)]
        self.q = [cp.Parameter(m, name=f"q{k}") for k in range(K)]
        self.s = cp.Parameter(K, name="s")
        self.G = cp.Variable((r, r), symmetric=True, name="G")
        self.h = cp.Variable(r, name="h")
        self.tau = cp.Variable(K, nonneg=True, name="tau")
        self._iu = np.triu_indices(m)
        self.n_params = n_params(m, r, K)
        self.problem = cp.Problem(cp.Maximize(cp.log_det(self.G)), [self._lmi() >> 0])

    def _lmi(self) -> Any:
        import cvxpy as cp

        m, r, K, tau = self.m, self.r, self.K, self.tau
        X = sum(tau[k] * self.P[k] for k in range(K))
        bq = sum(tau[k] * self.q[k] for k in range(K))
        GT = self.G @ self.T
        corner = cp.reshape(1 + self.s @ tau, (1, 1), order="C")
        bq_col = cp.reshape(bq, (m, 1), order="C")
        h_col = cp.reshape(self.h, (r, 1), order="C")
        return cp.bmat(
            [
                [X, -bq_col, GT.T],
                [-bq_col.T, corner, h_col.T],
                [GT, h_col, np.eye(r)],
            ]
        )

    def solve(self, T: ArrayLike, quadrics: Sequence[Quadric]) -> SDPResult:
        """Solve for the image under ``T`` of ``{z | f_k(z) <= 0}``; quadrics as ``(P, q, s)``."""
        import cvxpy as cp

        self.T.value = T
        s = np.empty(self.K)
        for k, (P, q, sk) in enumerate(quadrics):
            P = np.asarray(P)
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
        return SDPResult(str(self.problem.status), tau)

    # -- the parameter vector (the layout of the compiled Clarabel data) ---------
    def assign(self, p: FloatArray) -> None:
        """Set the ``Parameter``s from a parameter vector ``p`` (without the leading 1)."""
        m, r, K = self.m, self.r, self.K
        o = r * m
        self.T.value = p[:o].reshape(r, m)
        ntri = len(self._iu[0])
        for k in range(K):
            U = np.zeros((m, m))
            U[self._iu] = p[o : o + ntri]
            self.P[k].value = U + np.triu(U, 1).T
            o += ntri
        for k in range(K):
            self.q[k].value = p[o : o + m]
            o += m
        self.s.value = p[o : o + K]

    def conic_data(self, p: FloatArray) -> tuple[dict[str, Any], Any, Any]:
        """cvxpy's Clarabel data ``(data, chain, inverse_data)`` at the parameter vector ``p``."""
        import cvxpy as cp

        self.assign(p)
        data, chain, inverse = self.problem.get_problem_data(cp.CLARABEL, solver_opts={})
        return data, chain, inverse
