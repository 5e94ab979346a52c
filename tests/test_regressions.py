"""Regression tests for problems found in review (each once returned a wrong set or crashed).

Each test states the exact-arithmetic truth it checks against.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from setmem import (
    METHODS,
    Ellipsoid,
    EmptyIntersectionError,
    InconsistentMeasurementError,
    SetMembershipFilter,
    intersection,
    minkowski_sum,
    predict,
)
from setmem.closed_form import minkowski_parameter

#: containment tolerance on the quadratic form
CONTAINS_RTOL = 1e-9


def test_a_real_thin_axis_is_not_rounded_away():
    """diag(1, 5e-14): the point (0, 1e-7) has exact gauge^2 = 1e-14 / 5e-14 = 0.2."""
    E = Ellipsoid([0.0, 0.0], np.diag([1.0, 5e-14]))
    assert E.rank == 2
    assert E.contains([0.0, 1e-7])
    assert E.distance([0.0, 1e-7]) == 0.0


@pytest.mark.parametrize("method", METHODS)
def test_exact_measurement_is_an_equality(method):
    """A zero-noise sensor of x_0: the estimate must lie on the plane x_0 = y and keep the truth."""
    truth = np.array([1.0, 2.0, 1.0])
    f = SetMembershipFilter(Ellipsoid.ball([0.0, 0.0, 0.0], 3.0), method=method)
    f.update([truth[0]], Ellipsoid([0.0], [[0.0]]), C=[[1.0, 0.0, 0.0]])
    E = f.estimate
    assert E.contains(truth, tol=CONTAINS_RTOL)
    assert E.rank == 2 and abs(E.center[0] - 1.0) < 1e-12
    # the disc x_0 = 1 of the ball of radius 3 has radius sqrt(8)
    np.testing.assert_allclose(E.semi_axes[1:], np.sqrt(8.0), rtol=1e-9)
    # an exact measurement no state explains: rejected, the estimate unchanged
    before = f.estimate
    with pytest.raises(InconsistentMeasurementError):
        f.update([5.0], Ellipsoid([0.0], [[0.0]]), C=[[1.0, 0.0, 0.0]])
    assert f.estimate is before


@pytest.mark.parametrize("method", METHODS)
def test_intersection_with_a_flat_set_is_order_independent(method):
    """Ball ∩ point outside is empty, in either order; ball ∩ segment is the chord."""
    B, pt = Ellipsoid.ball([0.0, 0.0], 1.0), Ellipsoid.point([5.0, 5.0])
    for args in ((B, pt), (pt, B)):
        with pytest.raises(EmptyIntersectionError):
            intersection(*args, method=method)
    seg = Ellipsoid([0.0, 0.3], [[0.25, 0.0], [0.0, 0.0]])  # from (-0.5, 0.3) to (0.5, 0.3)
    for args in ((B, seg), (seg, B)):
        out = intersection(*args, method=method)
        assert out.rank == 1
        assert out.contains([[-0.5, 0.3], [0.5, 0.3], [0.0, 0.3]], tol=CONTAINS_RTOL).all()


def test_minkowski_parameter_does_not_recurse_on_nearly_singular_shapes():
    """Both shapes with eigenvalue ratios ~1e-12 (where eigh and eigvalsh disagree)."""
    rng = np.random.default_rng(7)
    R = np.linalg.qr(rng.standard_normal((3, 3)))[0]
    Q1 = (R * np.array([1e-20, 1e-14, 1e-8])) @ R.T
    Q2 = (R.T * np.array([3e-21, 3e-15, 3e-9])) @ R
    p = minkowski_parameter(Q1, Q2)
    assert np.isfinite(p) and p > 0
    # the family is symmetric under (Q1, Q2, p) -> (Q2, Q1, 1/p); log det is flat at the
    # optimum and these shapes span 12 decades, so the two whitenings agree to ~1e-5
    assert minkowski_parameter(Q2, Q1) == pytest.approx(1.0 / p, rel=1e-4)


@pytest.mark.parametrize("method", METHODS)
def test_sum_far_from_the_origin_contains_the_exact_extreme_point(method):
    """Balls of radius 2^-13 at 2^20 and 2^-3: the rightmost point 2^20 + 2^-3 + 2^-12 is exact in binary.

    The check is done in exact rational arithmetic on the returned (float) ellipsoid.
    """
    r = 2.0**-13
    E1, E2 = Ellipsoid.ball([2.0**20, 0.0], r), Ellipsoid.ball([2.0**-3, 0.0], r)
    S = minkowski_sum(E1, E2, method=method)
    x = [Fraction(2**20) + Fraction(1, 8) + Fraction(2, 2**13), Fraction(0)]
    c = [Fraction(v) for v in S.center]
    Q = [[Fraction(v) for v in row] for row in S.shape]
    d = [x[0] - c[0], x[1] - c[1]]
    det = Q[0][0] * Q[1][1] - Q[0][1] * Q[1][0]
    g2 = (Q[1][1] * d[0] * d[0] - 2 * Q[0][1] * d[0] * d[1] + Q[0][0] * d[1] * d[1]) / det
    assert g2 <= 1


@pytest.mark.parametrize("method", METHODS)
def test_predict_keeps_a_tiny_but_real_axis(method):
    """A = diag(1e8, 1, 1e-8): the third axis shrinks to 1e-8 but is not deleted."""
    rng = np.random.default_rng(3)
    E, W = Ellipsoid.ball([0.0, 0.0, 0.0], 1.0), Ellipsoid.ball([0.0, 0.0, 0.0], 1e-3)
    A = np.diag([1e8, 1.0, 1e-8])
    P = predict(E, W, A=A, method=method)
    X = E.sample(4000, rng) @ A.T + W.sample(4000, rng)
    assert P.contains(X, tol=CONTAINS_RTOL).all()


def test_equal_ellipsoids_hash_alike():
    a = Ellipsoid([0.0, 0.0], np.eye(2))
    b = Ellipsoid([-0.0, 0.0], np.eye(2))
    assert a == b and hash(a) == hash(b)


def test_sampling_a_segment_is_uniform_along_it():
    seg = Ellipsoid([0.0, 0.0], np.diag([1.0, 0.0]))
    x = seg.sample(40_000, np.random.default_rng(0))[:, 0]
    counts, _ = np.histogram(x, bins=8, range=(-1, 1))
    assert np.all(np.abs(counts / counts.mean() - 1.0) < 0.06)  # ~5 sigma of 5000-count bins


def test_overflowing_transformations_raise():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match="overflow"):
        E.scale(1e200)
    with pytest.raises(ValueError, match="overflow"):
        E.affine(1e200 * np.eye(2))
    with pytest.raises(ValueError, match="tol"):
        E.contains([0.0, 0.0], tol=float("nan"))
