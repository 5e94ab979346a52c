"""Bad input raises a clear, specific error and changes nothing."""

from __future__ import annotations

import re

import numpy as np
import pytest

from setmem import (
    Ellipsoid,
    EmptyIntersectionError,
    InconsistentMeasurementError,
    Measurement,
    SetMembershipError,
    SetMembershipFilter,
    intersection,
    minkowski_sum,
    predict,
    predict_update,
    update,
)

GOOD_C = np.zeros(2)
GOOD_Q = np.array([[2.0, 0.5], [0.5, 1.0]])


# ----------------------------------------------------------------------------
# Ellipsoid constructor and constructors
@pytest.mark.parametrize(
    "center,shape,match",
    [
        (GOOD_C, [[1.0, 0.5], [0.0, 1.0]], r"symmetric"),
        (GOOD_C, [[1.0, 0.0], [0.0, -1.0]], r"positive semidefinite"),
        (GOOD_C, [[1.0, 2.0], [2.0, 1.0]], r"positive semidefinite"),  # indefinite, positive diagonal
        (GOOD_C, [[np.nan, 0.0], [0.0, 1.0]], r"NaN or infinite"),
        (GOOD_C, [[np.inf, 0.0], [0.0, 1.0]], r"NaN or infinite"),
        ([np.nan, 0.0], GOOD_Q, r"center contains NaN"),
        (GOOD_C, np.eye(3), r"\(2, 2\) matrix"),
        (GOOD_C, [1.0, 1.0], r"\(2, 2\) matrix"),
        (np.zeros((2, 2)), GOOD_Q, r"center must be a vector of shape \(n,\), \(n, 1\) or \(1, n\)"),
        ([], np.zeros((0, 0)), r"dimension >= 1"),
    ],
)
def test_ellipsoid_rejects(center, shape, match):
    with pytest.raises(ValueError, match=match):
        Ellipsoid(center, shape)


def test_constructor_helpers_reject():
    with pytest.raises(ValueError, match=r"radius must be finite and >= 0"):
        Ellipsoid.ball([0.0, 0.0], -1.0)
    with pytest.raises(ValueError, match=r"radius must be finite and >= 0"):
        Ellipsoid.ball([0.0, 0.0], np.nan)
    for p in (-0.1, 0.0, 1.0, 1.5, np.nan):
        with pytest.raises(ValueError, match=r"probability must lie strictly between 0 and 1"):
            Ellipsoid.from_gaussian([0.0, 0.0], np.eye(2), p)
    with pytest.raises(ValueError, match=r"positive semidefinite"):
        Ellipsoid.from_gaussian([0.0, 0.0], [[1.0, 0.0], [0.0, -1.0]], 0.9)
    with pytest.raises(ValueError, match=r"factor must be finite and >= 0"):
        Ellipsoid.ball([0.0, 0.0], 1.0).scale(-2.0)


def test_query_shapes_rejected():
    E = Ellipsoid(GOOD_C, GOOD_Q)
    with pytest.raises(ValueError, match=r"x must have shape \(2,\) or \(2, 1\) \(one point\) or \(m, 2\)"):
        E.contains([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"NaN or infinite"):
        E.contains([np.nan, 0.0])
    with pytest.raises(ValueError, match=r"q must have shape \(2,\) or \(2, 1\) \(one point\) or \(m, 2\)"):
        E.distance(np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"method must be 'newton' or 'socp'"):
        E.closest_point([3.0, 0.0], method="bisection")
    with pytest.raises(ValueError, match=r"A must be a \(k, 2\) matrix"):
        E.affine(np.eye(3))
    with pytest.raises(ValueError, match=r"b must have length 2"):
        E.affine(np.eye(2), [1.0, 2.0, 3.0])
    with pytest.raises(TypeError, match=r"minkowski_sum"):
        E + E


# ----------------------------------------------------------------------------
# outer operations
def test_outer_operations_reject_bad_arguments():
    E2 = Ellipsoid.ball([0.0, 0.0], 1.0)
    E3 = Ellipsoid.ball([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(ValueError, match=r"dimension mismatch"):
        minkowski_sum(E2, E3)
    with pytest.raises(ValueError, match=r"dimension mismatch"):
        intersection(E2, E3)
    with pytest.raises(ValueError, match=r"method must be one of"):
        minkowski_sum(E2, E2, method="fast")
    with pytest.raises(TypeError, match=r"must be an Ellipsoid"):
        intersection(E2, np.eye(2))
    with pytest.raises(ValueError, match=r"A must be a \(2, 2\) matrix"):
        predict(E2, E2, A=np.eye(3))
    with pytest.raises(ValueError, match=r"B must be a \(2, 3\) matrix"):
        predict(E2, E3, B=np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"disturbance set is 3-D but the state is 2-D"):
        predict(E2, E3)
    with pytest.raises(ValueError, match=r"A contains NaN"):
        predict(E2, E2, A=[[np.nan, 0.0], [0.0, 1.0]])
    N1 = Ellipsoid.ball([0.0], 0.1)
    with pytest.raises(ValueError, match=r"C must be a \(1, 2\) matrix"):
        update(E2, Measurement([0.0], N1, np.ones((1, 3))))
    with pytest.raises(ValueError, match=r"y has length 1 but the noise set is 2-D"):
        update(E2, Measurement([0.0], E2, np.ones((1, 2))))
    with pytest.raises(ValueError, match=r"pass C"):
        update(E2, Measurement([0.0], N1))
    with pytest.raises(ValueError, match=r"y contains NaN"):
        update(E2, Measurement([np.nan], N1, np.ones((1, 2))))
    with pytest.raises(ValueError, match=r"C must be a \(1, 2\) matrix"):
        predict_update(E2, E2, [Measurement([0.0], N1, np.ones((2, 2)))])


def test_inconsistent_measurement_pure_functions():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    far = Measurement([5.0, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    for method in ("sdp", "volume", "trace"):
        with pytest.raises(EmptyIntersectionError, match=r"(?i)intersect|inconsistent|empty"):
            update(E, far, method=method)
        with pytest.raises(EmptyIntersectionError, match=r"(?i)intersect|inconsistent|empty"):
            predict_update(E, Ellipsoid.ball([0.0, 0.0], 0.1), [far], method=method)


# ----------------------------------------------------------------------------
# the filter: errors leave the estimate unchanged (the same object)
@pytest.mark.parametrize("method", ["sdp", "volume", "trace"])
def test_filter_errors_leave_state_unchanged(method):
    f = SetMembershipFilter(Ellipsoid.ball([0.0, 0.0], 1.0), method=method)
    f.predict(Ellipsoid.ball([0.0, 0.0], 0.1), A=0.9 * np.eye(2))
    f.update([0.1, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    before = (f.estimate, f.prior, f.posterior)

    def unchanged():
        assert f.estimate is before[0] and f.prior is before[1] and f.posterior is before[2]

    with pytest.raises(InconsistentMeasurementError, match=r"inconsistent"):
        f.update([5.0, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    unchanged()
    with pytest.raises(InconsistentMeasurementError, match=r"inconsistent"):
        f.update([Measurement([4.0], Ellipsoid.ball([0.0], 0.1), [[1.0, 0.0]])])
    unchanged()
    with pytest.raises(InconsistentMeasurementError, match=r"inconsistent"):
        f.predict_update(
            Ellipsoid.ball([0.0, 0.0], 0.1), [Measurement([5.0, 5.0], Ellipsoid.ball([0.0, 0.0], 0.1))]
        )
    unchanged()
    with pytest.raises(ValueError, match=r"A must be a \(2, 2\) matrix"):
        f.predict(Ellipsoid.ball([0.0, 0.0], 0.1), A=np.eye(3))
    unchanged()
    with pytest.raises(ValueError, match=r"disturbance set is 3-D"):
        f.predict(Ellipsoid.ball([0.0, 0.0, 0.0], 0.1))
    unchanged()
    with pytest.raises(ValueError, match=r"C must be a \(1, 2\) matrix"):
        f.update([0.0], Ellipsoid.ball([0.0], 0.1), np.ones((1, 3)))
    unchanged()
    with pytest.raises(ValueError, match=r"y contains NaN"):
        f.update([np.nan, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    unchanged()
    with pytest.raises(ValueError, match=r"B must be a \(2, 1\) matrix"):
        f.predict_update(
            Ellipsoid.ball([0.0], 0.1),
            [Measurement([0.1, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))],
            B=np.ones((3, 1)),
        )
    unchanged()
    # and the filter still works afterwards
    f.update([0.1, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    assert f.estimate is not before[0]


def test_filter_constructor_rejects():
    with pytest.raises(TypeError, match=r"prior must be an Ellipsoid"):
        SetMembershipFilter(np.eye(2))
    with pytest.raises(ValueError, match=r"method must be one of"):
        SetMembershipFilter(Ellipsoid.ball([0.0, 0.0], 1.0), method="kalman")


# ----------------------------------------------------------------------------
# one vocabulary: method= keyword-only, names declared once, errors that name the problem
def test_method_is_keyword_only_everywhere():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    m = Measurement([0.1, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    with pytest.raises(TypeError):
        predict(E, E, None, None, "volume")
    with pytest.raises(TypeError):
        update(E, m, "volume")
    with pytest.raises(TypeError):
        predict_update(E, E, m, None, None, "volume")
    with pytest.raises(TypeError):
        minkowski_sum(E, E, "volume")  # a third summand, not a method
    with pytest.raises(TypeError):
        SetMembershipFilter(E, "volume")
    with pytest.raises(TypeError):
        E.closest_point([2.0, 0.0], "socp")
    with pytest.raises(TypeError):
        E.distance([2.0, 0.0], "socp")


def test_method_names_are_checked_with_a_clear_message():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    m = Measurement([0.1, 0.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    for call in (
        lambda: minkowski_sum(E, E, method="fused"),
        lambda: intersection(E, E, method="fused"),
        lambda: predict(E, E, method="fused"),
        lambda: update(E, m, method="fused"),
    ):
        with pytest.raises(
            ValueError, match=r"'fused' is a method of predict_update and SetMembershipFilter"
        ):
            call()
    with pytest.raises(ValueError, match=r"method must be one of \('sdp', 'volume', 'trace', 'fused'\)"):
        predict_update(E, E, m, method="kalman")
    with pytest.raises(ValueError, match=r"method must be one of \('sdp', 'volume', 'trace', 'fused'\)"):
        SetMembershipFilter(E, method="kalman")
    assert predict_update(E, E, m, method="fused") == predict_update(E, E, m, method="sdp")


def test_domain_errors_are_set_membership_errors_and_value_errors():
    assert issubclass(SetMembershipError, ValueError)
    assert issubclass(EmptyIntersectionError, SetMembershipError)
    assert issubclass(InconsistentMeasurementError, EmptyIntersectionError)


@pytest.mark.parametrize("bad", [None, 1.5, "7", True, np.random.RandomState(0), np.random.SeedSequence(1)])
def test_rng_must_be_a_seed_or_a_generator(bad):
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(TypeError, match=r"rng must be an int seed or a numpy.random.Generator"):
        E.sample(3, bad)
    with pytest.raises(TypeError, match=r"rng must be an int seed or a numpy.random.Generator"):
        E.sample_boundary(3, bad)


def test_negative_seed_is_rejected():
    with pytest.raises(ValueError, match=r"seed must be >= 0"):
        Ellipsoid.ball([0.0, 0.0], 1.0).sample(3, -1)


# ----------------------------------------------------------------------------
# inputs in the shapes numpy/filterpy users pass (issue 10, item 3): one point or vector as
# (n,), a list, a column (n, 1), a row (1, n), and for n = 1 a scalar; each gives the (n,) call's answer
Q_POINT = np.array([1.25, -0.375])  # exact in float32 too
ONE_POINT = {
    "list": [1.25, -0.375],
    "column": np.array([[1.25], [-0.375]]),
    "column list": [[1.25], [-0.375]],
    "float32 column": np.array([[1.25], [-0.375]], dtype=np.float32),
}
ONE_VECTOR = {**ONE_POINT, "row": np.array([[1.25, -0.375]]), "row list": [[1.25, -0.375]]}


@pytest.mark.parametrize("layout", sorted(ONE_POINT))
def test_queries_take_a_point_as_a_column_or_list(layout):
    E = Ellipsoid(GOOD_C, GOOD_Q)
    q = ONE_POINT[layout]
    for query in ("gauge", "contains", "support", "distance"):
        want = getattr(E, query)(Q_POINT)
        got = getattr(E, query)(q)
        assert np.ndim(got) == 0 and got == want, query
    P = E.closest_point(q)
    assert P.shape == np.shape(q) and np.array_equal(np.ravel(P), E.closest_point(Q_POINT))
    assert np.array_equal(
        np.ravel(E.closest_point(q, method="socp")), E.closest_point(Q_POINT, method="socp")
    )


def test_a_row_is_a_batch_of_one():
    E = Ellipsoid(GOOD_C, GOOD_Q)
    row = Q_POINT[None]
    for query in ("gauge", "contains", "support", "distance"):
        got = getattr(E, query)(row)
        assert np.shape(got) == (1,) and got[0] == getattr(E, query)(Q_POINT), query
    batch = np.vstack([Q_POINT, 2 * Q_POINT])
    assert np.array_equal(E.closest_point(row), E.closest_point(batch)[:1])
    assert E.closest_point(row).shape == (1, 2)


@pytest.mark.parametrize("scalar", [0.7, np.float64(0.7), np.float32(0.5), 2, np.int64(-1)])
def test_one_dimensional_sets_take_a_scalar(scalar):
    E = Ellipsoid([0.2], [[0.36]])
    canonical = np.array([float(scalar)])
    for query in ("gauge", "contains", "support", "distance"):
        assert getattr(E, query)(scalar) == getattr(E, query)(canonical), query
    assert np.array_equal(E.closest_point(scalar), E.closest_point(canonical))
    # for d = 1 an (m, 1) array is m numbers (the batch layout), (1, 1) a batch of one
    assert np.array_equal(E.gauge(np.array([[0.7], [-0.1]])), [E.gauge([0.7]), E.gauge([-0.1])])
    assert E.gauge(np.array([[0.7]])).shape == (1,)
    assert Ellipsoid(scalar, [[0.36]]) == Ellipsoid(canonical, [[0.36]])


@pytest.mark.parametrize("layout", sorted(ONE_VECTOR))
def test_constructors_take_a_centre_in_any_vector_layout(layout):
    c = ONE_VECTOR[layout]
    assert Ellipsoid(c, GOOD_Q) == Ellipsoid(Q_POINT, GOOD_Q)
    assert Ellipsoid.ball(c, 0.5) == Ellipsoid.ball(Q_POINT, 0.5)
    assert Ellipsoid.point(c) == Ellipsoid.point(Q_POINT)
    assert Ellipsoid.from_gaussian(c, GOOD_Q, 0.9) == Ellipsoid.from_gaussian(Q_POINT, GOOD_Q, 0.9)
    E = Ellipsoid(GOOD_C, GOOD_Q)
    assert E.translate(c) == E.translate(Q_POINT) and E + c == E + Q_POINT


@pytest.mark.parametrize("method", ["sdp", "volume", "trace"])
@pytest.mark.parametrize("layout", sorted(ONE_VECTOR))
def test_measurement_y_in_any_vector_layout(layout, method):
    E = Ellipsoid(GOOD_C, GOOD_Q)
    N = Ellipsoid.ball([0.0, 0.0], 0.8)
    y = ONE_VECTOR[layout]
    want = update(E, Measurement(Q_POINT, N), method=method)
    assert update(E, Measurement(y, N), method=method) == want
    assert update(E, [(y, N)], method=method) == want
    W = Ellipsoid.ball([0.0, 0.0], 0.1)
    assert predict_update(E, W, (y, N), method=method) == predict_update(E, W, (Q_POINT, N), method=method)
    f = SetMembershipFilter(E, method=method)
    f.update(y, N)
    assert f.estimate == want


@pytest.mark.parametrize("method", ["sdp", "volume", "trace"])
@pytest.mark.parametrize("y", [0.4, np.float64(0.4), np.array(0.4), [0.4], [[0.4]], np.array([[0.4]])])
def test_one_dimensional_measurement_takes_a_scalar(y, method):
    E = Ellipsoid(GOOD_C, GOOD_Q)
    N, H = Ellipsoid.ball([0.0], 0.3), np.array([[1.0, 0.5]])
    want = update(E, Measurement(np.array([0.4]), N, H), method=method)
    assert update(E, Measurement(y, N, H), method=method) == want
    f = SetMembershipFilter(E, method=method)
    f.update(y, N, H)
    assert f.estimate == want
    f = SetMembershipFilter(E, method=method)
    f.predict_update(Ellipsoid.ball([0.0, 0.0], 0.1), y, noise=N, C=H)
    assert f.estimate == predict_update(
        E, Ellipsoid.ball([0.0, 0.0], 0.1), (np.array([0.4]), N, H), method=method
    )


def test_wrong_shapes_are_refused_naming_the_argument_and_the_layouts():
    E = Ellipsoid(GOOD_C, GOOD_Q)
    one = r"must have shape \(2,\) or \(2, 1\) \(one point\) or \(m, 2\) \(m points\), got "
    for bad in (np.zeros((2, 3)), np.zeros((3, 1)), np.zeros((1, 3)), np.zeros((2, 1, 1)), 1.0):
        with pytest.raises(ValueError, match="x " + one + re.escape(str(np.shape(bad)))):
            E.contains(bad)
        with pytest.raises(ValueError, match="q " + one):
            E.closest_point(bad)
        with pytest.raises(ValueError, match="direction " + one):
            E.support(bad)
    with pytest.raises(ValueError, match=r"x must have shape \(1,\) or a scalar \(one point\) or \(m, 1\)"):
        Ellipsoid([0.0], [[1.0]]).contains([0.1, 0.2])
    N = Ellipsoid.ball([0.0, 0.0], 0.5)
    vec = r"must be a vector of shape \(n,\), \(n, 1\) or \(1, n\) \(a scalar if n = 1\), got an array of "
    f = SetMembershipFilter(E, method="volume")
    with pytest.raises(ValueError, match=r"measurement 0: y " + vec + r"shape \(2, 3\)"):
        f.update(np.zeros((2, 3)), N)
    with pytest.raises(ValueError, match=r"measurement 0: y " + vec + r"shape \(2, 2\)"):
        update(E, Measurement(np.zeros((2, 2)), N))
    with pytest.raises(ValueError, match=r"measurement 0: y has length 3 but the noise set is 2-D"):
        f.update(np.zeros((3, 1)), N)
    with pytest.raises(ValueError, match=r"measurement 0: y has length 1 but the noise set is 2-D"):
        f.update(0.5, N)
    with pytest.raises(ValueError, match=r"b must have length 2, got 3 \(from shape \(3, 1\)\)"):
        E.translate(np.zeros((3, 1)))
    with pytest.raises(ValueError, match=r"center must be a vector of shape \(n,\)"):
        Ellipsoid.ball(np.zeros((2, 2)), 1.0)
