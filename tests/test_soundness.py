"""Soundness where sets are flat or thin (issue 8), judged in exact or 60-digit arithmetic.

Every judge here is independent of the code under test: exact sections and sums
are computed in mpmath at 60 digits from the float inputs (taken as exact), and
membership in a float result by :func:`_helpers.mp_membership` (its own 60-digit
eigen-decomposition) or :func:`_helpers.exact_gauge2_nd` (rational arithmetic).
"""

from __future__ import annotations

import importlib.util
import warnings
from pathlib import Path

import mpmath as mp
import numpy as np
import pytest
from _helpers import (
    chain_case,
    consistent_prior,
    dyadic,
    dyadic_factor,
    exact_gauge2_nd,
    mp_membership,
    on_grid,
    segment_case,
    unit_sphere,
)

from setmem import (
    Ellipsoid,
    EmptyIntersectionError,
    InconsistentMeasurementError,
    Measurement,
    SetMembershipFilter,
    SolverFallbackWarning,
    minkowski_sum,
    predict,
    predict_update,
    update,
)

#: tolerance of the judges on the quadratic form
JUDGE_TOL = 1e-9
mp.mp.dps = 60


def _mpm(A):
    return mp.matrix([[mp.mpf(float(v)) for v in row] for row in np.atleast_2d(A)])


def _exact_section(c, L, n, y, k, rng):
    """``k`` points (mpf) on the relative boundary of ``(c + L B) ∩ {n^T x = y}``, or None if empty."""
    d = len(c)
    Lm, nm, cm = _mpm(L), [mp.mpf(float(v)) for v in n], [mp.mpf(float(v)) for v in c]
    a = [mp.fsum(Lm[j, i] * nm[j] for j in range(d)) for i in range(d)]
    t = mp.mpf(float(y)) - mp.fsum(nm[j] * cm[j] for j in range(d))
    aa = mp.fsum(v * v for v in a)
    u0 = [v * t / aa for v in a]
    rho2 = 1 - mp.fsum(v * v for v in u0)
    if rho2 < 0:
        return None
    pts = []
    for _ in range(k):
        g = [mp.mpf(float(v)) for v in rng.standard_normal(d)]
        ga = mp.fsum(g[i] * a[i] for i in range(d)) / aa
        g = [g[i] - ga * a[i] for i in range(d)]
        gn = mp.sqrt(mp.fsum(v * v for v in g))
        u = [u0[i] + mp.sqrt(rho2) * g[i] / gn for i in range(d)]
        pts.append([cm[j] + mp.fsum(Lm[j, i] * u[i] for i in range(d)) for j in range(d)])
    return pts


def _misses(R, pts):
    return sum(not (g2 <= 1 + JUDGE_TOL and off <= al) for g2, off, al in mp_membership(R, pts))


@pytest.mark.parametrize("seed", range(3))
def test_exact_sensor_near_the_edge_of_a_thin_far_prior_keeps_the_whole_chord(seed):
    """Issue 8.2/8.4: the chord of an exact sensor cutting a thin prior (far from the origin) near its edge.

    Before: 18 of 298 such cases missed an exact end point (worst gauge^2 - 1 = 2.5; 49702 with
    another seed) and contains() rejected 3 more exact points; after: none.
    """
    rng = np.random.default_rng([8, seed])
    bad = rejected_by_contains = 0
    for i in range(24):
        d = (2, 3, 5)[i % 3]
        axes = 10 ** rng.uniform(-0.5, 0, d)
        axes[0] = 10 ** rng.uniform(-7, -2)
        L = dyadic_factor(d, axes, rng)
        c = dyadic(10 ** rng.uniform(2, 6) * rng.standard_normal(d))
        E = Ellipsoid(c, L @ L.T)
        n = rng.standard_normal(d)
        n /= np.linalg.norm(n)
        h = float(np.sqrt(n @ E.shape @ n))
        y = float(n @ c + (1 - 10 ** rng.uniform(-12, -6)) * h * rng.choice([-1, 1]))
        pts = _exact_section(c, L, n, y, 2 if d == 2 else 6, rng)
        if pts is None:
            continue
        R = update(
            E, Measurement([y], Ellipsoid.point([0.0]), n[None]), method=("volume", "sdp", "trace")[i % 3]
        )
        bad += _misses(R, pts)
        X = np.array([[float(v) for v in p] for p in pts])
        rejected_by_contains += int(np.sum(~R.contains(X, tol=JUDGE_TOL)))
    assert bad == 0 and rejected_by_contains == 0


@pytest.mark.parametrize("method", ["sdp", "volume", "trace"])
def test_predict_from_a_point_or_with_a_point_disturbance_is_guarded(method):
    """Issue 8.3: ``A c + B W`` (a point estimate) and ``A E + {w}`` are rounded like every outer bound.

    Before: 181 of 450 cases (d = 2, 3, 5, thin shapes, far centres) missed an exact
    point of the exact image (worst gauge^2 - 1 = 7.6e-3); after: none.
    """
    rng = np.random.default_rng(83)
    bad = 0
    for i in range(12):
        d = (2, 3, 5)[i % 3]
        c = dyadic(10 ** rng.uniform(0, 6) * rng.standard_normal(d))
        A = rng.standard_normal((d, d))
        L = dyadic_factor(d, 10 ** rng.uniform(-6, 0, d), rng) * 2.0 ** int(rng.integers(-10, 10))
        cw = dyadic(rng.standard_normal(d))
        if i % 2:
            E, W, F = Ellipsoid(c, L @ L.T), Ellipsoid.point(cw), _mpm(A) * _mpm(L)
        else:
            E, W, F = Ellipsoid.point(c), Ellipsoid(cw, L @ L.T), _mpm(L)
        base = _mpm(A) * _mpm(c[:, None]) + _mpm(cw[:, None])
        R = predict(E, W, A=A, method=method)
        pts = [[(base + F * _mpm(u[:, None]))[j] for j in range(d)] for u in unit_sphere(8, d, rng)]
        bad += _misses(R, pts)
    assert bad == 0


@pytest.mark.parametrize("method", ["volume", "sdp"])
def test_exactly_consistent_exact_sensors_are_not_rejected(method):
    """Issue 8.5: data with ``y = C x`` exactly (12-bit C, 28-bit x) and ``x`` exactly in the prior.

    The consistency test is an error bound (conditioning, distance from the origin), not a
    fixed 1e-9: none of these is rejected; ``x`` must stay in every estimate (60-digit judge).
    """
    rng = np.random.default_rng(85)
    rejected = 0
    for i in range(9):
        d = (2, 3, 5)[i % 3]
        E, _, _, x, _ = consistent_prior(d, rng, 0.9, thin=(-3, -1))
        assert exact_gauge2_nd(E, x[None])[0] <= 1.0
        f = SetMembershipFilter(E, method=method)
        try:
            for _ in range(2):
                C = on_grid(rng.standard_normal(d), 2.0**-10)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    f.update([float(C @ x)], Ellipsoid.point([0.0]), C[None])
                g2, off, allow = mp_membership(f.estimate, [x])[0]
                assert g2 <= 1 + JUDGE_TOL and off <= allow
        except InconsistentMeasurementError:
            rejected += 1
    assert rejected == 0


def test_inconsistent_exact_sensor_beyond_rounding_is_rejected():
    """The scale-aware test still rejects a plane that misses the set by far more than rounding."""
    E = Ellipsoid([1e5, -2e5, 3e5], np.diag([1.0, 1e-6, 1e-12]))
    f = SetMembershipFilter(E, method="volume")
    f.update([1e5], Ellipsoid.point([0.0]), [[1.0, 0.0, 0.0]])
    before = f.estimate
    with pytest.raises(InconsistentMeasurementError):
        f.update([-2e5 + 1e-2], Ellipsoid.point([0.0]), [[0.0, 1.0, 0.0]])
    assert f.estimate is before


@pytest.mark.parametrize("method", ["volume", "sdp", "trace"])
def test_chains_of_nearly_parallel_exact_sensors_keep_the_truth(method):
    """Issue 8.1(e): chains of 1..d exact sensors on one estimate, exactly consistent data.

    Each plane nearly parallel to the last amplifies the estimate's hull error; a flat
    result must carry it (or be widened off its hull).  Before: 216 of 900 such episodes
    lost the truth at 60 digits (47 of 967 with random planes); after: none, none rejected,
    and ``contains()`` agrees.
    """
    rng = np.random.default_rng([81, "volume sdp trace".split().index(method)])
    lost = rejected = 0
    for i in range(9):
        case = chain_case((2, 3, 5)[i % 3], rng)
        if case is None:
            continue
        E, batches, (x,) = case
        f = SetMembershipFilter(E, method=method)
        try:
            for meas in batches:
                f.update(meas)
                g2, off, allow = mp_membership(f.estimate, [x])[0]
                lost += not (g2 <= 1 + JUDGE_TOL and off <= allow and f.estimate.contains(x, tol=JUDGE_TOL))
        except InconsistentMeasurementError:
            rejected += 1
    assert lost == 0 and rejected == 0


#: cases (seeds of ``_helpers.segment_case``) that lost an end point or were rejected before the fix
SEGMENT_SEEDS = (2, 172, 282, 316, 0, 1, 3, 4, 5, 6, 7, 8)


@pytest.mark.parametrize("method", ["sdp", "fused", "volume", "trace"])
def test_segment_cut_by_thin_strips_keeps_its_exact_end_points(method):
    """Issue 8.1(a): exact sensors (d - 1 of them) make a segment; thin strips cut near its ends.

    The exact set's end points (60 digits) must stay in the result, and the (consistent)
    data must not be rejected.  Before: 5 of ~880 random cases lost one (sdp by gauge^2 - 1
    = 4e-6, closed forms 9e-6: a thin strip's offset cancelled far from the origin, and was
    not relaxed by the segment's hull error) and one was rejected (the first four seeds
    here fail so); after: none.
    """
    lost = rejected = 0
    for s in SEGMENT_SEEDS:
        rng = np.random.default_rng([82, s])
        d = (2, 3, 5)[s % 3]
        case = segment_case(d, rng)
        if case is None:
            continue
        E, batches, ends = case
        R = E
        try:
            for meas in batches:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    if method == "fused":
                        R = predict_update(R, Ellipsoid.point(np.zeros(d)), meas, method="sdp")
                    else:
                        R = update(R, meas, method=method)
        except EmptyIntersectionError:
            rejected += 1
            continue
        lost += _misses(R, ends)
    assert lost == 0 and rejected == 0


def test_chained_exact_sensor_inconsistent_beyond_rounding_is_rejected():
    """After a chain, a plane that misses the segment by 1e-6 (far more than rounding) is rejected."""
    rng = np.random.default_rng(84)
    case = None
    while case is None:
        case = chain_case(3, rng)
    E, _, (x,) = case
    f = SetMembershipFilter(E, method="volume")
    C1, C2 = np.array([1.0, 0.5, -0.25]), np.array([0.25, 1.0, 0.5])
    f.update([float(C1 @ x)], Ellipsoid.point([0.0]), C1[None])
    f.update([float(C2 @ x)], Ellipsoid.point([0.0]), C2[None])
    size = float(np.sqrt(E.eig[0][-1]))
    with pytest.raises(InconsistentMeasurementError):
        f.update([float(C1 @ x) + 1e-3 * size], Ellipsoid.point([0.0]), C1[None])


#: campaign seed 0, episode 435 (fused, d = 2, family exact), step 8: the estimate, A, W and
#: (y, noise variance, C) of two strips and an exact sensor, the truth on both strips' boundaries
TANGENT = dict(
    c=[18262.2392406745, 17053.41508365541],
    Q=[[0.0003330959100005559, 7.256072857627015e-05], [7.256072857627015e-05, 9.165961723393914e-05]],
    A=[[0.9799689611079442, 0.007799696469489011], [-0.007799696469489011, 0.9799689611079444]],
    W=[[0.0006464080597765354, 0.00013165489381671716], [0.00013165489381671716, 0.00010428458312357133]],
    meas=[
        (-37643.23130593921, 9.986091699979996e-07, [-1.0225454312330635, -1.1592051765055322]),
        (-11393.628271413818, 1.7124810883839189e-06, [-1.2783305653649912, 0.7033419828908052]),
        (-22635.00331043935, 0.0, [-0.5580924997497839, -0.7588038084137955]),
    ],
)


def _on_line_intervals(meas):
    """At 60 digits: the exact sensor's line ``x(t) = (t, (y3 - a t) / b)``, each strip's interval of t."""
    (y3, _, (a, b)) = [(mp.mpf(y), v, [mp.mpf(c) for c in C]) for y, v, C in meas][-1]
    ivs = []
    for y, v, C in meas[:-1]:
        s, o = mp.mpf(C[0]) - mp.mpf(C[1]) * a / b, mp.mpf(C[1]) * y3 / b
        ends = sorted((mp.mpf(y) + sg * mp.sqrt(mp.mpf(v)) - o) / s for sg in (-1, 1))
        ivs.append((ends, abs(s)))
    return (lambda t: [t, (y3 - a * t) / b]), ivs


def _tangent_step(meas, method):
    E = Ellipsoid(TANGENT["c"], TANGENT["Q"])
    data = [Measurement([y], Ellipsoid([0.0], [[v]]), np.array([C])) for y, v, C in meas]
    return predict_update(E, Ellipsoid([0.0, 0.0], TANGENT["W"]), data, A=TANGENT["A"], method=method)


@pytest.mark.parametrize("method", ["fused", "volume", "sdp"])
def test_strips_touching_on_an_exact_sensor_within_rounding_are_not_rejected(method):
    """Issue 8 (campaign residual): two strips touching at the truth on an exact sensor's line.

    At 60 digits the line's two strip intervals miss each other by 4.5e-11 (about one
    ulp of ``y_1``, the rounding of ``y = fl(C x + v)``): the data are inconsistent only
    within their rounding.  Before: rejected (``InconsistentMeasurementError`` in the
    campaign; the volume certificate ``k = -3.2e-9``); after: the estimate holds both
    touching end points (60-digit judge).  Moved apart by 1e-5 of a strip's width (7000
    ulps, beyond the rounding bound) the data are rejected; moved together they are accepted.
    """
    line, (((lo1, hi1), s1), ((lo2, hi2), _)) = _on_line_intervals(TANGENT["meas"])
    gap = max(lo1, lo2) - min(hi1, hi2)
    assert 0 < gap * s1 < 2 * np.spacing(abs(TANGENT["meas"][0][0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        R = _tangent_step(TANGENT["meas"], method)
        assert _misses(R, [line(max(lo1, lo2)), line(min(hi1, hi2))]) == 0
        y2, v2, C2 = TANGENT["meas"][1]
        for sign in (-1, 1):
            moved = [TANGENT["meas"][0], (y2 + sign * 1e-5 * np.sqrt(v2), v2, C2), TANGENT["meas"][2]]
            _, (((lo1, hi1), _), ((lo2, hi2), _)) = _on_line_intervals(moved)
            if max(lo1, lo2) > min(hi1, hi2):
                with pytest.raises(EmptyIntersectionError):
                    _tangent_step(moved, method)
            else:
                _tangent_step(moved, method)


@pytest.mark.parametrize("method", ["volume", "trace", "sdp", "fused"])
@pytest.mark.parametrize("half", [1e8, 1e9, 1e12, 1e15])
def test_a_strip_far_wider_than_the_set_warns_nothing_and_keeps_the_set(half, method):
    """Issue 8 (divide-by-zero warnings): a strip so wide that its factor's ``S^2 < eps/2`` in every axis.

    Then ``gam - 1`` rounds to ``-1`` and the closed-form pencil's ``x(lambda = 1) = 0``:
    before, ``RuntimeWarning: divide by zero`` for a 1-D set, or a segment (an exact
    sensor through a disc); thin strips (half-width 1e-8..1e-16 of the set, through,
    near the edge of and far from thin, flat and round sets, 1-3 rows, flat noise
    sets) never warned.  After: no warning, and the exact set (the set itself) is kept.
    """
    strip = Measurement([0.5], Ellipsoid.ball([0.0], half), [[1.0]])
    line = Measurement([0.0], Ellipsoid.point([0.0]), [[0.0, 1.0]])
    wide2 = Measurement([0.5], Ellipsoid.ball([0.0], half), [[1.0, 1.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", SolverFallbackWarning)
        for E, meas, ends in [
            (Ellipsoid([0.0], [[1.0]]), [strip], [[1.0], [-1.0]]),
            (Ellipsoid.ball([0.0, 0.0], 1.0), [line, wide2], [[1.0, 0.0], [-1.0, 0.0]]),
        ]:
            if method == "fused":
                R = predict_update(E, Ellipsoid.point(np.zeros(E.dim)), meas, method=method)
            else:
                R = update(E, meas, method=method)
            assert _misses(R, ends) == 0


@pytest.mark.parametrize("method", ["volume", "trace", "sdp", "fused"])
@pytest.mark.parametrize("half", [1e9, 1e10, 1e12])
@pytest.mark.parametrize("cut", [-0.5, -0.999, 0.5])
def test_a_strip_far_wider_than_the_set_cutting_it_keeps_the_exact_cut(cut, half, method):
    """Issue 8 (campaign seed 0, episodes 3829 and 6830): a strip whose ``S^2 < eps/2`` ends inside the set.

    ``[-1, 1] ∩ {|y - x| <= half}``, ``y = cut - half``: the exact set is ``[-1, y + half]``
    (60 digits from the float data).  The pencil's ``x_j = 1 + lambda (gam_j - 1)`` dropped
    ``gam_j = half^-2`` and near ``lambda = 1`` its ``k`` went negative: before, the closed
    forms rejected the consistent data for ``cut < 0`` and ``half`` 1e9..1e12 (certificate
    ``k ~ -1e-9``); after, both exact end points are kept.  A strip ending at ``-1.01``
    (inconsistent by 1e-2, far beyond rounding) is still rejected by the closed forms.
    """
    E = Ellipsoid([0.0], [[1.0]])

    def step(y):
        meas = [Measurement([y], Ellipsoid.ball([0.0], half), [[1.0]])]
        if method == "fused":
            return predict_update(E, Ellipsoid.point([0.0]), meas, method="sdp")
        return update(E, meas, method=method)

    y = cut - half
    top = mp.mpf(y) + mp.sqrt(mp.mpf(float(Ellipsoid.ball([0.0], half).shape[0, 0])))
    assert -1 < top < 1  # the exact set [-1, top] is a proper part of the interval
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SolverFallbackWarning)
        assert _misses(step(y), [[-1.0], [top]]) == 0
        if method in ("volume", "trace"):  # (the SDP does not prove such emptiness for half >= 1e10)
            assert mp.mpf(-1.01 - half) + mp.sqrt(mp.mpf(half) ** 2) < -1
            with pytest.raises(EmptyIntersectionError):
                step(-1.01 - half)


#: campaign seed 0, episodes 3829 (volume) and 6830 (trace), family segment, the rejected step:
#: prior ``(c, Q)``, one update of an exact sensor and three strips ``(y, noise variance, C)``,
#: the exact end points of segment ∩ strips (45 digits of ``_helpers.segment_case``'s 60)
WIDE_CUT = {
    3829: dict(
        c=[-0.8354493752121925, 0.924860842525959],
        Q=[[0.06285993273706936, 0.24271086174478285], [0.24271086174478285, 0.9371400804006562]],
        meas=[
            (-0.6580473004723899, 0.0, [0.267578125, -0.474609375]),
            (2.127003820125246, 1.907053358133867e-12, [-1.681143616265143, 0.7853479440264507]),
            (-0.3180359343640666, 4.109629358206869e-16, [0.5755975736269958, 0.1799789053145714]),
            (-0.541283162439144, 0.0005267763143587801, [-0.2766259829273615, -0.8711429059179141]),
        ],
        ends=[
            [
                "-0.838287942759393296705958107607135477976844738",
                "0.913887941085706792400955459908734319000708933",
            ],
            [
                "-0.838287942759404593200361386426076871713997914",
                "0.913887941085700423595468837693940199897869489",
            ],
        ],
    ),
    6830: dict(
        c=[209.9513053894043, -358.75430488586426],
        Q=[[0.9711889429064868, -0.16727525228709794], [-0.16727525228709794, 0.02881108933735277]],
        meas=[
            (267.69586904346943, 0.0, [-0.5693359375, -1.0791015625]),
            (-1.2239625406319126, 1.0837704223528203e-18, [-0.9808206198627716, -0.569968743565529]),
            (-791.1399534443837, 2.0375012849691198e-05, [-0.8871094858864396, 1.6869216944513448]),
            (22.85814265769319, 0.00012942477050910847, [0.014702585734717319, -0.055096266285882]),
        ],
        ends=[
            [
                "209.699917976377937143439406057089588619974179",
                "-358.710970208815414178393822381251792004927553",
            ],
            [
                "209.699917976099976586520488500137674000724418",
                "-358.710970208668761685467370855728745649250983",
            ],
        ],
    ),
}


@pytest.mark.parametrize("method", ["volume", "trace", "sdp", "fused"])
@pytest.mark.parametrize("episode", sorted(WIDE_CUT))
def test_segment_cut_by_a_strip_far_wider_than_it_is_not_rejected(episode, method):
    """Issue 8 (campaign residual): the two rejections of ``--steps 100000 --seed 0`` (segment family).

    After the exact sensor the segment is 1e-11..1e-9 long; the last strip is 1e8..1e9 times
    wider and ends inside it (:func:`test_a_strip_far_wider_than_the_set_cutting_it_keeps_the_exact_cut`).
    At 60 digits both end points satisfy every datum (the data are consistent) up to one
    rounding of the noise variance (``fl(w^2)`` stored, ``w`` used to draw ``y``).  Before: the
    volume / trace updates were rejected (certificates ``k = -8.5e-12``, ``-9.6e-9``); after:
    accepted by every method, with both end points in the estimate.
    """
    case = WIDE_CUT[episode]
    ends = [[mp.mpf(v) for v in e] for e in case["ends"]]
    for y, v, C in case["meas"]:
        for e in ends:
            r = abs(mp.mpf(y) - mp.fsum(mp.mpf(a) * x for a, x in zip(C, e)))
            assert r <= mp.sqrt(mp.mpf(v)) * (1 + mp.mpf(2) ** -52) + mp.mpf(10) ** -40  # 45 digits
    E = Ellipsoid(case["c"], case["Q"])
    data = [Measurement([y], Ellipsoid([0.0], [[v]]), np.array([C])) for y, v, C in case["meas"]]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", SolverFallbackWarning)
        if method == "fused":
            R = predict_update(E, Ellipsoid.point([0.0, 0.0]), data, method="sdp")
        else:
            R = update(E, data, method=method)
    assert _misses(R, ends) == 0


# ----------------------------------------------------------------------------
# issue 8.7: bad input
@pytest.mark.parametrize("bad", [[1 + 1j, 0.0], ["1", "0"]])
def test_complex_and_string_arrays_are_type_errors(bad):
    with pytest.raises(TypeError, match=r"center must be real numbers"):
        Ellipsoid(bad, np.eye(2))
    with pytest.raises(TypeError, match=r"shape must be real numbers"):
        Ellipsoid([0.0, 0.0], np.eye(2) * (1 + 0j))
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(TypeError, match=r"x must be real numbers"):
        E.contains(np.array([0.5 + 0.5j, 0.0]))
    with pytest.raises(TypeError, match=r"A must be real numbers"):
        E.affine(np.eye(2) * 1j)
    with pytest.raises(TypeError, match=r"radius must be a real number"):
        Ellipsoid.ball([0.0, 0.0], "1")


@pytest.mark.parametrize("method", ["sdp", "volume", "trace"])
def test_overflowing_minkowski_sum_raises(method):
    big = Ellipsoid([0.0, 0.0], np.diag([1e308, 1.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # and no RuntimeWarning on the way
        with pytest.raises(ValueError, match=r"overflows"):
            minkowski_sum(big, big, method=method)


def test_a_noise_that_is_not_an_ellipsoid_is_blamed():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(TypeError, match=r"noise must be an Ellipsoid, got ndarray"):
        update(E, ([0.1, 0.0], np.eye(2)))
    f = SetMembershipFilter(E, method="volume")
    with pytest.raises(TypeError, match=r"noise must be an Ellipsoid"):
        f.update(([0.1, 0.0], np.eye(2)))
    assert f.estimate is E


def test_tiny_and_huge_scales():
    """A ball whose shape underflows is refused; tiny offsets are not squared to 0; huge volumes are inf."""
    with pytest.raises(ValueError, match=r"cannot be stored"):
        Ellipsoid.ball([0.0, 0.0], 1e-170)
    assert not Ellipsoid.point([0.0, 0.0]).contains([2e-170, 0.0])
    r = 1e-150
    B = Ellipsoid.ball([0.0, 0.0], r)
    assert B.contains([0.5 * r, 0.0]) and not B.contains([2 * r, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert Ellipsoid([0.0, 0.0], np.diag([1e308, 1e308])).volume == np.inf
        assert Ellipsoid([0.0, 0.0], np.diag([1e-300, 1e-300])).volume == pytest.approx(np.pi * 1e-300)


# ----------------------------------------------------------------------------
# the campaign (benchmarks/soundness_campaign.py): a small share by default, 5,000 steps with -m slow
def _campaign():
    path = Path(__file__).resolve().parents[1] / "benchmarks" / "soundness_campaign.py"
    spec = importlib.util.spec_from_file_location("soundness_campaign", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize(
    "steps", [pytest.param(24, id="quick"), pytest.param(5000, id="share", marks=pytest.mark.slow)]
)
def test_soundness_campaign_share(steps):
    camp = _campaign()
    res = camp.campaign(steps, seed=11, episode_steps=4 if steps < 100 else camp.EPISODE_STEPS)
    total = sum(c["steps"] for c in res.values())
    assert total >= steps * 0.9
    assert sum(c["violations"] for c in res.values()) == 0
    assert sum(c["rejected"] for c in res.values()) == 0  # the data are consistent


def test_campaign_selection_replays_the_episodes_of_the_full_campaign():
    """``--methods/--dims`` run the full campaign's episodes with those cells; ``--episode i`` replays one."""
    camp = _campaign()
    sel = camp.campaign(8, seed=3, episode_steps=4, methods=["volume"], dims=[2])
    assert [camp.cell(i)[:2] for i in (1, 13)] == [("volume", 2)] * 2
    one = [camp.campaign(0, seed=3, episode_steps=4, episodes=[i])[("volume", 2)] for i in (1, 13)]
    assert sel[("volume", 2)] == one[0] + one[1] and sel[("volume", 2)]["steps"] == 8
    assert all(not c for key, c in sel.items() if key != ("volume", 2))
