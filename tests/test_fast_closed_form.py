"""The fast single-set closed forms (issue 11) against independent computations.

The hot path of the closed-form filter step avoids numpy's linalg wrappers, evaluates the zoom's
objective column by column and two of its rounds in one call, guards small shapes in Python
floats and computes exact residuals with ``math.fsum``.  Each piece must give the numbers the
straightforward computation gives, bit for bit, and the results keep their guarantee (they
contain the exact sets).  The references here are written out in the tests themselves.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from setmem import Ellipsoid, Measurement, _linalg, intersection, minkowski_sum, predict, update
from setmem._guard import guarded
from setmem._tolerances import guard_delta
from setmem._zoom import _UNIT_GRID, _ZOOM_POINTS, _ZOOM_ROUNDS, _zoom_fast
from setmem.closed_form import _Pencil, minkowski_parameter
from setmem.constraints import Constraint, exact_residual
from setmem.errors import EmptyIntersectionError


def _shape(rng, d, thin=False, flat=False):
    V = np.linalg.qr(rng.standard_normal((d, d)))[0]
    w = 10.0 ** rng.uniform(-2, 2, d)
    if thin:
        w[0] *= 10.0 ** -rng.uniform(4, 10)
    if flat:
        w[0] = 0.0
    Q = (V * w) @ V.T
    return 0.5 * (Q + Q.T)


def _ellipsoid(rng, d, kind):
    return Ellipsoid(rng.standard_normal(d) * 3.0, _shape(rng, d, thin=kind == "thin", flat=kind == "flat"))


def _bits(*arrays):
    return tuple(np.asarray(a).tobytes() for a in arrays)


def _reference_zoom(fun, lo, hi):
    """The zoom of the module doc, written out: 3 rounds of 129 points, each on the best's two cells."""
    best_x, best_v = lo, np.inf
    for _ in range(3):
        grid = lo + (hi - lo) * np.linspace(0.0, 1.0, 129)
        vals = fun(grid)
        i = int(np.argmin(vals))
        if vals[i] < best_v:
            best_x, best_v = grid[i], vals[i]
        lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, 128)]
    return best_x, best_v


def _reference_objective(pen, criterion, seen):
    """The pencil's log volume / log trace on ``(m, r)`` arrays, as the closed form's docstring states it."""
    omega = (pen.M**2).sum(axis=0) if criterion == "trace" else None

    def fun(lams):
        lc = lams[:, None]
        x = (1.0 - lc) + lc * pen.gam if pen.accurate else 1.0 + lc * pen.gm1
        k = 1.0 - lams * (pen.h_perp2 + (1.0 - lams) * (pen.g2 / x).sum(axis=1))
        if k.min() < 0:
            seen.append(float(k.min()))
        logk = np.log(np.where(k > 0, k, np.inf))
        if omega is None:
            return pen.r * logk - np.log(x.prod(axis=1))
        return logk + np.log((omega / x).sum(axis=1))

    return fun


def test_zoom_constants_are_the_documented_ones():
    assert (_ZOOM_POINTS, _ZOOM_ROUNDS) == (129, 3)
    assert np.array_equal(_UNIT_GRID, np.linspace(0.0, 1.0, 129))


@pytest.mark.parametrize("d", [2, 3])
def test_linalg_gufuncs_are_numpys_functions(d):
    rng = np.random.default_rng(11 + d)
    mats = [np.zeros((d, d)), np.eye(d) * 1e-300, np.eye(d) * 1e300]
    for _ in range(300):
        A = rng.standard_normal((d, d)) * 10.0 ** rng.uniform(-8, 8, (d, d))
        mats += [A + A.T, _shape(rng, d, thin=True), _shape(rng, d, flat=True)]
    for M in mats:
        assert _bits(*_linalg.eigh(M)) == _bits(*np.linalg.eigh(M))
        assert _bits(_linalg.eigvalsh(M)) == _bits(np.linalg.eigvalsh(M))
        G = M + rng.standard_normal((d, d))
        assert _bits(*_linalg.svd_full(G)) == _bits(*np.linalg.svd(G, full_matrices=True))


def test_exact_residual_is_the_rational_result_rounded():
    rng = np.random.default_rng(3)
    for t in range(4000):
        m, d = int(rng.integers(1, 4)), int(rng.integers(1, 5))
        M = rng.standard_normal((m, d)) * 10.0 ** rng.uniform(-100, 100, (m, d))
        if t % 3 == 0:
            M = np.eye(max(m, d))[:m, :d].copy()
        x = rng.standard_normal(d) * 10.0 ** rng.uniform(-150, 150)
        if t % 5 == 0:
            x = x * 1e-160  # products out of the error-free range: the rational route
        b = M @ x if t % 2 else rng.standard_normal(m) * 10.0 ** rng.uniform(-50, 50)
        if t % 7 == 0:
            b = b.copy()
            b[0], x[0] = -0.0, -0.0  # an exact zero is +0.0
        ref = [
            float(Fraction(bi) - sum((Fraction(mij) * Fraction(xj) for mij, xj in zip(row, x)), Fraction(0)))
            for row, bi in zip(M.tolist(), b.tolist())
        ]
        assert exact_residual(M, b, x).tobytes() == np.array(ref).tobytes()


def _pencils(rng, d, n):
    """Pencils of ``E ∩ F`` (and of ``E ∩`` a one-row strip) for random, thin and touching pairs."""
    out = []
    while len(out) < n:
        E = _ellipsoid(rng, d, ["plain", "thin"][len(out) % 2])
        if rng.random() < 0.5:
            F = Ellipsoid(E.center + rng.uniform(-2, 2, d), _shape(rng, d, thin=rng.random() < 0.3))
            con = Constraint.from_ellipsoid(F)
        else:
            a = rng.standard_normal((1, d))
            noise = Ellipsoid.ball([0.0], float(10.0 ** rng.uniform(-3, 0)))
            y = a @ (E.center + rng.uniform(-1, 1, d)) + rng.uniform(-1, 1)
            con = Constraint.from_measurement(y, noise, a)
        L = E.outer_frame()
        pen = _Pencil.of(L, con.pullback(L, E.center))
        out.append(pen)
        if rng.random() < 0.3:
            out.append(pen.made_accurate())
    return out


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("criterion", ["volume", "trace"])
def test_fast_zoom_picks_the_reference_zooms_grid_point(d, criterion):
    """Same lambda, same value, same k < 0 notes as the zoom written out here; near a dense scan's minimum."""
    rng = np.random.default_rng(100 * d + len(criterion))
    for pen in _pencils(rng, d, 150):
        seen_ref: list[float] = []
        seen_fast: list[float] = []
        ref = _reference_zoom(_reference_objective(pen, criterion, seen_ref), 0.0, pen.lam_hi)
        fast = _zoom_fast(pen.values(criterion), 0.0, pen.lam_hi, seen_fast)
        assert _bits(*fast) == _bits(*ref)
        assert seen_fast == seen_ref
        if np.isfinite(ref[1]) and not seen_ref:
            dense = np.linspace(0.0, pen.lam_hi, 20001)
            scan = _reference_objective(pen, criterion, [])(dense)
            assert ref[1] <= scan.min() + 1e-6 * (1.0 + abs(scan.min()))


@pytest.mark.parametrize("d", [1, 2, 3, 5])
def test_minkowski_parameter_is_the_reference_zoom_of_log_det(d):
    rng = np.random.default_rng(7 + d)
    for t in range(60):
        Q1 = _shape(rng, d, thin=t % 3 == 0)
        Q2 = _shape(rng, d, thin=t % 4 == 0)
        w2, V2 = np.linalg.eigh(Q2)
        if not w2[0] > 1e-12 * w2[-1]:
            continue  # the swapped and singular branches: covered by the regression tests
        W = V2 / np.sqrt(w2)
        lam = np.maximum(np.linalg.eigvalsh(W.T @ Q1 @ W), 0.0)
        lam_max = max(float(lam[-1]), 1e-300)
        lo = np.log(np.sqrt(max(float(lam[0]), 1e-18 * lam_max))) - 0.1
        hi = np.log(np.sqrt(lam_max)) + 0.1

        def logdet(logp, lam=lam):
            p = np.exp(logp)[:, None]
            return np.sum(np.log(lam + p), axis=1) + d * (np.log1p(p[:, 0]) - logp)

        ref = float(np.exp(_reference_zoom(logdet, lo, hi)[0]))
        assert minkowski_parameter(Q1, Q2, "volume") == ref


@pytest.mark.parametrize("d", [1, 2, 3])
def test_small_guard_is_the_array_guard(d):
    rng = np.random.default_rng(d)
    for _ in range(200):
        c = rng.standard_normal(d) * 10.0 ** rng.uniform(-5, 5)
        Q = _shape(rng, d, thin=True)
        got = guarded(c, Q)
        S = Q.copy()
        delta = guard_delta(d, float(S.trace()), float(np.abs(c).max()))
        S.flat[:: d + 1] += delta
        S = 0.5 * (S + S.T)
        assert _bits(got.center, got.shape) == _bits(c, S)
    with pytest.raises(ValueError, match="overflows"):
        guarded(np.full(d, 1e308), np.eye(d))  # the centre's rounding allowance overflows the shape
    with pytest.raises(ValueError, match="overflows"):
        guarded(np.full(d, np.inf), np.eye(d))


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("method", ["volume", "trace"])
def test_predict_fast_path_is_the_general_path(d, method):
    """predict(E, W) (the shortcut) equals predict with A = I, B = I given (the images formed) and the sum."""
    rng = np.random.default_rng(40 + d)
    for t in range(40):
        E = _ellipsoid(rng, d, ["plain", "thin"][t % 2])
        W = Ellipsoid.ball(np.zeros(d), float(10.0 ** rng.uniform(-2, 1)))
        fast = predict(E, W, method=method)
        general = predict(E, W, A=np.eye(d), B=np.eye(d), method=method)
        summed = minkowski_sum(E, W, method=method)
        assert _bits(fast.center, fast.shape) == _bits(general.center, general.shape)
        assert _bits(fast.center, fast.shape) == _bits(summed.center, summed.shape)


def _inside_all(points, sets):
    keep = np.ones(len(points), dtype=bool)
    for S in sets:
        keep &= np.asarray(S.contains(points, tol=0.0))
    return points[keep]


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("method", ["volume", "trace"])
def test_results_contain_the_exact_sets_by_sampling(d, method):
    """The previous guarantee: every sampled point of the exact intersection / update is in the result."""
    rng = np.random.default_rng(60 + d)
    checked = 0
    for t in range(40):
        E = _ellipsoid(rng, d, ["plain", "thin"][t % 2])
        F = Ellipsoid(E.center + 0.5 * rng.uniform(-1, 1, d) * np.sqrt(E.eig[0][-1]), _shape(rng, d))
        pts = _inside_all(E.sample(4000, rng), [F])
        try:
            R = intersection(E, F, method=method)
        except EmptyIntersectionError:
            assert len(pts) == 0
            continue
        assert np.all(R.contains(pts)), "a point of E ∩ F outside the result"
        # a strip measurement through the state space (C a row), through the filter's update
        C = rng.standard_normal((1, d))
        x = E.sample(1, rng)[0]
        meas = Measurement(C @ x + rng.uniform(-0.05, 0.05), Ellipsoid.ball([0.0], 0.1), C)
        U = update(E, meas, method=method)
        inside = E.sample(4000, rng)
        inside = inside[np.abs(inside @ C[0] - meas.y[0]) <= 0.1]
        assert np.all(U.contains(inside))
        checked += len(pts) + len(inside)
    assert checked > 1000


def test_errors_are_kept():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="method must be"):
        predict(E, E, method="nope")
    with pytest.raises(ValueError, match="disturbance set is 3-D"):
        predict(E, Ellipsoid.ball([0.0, 0.0, 0.0], 1.0), method="volume")
    with pytest.raises(TypeError, match="disturbance must be an Ellipsoid"):
        predict(E, "W", method="volume")
    with pytest.raises(ValueError, match="y contains NaN"):
        update(E, Measurement(np.array([math.nan, 0.0]), E), method="volume")
    with pytest.raises(EmptyIntersectionError):
        update(E, Measurement(np.array([5.0, 0.0]), Ellipsoid.ball([0.0, 0.0], 1.0)), method="volume")
