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
