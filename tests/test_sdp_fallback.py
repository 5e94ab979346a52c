"""The S-procedure SDPs solve on hard inputs, and their answers contain the exact set.

The cases are those of ``benchmarks/bench_sdp_fallback.py`` (thin priors,
near-exact sensors, nearly tangent sets; seeded, dyadic factors, each with
the lifted description of its exact set).  A fallback is a
:class:`setmem.SolverFallbackWarning`.  The exact set is sampled from its
definition (:class:`_helpers.LiftedSet`: interior points, ray exits, corners)
and every point must be inside the answer; points near the answer's boundary
are judged at 60 digits (mpmath), not by the code under test.
"""

from __future__ import annotations

import importlib.util
import pathlib
import sys

import numpy as np
import pytest
from _helpers import LiftedSet

#: relative tolerance on the answer's gauge^2 (as in test_outer.py)
CONTAINS_RTOL = 1e-9
#: float gauges^2 above 1 + CONTAINS_RTOL - BAND are re-judged at 60 digits
BAND = 1e-6
#: fallbacks allowed in the quick / full samples
QUICK_MAX_FALLBACKS = 0
FULL_MAX_FALLBACK_RATE = 0.01

_PATH = pathlib.Path(__file__).resolve().parents[1] / "benchmarks" / "bench_sdp_fallback.py"
_spec = importlib.util.spec_from_file_location("bench_sdp_fallback", _PATH)
assert _spec is not None and _spec.loader is not None
bench = importlib.util.module_from_spec(_spec)
sys.modules["bench_sdp_fallback"] = bench
_spec.loader.exec_module(bench)


def _exact_points(case, rng, n=500):
    """Points of the exact set of a case (boundary-heavy), from its lifted description."""
    S = LiftedSet(case.blocks, case.o, case.M, case.extra)
    starts = np.atleast_2d(case.z_star)
    Zi = S.interior(n, rng)
    if len(Zi):
        starts = np.vstack([starts, Zi])
    Z = np.vstack([Zi, starts[:1], S.ray_exits(starts, n, rng), S.switch_points(starts, n // 2, rng)])
    return S.image(Z)


def _gauge2_mp(E, X):
    """``(x - c)^T Q^-1 (x - c)`` at 60 digits, the float ``Q``, ``c``, ``x`` taken as exact."""
    import mpmath

    with mpmath.workdps(60):
        Q = mpmath.matrix([[mpmath.mpf(float(v)) for v in row] for row in E.shape])
        c = [mpmath.mpf(float(v)) for v in E.center]
        out = []
        for x in X:
            r = mpmath.matrix([mpmath.mpf(float(x[j])) - c[j] for j in range(E.dim)])
            y = mpmath.lu_solve(Q, r)
            out.append(float(sum(r[j] * y[j] for j in range(E.dim))))
    return np.array(out)


def _outside(E, X):
    """Rows of ``X`` outside ``E`` (gauge^2 > 1 + CONTAINS_RTOL), near-boundary rows judged at 60 digits."""
    w, V = np.linalg.eigh(E.shape)
    if w[0] <= 0:
        return np.flatnonzero(~E.contains(X, tol=CONTAINS_RTOL))
    Y = (X - E.center) @ V
    g2 = np.sum(Y * Y / w, axis=1)
    near = np.flatnonzero(g2 > 1.0 + CONTAINS_RTOL - BAND)
    if not len(near):
        return near
    return near[_gauge2_mp(E, X[near]) > 1.0 + CONTAINS_RTOL]


def _campaign(ops, families, dims, n_cases, seed=0):
    """``(fallbacks, cases, misses)`` over the campaign; misses are (label, n outside)."""
    n_fall = n = 0
    misses = []
    for op in ops:
        for family in families:
            for d in dims:
                for i in range(n_cases):
                    case = bench.make_case(op, family, d, i, seed)
                    out, nf, _ = bench.run_counted(op, case)
                    n, n_fall = n + 1, n_fall + (nf > 0)
                    assert out is not None, f"{op} {family} {d}-D case {i}: reported empty"
                    X = _exact_points(case, np.random.default_rng([seed, d, i]))
                    bad = _outside(out, X)
                    if len(bad):
                        misses.append((f"{op} {family} {d}-D case {i}", len(bad)))
    return n_fall, n, misses


def test_hard_fused_steps_solve_and_contain_the_exact_set():
    """Hard fused steps in 2-D (3 per family): no fallback, and every exact point is inside.

    (2-D only: each new problem size costs ~0.5 s of compilation; the slow
    test covers 3-D and 5-D.)
    """
    n_fall, n, misses = _campaign(["fused"], bench.HARD, [2], 3, seed=7)
    assert n == 9
    assert not misses, misses
    assert n_fall <= QUICK_MAX_FALLBACKS, f"{n_fall}/{n} fused steps fell back"


@pytest.mark.slow
@pytest.mark.parametrize("op", bench.OPS)
def test_hard_sdps_fall_back_rarely_and_contain_the_exact_set(op):
    """All operations, hard families, d = 2, 3, 5: <= 1 % fallbacks, no exact point missed."""
    n_fall, n, misses = _campaign([op], bench.HARD, [2, 3, 5], 15, seed=11)
    assert not misses, misses[:10]
    assert n_fall <= FULL_MAX_FALLBACK_RATE * n, f"{n_fall}/{n} {op} SDPs fell back"
