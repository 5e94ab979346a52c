"""Tests of the 3-D uncertainty-aware safe-reachable cell (pursuit.cell3d).

Every check compares against a computation that does not share the cell's
method: Monte Carlo counts of the defining inequality for the volume, central
finite differences of the volume for the flux, scipy's exact Voronoi
polyhedron (HalfspaceIntersection + ConvexHull) for the point limit, and a
dense-sphere brute force for the boundedness certificate.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, HalfspaceIntersection

from pursuit import SafeReachableSet
from pursuit.cell3d import Cell3D, containment_margin, icosphere
from pursuit.cells import BoundaryMesh, Cell
from pursuit.errors import UnboundedCellError
from setmem import Ellipsoid

#: Monte Carlo volume agreement (MC standard error is ~0.3 % with MC_POINTS).
MC_RTOL = 0.01
MC_POINTS = 400_000
#: Flux vs central finite differences, and explicit vs implicit, relative to
#: the largest pursuer flux of the configuration.
FLUX_RTOL = 0.02
#: Relative step of the central finite differences (times the cell's size).
FD_STEP = 1e-4
#: Sigma = 0 is meshed exactly (planar pieces, linear crease roots).
VORONOI_EXACT_RTOL = 1e-8
#: Points returned by boundary()/mesh(): dist(q, E) = |q - p_owner| to this relative accuracy.
ON_BOUNDARY_RTOL = 1e-7
#: Mirror symmetry of the flux (ties on exact creases are broken by round-off).
SYMMETRY_RTOL = 1e-6
#: Dense-sphere brute force of min_n max_i (p_i - mu)^T n - sqrt(n^T Sigma n).
BRUTE_POINTS = 60_000


# ----------------------------------------------------------------------
# configurations
def _random_spd(rng, scale, axes=None):
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    ax = rng.uniform(0.4, 1.0, 3) if axes is None else np.asarray(axes, float)
    return scale**2 * (Q * ax**2) @ Q.T


def _surrounding_pursuers(rng, mu, n, radius, jitter=0.3):
    """``n >= 6`` pursuers: a jittered octahedron plus random extra directions."""
    dirs = np.vstack([np.eye(3), -np.eye(3), rng.standard_normal((n - 6, 3))])
    dirs = dirs + jitter * rng.standard_normal(dirs.shape)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return mu + dirs * radius * rng.uniform(1.0 - jitter / 1.5, 1.0 + jitter, (n, 1))


def _config(seed, n=6, kind="generic", jitter=0.3):
    """A random, clearly bounded configuration (redrawn until the margin is > 0.2)."""
    rng = np.random.default_rng(seed)
    axes = {"generic": None, "disc": [0.0, 0.7, 1.0], "segment": [0.0, 0.0, 1.0]}[kind]
    while True:
        mu = rng.uniform(-1.0, 1.0, 3)
        S = _random_spd(rng, 0.8, axes=axes)
        P = _surrounding_pursuers(rng, mu, n, 3.0, jitter)
        if containment_margin(mu, S, P) > 0.2:
            return mu, S, P


def _cell(mu, S, P, **accuracy):
    """``Cell3D`` of ``E(mu, S)`` (symmetrised by the Ellipsoid) and the pursuers ``P``."""
    return Cell3D(Ellipsoid(mu, S), P, **accuracy)


def _mesh(cell):
    """The cell's boundary mesh as ``(vertices, triangles, owner)``."""
    m = cell.mesh()
    return m.vertices, m.elements, m.owner


def _in_cell(E, P, X):
    """The defining inequality dist(x, E) <= min_i |x - p_i|, rows of X."""
    d = E.distance(X)
    dp = np.min(np.linalg.norm(X[:, None, :] - P[None, :, :], axis=2), axis=1)
    return d <= dp


def _fibonacci(n):
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    phi = np.pi * (1.0 + 5.0**0.5) * k
    s = np.sqrt(1.0 - z * z)
    return np.column_stack([s * np.cos(phi), s * np.sin(phi), z])


def _voronoi(mu, P):
    """Exact Voronoi cell of mu among the pursuers: volume and faces (area, centroid)."""
    D = P - mu
    # (p_i - mu)^T x <= (|p_i|^2 - |mu|^2)/2  as  [A, b] rows with A x + b <= 0
    hs = np.column_stack([D, -(np.sum(P**2, axis=1) - mu @ mu) / 2.0])
    X = HalfspaceIntersection(hs, mu).intersections
    volume = ConvexHull(X).volume
    scale = np.max(np.abs(X - mu))
    faces = []
    for i in range(len(P)):
        res = (X @ hs[i, :3] + hs[i, 3]) / np.linalg.norm(hs[i, :3])
        F = X[np.abs(res) <= 1e-9 * scale]
        if len(F) < 3:
            faces.append((0.0, np.zeros(3)))
            continue
        # order the face polygon by angle around its mean and fan-triangulate
        nrm = D[i] / np.linalg.norm(D[i])
        e1 = np.cross(nrm, [1.0, 0, 0] if abs(nrm[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(nrm, e1)
        m = F.mean(axis=0)
        F = F[np.argsort(np.arctan2((F - m) @ e2, (F - m) @ e1))]
        tri_a = 0.5 * np.abs(np.cross(F[1:-1] - F[0], F[2:] - F[0]) @ nrm)
        tri_c = (F[0] + F[1:-1] + F[2:]) / 3.0
        A = tri_a.sum()
        faces.append((A, tri_a @ tri_c / A))
    return volume, faces


def _voronoi_flux(mu, P, faces):
    return np.array(
        [A * (p - c) / np.linalg.norm(p - mu) if A > 0 else np.zeros(3) for p, (A, c) in zip(P, faces)]
    )


# ----------------------------------------------------------------------
def test_icosphere_is_a_closed_oriented_unit_mesh():
    v, t, edges, tri_edges = icosphere(3)
    assert v.shape == (642, 3) and t.shape == (1280, 3)
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-15)
    normal = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    assert np.all(np.sum(normal * v[t[:, 0]], axis=1) > 0)  # counter-clockwise from outside
    assert len(edges) == 3 * len(t) // 2  # every edge shared twice
    for k in range(3):  # column k of tri_edges is the edge from corner k to corner k + 1
        np.testing.assert_array_equal(edges[tri_edges[:, k]], np.sort(t[:, [k, (k + 1) % 3]], axis=1))
    np.testing.assert_array_equal(icosphere(3)[0], v)  # cached


# the N = 9 and disc cases are part of the long run only (`pytest -m slow`): seconds each on 2 cores
@pytest.mark.parametrize(
    "seed,n,kind",
    [
        (1, 6, "generic"),
        pytest.param(2, 9, "generic", marks=pytest.mark.slow),
        pytest.param(3, 7, "disc", marks=pytest.mark.slow),
    ],
)
def test_volume_matches_monte_carlo(seed, n, kind):
    # a moderate jitter keeps the cell compact, so that the box is well filled
    # and the Monte Carlo error (~sqrt((1-f)/(f MC_POINTS)), f the filled
    # fraction) stays well below MC_RTOL
    mu, S, P = _config(seed, n, kind, jitter=0.15)
    cell = _cell(mu, S, P)
    assert cell.bounded and np.isfinite(cell.measure)
    V, _, _ = _mesh(cell)
    lo, hi = V.min(axis=0), V.max(axis=0)
    pad = 0.05 * (hi - lo)
    lo, hi = lo - pad, hi + pad
    rng = np.random.default_rng(100 + seed)
    X = rng.uniform(lo, hi, (MC_POINTS, 3))
    inside = _in_cell(Ellipsoid(mu, S), P, X)
    # the box must contain the whole cell: nothing inside in its outer shell
    rel = (X - lo) / (hi - lo)
    shell = np.any((rel < 0.02) | (rel > 0.98), axis=1)
    assert not np.any(inside & shell)
    f = inside.mean()
    assert np.sqrt((1 - f) / (f * MC_POINTS)) < MC_RTOL / 3
    mc = f * np.prod(hi - lo)
    assert cell.measure == pytest.approx(mc, rel=MC_RTOL)


def test_volume_converges_with_level():
    mu, S, P = _config(4)
    vols = [_cell(mu, S, P, level=k).measure for k in (3, 4, 5)]
    # errors shrink, and level 4 is within 1e-3 of level 5
    assert abs(vols[1] - vols[2]) < abs(vols[0] - vols[2])
    assert vols[1] == pytest.approx(vols[2], rel=1e-3)


def test_symmetric_configuration_has_symmetric_flux():
    """Pursuers on the +-axes of an axis-aligned ellipsoid: mirror-symmetric flux."""
    mu = np.zeros(3)
    S = np.diag([0.3, 0.2, 0.1]) ** 2
    P = 2.0 * np.vstack([np.eye(3), -np.eye(3)])
    cell = _cell(mu, S, P)
    # symmetric configuration: the flux of opposite pursuers is opposite, Lemma 1 gives 0
    F = cell.flux()
    np.testing.assert_allclose(F[:3], -F[3:], atol=SYMMETRY_RTOL * np.abs(F).max())
    np.testing.assert_allclose(cell.flux_center(), 0.0, atol=SYMMETRY_RTOL * np.abs(F).max())


def _fd_volume(make, x0, h):
    g = np.zeros(3)
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        g[k] = (make(x0 + e) - make(x0 - e)) / (2 * h)
    return g


@pytest.mark.parametrize("seed,kind", [(5, "generic"), pytest.param(6, "disc", marks=pytest.mark.slow)])
def test_flux_matches_finite_differences(seed, kind):
    mu, S, P = _config(seed, 6, kind)
    cell = _cell(mu, S, P)
    Fe, Fi = cell.flux("explicit"), cell.flux("implicit")
    scale = np.abs(Fe).max()
    h = FD_STEP * np.max(np.linalg.norm(P - mu, axis=1))
    for i in range(len(P)):

        def vol(p, i=i):
            Q = P.copy()
            Q[i] = p
            return _cell(mu, S, Q).measure

        fd = _fd_volume(vol, P[i], h)
        assert np.linalg.norm(Fe[i] - fd) <= FLUX_RTOL * scale
        assert np.linalg.norm(Fi[i] - fd) <= FLUX_RTOL * scale
        # flux_pursuer integrates pursuer i's own piece only, the same numbers
        np.testing.assert_allclose(cell.flux_pursuer(i, "explicit"), Fe[i], atol=1e-12 * scale)
        np.testing.assert_allclose(cell.flux_pursuer(i, "implicit"), Fi[i], atol=1e-12 * scale)
    assert np.linalg.norm(Fe - Fi) <= FLUX_RTOL * scale


@pytest.mark.parametrize("seed,kind", [(7, "generic"), (8, "segment")])
def test_center_flux_lemma1_and_finite_differences(seed, kind):
    mu, S, P = _config(seed, 6, kind)
    cell = _cell(mu, S, P)
    scale = np.abs(cell.flux()).max()
    h = FD_STEP * np.max(np.linalg.norm(P - mu, axis=1))
    fd = _fd_volume(lambda m: _cell(m, S, P).measure, mu, h)
    for method in ("explicit", "implicit"):
        Fc = cell.flux_center(method)
        lemma = -cell.flux(method).sum(axis=0)
        assert np.linalg.norm(Fc - lemma) <= FLUX_RTOL * scale
        assert np.linalg.norm(Fc - fd) <= FLUX_RTOL * scale


def test_point_estimate_is_the_exact_voronoi_cell():
    mu, _, P = _config(9, 8)
    vol, faces = _voronoi(mu, P)
    cell = _cell(mu, np.zeros((3, 3)), P)
    assert cell.measure == pytest.approx(vol, rel=VORONOI_EXACT_RTOL)
    exact = _voronoi_flux(mu, P, faces)
    scale = np.abs(exact).max()
    for method in ("explicit", "implicit"):
        np.testing.assert_allclose(cell.flux(method), exact, atol=VORONOI_EXACT_RTOL * scale * 10)
    np.testing.assert_allclose(cell.flux_center(), -exact.sum(axis=0), atol=1e-6 * scale)
    owning = {i for i, (A, _) in enumerate(faces) if A > 0}
    assert set(cell.owners_present.tolist()) == owning


def test_small_uncertainty_converges_to_voronoi():
    mu, _, P = _config(10, 7)
    vol, faces = _voronoi(mu, P)
    exact = _voronoi_flux(mu, P, faces)
    shape = _random_spd(np.random.default_rng(11), 1.0)
    errs = []
    for eps in (1e-1, 1e-2, 1e-3):
        cell = _cell(mu, eps**2 * shape, P)
        errs.append((abs(cell.measure - vol) / vol, np.abs(cell.flux() - exact).max() / np.abs(exact).max()))
    errs = np.array(errs)
    # first order in the ellipsoid's size, and below 1 % at eps = 1e-3
    assert np.all(np.diff(errs[:, 0]) < 0) and np.all(np.diff(errs[:, 1]) < 0)
    assert errs[-1, 0] < 1e-2 and errs[-1, 1] < 1e-2


@pytest.mark.parametrize("case", ["half_space", "three", "coplanar"])
def test_unbounded_configurations(case):
    rng = np.random.default_rng(12)
    mu, S = np.zeros(3), _random_spd(rng, 0.5)
    if case == "half_space":  # all pursuers have z > mu_z
        P = rng.uniform(-3, 3, (8, 3))
        P[:, 2] = rng.uniform(1.0, 3.0, 8)
    elif case == "three":
        P = 2.0 * np.array([[1.0, 0, 0], [-0.5, 0.8, 0.3], [-0.5, -0.8, -0.3]])
    else:  # surrounding the ellipsoid, but in one plane
        t = np.linspace(0, 2 * np.pi, 7)[:-1]
        P = 3.0 * np.column_stack([np.cos(t), np.sin(t), np.zeros(6)])
    cell = _cell(mu, S, P)
    assert cell.bounded is False and cell.measure == float("inf")
    assert cell.owners_present.size == 0
    for call in (
        cell.flux,
        cell.flux_center,
        cell.mesh,
        cell.pieces,
        lambda: cell.boundary(10),
        lambda: cell.flux_pursuer(0),
    ):
        with pytest.raises(UnboundedCellError, match="unbounded"):
            call()
    with pytest.raises(ValueError):  # the error is a ValueError for callers
        cell.flux()


def _brute_min(mu, S, P, n):
    """min over dense unit n of max_i (p_i - mu)^T n - sqrt(n^T Sigma n)."""
    N = _fibonacci(n)
    g = np.max(N @ (P - mu).T, axis=1) - np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", N, S, N), 0))
    return g.min()


def test_boundedness_certificate_matches_brute_force():
    rng = np.random.default_rng(13)
    spacing = np.sqrt(4 * np.pi / BRUTE_POINTS)  # Fibonacci sample spacing (radians)
    checked = {"bounded": 0, "unbounded": 0}
    for trial in range(40):
        mu = rng.uniform(-1, 1, 3)
        kind = trial % 4
        S = [
            _random_spd(rng, 0.6),
            np.zeros((3, 3)),
            _random_spd(rng, 0.6, axes=[0, 0.5, 1]),
            _random_spd(rng, 0.6, axes=[0, 0, 1]),
        ][kind]
        P = mu + rng.uniform(-3, 3, (int(rng.integers(4, 9)), 3))
        P = P[Ellipsoid(mu, S).gauge(P) > 1.01]  # pursuers outside E
        if len(P) < 4:
            continue
        # near-critical: slide the ellipsoid towards the hull boundary; the margin
        # is concave in mu (b_k - a_k^T mu - sqrt(a_k^T S a_k)), so bisect
        v = rng.standard_normal(3)
        m0 = containment_margin(mu, S, P)
        if m0 > 0 and trial % 2 == 0:
            lo, hi = 0.0, 10.0
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if containment_margin(mu + mid * v, S, P) > 0 else (lo, mid)
            mu = mu + (lo + rng.choice([-1.0, 1.0]) * 0.005) * v
        lip = np.max(np.linalg.norm(P - mu, axis=1)) + np.sqrt(np.linalg.eigvalsh(S)[-1])
        band = lip * spacing  # the sampled min exceeds the true min by at most this
        m = containment_margin(mu, S, P)
        brute = _brute_min(mu, S, P, BRUTE_POINTS)
        cell = _cell(mu, S, P, level=2)
        assert cell.bounded == (m > 0)
        if m > 0:
            # identity: min_n h_P(n) - h_E(n) equals the facet margin when E is inside P
            assert m - 1e-12 <= brute <= m + band
            checked["bounded"] += 1
        elif m < -band:
            assert brute < 0  # a sampled unbounded direction confirms
            checked["unbounded"] += 1
    assert checked["bounded"] >= 5 and checked["unbounded"] >= 5


@pytest.mark.parametrize("kind", ["generic", "disc", "segment"])
def test_boundary_and_mesh_points_lie_on_the_boundary(kind):
    mu, S, P = _config(14, 6, kind)
    E = Ellipsoid(mu, S)
    cell = _cell(mu, S, P, level=3)
    X, own = cell.boundary(400)
    V, T, towner = _mesh(cell)
    assert X.shape == (400, 3) and own.shape == (400,) and T.shape[1] == 3
    assert towner.shape == (len(T),) and set(np.unique(own)) <= set(cell.owners_present.tolist())
    for pts, o in ((X, own), (V, None)):
        dE = E.distance(pts)
        dmin = np.min(np.linalg.norm(pts[:, None] - P[None], axis=2), axis=1)
        size = np.linalg.norm(pts - mu, axis=1)
        assert np.all(np.abs(dE - dmin) <= ON_BOUNDARY_RTOL * size)  # on the boundary
        if o is not None:  # and the returned owner is a nearest pursuer
            dP = np.linalg.norm(pts - P[o], axis=1)
            assert np.all(dP <= dmin + ON_BOUNDARY_RTOL * size)


@pytest.mark.parametrize("kind", ["generic", "disc"])
def test_mesh_is_closed_and_outward(kind):
    mu, S, P = _config(15, 8, kind)
    cell = _cell(mu, S, P, level=3)
    V, T, _ = _mesh(cell)
    A = 0.5 * np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    # a closed surface has zero total area vector
    assert np.linalg.norm(A.sum(axis=0)) <= 1e-12 * np.linalg.norm(A, axis=1).sum()
    assert cell.measure > Ellipsoid(mu, S).volume > 0 or kind == "disc"


def test_quadratic_triangles_are_exact_for_a_point_and_converge():
    """order=2 (curved triangles): Sigma = 0 stays exact, a full ellipsoid beats order=1."""
    mu, _, P = _config(9, 8)
    vol, faces = _voronoi(mu, P)
    cell = _cell(mu, np.zeros((3, 3)), P, level=3, order=2)
    assert cell.measure == pytest.approx(vol, rel=VORONOI_EXACT_RTOL)
    exact = _voronoi_flux(mu, P, faces)
    np.testing.assert_allclose(cell.flux(), exact, atol=VORONOI_EXACT_RTOL * np.abs(exact).max() * 10)
    mu, S, P = _config(4)
    ref = _cell(mu, S, P, level=6, order=1).measure
    assert abs(_cell(mu, S, P, level=3, order=2).measure - ref) < abs(_cell(mu, S, P, level=4).measure - ref)


#: Default mesh (quadratic triangles on the true ownership curves) against an
#: independent reference: flat triangles with the linear cut at levels 5 and
#: 6, Richardson-extrapolated for their O(h^2) error.  Measured ~1e-5 (volume)
#: and ~1e-4 (flux); the flat level-4 mesh with the linear cut has ~1e-3.
DEFAULT_VOLUME_RTOL = 2e-4
DEFAULT_FLUX_RTOL = 1e-3


@pytest.mark.parametrize("seed,kind", [(5, "generic"), (6, "disc"), (8, "segment")])
def test_default_mesh_matches_extrapolated_flat_meshes(seed, kind):
    mu, S, P = _config(seed, 6, kind)
    coarse, fine = (_cell(mu, S, P, level=k, order=1, exact_crossings=False) for k in (5, 6))
    vol = (4.0 * fine.measure - coarse.measure) / 3.0
    flux = (4.0 * fine.flux() - coarse.flux()) / 3.0
    cell = _cell(mu, S, P)
    assert cell.measure == pytest.approx(vol, rel=DEFAULT_VOLUME_RTOL)
    for method in ("explicit", "implicit"):
        err = np.abs(cell.flux(method) - flux).max() / np.abs(flux).max()
        assert err <= DEFAULT_FLUX_RTOL


def _cut_vertex_gaps(cell):
    """Relative gap of the two largest kappa at the mesh's cut vertices."""
    m = cell._surface  # the mesh in the cell's own frame, with kappa at every node
    n_base = len(icosphere(cell.level + (cell.order == 2))[0])
    corners = m.elems[:, :3]
    cut = np.unique(corners[corners >= n_base])  # vertices added by the cuts
    k = np.sort(m.nodes.kappa[cut], axis=1)
    return (k[:, -1] - k[:, -2]) / k[:, -1]


@pytest.mark.parametrize("kind", ["generic", "disc", "segment"])
@pytest.mark.parametrize("order", [1, 2])
def test_cut_vertices_lie_on_the_true_ownership_curves(kind, order):
    """exact_crossings: kappa_a = kappa_b at the cut vertices, not only in the linear model.

    On the fixed mesh (``tol=None``): the adaptive refinement, driven by the
    flux mismatch that the linear cut makes larger, would change the topology.
    """
    mu, S, P = _config(15, 8, kind)
    exact = _cut_vertex_gaps(_cell(mu, S, P, level=3, order=order, tol=None))
    linear = _cut_vertex_gaps(_cell(mu, S, P, level=3, order=order, exact_crossings=False, tol=None))
    assert len(exact) == len(linear) > 50  # same topology of the cut
    assert np.median(exact) < 1e-5 and np.median(exact) < 1e-2 * np.median(linear)
    assert np.percentile(exact, 90) < 1e-4
    # one root iteration: a few crossings near the rim of a flat set, where
    # kappa has a kink along the edge, converge slowly, but still improve
    assert np.max(exact) < 0.5 * np.max(linear)


@pytest.mark.parametrize("kind", ["generic", "disc", "segment"])
@pytest.mark.parametrize("order,exact", [(1, True), (1, False), (2, True), (2, False)])
def test_mesh_is_closed_for_every_option(kind, order, exact):
    """Moved crossings are shared by both triangles of an edge: still watertight."""
    mu, S, P = _config(15, 8, kind)
    cell = _cell(mu, S, P, level=3, order=order, exact_crossings=exact)
    V, T, _ = _mesh(cell)
    A = 0.5 * np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    assert np.linalg.norm(A.sum(axis=0)) <= 1e-12 * np.linalg.norm(A, axis=1).sum()


@pytest.mark.parametrize("order", [1, 2])
def test_point_estimate_stays_exact_with_either_order(order):
    mu, _, P = _config(9, 8)
    vol, faces = _voronoi(mu, P)
    cell = _cell(mu, np.zeros((3, 3)), P, order=order)
    assert cell.measure == pytest.approx(vol, rel=VORONOI_EXACT_RTOL)
    exact = _voronoi_flux(mu, P, faces)
    np.testing.assert_allclose(cell.flux(), exact, atol=VORONOI_EXACT_RTOL * np.abs(exact).max() * 10)


# ----------------------------------------------------------------------
# the Cell protocol: pieces, settings, read-only results

#: Piece vertices shared with another piece (cut vertices) lie on the TRUE
#: crease only to the accuracy of one root iteration (see the cut-vertex test
#: above: median ~1e-6, a few near the rim of a flat set ~1e-2).  So do the
#: midpoint nodes of quadratic triangles whose side chords cross the curved
#: crease (a fraction below PIECE_OFF_FRACTION of the others).  For Sigma = 0
#: the crease is exact and ON_BOUNDARY_RTOL holds at every vertex, as it does at
#: the unshared vertices of flat triangles (icosphere vertices of the owner).
CREASE_MEDIAN_RTOL = 1e-5
CREASE_MAX_RTOL = 3e-2
PIECE_OFF_FRACTION = 0.01


@pytest.mark.parametrize(
    "kind,order", [("point", 2), ("generic", 1), ("disc", 1), ("generic", 2), ("disc", 2)]
)
def test_pieces_cover_the_mesh_and_lie_on_their_owners_boundary(kind, order):
    if kind == "point":
        mu, _, P = _config(16, 8)
        S = np.zeros((3, 3))
    else:
        mu, S, P = _config(16, 8, kind)
    E = Ellipsoid(mu, S)
    cell = _cell(mu, S, P, level=3, order=order)
    V, T, owner = _mesh(cell)
    pieces = cell.pieces()
    assert [p.owner for p in pieces] == cell.owners_present.tolist() == np.unique(owner).tolist()
    # every mesh triangle is in exactly one piece, the one of its owner (corners compared bit for bit)
    from_pieces = sorted((p.owner, p.vertices[t].tobytes()) for p in pieces for t in p.elements)
    assert from_pieces == sorted((int(o), V[t].tobytes()) for t, o in zip(T, owner))
    pieces_of = {}  # vertex -> number of pieces that have it
    for p in pieces:
        assert not p.vertices.flags.writeable and not p.elements.flags.writeable
        np.testing.assert_array_equal(np.unique(p.elements), np.arange(len(p.vertices)))  # no stray vertex
        for q in p.vertices:
            pieces_of[q.tobytes()] = pieces_of.get(q.tobytes(), 0) + 1
    gaps, shared = [], []
    for p in pieces:
        q = p.vertices
        # dist(q, E) = |q - p_owner|, relative to the size of q
        gaps.append(
            np.abs(E.distance(q) - np.linalg.norm(q - P[p.owner], axis=1)) / np.linalg.norm(q - mu, axis=1)
        )
        shared.append(np.array([pieces_of[x.tobytes()] > 1 for x in q]))
    gap, shared = np.concatenate(gaps), np.concatenate(shared)
    assert shared.sum() > 50 and np.all(gap <= CREASE_MAX_RTOL)
    if kind == "point":
        assert np.all(gap <= ON_BOUNDARY_RTOL)
    elif order == 1:
        assert np.all(gap[~shared] <= ON_BOUNDARY_RTOL)
    else:
        assert np.mean(gap[~shared] > ON_BOUNDARY_RTOL) <= PIECE_OFF_FRACTION
    assert np.median(gap[shared]) <= CREASE_MEDIAN_RTOL


@pytest.mark.parametrize(
    "settings,error",
    [
        ({"level": -1}, ValueError),
        ({"level": 2.5}, TypeError),
        ({"level": "3"}, TypeError),
        ({"level": True}, TypeError),
        ({"order": 3}, ValueError),
        ({"order": 0}, ValueError),
        ({"order": 2.0}, TypeError),
        ({"exact_crossings": "yes"}, TypeError),
        ({"exact_crossings": 1}, TypeError),
        ({"resolution": 3}, TypeError),  # unknown setting
    ],
)
def test_bad_accuracy_settings_are_rejected(settings, error):
    mu, S, P = _config(1)
    with pytest.raises(error, match=next(iter(settings))):
        _cell(mu, S, P, **settings)
    with pytest.raises(error, match=next(iter(settings))):  # the facade passes them through
        SafeReachableSet(Ellipsoid(mu, S), P, **settings)


def test_accuracy_settings_are_keyword_only_and_kept():
    mu, S, P = _config(1)
    E = Ellipsoid(mu, S)
    with pytest.raises(TypeError):
        Cell3D(E, P, 2)
    cell = Cell3D(E, P, level=np.int64(2), order=1, exact_crossings=np.bool_(False))
    assert (cell.level, cell.order, cell.exact_crossings) == (2, 1, False)
    assert type(cell.level) is int and type(cell.exact_crossings) is bool
    default = Cell3D(E, P)
    assert (default.level, default.order, default.exact_crossings) == (3, 2, True)


def test_bad_estimate_or_pursuers_are_rejected():
    mu, S, P = _config(1)
    with pytest.raises(TypeError, match="Ellipsoid"):
        Cell3D((mu, S), P)
    with pytest.raises(TypeError, match="3-D"):
        Cell3D(Ellipsoid(mu[:2], S[:2, :2]), P[:, :2])
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        Cell3D(Ellipsoid(mu, S), P[:, :2])


def test_cell_protocol_read_only_and_fresh_results():
    mu, S, P = _config(1)
    cell = _cell(mu, S, P, level=2)
    assert isinstance(cell, Cell)
    mesh = cell.mesh()
    assert isinstance(mesh, BoundaryMesh) and mesh.elements.shape[1] == 3
    for arr in (mesh.vertices, mesh.elements, mesh.owner, cell.owners_present, cell.pursuers):
        assert not arr.flags.writeable
    for method in ("explicit", "implicit"):
        F = cell.flux(method)
        F[:] = 0.0  # a fresh array: the cell's own is untouched
        assert np.abs(cell.flux(method)).max() > 0
        with pytest.raises(ValueError, match="method"):
            cell.flux(method[:-1])
    with pytest.raises(ValueError, match="method"):
        cell.flux_center("exact")
    with pytest.raises(ValueError, match="method"):
        cell.flux_pursuer(0, "exact")
    with pytest.raises(IndexError):
        cell.flux_pursuer(len(P))
    assert cell.margin == containment_margin(mu, Ellipsoid(mu, S).shape, P) > 0
    S3 = SafeReachableSet(Ellipsoid(mu, S), P, level=2)
    assert S3.volume == cell.measure and "volume=" in repr(cell)
    np.testing.assert_array_equal(S3.flux(), cell.flux())


def test_flux_integrands_agree_pointwise_on_the_exact_surface():
    """The identity behind the flux indicator, with the surface normal by finite differences.

    At points of the exact surface ``q(u) = a + n / max kappa`` inside a piece,
    ``nu`` is the unit normal of the finite-difference tangents of ``q(u)``;
    then ``(p - q)(n^T nu)/((p - a)^T n) = -w / |n - w|`` (pursuit.cell3d.flux).
    """
    from pursuit.cell3d.flux import flux_indicator

    mu, S, P = _config(5, 6, "generic")
    cell = _cell(mu, S, P)
    b = cell._bundle
    rng = np.random.default_rng(0)
    U = rng.standard_normal((400, 3))
    U /= np.linalg.norm(U, axis=1, keepdims=True)
    T1 = np.cross(U, rng.standard_normal(3))
    T1 /= np.linalg.norm(T1, axis=1, keepdims=True)
    T2 = np.cross(U, T1)
    eps = 1e-6
    ev, e1, e2 = b.evaluate(U), b.evaluate(U + eps * T1), b.evaluate(U + eps * T2)
    inside = (ev.owner == e1.owner) & (ev.owner == e2.owner)
    nu = np.cross(e1.q - ev.q, e2.q - ev.q)
    nu /= np.linalg.norm(nu, axis=1, keepdims=True)
    nu *= np.sign(np.sum(nu * ev.n, axis=1))[:, None]  # outward
    p = b.pursuers[ev.owner]
    explicit = (p - ev.q) * (np.sum(ev.n * nu, axis=1) / np.sum((p - ev.a) * ev.n, axis=1))[:, None]
    w = (ev.q - p) / np.linalg.norm(ev.q - p, axis=1, keepdims=True)
    implicit = -w / np.linalg.norm(ev.n - w, axis=1, keepdims=True)
    assert np.count_nonzero(inside) > 350
    np.testing.assert_allclose(explicit[inside], implicit[inside], atol=1e-4)
    # on the mesh they differ by the discretisation only: tiny for Sigma = 0 (exact planar pieces)
    point = _cell(mu, np.zeros((3, 3)), P)
    eta, flux = flux_indicator(point._surface, point._bundle.pursuers)
    assert eta.sum() <= 1e-10 * np.abs(flux).sum()
