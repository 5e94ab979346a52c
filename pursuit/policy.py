"""Pursuit policies: ``policy(estimate, pursuers) -> velocities (N, d)``, ``|u_i| <= v_i``.

* :class:`AreaMinimizingPolicy` (the paper's, eq. 2): ``u_i = -v_i z_i/|z_i|``
  with ``z_i = dA/dp_i`` the area flux of the uncertainty-aware
  safe-reachable set; with extra linear constraints (arena walls) each
  pursuer solves ``min z_i^T u s.t. |u| <= v_i, G_i u <= h_i`` (SOCP).
* :class:`PointVoronoiPolicy` (refs [1, 2]): treat ``mu`` as the exact evader
  position and move to the centroid of the shared edge/face of its ordinary
  Voronoi cell.
* :class:`PurePursuitPolicy`: head straight at ``mu``.

Theorem 1: with ``Sigma`` fixed and ``mu`` moving at speed ``<= v_max``, the
area-minimizing policy gives ``dA/dt = sum_i z_i^T u_i + (dA/dmu)^T v
<= -sum_i |z_i| v_max + |sum_i z_i| v_max <= 0`` (Lemma 1 and the triangle
inequality).
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

from .errors import InfeasibleStepError, UnboundedCellError
from .reachable import SafeReachableSet

__all__ = [
    "AreaMinimizingPolicy",
    "FluxStep",
    "InfeasibleStepError",
    "PointVoronoiPolicy",
    "PurePursuitPolicy",
]

#: A flux with norm below this (times the largest flux norm) gives zero velocity.
ZERO_FLUX_RTOL = 1e-14
#: Clarabel tolerances: the optimum of a linear objective over a ball is only
#: as accurate as the gap, so ask for a tight one.
_TIGHT = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)


def _check_speed(v_max):
    v = float(v_max)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"v_max must be finite and > 0, got {v_max!r}")
    return v


def _speeds(speeds, v_max, n):
    if speeds is None:
        return np.full(n, v_max)
    s = np.asarray(speeds, dtype=float)
    if s.shape != (n,) or not np.all(np.isfinite(s)) or np.any(s < 0):
        raise ValueError(f"speeds must be {n} finite non-negative numbers, got {speeds!r}")
    return s


def steer_against(z, speeds):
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
    """

    def __init__(self, n_pursuers, dim, n_halfplanes=0):
        N, d, m = int(n_pursuers), int(dim), int(n_halfplanes)
        if N < 1 or d < 1 or m < 0:
            raise ValueError(f"need n_pursuers >= 1, dim >= 1, n_halfplanes >= 0; got {N}, {d}, {m}")
        self.n_pursuers, self.dim, self.n_halfplanes = N, d, m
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

    def solve(self, z, speeds, G=None, h=None):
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
        """
        z = np.asarray(z, dtype=float)
        norm = np.linalg.norm(z, axis=1, keepdims=True)
        self._z.value = np.where(norm > 0, z / np.where(norm > 0, norm, 1.0), 0.0)
        self._v.value = np.asarray(speeds, dtype=float)
        if self.n_halfplanes:
            for i in range(self.n_pursuers):
                self._G[i].value = G[i]
                self._h[i].value = h[i]
        try:
            self.problem.solve(solver=cp.CLARABEL, **_TIGHT)
        except cp.SolverError as exc:
            raise RuntimeError(f"the flux-step SOCP could not be solved: {exc}") from exc
        status = self.problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise InfeasibleStepError(
                "some pursuer has no velocity with |u| <= v_max satisfying its half-plane constraints"
            )
        if status == cp.OPTIMAL_INACCURATE:
            warnings.warn("the flux-step SOCP was solved inaccurately", RuntimeWarning, stacklevel=2)
        elif status != cp.OPTIMAL:
            raise RuntimeError(f"the flux-step SOCP ended with status {status!r}")
        return np.array(self._U.value)


def _halfplanes(halfplanes, n, d):
    """Broadcast ``(G, h)`` to per-pursuer arrays ``(N, m, d)``, ``(N, m)``."""
    G, h = halfplanes
    G = np.asarray(G, dtype=float)
    h = np.asarray(h, dtype=float)
    if G.ndim == 2:
        G = np.broadcast_to(G, (n,) + G.shape)
    if h.ndim == 1:
        h = np.broadcast_to(h, (n,) + h.shape)
    if G.ndim != 3 or G.shape[0] != n or G.shape[2] != d or h.shape != G.shape[:2]:
        raise ValueError(
            f"halfplanes must be (G, h) with G of shape (m, {d}) or ({n}, m, {d}) and h of shape "
            f"(m,) or ({n}, m); got {G.shape} and {h.shape}"
        )
    if not (np.all(np.isfinite(G)) and np.all(np.isfinite(h))):
        raise ValueError("halfplanes contain NaN or infinite entries")
    return G, h


class _Policy:
    on_unbounded_choices = ("raise", "pure_pursuit")

    def __init__(self, v_max, on_unbounded="raise"):
        self.v_max = _check_speed(v_max)
        if on_unbounded not in self.on_unbounded_choices:
            raise ValueError(f"on_unbounded must be one of {self.on_unbounded_choices}, got {on_unbounded!r}")
        self.on_unbounded = on_unbounded

    def _fallback(self, estimate, pursuers, speeds):
        if self.on_unbounded == "raise":
            raise UnboundedCellError(
                "the safe-reachable set is unbounded, so the policy is undefined "
                "(use on_unbounded='pure_pursuit' to head at the estimate instead)"
            )
        return PurePursuitPolicy(self.v_max)._velocities(estimate.center, pursuers, speeds)


class AreaMinimizingPolicy(_Policy):
    """The paper's uncertainty-aware area-minimizing policy.

    Parameters
    ----------
    v_max : float
        Common speed bound.
    halfplanes : (G, h), optional
        Extra linear constraints ``G_i u_i <= h_i`` on the velocities, ``G``
        of shape (m, d) (shared) or (N, m, d), ``h`` of shape (m,) or (N, m).
        Solved by :class:`FluxStep` (built once per pursuer count).
    speeds : array_like, shape (N,), optional
        Per-pursuer speed bounds (override ``v_max``).
    on_unbounded : {"raise", "pure_pursuit"}
        What to do when the set is unbounded (flux undefined).

    Notes
    -----
    ``u_i = -v_i z_i / |z_i|``, ``z_i = dA/dp_i``; a pursuer with zero flux
    (owning no boundary) gets zero velocity.  The last set is kept in
    ``last_set`` for inspection.
    """

    def __init__(self, v_max=1.0, halfplanes=None, speeds=None, on_unbounded="raise", method="explicit"):
        super().__init__(v_max, on_unbounded)
        self.halfplanes = halfplanes
        self.speeds = None if speeds is None else np.asarray(speeds, dtype=float)
        self.method = method
        self._step = None
        self.last_set = None

    def __call__(self, estimate, pursuers):
        S = SafeReachableSet(estimate, pursuers)
        return self.velocities(S)

    def velocities(self, S):
        """Velocities for an already built :class:`SafeReachableSet`, shape (N, d)."""
        self.last_set = S
        N, d = S.pursuers.shape
        speeds = _speeds(self.speeds, self.v_max, N)
        if not S.bounded:
            return self._fallback(S.estimate, S.pursuers, speeds)
        z = S.flux(method=self.method)
        if self.halfplanes is None:
            return steer_against(z, speeds)
        G, h = _halfplanes(self.halfplanes, N, d)
        step = self._step
        if step is None or (step.n_pursuers, step.dim, step.n_halfplanes) != (N, d, G.shape[1]):
            step = self._step = FluxStep(N, d, G.shape[1])
        return step.solve(z, speeds, G, h)


class PurePursuitPolicy(_Policy):
    """Head straight at the estimate's centre: ``u_i = v (mu - p_i)/|mu - p_i|``."""

    def __init__(self, v_max=1.0):
        super().__init__(v_max)

    def __call__(self, estimate, pursuers):
        P = np.asarray(pursuers, dtype=float)
        return self._velocities(estimate.center, P, np.full(P.shape[0], self.v_max))

    @staticmethod
    def _velocities(mu, P, speeds):
        return steer_against(P - mu, speeds)


def voronoi_facets(mu, P):
    """Shared facets of the ordinary Voronoi cell of ``mu`` against points ``P``.

    Returns
    -------
    bounded : bool
    measure : ndarray, shape (N,)
        Length (2-D) or area (3-D) of the facet shared with each pursuer (0 if none).
    centroid : ndarray, shape (N, d)
        Centroid of each facet (``mu`` where there is none).
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

    mu = np.asarray(mu, dtype=float)
    P = np.asarray(P, dtype=float)
    N, d = P.shape
    A = P - mu
    b = 0.5 * (np.sum(P * P, axis=1) - mu @ mu)  # A x <= b  <=>  closer to mu than to p_i
    measure = np.zeros(N)
    centroid = np.tile(mu, (N, 1))
    # bounded iff the normals surround the origin strictly
    if N <= d:
        return False, measure, centroid
    try:
        hull = ConvexHull(A / np.linalg.norm(A, axis=1)[:, None])
    except QhullError:
        return False, measure, centroid
    if not np.all(hull.equations[:, -1] < -1e-12):
        return False, measure, centroid
    V = HalfspaceIntersection(np.column_stack([A, -b]), mu).intersections
    size = 1.0 + float(np.abs(V).max())
    for i in range(N):
        nrm = np.linalg.norm(A[i])
        pts = V[np.abs(V @ A[i] - b[i]) <= 1e-9 * nrm * size]
        if d == 2:
            if len(pts) >= 2:
                j = np.argmax(np.linalg.norm(pts - pts[0], axis=1))
                measure[i] = np.linalg.norm(pts[j] - pts[0])
                centroid[i] = 0.5 * (pts[0] + pts[j])
            continue
        if len(pts) < 3:
            continue
        # order the face's vertices by angle in its plane, fan-triangulate
        nvec = A[i] / nrm
        e1 = np.cross(nvec, [1.0, 0.0, 0.0] if abs(nvec[0]) < 0.9 else [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nvec, e1)
        m = pts.mean(axis=0)
        ang = np.arctan2((pts - m) @ e2, (pts - m) @ e1)
        pts = pts[np.argsort(ang)]
        nxt = np.roll(pts, -1, axis=0)
        tri = 0.5 * np.linalg.norm(np.cross(pts - m, nxt - m), axis=1)
        if tri.sum() <= 0:
            continue
        measure[i] = tri.sum()
        centroid[i] = (tri[:, None] * (m + pts + nxt) / 3.0).sum(axis=0) / tri.sum()
    return True, measure, centroid


class PointVoronoiPolicy(_Policy):
    """Baseline of refs [1, 2]: ``mu`` taken as the exact evader position.

    Each pursuer sharing a facet with the ordinary Voronoi cell of ``mu``
    moves at full speed towards that facet's centroid (move-to-centroid,
    paper Example 1); a pursuer sharing no facet heads at ``mu``.

    Parameters
    ----------
    v_max : float
    on_unbounded : {"raise", "pure_pursuit"}
    """

    def __init__(self, v_max=1.0, on_unbounded="raise"):
        super().__init__(v_max, on_unbounded)

    def __call__(self, estimate, pursuers):
        P = np.asarray(pursuers, dtype=float)
        mu = estimate.center
        speeds = np.full(P.shape[0], self.v_max)
        bounded, measure, centroid = voronoi_facets(mu, P)
        if not bounded:
            return self._fallback(estimate, P, speeds)
        target = np.where(measure[:, None] > 0, centroid, mu)
        return steer_against(P - target, speeds)
