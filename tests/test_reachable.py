"""The facade's semantics: pursuers inside the estimate, extreme scales, policies at mu.

Judges: the definition of the set (for ``p`` in ``E``, ``dist(q, E) <= |q - p|``
for every ``q``, checked on sampled points with setmem's own projection and
exact rational arithmetic not needed: it is an inequality with a margin),
the homogeneity of the set under scaling (``A(sE + t) = s^d A(E)``, fluxes
``s^(d-1)``), dense polygons for the area, and finite differences of the
area for Theorem 1.
"""

from __future__ import annotations

import numpy as np
import pytest

from pursuit import (
    AreaMinimizingPolicy,
    InvalidConfigurationError,
    PointVoronoiPolicy,
    SafeReachableSet,
    UnboundedCellError,
)
from setmem import Ellipsoid

E2 = Ellipsoid([0.5, -0.2], [[2.0, 0.6], [0.6, 1.0]])
P2 = np.array([[6.0, 0.5], [-3.0, 5.0], [-4.0, -4.0], [2.0, -6.0]])
E3 = Ellipsoid([0.2, 0.1, -0.3], np.diag([1.0, 0.6, 0.3]))
P3 = np.array([[5.0, 0, 0], [-4, 3, 0], [-3, -4, 1], [0, 0, 5], [0.5, 0.5, -5], [1, -4, 2]], dtype=float)
#: relative accuracy of the cells at their default settings (and of scaled copies)
CELL_RTOL = {2: 1e-9, 3: 1e-5}


def _dense_polygon_area(E, P, rays=200_000):
    """Area of the 2-D cell from its definition: normal rays of E, r(d) = min_i r_i(d), shoelace."""
    t = np.linspace(0.0, 2 * np.pi, rays, endpoint=False)
    L = np.linalg.cholesky(np.asarray(E.shape))
    a = E.center + np.column_stack([np.cos(t), np.sin(t)]) @ L.T
    n = np.column_stack([np.cos(t), np.sin(t)]) @ np.linalg.inv(L)
    n /= np.linalg.norm(n, axis=1)[:, None]
    r = np.full(rays, np.inf)
    for p in P:
        D = ((p - a) * n).sum(axis=1)
        ri = np.where(D > 0, ((p - a) ** 2).sum(axis=1) / (2 * np.where(D > 0, D, 1.0)), np.inf)
        r = np.minimum(r, ri)
    q = a + r[:, None] * n
    x, y = q[:, 0], q[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def test_a_pursuer_in_the_estimate_imposes_no_constraint_by_definition():
    rng = np.random.default_rng(3)
    inner = E2.sample(50, rng)
    q = rng.uniform(-30, 30, (2000, 2))
    d = E2.distance(q)
    for p in inner:  # dist(q, E) <= |q - p| for every q: the constraint never binds
        assert np.all(d <= np.linalg.norm(q - p, axis=1) + 1e-12)


@pytest.mark.parametrize(("E", "P"), [(E2, P2), (E3, P3)], ids=["2d", "3d"])
def test_pursuers_inside_or_on_the_estimate_contribute_nothing(E, P):
    on = E.boundary_points(7)[3] if E.dim == 2 else E.center + np.sqrt(np.diag(E.shape)) * [1, 0, 0]
    extra = np.vstack([E.center, on, E.center + 0.1])
    Q = np.vstack([P[:2], extra, P[2:]])  # inside pursuers at positions 2, 3, 4
    S, T = SafeReachableSet(E, P), SafeReachableSet(E, Q)
    assert T.inside.tolist() == [False, False, True, True, True] + [False] * (len(P) - 2)
    assert T.measure == S.measure
    z = T.flux()
    assert np.all(z[2:5] == 0.0)
    assert np.array_equal(np.delete(z, [2, 3, 4], axis=0), S.flux())
    assert np.array_equal(T.flux_center(), S.flux_center())
    assert T.flux_pursuer(3).tolist() == [0.0] * E.dim
    assert np.array_equal(T.flux_pursuer(5), S.flux_pursuer(2))
    assert not set(T.owners_present.tolist()) & {2, 3, 4}
    _, owner = T.boundary(100)
    assert not set(owner.tolist()) & {2, 3, 4}
    assert {p.owner for p in T.pieces(100)} <= set(T.owners_present.tolist())
    assert not set(T.mesh().owner.tolist()) & {2, 3, 4}


def test_all_pursuers_inside_bound_nothing():
    S = SafeReachableSet(E2, [E2.center, E2.center + np.array([0.1, 0.0])])
    assert not S.bounded and S.measure == np.inf and S.cell is None
    assert S.owners_present.size == 0
    with pytest.raises(UnboundedCellError):
        S.flux()


def test_a_pursuer_just_outside_is_accepted_and_coincident_inside_pursuers_are_fine():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    P = np.array([[1.0 + 2e-10, 0.0], [-3.0, 3.0], [-3.0, -3.0], [3.0, 3.0], [3.0, -3.0]])
    S = SafeReachableSet(E, P)  # gauge 1 + 2e-10: no error
    assert np.isfinite(S.measure)
    SafeReachableSet(E, np.vstack([P, [[0.2, 0.0], [0.2, 0.0]]]))  # two inside pursuers at one point
    with pytest.raises(InvalidConfigurationError, match="pursuers 1 and 5 coincide"):
        SafeReachableSet(E, np.vstack([P, [[-3.0, 3.0]]]))


def test_inside_pursuers_and_the_dense_polygon_agree():
    Q = np.vstack([P2, E2.center + np.array([0.3, 0.1])])
    ref = _dense_polygon_area(E2, P2)
    assert abs(SafeReachableSet(E2, Q).measure - ref) <= 1e-6 * ref


@pytest.mark.parametrize(
    ("E", "P", "log10_scale"),
    [(E2, P2, k) for k in (-150, -40, 40, 150)] + [(E3, P3, k) for k in (-100, 40, 100)],
)
def test_extreme_scales_follow_homogeneity(E, P, log10_scale):
    s = 10.0**log10_scale
    shift = np.full(E.dim, 3.0 * s)
    S = SafeReachableSet(E, P)
    T = SafeReachableSet(Ellipsoid(s * E.center + shift, s * s * np.asarray(E.shape)), s * P + shift)
    d, rtol = E.dim, CELL_RTOL[E.dim]
    assert T.bounded
    assert abs(T.measure / s**d - S.measure) <= rtol * S.measure
    assert np.allclose(T.flux() / s ** (d - 1), S.flux(), rtol=rtol, atol=rtol * np.abs(S.flux()).max())
    assert np.allclose(
        -T.flux().sum(axis=0), T.flux_center(), rtol=1e-6, atol=1e-6 * np.abs(T.flux_center()).max()
    )
    q, _ = T.boundary(50)
    assert np.all(np.isfinite(q))
    assert np.allclose((q - shift) / s, S.boundary(50)[0], rtol=1e-6, atol=1e-6)


def test_a_volume_beyond_the_float_range_is_an_error_not_a_number():
    for s in (1e150, 1e-150):
        T = SafeReachableSet(Ellipsoid(s * E3.center, s * s * np.asarray(E3.shape)), s * P3)
        assert T.bounded
        with pytest.raises(OverflowError, match="outside the range"):
            T.measure


def test_point_voronoi_with_a_pursuer_at_mu():
    E = Ellipsoid.point([0.0, 0.0])
    P = np.vstack([[0.0, 0.0], P2])
    U = PointVoronoiPolicy(speed=1.0)(E, P)
    assert np.all(np.isfinite(U))
    assert U[0].tolist() == [0.0, 0.0]  # it is at its target
    assert np.allclose(U[1:], PointVoronoiPolicy(speed=1.0)(E, P2))


def test_area_min_without_fallback_keeps_theorem_1_with_a_pursuer_inside():
    """Inside pursuers head at mu; the others follow the flux; dA/dt <= 0 (finite differences)."""
    Q = np.vstack([P2, E2.center + np.array([0.4, 0.2])])
    policy = AreaMinimizingPolicy(speed=1.0)
    decision = policy.decide(E2, Q)
    U = decision.velocities
    assert not decision.fallback
    assert np.allclose(U[-1], -np.array([0.4, 0.2]) / np.hypot(0.4, 0.2))
    assert np.allclose(U[:-1], policy(E2, P2))
    h = 1e-5
    A0 = SafeReachableSet(E2, Q).measure
    A1 = SafeReachableSet(E2, Q + h * U).measure
    assert (A1 - A0) / h < 0
