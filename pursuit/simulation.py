"""Closed-loop pursuit with a set-membership filter in the loop.

One step of length ``dt`` (paper Sections 4-5), from time ``t_j`` to ``t_{j+1}``:

1. the pursuers choose velocities from the shared estimate ``E_j`` alone
   (the policy, :class:`pursuit.protocols.Policy`);
2. the evader moves by its strategy (it sees everything exactly,
   :class:`pursuit.protocols.Evader`), the pursuers move (``substeps``
   control steps of ``dt / substeps`` each, the estimate held fixed);
3. the filter predicts with the evader's reachable ball ``|w| <= v_e dt`` and
   updates with the new measurement(s) of the sensing model
   (:class:`pursuit.protocols.SensingModel`, by default
   :class:`~pursuit.sensing.Sensing`), giving ``E_{j+1}``;
4. capture when some pursuer is within ``capture_radius`` of the true evader.

With ``PursuitConfig(estimates="independent" | "neighbours")`` each pursuer
runs its own filter and decides on its own estimate (:mod:`pursuit.estimates`).

With ``PursuitConfig(arena=...)`` the agents live in a bounded convex arena:
every control step, each pursuer's and the evader's velocity is replaced by
the closest one that keeps it inside over ``dt / substeps`` (and no faster,
:func:`pursuit.confine.confine_velocities`; a no-op for the area policies,
whose SOCPs already respect the walls), policies and evaders made by name
know the walls, and every cell is ``V_E ∩ arena``.

The area-minimizing policy acts on the uncertainty-aware cell; where that
is undefined (a pursuer inside the estimate) or unbounded it acts through
its fallback (by default move-to-centroid on the estimate's centre, itself
falling back to pure pursuit).  Every record holds the measure of the cell
bounded by the pursuers outside the estimate.

Theorem 1 is checked in discrete time at every step: the relative growth of
``A_E`` caused by the pursuers' move alone, with the estimate held fixed
(``area_increase``; expected <= 0 up to O(dt^2)).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any, cast

import numpy as np
from numpy.linalg import norm

from setmem import Ellipsoid, minkowski_sum

from ._vocabulary import FILTERS, POLICIES, RngLike, as_rng, label_of
from .config import PursuitConfig
from .confine import confine_velocities
from .estimates import ESTIMATES, Plan, PursuerEstimates, recorded_plan, shared_plan
from .estimates import area_increase as _area_increase  # the loop's name for it (tests patch it)
from .evaders import as_evader
from .filters import make_filter
from .policies import CONTAINS_TOL
from .protocols import Evader, Filter
from .results import EpisodeResult

__all__ = ["ESTIMATES", "FILTERS", "POLICIES", "EpisodeResult", "EpisodeStepper", "PursuitConfig", "simulate"]

#: Evader speeds up to ``evader_speed * (1 + SPEED_RTOL)`` are within the configuration's bound.
SPEED_RTOL = 1e-12


_RECORDED = ("evader", "pursuers", "center", "shape", "area", "min_distance", "max_eig", "inside", "fallback")


class EpisodeStepper:
    """One running episode, advanced one measurement interval at a time (what :func:`simulate` runs).

    ``EpisodeStepper(scenario, evader, config, rng=seed)``, then ``step()``
    until ``done``, is ``simulate(scenario, evader, config, rng=seed)`` bit
    for bit; :meth:`result` gives its :class:`EpisodeResult`.  :meth:`step`
    may take the pursuers' and/or the evader's velocities from outside (a
    learning agent).  State: ``evader_position`` (d,), ``pursuer_positions``
    (N, d), ``filter.estimate``, ``steps`` (intervals done), ``capture_time``; with
    per-pursuer estimates ``filter`` is a :class:`pursuit.estimates.PursuerEstimates`.

    Parameters
    ----------
    scenario, evader, config, rng
        As in :func:`simulate`; ``evader`` None: every :meth:`step` is given
        the evader's velocity (labelled ``"external"``).
    record : bool
        Keep :func:`simulate`'s records (at most two cell constructions per
        step); False: the state only, the policy asked only when used.
    """

    def __init__(
        self,
        scenario: Any,
        evader: str | Evader | None,
        config: PursuitConfig | None = None,
        *,
        rng: RngLike = 0,
        record: bool = True,
    ) -> None:
        cfg = self.config = PursuitConfig() if config is None else config
        self.rng = as_rng(rng)
        self.arena = cfg.resolve_arena(scenario.dim)
        self.policy = copy.deepcopy(cfg.make_policy(self.arena))
        made = None if evader is None else as_evader(evader, cfg.evader_speed, arena=self.arena)
        self.evader = copy.deepcopy(made)
        speed = getattr(self.evader, "speed", None)
        if isinstance(speed, (int, float)) and speed > cfg.evader_speed * (1 + SPEED_RTOL):
            raise ValueError(
                f"the evader's speed {speed} exceeds the configuration's evader_speed {cfg.evader_speed}: "
                "the filter's prediction would not contain its motion"
            )
        self.sensing = copy.deepcopy(cfg.sensing)
        self.filter: Filter | PursuerEstimates = make_filter(cfg.filter, scenario.estimate)
        if cfg.estimates != "shared":  # one filter per pursuer
            self.filter = PursuerEstimates(
                cfg.filter, scenario.estimate, len(scenario.pursuers), cfg.estimates
            )
        self.reach = Ellipsoid.ball(np.zeros(scenario.dim), cfg.evader_speed * cfg.dt)
        self.evader_position = np.array(scenario.evader, dtype=float)
        self.pursuer_positions = np.array(scenario.pursuers, dtype=float)
        _check_inside(self.arena, self.evader_position, self.pursuer_positions)
        self.recording, self.steps = bool(record), 0
        self.records: dict[str, list[Any]] = {k: [] for k in _RECORDED}
        self.increases: list[float] = []
        self._plan: Plan | None = None
        self._moved_distance = self.distance()  # of the current positions (they change in _interval only)
        if self.recording:
            self._record(self.plan())
        self.capture_time = 0.0 if self._moved_distance <= cfg.capture_radius else None  # starts captured

    @property
    def captured(self) -> bool:
        """Some pursuer is within ``capture_radius`` of the evader."""
        return self.capture_time is not None

    @property
    def done(self) -> bool:
        """Captured, or ``max_steps`` intervals done (a timeout): :meth:`step` may not be called again."""
        return self.captured or self.steps >= self.config.max_steps

    def plan(self) -> Plan:
        """The policy's decision on the current state (asked once per state, then kept)."""
        self._plan = self._plan if self._plan is not None else self._decide()
        return self._plan

    def policy_velocities(self) -> np.ndarray:
        """The library policy's velocities for the current state, shape (N, d) (a copy)."""
        return np.array(self.plan().velocities)

    def _decide(self, given: Any = None) -> Plan:
        """The policy's plan, or one of velocities ``given`` from outside (checked: (N, d), finite)."""
        estimate, P = self.filter.estimate, self.pursuer_positions
        if given is not None:
            U = np.array(given, dtype=float)
            if U.shape != P.shape or not np.all(np.isfinite(U)):
                raise ValueError(f"pursuer velocities must be finite, of shape {P.shape}; got {given!r}")
            if self.recording:
                return recorded_plan(U, estimate, P, self.arena, False)
            return Plan(U, None, np.zeros(P.shape[0], dtype=bool), False)  # nothing recorded: no cell needed
        if isinstance(self.filter, PursuerEstimates):
            return self.filter.plan(self.policy, P, self.arena)
        return shared_plan(self.policy, estimate, P, self.arena)

    def step(self, pursuer_velocities: Any = None, evader_velocity: Any = None) -> None:
        """Advance one measurement interval (steps 1-4 of the module docstring).

        ``pursuer_velocities`` (N, d) and ``evader_velocity`` (d,), when
        given, are held through the interval (the evader's within
        ``config.evader_speed``, else a ``ValueError``: the filter's prediction
        must contain its motion); by default the policy's (re-planned at every
        substep, as in :func:`simulate`) and the evader strategy's.
        """
        if self.done:
            raise RuntimeError(f"the episode is over ({'captured' if self.captured else 'timeout'})")
        plan = self.plan() if pursuer_velocities is None else self._decide(pursuer_velocities)
        self.steps += 1
        self.capture_time = self._interval(plan, lambda: self._decide(pursuer_velocities), evader_velocity)
        self._filter_step()
        self._plan = None
        if self.recording:
            self._record(None if self.captured else self.plan())

    def _record(self, plan: Plan | None) -> None:
        """Append the current state; ``plan`` None at capture (no cell: area nan)."""
        E, rec = self.filter.estimate, self.records
        area = float("nan") if plan is None else plan.measure
        e, P, fallback = self.evader_position, self.pursuer_positions, plan is not None and plan.fallback
        row = [e.copy(), P.copy(), np.array(E.center), np.array(E.shape), area, self._moved_distance]
        row += [float(E.eig[0][-1]), bool(E.contains(e, tol=CONTAINS_TOL)), fallback]
        for key, value in zip(_RECORDED, row, strict=True):
            rec[key].append(value)

    def distance(self) -> float:
        """Smallest true pursuer-evader distance."""
        D = self.pursuer_positions - self.evader_position
        return float(np.sqrt(np.add.reduce(D * D, axis=1)).min())  # np.linalg.norm(D, axis=1), bit for bit

    def _evader_velocity(self, given: Any, h: float) -> np.ndarray:
        """The evader's velocity (given, else its strategy's), checked: shape (d,), finite; confined.

        An evader with ``uses_estimate = True`` is also given the pursuers'
        current estimate: ``evader(position, pursuers, rng, estimate=E)``.
        """
        e, P, vmax = self.evader_position, self.pursuer_positions, self.config.evader_speed * (1 + SPEED_RTOL)
        if given is None and self.evader is None:
            raise ValueError("this episode has no evader strategy: pass step(..., evader_velocity=...)")
        if given is None:
            ev = cast(Evader, self.evader)
            extra = {"estimate": self.filter.estimate} if getattr(ev, "uses_estimate", False) is True else {}
            given_or_own = ev(e, P, self.rng, **extra)
        else:
            given_or_own = given
        v = np.array(given_or_own, float)
        if v.shape != e.shape or not np.all(np.isfinite(v)) or (given is not None and norm(v) > vmax):
            who = "the given evader velocity" if given is not None else f"evader {label_of(self.evader)}"
            raise ValueError(f"{who} is {v!r}; expected a finite velocity of shape {e.shape}, |v| <= {vmax}")
        return v if self.arena is None else confine_velocities(self.arena, e, v, h)

    def _interval(self, plan: Plan, replan: Callable[[], Plan], evader_velocity: Any) -> float | None:
        """Move through the current interval (control substeps); the capture time or None."""
        cfg = self.config
        h = cfg.dt / cfg.substeps
        growth, hit = [], None
        for sub in range(1, cfg.substeps + 1):  # control between two measurements
            if sub > 1:
                plan = replan()
            v = self._evader_velocity(evader_velocity, h)
            U = plan.velocities
            if self.arena is not None:  # every velocity kept inside the walls (pursuit.confine)
                U = confine_velocities(self.arena, self.pursuer_positions, U, h)
            P_next = self.pursuer_positions + h * U
            if self.recording:
                growth.append(_area_increase(self.filter.estimate, plan, P_next, arena=self.arena))
            self.evader_position = self.evader_position + h * v
            self.pursuer_positions = P_next
            self._moved_distance = self.distance()
            if self._moved_distance <= cfg.capture_radius:
                hit = (self.steps - 1) * cfg.dt + sub * h
                break
        if self.recording:
            self.increases.append(float(np.nanmax(growth)) if np.any(~np.isnan(growth)) else float("nan"))
        return hit

    def _filter_step(self) -> None:
        """Measure (noise bounds from a cheap outer bound of the prediction), predict, update."""
        if isinstance(self.filter, PursuerEstimates):
            self.filter.step(self.sensing, self.evader_position, self.pursuer_positions, self.reach, self.rng)
            return
        predicted = minkowski_sum(self.filter.estimate, self.reach, method="trace")
        measurements = self.sensing.measure(self.evader_position, self.pursuer_positions, predicted, self.rng)
        self.filter.predict(self.reach)
        self.filter.update(measurements)

    def result(self, meta: dict[str, Any] | None = None) -> EpisodeResult:
        """The recorded episode so far, labelled (needs ``record=True``)."""
        if not self.recording:
            raise RuntimeError("this episode was run with record=False: it has no records")
        cfg = self.config
        strategy = "external" if self.evader is None else label_of(self.evader)
        labels: dict[str, Any] = {
            "strategy": strategy,
            "policy": label_of(cfg.policy),
            "filter": label_of(cfg.filter),
            "capture_radius": cfg.capture_radius,  # the figures draw it
        }
        if isinstance(self.filter, PursuerEstimates):  # per-pursuer containment, see pursuit.estimates
            labels["estimates"] = cfg.estimates
            labels["estimate_violations"] = self.filter.violations.tolist()
            labels["neighbours_undefined"] = self.filter.undefined
        labels.update(meta or {})
        arrays = {k: np.array(v) for k, v in self.records.items()}
        t = np.arange(len(arrays["area"])) * cfg.dt
        if (
            self.capture_time is not None
        ):  # the last record: the state at capture (mid-interval with substeps)
            t[-1] = self.capture_time
        return EpisodeResult(
            t=t,
            area_increase=np.array(self.increases, dtype=float),
            captured=self.capture_time is not None,
            capture_time=self.capture_time,
            meta=labels,
            **arrays,
        )


def _check_inside(arena: Any, evader: np.ndarray, pursuers: np.ndarray) -> None:
    """A clear error when an agent starts outside the arena (by more than round-off)."""
    if arena is None:
        return
    tol = 1e-9 * (1.0 + float(np.abs(arena.offsets).max()))
    if not arena.contains(evader, tol):
        raise ValueError(f"the evader starts at {evader.tolist()}, outside the arena {arena!r}")
    out = np.flatnonzero(~np.asarray(arena.contains(pursuers, tol)))
    if out.size:
        raise ValueError(
            f"pursuers {out.tolist()} start outside the arena {arena!r}: {pursuers[out].tolist()}"
        )


def simulate(
    scenario: Any,
    evader: str | Evader,
    config: PursuitConfig | None = None,
    *,
    rng: RngLike = 0,
    meta: dict[str, Any] | None = None,
) -> EpisodeResult:
    """Run one episode.

    Parameters
    ----------
    scenario : pursuit.scenarios.Scenario
    evader : str or Evader
        Evader strategy name (see :data:`pursuit.evaders.EVADERS`) or an
        evader object, ``evader(position, pursuers, rng) -> velocity``.
    config : PursuitConfig, optional
    rng : int or numpy.random.Generator
        Drives the evader's randomness and the measurement noise (default
        seed 0).
    meta : dict, optional
        Extra labels stored in the result.

    Returns
    -------
    EpisodeResult
        The policy, evader and sensing objects are deep-copied for the
        episode, so state they keep does not leak into the next.
    """
    cfg = PursuitConfig() if config is None else config
    gen = as_rng(rng)
    ep = EpisodeStepper(scenario, evader, cfg, rng=gen)
    while not ep.done:
        ep.step()
    return ep.result(meta)
