"""The fast SDP path (issue 11 item 1) against the cvxpy path and the exact sets.

The direct Clarabel path (:class:`setmem.sdp.FastOuterImageSDP`) builds the
parameter vector with stacked arrays and overwrites one owned sparse matrix
per problem instead of building a new one per solve.  Checked here:

* the parameter vector against an element-by-element construction from its
  documented layout, and its errors on malformed quadrics;
* one problem instance re-solved on a sequence of different data answers
  exactly (bit for bit) as fresh instances do, and its buffer holds cvxpy's
  own conic data (``get_problem_data``) after every solve: no state leaks
  from one solve to the next;
* end to end, on random data (Minkowski sum of 2 sets, intersection of 3
  sets, fused predict+update; d = 2, 3 by default, d = 5 with ``-m slow``):
  the fast path's and the cvxpy path's volumes agree to 1e-6 relative, and
  both results contain samples of the exact set (interior points, ray exits
  and corners of its lifted description, :class:`_helpers.LiftedSet`), with
  points near the boundary judged in exact rational arithmetic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from _helpers import (
    LiftedSet,
    ellipsoid_constraint,
    exact_gauge2_nd,
    image_sum_set,
    make_ellipsoid,
    measurement_constraint,
    random_center,
    random_factor,
    sum_set,
)

import setmem
from setmem import Ellipsoid, Measurement, SDPProblems
from setmem.sdp import FastOuterImageSDP
from setmem.sdp_problem import OuterImageSDP, n_params, parameter_vector

#: relative agreement of the two paths' volumes
VOLUME_RTOL = 1e-6
#: relative tolerance on gauge^2 of an exact point in a result (as in test_outer.py)
CONTAINS_RTOL = 1e-9
#: float gauges^2 above 1 + CONTAINS_RTOL - BAND are re-judged exactly
BAND = 1e-6
#: the exact samples must reach this gauge^2 in the result, by dimension (observed: >= 0.85 at
#: d <= 3; down to 0.70 at d = 5, where random boundary points seldom come near the contact points)
REACH = {2: 0.75, 3: 0.75, 5: 0.5}
#: relative agreement of the buffered conic data with cvxpy's
DATA_RTOL = 1e-12
OPS = ("sum", "intersection3", "fused")


# ----------------------------------------------------------------------------
# the parameter vector
def _layout(T, quadrics):
    """``[1; p]`` from the documented layout, one entry at a time."""
    m = np.shape(T)[1]
    out = [1.0] + [float(v) for v in np.asarray(T).ravel()]
    for P, _, _ in quadrics:
        out += [0.5 * (P[i][j] + P[j][i]) for i in range(m) for j in range(i, m)]
    for _, q, _ in quadrics:
        out += [float(v) for v in q]
    out += [float(s) for _, _, s in quadrics]
    return np.array(out)


@pytest.mark.parametrize("size", [(2, 2, 3), (4, 2, 3), (5, 3, 1)])
def test_parameter_vector_follows_its_layout(size):
    m, r, K = size
    rng = np.random.default_rng(sum(size))
    T = rng.standard_normal((r, m))
    quads = [
        (rng.standard_normal((m, m)), rng.standard_normal(m), float(rng.standard_normal())) for _ in range(K)
    ]
    v = parameter_vector(T, quads, np.triu_indices(m))
    assert v.shape == (1 + n_params(m, r, K),)
    np.testing.assert_array_equal(v, _layout(T, quads))
    # lists are accepted as well as arrays
    lists = [(P.tolist(), q.tolist(), s) for P, q, s in quads]
    np.testing.assert_array_equal(parameter_vector(T.tolist(), lists, np.triu_indices(m)), v)


def test_parameter_vector_rejects_malformed_quadrics():
    iu = np.triu_indices(2)
    T = np.eye(2)
    good = (np.eye(2), np.zeros(2), -1.0)
    with pytest.raises(ValueError, match="malformed quadrics"):
        parameter_vector(T, [good, (np.eye(3), np.zeros(3), -1.0)], iu)
    with pytest.raises(ValueError, match="one size"):
        parameter_vector(T, [(np.eye(2), np.zeros(3), -1.0)], iu)
    with pytest.raises(ValueError, match="one size"):
        parameter_vector(T, [(np.eye(3), np.zeros(3), -1.0)], iu)  # m = 3 against iu of m = 2
    with pytest.raises(ValueError, match="malformed quadrics"):
        parameter_vector(T, [(np.eye(2), np.zeros(2), "s")], iu)
    prob = FastOuterImageSDP(2, 2, 1)
    with pytest.raises(ValueError, match="expected T of shape"):
        prob.solve(np.eye(2)[:1], [good])  # T (1, 2) for r = 2
    with pytest.raises(ValueError, match="1 quadrics, got"):
        prob.solve(T, [good, good])


# ----------------------------------------------------------------------------
# one instance re-solved: no memory between solves
def _random_quadrics(m, K, rng):
    """``K`` random bounded, non-empty quadrics: ellipsoids through a common point."""
    z0 = rng.standard_normal(m) * 0.1
    out = []
    for _ in range(K):
        L = rng.standard_normal((m, m)) + 2 * np.eye(m)
        P = L @ L.T
        c = z0 + rng.uniform(-0.2, 0.2, m)
        out.append((P, P @ c, float(c @ P @ c) - 1.0 - float((z0 - c) @ P @ (z0 - c))))
    return out


def test_one_instance_resolves_like_fresh_instances():
    m, r, K = 3, 2, 3
    rng = np.random.default_rng(5)
    data = [(rng.standard_normal((r, m)), _random_quadrics(m, K, rng)) for _ in range(5)]
    shared = FastOuterImageSDP(m, r, K)
    ref = OuterImageSDP(m, r, K)
    for T, quads in data + data[::-1]:
        a = shared.solve(T, quads)
        b = FastOuterImageSDP(m, r, K).solve(T, quads)
        assert a.status == b.status and a.optimal, (a.status, b.status)
        np.testing.assert_array_equal(a.tau, b.tau)
        # the buffer now holds cvxpy's own data of this parameter point
        v = parameter_vector(T, quads, np.triu_indices(m))
        A, bb, c = shared._matrices(v)
        d, _, _ = ref.conic_data(v[1:])
        for mine, theirs in ((A.toarray(), sp.csc_array(d["A"]).toarray()), (bb, d["b"]), (c, d["c"])):
            scale = max(1.0, float(np.max(np.abs(theirs))))
            np.testing.assert_allclose(mine, theirs, rtol=0, atol=DATA_RTOL * scale)


# ----------------------------------------------------------------------------
# end to end on random data: fast path vs cvxpy path vs the exact set
def _case(op, d, rng):
    """``(call(problems), lifted exact set, a feasible lifted point)`` of a random case."""
    L1, L2, L3 = (random_factor("generic", d, rng) for _ in range(3))
    p = random_center(d, rng, 1.0)  # a common point of the sets (intersection)
    u = [rng.uniform(-0.5, 0.5, d) / math.sqrt(d) for _ in range(3)]
    if op == "sum":
        c1, c2 = random_center(d, rng), random_center(d, rng)
        E1, E2 = make_ellipsoid(c1, L1), make_ellipsoid(c2, L2)
        S = sum_set([L1, L2], [c1, c2])
        return (lambda ps: setmem.minkowski_sum(E1, E2, method="sdp", problems=ps)), S, np.zeros(2 * d)
    if op == "intersection3":
        cs = [p - L @ uk for L, uk in zip((L1, L2, L3), u)]
        Es = [make_ellipsoid(c, L) for c, L in zip(cs, (L1, L2, L3))]
        S = LiftedSet([d], cs[0], L1)
        S = LiftedSet([d], cs[0], L1, [ellipsoid_constraint(S, cs[k], L) for k, L in ((1, L2), (2, L3))])
        return (lambda ps: setmem.intersection(*Es, method="sdp", problems=ps)), S, u[0]
    cE, cW = random_center(d, rng), np.zeros(d)
    LW = 0.25 * L2
    E, W = make_ellipsoid(cE, L1), make_ellipsoid(cW, LW)
    A = np.eye(d) + 0.125 * np.round(8 * rng.standard_normal((d, d))) / 8
    k = int(rng.integers(1, d))
    C = np.round(16 * rng.standard_normal((k, d))) / 16
    radius = float(2.0 ** rng.integers(-3, 0))
    x_true = A @ (cE + L1 @ u[0]) + cW + LW @ u[1]
    y = C @ x_true + 0.5 * radius * rng.uniform(-1, 1, k) / math.sqrt(k)
    meas = Measurement(y, Ellipsoid.ball(np.zeros(k), radius), C)
    S = image_sum_set([A, np.eye(d)], [L1, LW], [cE, cW])
    S = LiftedSet(S.blocks, S.o, S.M, [measurement_constraint(S, y, C, radius * np.eye(k))])
    call = lambda ps: setmem.predict_update(E, W, meas, A=A, method="fused", problems=ps)  # noqa: E731
    return call, S, np.concatenate([u[0], u[1]])


def _n_outside(E, X):
    """Rows of ``X`` with gauge^2 > 1 + CONTAINS_RTOL in ``E``; near the boundary judged exactly."""
    w, V = np.linalg.eigh(E.shape)
    assert w[0] > 0, "a full-dimensional result was expected"
    Y = (X - E.center) @ V
    g2 = np.sum(Y * Y / w, axis=1)
    near = np.flatnonzero(g2 > 1.0 + CONTAINS_RTOL - BAND)
    if not len(near):
        return 0
    exact = exact_gauge2_nd(E, X[near])
    assert exact is not None
    return int(np.sum(exact > 1.0 + CONTAINS_RTOL))


def _check_cases(op, d, n_cases, seed):
    rng = np.random.default_rng(seed)
    fast_problems, ref_problems = SDPProblems("clarabel"), SDPProblems("cvxpy")
    for case in range(n_cases):
        call, S, z0 = _case(op, d, rng)
        assert np.all(S.slack(z0[None]) <= 0), "the case's known point is not feasible"
        fast, ref = call(fast_problems), call(ref_problems)
        label = f"{op} d={d} case {case}"
        assert math.isclose(fast.volume, ref.volume, rel_tol=VOLUME_RTOL), (label, fast.volume, ref.volume)
        X = S.points(rng, z0, n_interior=400, n_rays=600, n_switch=300)
        for name, E in (("fast", fast), ("cvxpy", ref)):
            assert _n_outside(E, X) == 0, f"{label}: exact points outside the {name} path's result"
        # not vacuous: the samples reach the result's boundary region
        assert float(np.max(fast.gauge(X) ** 2)) >= REACH[d], label


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("op", OPS)
def test_fast_and_cvxpy_paths_agree_and_contain_the_exact_set(op, d):
    _check_cases(op, d, n_cases=3, seed=1000 * d + OPS.index(op))


@pytest.mark.slow
@pytest.mark.parametrize("d", [2, 3, 5])
@pytest.mark.parametrize("op", OPS)
def test_fast_and_cvxpy_paths_agree_campaign(op, d):
    _check_cases(op, d, n_cases=15, seed=7000 + 1000 * d + OPS.index(op))
