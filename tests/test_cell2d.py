"""Tests of the 2-D uncertainty-aware safe-reachable set (pursuit.cell2d via the facade).

Every quantity is checked against a computation that does not share the
method: grid counts of the defining inequality, finite differences of the
area, exact Voronoi polygons from scipy's half-space intersection.
"""

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull, HalfspaceIntersection

from pursuit import QuadratureWarning, SafeReachableSet, UnboundedCellError
from pursuit.cell2d import Cell2D
from pursuit.cells import BoundaryMesh, BoundaryPiece, Cell
from setmem import Ellipsoid

#: Area against a grid count of {q | dist(q, E) <= min_i |q - p_i|}.
GRID_AREA_RTOL = 1e-3
#: Flux against central finite differences of the area, relative to max |flux|.
FD_FLUX_RTOL = 5e-3
#: Explicit vs implicit flux, Green vs ray-strip area (same nodes, different formulas).
FORMULA_RTOL = 1e-8
#: Lemma 1 (flux_center == -sum flux), relative to max |flux|.
LEMMA_RTOL = 1e-8
#: Sigma = 0 against the exact Voronoi polygon.
VORONOI_RTOL = 1e-9
#: boundary(n) points: dist(q, E) == |q - p_owner| <= |q - p_j|, relative to the size.
BOUNDARY_RTOL = 1e-8
#: Finite-difference step, relative to the configuration's size.
FD_STEP = 1e-5
#: mesh() polygon: shoelace area against the quadrature area at MESH_FINE vertices,
#: and the factor by which its error must drop from MESH_COARSE (second order: ~1/16).
MESH_AREA_RTOL = 1e-4
MESH_COARSE, MESH_FINE = 400, 1600
MESH_CONVERGENCE = 0.15
#: ... unless the cell is a polygon (Sigma = 0, vertices at its corners): then exact up to round-off.
MESH_EXACT_RTOL = 1e-12


def random_shape(rng, lo=0.1, hi=1.5):
    """Random SPD 2x2 with eigenvalues in [lo, hi]."""
    th = rng.uniform(0, np.pi)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return R @ np.diag(rng.uniform(lo, hi, 2)) @ R.T


def random_bounded_config(rng, n_pursuers=4, shape=None):
    """Pursuers on a jittered ring around a random ellipse; retried until bounded."""
    while True:
        mu = rng.uniform(-1, 1, 2)
        Sig = random_shape(rng) if shape is None else shape
        E = Ellipsoid(mu, Sig)
        ang = np.sort(
            rng.uniform(0, 2 * np.pi)
            + 2 * np.pi * np.arange(n_pursuers) / n_pursuers
            + rng.uniform(-0.4, 0.4, n_pursuers)
        )
        rad = rng.uniform(2.0, 4.0, n_pursuers)
        P = mu + rad[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        if np.all(E.distance(P) > 0.3):
            S = SafeReachableSet(E, P)
            if S.bounded:
                return E, P, S


def grid_area(E, P, box, h):
    """Midpoint-rule count of the cell on a grid of spacing h over box = (x0, x1, y0, y1).

    ``E.distance`` is needed only where the bounds ``|q - mu| - r_max <=
    dist(q, E) <= max(|q - mu| - r_min, 0)`` (E lies between the balls of
    its smallest and largest semi-axis) do not decide the inequality.
    """
    xs = np.arange(box[0] + h / 2, box[1], h)
    ys = np.arange(box[2] + h / 2, box[3], h)
    X, Y = np.meshgrid(xs, ys)
    Q = np.column_stack([X.ravel(), Y.ravel()])
    dP = np.sqrt(np.min(((Q[:, None, :] - P[None, :, :]) ** 2).sum(-1), axis=1))
    rho = np.linalg.norm(Q - E.center, axis=1)
    r_min, r_max = E.semi_axes[0], E.semi_axes[-1]
    sure = np.maximum(rho - r_min, 0.0) <= dP
    band = ~sure & (rho - r_max <= dP)
    return (np.count_nonzero(sure) + np.count_nonzero(E.distance(Q[band]) <= dP[band])) * h * h


def shoelace(V):
    """Signed area of the closed polygon through the rows of V (positive if counter-clockwise)."""
    x, y = V[:, 0], V[:, 1]
    return 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def assert_on_boundary(E, P, Q, owner):
    """dist(q, E) == |q - p_owner| == min_i |q - p_i| for every row of Q."""
    dE = E.distance(Q)
    dP = np.linalg.norm(Q[:, None, :] - P[None, :, :], axis=2)
    tol = BOUNDARY_RTOL * (1 + np.abs(P).max())
    mine = dP[np.arange(len(Q)), owner]
    np.testing.assert_allclose(dE, mine, rtol=0, atol=tol)
    assert np.all(mine <= dP.min(axis=1) + tol)


def fd_area_gradient(E, P, i):
    h = FD_STEP * (1 + np.abs(P).max())
    g = np.zeros(2)
    for k in range(2):
        Pp, Pm = P.copy(), P.copy()
        Pp[i, k] += h
        Pm[i, k] -= h
        g[k] = (SafeReachableSet(E, Pp).area - SafeReachableSet(E, Pm).area) / (2 * h)
    return g


def fd_center_gradient(E, P):
    h = FD_STEP * (1 + np.abs(P).max())
    g = np.zeros(2)
    for k in range(2):
        e = np.zeros(2)
        e[k] = h
        g[k] = (SafeReachableSet(E.translate(e), P).area - SafeReachableSet(E.translate(-e), P).area) / (
            2 * h
        )
    return g


def voronoi_cell(mu, P):
    """Exact Voronoi cell of mu against P: area, and per pursuer (edge length, edge midpoint)."""
    A = P - mu
    b = 0.5 * (np.sum(P**2, axis=1) - mu @ mu)
    hs = HalfspaceIntersection(np.column_stack([A, -b]), mu)
    V = hs.intersections
    area = ConvexHull(V).volume
    edges = []
    for i in range(len(P)):
        on = np.abs(V @ A[i] - b[i]) <= 1e-9 * np.linalg.norm(A[i]) * (1 + np.abs(V).max())
        pts = V[on]
        if len(pts) >= 2:
            j = np.argmax(np.linalg.norm(pts - pts[0], axis=1))
            edges.append((np.linalg.norm(pts[j] - pts[0]), 0.5 * (pts[j] + pts[0])))
        else:
            edges.append((0.0, mu))
    return area, edges


# ---------------------------------------------------------------------------
# area


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_area_matches_grid_count(seed):
    rng = np.random.default_rng(seed)
    E, P, S = random_bounded_config(rng, n_pursuers=4 + seed)
    pts, _ = S.boundary(400)
    lo, hi = pts.min(0) - 0.05, pts.max(0) + 0.05
    h = math.sqrt((hi - lo).prod() / 6e5)
    ref = grid_area(E, P, (lo[0], hi[0], lo[1], hi[1]), h)
    assert abs(S.area - ref) <= GRID_AREA_RTOL * ref


def test_area_rank_one_shape_matches_grid_count():
    # a segment estimate: caps and flat sides are parametrised separately
    rng = np.random.default_rng(10)
    v = np.array([np.cos(0.7), np.sin(0.7)])
    E, P, S = random_bounded_config(rng, n_pursuers=5, shape=1.2 * np.outer(v, v))
    pts, _ = S.boundary(400)
    lo, hi = pts.min(0) - 0.05, pts.max(0) + 0.05
    h = math.sqrt((hi - lo).prod() / 6e5)
    ref = grid_area(E, P, (lo[0], hi[0], lo[1], hi[1]), h)
    assert abs(S.area - ref) <= GRID_AREA_RTOL * ref
    assert abs(S.cell.area_by_rays - S.area) <= FORMULA_RTOL * S.area


@pytest.mark.parametrize("seed", range(5))
def test_green_and_ray_strip_areas_agree(seed):
    rng = np.random.default_rng(100 + seed)
    _, _, S = random_bounded_config(rng, n_pursuers=3 + seed)
    assert abs(S.cell.area_by_rays - S.area) <= FORMULA_RTOL * S.area
    assert S.area > S.estimate.volume


def test_thin_ellipse_quadrature_converged():
    # aspect ratio 100: the psi substitution keeps the default resolution accurate
    th = 0.4
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    Sig = R @ np.diag([4.0, 4.0 / 1e4]) @ R.T
    ang = np.arange(6) * np.pi / 3 + 0.2
    P = 4.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    E = Ellipsoid([0.0, 0.0], Sig)
    S = SafeReachableSet(E, P)
    assert S.bounded
    fine = Cell2D(E, S.pursuers, gauss_nodes=24, subintervals=400)
    assert abs(S.area - fine.measure) <= 1e-6 * fine.measure
    assert np.abs(S.flux() - fine.flux()).max() <= 1e-5 * np.abs(fine.flux()).max()


# ---------------------------------------------------------------------------
# flux


@pytest.mark.parametrize("seed", [3, 4, 5])
def test_flux_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    E, P, S = random_bounded_config(rng, n_pursuers=3 + seed % 3)
    Fe, Fi = S.flux(method="explicit"), S.flux(method="implicit")
    scale = np.abs(Fe).max()
    assert np.abs(Fe - Fi).max() <= FORMULA_RTOL * scale
    for i in range(len(P)):
        assert np.abs(Fe[i] - fd_area_gradient(E, P, i)).max() <= FD_FLUX_RTOL * scale


def test_rank_one_flux_matches_finite_differences():
    rng = np.random.default_rng(11)
    v = np.array([np.cos(2.0), np.sin(2.0)])
    E, P, S = random_bounded_config(rng, n_pursuers=4, shape=0.8 * np.outer(v, v))
    F = S.flux()
    scale = np.abs(F).max()
    assert np.abs(F - S.flux(method="implicit")).max() <= FORMULA_RTOL * scale
    for i in range(len(P)):
        assert np.abs(F[i] - fd_area_gradient(E, P, i)).max() <= FD_FLUX_RTOL * scale


@pytest.mark.parametrize("seed", [6, 7])
def test_lemma1_center_flux(seed):
    rng = np.random.default_rng(seed)
    E, P, S = random_bounded_config(rng, n_pursuers=5)
    F = S.flux()
    scale = np.abs(F).max()
    for method in ("explicit", "implicit"):
        assert np.abs(S.flux_center(method=method) + F.sum(axis=0)).max() <= LEMMA_RTOL * scale
    assert np.abs(S.flux_center() - fd_center_gradient(E, P)).max() <= FD_FLUX_RTOL * scale


def test_flux_pursuer_is_local():
    # hexagon of pursuers: dropping the pursuer opposite to 0 leaves pursuer 0's
    # piece, its neighbours 1 and 5, and hence its flux unchanged
    E = Ellipsoid([0.1, -0.2], [[0.6, 0.2], [0.2, 0.3]])
    ang = np.arange(6) * np.pi / 3
    P = 3.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    S = SafeReachableSet(E, P)
    F = S.flux()
    for i in range(6):
        np.testing.assert_allclose(S.flux(i), F[i], rtol=0, atol=1e-13 * np.abs(F).max())
        np.testing.assert_allclose(
            S.flux_pursuer(i, method="implicit"),
            S.flux(method="implicit")[i],
            rtol=0,
            atol=1e-13 * np.abs(F).max(),
        )
    S5 = SafeReachableSet(E, np.delete(P, 3, axis=0))
    assert S5.bounded
    np.testing.assert_allclose(S5.flux(0), F[0], rtol=1e-10)
    assert S5.area > S.area


def test_non_owner_has_zero_flux():
    # a pursuer hidden behind another owns nothing and gets zero flux
    E = Ellipsoid.ball([0.0, 0.0], 0.5)
    P = np.array([[2.0, 0.0], [-1.0, 2.0], [-1.0, -2.0], [6.0, 0.1]])
    S = SafeReachableSet(E, P)
    assert list(S.owners_present) == [0, 1, 2]
    assert np.all(S.flux()[3] == 0.0)
    np.testing.assert_allclose(S.area, SafeReachableSet(E, P[:3]).area, rtol=1e-12)


# ---------------------------------------------------------------------------
# the point limit Sigma -> 0 (Example 1)


@pytest.mark.parametrize("seed", [8, 9])
def test_sigma_zero_is_voronoi_cell_and_move_to_centroid(seed):
    rng = np.random.default_rng(seed)
    E, P, _ = random_bounded_config(rng, n_pursuers=5)
    mu = E.center
    area, edges = voronoi_cell(mu, P)
    S0 = SafeReachableSet(Ellipsoid.point(mu), P)
    assert abs(S0.area - area) <= VORONOI_RTOL * area
    expect = np.array([l * (p - c) / np.linalg.norm(p - mu) for p, (l, c) in zip(P, edges)])
    scale = np.abs(expect).max()
    assert np.abs(S0.flux() - expect).max() <= VORONOI_RTOL * scale
    assert np.abs(S0.flux(method="implicit") - expect).max() <= VORONOI_RTOL * scale
    # Sigma = eps^2 Sigma_1 -> 0: the error decreases linearly with eps
    errs = []
    for eps in (1e-2, 1e-3):
        S = SafeReachableSet(Ellipsoid(mu, eps**2 * random_shape(rng)), P)
        errs.append((abs(S.area - area) / area, np.abs(S.flux() - expect).max() / scale))
    for k in range(2):
        assert errs[1][k] < 0.2 * errs[0][k]
        assert errs[0][k] < 0.1


# ---------------------------------------------------------------------------
# boundedness


@pytest.mark.parametrize(
    "P",
    [
        [[3.0, 0.0]],
        [[3.0, 0.0], [-3.0, 0.0]],
        [[3.0, 1.0], [3.0, -1.0], [4.0, 0.0]],  # all on one side
        [[3.0, 3.0], [-3.0, 3.0], [0.0, 4.0]],
    ],
)
def test_unbounded_reported(P):
    S = SafeReachableSet(Ellipsoid([0.0, 0.0], [[1.0, 0.2], [0.2, 0.5]]), P)
    assert S.bounded is False
    assert S.area == math.inf
    with pytest.raises(UnboundedCellError):
        S.flux()
    with pytest.raises(UnboundedCellError):
        S.flux_center()
    with pytest.raises(UnboundedCellError):
        S.boundary(10)
    with pytest.raises(UnboundedCellError):
        S.mesh()
    with pytest.raises(UnboundedCellError):
        S.cell.pieces(10)
    assert S.owners_present.size == 0
    assert isinstance(UnboundedCellError("x"), ValueError)


@pytest.mark.parametrize("gap, bounded", [(1e-7, False), (-1e-7, True), (0.0, False)])
def test_boundedness_is_exact_not_sampled(gap, bounded):
    # Sigma = 0: pursuer i bounds the open half-circle of normals around it.
    # Pursuers at angles 0, pi/2, 3pi/2 + gap leave an uncovered arc of width gap.
    ang = np.array([0.0, np.pi / 2, 3 * np.pi / 2 + gap])
    P = 2.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    S = SafeReachableSet(Ellipsoid.point([0.0, 0.0]), P)
    assert S.bounded is bounded


def test_boundedness_matches_ellipse_tangents():
    # E = disc of radius 1; a pursuer bounds normals within arccos(1/|p|) of its
    # direction (beyond that the ray escapes it).  Three pursuers at distance R,
    # 120 degrees apart, cover the circle iff arccos(1/R) > pi/3, i.e. R > 2.
    for R, bounded in ((2.01, True), (1.99, False)):
        ang = np.arange(3) * 2 * np.pi / 3
        P = R * np.column_stack([np.cos(ang), np.sin(ang)])
        assert SafeReachableSet(Ellipsoid.ball([0.0, 0.0], 1.0), P).bounded is bounded


# ---------------------------------------------------------------------------
# boundary points


@pytest.mark.parametrize("seed", [12, 13])
def test_boundary_points_are_on_the_boundary(seed):
    rng = np.random.default_rng(seed)
    E, P, S = random_bounded_config(rng, n_pursuers=5)
    Q, owner = S.boundary(300)
    assert Q.shape == (300, 2) and owner.shape == (300,)
    assert_on_boundary(E, P, Q, owner)
    assert set(np.unique(owner)) <= set(S.owners_present.tolist())


# ---------------------------------------------------------------------------
# input validation


def test_bad_inputs_raise_clear_errors():
    E = Ellipsoid([0.0, 0.0], [[1.0, 0.0], [0.0, 0.5]])
    good = [[3.0, 0.0], [-2.0, 2.0], [-2.0, -2.0]]
    with pytest.raises(ValueError, match="NaN"):
        SafeReachableSet(E, [[3.0, 0.0], [np.nan, 1.0], [-2.0, -2.0]])
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        SafeReachableSet(E, [[3.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        SafeReachableSet(E, [3.0, 0.0])
    with pytest.raises(ValueError, match="at least one"):
        SafeReachableSet(E, np.zeros((0, 2)))
    # pursuers inside or on the estimate impose no constraint (tests/test_reachable.py)
    assert SafeReachableSet(E, [[3.0, 0.0], [0.5, 0.1], [-2.0, -2.0]]).inside.tolist() == [False, True, False]
    assert SafeReachableSet(E, [[3.0, 0.0], [-2.0, 2.0], [1.0, 0.0]]).inside.tolist() == [False, False, True]
    with pytest.raises(ValueError, match="pursuers 0 and 2 coincide"):
        SafeReachableSet(E, [[3.0, 0.0], [-2.0, 2.0], [3.0, 0.0]])
    with pytest.raises(TypeError, match=r"setmem.Ellipsoid"):
        SafeReachableSet(([0.0, 0.0], np.eye(2)), good)
    with pytest.raises(ValueError, match=r"2-D or 3-D"):
        SafeReachableSet(Ellipsoid(np.zeros(4), np.eye(4)), np.ones((3, 4)) * 5)
    point = Ellipsoid.point([1.0, 1.0])
    assert SafeReachableSet(point, [[1.0, 1.0], [3.0, 3.0]]).inside.tolist() == [True, False]
    S = SafeReachableSet(E, good)
    with pytest.raises(ValueError, match="explicit"):
        S.flux(method="adjoint")
    with pytest.raises(ValueError, match="index"):
        S.flux(7)
    # a degenerate (rank-1) estimate: a pursuer on the segment is inside (bounds nothing),
    # one just off it is outside
    seg = Ellipsoid([0.0, 0.0], [[1.0, 0.0], [0.0, 0.0]])
    assert SafeReachableSet(seg, [[0.5, 0.0], [3.0, 3.0]]).inside.tolist() == [True, False]
    assert SafeReachableSet(seg, [[0.5, 1e-3], [3.0, 3.0]]).inside.tolist() == [False, False]


def test_inputs_are_read_only_and_kept():
    E = Ellipsoid([0.0, 0.0], [[1.0, 0.0], [0.0, 0.5]])
    P = np.array([[3.0, 0.0], [-2.0, 2.0], [-2.0, -2.0]])
    S = SafeReachableSet(E, P)
    P[0, 0] = 100.0  # the set keeps its own copy
    assert S.pursuers[0, 0] == 3.0
    assert S.estimate is E
    with pytest.raises(ValueError):
        S.pursuers[0, 0] = 1.0


# ---------------------------------------------------------------------------
# fast path: breakpoints and quadrature from one evaluation


@pytest.mark.parametrize("seed", range(6))
def test_fused_breakpoints_match_full_newton(seed):
    # area/flux first (one evaluation gives the Newton step and the nodes, with a
    # first-order correction) against pieces first (Newton iterated to convergence).
    # Well-surrounded estimates: in nearly unbounded cells the default quadrature
    # is itself inaccurate and sensitive to the node placement.
    rng = np.random.default_rng(200 + seed)
    n = 4 + seed % 4
    mu = rng.uniform(-1, 1, 2)
    Sig = random_shape(rng)
    ang = rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(n) / n + rng.uniform(-0.2, 0.2, n)
    P = mu + rng.uniform(2.5, 3.5, (n, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])
    E = Ellipsoid(mu, Sig)
    fast = Cell2D(E, P)
    assert fast.bounded
    F = fast.flux()
    full = Cell2D(E, P)
    full.arcs
    for got, want in zip(fast.arcs, full.arcs):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert abs(fast.measure - full.measure) <= 1e-11 * full.measure
    assert np.abs(F - full.flux()).max() <= 1e-10 * np.abs(F).max()
    fine = Cell2D(E, P, gauss_nodes=32, subintervals=400)
    assert abs(fast.measure - fine.measure) <= 1e-8 * fine.measure


#: nearly unbounded cells: quadrature vs a dense boundary polygon
NEAR_UNBOUNDED_RTOL = 1e-4


def test_spiky_cell_area_is_resolved():
    """A 3-pursuer cell with a spike reaching ~250 away (7 levels of adaptive halving).

    The reference is the shoelace area of a dense polygon through boundary
    points (no quadrature involved).  The reduced, default-run version of
    :func:`test_nearly_unbounded_cell_area_is_resolved`.
    """
    _, _, S = random_bounded_config(np.random.default_rng(208), n_pursuers=3)
    q, _ = S.boundary(200_000)
    assert np.abs(q).max() > 200.0
    assert S.area == pytest.approx(shoelace(q), rel=NEAR_UNBOUNDED_RTOL)


@pytest.mark.slow
def test_nearly_unbounded_cell_area_is_resolved():
    """A 3-pursuer cell with a very long spike: adaptive refinement must reach it.

    The reference is the shoelace area of a dense polygon through boundary
    points (no quadrature involved); 8 refinement levels used to be 2.3 % off.
    """
    _, _, S = random_bounded_config(np.random.default_rng(200), n_pursuers=3)
    q, _ = S.boundary(4_000_000)  # the spike reaches ~1e4 away: dense enough for 1e-4
    assert S.area == pytest.approx(shoelace(q), rel=NEAR_UNBOUNDED_RTOL)


def test_spike_at_a_pole_is_graded_not_halved():
    # Sigma = 0 and an uncovered arc of -1e-9: a spike ~1e9 long, beyond 30 halvings, but
    # the pieces end 1e-9 before a pole of their owner's ray length: graded sub-intervals
    ang = np.array([0.0, np.pi / 2, 3 * np.pi / 2 - 1e-9])
    P = 2.0 * np.column_stack([np.cos(ang), np.sin(ang)])
    S = SafeReachableSet(Ellipsoid.point([0.0, 0.0]), P)
    assert S.bounded
    assert S.area == pytest.approx(voronoi_cell(np.zeros(2), P)[0], rel=1e-6)


def test_unresolved_quadrature_warns_at_the_caller(monkeypatch):
    # a spiky cell (as in test_spiky_cell_area_is_resolved), coarse nodes and no halvings allowed
    import pursuit.cell2d.quadrature as quadrature

    monkeypatch.setattr(quadrature, "_MAX_REFINE", 0)
    E, P, _ = random_bounded_config(np.random.default_rng(208), n_pursuers=3)
    S = SafeReachableSet(E, P, gauss_nodes=3, subintervals=1)
    with pytest.warns(QuadratureWarning, match="halvings") as record:
        S.area
    assert record[0].filename == __file__  # attributed to the caller, not to pursuit's internals


# ---------------------------------------------------------------------------
# the Cell protocol: mesh(), pieces(), settings, caches


def _mesh_configs():
    """A full-rank, a rank-1 and a zero estimate, each well surrounded (seeded)."""
    rng = np.random.default_rng(300)
    v = np.array([np.cos(1.1), np.sin(1.1)])
    out = [random_bounded_config(rng, n_pursuers=5)]
    out.append(random_bounded_config(rng, n_pursuers=4, shape=0.9 * np.outer(v, v)))
    out.append(random_bounded_config(rng, n_pursuers=6, shape=np.zeros((2, 2))))
    return out


@pytest.mark.parametrize("k", range(3))
def test_mesh_is_a_closed_ccw_polygon_on_the_boundary(k):
    E, P, S = _mesh_configs()[k]
    assert isinstance(S.cell, Cell)
    M = S.mesh()
    assert isinstance(M, BoundaryMesh)
    V = M.vertices.shape[0]
    assert MESH_COARSE <= V <= MESH_COARSE + 2 * len(S.cell.arcs.lo)
    idx = np.arange(V)
    np.testing.assert_array_equal(M.elements, np.column_stack([idx, np.roll(idx, -1)]))
    # every vertex starts a segment of its owner and lies on that owner's part of the boundary
    assert_on_boundary(E, P, M.vertices, M.owner)
    assert set(M.owner.tolist()) == set(S.owners_present.tolist())
    # counter-clockwise, and the polygon's area converges to the measure at second order
    err = [abs(shoelace(S.cell.mesh(n).vertices) - S.area) for n in (MESH_COARSE, MESH_FINE)]
    assert shoelace(M.vertices) > 0
    assert err[1] <= MESH_AREA_RTOL * S.area
    assert err[1] <= max(MESH_CONVERGENCE * err[0], MESH_EXACT_RTOL * S.area)
    with pytest.raises(ValueError, match="n >= 3"):
        S.cell.mesh(2)


@pytest.mark.parametrize("k", range(3))
def test_pieces_are_polylines_of_their_owners(k):
    E, P, S = _mesh_configs()[k]
    n = 300
    pieces = S.pieces(n)
    assert all(isinstance(p, BoundaryPiece) for p in pieces)
    assert n <= sum(len(p.vertices) for p in pieces) <= n + 2 * len(pieces)
    tol = BOUNDARY_RTOL * (1 + np.abs(P).max())
    for p, nxt in zip(pieces, pieces[1:] + pieces[:1]):
        assert_on_boundary(E, P, p.vertices, np.full(len(p.vertices), p.owner))
        m = len(p.vertices)
        np.testing.assert_array_equal(p.elements, np.column_stack([np.arange(m - 1), np.arange(1, m)]))
        # consecutive arcs meet (counter-clockwise, cyclically)
        np.testing.assert_allclose(p.vertices[-1], nxt.vertices[0], rtol=0, atol=tol)
    assert {p.owner for p in pieces} == set(S.owners_present.tolist())
    # the joined polylines form the same closed polygon as the mesh's own construction
    ring = np.vstack([p.vertices[:-1] for p in pieces])
    assert shoelace(ring) == pytest.approx(S.area, rel=MESH_AREA_RTOL * 10)


@pytest.mark.parametrize(
    "settings, match",
    [
        ({"gauss_nodes": 2}, "gauss_nodes must be an integer >= 3"),
        ({"gauss_nodes": 8.0}, "gauss_nodes must be an integer"),
        ({"gauss_nodes": True}, "gauss_nodes must be an integer"),
        ({"subintervals": 0}, "subintervals must be an integer >= 1"),
        ({"subintervals": "12"}, "subintervals must be an integer"),
    ],
)
def test_bad_accuracy_settings_raise(settings, match):
    E = Ellipsoid([0.0, 0.0], [[1.0, 0.0], [0.0, 0.5]])
    P = np.array([[3.0, 0.0], [-2.0, 2.0], [-2.0, -2.0]])
    with pytest.raises(ValueError, match=match):
        Cell2D(E, P, **settings)
    with pytest.raises(ValueError, match=match):
        SafeReachableSet(E, P, **settings)


def test_accuracy_settings_are_keyword_only_and_used():
    E = Ellipsoid([0.0, 0.0], [[1.0, 0.0], [0.0, 0.5]])
    P = np.array([[3.0, 0.0], [-2.0, 2.0], [-2.0, -2.0]])
    with pytest.raises(TypeError):
        Cell2D(E, P, 8)
    with pytest.raises(TypeError):
        SafeReachableSet(E, P, scan_points=96)
    coarse = SafeReachableSet(E, P, gauss_nodes=3, subintervals=1)
    fine = SafeReachableSet(E, P, gauss_nodes=24, subintervals=400)
    assert coarse.area != fine.area
    assert coarse.area == pytest.approx(fine.area, rel=1e-6)


def test_cached_arrays_are_read_only_and_results_fresh():
    _, _, S = random_bounded_config(np.random.default_rng(301), n_pursuers=5)
    cell = S.cell
    for a in cell.arcs:
        assert not a.flags.writeable
    F = cell.flux()
    F[:] = 0.0  # a fresh array: the next call is unaffected
    assert np.abs(cell.flux()).max() > 0
    assert not cell.pursuers.flags.writeable
    assert not S.mesh().vertices.flags.writeable


# ---------------------------------------------------------------------------
# the compensated arithmetic of thin ends and near pursuers (issue 8)


def test_small_eigenvalue_is_exact_to_ulps():
    # the closed form mid - rad is off by ~eps lambda_max: 1% of lambda_min at axis ratio 1e-7
    from fractions import Fraction

    from pursuit.cell2d.boundary import boundary_of
    from pursuit.cell2d.dd import exact_det

    rng = np.random.default_rng(11)
    for ratio in (1.0, 1e-3, 1e-5, 1e-7):
        for _ in range(50):
            th = rng.uniform(0, np.pi)
            V = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
            S = V @ np.diag([1.0, ratio**2]) @ V.T
            S = 0.5 * S + 0.5 * S.T
            sxx, sxy, syy = S[0, 0], S[0, 1], S[1, 1]
            det = Fraction(sxx) * Fraction(syy) - Fraction(sxy) ** 2
            assert float(abs(Fraction(exact_det(sxx, sxy, syy)) - det) / det) <= 4e-16
            bnd = boundary_of(np.zeros(2), S)
            lmin = float(det / Fraction(bnd.lam[0]))  # lambda_max itself is well conditioned
            assert bnd.lam[1] == pytest.approx(lmin, rel=1e-15)


@pytest.mark.parametrize("rank", [2, 1])
def test_precise_ray_denominators_match_50_digits(rank):
    # D = (p - a)^T n near a thin end, where the float difference cancels to ~1e-13
    import mpmath as mp

    from pursuit.cell2d.gaps import precise_gaps

    rng = np.random.default_rng(12)
    th = rng.uniform(0, np.pi)
    V = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    S = V @ np.diag([0.8, 0.8 * 1e-6 if rank == 2 else 0.0]) @ V.T
    E = Ellipsoid(rng.uniform(-1, 1, 2), 0.5 * S + 0.5 * S.T)
    tip = E.center + math.sqrt(0.8) * V[:, 0]
    P = np.vstack([tip + 1e-8 * V[:, 0], E.center + 3.0 * np.array([[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])])
    rays = Cell2D(E, P)._rays
    bnd = rays.boundary
    T = np.linspace(-0.3, 0.3, 41) if rank == 2 else np.linspace(0.5, 2.6, 41)
    a, _, n, _ = bnd.frames(T)
    dP = np.full(T.shape, rays.offsets[0])
    got = precise_gaps(bnd, dP, rays.pursuers[0] - a, n)
    with mp.workdps(50):
        sxx, sxy, syy = (mp.mpf(float(x)) for x in (E.shape[0, 0], E.shape[0, 1], E.shape[1, 1]))
        for k in range(T.size):
            nx, ny = mp.mpf(float(n[k].real)), mp.mpf(float(n[k].imag))
            if rank == 2:  # the support function of the float shape, dP^T n - sqrt(n^T Sigma n)
                h = mp.sqrt(sxx * nx * nx + 2 * sxy * nx * ny + syy * ny * ny)
                ref = mp.mpf(float(dP[k].real)) * nx + mp.mpf(float(dP[k].imag)) * ny - h
            else:  # the float support point (the segment's end) on the cap
                ref = (mp.mpf(P[0, 0]) - mp.mpf(float(a[k].real))) * nx + (
                    mp.mpf(P[0, 1]) - mp.mpf(float(a[k].imag))
                ) * ny
            assert abs(got[k] - float(ref)) <= 1e-30 + 1e-14 * abs(float(ref))


def test_green_integrand_splits_into_its_rest_and_an_exact_derivative():
    # pursuit.cell2d.polepieces: (q - mu) x q' = green_without_b + B', B = r (a - mu) x n,
    # checked against a central finite difference of B (the nodes carry an analytic q')
    from pursuit.cell2d.polepieces import green_without_b
    from pursuit.cell2d.quadrature import Subintervals, eval_nodes

    rng = np.random.default_rng(31)
    _, _, S = random_bounded_config(rng, n_pursuers=4)
    rays = S.cell._rays
    T = rng.uniform(0.0, rays.boundary.period, 40)
    owner = rng.integers(0, 4, 40)
    h = 1e-5

    def at(t):
        return eval_nodes(rays, Subintervals(t, np.zeros(t.size), owner, np.zeros(t.size, bool)), 1)

    nd, lo, hi = at(T), at(T - h), at(T + h)
    ok = (nd.D > 0.05) & (lo.D > 0.05) & (hi.D > 0.05)  # away from the poles of r
    mu = rays.boundary.mu

    def B(x):
        return x.r * (np.conj(x.a - mu) * x.n).imag

    dB = (B(hi) - B(lo)) / (2 * h)
    rest = green_without_b(nd.a, nd.da, nd.n, nd.dn, nd.r, mu)
    scale = np.abs(nd.green[ok]).max()
    assert ok.sum() >= 10
    np.testing.assert_allclose(rest[ok] + dB[ok], nd.green[ok], atol=1e-7 * scale)
