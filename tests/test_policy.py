"""Tests of the pursuit policies (pursuit.policies, pursuit.flux_step, pursuit.voronoi).

Closed form vs SOCP, Theorem 1, baselines, decisions and fallbacks.
"""

import copy
import pickle
import threading

import numpy as np
import pytest

from pursuit import (
    AreaMinimizingPolicy,
    FluxStep,
    InfeasibleStepError,
    PointVoronoiPolicy,
    PurePursuitPolicy,
    SafeReachableSet,
    UnboundedCellError,
)
from pursuit.policies import decide, make_policy
from pursuit.protocols import DecidingPolicy, Decision, Policy
from pursuit.voronoi import voronoi_facets
from setmem import Ellipsoid

#: SOCP against the closed form where both apply.
SOCP_ATOL = 1e-6
#: Theorem 1: per-step area increase allowed, in units of dt^2 * area.
THEOREM1_DT2_FACTOR = 1.0
#: Point-Voronoi baseline against the Sigma = 0 area-minimizing policy.
BASELINE_ATOL = 1e-9


def config(seed, n=4):
    rng = np.random.default_rng(seed)
    while True:
        th = rng.uniform(0, np.pi)
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        Sig = R @ np.diag(rng.uniform(0.1, 1.0, 2)) @ R.T
        E = Ellipsoid(rng.uniform(-1, 1, 2), Sig)
        ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(n) / n + rng.uniform(-0.3, 0.3, n)
        P = E.center + rng.uniform(2.0, 3.5, n)[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        if SafeReachableSet(E, P).bounded:
            return E, P


def test_area_minimizing_closed_form():
    E, P = config(0)
    z = SafeReachableSet(E, P).flux()
    u = AreaMinimizingPolicy(speed=0.7)(E, P)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 0.7, rtol=1e-12)
    np.testing.assert_allclose(u, -0.7 * z / np.linalg.norm(z, axis=1)[:, None], rtol=1e-12)
    # per-pursuer speeds
    u = AreaMinimizingPolicy(speeds=[0.1, 0.2, 0.3, 0.4])(E, P)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), [0.1, 0.2, 0.3, 0.4], rtol=1e-12)


def test_zero_flux_gives_zero_velocity():
    # pursuer 3 is hidden behind pursuer 0 and owns no boundary
    E = Ellipsoid.ball([0.0, 0.0], 0.5)
    P = np.array([[2.0, 0.0], [-1.0, 2.0], [-1.0, -2.0], [6.0, 0.1]])
    u = AreaMinimizingPolicy()(E, P)
    assert np.all(np.isfinite(u))
    assert np.all(u[3] == 0.0)
    np.testing.assert_allclose(np.linalg.norm(u[:3], axis=1), 1.0)


@pytest.mark.parametrize("seed", [1, 2])
def test_socp_equals_closed_form(seed):
    rng = np.random.default_rng(seed)
    z = rng.standard_normal((5, 2)) * rng.uniform(0.01, 100, (5, 1))
    v = rng.uniform(0.2, 2.0, 5)
    step = FluxStep(5, 2)
    assert step.problem.is_dpp()
    u = step.solve(z, v)
    np.testing.assert_allclose(u, -v[:, None] * z / np.linalg.norm(z, axis=1)[:, None], atol=SOCP_ATOL)
    # re-solving the same problem with new parameters
    z2 = rng.standard_normal((5, 2))
    np.testing.assert_allclose(
        step.solve(z2, v), -v[:, None] * z2 / np.linalg.norm(z2, axis=1)[:, None], atol=SOCP_ATOL
    )


def test_socp_with_halfplane_is_feasible_and_optimal():
    rng = np.random.default_rng(3)
    N = 3
    z = rng.standard_normal((N, 2))
    v = np.ones(N)
    G = rng.standard_normal((N, 1, 2))
    h = rng.uniform(-0.5, 0.3, (N, 1))
    u = FluxStep(N, 2, n_halfplanes=1).solve(z, v, G, h)
    # brute force on a fine polar grid of the unit disc
    r, t = np.meshgrid(np.linspace(0, 1, 400), np.linspace(0, 2 * np.pi, 1600, endpoint=False))
    D = np.column_stack([(r * np.cos(t)).ravel(), (r * np.sin(t)).ravel()])
    for i in range(N):
        assert np.linalg.norm(u[i]) <= 1 + 1e-7
        assert G[i, 0] @ u[i] <= h[i, 0] + 1e-7
        feas = D[D @ G[i, 0] <= h[i, 0]]
        best = (feas @ z[i]).min()
        assert z[i] @ u[i] <= best + 1e-7
        assert z[i] @ u[i] >= best - 5e-3 * np.linalg.norm(z[i])  # grid resolution


def test_policy_with_walls_respects_them():
    E, P = config(4)
    # no pursuer may move in +x faster than 0.1
    pol = AreaMinimizingPolicy(speed=1.0, halfplanes=(np.array([[1.0, 0.0]]), np.array([0.1])))
    u = pol(E, P)
    assert np.all(u[:, 0] <= 0.1 + 1e-7)
    assert np.all(np.linalg.norm(u, axis=1) <= 1 + 1e-7)
    free = AreaMinimizingPolicy()(E, P)
    z = SafeReachableSet(E, P).flux()
    # where the free answer already satisfies the wall, the constrained one equals it
    ok = free[:, 0] <= 0.1
    np.testing.assert_allclose(u[ok], free[ok], atol=SOCP_ATOL)
    assert np.all(np.einsum("ij,ij->i", z, u) >= np.einsum("ij,ij->i", z, free) - 1e-9)


def test_infeasible_constraints_raise():
    step = FluxStep(2, 2, n_halfplanes=1)
    G = np.array([[[1.0, 0.0]], [[1.0, 0.0]]])
    h = np.array([[0.5], [-2.0]])  # pursuer 1 would need u_x <= -2 with |u| <= 1
    with pytest.raises(InfeasibleStepError):
        step.solve(np.ones((2, 2)), np.ones(2), G, h)


def test_bad_policy_arguments():
    with pytest.raises(ValueError, match="speed"):
        AreaMinimizingPolicy(speed=0.0)
    with pytest.raises(TypeError, match="fallback"):
        AreaMinimizingPolicy(fallback=3)
    with pytest.raises(ValueError, match="policy must be one of"):
        AreaMinimizingPolicy(fallback="ignore")
    with pytest.raises(ValueError, match="method"):
        AreaMinimizingPolicy(method="numeric")
    E, P = config(5)
    with pytest.raises(ValueError, match="halfplanes"):
        AreaMinimizingPolicy(halfplanes=(np.ones((1, 3)), np.ones(1)))(E, P)
    with pytest.raises(ValueError, match="speeds"):
        AreaMinimizingPolicy(speeds=[1.0, 2.0])(E, P)


def test_unbounded_policy_raises_or_falls_back():
    E = Ellipsoid.ball([0.0, 0.0], 0.5)
    P = np.array([[3.0, 1.0], [3.0, -1.0]])
    for pol in (AreaMinimizingPolicy(), PointVoronoiPolicy()):
        with pytest.raises(UnboundedCellError):
            pol(E, P)
    for pol in (
        AreaMinimizingPolicy(fallback="pure_pursuit"),
        AreaMinimizingPolicy(fallback=PurePursuitPolicy()),
        PointVoronoiPolicy(on_unbounded="pure_pursuit"),
    ):
        np.testing.assert_allclose(pol(E, P), PurePursuitPolicy()(E, P))


def test_pure_pursuit_heads_at_center():
    E = Ellipsoid.ball([1.0, 2.0], 0.3)
    P = np.array([[4.0, 2.0], [1.0, -1.0]])
    np.testing.assert_allclose(PurePursuitPolicy(speed=2.0)(E, P), [[-2.0, 0.0], [0.0, 2.0]])


# ---------------------------------------------------------------------------
# Theorem 1: the area never grows (beyond O(dt^2)) while the ellipse translates


@pytest.mark.parametrize("seed", [6, 7, 8])
def test_theorem1_area_non_increasing(seed):
    rng = np.random.default_rng(seed)
    E0, P0 = config(seed, n=4 + seed % 2)
    v_max, dt, steps = 1.0, 2e-3, 25
    policy = AreaMinimizingPolicy(speed=v_max)
    for evader in ("random", "worst"):
        E, P = E0, P0.copy()
        A = SafeReachableSet(E, P).area
        for _ in range(steps):
            S = SafeReachableSet(E, P)
            u = policy.velocities(S)
            if evader == "worst":
                g = S.flux_center()
                v = v_max * g / np.linalg.norm(g)  # maximises dA/dt for the evader
            else:
                v = rng.standard_normal(2)
                v *= v_max * rng.uniform(0, 1) / np.linalg.norm(v)
            E, P = E.translate(v * dt), P + u * dt
            A_new = SafeReachableSet(E, P).area
            assert A_new - A <= THEOREM1_DT2_FACTOR * A * dt**2
            A = A_new
    # the bound is not vacuous: with static pursuers the worst evader grows the area at first order
    S = SafeReachableSet(E0, P0)
    g = S.flux_center()
    grown = SafeReachableSet(E0.translate(v_max * dt * g / np.linalg.norm(g)), P0).area - S.area
    assert grown > 10 * THEOREM1_DT2_FACTOR * S.area * dt**2


# ---------------------------------------------------------------------------
# the point-Voronoi baseline


@pytest.mark.parametrize("seed", [9, 10])
def test_point_voronoi_equals_sigma_zero_area_policy_2d(seed):
    E, P = config(seed, n=5)
    u = PointVoronoiPolicy(speed=1.3)(E, P)
    u0 = AreaMinimizingPolicy(speed=1.3)(Ellipsoid.point(E.center), P)
    np.testing.assert_allclose(u, u0, atol=BASELINE_ATOL)


def test_point_voronoi_3d_cube():
    # pursuers at +-2 e_k around mu = 0: faces are squares of side 2 centred at +-e_k
    P = np.vstack([2 * np.eye(3), -2 * np.eye(3)])
    bounded, measure, centroid = voronoi_facets(np.zeros(3), P)
    assert bounded
    np.testing.assert_allclose(measure, 4.0)
    np.testing.assert_allclose(centroid, P / 2, atol=1e-12)
    u = PointVoronoiPolicy(speed=1.0)(Ellipsoid.point(np.zeros(3)), P)
    np.testing.assert_allclose(u, -P / 2, atol=1e-12)


def test_point_voronoi_3d_random_faces():
    rng = np.random.default_rng(11)
    mu = rng.uniform(-1, 1, 3)
    dirs = rng.standard_normal((10, 3))
    P = mu + 3 * dirs / np.linalg.norm(dirs, axis=1)[:, None]
    bounded, measure, centroid = voronoi_facets(mu, P)
    assert bounded
    # every facet centroid lies on its bisector plane and in the cell (no pursuer closer)
    for i in np.nonzero(measure > 0)[0]:
        c = centroid[i]
        assert abs(np.linalg.norm(c - mu) - np.linalg.norm(c - P[i])) <= 1e-9
        assert np.all(np.linalg.norm(c - P, axis=1) >= np.linalg.norm(c - mu) - 1e-9)
    # Monte Carlo volume of the cell vs the divergence theorem: V = sum_i area_i * dist(mu, plane_i) / 3
    h = 0.5 * np.linalg.norm(P - mu, axis=1)
    V = np.sum(measure * h) / 3
    X = mu + rng.uniform(-3, 3, (200000, 3))
    inside = np.all(
        np.linalg.norm(X[:, None] - P[None], axis=2) >= np.linalg.norm(X - mu, axis=1)[:, None], axis=1
    )
    assert abs(inside.mean() * 216 - V) <= 0.03 * V


def test_point_voronoi_matches_area_policy_3d():
    # Example 1 in 3-D: with Sigma = 0 the area flux points away from the face centroid
    pytest.importorskip("pursuit.cell3d")
    rng = np.random.default_rng(12)
    P = 2.5 * np.vstack([np.eye(3), -np.eye(3)]) + rng.uniform(-0.4, 0.4, (6, 3))
    E = Ellipsoid.point(np.zeros(3))
    u = PointVoronoiPolicy()(E, P)
    u_area = AreaMinimizingPolicy()(E, P)
    # the 3-D cell is a mesh approximation (~1e-3), so compare directions loosely
    np.testing.assert_allclose(u_area, u, atol=2e-2)


# ---------------------------------------------------------------------------
# decisions: the policy reports what it did, without side effects


def test_decide_reports_cell_and_fallback():
    """All pursuers outside and surrounding: the paper's step on the cell it returns, no fallback."""
    E, P = config(13)
    pol = make_policy("area_min")
    assert isinstance(pol, DecidingPolicy) and isinstance(pol, Policy)
    d = pol.decide(E, P)
    assert isinstance(d, Decision) and not d.fallback
    assert d.cell is not None and d.cell.bounded
    np.testing.assert_array_equal(d.cell.pursuers, P)
    np.testing.assert_array_equal(d.velocities, pol(E, P))
    z = SafeReachableSet(E, P).flux()
    np.testing.assert_allclose(d.velocities, -z / np.linalg.norm(z, axis=1, keepdims=True), atol=1e-12)
    assert not hasattr(pol, "last_set")  # no side-effect attribute


def test_area_min_falls_back_when_a_pursuer_is_inside_the_estimate():
    """A pursuer inside the estimate leaves the uncertainty-aware cell undefined:
    the area-minimizing pursuers then move to the centroids of mu's Voronoi cell."""
    E = Ellipsoid([0.0, 0.0], [[9.0, 0.0], [0.0, 4.0]])
    P = np.array([[2.0, 0.5], [10.0, 0.0], [-8.0, 8.0], [-8.0, -8.0]])  # pursuer 0 is inside
    d = make_policy("area_min").decide(E, P)
    assert d.fallback
    np.testing.assert_array_equal(d.cell.pursuers, P[1:])  # the cell of the pursuers outside
    np.testing.assert_allclose(d.velocities, PointVoronoiPolicy(1.0)(E, P), atol=1e-12)
    # without a fallback the inside pursuer (which bounds nothing) heads at mu, the others follow the flux
    U = AreaMinimizingPolicy()(E, P)
    np.testing.assert_allclose(U[0], -P[0] / np.linalg.norm(P[0]))
    np.testing.assert_allclose(U[1:], AreaMinimizingPolicy()(E, P[1:]))


def test_unbounded_decision_keeps_the_unbounded_cell():
    E = Ellipsoid.ball([0.0, 0.0], 0.5)
    P = np.array([[3.0, 1.0], [3.0, -1.0]])
    d = AreaMinimizingPolicy(fallback="pure_pursuit").decide(E, P)
    assert d.fallback and d.cell is not None and not d.cell.bounded
    # the baseline's switch to pure pursuit is part of its rule: not reported as a fallback
    d = make_policy("point_voronoi").decide(E, P)
    assert not d.fallback and d.cell is None
    np.testing.assert_allclose(d.velocities, PurePursuitPolicy()(E, P))


def test_plain_callable_is_wrapped_and_checked():
    E, P = config(14)

    def toward(estimate, pursuers):
        return (
            0.5 * (estimate.center - pursuers) / np.linalg.norm(estimate.center - pursuers, axis=1)[:, None]
        )

    d = decide(toward, E, P)
    assert d.cell is None and not d.fallback
    np.testing.assert_array_equal(d.velocities, toward(E, P))
    with pytest.raises(ValueError, match=r"shape \(2,\).*expected finite velocities of shape \(4, 2\)"):
        decide(lambda e, p: np.zeros(2), E, P)
    with pytest.raises(ValueError, match="finite"):
        decide(lambda e, p: np.full(p.shape, np.nan), E, P)


def test_per_pursuer_speeds_on_every_policy():
    E, P = config(15)
    speeds = [0.1, 0.2, 0.3, 0.4]
    for cls in (AreaMinimizingPolicy, PointVoronoiPolicy, PurePursuitPolicy):
        u = cls(speeds=speeds)(E, P)
        np.testing.assert_allclose(np.linalg.norm(u, axis=1), speeds, rtol=1e-12)
    with pytest.raises(ValueError, match="speeds"):
        PurePursuitPolicy(speeds=[1.0, -1.0])


def test_flux_step_is_owned_by_the_policy_and_safe_to_copy():
    """Each instance re-solves its own SOCP; copies and pickles rebuild theirs; threads are serialised."""
    E, P = config(16)
    walls = (np.array([[1.0, 0.0]]), np.array([0.1]))
    pol = AreaMinimizingPolicy(halfplanes=walls)
    u = pol(E, P)
    step = pol._step
    assert step is not None
    np.testing.assert_allclose(pol(E, P), u, atol=SOCP_ATOL)
    assert pol._step is step  # re-solved, not rebuilt
    other = AreaMinimizingPolicy(halfplanes=walls)
    other(E, P)
    assert other._step is not step
    for clone in (copy.deepcopy(pol), pickle.loads(pickle.dumps(pol))):
        assert clone._step is None
        np.testing.assert_allclose(clone(E, P), u, atol=SOCP_ATOL)
    out = [None] * 4

    def work(k):
        out[k] = pol(E, P)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for x in out:
        np.testing.assert_allclose(x, u, atol=SOCP_ATOL)
