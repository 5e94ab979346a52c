"""Pursuit policies: ``policy(estimate, pursuers) -> velocities (N, d)``, ``|u_i| <= v_i``.

* :class:`AreaMinimizingPolicy` (the paper's, eq. 2): ``u_i = -v_i z_i/|z_i|``
  with ``z_i = dA/dp_i`` the area flux of the uncertainty-aware
  safe-reachable set; with extra linear constraints (arena walls) each
  pursuer solves ``min z_i^T u s.t. |u| <= v_i, G_i u <= h_i`` (SOCP,
  :class:`pursuit.flux_step.FluxStep`).  Where the set is undefined (a
  pursuer inside the estimate) or unbounded it acts through its
  ``fallback`` policy.
* :class:`PointVoronoiPolicy` (refs [1, 2]): treat ``mu`` as the exact evader
  position and move to the centroid of the shared edge/face of its ordinary
  Voronoi cell (:func:`pursuit.voronoi.voronoi_facets`).
* :class:`PurePursuitPolicy`: head straight at ``mu``.

In a bounded arena (``arena=``, :class:`pursuit.arena.Arena`, with ``dt``
the control step) the area policy acts on ``V_E ∩ arena`` (always bounded)
with the walls' velocity constraints ``G u_i <= (h - G p_i)/dt`` in its
SOCP, and point Voronoi on ``mu``'s Voronoi cell clipped to the arena
(:func:`pursuit.arena_cells.clipped_voronoi_facets`); the loop confines
every other velocity (:mod:`pursuit.confine`).

Every policy takes ``speed=`` (one bound for all pursuers) or ``speeds=``
(one per pursuer, overriding ``speed``), and implements
:class:`pursuit.protocols.DecidingPolicy`: ``decide(estimate, pursuers)``
returns a :class:`~pursuit.protocols.Decision` with the velocities, the cell
it acted on and whether it fell back.

Theorem 1: with ``Sigma`` fixed and ``mu`` moving at speed ``<= v``, the
area-minimizing policy gives ``dA/dt = sum_i z_i^T u_i + (dA/dmu)^T v
<= -sum_i |z_i| v + |sum_i z_i| v <= 0`` (Lemma 1 and the triangle
inequality).
"""

from __future__ import annotations

import threading
from typing import Any, NoReturn, cast

import numpy as np

from setmem import Ellipsoid

from ._vocabulary import POLICIES, check_choice, check_speed, check_speeds, label_of
from .arena_cells import clipped_voronoi_facets, pursuers_inside, reachable_set, wall_halfplanes
from .cells import FluxMethod, check_flux_method
from .errors import UnboundedCellError
from .flux_step import FluxStep, broadcast_halfplanes, steer_against
from .protocols import Decision, Policy, decide
from .reachable import SafeReachableSet
from .voronoi import voronoi_facets

__all__ = [
    "CONTAINS_TOL",
    "AreaMinimizingPolicy",
    "PointVoronoiPolicy",
    "PurePursuitPolicy",
    "decide",
    "make_policy",
    "outside_cell",
]

#: A pursuer is inside the estimate when ``estimate.contains(p, tol=CONTAINS_TOL)``.
CONTAINS_TOL = 1e-9


def outside_cell(
    estimate: Ellipsoid, pursuers: np.ndarray, arena: Any = None
) -> tuple[SafeReachableSet | None, np.ndarray]:
    """The safe-reachable set bounded by the pursuers outside the estimate, and who is inside.

    Pursuers inside the estimate do not bound the uncertainty-aware cell
    (every point is as close to the estimate as to them).  With an
    ``arena`` the set is ``V_E ∩ arena``.

    Returns
    -------
    cell : SafeReachableSet or None
        None when every pursuer is inside.
    inside : ndarray of bool, shape (N,)
    """
    inside = pursuers_inside(estimate, pursuers, CONTAINS_TOL)
    outside = pursuers[~inside]
    return (reachable_set(estimate, outside, arena) if outside.shape[0] else None), inside


class _SpeedPolicy:
    """Speed bounds (``speed`` or per-pursuer ``speeds``) and the ``__call__`` of every policy."""

    name = "policy"

    def __init__(self, speed: float = 1.0, *, speeds: Any = None) -> None:
        self.speed = check_speed(speed)
        self.speeds = None if speeds is None else check_speeds(speeds)

    def _speeds(self, n: int) -> np.ndarray:
        """The speed bound of each of ``n`` pursuers, shape (n,)."""
        if self.speeds is None:
            return np.full(n, self.speed)
        return check_speeds(self.speeds, n)

    def decide(self, estimate: Ellipsoid, pursuers: np.ndarray) -> Decision:  # pragma: no cover
        raise NotImplementedError

    def __call__(self, estimate: Ellipsoid, pursuers: np.ndarray) -> np.ndarray:
        """Velocities of the pursuers, shape (N, d): ``decide(...).velocities``."""
        return self.decide(estimate, np.asarray(pursuers, dtype=float)).velocities

    def _repr_args(self) -> list[str]:
        """The constructor arguments shown by ``repr``."""
        if self.speeds is None:
            return [f"speed={self.speed}"]
        # speed still sets the speed of a fallback given by name
        return [f"speed={self.speed}"] * (self.speed != 1.0) + [f"speeds={self.speeds.tolist()}"]

    def __repr__(self) -> str:
        return f"{type(self).__name__}({', '.join(self._repr_args())})"


def _part_repr(part: Policy | None, speed: float) -> str:
    """A sub-policy in a ``repr``: its name if ``make_policy(name, speed)`` builds the same, else its repr."""
    name = getattr(part, "name", None)
    if isinstance(name, str) and name in POLICIES and repr(make_policy(name, speed)) == repr(part):
        return repr(name)
    text = repr(part)
    return f"<{label_of(part)}>" if " at 0x" in text else text  # a user's function or object


def _checked_fallback(
    fallback: Policy | str | None, speed: float, arena: Any = None, dt: float = 1.0
) -> Policy | None:
    """A fallback policy: None, a policy name (made with ``speed``, in ``arena``) or a callable."""
    if fallback is None:
        return None
    if isinstance(fallback, str):
        return make_policy(fallback, speed, arena=arena, dt=dt)
    if not callable(fallback):
        raise TypeError(f"a fallback must be a policy (a callable), a policy name or None, got {fallback!r}")
    return fallback


class PurePursuitPolicy(_SpeedPolicy):
    """Head straight at the estimate's centre: ``u_i = v_i (mu - p_i)/|mu - p_i|``."""

    name = "pure_pursuit"

    def decide(self, estimate: Ellipsoid, pursuers: np.ndarray) -> Decision:
        P = np.asarray(pursuers, dtype=float)
        return Decision(steer_against(P - estimate.center, self._speeds(P.shape[0])))


class PointVoronoiPolicy(_SpeedPolicy):
    """Baseline of refs [1, 2]: ``mu`` taken as the exact evader position.

    Each pursuer sharing a facet with the ordinary Voronoi cell of ``mu``
    moves at full speed towards that facet's centroid (move-to-centroid,
    paper Example 1); a pursuer sharing no facet heads at ``mu``.

    Parameters
    ----------
    speed : float
    speeds : array_like, shape (N,), optional
    on_unbounded : policy, policy name or None
        Acts where the Voronoi cell of ``mu`` is unbounded; None raises
        :class:`UnboundedCellError` there.  This switch is part of the
        baseline's rule, so its decisions report ``fallback=False`` (the
        published baselines count no fallbacks).
    arena : pursuit.arena.Arena, optional
        The cell is clipped to the arena: always bounded, so
        ``on_unbounded`` acts only where the cell misses the arena (``mu``
        far outside it); the walls own the rest of its boundary.
    """

    name = "point_voronoi"

    def __init__(
        self,
        speed: float = 1.0,
        *,
        speeds: Any = None,
        on_unbounded: Policy | str | None = None,
        arena: Any = None,
    ) -> None:
        super().__init__(speed, speeds=speeds)
        self.arena = arena
        self.on_unbounded = _checked_fallback(on_unbounded, self.speed)

    def _repr_args(self) -> list[str]:
        args = [*super()._repr_args(), f"on_unbounded={_part_repr(self.on_unbounded, self.speed)}"]
        return args + [f"arena={self.arena!r}"] * (self.arena is not None)

    def decide(self, estimate: Ellipsoid, pursuers: np.ndarray) -> Decision:
        P = np.asarray(pursuers, dtype=float)
        mu = estimate.center
        if self.arena is None:
            bounded, measure, centroid = voronoi_facets(mu, P)
        else:
            bounded, measure, centroid = clipped_voronoi_facets(mu, P, self.arena)
        if not bounded:
            if self.on_unbounded is None:
                raise UnboundedCellError(
                    "the Voronoi cell of the estimate's centre is unbounded, so the policy is undefined "
                    "(give it on_unbounded='pure_pursuit')"
                )
            return Decision(np.asarray(self.on_unbounded(estimate, P), dtype=float))
        target = np.where(measure[:, None] > 0, centroid, mu)
        return Decision(steer_against(P - target, self._speeds(P.shape[0])))


def _unbounded() -> NoReturn:
    raise UnboundedCellError(
        "the safe-reachable set is unbounded, so the policy is undefined "
        "(give it a fallback, e.g. fallback='pure_pursuit')"
    )


class AreaMinimizingPolicy(_SpeedPolicy):
    """The paper's uncertainty-aware area-minimizing policy.

    Parameters
    ----------
    speed : float
        Common speed bound.
    speeds : array_like, shape (N,), optional
        Per-pursuer speed bounds (override ``speed``).
    halfplanes : (G, h), optional
        Extra linear constraints ``G_i u_i <= h_i`` on the velocities, ``G``
        of shape (m, d) (shared) or (N, m, d), ``h`` of shape (m,) or (N, m).
        Solved by :class:`pursuit.flux_step.FluxStep`.
    fallback : policy, policy name or None
        Acts for all pursuers when a pursuer is inside the estimate or the
        safe-reachable set is unbounded.  None: pursuers inside the estimate
        head at ``mu`` and the others follow the flux; an unbounded set
        raises :class:`UnboundedCellError`.
    method : {"explicit", "implicit"}
        Flux formula (:meth:`pursuit.SafeReachableSet.flux`).
    arena : pursuit.arena.Arena, optional
        The pursuers live in it: the set is ``V_E ∩ arena`` (always bounded;
        the walls carry no flux) and each pursuer's step also satisfies its
        wall constraints ``G u_i <= (h - G p_i)/dt`` (stacked with
        ``halfplanes``).  A fallback given by name is made in the arena too.
    dt : float
        The control step the wall constraints hold over (> 0).

    Notes
    -----
    ``u_i = -v_i z_i / |z_i|``, ``z_i = dA/dp_i``; a pursuer with zero flux
    (owning no boundary) gets zero velocity.  With constraints the closed
    form is kept for every pursuer whose closed-form step satisfies them
    (the minimiser over a superset that lies in the set), and the SOCP is
    solved only otherwise.  With ``halfplanes`` the
    instance owns one :class:`~pursuit.flux_step.FluxStep` (built on first
    use for the pursuer count, re-solved afterwards) and a lock, so calls
    from several threads are serialised.  Copies and pickles (process-pool
    workers) leave both behind and build their own.
    """

    name = "area_min"

    def __init__(
        self,
        speed: float = 1.0,
        *,
        speeds: Any = None,
        halfplanes: tuple[Any, Any] | None = None,
        fallback: Policy | str | None = None,
        method: FluxMethod = "explicit",
        arena: Any = None,
        dt: float = 1.0,
    ) -> None:
        super().__init__(speed, speeds=speeds)
        self.halfplanes = halfplanes
        self.arena, self.dt = arena, check_speed(dt, "dt")
        self.fallback = _checked_fallback(fallback, self.speed, arena, self.dt)
        self.method = cast(FluxMethod, check_flux_method(method))
        self._step: FluxStep | None = None
        self._lock = threading.Lock()

    def _repr_args(self) -> list[str]:
        args = [*super()._repr_args(), f"fallback={_part_repr(self.fallback, self.speed)}"]
        if self.halfplanes is not None:  # the shapes: the arrays would flood the repr
            G, h = self.halfplanes
            args.append(f"halfplanes=<G {np.shape(G)}, h {np.shape(h)}>")
        if self.arena is not None:
            args.append(f"arena={self.arena!r}, dt={self.dt}")
        return [*args, f"method={self.method!r}"]

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_step=None, _lock=None)  # rebuilt where it is used
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state, _lock=threading.Lock())

    def decide(self, estimate: Ellipsoid, pursuers: np.ndarray) -> Decision:
        """The area-minimizing step, or the fallback's where the rule does not apply.

        With a fallback, it acts for all pursuers when one is inside the
        estimate or the cell is unbounded (the published setting).  Without
        one, pursuers inside the estimate (which bound nothing) head at
        ``mu``, staying inside the convex estimate, so the others' step
        keeps ``dA/dt <= 0``; an unbounded cell raises.
        """
        P = np.asarray(pursuers, dtype=float)
        cell, inside = outside_cell(estimate, P, self.arena)
        if cell is not None and cell.bounded and not np.any(inside):
            return Decision(self.velocities(cell), cell, False)
        if self.fallback is not None:
            return Decision(np.asarray(self.fallback(estimate, P), dtype=float), cell, True)
        S = reachable_set(estimate, P, self.arena)  # the pursuers inside bound nothing: zero flux
        if not S.bounded:
            _unbounded()
        U = np.array(self.velocities(S))
        inside = S.inside
        U[inside] = steer_against(P[inside] - estimate.center, self._speeds(P.shape[0])[inside])
        return Decision(U, S, False)

    def velocities(self, S: SafeReachableSet) -> np.ndarray:
        """Velocities for an already built :class:`SafeReachableSet`, shape (N, d).

        An unbounded set is handed to the fallback (or raises without one).
        """
        speeds = self._speeds(S.pursuers.shape[0])
        if not S.bounded:
            if self.fallback is None:
                _unbounded()
            return np.asarray(self.fallback(S.estimate, np.asarray(S.pursuers)), dtype=float)
        z = S.flux(method=self.method)
        return self._constrained(steer_against(z, speeds), np.asarray(S.pursuers), z)

    def _constrained(self, U: np.ndarray, P: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The closed-form steps ``U`` (N, d), replaced by the SOCP's where they break a constraint."""
        N, d = P.shape
        if self.halfplanes is None and self.arena is None:
            return U
        if self.arena is None:
            G, h = broadcast_halfplanes(cast(tuple[Any, Any], self.halfplanes), N, d)
        else:
            G, h = wall_halfplanes(self.arena, P, self.dt, self.halfplanes)
        ok = np.all(np.einsum("nmd,nd->nm", G, U) <= h, axis=1)
        if np.all(ok):
            return U
        with self._lock:
            step = self._step
            if step is None or step.shape != (N, d, G.shape[1]):
                step = self._step = FluxStep(N, d, G.shape[1])
            S = step.solve(z, self._speeds(N), G, h)
        return np.where(ok[:, None], U, S)


def make_policy(
    name: str,
    speed: float = 1.0,
    *,
    fallback: Policy | str = "point_voronoi",
    capture_radius: float | None = None,
    arena: Any = None,
    dt: float = 1.0,
) -> Policy:
    """A pursuer policy by name (:data:`pursuit._vocabulary.POLICIES`), as the loop uses it.

    ``area_min`` acts through ``fallback`` (a policy or a name; default
    move-to-centroid) where its cell is undefined or unbounded;
    ``point_voronoi`` falls back to pure pursuit where the Voronoi cell of
    ``mu`` is unbounded; ``pure_pursuit`` is always defined;
    ``guarded_voronoi`` is :class:`pursuit.guarded.GuardedVoronoiPolicy`
    (in the plane: move-to-centroid projected onto the moves that do not
    grow the uncertainty-aware area, ``capture_radius`` turning on its
    switch to the paper's step while the estimate is large against it; in an
    arena, where its cell is always bounded: straight at ``mu``, projected
    the same way, without the switch); ``sensing_aware`` is
    :class:`pursuit.sensing_aware.SensingAwarePolicy` with its default noise
    model (``PursuitConfig.make_policy`` builds it from the config's sensing).

    ``arena`` (an :class:`pursuit.arena.Arena` or None) and ``dt`` (the
    control step): the area policies act on ``V_E ∩ arena`` with the walls
    in their SOCPs, point Voronoi on the clipped cell; pure pursuit ignores
    the walls (the loop confines its velocities, :mod:`pursuit.confine`).
    """
    check_choice(name, POLICIES, "policy")
    if name == "area_min":
        return AreaMinimizingPolicy(speed, fallback=fallback, arena=arena, dt=dt)
    if name == "point_voronoi":
        return PointVoronoiPolicy(speed, on_unbounded=PurePursuitPolicy(speed), arena=arena)
    if name == "guarded_voronoi":
        from .guarded import GuardedVoronoiPolicy  # lazy: pursuit.guarded imports this module

        if arena is not None:  # V_E ∩ arena is always bounded: the guard acts in every decision
            return GuardedVoronoiPolicy(speed, nominal="pure_pursuit", arena=arena, dt=dt)
        return GuardedVoronoiPolicy(speed, capture_radius=capture_radius, arena=arena, dt=dt)
    if name == "sensing_aware":
        from .sensing_aware import SensingAwarePolicy  # lazy: pursuit.sensing_aware imports this module

        return SensingAwarePolicy(speed, arena=arena, dt=dt)
    return PurePursuitPolicy(speed)
