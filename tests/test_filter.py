"""SetMembershipFilter: the truth never leaves the estimate, long runs, every method; its API.

Truth follows the dynamics exactly, ``x+ = A x + B w`` with ``w`` drawn in
the disturbance set, and ``y = C x + v`` with ``v`` drawn in the noise set;
half the draws are on the boundary of their sets (the worst case for a
guaranteed estimator).  The default run checks the first steps of every
campaign (``N_QUICK_*``); ``pytest -m slow`` runs the 10,000-step ones.
"""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from _helpers import exact_gauge2, random_rotation, unit_ball, unit_sphere

import setmem
from setmem import Ellipsoid, InconsistentMeasurementError, Measurement, SDPProblems, SetMembershipFilter

#: containment tolerance of the truth in the estimate (relative, quadratic form)
CONTAINS_RTOL = 1e-9
#: closed-form methods run this many steps
N_STEPS_CLOSED = 10_000
#: the SDP methods run as many steps (about 2-4 ms a step with the fast Clarabel path)
N_STEPS_SDP = {2: 10_000, 3: 10_000}
N_STEPS_SDP_FUSED = {2: 10_000, 3: 10_000}
#: the default run: the first steps of the same runs
N_QUICK_CLOSED = 400
N_QUICK_SDP = 120


def _steps(quick, full):
    """The two lengths of a campaign: quick (default run) and full (``-m slow``)."""
    return [pytest.param(quick, id="quick"), pytest.param(full, id="full", marks=pytest.mark.slow)]


def _system(d, rng):
    """Stable rotation-like dynamics, a tall B, two partial sensors."""
    A = 0.97 * random_rotation(d, rng)
    p = d - 1
    B = rng.standard_normal((d, p))
    LW = rng.standard_normal((p, p)) * 0.05
    W = Ellipsoid(rng.standard_normal(p) * 0.01, LW @ LW.T + 1e-4 * np.eye(p))
    sensors = []
    for m in (1, 2):
        C = rng.standard_normal((m, d))
        Ln = rng.standard_normal((m, m)) * 0.1
        sensors.append((C, Ellipsoid(np.zeros(m), Ln @ Ln.T + 1e-3 * np.eye(m))))
    return A, B, W, sensors


def _draw(E, rng, boundary):
    """A point of E: on its boundary or uniform inside (explicit factor)."""
    w, V = np.linalg.eigh(E.shape)
    L = V * np.sqrt(np.maximum(w, 0.0))
    u = unit_sphere(1, E.dim, rng)[0] if boundary else unit_ball(1, E.dim, rng)[0]
    return E.center + L @ u


def _truth_inside(E, x):
    if E.contains(x, tol=CONTAINS_RTOL):
        return True
    g = exact_gauge2(E, x[None])  # confirm in exact arithmetic (ill-conditioned estimates)
    return g is not None and g[0] <= 1.0 + CONTAINS_RTOL


def _run(d, method, n_steps, fused, seed):
    rng = np.random.default_rng([7, d, seed, ("sdp", "volume", "trace").index(method), int(fused)])
    A, B, W, sensors = _system(d, rng)
    x = rng.standard_normal(d)
    f = SetMembershipFilter(Ellipsoid.ball(x + 0.5 * unit_ball(1, d, rng)[0], 2.0), method=method)
    violations, inconsistent, vols = [], [], []
    for k in range(n_steps):
        x = A @ x + B @ _draw(W, rng, boundary=rng.random() < 0.5)
        meas = []
        for C, N in sensors if k % 3 else sensors[:1]:
            v = _draw(N, rng, boundary=rng.random() < 0.5)
            meas.append(Measurement(C @ x + v, N, C))
        try:
            if fused:
                f.predict_update(W, meas, A=A, B=B)
            else:
                f.predict(W, A=A, B=B)
                if not _truth_inside(f.estimate, x):
                    violations.append((k, "predict"))
                if len(meas) == 1:
                    f.update(meas[0].y, meas[0].noise, meas[0].C)
                else:
                    f.update(meas)
        except InconsistentMeasurementError as exc:
            inconsistent.append((k, str(exc)[:80]))
            continue
        if not _truth_inside(f.estimate, x):
            violations.append((k, "update"))
        vols.append(f.estimate.volume)
    return violations, inconsistent, np.array(vols)


def _check(d, method, n, fused):
    violations, inconsistent, vols = _run(d, method, n, fused, seed=1)
    assert not inconsistent, f"{len(inconsistent)} consistent measurements rejected, first {inconsistent[:3]}"
    assert not violations, f"{len(violations)} containment violations in {n} steps, first {violations[:5]}"
    # the estimate stays bounded and informative (not blowing up)
    assert np.all(np.isfinite(vols)) and vols.max() < 1e3
    print(f"\n{d}-D {method}{' fused' if fused else ''}: {n} steps, mean volume {vols[n // 2 :].mean():.3g}")


@pytest.mark.parametrize("n", _steps(N_QUICK_CLOSED, N_STEPS_CLOSED))
@pytest.mark.parametrize("method", ["volume", "trace"])
@pytest.mark.parametrize("d", [2, 3])
def test_filter_closed_forms_10000_steps(d, method, n):
    """10,000 predict/update steps, zero violations (closed forms: ~4 s each; 400 quick)."""
    _check(d, method, n, fused=False)


@pytest.mark.parametrize("n", _steps(N_QUICK_CLOSED, N_STEPS_CLOSED))
@pytest.mark.parametrize("method", ["volume", "trace"])
@pytest.mark.parametrize("d", [2, 3])
def test_filter_closed_forms_fused_10000_steps(d, method, n):
    """10,000 fused predict_update steps with the closed forms, zero violations (400 quick)."""
    _check(d, method, n, fused=True)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("n", _steps(N_QUICK_SDP, None))
def test_filter_sdp_long_run(d, n):
    """SDP predict/update: N_STEPS_SDP (10,000) steps, zero violations (120 quick)."""
    _check(d, "sdp", n or N_STEPS_SDP[d], fused=False)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("n", _steps(N_QUICK_SDP, None))
def test_filter_sdp_fused_long_run(d, n):
    """SDP fused predict_update: N_STEPS_SDP_FUSED (10,000) steps, zero violations (120 quick)."""
    _check(d, "sdp", n or N_STEPS_SDP_FUSED[d], fused=True)


def test_prior_posterior_bookkeeping():
    """prior = estimate after predict; posterior = estimate after update; both are Ellipsoids."""
    f = SetMembershipFilter(Ellipsoid.ball([0.0, 0.0], 1.0), method="volume")
    W = Ellipsoid.ball([0.0, 0.0], 0.1)
    f.predict(W)
    assert f.prior is f.estimate
    prior = f.prior
    f.update([0.2, 0.1], Ellipsoid.ball([0.0, 0.0], 0.5))
    assert f.posterior is f.estimate and f.prior is prior
    assert f.estimate.volume <= prior.volume
    # predict with identity dynamics grows the set by the disturbance: contains E + W exactly sampled
    g = SetMembershipFilter(Ellipsoid.ball([0.0, 0.0], 1.0), method="sdp")
    g.predict(W)
    rng = np.random.default_rng(3)
    U = unit_sphere(2000, 2, rng)
    assert np.all(g.estimate.contains(U * 1.1, tol=CONTAINS_RTOL))  # support points of B(1) + B(0.1)
    assert g.estimate.volume == pytest.approx(math.pi * 1.1**2, rel=1e-6)


# ----------------------------------------------------------------------------
# the filter's API: the pure functions' measurement forms and method names
def _problem():
    E = Ellipsoid([0.0, 0.0, 0.0], np.diag([4.0, 2.0, 1.0]))
    W = Ellipsoid.ball([0.1, 0.0, 0.0], 0.3)
    C = np.array([[1.0, 0.5, 0.0], [0.0, 1.0, -1.0]])
    N = Ellipsoid([0.0, 0.0], [[0.2, 0.05], [0.05, 0.1]])
    y = C @ np.array([0.5, -0.3, 0.2]) + np.array([0.1, -0.05])
    return E, W, C, N, y


@pytest.mark.parametrize("method", ["volume", "sdp"])
def test_filter_update_accepts_the_pure_functions_measurement_forms(method):
    """f.update takes (y, noise, C), a Measurement, a tuple, or a list; all give the pure update's set."""
    E, _, C, N, y = _problem()
    expected = setmem.update(E, Measurement(y, N, C), method=method)
    forms = [
        ((y, N, C), {}),
        ((y, N), {"C": C}),
        ((Measurement(y, N, C),), {}),
        (((y, N, C),), {}),
        (([Measurement(y, N, C)],), {}),
        (([(y, N)],), {"C": C}),  # C: the output matrix of measurements given without one
        (([Measurement(y, N)],), {"C": C}),
    ]
    for args, kwargs in forms:
        f = SetMembershipFilter(E, method=method)
        f.update(*args, **kwargs)
        assert f.estimate == expected and f.posterior is f.estimate, (args, kwargs)
    two = [Measurement(y, N, C), Measurement(y[:1], Ellipsoid.ball([0.0], 0.4), C[:1])]
    f = SetMembershipFilter(E, method=method)
    f.update(two)
    assert f.estimate == setmem.update(E, two, method=method)
    with pytest.raises(TypeError, match="needs its noise set"):
        SetMembershipFilter(E, method=method).update(y)


@pytest.mark.parametrize("method", ["volume", "sdp", "fused"])
def test_filter_predict_update_accepts_the_same_forms(method):
    """f.predict_update(W, measurements, A, B, noise=, C=) mirrors the pure predict_update."""
    E, W, C, N, y = _problem()
    A = np.eye(3) + 0.1 * np.ones((3, 3))
    expected = setmem.predict_update(E, W, Measurement(y, N, C), A=A, method=method)
    forms = [
        ((W, Measurement(y, N, C), A), {}),
        ((W, [Measurement(y, N, C)]), {"A": A}),
        ((W, (y, N, C), A), {}),
        ((W, [(y, N)], A), {"C": C}),
        ((W, y, A), {"noise": N, "C": C}),
    ]
    for args, kwargs in forms:
        f = SetMembershipFilter(E, method=method)
        f.predict_update(*args, **kwargs)
        assert f.estimate == expected and f.prior is E, (args, kwargs)


def test_fused_method_vocabulary():
    """ "fused" = predict_update as one SDP; alone, predict and update are the SDP steps."""
    E, W, C, N, y = _problem()
    m = Measurement(y, N, C)
    assert setmem.predict_update(E, W, m, method="fused") == setmem.predict_update(E, W, m, method="sdp")
    f, g = SetMembershipFilter(E, method="fused"), SetMembershipFilter(E, method="sdp")
    for filt in (f, g):
        filt.predict(W)
        filt.update(m)
    assert f.estimate == g.estimate
    f.predict_update(W, m)
    assert f.estimate == setmem.predict_update(g.estimate, W, m, method="sdp")
    assert setmem.METHODS == ("sdp", "volume", "trace")
    assert set(setmem.STEP_METHODS) == {"sdp", "volume", "trace", "fused"}


# ----------------------------------------------------------------------------
# each filter owns its SDPs: filters in two threads give the sequential answers bit for bit
def _trajectory(d, seed, method, backend, n_steps):
    rng = np.random.default_rng([11, d, seed])
    A, B, W, sensors = _system(d, rng)
    x = rng.standard_normal(d)
    f = SetMembershipFilter(Ellipsoid.ball(x, 2.0), method=method, problems=SDPProblems(backend))
    out = []
    for k in range(n_steps):
        x = A @ x + B @ _draw(W, rng, boundary=False)
        meas = [Measurement(C @ x + _draw(N, rng, boundary=False), N, C) for C, N in sensors]
        if k % 2:
            f.predict_update(W, meas, A=A, B=B)
        else:
            f.predict(W, A=A, B=B)
            f.update(meas)
        out.append((f.estimate.center.tobytes(), f.estimate.shape.tobytes()))
    return out


@pytest.mark.parametrize("backend, n_steps", [("clarabel", 30), ("cvxpy", 4)])
def test_filters_in_two_threads_match_sequential_runs(backend, n_steps):
    """Two filters of the same size stepped concurrently: the same sets as one after the other.

    With ``backend="cvxpy"`` a solve assigns cvxpy ``Parameter``s, so a
    problem shared between the threads would mix their data.
    """
    jobs = [(2, 1, "sdp"), (2, 2, "fused")]
    sequential = [_trajectory(d, seed, m, backend, n_steps) for d, seed, m in jobs]
    results = [None] * len(jobs)
    errors = []

    def work(i):
        try:
            results[i] = _trajectory(*jobs[i], backend, n_steps)
        except Exception as exc:  # reported below: a thread's exception is otherwise lost
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(jobs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert results == sequential


def test_pure_functions_use_one_problem_cache_per_thread():
    """The pure functions' default SDP cache is per thread: two threads never share a problem."""
    from setmem import sdp

    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    seen = {}

    def work(name):
        setmem.minkowski_sum(E, E.translate([0.5, 0.0]), method="sdp")
        seen[name] = sdp.thread_problems().get(4, 2, 2)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    work("main")
    assert len({id(p) for p in seen.values()}) == 3


# ----------------------------------------------------------------------------
# the model kept on the filter (filterpy's convention): stored defaults, per-call overrides,
# update(None) skips, run() returns a FilterHistory; every set checked against the pure functions
def _model(d=3, seed=0):
    """A prior and a stored model: 3-D state, 2-D disturbance through B, a 2-D sensor through C."""
    rng = np.random.default_rng([23, d, seed])
    A, B, W, sensors = _system(d, rng)
    C, V = sensors[-1]
    prior = Ellipsoid.ball(rng.standard_normal(d), 2.0)
    return prior, dict(disturbance=W, A=A, B=B, noise=V, C=C), rng


def _simulate(prior, model, n_steps, rng, skip=()):
    """Truths ``(K, n)`` and measurements from the model; x_0, w and v drawn inside their sets."""
    x = _draw(prior, rng, boundary=False)
    xs, ys = [], []
    for k in range(n_steps):
        x = model["A"] @ x + model["B"] @ _draw(model["disturbance"], rng, boundary=False)
        xs.append(x)
        ys.append(None if k in skip else model["C"] @ x + _draw(model["noise"], rng, boundary=False))
    return np.array(xs), ys


def _meas(model, y, noise=None, C=None):
    return Measurement(y, model["noise"] if noise is None else noise, model["C"] if C is None else C)


def _pure_step(E, y, model, method):
    """Prior and posterior of one step by the pure functions (the independent path)."""
    step = "sdp" if method == "fused" else method
    P = setmem.predict(E, model["disturbance"], model["A"], model["B"], method=step)
    if y is None:
        return P, P
    if method == "fused":
        return P, setmem.predict_update(
            E, model["disturbance"], _meas(model, y), model["A"], model["B"], method="fused"
        )
    return P, setmem.update(P, _meas(model, y), method=step)


@pytest.mark.parametrize("method", ["volume", "trace", "sdp", "fused"])
def test_stored_model_gives_the_pure_functions_sets(method):
    """predict(), update(y), predict_update(y) with the stored model = the pure functions on its parts."""
    prior, model, rng = _model()
    _, ys = _simulate(prior, model, 2, rng)
    f = SetMembershipFilter(prior, **model, method=method)
    f.predict()
    P, E = _pure_step(prior, ys[0], {**model}, "sdp" if method == "fused" else method)
    assert f.estimate == P and f.prior is f.estimate
    f.update(ys[0])
    assert f.estimate == E and f.posterior is f.estimate
    f.predict_update(ys[1])
    fused = setmem.predict_update(
        E, model["disturbance"], _meas(model, ys[1]), model["A"], model["B"], method=method
    )
    assert f.estimate == fused and f.posterior is f.estimate and f.prior == P  # the fused step forms no prior


def test_call_arguments_override_the_stored_model():
    """Each argument given wins over its stored part; the others stay the model's."""
    prior, model, rng = _model()
    W, A, B, V, C = (model[k] for k in ("disturbance", "A", "B", "noise", "C"))
    W2, A2, W3 = Ellipsoid.ball([0.0, 0.1], 0.3), 0.5 * np.eye(3), Ellipsoid.ball([0.0, 0.0, 0.0], 0.2)
    for kwargs, expected in [
        ({"disturbance": W2}, setmem.predict(prior, W2, A, B, method="volume")),
        ({"A": A2}, setmem.predict(prior, W, A2, B, method="volume")),
        ({"disturbance": W3, "B": np.eye(3)}, setmem.predict(prior, W3, A, np.eye(3), method="volume")),
    ]:
        f = SetMembershipFilter(prior, **model, method="volume")
        f.predict(**kwargs)
        assert f.estimate == expected, kwargs
    y, V2, C2 = C @ prior.center, Ellipsoid.ball([0.0, 0.0], 0.7), rng.standard_normal((2, 3))
    y1, V1, C1 = [prior.center[0]], Ellipsoid.ball([0.0], 0.4), np.array([[1.0, 0.0, 0.0]])
    y2 = C2 @ prior.center  # consistent with the prior through C2
    other = Measurement(y1, V1, C1)
    for args, kwargs, meas in [
        ((y, V2), {}, Measurement(y, V2, C)),  # the stored C with the given noise
        ((y2,), {"C": C2}, Measurement(y2, V, C2)),  # the stored noise with the given C
        ((y2, V2, C2), {}, Measurement(y2, V2, C2)),
        ((Measurement(y, V2),), {}, Measurement(y, V2, C)),  # the stored C: the default output matrix
        ((other,), {}, other),
        (([Measurement(y, V2), other],), {}, [Measurement(y, V2, C), other]),
    ]:
        f = SetMembershipFilter(prior, **model, method="volume")
        f.update(*args, **kwargs)
        assert f.estimate == setmem.update(prior, meas, method="volume"), (args, kwargs)
    f = SetMembershipFilter(prior, **model, method="volume")
    f.predict_update(y, disturbance=W2, A=A2)
    assert f.estimate == setmem.predict_update(prior, W2, Measurement(y, V, C), A2, B, method="volume")
    f = SetMembershipFilter(prior, **model, method="volume")
    f.predict_update(W2, Measurement(y, V2))  # the pure function's order, the rest of the model stored
    assert f.estimate == setmem.predict_update(prior, W2, Measurement(y, V2, C), A, B, method="volume")
    f = SetMembershipFilter(prior, **model, method="volume")
    f.predict_update(None, Measurement(y, V2), A2)  # that order with the stored disturbance
    assert f.estimate == setmem.predict_update(prior, W, Measurement(y, V2, C), A2, B, method="volume")
    f = SetMembershipFilter(prior, **model, method="volume")
    y3 = C2 @ A @ prior.center  # consistent with the prediction through C2
    f.predict_update(y=y3, noise=V2, C=C2)
    assert f.estimate == setmem.predict_update(prior, W, Measurement(y3, V2, C2), A, B, method="volume")


def test_update_none_skips_the_update():
    """update(None) keeps the prediction (posterior = prior); predict_update(None) is a predict."""
    prior, model, _ = _model()
    f = SetMembershipFilter(prior, **model, method="volume")
    f.predict()
    predicted = f.estimate
    f.update(None)
    assert f.estimate is predicted and f.posterior is predicted and f.prior is predicted
    g = SetMembershipFilter(prior, **model, method="volume")
    g.predict_update(None)
    assert g.estimate == predicted and g.prior is g.estimate and g.posterior is g.estimate
    h = SetMembershipFilter(prior, method="volume")  # no model needed to skip
    h.update(None)
    assert h.estimate is prior and h.posterior is prior


def _unit_ball_volume(n):
    return math.pi ** (n / 2) / math.gamma(n / 2 + 1)


@pytest.mark.parametrize("method", ["volume", "trace", "sdp", "fused"])
def test_run_is_the_loop_of_steps_and_keeps_the_truth_inside(method):
    """run(ys, truths=xs): the pure functions' sets step by step; margins <= 0, = an independent gauge."""
    prior, model, rng = _model()
    n_steps = 25 if method in ("volume", "trace") else 10
    xs, ys = _simulate(prior, model, n_steps, rng, skip={3, 7})
    f = SetMembershipFilter(prior, **model, method=method)
    h = f.run(ys, truths=xs)
    assert len(h) == n_steps and h.dim == 3
    E = prior
    for k, y in enumerate(ys):
        P, E = _pure_step(E, y, model, method)
        assert h.priors[k] == P and h[k] == E, k
        np.testing.assert_array_equal(h.centers[k], E.center)
        np.testing.assert_array_equal(h.shapes[k], E.shape)
        vol = _unit_ball_volume(3) * math.sqrt(np.linalg.det(E.shape))
        assert h.volumes[k] == pytest.approx(vol, rel=1e-9)
        assert h.prior_volumes[k] == pytest.approx(_unit_ball_volume(3) * math.sqrt(np.linalg.det(P.shape)))
        r = xs[k] - E.center
        assert h.margins[k] == pytest.approx(math.sqrt(r @ np.linalg.solve(E.shape, r)) - 1.0, abs=1e-9)
    assert np.all(h.margins <= 0.0), h.margins
    assert h[3] is h.priors[3] and h[7] is h.priors[7]  # predict-only steps
    assert f.estimate is h[-1] and f.posterior is h[-1] and f.prior is h.priors[-1]
    np.testing.assert_array_equal(h.truths, xs)


def test_run_equals_the_filters_own_calls_and_continues_the_state():
    """run() = predict(); update(y) on a twin filter; a second run continues from the first."""
    prior, model, rng = _model()
    _, ys = _simulate(prior, model, 20, rng, skip={5})
    f, g = (SetMembershipFilter(prior, **model, method="trace") for _ in range(2))
    first, second = f.run(ys[:12]), f.run(iter(ys[12:]))
    for k, y in enumerate(ys):
        g.predict()
        g.update(y)
        h, j = (first, k) if k < 12 else (second, k - 12)
        assert h[j] == g.estimate and h.priors[j] == g.prior, k


def test_run_on_a_1d_model_takes_scalars():
    """A 1-D model: the measurements a (K,) array of scalars, the truths a (K,) vector."""
    W, V = Ellipsoid.ball([0.0], 0.1), Ellipsoid.ball([0.0], 0.2)
    rng = np.random.default_rng(5)
    x, xs, ys = 0.3, [], []
    for _ in range(15):
        x = 0.9 * x + rng.uniform(-0.1, 0.1)
        xs.append(x)
        ys.append(x + rng.uniform(-0.2, 0.2))
    f = SetMembershipFilter(Ellipsoid.ball([0.0], 1.0), disturbance=W, A=[[0.9]], noise=V, method="volume")
    h = f.run(np.array(ys), truths=np.array(xs))
    E = Ellipsoid.ball([0.0], 1.0)
    for k in range(15):
        E = setmem.update(setmem.predict(E, W, [[0.9]], method="volume"), ([ys[k]], V), method="volume")
        assert h[k] == E
        assert h.margins[k] == pytest.approx(abs(xs[k] - E.center[0]) / math.sqrt(E.shape[0, 0]) - 1.0)
    assert np.all(h.margins <= 0.0)


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"disturbance": np.eye(3)}, TypeError, r"disturbance must be an Ellipsoid"),
        ({"noise": [0.0, 0.0]}, TypeError, r"noise must be an Ellipsoid"),
        ({"A": np.eye(2)}, ValueError, r"A must be a \(3, 3\) matrix, got shape \(2, 2\)"),
        ({"A": np.full((3, 3), np.nan)}, ValueError, r"A contains NaN"),
        ({"B": np.ones((3, 3))}, ValueError, r"B must be a \(3, 2\) matrix"),
        ({"B": None}, ValueError, r"disturbance set is 2-D but the state is 3-D; pass B \(3 x 2\)"),
        ({"C": np.ones((1, 3))}, ValueError, r"C must be a \(2, 3\) matrix"),
        ({"C": None}, ValueError, r"noise set is 2-D but the state is 3-D; pass C \(2 x 3\)"),
        ({"disturbance": None, "B": np.ones((2, 2))}, ValueError, r"B must be a \(3, k\) matrix"),
        ({"noise": None, "C": np.ones((2, 2))}, ValueError, r"C must be a \(k, 3\) matrix"),
        ({"method": "kalman"}, ValueError, r"method must be one of"),
    ],
)
def test_bad_models_are_refused_naming_the_argument(kwargs, error, match):
    prior, model, _ = _model()
    with pytest.raises(error, match=match):
        SetMembershipFilter(prior, **{**model, **kwargs})


def test_missing_model_parts_and_bad_calls_are_clear_errors():
    prior, model, _ = _model()
    bare = SetMembershipFilter(prior, method="volume")
    with pytest.raises(TypeError, match=r"predict needs a disturbance set: pass predict\(disturbance=W\)"):
        bare.predict()
    with pytest.raises(TypeError, match=r"needs its noise set.*SetMembershipFilter\(prior, noise=V"):
        bare.update([0.0, 0.0])
    with pytest.raises(TypeError, match=r"run needs a disturbance set: keep it on the filter"):
        bare.run([None])
    f = SetMembershipFilter(prior, **model, method="volume")
    with pytest.raises(ValueError, match=r"at least one step"):
        f.run([])
    with pytest.raises(ValueError, match=r"truths must be a \(2, 3\) matrix, got shape \(3, 3\)"):
        f.run([None, None], truths=np.zeros((3, 3)))
    with pytest.raises(TypeError, match=r"disturbance twice"):
        f.predict_update(model["disturbance"], [0.0, 0.0], disturbance=model["disturbance"])
    with pytest.raises(TypeError, match=r"got 2 positional arguments"):
        f.predict_update([0.0, 0.0], [0.0, 0.0])
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) \['W'\]"):
        f.predict_update([0.0, 0.0], W=model["disturbance"])
    with pytest.raises(TypeError, match=r"needs the measurements"):
        f.predict_update()
    assert f.estimate is prior and f.prior is prior and f.posterior is prior


@pytest.mark.parametrize("method", ["volume", "fused"])
def test_a_failing_step_leaves_the_filter_as_it_was(method):
    """An inconsistent measurement at step 2 of run(): the filter holds the sets after step 1."""
    prior, model, rng = _model()
    xs, ys = _simulate(prior, model, 4, rng)
    bad = list(ys)
    bad[2] = model["C"] @ xs[2] + 100.0  # no state of the prediction explains it
    f = SetMembershipFilter(prior, **model, method=method)
    with pytest.raises(InconsistentMeasurementError) as info:
        f.run(bad)
    ref = SetMembershipFilter(prior, **model, method=method).run(ys[:2])
    assert f.estimate == ref[-1] and f.posterior == ref[-1] and f.prior == ref.priors[-1]
    if hasattr(info.value, "__notes__"):
        assert "step 2 of 4" in info.value.__notes__[0]
    before = (f.estimate, f.prior, f.posterior)

    def unchanged():
        assert (f.estimate, f.prior, f.posterior) == before
        assert all(a is b for a, b in zip((f.estimate, f.prior, f.posterior), before, strict=True))

    for call in (lambda: f.update(bad[2]), lambda: f.predict_update(bad[2])):
        with pytest.raises(InconsistentMeasurementError):
            call()
        unchanged()
    with pytest.raises(ValueError, match=r"A must be a \(3, 3\) matrix"):
        f.predict(A=np.eye(2))
    unchanged()
    with pytest.raises(ValueError, match=r"y has length 3 but the noise set is 2-D"):
        f.run([ys[2], [1.0, 2.0, 3.0]])  # step 1 fails: step 0 is kept
    assert f.estimate == SetMembershipFilter(ref[-1], **model, method=method).run(ys[2:3])[-1]


def test_measurement_vectors_in_the_layouts_people_pass():
    """With the stored noise, y as (m,), (m, 1), (1, m) or a list gives the same set."""
    prior, model, rng = _model()
    _, ys = _simulate(prior, model, 1, rng)
    expected = setmem.update(prior, _meas(model, ys[0]), method="volume")
    for y in (ys[0], ys[0].reshape(-1, 1), ys[0].reshape(1, -1), list(ys[0])):
        f = SetMembershipFilter(prior, **model, method="volume")
        f.update(y)
        assert f.estimate == expected, np.shape(y)


# ----------------------------------------------------------------------------
# FilterHistory: a frozen record with arrays, indexing and a plot
def _history(truths=True):
    prior, model, rng = _model()
    xs, ys = _simulate(prior, model, 15, rng, skip={4})
    return SetMembershipFilter(prior, **model, method="volume").run(ys, truths=xs if truths else None)


def test_history_is_a_frozen_sequence_of_ellipsoids():
    import dataclasses

    h = _history()
    assert len(h) == 15 and h[0] is h.posteriors[0] and h[-1] is h.posteriors[14]
    assert list(h) == list(h.posteriors) and all(isinstance(E, Ellipsoid) for E in h)
    assert h.centers.shape == (15, 3) and h.shapes.shape == (15, 3, 3) and h.volumes.shape == (15,)
    with pytest.raises(dataclasses.FrozenInstanceError):
        h.volumes = None
    with pytest.raises(ValueError, match="read-only"):
        h.volumes[0] = 1.0
    assert repr(h).startswith("FilterHistory(15 steps, 3-D, final volume ") and len(repr(h)) < 100
    assert _history(truths=False).margins is None
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"one ellipsoid per step \(at least one\), got 0 and 0"):
        setmem.history.FilterHistory((), ())
    with pytest.raises(ValueError, match=r"got 1 and 2"):
        setmem.history.FilterHistory((E,), (E, E))
    with pytest.raises(TypeError, match=r"posteriors\[1\] must be an Ellipsoid"):
        setmem.history.FilterHistory((E, E), (E, "E"))
    with pytest.raises(ValueError, match=r"truths must be a \(1, 2\) matrix"):
        setmem.history.FilterHistory((E,), (E,), truths=[[0.0, 0.0, 0.0]])


def test_history_plot_draws_volumes_and_margins_with_labels():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = _history()
    vol, mar = h.plot()
    assert vol.get_yscale() == "log" and "volume" in vol.get_ylabel()
    assert "margin" in mar.get_ylabel() and mar.get_xlabel() == "step k"
    assert vol.get_legend() is not None and mar.get_legend() is not None
    np.testing.assert_array_equal(vol.lines[0].get_ydata(), h.prior_volumes)
    np.testing.assert_array_equal(vol.lines[1].get_ydata(), h.volumes)
    np.testing.assert_array_equal(mar.lines[0].get_ydata(), h.margins)
    fig, ax = plt.subplots()
    axes = h.plot(ax)  # one given axes: the margin on its twin, one legend for all
    assert axes[0] is ax and len(axes) == 2 and ax.get_xlabel() == "step k"
    assert len(ax.get_legend().get_texts()) == 4
    fig.canvas.draw()
    (only,) = _history(truths=False).plot()
    assert only.get_ylabel() and only.get_xlabel() == "step k" and only.get_legend() is not None
    plt.close("all")


def test_docstring_examples_run():
    """The filter's and the history's docstring examples give the outputs they show."""
    import doctest

    import setmem.filter
    import setmem.history

    for module in (setmem.filter, setmem.history):
        result = doctest.testmod(module)
        assert result.failed == 0, module.__name__
    assert doctest.testmod(setmem.filter).attempted >= 5
