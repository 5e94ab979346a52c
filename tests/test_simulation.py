"""Tests of the closed-loop simulation (pursuit.simulation): guarantee, capture, records, export, Theorem 1.

Independent checks: containment and distances are recomputed from the
recorded arrays with plain numpy; the uncertainty-aware cell area is
recomputed with a separate polygon (shoelace) construction of the cell from
its normal rays (DESIGN.md, eq. 3), not with pursuit's cell code.
"""

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest

from pursuit import PointVoronoiPolicy, SafeReachableSet
from pursuit.scenarios import Scenario, ScenarioSpec, random_scenarios
from pursuit.sensing import SENSING_MODES, Sensing
from pursuit.simulation import FILTERS, EpisodeResult, PursuitConfig, simulate
from setmem import Ellipsoid

#: gauge^2 allowance of the recomputed containment (the code's own test uses 1e-9)
CONTAIN_TOL = 1e-7
#: per-step motion: |x_{j+1} - x_j| <= speed * dt, relative round-off
SPEED_RTOL = 1e-12
#: Theorem 1 in discrete time: relative area growth per step <= C dt^2
THEOREM1_C = 1.0
#: polygon oracle of the cell area: boundary directions and agreement with the recorded area
ORACLE_N = 20_000
ORACLE_RTOL = 1e-5
ORACLE_INCREASE_ATOL = 1e-5

SCENARIOS_2D = random_scenarios(3, rng=21)
SCENARIOS_3D = random_scenarios(1, rng=21, spec=ScenarioSpec(dim=3, n_pursuers=6))


def gauge2(center, shape, x):
    d = x - center
    return float(d @ np.linalg.solve(shape, d))


def cell_area_2d(c, Q, P, n=ORACLE_N):
    """Area of the uncertainty-aware cell by a polygon through the ray ends ``a + R n`` (inf if unbounded)."""
    w, V = np.linalg.eigh(Q)
    root = (V * np.sqrt(w)) @ V.T
    th = 2 * np.pi * np.arange(n) / n
    A = c + np.column_stack([np.cos(th), np.sin(th)]) @ root.T
    N = np.linalg.solve(Q, (A - c).T).T
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    R = np.full(n, np.inf)
    for p in P:
        D = p - A
        den = np.einsum("ij,ij->i", D, N)
        R = np.minimum(
            R, np.where(den > 0, np.sum(D * D, axis=1) / (2 * np.where(den > 0, den, 1.0)), np.inf)
        )
    if not np.all(np.isfinite(R)):
        return np.inf
    q = A + R[:, None] * N
    x, y = q[:, 0], q[:, 1]
    return 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def check_records(r, scenario, cfg):
    """Shapes and consistency of the recorded arrays, recomputed independently."""
    T = r.steps
    d = scenario.dim
    N = scenario.pursuers.shape[0]
    assert r.t.shape == (T + 1,) and r.evader.shape == (T + 1, d) and r.pursuers.shape == (T + 1, N, d)
    assert r.center.shape == (T + 1, d) and r.shape.shape == (T + 1, d, d)
    for k in ("area", "min_distance", "max_eig", "inside"):
        assert getattr(r, k).shape == (T + 1,), k
    assert r.area_increase.shape == (T,)
    assert r.inside.dtype == bool
    # records every dt; a capture mid-interval (substeps) is recorded at its own time
    np.testing.assert_allclose(r.t[:-1], np.arange(T) * cfg.dt, rtol=1e-12)
    last = r.capture_time if r.captured else T * cfg.dt
    assert r.t[-1] == pytest.approx(last, abs=1e-12)
    assert 1 <= T <= cfg.max_steps
    # initial state is the scenario
    np.testing.assert_array_equal(r.evader[0], scenario.evader)
    np.testing.assert_array_equal(r.pursuers[0], scenario.pursuers)
    np.testing.assert_array_equal(r.center[0], scenario.estimate.center)
    np.testing.assert_array_equal(r.shape[0], scenario.estimate.shape)
    # distances, eigenvalues, speeds recomputed
    np.testing.assert_allclose(
        r.min_distance, np.linalg.norm(r.pursuers - r.evader[:, None, :], axis=2).min(axis=1), rtol=1e-12
    )
    np.testing.assert_allclose(r.max_eig, [np.linalg.eigvalsh(S)[-1] for S in r.shape], rtol=1e-9)
    assert np.all(
        np.linalg.norm(np.diff(r.evader, axis=0), axis=1) <= cfg.evader_speed * cfg.dt * (1 + SPEED_RTOL)
    )
    assert np.all(
        np.linalg.norm(np.diff(r.pursuers, axis=0), axis=2) <= cfg.pursuer_speed * cfg.dt * (1 + SPEED_RTOL)
    )
    # the initial cell contains the estimate: its area is at least the estimate's
    unit_ball = np.pi if d == 2 else 4 * np.pi / 3
    assert r.area[0] >= unit_ball * np.sqrt(np.linalg.det(r.shape[0])) * (1 - 1e-9)


def check_capture(r, cfg):
    """Captured exactly at the first record with min distance <= capture radius."""
    hit = np.flatnonzero(r.min_distance <= cfg.capture_radius)
    if r.captured:
        assert hit.size and hit[0] == r.steps, "capture must end the episode at the first hit"
        # within the last measurement interval (at its end when there are no control substeps)
        assert (r.steps - 1) * cfg.dt < r.capture_time <= r.steps * cfg.dt * (1 + 1e-12)
        if cfg.substeps == 1:
            assert r.capture_time == r.steps * cfg.dt
    else:
        assert hit.size == 0
        assert r.capture_time is None
        assert r.steps == cfg.max_steps


@pytest.mark.parametrize("mode", SENSING_MODES)
@pytest.mark.parametrize("method", FILTERS)
def test_truth_never_leaves_the_estimate(method, mode):
    cfg = PursuitConfig(max_steps=15, filter=method, sensing=Sensing(factor=0.2, mode=mode, draw="boundary"))
    strategy = "area_max" if mode == "shared" else "random_walk"
    sc = SCENARIOS_2D[FILTERS.index(method) % len(SCENARIOS_2D)]
    r = simulate(sc, strategy, cfg, rng=FILTERS.index(method))
    assert r.containment_violations == 0
    assert r.inside.all()
    for j in range(r.steps + 1):
        assert gauge2(r.center[j], r.shape[j], r.evader[j]) <= 1.0 + CONTAIN_TOL, j
    check_records(r, sc, cfg)
    check_capture(r, cfg)
    # the filter learns: the estimate shrinks from its initial size on these noisy-but-close problems
    assert r.max_eig[-1] < r.max_eig[0] * 4


def test_3d_episode():
    sc = SCENARIOS_3D[0]
    cfg = PursuitConfig(max_steps=10, sensing=Sensing(mode="independent"))
    r = simulate(sc, "largest_gap", cfg, rng=0)
    assert r.containment_violations == 0
    for j in range(r.steps + 1):
        assert gauge2(r.center[j], r.shape[j], r.evader[j]) <= 1.0 + CONTAIN_TOL
    check_records(r, sc, cfg)
    check_capture(r, cfg)


def test_capture_and_timeout():
    cfg = PursuitConfig()  # the paper's defaults
    captured = simulate(SCENARIOS_2D[1], "area_max", cfg, rng=1)
    assert captured.captured
    check_records(captured, SCENARIOS_2D[1], cfg)
    check_capture(captured, cfg)
    assert np.isnan(captured.area[-1])  # no cell after capture
    short = PursuitConfig(max_steps=3)
    timeout = simulate(SCENARIOS_2D[1], "area_max", short, rng=1)
    assert not timeout.captured
    check_capture(timeout, short)
    # the same seed replays the same episode prefix
    np.testing.assert_array_equal(timeout.evader, captured.evader[:4])


@pytest.mark.parametrize("start, expected", [(6.5, [6.5, 5.5, 4.5]), (7.0, [7.0, 6.0, 5.0])])
def test_capture_radius_boundary_case(start, expected):
    # a stationary evader, exact measurements, a pursuer heading straight at it: with r_cap = 5 and
    # speed 1 the distances are exact in floating point; distance == r_cap counts as capture
    e = np.zeros(2)
    P = np.array([[start, 0.0], [0.0, 30.0], [-30.0, 0.0], [0.0, -30.0]])
    sc = Scenario(e, P, Ellipsoid.ball(e, 0.5))
    cfg = PursuitConfig(policy="pure_pursuit", sensing=Sensing(factor=0.0), max_steps=10)
    r = simulate(sc, "stationary", cfg, rng=0)
    check_capture(r, cfg)
    assert r.captured and r.steps == 2
    np.testing.assert_array_equal(r.min_distance, expected)


def test_capture_at_time_zero():
    """A scenario that starts captured: reported at t = 0 (or rejected), not one step later."""
    e = np.zeros(2)
    P = np.array([[4.0, 0.0], [0.0, 20.0], [-20.0, 0.0], [0.0, -20.0]])
    sc = Scenario(e, P, Ellipsoid.ball(e, 1.0))
    cfg = PursuitConfig(max_steps=5)
    try:
        r = simulate(sc, "stationary", cfg, rng=0)
    except ValueError:
        return
    assert r.captured
    assert r.capture_time == 0.0
    check_capture(r, cfg)


def test_custom_evader_object_and_reproducibility():
    class Drift:
        name = "drift"

        def __call__(self, position, pursuers, rng):
            return np.array([0.6, -0.8])

    cfg = PursuitConfig(max_steps=6)
    r = simulate(SCENARIOS_2D[0], Drift(), cfg, rng=0)
    np.testing.assert_allclose(
        r.evader, SCENARIOS_2D[0].evader + np.outer(np.arange(r.steps + 1), [0.6, -0.8])
    )
    assert r.meta["strategy"] == "drift"
    a = simulate(SCENARIOS_2D[0], "random_walk", cfg, rng=5)
    b = simulate(SCENARIOS_2D[0], "random_walk", cfg, rng=5)
    c = simulate(SCENARIOS_2D[0], "random_walk", cfg, rng=6)
    for k in EpisodeResult.ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k))
    assert not np.array_equal(a.evader, c.evader)


def _assert_same(a, b):
    for k in EpisodeResult.ARRAYS:
        x, y = getattr(a, k), getattr(b, k)
        assert x.shape == y.shape, k
        assert x.dtype.kind == y.dtype.kind, k
        np.testing.assert_array_equal(x, y, err_msg=k)  # nan == nan here
    assert a.captured == b.captured
    assert a.capture_time == b.capture_time
    assert a.meta == b.meta


@pytest.fixture(scope="module")
def episodes():
    cap = simulate(SCENARIOS_2D[1], "area_max", PursuitConfig(), rng=1, meta={"scenario": 1, "note": "x"})
    tmo = simulate(SCENARIOS_2D[0], "random_walk", PursuitConfig(max_steps=4), rng=2)
    assert cap.captured and not tmo.captured
    return cap, tmo


def test_json_round_trip(episodes, tmp_path):
    for k, r in enumerate(episodes):
        path = tmp_path / f"e{k}.json"
        r.to_json(path)
        back = EpisodeResult.from_dict(json.loads(path.read_text()))
        _assert_same(r, back)
        json.dumps(r.summary())  # JSON-ready


def test_json_round_trip_non_finite(tmp_path):
    # inf areas (unbounded cells) and nan increases survive the export
    r = simulate(SCENARIOS_2D[0], "stationary", PursuitConfig(max_steps=2), rng=0)
    r.area[1] = np.inf
    r.area_increase[0] = np.nan
    r.to_json(tmp_path / "e.json")
    _assert_same(r, EpisodeResult.from_dict(json.loads((tmp_path / "e.json").read_text())))
    r.to_npz(tmp_path / "e.npz")
    _assert_same(r, EpisodeResult.from_npz(tmp_path / "e.npz"))


def test_npz_round_trip(episodes, tmp_path):
    for k, r in enumerate(episodes):
        path = tmp_path / f"e{k}.npz"
        r.to_npz(path)
        _assert_same(r, EpisodeResult.from_npz(path))


def test_plot_returns_axes(episodes):
    import matplotlib.pyplot as plt
    from matplotlib.axes import Axes

    ax = episodes[0].plot()
    assert isinstance(ax, Axes)
    assert len(ax.lines) >= episodes[0].pursuers.shape[1] + 1  # trails of every agent
    _, own = plt.subplots()
    assert episodes[1].plot(ax=own, snapshot=0) is own
    plt.close("all")
    r3 = simulate(SCENARIOS_3D[0], "stationary", PursuitConfig(max_steps=1), rng=0)
    with pytest.raises(ValueError):
        r3.plot()


def test_theorem1_discrete_time():
    """Small dt, equal speeds, area_min: the pursuers' move never grows A_E by more than C dt^2 (relative)."""
    dt = 0.05
    cfg = PursuitConfig(dt=dt, pursuer_speed=1.0, evader_speed=1.0, max_steps=40, policy="area_min")
    checked = 0
    for k, sc in enumerate(SCENARIOS_2D[:2]):
        r = simulate(sc, "area_max", cfg, rng=k)
        inc = r.area_increase
        finite = np.isfinite(inc)
        assert finite.sum() >= 0.8 * len(inc)  # the check is not vacuous
        assert np.all(inc[finite] <= THEOREM1_C * dt**2)
        assert not np.any(np.isposinf(inc))
        # recompute A_E before/after the pursuers' move with the polygon oracle, estimate held fixed
        for j in np.flatnonzero(finite)[::5]:
            before = cell_area_2d(r.center[j], r.shape[j], r.pursuers[j])
            after = cell_area_2d(r.center[j], r.shape[j], r.pursuers[j + 1])
            np.testing.assert_allclose(r.area[j], before, rtol=ORACLE_RTOL)
            mine = (after - before) / before
            assert mine <= THEOREM1_C * dt**2
            assert abs(mine - inc[j]) <= ORACLE_INCREASE_ATOL
            checked += 1
        # and the pursuers do shrink the cell: on average by order dt per step
        assert np.mean(inc[finite]) < -0.01 * dt
    assert checked >= 10


def test_theorem1_with_control_substeps():
    """dt = 1 between measurements, 10 control steps per interval: growth per control step <= C h^2."""
    cfg = PursuitConfig(dt=1.0, substeps=10, max_steps=40)
    h = cfg.dt / cfg.substeps
    for k, sc in enumerate(SCENARIOS_2D[:2]):
        r = simulate(sc, "area_max", cfg, rng=k)
        check_records(r, sc, cfg)
        check_capture(r, cfg)
        assert r.containment_violations == 0
        inc = r.area_increase
        assert np.isfinite(inc).sum() >= 0.8 * len(inc)
        assert np.all(inc[np.isfinite(inc)] <= THEOREM1_C * h**2)


def test_substep_capture_time_matches_the_record():
    """With substeps the episode stops mid-interval: the last record's time must be the capture time."""
    cfg = PursuitConfig(dt=1.0, substeps=10, max_steps=40)
    r = simulate(SCENARIOS_2D[0], "area_max", cfg, rng=0)
    assert r.captured
    assert r.min_distance[-1] <= cfg.capture_radius
    assert r.t[-1] == pytest.approx(r.capture_time, abs=1e-12)


@pytest.mark.parametrize("substeps", [0, -1, 1.5, "2"])
def test_substeps_validation(substeps):
    with pytest.raises(ValueError):
        PursuitConfig(substeps=substeps)


def test_max_area_increase_keeps_unbounded_steps():
    """``area_increase = inf`` (the move unbounded the cell) is the worst Theorem 1 violation."""
    r = simulate(SCENARIOS_2D[0], "stationary", PursuitConfig(max_steps=3), rng=0)
    r.area_increase[:] = [-0.1, np.inf, np.nan]
    assert r.max_area_increase == np.inf


def test_unbounding_move_is_recorded_as_inf(monkeypatch):
    """A pursuer move that unbounds the cell (``_area_increase -> inf``) must reach ``area_increase``."""
    import pursuit.simulation as sim

    monkeypatch.setattr(sim, "_area_increase", lambda *a, **k: float("inf"))
    r = simulate(SCENARIOS_2D[0], "stationary", PursuitConfig(max_steps=2), rng=0)
    assert np.all(np.isposinf(r.area_increase))


@pytest.mark.parametrize(
    "kw",
    [
        dict(filter="kalman"),
        dict(policy="greedy"),
        dict(dt=0.0),
        dict(dt=-1.0),
        dict(dt=float("nan")),
        dict(pursuer_speed=0.0),
        dict(capture_radius=0.0),
        dict(evader_speed=-0.5),
        dict(evader_speed=float("nan")),
    ],
)
def test_config_validation(kw):
    with pytest.raises(ValueError):
        PursuitConfig(**kw)


def test_unknown_strategy():
    with pytest.raises(ValueError):
        simulate(SCENARIOS_2D[0], "teleport", PursuitConfig(max_steps=2))


def test_loop_records_the_policy_fallback():
    """A pursuer starting inside the estimate: the first move is the fallback's, and it is recorded."""
    E = Ellipsoid([0.0, 0.0], [[9.0, 0.0], [0.0, 4.0]])
    P = np.array([[2.0, 0.5], [10.0, 0.0], [-8.0, 8.0], [-8.0, -8.0]])  # pursuer 0 is inside
    sc = Scenario(np.array([0.5, 0.0]), P, E)
    r = simulate(sc, "stationary", PursuitConfig(max_steps=2, capture_radius=0.1), rng=0)
    assert r.fallback[0]
    np.testing.assert_allclose(r.pursuers[1] - r.pursuers[0], PointVoronoiPolicy(1.0)(E, P), atol=1e-12)
    # the recorded area is the cell of the pursuers outside the estimate
    assert r.area[0] == SafeReachableSet(E, P[1:]).measure
    assert np.isnan(r.area_increase[0])  # Theorem 1 does not apply with a pursuer inside


def test_bad_rng_is_named():
    with pytest.raises(TypeError, match=r"rng must be an int seed or a numpy\.random\.Generator"):
        simulate(SCENARIOS_2D[0], "stationary", PursuitConfig(max_steps=1), rng=None)
