"""Bad input raises a clear, specific error and changes nothing."""

from __future__ import annotations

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
        ([[0.0, 0.0]], GOOD_Q, r"center must be a 1-D vector"),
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
    with pytest.raises(ValueError, match=r"shape \(2,\) or \(m, 2\)"):
        E.contains([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"NaN or infinite"):
        E.contains([np.nan, 0.0])
    with pytest.raises(ValueError, match=r"shape \(2,\) or \(m, 2\)"):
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
