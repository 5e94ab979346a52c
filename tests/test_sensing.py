"""Tests of the measurement model (pursuit.sensing): the filter's noise bound always holds.

The guarantee checked: for every measurement ``y`` the filter receives with
noise set ``W`` (a ball centred at 0), the true noise ``y - e`` lies in ``W``,
whatever the draw kind and mode, as long as the predicted estimate contains
the truth.  Norms and gauges are computed here with plain numpy.
"""

import numpy as np
import pytest

from pursuit.sensing import NOISE_BIASES, NOISE_BOUNDS, NOISE_DRAWS, SENSING_MODES, Sensing
from setmem import Ellipsoid

#: random configurations per (mode, draw)
N_TRIALS = 150
#: |w| == factor * distance for boundary draws, relative
BOUNDARY_RTOL = 1e-12
#: allowance of the containment gauge (the code adds 1e-12 relative itself)
GAUGE_TOL = 0.0


def random_setup(rng, d, n_pursuers=4):
    """Truth, pursuers around it, and a predicted estimate containing the truth (often on its boundary)."""
    e = rng.normal(size=d) * 3.0
    P = e + rng.normal(size=(n_pursuers, d)) * rng.uniform(2.0, 30.0)
    A = rng.normal(size=(d, d)) * rng.uniform(0.2, 4.0)
    L = A + 0.05 * np.eye(d)
    g = rng.normal(size=d)
    u = g / np.linalg.norm(g)
    if rng.random() < 0.5:  # truth strictly inside
        u *= rng.random()
    predicted = Ellipsoid(e - L @ u, L @ L.T)
    return e, P, predicted


def noise_gauge2(noise, w):
    """``w^T W^-1 w`` for the noise set ``W`` (centre 0), independent of setmem."""
    Q = np.asarray(noise.shape)
    return float(w @ np.linalg.solve(Q, w))


def noise_radius(noise):
    Q = np.asarray(noise.shape)
    assert np.allclose(Q, Q[0, 0] * np.eye(Q.shape[0]), rtol=0, atol=1e-15 * Q[0, 0]), "noise set is a ball"
    return float(np.sqrt(Q[0, 0]))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("draw", NOISE_DRAWS)
@pytest.mark.parametrize("mode", SENSING_MODES)
def test_noise_bound_contains_true_noise(mode, draw, d):
    rng = np.random.default_rng([d, SENSING_MODES.index(mode), NOISE_DRAWS.index(draw)])
    worst = 0.0
    for _ in range(N_TRIALS):
        factor = rng.choice([0.05, 0.1, 0.3, 0.6, 0.9])
        e, P, predicted = random_setup(rng, d)
        sensing = Sensing(factor=factor, mode=mode, draw=draw)
        ms = sensing.measure(e, P, predicted, rng)
        dist = np.linalg.norm(P - e, axis=1)
        assert len(ms) == (1 if mode == "shared" else len(P))
        for i, m in enumerate(ms):
            assert np.allclose(np.asarray(m.noise.center), 0.0)
            w = np.asarray(m.y) - e
            g2 = noise_gauge2(m.noise, w)
            worst = max(worst, g2)
            assert g2 <= 1.0 + GAUGE_TOL, (mode, draw, factor, g2)
            # the bound is not vacuous: |p - y| <= dist (1 + f), so r <= f dist (1 + f) / (1 - f)
            own = dist.min() if mode == "shared" else dist[i]
            assert noise_radius(m.noise) <= factor * own * (1 + factor) / (1 - factor) * (1 + 1e-9) + 1e-9
    assert worst > 0.0


@pytest.mark.parametrize("mode", SENSING_MODES)
def test_noise_bound_when_prior_bound_is_active(mode):
    """A tiny predicted estimate at the truth makes the prior-based bound the active one; still valid."""
    rng = np.random.default_rng(3)
    for _ in range(100):
        e, P, _ = random_setup(rng, 2)
        g = rng.normal(size=2)
        predicted = Ellipsoid(e - 1e-3 * g / np.linalg.norm(g), 1e-6 * np.eye(2))  # truth on its boundary
        for m in Sensing(factor=0.5, mode=mode, draw="boundary").measure(e, P, predicted, rng):
            assert noise_gauge2(m.noise, np.asarray(m.y) - e) <= 1.0


@pytest.mark.parametrize("d", [2, 3])
def test_boundary_draws_have_exact_radius(d):
    rng = np.random.default_rng(10 + d)
    for _ in range(50):
        e, P, predicted = random_setup(rng, d, n_pursuers=5)
        dist = np.linalg.norm(P - e, axis=1)
        # shared: one measurement, noise scaled to the smallest distance
        (m,) = Sensing(factor=0.2, mode="shared", draw="boundary").measure(e, P, predicted, rng)
        np.testing.assert_allclose(np.linalg.norm(np.asarray(m.y) - e), 0.2 * dist.min(), rtol=BOUNDARY_RTOL)
        # independent: N measurements, each scaled to its own distance
        ms = Sensing(factor=0.2, mode="independent", draw="boundary").measure(e, P, predicted, rng)
        assert len(ms) == len(P)
        w = np.array([np.linalg.norm(np.asarray(m.y) - e) for m in ms])
        np.testing.assert_allclose(w, 0.2 * dist, rtol=BOUNDARY_RTOL)


def test_uniform_and_mixed_draw_distributions():
    rng = np.random.default_rng(42)
    e = np.zeros(2)
    P = np.array([[10.0, 0.0], [0.0, 20.0], [-30.0, 0.0], [0.0, -40.0]])
    predicted = Ellipsoid.ball(e, 1.0)
    radius = 0.1 * 10.0
    n = 600
    rel = {}
    for draw in ("uniform", "mixed"):
        s = Sensing(factor=0.1, mode="shared", draw=draw)
        rel[draw] = np.array(
            [np.linalg.norm(s.measure(e, P, predicted, rng)[0].y - e) / radius for _ in range(n)]
        )
        assert np.all(rel[draw] <= 1.0 + 1e-12)
    # uniform in the disc: |w|/r has density 2 s, mean 2/3, and is rarely on the circle
    assert abs(np.mean(rel["uniform"]) - 2 / 3) < 0.05
    assert np.mean(np.isclose(rel["uniform"], 1.0, rtol=1e-12, atol=0)) < 0.01
    # mixed: about half of the draws exactly on the circle
    on = np.mean(np.isclose(rel["mixed"], 1.0, rtol=1e-12, atol=0))
    assert 0.4 < on < 0.6
    # directions are spread (mean resultant small)
    s = Sensing(factor=0.1, mode="shared", draw="boundary")
    W = np.array([s.measure(e, P, predicted, rng)[0].y - e for _ in range(n)])
    assert np.linalg.norm(W.mean(axis=0)) < 0.15 * radius


def test_independent_sensor_uses_its_own_distance_in_the_bound():
    # pursuer 0 is close and pursuer 3 far: their noise sets differ accordingly
    rng = np.random.default_rng(0)
    e = np.zeros(2)
    P = np.array([[6.0, 0.0], [0.0, 12.0], [-18.0, 0.0], [0.0, -40.0]])
    ms = Sensing(factor=0.1, mode="independent", draw="uniform").measure(e, P, Ellipsoid.ball(e, 0.5), rng)
    radii = np.array([noise_radius(m.noise) for m in ms])
    dist = np.linalg.norm(P - e, axis=1)
    assert np.all(np.diff(radii) > 0)
    assert np.all(radii >= 0.1 * dist) and np.all(radii <= 0.1 * dist * 1.1 / 0.9 + 1e-9)


def test_zero_factor_is_exact():
    rng = np.random.default_rng(1)
    e, P, predicted = random_setup(rng, 2)
    for mode in SENSING_MODES:
        for m in Sensing(factor=0.0, mode=mode).measure(e, P, predicted, rng):
            np.testing.assert_array_equal(np.asarray(m.y), e)
            assert noise_radius(m.noise) <= 1e-11


@pytest.mark.parametrize(
    "kw",
    [
        dict(factor=-0.1),
        dict(factor=1.0),
        dict(factor=1.5),
        dict(factor=float("nan")),
        dict(mode="both"),
        dict(draw="gaussian"),
        dict(bias="up"),
        dict(bias=None),
        dict(bound="exact"),
        dict(factor=True),
    ],
)
def test_bad_input(kw):
    (name,) = kw
    what = {"factor": "noise factor"}.get(name, f"{name} must be one of")
    with pytest.raises(ValueError, match=what):
        Sensing(**kw)


# ---------------------------------------------------------------- the noise floor (issue 9, item 7)


def reference_measure(factor, mode, draw, evader, P, predicted, rng):
    """Today's model without a floor, written out here: ``(y, bound)`` per measurement."""
    d = evader.shape[0]
    dist = np.linalg.norm(P - evader, axis=1)
    reach = np.linalg.norm(P - predicted.center, axis=1) + float(np.sqrt(predicted.eig[0][-1]))
    sensors = [(int(np.argmin(dist)), float(dist.min()))] if mode == "shared" else enumerate(dist.tolist())
    out = []
    for i, di in sensors:
        g = rng.standard_normal(d)
        g /= np.linalg.norm(g)
        on = draw == "boundary" or (draw == "mixed" and rng.random() < 0.5)
        y = evader + factor * di * g * (1.0 if on else rng.random() ** (1.0 / d))
        if mode == "shared":
            from_y, from_prior = np.min(np.linalg.norm(P - y, axis=1)), float(np.min(reach))
        else:
            from_y, from_prior = float(np.linalg.norm(P[i] - y)), float(reach[i])
        bound = factor * min(from_y / (1.0 - factor), from_prior)
        out.append((y, bound * (1.0 + 1e-12) + 1e-12))
    return out


@pytest.mark.parametrize("mode", SENSING_MODES)
@pytest.mark.parametrize("draw", NOISE_DRAWS)
def test_zero_floor_is_bit_identical_to_the_model_without_floor(mode, draw):
    rng = np.random.default_rng(77)
    for _ in range(40):
        e, P, predicted = random_setup(rng, int(rng.choice([2, 3])))
        factor = float(rng.choice([0.0, 0.1, 0.4]))
        seed = int(rng.integers(2**31))
        got = Sensing(factor, mode, draw, floor=0.0).measure(e, P, predicted, np.random.default_rng(seed))
        ref = reference_measure(factor, mode, draw, e, P, predicted, np.random.default_rng(seed))
        for m, (y, bound) in zip(got, ref, strict=True):
            assert np.array_equal(np.asarray(m.y), y)
            assert np.array_equal(
                np.asarray(m.noise.shape), Ellipsoid.ball(np.zeros(e.shape[0]), bound).shape
            )


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("mode", SENSING_MODES)
def test_floor_bound_contains_the_worst_case_noise(mode, d):
    """Draws on the sphere of the noise ball, floors active and not: the bound always holds."""
    rng = np.random.default_rng([d, 7, SENSING_MODES.index(mode)])
    active = 0
    for _ in range(300):
        e, P, predicted = random_setup(rng, d)
        factor, floor = float(rng.choice([0.0, 0.1, 0.4, 0.8])), float(rng.choice([0.5, 3.0, 20.0]))
        dist = np.linalg.norm(P - e, axis=1)
        ms = Sensing(factor, mode, "boundary", floor=floor).measure(e, P, predicted, rng)
        for i, m in enumerate(ms):
            own = dist.min() if mode == "shared" else dist[i]
            w = np.asarray(m.y) - e
            true_radius = max(floor, factor * own)
            active += floor > factor * own
            np.testing.assert_allclose(np.linalg.norm(w), true_radius, rtol=BOUNDARY_RTOL)
            assert noise_gauge2(m.noise, w) <= 1.0, (factor, floor, own)
            assert noise_radius(m.noise) >= floor  # never below the floor (the truth may be on it)
    assert active > 100  # the floor was the active term often


@pytest.mark.parametrize("d", [2, 3])
def test_own_sensor_bound_contains_the_worst_case_noise(d):
    """``measure_pursuer``: one pursuer's sensor, its bound from its own predicted estimate."""
    rng = np.random.default_rng(900 + d)
    for _ in range(400):
        e, P, predicted = random_setup(rng, d, n_pursuers=1)
        factor, floor = float(rng.choice([0.0, 0.2, 0.6])), float(rng.choice([0.0, 1.0, 10.0]))
        s = Sensing(factor, "shared", "boundary", floor=floor)
        m = s.measure_pursuer(e, P[0], predicted, rng)
        w = np.asarray(m.y) - e
        np.testing.assert_allclose(
            np.linalg.norm(w), max(floor, factor * np.linalg.norm(P[0] - e)), rtol=1e-12
        )
        assert noise_gauge2(m.noise, w) <= 1.0


@pytest.mark.parametrize("floor", [-1.0, float("nan"), float("inf"), True])
def test_bad_floor(floor):
    with pytest.raises(ValueError, match="noise floor"):
        Sensing(floor=floor)


# ---------------------------------------------------------------- biased noise, known bound (issue 9)

#: The rounding allowance of every bound (relative and absolute), as documented in pursuit.sensing.
ALLOWANCE = 1e-12


def sensors_of(mode, P, e):
    """The sensing pursuer of each measurement: the nearest (shared) or every pursuer (independent)."""
    dist = np.linalg.norm(P - e, axis=1)
    return [int(np.argmin(dist))] if mode == "shared" else list(range(len(P)))


def bias_target(bias, pursuer, predicted):
    """Where the documented bias points the noise: the predicted centre or the sensing pursuer."""
    return np.asarray(predicted.center) if bias == "lagging" else pursuer


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("bound", NOISE_BOUNDS)
@pytest.mark.parametrize("bias", NOISE_BIASES)
@pytest.mark.parametrize("mode", SENSING_MODES)
def test_biased_noise_stays_in_the_true_ball_and_in_the_bound(mode, bias, bound, d):
    """Worst-case (sphere) and random magnitudes: ``|w| <= r`` and ``w`` in the filter's noise set."""
    rng = np.random.default_rng([d, 31, SENSING_MODES.index(mode), NOISE_BIASES.index(bias)])
    worst_rel, worst_gauge = 0.0, 0.0
    for trial in range(200):
        e, P, predicted = random_setup(rng, d)
        factor, floor = float(rng.choice([0.05, 0.1, 0.4, 0.9])), float(rng.choice([0.0, 0.0, 2.0]))
        draw = "boundary" if trial % 2 == 0 else str(rng.choice(NOISE_DRAWS))
        ms = Sensing(factor, mode, draw, floor=floor, bias=bias, bound=bound).measure(e, P, predicted, rng)
        for i, m in zip(sensors_of(mode, P, e), ms, strict=True):
            w = np.asarray(m.y) - e
            r = max(floor, factor * float(np.linalg.norm(P[i] - e)))
            assert np.linalg.norm(w) <= r * (1 + 1e-12)
            if draw == "boundary":
                np.testing.assert_allclose(np.linalg.norm(w), r, rtol=BOUNDARY_RTOL)
            worst_rel = max(worst_rel, float(np.linalg.norm(w)) / r)
            g2 = noise_gauge2(m.noise, w)
            assert g2 <= 1.0, (factor, floor, draw, g2)
            worst_gauge = max(worst_gauge, g2)
    assert worst_rel == pytest.approx(1.0, rel=1e-12)  # the worst case was drawn
    if bound == "known":  # the known bound is tight: the truth is on its sphere in the worst case
        assert worst_gauge == pytest.approx(1.0, rel=1e-9)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("bias", NOISE_BIASES[1:])
def test_bias_direction(bias, d):
    """The noise points from the evader at the documented target (angle 0), for every sensor kind."""
    rng = np.random.default_rng([d, 41, NOISE_BIASES.index(bias)])
    for _ in range(100):
        e, P, predicted = random_setup(rng, d)
        draw = str(rng.choice(NOISE_DRAWS))
        s = Sensing(0.3, "shared", draw, bias=bias)
        pairs = [(P[sensors_of("shared", P, e)[0]], s.measure(e, P, predicted, rng)[0])]
        ind = Sensing(0.3, "independent", draw, bias=bias).measure(e, P, predicted, rng)
        pairs += list(zip(P, ind, strict=True))
        pairs.append((P[2], s.measure_pursuer(e, P[2], predicted, rng)))
        for p, m in pairs:
            w, toward = np.asarray(m.y) - e, bias_target(bias, p, predicted) - e
            cos = float(w @ toward) / (np.linalg.norm(w) * np.linalg.norm(toward))
            assert cos >= 1.0 - 1e-12, (bias, cos)


def test_undefined_bias_direction_draws_unbiased_noise_in_the_ball():
    """The evader exactly at ``mu`` (lagging) or at the pursuer (toward): any direction, same ball."""
    rng = np.random.default_rng(5)
    e = np.array([1.0, 2.0])
    directions = []
    for _ in range(200):
        s = Sensing(0.2, "shared", "boundary", floor=1.0, bias="lagging")
        m = s.measure(e, e + np.array([[10.0, 0.0], [0.0, -30.0]]), Ellipsoid.ball(e, 2.0), rng)[0]
        w = np.asarray(m.y) - e
        np.testing.assert_allclose(np.linalg.norm(w), 2.0, rtol=BOUNDARY_RTOL)
        directions.append(w / 2.0)
        m = Sensing(0.2, bias="toward_pursuers", floor=1.0).measure_pursuer(e, e, Ellipsoid.ball(e, 1.0), rng)
        assert np.all(np.isfinite(m.y)) and np.linalg.norm(np.asarray(m.y) - e) <= 1.0 * (1 + 1e-12)
    assert np.linalg.norm(np.mean(directions, axis=0)) < 0.2  # spread, not one fixed direction


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("bias", NOISE_BIASES)
@pytest.mark.parametrize("mode", SENSING_MODES)
def test_known_bound_is_the_true_radius_and_guaranteed_is_larger(mode, bias, d):
    """Same seed, same draws: known = r (plus the allowance), guaranteed >= known, <= (1+f)/(1-f) r."""
    rng = np.random.default_rng([d, 51, SENSING_MODES.index(mode), NOISE_BIASES.index(bias)])
    for _ in range(150):
        e, P, predicted = random_setup(rng, d)
        factor, floor = float(rng.choice([0.1, 0.4, 0.8])), float(rng.choice([0.0, 3.0]))
        seed = int(rng.integers(2**31))
        kw = dict(factor=factor, mode=mode, draw=str(rng.choice(NOISE_DRAWS)), floor=floor, bias=bias)
        known = Sensing(**kw, bound="known").measure(e, P, predicted, np.random.default_rng(seed))
        guaranteed = Sensing(**kw).measure(e, P, predicted, np.random.default_rng(seed))
        for i, mk, mg in zip(sensors_of(mode, P, e), known, guaranteed, strict=True):
            assert np.array_equal(np.asarray(mk.y), np.asarray(mg.y))  # the bound model draws nothing
            D = float(np.linalg.norm(P[i] - e))
            r = max(floor, factor * D)
            rk, rg = noise_radius(mk.noise), noise_radius(mg.noise)
            assert rk == pytest.approx(r * (1 + ALLOWANCE) + ALLOWANCE, rel=1e-14)
            assert rg >= rk * (1 - 1e-12)
            # |p - y| <= D + r: the guaranteed bound is at most max(floor, f (D + r) / (1 - f))
            assert rg <= max(floor, factor * (D + r) / (1 - factor)) * (1 + 1e-9) + 1e-9


@pytest.mark.parametrize("d", [2, 3])
def test_toward_pursuers_on_the_sphere_makes_the_guaranteed_bound_tight(d):
    """``|p - y| = D - fD`` there, so ``f |p - y| / (1 - f) = f D``: the guaranteed bound is exactly ``r``."""
    rng = np.random.default_rng(60 + d)
    for _ in range(100):
        e, P, _ = random_setup(rng, d)
        dist = np.linalg.norm(P - e, axis=1)
        far = Ellipsoid.ball(e, 1e3 * dist.max())  # a loose prior: the bound from y is the active one
        for mode in SENSING_MODES:
            ms = Sensing(0.3, mode, "boundary", bias="toward_pursuers").measure(e, P, far, rng)
            for i, m in zip(sensors_of(mode, P, e), ms, strict=True):
                np.testing.assert_allclose(noise_radius(m.noise), 0.3 * dist[i], rtol=1e-9)


def test_measure_pursuer_known_bound():
    rng = np.random.default_rng(70)
    for _ in range(200):
        e, P, predicted = random_setup(rng, int(rng.choice([2, 3])), n_pursuers=1)
        bias = str(rng.choice(NOISE_BIASES))
        s = Sensing(0.25, draw="boundary", floor=float(rng.choice([0.0, 4.0])), bias=bias, bound="known")
        m = s.measure_pursuer(e, P[0], predicted, rng)
        r = max(s.floor, 0.25 * float(np.linalg.norm(P[0] - e)))
        assert noise_radius(m.noise) == pytest.approx(r * (1 + ALLOWANCE) + ALLOWANCE, rel=1e-14)
        assert noise_gauge2(m.noise, np.asarray(m.y) - e) <= 1.0


# ---------------------------------------------------------------- episodes: defaults pinned, truth kept


class Recorder:
    """A sensing model that passes every call to ``inner`` and keeps ``(y, noise radius^2)``."""

    def __init__(self, inner):
        self.inner, self.log = inner, []

    def _keep(self, m):
        self.log.append((np.asarray(m.y, dtype="<f8").copy(), float(np.asarray(m.noise.shape)[0, 0])))
        return m

    def measure(self, e, P, predicted, rng):
        return [self._keep(m) for m in self.inner.measure(e, P, predicted, rng)]

    def measure_pursuer(self, e, p, predicted, rng):
        return self._keep(self.inner.measure_pursuer(e, p, predicted, rng))


def fixed_scenario(d):
    from pursuit.scenarios import Scenario

    e = np.array([1.0, -2.0, 0.5][:d])
    P = np.array([[30.0, 0.0, 5.0], [-25.0, 10.0, -5.0], [0.0, -35.0, 10.0], [5.0, 40.0, -10.0]])[:, :d]
    return Scenario(e, P, Ellipsoid.ball(np.zeros(d), 4.0))


def recorded_measurements(d, sensing, estimates, seed, steps=8):
    from pursuit import PursuitConfig
    from pursuit.simulation import EpisodeStepper

    cfg = PursuitConfig(
        sensing=Recorder(sensing), policy="pure_pursuit", estimates=estimates, max_steps=steps
    )
    ep = EpisodeStepper(fixed_scenario(d), "random_walk", cfg, rng=seed, record=False)
    while not ep.done:
        ep.step()
    return ep.sensing.log


#: Measurements of seeded episodes computed by the code *before* bias/bound existed (float.hex):
#: (d, Sensing settings, estimates, seed) -> (count, last y, last noise radius^2, sha256[:16] of all).
PINNED = [
    ((2, {}, "shared", 1), (8, ["0x1.6974c89c9c2f6p+1", "-0x1.8da79b089aef3p+1"], "0x1.2667fcb7a4bf4p+2",
                            "b3645244cb2f75f6")),
    ((3, {}, "shared", 2), (8, ["0x1.422d8f3e6237dp+1", "-0x1.420faf9314a17p+1", "-0x1.8e6d841329bb5p+0"],
                            "0x1.4882e227a5769p+2", "9e91eaa1b66438a1")),
    ((2, {"mode": "independent"}, "shared", 3), (32, ["0x1.4679915380ccbp-1", "0x1.3bd1ef8551224p-1"],
                                                 "0x1.8b2458f6befa4p+3", "789e62872187e8b3")),
    ((2, {}, "independent", 4), (32, ["0x1.a9d9b98e9598ep+0", "0x1.3322ddb5c8b36p+1"],
                                 "0x1.5dd6d05910e02p+3", "4c57baee8fa063a3")),
    ((3, {"draw": "boundary", "floor": 1.0, "factor": 0.3}, "neighbours", 5),
     (32, ["0x1.16f316758fb24p+3", "-0x1.1e05a3482253ap+2", "0x1.89ae750f3ba98p-2"],
      "0x1.89f186d3b7918p+7", "c48405cbe62adb5c")),
]  # fmt: skip


@pytest.mark.parametrize(("case", "expected"), PINNED)
def test_default_bias_and_bound_are_the_old_model_bit_for_bit(case, expected):
    import hashlib

    d, kw, estimates, seed = case
    for sensing in (Sensing(**kw), Sensing(**kw, bias="none", bound="guaranteed")):
        log = recorded_measurements(d, sensing, estimates, seed)
        digest = hashlib.sha256()
        for y, q in log:
            digest.update(y.tobytes())
            digest.update(np.float64(q).tobytes())
        count, last_y, last_q, sha = expected
        assert len(log) == count
        assert [float.fromhex(v) for v in last_y] == log[-1][0].tolist()
        assert float.fromhex(last_q) == log[-1][1]
        assert digest.hexdigest()[:16] == sha


def gauge_inside(center, shape, x):
    """``(x - c)^T Sigma^-1 (x - c)``, independent of setmem."""
    v = x - center
    return float(v @ np.linalg.solve(shape, v))


@pytest.mark.parametrize("bound", NOISE_BOUNDS)
@pytest.mark.parametrize("bias", NOISE_BIASES[1:])
@pytest.mark.parametrize(
    ("estimates", "mode", "d"),
    [
        ("shared", "shared", 2),
        ("independent", "shared", 2),
        pytest.param("shared", "independent", 2, marks=pytest.mark.slow),
        pytest.param("shared", "shared", 3, marks=pytest.mark.slow),
        pytest.param("independent", "shared", 3, marks=pytest.mark.slow),
    ],
)
def test_filter_never_loses_the_truth_under_biased_noise(estimates, mode, d, bias, bound):
    """Seeded episodes, worst-case magnitudes, a noise floor or not: the truth stays in every estimate."""
    from pursuit import PursuitConfig, simulate
    from pursuit.scenarios import ScenarioSpec, random_scenario

    for k in range(2):
        sc = random_scenario(100 + k, ScenarioSpec(dim=d))
        sensing = Sensing(0.4, mode, "boundary", floor=[0.0, 1.0][k], bias=bias, bound=bound)
        cfg = PursuitConfig(
            policy="point_voronoi", sensing=sensing, estimates=estimates, max_steps=20, capture_radius=1.0
        )
        res = simulate(sc, "random_walk", cfg, rng=k)
        assert np.all(res.inside), (k, np.flatnonzero(~res.inside))
        worst = max(gauge_inside(c, S, x) for c, S, x in zip(res.center, res.shape, res.evader, strict=True))
        assert worst <= 1.0 + 1e-9
        if estimates != "shared":
            assert res.meta["estimate_violations"] == [0] * len(sc.pursuers)


def _reference_bound(sensing, pursuers, y, predicted, k):
    """The guaranteed bound of the module doc, lambda_max from numpy's eigvalsh (independent of setmem)."""
    near = np.linalg.norm(pursuers - y, axis=1)
    prior = np.linalg.norm(pursuers - predicted.center, axis=1) + np.sqrt(
        np.linalg.eigvalsh(predicted.shape)[-1]
    )
    from_y, from_prior = (near.min(), prior.min()) if k is None else (near[k], prior[k])
    return sensing.radius(min(from_y / (1 - sensing.factor), from_prior)) * (1 + 1e-12) + 1e-12


@pytest.mark.parametrize("mode", SENSING_MODES)
@pytest.mark.parametrize("d", [2, 3])
def test_lazy_prior_bound_equals_the_formula_whichever_side_wins(mode, d):
    """The prior's eigenvalues are read only when needed; the bound is the formula's either way."""
    rng = np.random.default_rng(11)
    sides = set()
    for t in range(300):
        A = rng.normal(size=(d, d)) * 10.0 ** rng.uniform(-2, 1.5)
        predicted = Ellipsoid(rng.normal(size=d), A @ A.T if t % 7 else np.zeros((d, d)))
        e = predicted.center + 0.3 * rng.normal(size=d) * np.sqrt(np.linalg.eigvalsh(predicted.shape)[-1])
        P = e + rng.normal(size=(int(rng.integers(1, 6)), d)) * 10.0 ** rng.uniform(-1, 2)
        S = Sensing(factor=float(rng.uniform(0.0, 0.6)), mode=mode, draw="mixed")
        for k, m in enumerate(S.measure(e, P, predicted, np.random.default_rng(t))):
            ref = _reference_bound(S, P, m.y, predicted, None if mode == "shared" else k)
            assert np.sqrt(m.noise.shape[0, 0]) == pytest.approx(ref, rel=1e-13)
            near = np.linalg.norm(P - m.y, axis=1)
            prior = np.linalg.norm(P - predicted.center, axis=1) + np.sqrt(
                np.linalg.eigvalsh(predicted.shape)[-1]
            )
            i = slice(None) if mode == "shared" else k
            sides.add(bool(np.min(near[i]) / (1 - S.factor) < np.min(prior[i])))
    assert sides == {True, False}  # both sides of the min were exercised


def test_prior_lower_bound_never_exceeds_the_value():
    """``sqrt(tr Q / d)`` less 1e-9 relative is below the computed ``sqrt(lambda_max)``, flat shapes too."""
    from pursuit.sensing import _Prior

    rng = np.random.default_rng(3)
    for t in range(2000):
        d = 2 + t % 2
        w = 10.0 ** rng.uniform(-12, 6, d) * (rng.random(d) > 0.2)  # some flat axes
        V = np.linalg.qr(rng.normal(size=(d, d)))[0]
        E = Ellipsoid(rng.normal(size=d), (V * w) @ V.T)
        prior = _Prior(rng.uniform(0.0, 10.0, 4), E)
        for i in (None, 0, 3):
            assert prior.lower(i) <= prior.value(i)
