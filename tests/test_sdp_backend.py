"""The fast Clarabel backend of the S-procedure SDP against the cvxpy reference.

:class:`setmem.sdp.FastOuterImageSDP` compiles cvxpy's conic data once and
calls Clarabel directly; :class:`setmem.sdp.OuterImageSDP` goes through
``problem.solve``.  Both are run end to end through the public operations
(``minkowski_sum``, ``intersection`` incl. a measurement strip, fused
``predict_update`` in 2-D and 3-D) by handing the operations a recording
problem cache (``problems=``), and every solve's status and the certified
volumes must agree.  The fallback warning's attribution to the caller's line
is checked with a cache whose solver always fails.
"""

from __future__ import annotations

import inspect
import math
import warnings

import cvxpy as cp
import numpy as np
import pytest
import scipy.sparse as sp
from _helpers import make_ellipsoid, random_center, random_factor

import setmem
from setmem import (
    Ellipsoid,
    EmptyIntersectionError,
    Measurement,
    SDPProblems,
    SetMembershipFilter,
    SolverFallbackWarning,
    sdp,
)
from setmem.sdp import FastOuterImageSDP, OuterImageSDP, SDPResult, clarabel_status, outer_image_problem

#: relative agreement of the certified volumes of the two backends
VOLUME_RTOL = 1e-6
#: absolute agreement of the multipliers (same Clarabel input, so near round-off)
TAU_ATOL = 1e-6
#: random cases per operation and dimension (``pytest -m slow``)
N_CASES = 50
#: ... and in the default run (the first cases of the same sequences)
N_QUICK = 12
CAMPAIGNS = [
    pytest.param(N_QUICK, id="quick"),
    pytest.param(N_CASES, id="full", marks=pytest.mark.slow),
]
#: relative agreement of the compiled conic data with cvxpy's own
DATA_RTOL = 1e-12

SHAPES = ("generic", "round", "thin")


# ----------------------------------------------------------------------------
# running an operation with one backend and recording every SDP solve
class _Recorder:
    """A problem cache (``problems=``) that solves with ``backend`` and records (status, tau)."""

    def __init__(self, backend):
        self.problems = SDPProblems(backend)
        self.calls = []

    def get(self, m, r, K):
        problem = self.problems.get(m, r, K)
        recorder = self

        class _Proxy:
            def solve(self, T, quadrics):
                res = problem.solve(T, quadrics)
                recorder.calls.append((res.status, res.tau))
                return res

        return _Proxy()


def _run(backend, op):
    """``op(problems)`` with the given backend: (outcome, recorded solves, fallback warned)."""
    rec = _Recorder(backend)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SolverFallbackWarning)
        try:
            out = op(rec)
        except EmptyIntersectionError:
            out = "empty"
    warned = any(issubclass(w.category, SolverFallbackWarning) for w in caught)
    return out, rec.calls, warned


def _status_kind(status):
    """Status for comparison: solver-error messages differ in wording between the backends."""
    return status.split(":")[0]


def _iterate_lost_by_cvxpy(fast_calls, ref_calls):
    """cvxpy raises on a Clarabel failure and drops its last iterate; the direct path keeps it.

    The route re-solves from that iterate (setmem.sdp_route.conditioned_solve),
    so from such a call on the fast path may take more rounds than the reference.
    """
    k = len(ref_calls) - 1
    return (
        len(fast_calls) > len(ref_calls)
        and ref_calls[k][1] is None
        and _status_kind(ref_calls[k][0]) == "solver_error"
        and _status_kind(fast_calls[k][0]) == "solver_error"
    )


def _assert_same(op, label):
    fast, fast_calls, fast_warned = _run("clarabel", op)
    ref, ref_calls, ref_warned = _run("cvxpy", op)
    if _iterate_lost_by_cvxpy(fast_calls, ref_calls):
        # the reference fell back to the closed form; the fast path's extra round may only do better
        assert not isinstance(fast, str) and not isinstance(ref, str), label
        assert fast.volume <= ref.volume * (1.0 + VOLUME_RTOL), f"{label}: {fast.volume} vs {ref.volume}"
        return ref_calls
    assert len(fast_calls) == len(ref_calls) >= 1, label
    for (sf, tf), (sr, tr) in zip(fast_calls, ref_calls):
        assert _status_kind(sf) == _status_kind(sr), f"{label}: status {sf!r} != {sr!r}"
        assert (tf is None) == (tr is None), label
        if tf is not None:
            np.testing.assert_allclose(
                tf, tr, rtol=0, atol=TAU_ATOL * max(1.0, np.max(np.abs(tr))), err_msg=label
            )
    assert fast_warned == ref_warned, label
    if isinstance(ref, str) or isinstance(fast, str):
        assert fast == ref, label
        return ref_calls
    assert math.isclose(fast.volume, ref.volume, rel_tol=VOLUME_RTOL), (
        f"{label}: {fast.volume} vs {ref.volume}"
    )
    scale = max(1.0, float(np.max(np.abs(ref.center))))
    np.testing.assert_allclose(fast.center, ref.center, rtol=0, atol=1e-5 * scale, err_msg=label)
    return ref_calls


def _ellipsoid(d, rng, kind=None, spread=1.0):
    kind = kind or SHAPES[rng.integers(len(SHAPES))]
    return make_ellipsoid(
        random_center(d, rng, spread), random_factor(kind, d, rng, int(rng.integers(-1, 2)))
    )


# ----------------------------------------------------------------------------
# end-to-end agreement
@pytest.mark.parametrize("n_cases", CAMPAIGNS)
@pytest.mark.parametrize("d", [2, 3])
def test_minkowski_sum_backends_agree(d, n_cases):
    rng = np.random.default_rng(101 + d)
    statuses = []
    for case in range(n_cases):
        sets = [_ellipsoid(d, rng) for _ in range(2 + int(rng.integers(0, 2)))]
        statuses += _assert_same(
            lambda p, sets=sets: setmem.minkowski_sum(*sets, method="sdp", problems=p), f"sum case {case}"
        )
    assert sum(s == cp.OPTIMAL for s, _ in statuses) >= 0.9 * len(statuses)


@pytest.mark.parametrize("n_cases", CAMPAIGNS)
@pytest.mark.parametrize("d", [2, 3])
def test_intersection_backends_agree(d, n_cases):
    rng = np.random.default_rng(202 + d)
    n_nonempty = 0
    for case in range(n_cases):
        E1 = _ellipsoid(d, rng)
        E2 = _ellipsoid(d, rng)
        # centre E2 around a point of E1's box (mostly overlapping, a few disjoint pairs)
        u = rng.uniform(-1.0, 1.0, d)
        E2 = E2.translate(E1.center + E1.sqrt_shape @ u - E2.center)
        calls = _assert_same(
            lambda p, E1=E1, E2=E2: setmem.intersection(E1, E2, method="sdp", problems=p),
            f"intersection case {case}",
        )
        n_nonempty += any(s == cp.OPTIMAL for s, _ in calls)
    assert n_nonempty >= n_cases // 2  # the cases are not all trivially empty


@pytest.mark.parametrize("n_cases", CAMPAIGNS)
@pytest.mark.parametrize("d", [2, 3])
def test_intersection_with_strip_backends_agree(d, n_cases):
    """An ellipsoid and a scalar measurement strip ``|c^T x - y| <= e``: singular ``P``."""
    rng = np.random.default_rng(303 + d)
    for case in range(n_cases):
        E = _ellipsoid(d, rng, kind="generic")
        C = rng.standard_normal((1, d))
        x_in = E.center + E.sqrt_shape @ (0.5 * rng.uniform(-1, 1, d) / math.sqrt(d))
        y = C @ x_in + rng.uniform(-0.05, 0.05, 1)
        noise = Ellipsoid.ball([0.0], float(rng.uniform(0.05, 0.5)))
        meas = Measurement(y, noise, C)
        _assert_same(
            lambda p, E=E, m=meas: setmem.update(E, m, method="sdp", problems=p), f"strip case {case}"
        )


@pytest.mark.parametrize("n_cases", CAMPAIGNS)
@pytest.mark.parametrize("d", [2, 3])
def test_fused_predict_update_backends_agree(d, n_cases):
    rng = np.random.default_rng(404 + d)
    for case in range(n_cases):
        E = _ellipsoid(d, rng, kind="generic")
        W = make_ellipsoid(np.zeros(d), random_factor("generic", d, rng, -2))
        A = np.eye(d) + 0.1 * rng.standard_normal((d, d))
        x_true = A @ (E.center + E.sqrt_shape @ (0.5 * rng.uniform(-1, 1, d) / math.sqrt(d)))
        k = int(rng.integers(1, d + 1))
        C = rng.standard_normal((k, d))
        noise = Ellipsoid.ball(np.zeros(k), float(rng.uniform(0.1, 1.0)))
        meas = Measurement(C @ x_true, noise, C)
        _assert_same(
            lambda p, E=E, W=W, m=meas, A=A: setmem.predict_update(E, W, m, A=A, method="sdp", problems=p),
            f"fused case {case}",
        )


# ----------------------------------------------------------------------------
# structure of the fast path
def test_default_backend_is_fast_and_dpp():
    prob = outer_image_problem(2, 2, 2)
    assert isinstance(prob, FastOuterImageSDP)
    assert prob.problem.is_dpp()
    assert isinstance(outer_image_problem(2, 2, 2, backend="cvxpy"), OuterImageSDP)
    assert outer_image_problem(2, 2, 2) is prob  # cached: compiled once per size
    with pytest.raises(ValueError, match="backend"):
        outer_image_problem(2, 2, 2, backend="scs")


@pytest.mark.parametrize("size", [(2, 2, 2), (4, 2, 3), (6, 3, 3)])
def test_compiled_data_matches_cvxpy(size):
    """At a random parameter point the compiled (A, b, c) is cvxpy's data."""
    prob = FastOuterImageSDP(*size)
    rng = np.random.default_rng(7)
    p = rng.standard_normal(prob.n_params)
    data, _, _ = prob._data(p)
    A, b, c = prob._matrices(np.concatenate([[1.0], p]))
    for mine, theirs in ((A.toarray(), sp.csc_array(data["A"]).toarray()), (b, data["b"]), (c, data["c"])):
        np.testing.assert_allclose(mine, theirs, rtol=0, atol=DATA_RTOL * max(1.0, np.max(np.abs(theirs))))


def test_tau_columns_are_the_tau_variable():
    """Solving the same data directly gives cvxpy's tau (the columns are right)."""
    prob = outer_image_problem(2, 2, 2)
    ref = outer_image_problem(2, 2, 2, backend="cvxpy")
    m = 2
    quadrics = [(np.eye(m), np.zeros(m), -1.0), (np.diag([4.0, 0.25]), np.array([0.5, 0.0]), 0.0)]
    T = np.eye(2)
    a, b = prob.solve(T, quadrics), ref.solve(T, quadrics)
    assert a.status == b.status == cp.OPTIMAL
    np.testing.assert_allclose(a.tau, b.tau, atol=TAU_ATOL)


# ----------------------------------------------------------------------------
# statuses
@pytest.mark.parametrize(
    "clarabel_name, expected",
    [
        ("Solved", cp.OPTIMAL),
        ("AlmostSolved", cp.OPTIMAL_INACCURATE),
        ("PrimalInfeasible", cp.INFEASIBLE),
        ("AlmostPrimalInfeasible", cp.INFEASIBLE_INACCURATE),
        ("DualInfeasible", cp.UNBOUNDED),
        ("AlmostDualInfeasible", cp.UNBOUNDED_INACCURATE),
        ("MaxIterations", cp.USER_LIMIT),
        ("MaxTime", cp.USER_LIMIT),
        ("NumericalError", "solver_error: NumericalError"),
        ("InsufficientProgress", "solver_error: InsufficientProgress"),
        ("Unsolved", "solver_error: Unsolved"),
    ],
)
def test_clarabel_status_mapping(clarabel_name, expected):
    assert clarabel_status(clarabel_name) == expected
    assert SDPResult(clarabel_status(clarabel_name), None).optimal == (clarabel_name == "Solved")


def test_status_names_are_clarabels():
    """Every Clarabel status is mapped (the names above are the real ones)."""
    import clarabel

    names = {n for n in dir(clarabel.SolverStatus) if not n.startswith("_")}
    assert set(sdp.CLARABEL_STATUS) <= names
    assert str(clarabel.SolverStatus.Solved) == "Solved"


def test_iteration_limit_is_reported_not_raised():
    prob = FastOuterImageSDP(2, 2, 2)
    prob._settings.max_iter = 1
    m = 2
    quadrics = [(np.eye(m), np.zeros(m), -1.0), (np.diag([4.0, 0.25]), np.array([0.5, 0.0]), 0.0)]
    res = prob.solve(np.eye(2), quadrics)
    assert res.status == cp.USER_LIMIT and not res.optimal
    assert res.tau is not None and np.all(res.tau >= 0)


def test_non_finite_data_is_reported_not_raised():
    prob = outer_image_problem(2, 2, 2)
    m = 2
    quadrics = [(np.eye(m), np.zeros(m), -1.0), (np.eye(m), np.array([np.nan, 0.0]), 0.0)]
    res = prob.solve(np.eye(2), quadrics)
    assert res.status.startswith("solver_error") and res.tau is None and not res.optimal


def test_degenerate_sdp_status_agrees():
    """A degenerate SDP (``P_k = -I`` forces ``tau = 0`` and then ``G = 0``): not optimal, same status.

    Clarabel stops short of "Solved" on it; whatever it reports, the fast path
    must report what cvxpy reports and must not call it optimal.
    """
    m = 2
    quadrics = [(-np.eye(m), np.zeros(m), 1.0), (-np.eye(m), np.zeros(m), 1.0)]
    T = np.eye(2)
    a = outer_image_problem(2, 2, 2).solve(T, quadrics)
    b = outer_image_problem(2, 2, 2, backend="cvxpy").solve(T, quadrics)
    assert _status_kind(a.status) == _status_kind(b.status)
    assert not a.optimal and not b.optimal


# ----------------------------------------------------------------------------
# the fallback warning names the caller's line
class _FailingProblems:
    """A problem cache whose every solve fails: the operations must fall back and warn."""

    def __init__(self):
        self.solves = 0

    def get(self, m, r, K):
        return self

    def solve(self, T, quadrics):
        self.solves += 1
        return SDPResult("solver_error: forced failure", None)


def test_fallback_warning_points_at_the_callers_line():
    """``SolverFallbackWarning`` is attributed to this file, whatever route the operation takes."""
    E1 = Ellipsoid([0.0, 0.0], [[2.0, 0.3], [0.3, 1.0]])
    E2 = Ellipsoid.ball([0.5, 0.0], 1.0)
    W = Ellipsoid.ball([0.0, 0.0], 0.2)
    meas = Measurement([0.3, 0.1], Ellipsoid.ball([0.0, 0.0], 0.5))
    failing = _FailingProblems()
    with pytest.warns(SolverFallbackWarning, match="not certified optimal") as record:
        line = inspect.currentframe().f_lineno + 1
        out = setmem.minkowski_sum(E1, E2, method="sdp", problems=failing)
    assert record[0].filename == __file__ and record[0].lineno == line
    assert out == setmem.minkowski_sum(E1, E2, method="volume")  # the closed form is the answer
    calls = [
        lambda: setmem.intersection(E1, E2, method="sdp", problems=failing),  # via _intersect
        lambda: setmem.predict(E1, W, method="sdp", problems=failing),  # via minkowski_sum
        lambda: setmem.update(E1, meas, method="sdp", problems=failing),
        lambda: setmem.predict_update(E1, W, meas, method="fused", problems=failing),  # nested fallbacks
    ]
    for call in calls:
        with pytest.warns(SolverFallbackWarning) as record:
            call()
        assert record, call
        assert all(w.filename == __file__ for w in record), [(w.filename, w.lineno) for w in record]
    f = SetMembershipFilter(E1, method="sdp", problems=failing)
    for step in (lambda: f.predict(W), lambda: f.update(meas), lambda: f.predict_update(W, meas)):
        with pytest.warns(SolverFallbackWarning) as record:
            step()
        assert all(w.filename == __file__ for w in record), [(w.filename, w.lineno) for w in record]
    assert failing.solves >= 8
