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
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any, cast

import numpy as np
from numpy.linalg import norm

from setmem import Ellipsoid, minkowski_sum

from ._vocabulary import FALLBACKS, FILTERS, POLICIES, RngLike, as_rng, check_choice, label_of
from .estimates import ESTIMATES, Plan, PursuerEstimates, check_estimates, shared_plan
from .estimates import area_increase as _area_increase  # the loop's name for it (tests patch it)
from .evaders import as_evader
from .filters import filter_factory, make_filter
from .policies import CONTAINS_TOL, make_policy, outside_cell
from .protocols import Evader, Filter, FilterFactory, Policy, SensingModel
from .results import EpisodeResult
from .sensing import Sensing

__all__ = ["ESTIMATES", "FILTERS", "POLICIES", "EpisodeResult", "EpisodeStepper", "PursuitConfig", "simulate"]

#: Evader speeds up to ``evader_speed * (1 + SPEED_RTOL)`` are within the configuration's bound.
SPEED_RTOL = 1e-12


def _check_part(value: Any, names: tuple[str, ...], what: str, interface: str) -> None:
    """A name among ``names`` or a callable, else a clear error."""
    if isinstance(value, str):
        check_choice(value, names, what)
    elif not callable(value):
        raise TypeError(
            f"{what} must be a name in {names} or {interface}, got {type(value).__name__} {value!r}"
        )


@dataclass(frozen=True)
class PursuitConfig:
    """Settings of one episode (defaults: the paper's Section 5).

    Attributes
    ----------
    dt, pursuer_speed, evader_speed, capture_radius : float
        ``pursuer_speed`` is the speed of the policies made by name;
        ``evader_speed`` that of evaders made by name and the radius per
        unit time of the filter's prediction ball.
    max_steps : int
        Step limit; an episode that reaches it is a timeout.
    filter : str or callable
        A name in :data:`FILTERS` (see :mod:`pursuit.filters`) or a factory
        ``prior -> filter`` (:data:`pursuit.protocols.FilterFactory`).
    sensing : SensingModel
        Measurement model (:class:`pursuit.sensing.Sensing` or any object
        with its ``measure`` method).
    policy : str or Policy
        A name in :data:`POLICIES` or a policy object (used as it is, with
        its own speed and fallback).
    fallback : str or Policy
        What a named ``area_min`` policy does when its cell is undefined (a
        pursuer inside the estimate) or unbounded: ``"point_voronoi"``,
        ``"pure_pursuit"`` or a policy object.
    substeps : int
        Control steps per measurement interval: the pursuers (and the
        evader) re-plan every ``dt / substeps`` while the estimate is held
        fixed between two updates.  1 is the paper's setting; larger values
        approach the continuous-time control of Theorem 1 (the area's
        growth over one control step is O((dt/substeps)^2)).
    estimates : {"shared", "independent", "neighbours"}
        One shared filter (the paper), or one per pursuer from its own
        sensor, optionally fusing its neighbours' (:mod:`pursuit.estimates`).
    """

    dt: float = 1.0
    pursuer_speed: float = 1.0
    evader_speed: float = 1.0
    capture_radius: float = 5.0
    max_steps: int = 300
    filter: str | FilterFactory = "volume"
    sensing: SensingModel = field(default_factory=Sensing)
    policy: str | Policy = "area_min"
    substeps: int = 1
    fallback: str | Policy = "point_voronoi"
    estimates: str = "shared"

    def __post_init__(self) -> None:
        for name in ("substeps", "max_steps"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        filter_factory(self.filter)  # a name or a callable factory
        _check_part(
            self.policy, POLICIES, "policy", "a policy(estimate, pursuers) -> velocities (a callable)"
        )
        _check_part(self.fallback, FALLBACKS, "fallback", "a policy (a callable)")
        if not callable(getattr(self.sensing, "measure", None)):
            raise TypeError(
                "sensing must have a method measure(evader, pursuers, predicted, rng) -> measurements, "
                f"got {type(self.sensing).__name__}"
            )
        for name in ("dt", "pursuer_speed", "capture_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.evader_speed >= 0:
            raise ValueError(f"evader_speed must be >= 0, got {self.evader_speed}")
        check_estimates(self.estimates, self.sensing)

    def make_policy(self) -> Policy:
        """The pursuers' policy: made by name (with the fallback), or the policy object."""
        if isinstance(self.policy, str):
            return make_policy(
                self.policy, self.pursuer_speed, fallback=self.fallback, capture_radius=self.capture_radius
            )
        return self.policy

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings; parts given as objects appear by their labels."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "sensing" and is_dataclass(value) and not isinstance(value, type):
                out[f.name] = {g.name: getattr(value, g.name) for g in fields(value)}
            elif f.name in ("filter", "sensing", "policy", "fallback"):
                out[f.name] = label_of(value)
            else:
                out[f.name] = value
        return out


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
        Keep :func:`simulate`'s records (one or two cell constructions per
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
        self.policy = copy.deepcopy(cfg.make_policy())
        self.evader = None if evader is None else copy.deepcopy(as_evader(evader, cfg.evader_speed))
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
        self.recording, self.steps = bool(record), 0
        self.records: dict[str, list[Any]] = {k: [] for k in _RECORDED}
        self.increases: list[float] = []
        self._plan: Plan | None = None
        if self.recording:
            self._record(self.plan())
        self.capture_time = 0.0 if self.distance() <= cfg.capture_radius else None  # starts captured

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
            no_cell = (None, np.zeros(P.shape[0], dtype=bool))  # nothing recorded: no cell needed
            return Plan(U, *(outside_cell(estimate, P) if self.recording else no_cell), False)
        if isinstance(self.filter, PursuerEstimates):
            return self.filter.plan(self.policy, P)
        return shared_plan(self.policy, estimate, P)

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
        area = float("nan") if plan is None else float("inf") if plan.cell is None else plan.cell.measure
        e, P, fallback = self.evader_position, self.pursuer_positions, plan is not None and plan.fallback
        row = [e.copy(), P.copy(), np.array(E.center), np.array(E.shape), area, self.distance()]
        row += [float(E.eig[0][-1]), bool(E.contains(e, tol=CONTAINS_TOL)), fallback]
        for key, value in zip(_RECORDED, row, strict=True):
            rec[key].append(value)

    def distance(self) -> float:
        """Smallest true pursuer-evader distance."""
        return float(np.min(np.linalg.norm(self.pursuer_positions - self.evader_position, axis=1)))

    def _evader_velocity(self, given: Any) -> np.ndarray:
        """The evader's velocity (given, else its strategy's), checked: shape (d,), finite."""
        e, P, vmax = self.evader_position, self.pursuer_positions, self.config.evader_speed * (1 + SPEED_RTOL)
        if given is None and self.evader is None:
            raise ValueError("this episode has no evader strategy: pass step(..., evader_velocity=...)")
        v = np.array(given if given is not None else cast(Evader, self.evader)(e, P, self.rng), float)
        if v.shape != e.shape or not np.all(np.isfinite(v)) or (given is not None and norm(v) > vmax):
            who = "the given evader velocity" if given is not None else f"evader {label_of(self.evader)}"
            raise ValueError(f"{who} is {v!r}; expected a finite velocity of shape {e.shape}, |v| <= {vmax}")
        return v

    def _interval(self, plan: Plan, replan: Callable[[], Plan], evader_velocity: Any) -> float | None:
        """Move through the current interval (control substeps); the capture time or None."""
        cfg = self.config
        h = cfg.dt / cfg.substeps
        growth, hit = [], None
        for sub in range(1, cfg.substeps + 1):  # control between two measurements
            if sub > 1:
                plan = replan()
            v = self._evader_velocity(evader_velocity)
            P_next = self.pursuer_positions + h * plan.velocities
            if self.recording:
                growth.append(_area_increase(self.filter.estimate, plan, P_next))
            self.evader_position = self.evader_position + h * v
            self.pursuer_positions = P_next
            if self.distance() <= cfg.capture_radius:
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
