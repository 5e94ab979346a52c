"""SetMembershipFilter: the truth never leaves the estimate, long runs, every method.

Truth follows the dynamics exactly, ``x+ = A x + B w`` with ``w`` drawn in
the disturbance set, and ``y = C x + v`` with ``v`` drawn in the noise set;
half the draws are on the boundary of their sets (the worst case for a
guaranteed estimator).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from _helpers import exact_gauge2, random_rotation, unit_ball, unit_sphere

from setmem import Ellipsoid, InconsistentMeasurementError, Measurement, SetMembershipFilter

#: containment tolerance of the truth in the estimate (relative, quadratic form)
CONTAINS_RTOL = 1e-9
#: closed-form methods run this many steps
N_STEPS_CLOSED = 10_000
#: the SDP methods run as many steps (about 2-4 ms a step with the fast Clarabel path)
N_STEPS_SDP = {2: 10_000, 3: 10_000}
N_STEPS_SDP_FUSED = {2: 10_000, 3: 10_000}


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


@pytest.mark.slow
@pytest.mark.parametrize("method", ["volume", "trace"])
@pytest.mark.parametrize("d", [2, 3])
def test_filter_closed_forms_10000_steps(d, method):
    """10,000 predict/update steps, zero violations (closed forms: ~4 s each)."""
    _check(d, method, N_STEPS_CLOSED, fused=False)


@pytest.mark.slow
@pytest.mark.parametrize("method", ["volume", "trace"])
@pytest.mark.parametrize("d", [2, 3])
def test_filter_closed_forms_fused_10000_steps(d, method):
    """10,000 fused predict_update steps with the closed forms, zero violations."""
    _check(d, method, N_STEPS_CLOSED, fused=True)


@pytest.mark.slow
@pytest.mark.parametrize("d", [2, 3])
def test_filter_sdp_long_run(d):
    """SDP predict/update: N_STEPS_SDP (10,000) steps, zero violations."""
    _check(d, "sdp", N_STEPS_SDP[d], fused=False)


@pytest.mark.slow
@pytest.mark.parametrize("d", [2, 3])
def test_filter_sdp_fused_long_run(d):
    """SDP fused predict_update: N_STEPS_SDP_FUSED (10,000) steps, zero violations."""
    _check(d, "sdp", N_STEPS_SDP_FUSED[d], fused=True)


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
