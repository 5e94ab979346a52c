"""The Ellipsoid value object and the closest-point projection.

Every check uses a computation that does not share the code's method:
Monte Carlo, dense boundary grids, explicit factors ``c + L u``, exact
rational arithmetic, the chi-square law, the ellipse arc-length integral.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from _helpers import (
    exact_gauge2,
    make_ellipsoid,
    random_center,
    random_factor,
    unit_ball,
    unit_sphere,
)
from scipy import stats

from setmem import Ellipsoid

#: Monte Carlo checks: allowed deviation in binomial standard deviations
MC_SIGMAS = 5.0
#: Newton vs SOCP closest points, relative to max(1, |q - c|)
NEWTON_SOCP_RTOL = 1e-6
#: KKT residuals of the Newton projection (boundary gauge, parallelism), relative
KKT_RTOL = 1e-9
#: Newton distance may not exceed a brute-force boundary minimum by more than this (relative)
BRUTE_RTOL = 1e-12
#: brute-force minimum over the dense boundary is above the true distance by at most (relative)
BRUTE_GAP_2D = 1e-7
#: 3-D: covering radius of the Fibonacci grid in units of sqrt(4 pi / N) (generous)
BRUTE_COVER_3D = 1.0
#: support function vs dense boundary max (relative gap of the grid)
SUPPORT_GAP = 1e-6
#: gauge of boundary samples
BOUNDARY_GAUGE_RTOL = 1e-12
#: exactness of affine images (relative, on the quadratic form)
AFFINE_RTOL = 1e-10
#: KS-test p-value floor (fixed seeds, so deterministic)
KS_PMIN = 1e-3
#: contains() accuracy on thin shapes, in units of eps * cond(Q) (backward-stable bound)
CONTAINS_ROUNDOFF_FACTOR = 64.0
#: and the absolute floor of that accuracy check
CONTAINS_RTOL = 1e-9

KINDS = ("generic", "round", "thin")
DEGENERATE = [
    ("point2", np.zeros(2), np.zeros((2, 2))),
    (
        "segment2",
        np.array([1.0, -1.0]),
        np.array([[4.0, 2.0], [2.0, 1.0]]),
    ),  # along (2, 1), half-length sqrt(5)
    ("disc3", np.array([0.0, 1.0, 2.0]), np.diag([4.0, 1.0, 0.0])),
    ("point3", np.array([1.0, 2.0, 3.0]), np.zeros((3, 3))),
]


def random_ellipsoid(kind, d, rng):
    L = random_factor(kind, d, rng)
    c = random_center(d, rng)
    return make_ellipsoid(c, L), c, L


def binom_ok(count, n, p):
    return abs(count - n * p) <= MC_SIGMAS * math.sqrt(n * p * (1 - p)) + 1


# ----------------------------------------------------------------------------
# construction, value semantics, immutability
def test_basic_properties_against_explicit_formulas():
    E = Ellipsoid([1.0, 2.0], [[9.0, 0.0], [0.0, 4.0]])
    assert E.dim == 2 and E.rank == 2
    assert E.volume == pytest.approx(math.pi * 3 * 2, rel=1e-14)
    np.testing.assert_allclose(E.semi_axes, [2.0, 3.0], rtol=1e-14)
    E3 = Ellipsoid.ball([0.0, 0.0, 0.0], 2.0)
    assert E3.volume == pytest.approx(4 / 3 * math.pi * 8, rel=1e-14)
    assert Ellipsoid.point([1.0, 2.0]).volume == 0.0


@pytest.mark.parametrize("d", [2, 3])
def test_volume_against_monte_carlo(d):
    """Volume = fraction of a bounding box inside, independent gauge (explicit factor)."""
    rng = np.random.default_rng(100 + d)
    for kind in ("generic", "round"):
        E, c, L = random_ellipsoid(kind, d, rng)
        half = np.sqrt(np.sum(L**2, axis=1))  # exact half-widths of the bounding box
        n = 400_000
        X = c + (2 * rng.random((n, d)) - 1) * half
        U = np.linalg.solve(L, (X - c).T).T
        frac = np.mean(np.sum(U**2, axis=1) <= 1.0)
        box = float(np.prod(2 * half))
        p = E.volume / box
        assert binom_ok(frac * n, n, p), (kind, frac, p)


@pytest.mark.parametrize("d", [2, 3])
def test_contains_matches_explicit_factor(d):
    """c + L u is in E exactly for |u| <= 1 (strictly inside / outside by 1e-6)."""
    rng = np.random.default_rng(200 + d)
    for kind in KINDS:
        E, c, L = random_ellipsoid(kind, d, rng)
        U = unit_sphere(20_000, d, rng)
        inner = c + (U * (1 - 1e-6)) @ L.T
        outer = c + (U * (1 + 1e-6)) @ L.T
        assert np.all(E.contains(inner)), kind
        assert not np.any(E.contains(outer)), kind
        # single point -> bool; rows -> bool array
        assert E.contains(c) is True
        assert E.contains(inner[:5]).shape == (5,)


@pytest.mark.parametrize("d", [2, 3])
def test_contains_accuracy_on_thin_shapes_vs_exact_arithmetic(d):
    """E.gauge^2 agrees with rational arithmetic to 1e-9 + 64 eps cond(Q) (backward-stable bound)."""
    rng = np.random.default_rng(300 + d)
    worst = 0.0
    for _ in range(20):
        E, c, L = random_ellipsoid("thin", d, rng)
        X = c + unit_sphere(300, d, rng) @ L.T
        ge = exact_gauge2(E, X)
        gf = E.gauge(X) ** 2
        w = np.linalg.eigvalsh(E.shape)
        bound = CONTAINS_RTOL + CONTAINS_ROUNDOFF_FACTOR * np.finfo(float).eps * w[-1] / w[0]
        err = np.max(np.abs(gf - ge))
        worst = max(worst, err / bound)
        assert err <= bound
    print(f"\nthin contains: worst gauge^2 error / bound = {worst:.3g}")


def test_immutability():
    """Arrays are read-only; attributes cannot be rebound; input arrays are copied."""
    c = np.array([1.0, 2.0])
    Q = np.array([[2.0, 0.5], [0.5, 1.0]])
    E = Ellipsoid(c, Q)
    c[0] = 100.0
    Q[0, 0] = 100.0
    assert E.center[0] == 1.0 and E.shape[0, 0] == 2.0
    with pytest.raises(ValueError, match="read-only"):
        E.center[0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        E.shape[0, 1] = 5.0
    w, _ = E.eig
    with pytest.raises(ValueError, match="read-only"):
        w[0] = 0.0
    with pytest.raises(AttributeError):
        E.center = np.zeros(2)
    with pytest.raises(AttributeError):
        E.new_attribute = 1
    # operations return new objects and leave E unchanged
    F = E.scale(2.0)
    assert F is not E and E.shape[0, 0] == 2.0


def test_value_semantics_dict_roundtrip_eq_hash():
    rng = np.random.default_rng(4)
    E, _, _ = random_ellipsoid("generic", 3, rng)
    d = json.loads(json.dumps(E.to_dict()))
    F = Ellipsoid.from_dict(d)
    assert F == E and hash(F) == hash(E) and F is not E
    assert len({E, F}) == 1
    G = Ellipsoid(E.center + 1e-3, E.shape)
    assert G != E
    assert (E == "not an ellipsoid") is False


# ----------------------------------------------------------------------------
# Gaussian confidence ellipsoids
@pytest.mark.parametrize("d,p", [(2, 0.9), (3, 0.5), (2, 0.99)])
def test_from_gaussian_probability_monte_carlo(d, p):
    """Fraction of Gaussian samples inside ~ probability (binomial bound)."""
    rng = np.random.default_rng(500 + d)
    A = rng.standard_normal((d, d))
    cov = A @ A.T + 0.1 * np.eye(d)
    mean = rng.standard_normal(d)
    E = Ellipsoid.from_gaussian(mean, cov, p)
    n = 200_000
    X = rng.multivariate_normal(mean, cov, size=n)
    count = int(np.sum(E.contains(X, tol=0.0)))
    assert binom_ok(count, n, p), (count / n, p)
    # shape is cov times the chi-square quantile (independent: scipy's chi2 isf)
    np.testing.assert_allclose(E.shape, cov * stats.chi2.isf(1 - p, d), rtol=1e-10)


# ----------------------------------------------------------------------------
# affine images and support function
@pytest.mark.parametrize("d", [2, 3])
def test_affine_image_exact(d):
    """A @ E + b maps sampled interior/boundary points in and boundary to boundary."""
    rng = np.random.default_rng(600 + d)
    for kind in KINDS:
        E, c, L = random_ellipsoid(kind, d, rng)
        A = rng.standard_normal((d, d))
        b = rng.standard_normal(d)
        F = A @ E + b
        G = E.affine(A, b)
        assert F.isclose(G, rtol=1e-14, atol=1e-14)
        U = unit_sphere(5000, d, rng)
        Xb = c + U @ L.T
        Yb = Xb @ A.T + b
        g2 = F.gauge(Yb) ** 2
        cond = np.linalg.cond(F.shape)
        assert np.max(np.abs(g2 - 1)) <= AFFINE_RTOL + 64 * np.finfo(float).eps * cond, kind
        Xi = c + unit_ball(5000, d, rng) @ L.T
        assert np.all(F.contains(Xi @ A.T + b))
        # points just outside E map outside the image (A invertible)
        Xo = c + (U * 1.001) @ L.T
        assert not np.any(F.contains(Xo @ A.T + b))


def test_affine_rectangular_projection_and_support():
    """A (k x d) image: projections of a 3-D ellipsoid to 2-D and 1-D."""
    rng = np.random.default_rng(7)
    E, c, L = random_ellipsoid("generic", 3, rng)
    A = rng.standard_normal((2, 3))
    F = A @ E
    assert F.dim == 2
    Y = (c + unit_sphere(100_000, 3, rng) @ L.T) @ A.T
    assert np.all(F.contains(Y))
    # tight: the image's support function equals the max over the mapped points
    D = unit_sphere(50, 2, rng)
    hmax = np.max(Y @ D.T, axis=0)
    np.testing.assert_allclose(F.support(D), hmax, rtol=2e-3)
    assert np.all(F.support(D) >= hmax - 1e-12)
    a = rng.standard_normal((1, 3))
    I1 = E.affine(a)
    lo, hi = float(I1.center[0] - I1.semi_axes[0]), float(I1.center[0] + I1.semi_axes[0])
    np.testing.assert_allclose([lo, hi], [-E.support(-a[0]), E.support(a[0])], rtol=1e-12)


@pytest.mark.parametrize("d", [2, 3])
def test_support_against_dense_boundary(d):
    """h(u) = c.u + sqrt(u Q u) vs max over dense boundary points c + L s."""
    rng = np.random.default_rng(800 + d)
    for kind in KINDS:
        E, c, L = random_ellipsoid(kind, d, rng)
        S = unit_sphere(400_000 if d == 3 else 100_000, d, rng)
        B = c + S @ L.T
        U = unit_sphere(40, d, rng)
        h = E.support(U)
        hmax = np.max(B @ U.T, axis=0)
        assert np.all(h >= hmax - 1e-12 * (1 + np.abs(hmax)))
        gap = 1e-3 if d == 3 else SUPPORT_GAP
        assert np.all(h - hmax <= gap * (1 + np.abs(h))), kind
        assert isinstance(E.support(U[0]), float)


# ----------------------------------------------------------------------------
# sampling
@pytest.mark.parametrize("d", [2, 3])
def test_sample_uniform(d):
    """All samples inside; fraction inside E.scale(1/2) ~ 2^-d; gauge^d ~ U(0,1) (KS)."""
    rng = np.random.default_rng(900 + d)
    for kind in ("generic", "thin"):
        E, c, L = random_ellipsoid(kind, d, rng)
        n = 100_000
        X = E.sample(n, np.random.default_rng(1))
        assert X.shape == (n, d)
        U = np.linalg.solve(L, (X - c).T).T  # independent coordinates
        r = np.linalg.norm(U, axis=1)
        assert np.all(r <= 1 + 1e-9)
        assert binom_ok(int(np.sum(r <= 0.5)), n, 0.5**d)
        assert stats.kstest(r**d, "uniform").pvalue > KS_PMIN
        # directions uniform: the mean of U is ~0 and its covariance ~ I/(d+2)
        np.testing.assert_allclose(U.mean(axis=0), 0.0, atol=0.01)
        np.testing.assert_allclose(np.cov(U.T), np.eye(d) / (d + 2), atol=0.01)
    # same seed -> same samples; different seed -> different
    E = Ellipsoid.ball(np.zeros(d), 1.0)
    np.testing.assert_array_equal(E.sample(10, 3), E.sample(10, 3))
    assert not np.array_equal(E.sample(10, 3), E.sample(10, 4))


def _arc_length_cdf(a, b):
    """CDF of arc length along x = (a cos t, b sin t), t in [-pi, pi], by a dense trapezoid rule."""
    t = np.linspace(-np.pi, np.pi, 200_001)
    speed = np.hypot(a * np.sin(t), b * np.cos(t))
    s = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * np.diff(t))])
    return t, s / s[-1]


def test_sample_boundary_gauge_and_arc_length_uniform_2d():
    """Boundary samples have gauge 1 and are uniform in arc length (KS vs the exact CDF)."""
    rng = np.random.default_rng(1000)
    a, b = 3.0, 0.4
    R = np.array([[math.cos(0.7), -math.sin(0.7)], [math.sin(0.7), math.cos(0.7)]])
    c = np.array([1.0, -2.0])
    E = Ellipsoid(c, R @ np.diag([a * a, b * b]) @ R.T)
    X = E.sample_boundary(20_000, rng)
    np.testing.assert_allclose(E.gauge(X), 1.0, atol=BOUNDARY_GAUGE_RTOL)
    Y = (X - c) @ R  # principal frame
    t = np.arctan2(Y[:, 1] / b, Y[:, 0] / a)
    tg, F = _arc_length_cdf(a, b)
    u = np.interp(t, tg, F)
    assert stats.kstest(u, "uniform").pvalue > KS_PMIN
    # the check has power: the parameter angle t itself is far from arc-length uniform
    assert stats.kstest((t + np.pi) / (2 * np.pi), "uniform").pvalue < 1e-10


def test_sample_boundary_3d_gauge_and_surface_uniform():
    """3-D: gauge 1; for a spheroid, the area fraction of the cap |z| > h/2 matches the exact formula."""
    rng = np.random.default_rng(1001)
    E = Ellipsoid([0.0, 0.0, 0.0], np.diag([1.0, 1.0, 9.0]))  # prolate spheroid, a = 1, c = 3
    X = E.sample_boundary(40_000, rng)
    np.testing.assert_allclose(E.gauge(X), 1.0, atol=BOUNDARY_GAUGE_RTOL)
    # surface area density of a spheroid of revolution about z (a=1, c=3): dA = 2 pi r(z) ds
    z = np.linspace(-3, 3, 400_001)
    r = np.sqrt(np.maximum(1 - (z / 3) ** 2, 0))
    dens = r * np.sqrt(1 + (z / 9) ** 2 / np.maximum(r**2, 1e-300))  # r * sqrt(1 + r'(z)^2)
    dens[[0, -1]] = 0.0
    cdf = np.concatenate([[0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(z))])
    cdf /= cdf[-1]
    u = np.interp(X[:, 2], z, cdf)
    assert stats.kstest(u, "uniform").pvalue > KS_PMIN


def test_boundary_points_shapes_and_gauge():
    E2 = Ellipsoid([1.0, 2.0], [[4.0, 1.0], [1.0, 1.0]])
    P = E2.boundary_points(64)
    assert P.shape == (64, 2)
    np.testing.assert_allclose(P[0], P[-1], atol=1e-12)
    np.testing.assert_allclose(E2.gauge(P), 1.0, atol=1e-12)
    E3 = Ellipsoid.ball([0.0, 0.0, 1.0], 2.0)
    G = E3.boundary_points(10)
    assert G.shape == (10, 20, 3)
    np.testing.assert_allclose(np.linalg.norm(G - [0, 0, 1], axis=-1), 2.0, rtol=1e-12)


# ----------------------------------------------------------------------------
# closest point and distance
def _queries(E, c, L, rng, n):
    d = len(c)
    U = unit_sphere(n, d, rng)
    rad = np.concatenate([rng.uniform(0.0, 0.99, n // 4), rng.uniform(1.001, 5.0, n - n // 4)])
    rng.shuffle(rad)
    Q = c + (U * rad[:, None]) @ L.T
    # also points far away and some in the thin directions
    Q[: n // 10] = c + 20 * unit_sphere(n // 10, d, rng)
    return Q


@pytest.mark.parametrize(
    "d,n",
    [(2, 20), pytest.param(2, 60, marks=pytest.mark.slow), pytest.param(3, 60, marks=pytest.mark.slow)],
)
def test_closest_point_newton_vs_socp(d, n):
    """Newton and SOCP agree to NEWTON_SOCP_RTOL * max(1, |q - c|); prints the largest gap."""
    rng = np.random.default_rng(1100 + d)
    worst, worst_kind, bad = 0.0, None, []
    for kind in (*KINDS, "segment"):
        E, c, L = random_ellipsoid(kind, d, rng)
        Q = _queries(E, c, L, rng, n)
        Pn = E.closest_point(Q, method="newton")
        Ps = E.closest_point(Q, method="socp")
        scale = np.maximum(1.0, np.linalg.norm(Q - c, axis=1))
        gap = np.linalg.norm(Pn - Ps, axis=1) / scale
        if gap.max() > worst:
            worst, worst_kind = float(gap.max()), kind
        dn = E.distance(Q, method="newton")
        ds = E.distance(Q, method="socp")
        # the exact minimiser cannot be beaten: Newton's distance <= SOCP's (up to SOCP's own accuracy)
        assert np.all(dn <= ds + 1e-9 * scale), kind
        if np.any(gap > NEWTON_SOCP_RTOL):
            i = int(np.argmax(gap))
            bad.append((kind, float(gap[i]), float(ds[i] - dn[i])))
    print(
        f"\nlargest Newton/SOCP closest-point disagreement ({d}-D): {worst:.3g} "
        f"(relative to max(1,|q-c|)), kind {worst_kind}"
    )
    assert not bad, "Newton and SOCP disagree (kind, gap, SOCP distance - Newton distance): " + str(bad)


@pytest.mark.parametrize("d", [2, 3])
def test_closest_point_kkt(d):
    """Outside: on the boundary, q - x = mu Q^-1 (x - c) with mu > 0; inside: unchanged, distance 0."""
    rng = np.random.default_rng(1200 + d)
    for kind in KINDS:
        E, c, L = random_ellipsoid(kind, d, rng)
        Q = _queries(E, c, L, rng, 4000)
        P = E.closest_point(Q)
        U = np.linalg.solve(L, (Q - c).T).T
        inside = np.sum(U**2, axis=1) <= 1.0
        np.testing.assert_array_equal(P[inside], Q[inside])
        np.testing.assert_array_equal(E.distance(Q[inside]), 0.0)
        Po, Qo = P[~inside], Q[~inside]
        Up = np.linalg.solve(L, (Po - c).T).T
        np.testing.assert_allclose(np.sum(Up**2, axis=1), 1.0, atol=KKT_RTOL * 10)
        # normal at x: n = Q^-1 (x - c) = L^-T u
        N = np.linalg.solve(L.T, Up.T).T
        Rr = Qo - Po
        mu = np.sum(Rr * N, axis=1) / np.sum(N * N, axis=1)
        assert np.all(mu > 0), kind
        resid = np.linalg.norm(Rr - mu[:, None] * N, axis=1) / np.maximum(np.linalg.norm(Rr, axis=1), 1e-300)
        assert np.max(resid) <= 1e-6, (kind, resid.max())
        np.testing.assert_allclose(E.distance(Qo), np.linalg.norm(Rr, axis=1), rtol=1e-14)


@pytest.mark.parametrize("d", [2, 3])
def test_distance_against_brute_force(d):
    """Newton distance <= min over 1e5 dense boundary points, and close to it."""
    rng = np.random.default_rng(1300 + d)
    for kind in KINDS:
        E, c, L = random_ellipsoid(kind, d, rng)
        if d == 2:
            t = np.linspace(0, 2 * np.pi, 100_000, endpoint=False)
            S = np.column_stack([np.cos(t), np.sin(t)])
            gap = BRUTE_GAP_2D
        else:  # Fibonacci sphere, 1e5 points
            k = np.arange(100_000) + 0.5
            phi = np.arccos(1 - 2 * k / 100_000)
            th = np.pi * (1 + 5**0.5) * k
            S = np.column_stack([np.cos(th) * np.sin(phi), np.sin(th) * np.sin(phi), np.cos(phi)])
            # rigorous: every boundary point is within (covering radius) * |L| of a grid point
            gap = BRUTE_COVER_3D * math.sqrt(4 * math.pi / len(S)) * np.linalg.norm(L, 2)
        B = c + S @ L.T
        U = unit_sphere(20, d, rng)
        Q = c + (U * rng.uniform(1.05, 4.0, (20, 1))) @ L.T
        dist = E.distance(Q)
        brute = np.array([np.min(np.linalg.norm(B - q, axis=1)) for q in Q])
        assert np.all(dist <= brute * (1 + BRUTE_RTOL) + 1e-15), kind
        allowed = gap * np.maximum(1.0, brute) if d == 2 else gap
        assert np.all(brute - dist <= allowed), (kind, np.max(brute - dist))


def test_single_point_query_returns_scalar_and_vector():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    assert E.distance([3.0, 4.0]) == pytest.approx(4.0, rel=1e-14)
    np.testing.assert_allclose(E.closest_point([3.0, 4.0]), [0.6, 0.8], rtol=1e-14)
    assert isinstance(E.distance([0.1, 0.1]), float) and E.distance([0.1, 0.1]) == 0.0


# ----------------------------------------------------------------------------
# degenerate shapes: every method
@pytest.mark.parametrize("name,c,Q", DEGENERATE, ids=[n for n, _, _ in DEGENERATE])
def test_degenerate_shapes_every_method(name, c, Q):
    rng = np.random.default_rng(1400)
    E = Ellipsoid(c, Q)
    d = len(c)
    w, V = np.linalg.eigh(Q)
    w = np.where(w > 1e-12 * max(w[-1], 1e-300), w, 0.0)
    r = int(np.sum(w > 0))
    assert E.rank == r and E.volume == 0.0
    L = V * np.sqrt(w)  # explicit factor
    # contains: c + L u in, off-hull out
    Uin = unit_ball(500, d, rng) * 0.999
    Xin = c + Uin @ L.T
    assert np.all(E.contains(Xin)), name
    normal = V[:, 0]  # a null direction
    assert not np.any(E.contains(Xin + 1e-3 * normal)), name
    if r > 0:
        Lr = L[:, w > 0]  # the factor on the range: the sphere maps onto the relative boundary
        Xout = c + (unit_sphere(500, r, rng) * 1.01) @ Lr.T
        assert not np.any(E.contains(Xout)), name
    assert np.all(E.gauge(Xin) <= 1.0 + 1e-12)
    # support: c.u + sqrt(u Q u) vs max over c + L s
    D = unit_sphere(30, d, rng)
    B = c + unit_sphere(200_000, d, rng) @ L.T
    h = E.support(D)
    assert np.all(h >= np.max(B @ D.T, axis=0) - 1e-12)
    np.testing.assert_allclose(h, np.max(B @ D.T, axis=0), atol=2e-3)
    # closest point / distance: Newton, SOCP, brute force over the set
    Q = c + 3 * unit_sphere(20, d, rng)
    for method in ("newton", "socp"):
        P = E.closest_point(Q, method=method)
        assert np.all(E.contains(P, tol=1e-6)), (name, method)
        dist = E.distance(Q, method=method)
        Bfull = c + unit_ball(200_000, d, rng) @ L.T
        brute = np.array([np.min(np.linalg.norm(Bfull - q, axis=1)) for q in Q])
        assert np.all(dist <= brute + 1e-6), (name, method)
        assert np.all(brute - dist <= 0.05), (name, method)
    # samplers stay in the set
    assert np.all(E.contains(E.sample(1000, rng)))
    assert np.all(E.contains(E.sample_boundary(1000, rng)))
    # transformations
    assert E.scale(2.0).contains(c + 2 * (Xin - c)).all()
    A = rng.standard_normal((d, d))
    b = np.ones(d)
    assert (A @ E + b).contains(Xin @ A.T + b).all()
    assert Ellipsoid.from_dict(E.to_dict()) == E
    if d in (2, 3):
        E.boundary_points(8)


def test_rng_helper_seed_or_generator():
    """An int seed is a fresh default_rng(seed); a Generator is used (and advanced) as is."""
    from setmem._validation import as_rng

    g = np.random.default_rng(5)
    assert as_rng(g) is g
    np.testing.assert_array_equal(as_rng(5).random(4), np.random.default_rng(5).random(4))
    np.testing.assert_array_equal(as_rng(np.int64(5)).random(4), np.random.default_rng(5).random(4))
    E = Ellipsoid([1.0, 2.0], [[2.0, 0.3], [0.3, 1.0]])
    np.testing.assert_array_equal(E.sample(7, 11), E.sample(7, np.random.default_rng(11)))
    np.testing.assert_array_equal(E.sample_boundary(7, 11), E.sample_boundary(7, np.random.default_rng(11)))
    g = np.random.default_rng(11)
    first, second = E.sample(7, g), E.sample(7, g)  # the caller's stream advances
    assert not np.array_equal(first, second)


def test_public_numerics_shared_with_pursuit():
    """``setmem.rank_tolerance`` and ``setmem.secular_multiplier`` (used by pursuit) from the top level."""
    import setmem

    eps = np.finfo(float).eps
    assert setmem.rank_tolerance(2.0, 3) == 8.0 * 3 * eps * 2.0
    assert setmem.rank_tolerance(-1.0, 3) == 0.0
    rng = np.random.default_rng(9)
    w = np.array([0.0, 0.25, 1.0, 4.0])  # one flat axis
    Z = 3.0 * rng.standard_normal((50, 4))
    t = setmem.secular_multiplier(w, Z)
    pos = w > 0
    phi0 = np.sum(Z[:, pos] ** 2 / w[pos], axis=1)
    phi = np.sum(w[pos] * Z[:, pos] ** 2 / (w[pos] + t[:, None]) ** 2, axis=1)
    assert np.all(t[phi0 <= 1.0] == 0.0) and np.all(t[phi0 > 1.0] > 0.0)
    np.testing.assert_allclose(phi[phi0 > 1.0], 1.0, rtol=1e-12)


def _membership_cases(rng):
    """Ellipsoids of every kind: full (generic, round, thin, d = 1..4), flat, a point, nearly flat."""
    cases = [random_ellipsoid(kind, d, rng)[0] for kind in KINDS for d in (1, 2, 3, 4)]
    cases += [Ellipsoid(c, Q) for _, c, Q in DEGENERATE]
    w_min = 1e3 * np.finfo(float).eps  # just above the rank tolerance of a unit shape: kept, not flat
    cases.append(Ellipsoid(np.array([0.5, -0.25]), np.diag([w_min, 1.0])))
    return cases


def _membership_inputs(E, rng):
    """Points as users pass them: inside, on the boundary (+-2 ulp), far, on a flat hull, all layouts."""
    d, c = E.dim, E.center
    U = unit_sphere(12, d, rng)
    L = E.sqrt_shape
    boundary = c + U @ L.T
    X = np.vstack(
        [
            boundary,
            np.nextafter(boundary, np.inf),
            np.nextafter(np.nextafter(boundary, -np.inf), -np.inf),
            c + 0.5 * U @ L.T,
            c + 3.0 * rng.standard_normal((4, d)),
            c + 1e-15 * rng.standard_normal((3, d)),  # off a flat hull by round-off only
            c[None, :],
        ]
    )
    F = np.asfortranarray(X)
    yield from (X, X[0], X[-1], X[:1], X[:0], X[::3], F, F[2], X.tolist(), X[0].tolist())
    yield X.astype(np.float32)
    yield X.astype(int)
    yield X[0].reshape(d, 1)
    if d == 1:
        yield float(X[0, 0])


def test_fast_gauge_and_contains_are_bit_equal_to_the_general_path():
    """The float64 fast path of gauge/contains gives the same bits as the reference path on every input."""
    from setmem._membership import fast_points, gauge_general
    from setmem._validation import as_points

    rng = np.random.default_rng(2611)
    n_fast = 0
    for E in _membership_cases(rng):
        for x in _membership_inputs(E, rng):
            ref = np.asarray(gauge_general(E.center, E.eig, x))
            got = np.asarray(E.gauge(x))
            assert got.shape == ref.shape and got.tobytes() == ref.tobytes(), (E, x)
            for tol in (0.0, 1e-9, 1e-3):
                want = bool(ref * ref <= 1.0 + tol) if ref.ndim == 0 else ref * ref <= 1.0 + tol
                have = E.contains(x, tol=tol)
                assert type(have) is type(want) and np.array_equal(have, want), (E, x, tol)
            fast = fast_points(x, E.dim)
            if fast is not None:  # the same array as the general validation, down to the strides
                n_fast += 1
                X, single = as_points(x, E.dim)
                assert fast[1] == single and fast[0].strides == X.strides and fast[0].tobytes() == X.tobytes()
    assert n_fast > 100  # the fast path was exercised


@pytest.mark.parametrize("d", [1, 2, 3])
def test_fast_membership_keeps_the_input_errors(d):
    """NaN, inf, wrong sizes, complex and strings: the errors of the general validation, word for word."""
    from setmem._membership import gauge_general

    rng = np.random.default_rng(40 + d)
    E = random_ellipsoid("generic", d, rng)[0]
    bad = [np.full(d, np.nan), np.full((3, d), np.inf), np.zeros(d + 1), np.zeros((2, d + 1))]
    bad.append(np.zeros((2, 2, d)))
    bad += [np.zeros(d, dtype=complex), np.array(["a"] * d), np.zeros(0)]
    big = np.zeros((40, d))
    big[17, -1] = np.nan  # past the small-array loop: the ufunc check
    bad.append(big)
    for x in bad:
        with pytest.raises((ValueError, TypeError)) as ref:
            gauge_general(E.center, E.eig, x)
        for call in (E.gauge, E.contains):
            with pytest.raises(ref.type) as got:
                call(x)
            assert str(got.value) == str(ref.value)
