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

First order (``PursuitConfig.substeps`` shrinks the ``O(dt^2)`` term). Measured
(``benchmarks/compare_guarded.py``, 20 episodes, scenario seed 2026 / episode seed 7, variants tuned
on 1000 / 1): in the plane the cell is unbounded in 45-93 % of decisions, the guard is idle there,
and the ``capture_radius`` switch (the paper's step while the estimate is large) is what recovers
area_min's capture rate at small capture radii. In an arena the cell is always bounded (0 %
fallback) and the switch only slows the team to area_min's pace (square:80, f 0.4 / r_cap 5: median
59.5 against point Voronoi's 17). There the best rule was ``nominal="pure_pursuit"``,
``decrease=0``: straight at ``mu`` minus the component that would grow ``A_E`` (the guard, not the
nominal, keeps the gaps closed). Square:80, 20/20 captured in every cell: f 0.4 / r_cap 5, median
18.5 (area_max; point Voronoi 17, area_min 60.5) and 16.5 (random_walk; 14.5, and 183 with 17/20); f
0.1 / r_cap 1: 25 and 17.5 (34.5, 19.5; 30.5, 20.5); r_cap 2: 22 and 16 (26, 16; 23.5, 17). It
misses the 1.1x time target against the random walk at f 0.4 (1.14x). In the plane it falls back in
96-97 % of decisions, so ``make_policy`` uses it only in an arena and keeps the switch in the plane.
``schedule="ramp"`` and ``nominal="safe_centroid"`` were slower (tuning seed).

Without half-planes the projection has a closed form
(:func:`project_ball_halfspace`); with them it is one parametrised cvxpy
SOCP for all pursuers (:class:`GuardStep`), built once and re-solved (DPP).
"""

from __future__ import annotations

import threading
import warnings
from typing import Any, cast

import numpy as np

from setmem import Ellipsoid

from ._vocabulary import check_speed, check_speeds
from .arena_cells import reachable_set, wall_halfplanes
from .cells import FluxMethod, check_flux_method
from .confine import _unit_normals, project_ball_halfspace, project_ball_polyhedron
from .errors import InfeasibleStepError, InvalidConfigurationError, SolverAccuracyWarning
from .flux_step import broadcast_halfplanes, steer_against
from .policies import PointVoronoiPolicy, PurePursuitPolicy
from .protocols import Decision, Policy

__all__ = ["NOMINALS", "GuardStep", "GuardedVoronoiPolicy", "project_ball_halfspace"]

#: Nominal policies by name: move-to-centroid of mu's Voronoi cell, straight at mu, or move to the
#: centroid of one's own piece of the uncertainty-aware cell's boundary.
NOMINALS = ("centroid", "pure_pursuit", "safe_centroid")
#: How the demanded rate follows the estimate's size against the capture radius.
SCHEDULES = ("switch", "ramp")
#: Clarabel tolerances of the projection SOCP.
_TIGHT = dict(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9)


def piece_centroids(S: Any, mu: np.ndarray) -> np.ndarray:
    """Centroid of each pursuer's part of ``S``'s boundary, shape (N, d); ``mu`` for non-owners.

    The part's elements (segments in 2-D, triangles in 3-D), over all its
    pieces (an owner may hold several arcs; walls, owners < 0, are left
    out), weighted by their length or area: ``c_i = sum_e |e| m_e / sum_e |e|``,
    ``m_e`` the element's vertex mean.
    """
    N, d = S.pursuers.shape
    weight, moment = np.zeros(N), np.zeros((N, d))
    for piece in S.pieces():
        X = piece.vertices[piece.elements]  # (M, d, d): the vertices of each element
        if piece.owner < 0 or len(X) == 0:
            continue
        if d == 2:
            w = np.linalg.norm(X[:, 1] - X[:, 0], axis=1)
        else:
            w = 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
        weight[piece.owner] += w.sum()
        moment[piece.owner] += (w[:, None] * X.mean(axis=1)).sum(axis=0)
    out = np.tile(np.asarray(mu, dtype=float), (N, 1))
    has = weight > 0
    out[has] = moment[has] / weight[has, None]
    return out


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
        import cvxpy as cp  # here, not at the top: `import pursuit` stays light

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
        decrease: Any = 0.0,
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
        self._v.value, self._b.value = v, -np.asarray(decrease, dtype=float) * v
        N, _, m = self.shape
        if m:
            if G is None or h is None:
                raise ValueError(f"this step has {m} half-planes per pursuer: pass G and h")
            for i in range(N):
                self._G[i].value, self._h[i].value = G[i], h[i]
        import cvxpy as cp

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
    nominal : {"centroid", "pure_pursuit", "safe_centroid"} or Policy
        The fast nominal step: move-to-centroid of ``mu``'s Voronoi cell
        (pure pursuit where that cell is unbounded), straight at ``mu``,
        full speed at the centroid of the pursuer's own piece of the
        uncertainty-aware cell's boundary (:func:`piece_centroids`; the
        ``"centroid"`` step where that cell is unbounded or undefined), or a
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
    schedule : {"switch", "ramp"}
        With ``capture_radius``: ``"switch"`` as above; ``"ramp"`` demands
        ``delta = max(decrease, min(1, a / (uncertainty_ratio * capture_radius)))``
        (``a`` the largest semi-axis), continuous in ``a``.  Any ``delta >= 0``
        keeps Theorem 1's guarantee.
    halfplanes : (G, h), optional
        Extra constraints ``G_i u_i <= h_i`` (arena walls), ``G`` (m, d) or
        (N, m, d), ``h`` (m,) or (N, m); solved by :class:`GuardStep`.
    method : {"explicit", "implicit"}
        Flux formula (:meth:`pursuit.SafeReachableSet.flux`).
    arena : pursuit.arena.Arena, optional
        The pursuers live in it: the guard acts on ``V_E ∩ arena`` (always
        bounded, so never the unbounded case below), the nominal step is
        move-to-centroid of ``mu``'s Voronoi cell clipped to the arena, and
        each pursuer's wall constraints ``G u_i <= (h - G p_i)/dt`` join
        ``halfplanes``.
    dt : float
        The control step the wall constraints hold over (> 0).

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
        schedule: str = "switch",
        halfplanes: tuple[Any, Any] | None = None,
        method: FluxMethod = "explicit",
        arena: Any = None,
        dt: float = 1.0,
    ) -> None:
        self.speed = check_speed(speed)
        self.arena, self.dt = arena, check_speed(dt, "dt")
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
        if schedule not in SCHEDULES:
            raise ValueError(f"schedule must be one of {SCHEDULES}, got {schedule!r}")
        self.schedule = schedule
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
            if self.schedule != "switch":
                args.append(f"schedule={self.schedule!r}")
        if self.halfplanes is not None:  # the shapes: the arrays would flood the repr
            G, h = self.halfplanes
            args.append(f"halfplanes=<G {np.shape(G)}, h {np.shape(h)}>")
        if self.arena is not None:
            args.append(f"arena={self.arena!r}, dt={self.dt}")
        return f"{type(self).__name__}({', '.join(args)}, method={self.method!r})"

    def _speeds(self, n: int) -> np.ndarray:
        return np.full(n, self.speed) if self.speeds is None else check_speeds(self.speeds, n)

    def nominal_velocities(self, estimate: Ellipsoid, pursuers: np.ndarray) -> np.ndarray:
        """The nominal step ``u^nom``, shape (N, d), each within its speed bound."""
        P = np.asarray(pursuers, dtype=float)
        v = self._speeds(P.shape[0])
        if self.nominal in ("centroid", "safe_centroid"):  # safe_centroid's stand-in (decide)
            pure = PurePursuitPolicy(speeds=v)
            part: Policy = PointVoronoiPolicy(speeds=v, on_unbounded=pure, arena=self.arena)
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
        delta = self.decrease_for(estimate)
        try:
            S = reachable_set(estimate, P, self.arena)
        except InvalidConfigurationError:  # coincident pursuers outside E: the flux is undefined
            U_nom = self.nominal_velocities(estimate, P)
            return Decision(self._constrained(U_nom, np.zeros_like(P), delta, P), None, True)
        if self.nominal == "safe_centroid" and S.bounded:
            target = piece_centroids(S, estimate.center)
            U_nom = steer_against(P - target, self._speeds(P.shape[0]))
        else:
            U_nom = self.nominal_velocities(estimate, P)
        if not S.bounded:
            U = self._constrained(U_nom, np.zeros_like(P), delta, P)
            return Decision(U, S if S.cell is not None else None, True)
        return Decision(self._constrained(U_nom, S.flux(method=self.method), delta, P), S, False)

    def decrease_for(self, estimate: Ellipsoid) -> float:
        """The decrease rate ``delta`` demanded on ``estimate`` (``capture_radius`` above)."""
        if self.capture_radius is None:
            return self.decrease
        ratio = float(np.sqrt(max(estimate.eig[0][-1], 0.0))) / (self.uncertainty_ratio * self.capture_radius)
        if self.schedule == "ramp":
            return max(self.decrease, min(1.0, ratio))
        return 1.0 if ratio >= 1.0 else self.decrease

    def _constrained(self, U_nom: np.ndarray, z: np.ndarray, delta: float, P: np.ndarray) -> np.ndarray:
        """Project ``U_nom`` onto the speed ball, the half-space of ``z``, the half-planes (walls at ``P``).

        The closed form first: where it satisfies a pursuer's half-planes it
        is that pursuer's projection (the projection onto a superset that
        lies in the set); the SOCP only for the others.  In an arena the
        demanded rate is cut to what the walls allow (:meth:`_achievable`).
        """
        N, d = U_nom.shape
        v = self._speeds(N)
        if self.halfplanes is None and self.arena is None:
            return project_ball_halfspace(U_nom, z, v, delta)
        if self.arena is None:
            G, h = broadcast_halfplanes(cast(tuple[Any, Any], self.halfplanes), N, d)
        else:
            G, h = wall_halfplanes(self.arena, P, self.dt, self.halfplanes)
        delta = self._achievable(z, v, delta, G, h)
        U = project_ball_halfspace(U_nom, z, v, delta)
        if np.all(np.einsum("nmd,nd->nm", G, U) <= h):
            return U
        with self._lock:
            step = self._step
            if step is None or step.shape != (N, d, G.shape[1]):
                step = self._step = GuardStep(N, d, G.shape[1])
            S = step.solve(U_nom, z, v, delta, G, h)
        ok = np.all(np.einsum("nmd,nd->nm", G, U) <= h, axis=1)
        return np.where(ok[:, None], U, S)

    @staticmethod
    def _achievable(z: np.ndarray, v: np.ndarray, delta: float, G: np.ndarray, h: np.ndarray) -> Any:
        """Per-pursuer rates ``delta_i = min(delta, -zhat_i^T q_i / v_i)`` that the walls leave feasible.

        ``q_i`` is the feasible velocity nearest the paper's step ``-v_i
        zhat_i`` (:func:`pursuit.confine.project_ball_polyhedron`); a
        projection onto a convex set holding 0 has ``zhat^T q <= -|q|^2/v <= 0``,
        so the demand stays "do not increase" and is always feasible.
        Needs ``h >= 0``; otherwise ``delta`` is kept.
        """
        n, defined = _unit_normals(z)
        if delta == 0.0 or np.any(h < 0):
            return delta
        out = np.full(z.shape[0], float(delta))
        for i in np.flatnonzero(defined & (v > 0)):
            q = project_ball_polyhedron(-v[i] * n[i], v[i], G[i], h[i])
            out[i] = min(delta, max(0.0, -float(n[i] @ q) / v[i]))
        return out

    def __call__(self, estimate: Ellipsoid, pursuers: np.ndarray) -> np.ndarray:
        """Velocities of the pursuers, shape (N, d): ``decide(...).velocities``."""
        return self.decide(estimate, np.asarray(pursuers, dtype=float)).velocities
