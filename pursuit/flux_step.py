"""The per-pursuer step against the area flux: closed form, or an SOCP with constraints.

Given the flux ``z_i = dA/dp_i`` of every pursuer, the step minimising the
area's rate of change ``sum_i z_i^T u_i`` subject to ``|u_i| <= v_i`` is
``u_i = -v_i z_i / |z_i|`` (:func:`steer_against`).  With extra linear
constraints ``G_i u_i <= h_i`` (arena walls) each pursuer solves the SOCP

.. math::  \\min_{u_i} z_i^T u_i \\quad \\text{s.t.}\\quad |u_i| \\le v_i,\\; G_i u_i \\le h_i,

all pursuers in one parametrised cvxpy problem (:class:`FluxStep`), built
once and re-solved (DPP).
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from .errors import InfeasibleStepError, SolverAccuracyWarning

__all__ = ["ZERO_FLUX_RTOL", "FluxStep", "broadcast_halfplanes", "steer_against"]

#: A flux with norm below this (times the largest flux norm) gives zero velocity.
ZERO_FLUX_RTOL = 1e-14
#: Clarabel tolerances: the optimum of a linear objective over a ball is only
#: as accurate as the gap, so ask for a tight one.
_TIGHT = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)


def steer_against(z: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """Closed-form step ``u_i = -v_i z_i / |z_i|`` (``0`` where ``z_i = 0``), shape (N, d)."""
    z = np.asarray(z, dtype=float)
    norm = np.sqrt((z * z).sum(axis=1))  # = np.linalg.norm(z, axis=1), fewer calls
    tiny = ZERO_FLUX_RTOL * max(float(norm.max(initial=0.0)), 1e-300)
    big = norm > tiny
    scale = np.where(big, np.asarray(speeds) / np.where(big, norm, 1.0), 0.0)
    return z * -scale[:, None]


class FluxStep:
    """One parametrised SOCP for all pursuers, built once and re-solved (DPP).

    .. math::  \\min_{u_1..u_N} \\sum_i z_i^T u_i \\quad \\text{s.t.}\\quad
               |u_i| \\le v_i,\\; G_i u_i \\le h_i .

    The problem separates by pursuer, so each ``z_i`` is normalised before
    solving (same minimiser, better conditioned).

    Parameters
    ----------
    n_pursuers, dim : int
    n_halfplanes : int
        Number of half-plane constraints per pursuer (rows of ``G_i``).

    Notes
    -----
    :meth:`solve` writes the problem's cvxpy ``Parameter`` values: one
    instance must not be solved by two threads at once (the
    :class:`pursuit.policies.AreaMinimizingPolicy` owning it holds a lock).
    """

    def __init__(self, n_pursuers: int, dim: int, n_halfplanes: int = 0) -> None:
        N, d, m = int(n_pursuers), int(dim), int(n_halfplanes)
        if N < 1 or d < 1 or m < 0:
            raise ValueError(f"need n_pursuers >= 1, dim >= 1, n_halfplanes >= 0; got {N}, {d}, {m}")
        self.n_pursuers, self.dim, self.n_halfplanes = N, d, m
        import cvxpy as cp  # here, not at the top: `import pursuit` stays light

        self._U = cp.Variable((N, d))
        self._z = cp.Parameter((N, d))
        self._v = cp.Parameter(N, nonneg=True)
        cons = [cp.norm(self._U, 2, axis=1) <= self._v]
        self._G = [cp.Parameter((m, d)) for _ in range(N)] if m else []
        self._h = [cp.Parameter(m) for _ in range(N)] if m else []
        for i in range(len(self._G)):
            cons.append(self._G[i] @ self._U[i] <= self._h[i])
        self.problem = cp.Problem(cp.Minimize(cp.sum(cp.multiply(self._z, self._U))), cons)
        assert self.problem.is_dpp()

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(n_pursuers, dim, n_halfplanes)``: the sizes the problem was built for."""
        return self.n_pursuers, self.dim, self.n_halfplanes

    def solve(
        self, z: np.ndarray, speeds: np.ndarray, G: np.ndarray | None = None, h: np.ndarray | None = None
    ) -> np.ndarray:
        """Velocities ``(N, d)`` minimising ``sum_i z_i^T u_i``.

        Parameters
        ----------
        z : ndarray, shape (N, d)
        speeds : ndarray, shape (N,)
        G : ndarray, shape (N, m, d), optional
        h : ndarray, shape (N, m), optional

        Raises
        ------
        InfeasibleStepError
            When some pursuer has no admissible velocity.
        RuntimeError
            When the solver fails for another reason.

        Warns
        -----
        SolverAccuracyWarning
            When the solver reached only reduced accuracy.
        """
        z = np.asarray(z, dtype=float)
        norm = np.linalg.norm(z, axis=1, keepdims=True)
        self._z.value = np.where(norm > 0, z / np.where(norm > 0, norm, 1.0), 0.0)
        self._v.value = np.asarray(speeds, dtype=float)
        if self.n_halfplanes:
            if G is None or h is None:
                raise ValueError(f"this step has {self.n_halfplanes} half-planes per pursuer: pass G and h")
            for i in range(self.n_pursuers):
                self._G[i].value = G[i]
                self._h[i].value = h[i]
        import cvxpy as cp

        try:
            self.problem.solve(solver=cp.CLARABEL, **_TIGHT)
        except cp.SolverError as exc:
            raise RuntimeError(f"the flux-step SOCP could not be solved: {exc}") from exc
        status = self.problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise InfeasibleStepError(
                "some pursuer has no velocity with |u| <= speed satisfying its half-plane constraints"
            )
        if status == cp.OPTIMAL_INACCURATE:
            warnings.warn("the flux-step SOCP was solved inaccurately", SolverAccuracyWarning, stacklevel=2)
        elif status != cp.OPTIMAL:
            raise RuntimeError(f"the flux-step SOCP ended with status {status!r}")
        return np.array(self._U.value)


def broadcast_halfplanes(halfplanes: tuple[Any, Any], n: int, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Broadcast ``(G, h)`` to per-pursuer arrays ``(N, m, d)``, ``(N, m)``.

    ``G`` of shape (m, d) (shared by all pursuers) or (N, m, d), ``h`` of
    shape (m,) or (N, m).
    """
    G, h = (np.asarray(a, dtype=float) for a in halfplanes)
    if G.ndim == 2:
        G = np.broadcast_to(G, (n, *G.shape))
    if h.ndim == 1:
        h = np.broadcast_to(h, (n, *h.shape))
    if G.ndim != 3 or G.shape[0] != n or G.shape[2] != d or h.shape != G.shape[:2]:
        raise ValueError(
            f"halfplanes must be (G, h) with G of shape (m, {d}) or ({n}, m, {d}) and h of shape "
            f"(m,) or ({n}, m); got {G.shape} and {h.shape}"
        )
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(h))):
        raise ValueError("halfplanes contain NaN or infinite entries")
    return G, h
