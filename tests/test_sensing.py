"""Tests of the measurement model (pursuit.sensing): the filter's noise bound always holds.

The guarantee checked: for every measurement ``y`` the filter receives with
noise set ``W`` (a ball centred at 0), the true noise ``y - e`` lies in ``W``,
whatever the draw kind and mode, as long as the predicted estimate contains
the truth.  Norms and gauges are computed here with plain numpy.
"""

import numpy as np
import pytest

from pursuit.sensing import NOISE_DRAWS, SENSING_MODES, Sensing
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
    ],
)
def test_bad_input(kw):
    with pytest.raises(ValueError):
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
