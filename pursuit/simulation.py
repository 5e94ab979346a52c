"""Closed-loop pursuit with a set-membership filter in the loop.

One step of length ``dt`` (paper Sections 4-5), from time ``t_j`` to ``t_{j+1}``:

1. the pursuers choose velocities from the shared estimate ``E_j`` alone;
2. the evader moves by its strategy (it sees everything exactly), the
   pursuers move (``substeps`` control steps of ``dt / substeps`` each, the
   estimate held fixed);
3. the filter predicts with the evader's reachable ball ``|w| <= v_e dt`` and
   updates with the new measurement(s) (:class:`~pursuit.sensing.Sensing`),
   giving ``E_{j+1}``;
4. capture when some pursuer is within ``capture_radius`` of the true evader.

Pursuers inside the current estimate do not bound the uncertainty-aware cell
(every point is as close to the estimate as to them); they head at the
estimate's centre, and the others act on the cell they bound.  When the cell
is unbounded the area-minimizing policy falls back to pure pursuit.

Theorem 1 is checked in discrete time at every step: the relative growth of
``A_E`` caused by the pursuers' move alone, with the estimate held fixed
(``area_increase``; expected <= 0 up to O(dt^2)).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from setmem import Ellipsoid, SetMembershipFilter

from .evaders import make_evader
from .policy import AreaMinimizingPolicy, PointVoronoiPolicy, PurePursuitPolicy
from .reachable import SafeReachableSet
from .sensing import Sensing

__all__ = ["FILTERS", "POLICIES", "EpisodeResult", "PursuitConfig", "make_policy", "simulate"]

POLICIES = ("area_min", "point_voronoi", "pure_pursuit")
FILTERS = ("volume", "trace", "sdp", "fused")


def make_policy(name, v_max=1.0):
    """A pursuer policy by name: the paper's ``area_min`` or a baseline."""
    if name == "area_min":
        return AreaMinimizingPolicy(v_max, on_unbounded="pure_pursuit")
    if name == "point_voronoi":
        return PointVoronoiPolicy(v_max, on_unbounded="pure_pursuit")
    if name == "pure_pursuit":
        return PurePursuitPolicy(v_max)
    raise ValueError(f"unknown policy {name!r}; choose from {POLICIES}")


@dataclass(frozen=True)
class PursuitConfig:
    """Settings of one episode (defaults: the paper's Section 5).

    Attributes
    ----------
    dt, pursuer_speed, evader_speed, capture_radius : float
    max_steps : int
        Step limit; an episode that reaches it is a timeout.
    filter : {"volume", "trace", "sdp", "fused"}
        Set-membership filter method; ``"fused"`` is one SDP per step for
        predict and update together.
    sensing : Sensing
    policy : str
        Pursuer policy name (see :data:`POLICIES`).
    fallback : {"point_voronoi", "pure_pursuit"}
        What the area-minimizing pursuers do when their cell is undefined
        (a pursuer inside the estimate) or unbounded.
    substeps : int
        Control steps per measurement interval: the pursuers (and the
        evader) re-plan every ``dt / substeps`` while the estimate is held
        fixed between two updates.  1 is the paper's setting; larger values
        approach the continuous-time control of Theorem 1 (the area's
        growth over one control step is O((dt/substeps)^2)).
    """

    dt: float = 1.0
    pursuer_speed: float = 1.0
    evader_speed: float = 1.0
    capture_radius: float = 5.0
    max_steps: int = 300
    filter: str = "volume"
    sensing: Sensing = field(default_factory=Sensing)
    policy: str = "area_min"
    substeps: int = 1
    fallback: str = "point_voronoi"

    def __post_init__(self):
        if not (isinstance(self.substeps, int) and self.substeps >= 1):
            raise ValueError(f"substeps must be an integer >= 1, got {self.substeps!r}")
        if not (isinstance(self.max_steps, int) and self.max_steps >= 1):
            raise ValueError(f"max_steps must be an integer >= 1, got {self.max_steps!r}")
        if self.filter not in FILTERS:
            raise ValueError(f"filter must be one of {FILTERS}, got {self.filter!r}")
        if self.policy not in POLICIES:
            raise ValueError(f"policy must be one of {POLICIES}, got {self.policy!r}")
        if self.fallback not in POLICIES[1:]:
            raise ValueError(f"fallback must be one of {POLICIES[1:]}, got {self.fallback!r}")
        for name in ("dt", "pursuer_speed", "capture_radius"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.evader_speed >= 0:
            raise ValueError(f"evader_speed must be >= 0, got {self.evader_speed}")

    def to_dict(self):
        return asdict(self)


def _cell(estimate, P, inside):
    """The safe-reachable set bounded by the pursuers outside the estimate, or None."""
    Q = P[~inside]
    if Q.shape[0] == 0:
        return None
    return SafeReachableSet(estimate, Q)


def pursuer_velocities(policy, estimate, P, fallback=None):
    """Velocities of all pursuers (module doc).

    The area-minimizing policy needs a bounded uncertainty-aware cell with
    every pursuer outside the estimate.  Otherwise (a pursuer inside the
    estimate, or the estimate not surrounded) ``fallback`` acts for all
    pursuers: by default move-to-centroid on the estimate's centre, itself
    falling back to pure pursuit when that cell is unbounded too.  The
    baseline policies act on all pursuers directly.

    Returns
    -------
    U : ndarray, shape (N, d)
    S : SafeReachableSet or None
        The cell of the pursuers outside the estimate (None if there are none).
    inside : ndarray of bool, shape (N,)
    used_fallback : bool
    """
    inside = estimate.contains(P, tol=1e-9)
    S = _cell(estimate, P, inside)
    if not isinstance(policy, AreaMinimizingPolicy):
        return policy(estimate, P), S, inside, False
    if S is not None and S.bounded and not np.any(inside):
        return policy.velocities(S), S, inside, False
    fallback = make_policy("point_voronoi", policy.v_max) if fallback is None else fallback
    return fallback(estimate, P), S, inside, True


@dataclass
class EpisodeResult:
    """Recorded arrays of one episode (``T`` steps, ``N`` pursuers, dimension ``d``).

    Attributes
    ----------
    t : (T+1,) times
    evader : (T+1, d) true evader positions
    pursuers : (T+1, N, d)
    center, shape : (T+1, d), (T+1, d, d) the estimate ``E(mu, Sigma)``
    area : (T+1,) uncertainty-aware cell area ``A_E`` (inf if unbounded)
    min_distance : (T+1,) smallest true pursuer-evader distance
    max_eig : (T+1,) largest eigenvalue of ``Sigma``
    inside : (T+1,) bool, truth inside the estimate
    area_increase : (T,) relative growth of ``A_E`` from the pursuers' move
        alone, estimate held fixed (nan where undefined)
    fallback : (T+1,) bool, the area-minimizing pursuers used their fallback
        (cell undefined or unbounded) for the move from this record
    captured : bool
    capture_time : float or None
    meta : dict (strategy, policy, config, seed, scenario index)
    """

    t: np.ndarray
    evader: np.ndarray
    pursuers: np.ndarray
    center: np.ndarray
    shape: np.ndarray
    area: np.ndarray
    min_distance: np.ndarray
    max_eig: np.ndarray
    inside: np.ndarray
    area_increase: np.ndarray
    captured: bool
    capture_time: float | None
    meta: dict = field(default_factory=dict)
    fallback: np.ndarray = None

    _ARRAYS = (
        "t", "evader", "pursuers", "center", "shape", "area", "min_distance", "max_eig", "inside", "area_increase",
        "fallback",
    )  # fmt: skip

    def __post_init__(self):
        if self.fallback is None:
            self.fallback = np.zeros(len(self.t), dtype=bool)

    @property
    def steps(self):
        return len(self.t) - 1

    @property
    def containment_violations(self):
        """Number of recorded times at which the truth was outside the estimate."""
        return int(np.sum(~self.inside))

    @property
    def max_area_increase(self):
        """Largest relative ``A_E`` growth from one pursuer move (Theorem 1 check)."""
        a = self.area_increase[~np.isnan(self.area_increase)]  # inf (a move that unbounds the cell) counts
        return float(a.max()) if a.size else float("nan")

    def estimate(self, j):
        """The estimate at record ``j`` as a :class:`setmem.Ellipsoid`."""
        return Ellipsoid(self.center[j], self.shape[j])

    def summary(self):
        """Scalars of the episode (JSON-ready)."""
        return {
            "captured": bool(self.captured),
            "capture_time": self.capture_time,
            "steps": self.steps,
            "containment_violations": self.containment_violations,
            "max_area_increase": self.max_area_increase,
            "fallback_fraction": float(np.mean(self.fallback)),
            **{k: v for k, v in self.meta.items() if k != "config"},
        }

    # -- export ------------------------------------------------------------------
    def to_dict(self):
        out = {k: getattr(self, k).tolist() for k in self._ARRAYS}
        out.update(captured=bool(self.captured), capture_time=self.capture_time, meta=self.meta)
        return out

    def to_json(self, path):
        Path(path).write_text(json.dumps(self.to_dict(), default=_json_default))

    def to_npz(self, path):
        np.savez_compressed(
            path,
            **{k: getattr(self, k) for k in self._ARRAYS},
            captured=self.captured,
            capture_time=np.nan if self.capture_time is None else self.capture_time,
            meta=json.dumps(self.meta, default=_json_default),
        )

    @classmethod
    def from_npz(cls, path):
        with np.load(path, allow_pickle=False) as z:
            ct = float(z["capture_time"])
            return cls(
                **{k: z[k] for k in cls._ARRAYS if k in z.files},
                captured=bool(z["captured"]),
                capture_time=None if np.isnan(ct) else ct,
                meta=json.loads(str(z["meta"])),
            )

    @classmethod
    def from_dict(cls, data):
        arrays = {
            k: np.asarray(data[k], dtype=bool if k in ("inside", "fallback") else float)
            for k in cls._ARRAYS
            if k in data
        }
        return cls(**arrays, captured=data["captured"], capture_time=data["capture_time"], meta=data["meta"])

    def plot(self, ax=None, snapshot=None, show_cell=True):
        """Trajectories and the estimate at ``snapshot`` (default: the last record)."""
        from .figures import plot_episode

        return plot_episode(self, ax=ax, snapshot=snapshot, show_cell=show_cell)


def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if hasattr(o, "__dataclass_fields__"):
        return asdict(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def simulate(scenario, strategy, config=None, rng=None, meta=None):
    """Run one episode.

    Parameters
    ----------
    scenario : pursuit.scenarios.Scenario
    strategy : str or evader object
        Evader strategy name (see :data:`pursuit.evaders.EVADERS`) or an
        object with ``velocity(evader, pursuers, rng)``.
    config : PursuitConfig, optional
    rng : numpy.random.Generator or seed
        Drives the evader's randomness and the measurement noise.
    meta : dict, optional
        Extra labels stored in the result.

    Returns
    -------
    EpisodeResult
    """
    cfg = PursuitConfig() if config is None else config
    rng = np.random.default_rng(rng)
    evader = make_evader(strategy, cfg.evader_speed) if isinstance(strategy, str) else strategy
    policy = make_policy(cfg.policy, cfg.pursuer_speed)
    fallback = make_policy(cfg.fallback, cfg.pursuer_speed)
    fused = cfg.filter == "fused"
    filt = SetMembershipFilter(scenario.estimate, method="sdp" if fused else cfg.filter)
    reach = Ellipsoid.ball(np.zeros(scenario.dim), cfg.evader_speed * cfg.dt)

    e = np.array(scenario.evader, dtype=float)
    P = np.array(scenario.pursuers, dtype=float)
    rec = {
        k: []
        for k in (
            "evader",
            "pursuers",
            "center",
            "shape",
            "area",
            "min_distance",
            "max_eig",
            "inside",
            "fallback",
        )
    }
    increases = []

    def record(area, used_fallback):
        E = filt.estimate
        rec["fallback"].append(bool(used_fallback))
        rec["evader"].append(e.copy())
        rec["pursuers"].append(P.copy())
        rec["center"].append(np.array(E.center))
        rec["shape"].append(np.array(E.shape))
        rec["area"].append(area)
        rec["min_distance"].append(float(np.min(np.linalg.norm(P - e, axis=1))))
        rec["max_eig"].append(float(E.eig[0][-1]))
        rec["inside"].append(bool(E.contains(e, tol=1e-9)))

    captured, capture_time = False, None
    h = cfg.dt / cfg.substeps
    U, S, inside, fb = pursuer_velocities(policy, filt.estimate, P, fallback)
    record(S.area if S is not None else np.inf, fb)
    if np.min(np.linalg.norm(P - e, axis=1)) <= cfg.capture_radius:
        captured, capture_time = True, 0.0  # the scenario starts captured
    for step in range(1, 0 if captured else cfg.max_steps + 1):
        growth = []
        for sub in range(1, cfg.substeps + 1):  # control between two measurements
            if sub > 1:
                U, S, inside, fb = pursuer_velocities(policy, filt.estimate, P, fallback)
            v = evader.velocity(e, P, rng)
            P_next = P + h * U
            growth.append(_area_increase(filt.estimate, S, inside, P_next))
            e = e + h * v
            P = P_next
            if np.min(np.linalg.norm(P - e, axis=1)) <= cfg.capture_radius:
                captured, capture_time = True, (step - 1) * cfg.dt + sub * h
                break
        increases.append(float(np.nanmax(growth)) if np.any(~np.isnan(growth)) else float("nan"))
        predicted = _predicted_for_bounds(filt.estimate, reach)
        measurements = cfg.sensing.measure(e, P, predicted, rng)
        if fused:
            filt.predict_update(reach, measurements)
        else:
            filt.predict(reach)
            filt.update(measurements)
        if captured:
            record(np.nan, False)
            break
        U, S, inside, fb = pursuer_velocities(policy, filt.estimate, P, fallback)
        record(S.area if S is not None else np.inf, fb)

    labels = {"strategy": getattr(evader, "name", str(strategy)), "policy": cfg.policy, "filter": cfg.filter}
    labels.update(meta or {})
    arrays = {k: np.array(v) for k, v in rec.items()}
    n = len(arrays["area"])
    t = np.arange(n) * cfg.dt
    if captured:
        t[-1] = capture_time  # the last record holds the state at capture (mid-interval with substeps)
    return EpisodeResult(
        t=t,
        area_increase=np.array(increases, dtype=float),
        captured=captured,
        capture_time=capture_time,
        meta=labels,
        **arrays,
    )


def _predicted_for_bounds(estimate, reach):
    """A cheap outer bound of the prediction, for the sensing model's noise bound only."""
    from setmem import minkowski_sum

    return minkowski_sum(estimate, reach, method="trace")


def _area_increase(estimate, S, inside, P_next):
    """Relative change of ``A_E`` when only the pursuers move (nan if undefined)."""
    if S is None or np.any(inside) or not S.bounded:
        return float("nan")
    if np.any(estimate.contains(P_next, tol=1e-9)):
        return float("nan")
    try:
        after = SafeReachableSet(estimate, P_next)
    except ValueError:  # e.g. two pursuers met
        return float("nan")
    if not after.bounded:
        return float("inf")
    return float((after.area - S.area) / S.area)


def with_overrides(config, **kw):
    """``config`` with some fields replaced (``dataclasses.replace``)."""
    return replace(config, **kw)
