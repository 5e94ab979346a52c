"""A guarded policy: a fast nominal step, projected onto the moves that do not grow the area.

Each pursuer takes a nominal velocity ``u_i^nom`` (move-to-centroid of the
ordinary Voronoi cell of ``mu``, as :class:`pursuit.policies.PointVoronoiPolicy`)
and replaces it by the closest velocity that does not increase the
uncertainty-aware area ``A_E`` to first order:

.. math::  u_i = \\arg\\min_u |u - u_i^{nom}| \\quad\\text{s.t.}\\quad
           \\hat z_i^T u \\le -\\delta v_i,\\; |u| \\le v_i,\\; G_i u \\le h_i,

``z_i = dA_E/dp_i`` (the area flux, :meth:`pursuit.SafeReachableSet.flux`),
``\\hat z_i = z_i/|z_i|`` and ``delta`` in ``[0, 1]`` a demanded decrease rate
(``delta = 1`` leaves only ``u_i = -v_i \\hat z_i``, the paper's policy).
Then ``sum_i z_i^T u_i <= -delta sum_i v_i |z_i| <= 0``, and with the
estimate held fixed (between measurements) ``dA_E/dt <= 0`` (Theorem 1,
Lemma 1 for a moving ``mu``).  Each pursuer needs only its own ``z_i``.

The guarantee is first order: a move of length ``v dt`` changes the area
by ``dt sum_i z_i^T u_i + O(dt^2)``; use ``PursuitConfig.substeps`` to make
the second-order term small.  Measured (``benchmarks/compare_policies.py``):
in the unbounded plane the cell of a team moving to the centroid soon
becomes unbounded, where there is nothing to guard, so with ``decrease = 0``
the policy acts as move-to-centroid in most decisions; the
``capture_radius`` switch (demand the paper's step while the estimate is
large against the capture radius) is what recovers area_min's capture rate
at small capture radii.

Without half-planes the projection has a closed form
(:func:`project_ball_halfspace`); with them it is one parametrised cvxpy
SOCP for all pursuers (:class:`GuardStep`), built once and re-solved (DPP).
"""

from __future__ import annotations

import threading
import warnings
from typing import Any

import cvxpy as cp
import numpy as np

from setmem import Ellipsoid

from ._vocabulary import check_speed, check_speeds
from .cells import FluxMethod, check_flux_method
from .errors import InfeasibleStepError, InvalidConfigurationError, SolverAccuracyWarning
from .flux_step import ZERO_FLUX_RTOL, broadcast_halfplanes
from .policies import PointVoronoiPolicy, PurePursuitPolicy
from .protocols import Decision, Policy
from .reachable import SafeReachableSet

__all__ = ["NOMINALS", "GuardStep", "GuardedVoronoiPolicy", "project_ball_halfspace"]

#: Nominal policies by name: move-to-centroid of mu's Voronoi cell, or straight at mu.
NOMINALS = ("centroid", "pure_pursuit")
#: Clarabel tolerances of the projection SOCP.
_TIGHT = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)
#: A step longer than its bound by at most this (relative) is at full speed, not clipped.
SPEED_RTOL = 1e-12


def _unit_normals(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``z_i/|z_i|`` (0 where ``|z_i|`` is negligible, :data:`ZERO_FLUX_RTOL`) and which are defined."""
    norm = np.sqrt((z * z).sum(axis=1))
    big = norm > ZERO_FLUX_RTOL * max(float(norm.max(initial=0.0)), 1e-300)
    return np.where(big[:, None], z / np.where(big, norm, 1.0)[:, None], 0.0), big


def project_ball_halfspace(u_nom: Any, z: Any, speeds: Any, decrease: float = 0.0) -> np.ndarray:
    """Row-wise Euclidean projection onto ``{u : |u| <= v_i, zhat_i^T u <= -decrease v_i}``.

    Parameters
    ----------
    u_nom : array_like, shape (N, d)
        Points to project.
    z : array_like, shape (N, d)
        Half-space normals; a zero row (negligible, :data:`ZERO_FLUX_RTOL`)
        imposes no half-space: the row is only clipped to the ball.
    speeds : array_like, shape (N,)
        Ball radii ``v_i >= 0``.
    decrease : float
        ``delta`` in ``[0, 1]``; the half-space is ``zhat^T u <= -delta v``.

    Returns
    -------
    ndarray, shape (N, d)

    Notes
    -----
    The set ``C = B ∩ H`` is convex and nonempty (``-v zhat`` is in it).
    (1) If the projection onto the ball lies in ``H`` it is the projection
    onto ``C`` (``C ⊂ B``); (2) else if the projection onto ``H`` lies in the
    ball, likewise; (3) else both constraints are active at the optimum
    (KKT), and it is the point of the sphere ``|u| = v`` on the hyperplane
    ``zhat^T u = b`` nearest ``u_nom``: ``b zhat + sqrt(v^2 - b^2) t/|t|``
    with ``t`` the part of ``u_nom`` orthogonal to ``zhat``.
    """
    U = np.array(u_nom, dtype=float)
    n, defined = _unit_normals(np.asarray(z, dtype=float))
    v = np.asarray(speeds, dtype=float)
    if U.ndim != 2 or n.shape != U.shape or v.shape != U.shape[:1]:
        raise ValueError(
            f"need u_nom, z of one shape (N, d) and speeds (N,); got {U.shape}, {n.shape}, {v.shape}"
        )
    if not 0.0 <= decrease <= 1.0:
        raise ValueError(f"decrease must be in [0, 1], got {decrease!r}")
    b = -decrease * v
    norm = np.sqrt((U * U).sum(axis=1))
    over = norm > v * (1 + SPEED_RTOL)  # clip only beyond round-off: a nominal step at full speed is kept
    ball = U * np.where(over, v / np.where(over, norm, 1.0), 1.0)[:, None]  # (1)
    out = ball.copy()
    bad = defined & ((ball * n).sum(axis=1) > b)
    if not np.any(bad):
        return out
    Ub, nb, vb, bb = U[bad], n[bad], v[bad], b[bad]
    along = (Ub * nb).sum(axis=1)
    plane = Ub - (along - bb)[:, None] * nb  # (2)
    tangent = Ub - along[:, None] * nb
    tnorm = np.sqrt((tangent * tangent).sum(axis=1))
    tnorm_ok = tnorm > 1e-300
    # u_nom along the normal: every point of the circle is nearest; any orthogonal direction will do
    fallback_dir = _orthogonal(nb)
    w = np.where(tnorm_ok[:, None], tangent / np.where(tnorm_ok, tnorm, 1.0)[:, None], fallback_dir)
    circle = bb[:, None] * nb + np.sqrt(np.maximum(vb * vb - bb * bb, 0.0))[:, None] * w  # (3)
    in_ball = (plane * plane).sum(axis=1) <= vb * vb
    out[bad] = np.where(in_ball[:, None], plane, circle)
    return out


def _orthogonal(n: np.ndarray) -> np.ndarray:
    """A unit vector orthogonal to each unit row of ``n`` (M, d)."""
    e = np.zeros_like(n)
    e[np.arange(n.shape[0]), np.argmin(np.abs(n), axis=1)] = 1.0
    w = e - (e * n).sum(axis=1)[:, None] * n
    return w / np.linalg.norm(w, axis=1)[:, None]


class GuardStep:
    """The projection with half-planes: one parametrised SOCP for all pursuers (DPP).

    .. math::  \\min_{u_1..u_N} \\sum_i |u_i - u_i^{nom}|^2 \\quad\\text{s.t.}\\quad
               |u_i| \\le v_i,\\; \\hat z_i^T u_i \\le b_i,\\; G_i u_i \\le h_i .

    The problem separates by pursuer, so the sum gives every pursuer its own
    projection, to the solver's accuracy (about 1e-5: the square root of
    its gap tolerance).  One instance must not be solved by two threads at
    once.
    """

    def __init__(self, n_pursuers: int, dim: int, n_halfplanes: int) -> None:
        N, d, m = int(n_pursuers), int(dim), int(n_halfplanes)
        if N < 1 or d < 1 or m < 0:
            raise ValueError(f"need n_pursuers >= 1, dim >= 1, n_halfplanes >= 0; got {N}, {d}, {m}")
        self.shape = (N, d, m)
        self._U = cp.Variable((N, d))
        self._nom = cp.Parameter((N, d))
        self._n = cp.Parameter((N, d))
        self._b = cp.Parameter(N)
        self._v = cp.Parameter(N, nonneg=True)
        cons = [
            cp.norm(self._U, 2, axis=1) <= self._v,
            cp.sum(cp.multiply(self._n, self._U), axis=1) <= self._b,
        ]
        self._G = [cp.Parameter((m, d)) for _ in range(N)] if m else []
        self._h = [cp.Parameter(m) for _ in range(N)] if m else []
        cons += [self._G[i] @ self._U[i] <= self._h[i] for i in range(len(self._G))]
        objective = cp.Minimize(cp.sum_squares(self._U - self._nom))  # strongly convex: a unique minimiser
        self.problem = cp.Problem(objective, cons)
        assert self.problem.is_dpp()

    def solve(
        self,
        u_nom: np.ndarray,
        z: np.ndarray,
        speeds: np.ndarray,
        decrease: float = 0.0,
        G: np.ndarray | None = None,
        h: np.ndarray | None = None,
    ) -> np.ndarray:
        """The projected velocities, shape (N, d) (arguments as :func:`project_ball_halfspace`).

        Raises
        ------
        InfeasibleStepError
            When some pursuer has no admissible velocity (with ``decrease = 0``
            and ``h >= 0``, ``u = 0`` is always admissible).
        """
        n, _ = _unit_normals(np.asarray(z, dtype=float))
        v = np.asarray(speeds, dtype=float)
        self._nom.value, self._n.value = np.asarray(u_nom, dtype=float), n
        self._v.value, self._b.value = v, -decrease * v
        N, _, m = self.shape
        if m:
            if G is None or h is None:
                raise ValueError(f"this step has {m} half-planes per pursuer: pass G and h")
            for i in range(N):
                self._G[i].value, self._h[i].value = G[i], h[i]
        try:
            self.problem.solve(solver=cp.CLARABEL, **_TIGHT)
        except cp.SolverError as exc:
            raise RuntimeError(f"the guard projection SOCP could not be solved: {exc}") from exc
        status = self.problem.status
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise InfeasibleStepError("some pursuer has no velocity that keeps the area from growing")
        if status == cp.OPTIMAL_INACCURATE:
            warnings.warn(
                "the guard projection SOCP was solved inaccurately", SolverAccuracyWarning, stacklevel=2
            )
        elif status != cp.OPTIMAL:
            raise RuntimeError(f"the guard projection SOCP ended with status {status!r}")
        return np.array(self._U.value)


class GuardedVoronoiPolicy:
    """Move-to-centroid, guarded so that the uncertainty-aware area never grows (module docstring).

    Parameters
    ----------
    speed : float
        Common speed bound.
    speeds : array_like, shape (N,), optional
        Per-pursuer speed bounds (override ``speed``).
    nominal : {"centroid", "pure_pursuit"} or Policy
        The fast nominal step: move-to-centroid of ``mu``'s Voronoi cell
        (pure pursuit where that cell is unbounded), straight at ``mu``, or a
        policy object.
    decrease : float
        ``delta`` in ``[0, 1]``: demand ``zhat_i^T u_i <= -delta v_i``
        (0: only "do not increase"; 1: the paper's area-minimizing step).
    capture_radius : float, optional
        With ``uncertainty_ratio``: demand ``delta = 1`` (the paper's
        area-minimizing step) whenever the estimate's largest semi-axis is at
        least ``uncertainty_ratio * capture_radius`` -- where the uncertainty
        is comparable to the capture radius and ``mu`` is not good enough to
        aim at -- and ``decrease`` otherwise.  None: always ``decrease``.
    uncertainty_ratio : float
        > 0, default 0.1.
    halfplanes : (G, h), optional
        Extra constraints ``G_i u_i <= h_i`` (arena walls), ``G`` (m, d) or
        (N, m, d), ``h`` (m,) or (N, m); solved by :class:`GuardStep`.
    method : {"explicit", "implicit"}
        Flux formula (:meth:`pursuit.SafeReachableSet.flux`).

    Notes
    -----
    Where ``z_i`` is undefined:

    * a pursuer inside or on ``E`` has ``z_i = 0`` and keeps its nominal
      step: it bounds nothing, and ``V_E`` is an intersection over the
      pursuers, so wherever it moves it can only add a constraint — the
      area cannot grow (exactly, not only to first order);
    * the cell is unbounded (possible in the unbounded plane) or every
      pursuer is inside ``E``: the area is infinite, no move can increase
      it, every pursuer takes its nominal step and the decision reports
      ``fallback=True``;
    * two pursuers outside ``E`` coincide: the area is not differentiable
      there; nominal step, ``fallback=True``.

    The half-plane SOCP is owned by the instance (built on first use, with a
    lock); copies and pickles leave it behind and build their own.
    """

    name = "guarded_voronoi"

    def __init__(
        self,
        speed: float = 1.0,
        *,
        speeds: Any = None,
        nominal: str | Policy = "centroid",
        decrease: float = 0.0,
        capture_radius: float | None = None,
        uncertainty_ratio: float = 0.1,
        halfplanes: tuple[Any, Any] | None = None,
        method: FluxMethod = "explicit",
    ) -> None:
        self.speed = check_speed(speed)
        self.speeds = None if speeds is None else check_speeds(speeds)
        if isinstance(nominal, str) and nominal not in NOMINALS:
            raise ValueError(f"nominal must be one of {NOMINALS} or a policy, got {nominal!r}")
        if not (isinstance(nominal, str) or callable(nominal)):
            raise TypeError(f"nominal must be one of {NOMINALS} or a policy (a callable), got {nominal!r}")
        self.nominal = nominal
        if not (isinstance(decrease, (int, float)) and 0.0 <= float(decrease) <= 1.0):
            raise ValueError(f"decrease must be a number in [0, 1], got {decrease!r}")
        self.decrease = float(decrease)
        self.capture_radius = (
            None if capture_radius is None else check_speed(capture_radius, "capture_radius")
        )
        self.uncertainty_ratio = check_speed(uncertainty_ratio, "uncertainty_ratio")
        self.halfplanes = halfplanes
        self.method: FluxMethod = check_flux_method(method)  # type: ignore[assignment]
        self._step: GuardStep | None = None
        self._lock = threading.Lock()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_step=None, _lock=None)  # rebuilt where it is used
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, _lock=threading.Lock())

    def __repr__(self) -> str:
        args = [f"speed={self.speed}"] if self.speeds is None else [f"speeds={self.speeds.tolist()}"]
        args.append(f"nominal={self.nominal!r}")
        if self.decrease:
            args.append(f"decrease={self.decrease}")
        if self.capture_radius is not None:
            args.append(f"capture_radius={self.capture_radius}, uncertainty_ratio={self.uncertainty_ratio}")
        if self.halfplanes is not None:  # the shapes: the arrays would flood the repr
            G, h = self.halfplanes
            args.append(f"halfplanes=<G {np.shape(G)}, h {np.shape(h)}>")
        return f"{type(self).__name__}({', '.join(args)}, method={self.method!r})"

    def _speeds(self, n: int) -> np.ndarray:
        return np.full(n, self.speed) if self.speeds is None else check_speeds(self.speeds, n)

    def nominal_velocities(self, estimate: Ellipsoid, pursuers: np.ndarray) -> np.ndarray:
        """The nominal step ``u^nom``, shape (N, d), each within its speed bound."""
        P = np.asarray(pursuers, dtype=float)
        v = self._speeds(P.shape[0])
        if self.nominal == "centroid":
            part: Policy = PointVoronoiPolicy(speeds=v, on_unbounded=PurePursuitPolicy(speeds=v))
        elif self.nominal == "pure_pursuit":
            part = PurePursuitPolicy(speeds=v)
        else:
            part = self.nominal  # type: ignore[assignment]
        U = np.asarray(part(estimate, P), dtype=float)
        if U.shape != P.shape or not np.all(np.isfinite(U)):
            raise ValueError(f"the nominal policy returned velocities of shape {U.shape}; expected {P.shape}")
        return project_ball_halfspace(U, np.zeros_like(U), v)  # a user's nominal may be too fast

    def decide(self, estimate: Ellipsoid, pursuers: np.ndarray) -> Decision:
        """The guarded step, and the set it was guarded on (module and class docstrings)."""
        P = np.asarray(pursuers, dtype=float)
        U_nom = self.nominal_velocities(estimate, P)
        delta = self.decrease_for(estimate)
        try:
            S = SafeReachableSet(estimate, P)
        except InvalidConfigurationError:  # coincident pursuers outside E: the flux is undefined
            return Decision(self._constrained(U_nom, np.zeros_like(P), delta), None, True)
        if not S.bounded:
            U = self._constrained(U_nom, np.zeros_like(P), delta)
            return Decision(U, S if S.cell is not None else None, True)
        return Decision(self._constrained(U_nom, S.flux(method=self.method), delta), S, False)

    def decrease_for(self, estimate: Ellipsoid) -> float:
        """The decrease rate ``delta`` demanded on ``estimate`` (``capture_radius`` above)."""
        if self.capture_radius is None:
            return self.decrease
        semi_axis = float(np.sqrt(max(estimate.eig[0][-1], 0.0)))
        return 1.0 if semi_axis >= self.uncertainty_ratio * self.capture_radius else self.decrease

    def _constrained(self, U_nom: np.ndarray, z: np.ndarray, delta: float) -> np.ndarray:
        """Project ``U_nom`` onto the speed ball, the half-space of ``z`` and the half-planes.

        The closed form first: where it satisfies a pursuer's half-planes it
        is that pursuer's projection (the projection onto a superset that
        lies in the set); the SOCP only for the others.
        """
        N, d = U_nom.shape
        v = self._speeds(N)
        U = project_ball_halfspace(U_nom, z, v, delta)
        if self.halfplanes is None:
            return U
        G, h = broadcast_halfplanes(self.halfplanes, N, d)
        if np.all(np.einsum("nmd,nd->nm", G, U) <= h):
            return U
        with self._lock:
            step = self._step
            if step is None or step.shape != (N, d, G.shape[1]):
                step = self._step = GuardStep(N, d, G.shape[1])
            S = step.solve(U_nom, z, v, delta, G, h)
        ok = np.all(np.einsum("nmd,nd->nm", G, U) <= h, axis=1)
        return np.where(ok[:, None], U, S)

    def __call__(self, estimate: Ellipsoid, pursuers: np.ndarray) -> np.ndarray:
        """Velocities of the pursuers, shape (N, d): ``decide(...).velocities``."""
        return self.decide(estimate, np.asarray(pursuers, dtype=float)).velocities
