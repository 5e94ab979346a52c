"""The large-team prefilter keeps every pursuer that owns a piece, and the cell of the kept ones is the cell.

The independent reference is the full computation with every pursuer
(:class:`pursuit.SafeReachableSet`), scipy's Voronoi diagram for
``Sigma = 0``, and brute-force sampling of the outer bound of the proof.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import Voronoi

from pursuit import SafeReachableSet
from pursuit.prefilter import _sector_radii, prefilter
from setmem import Ellipsoid

#: The estimates of the tests: round, thin, a flat segment (rank 1) and a point (Sigma = 0).
SHAPES = {
    "round": [[0.6, 0.0], [0.0, 0.6]],
    "tilted": [[0.5, 0.2], [0.2, 0.3]],
    "thin": [[1.0, 0.0], [0.0, 1e-4]],
    "segment": [[0.64, 0.48], [0.48, 0.36]],
    "point": [[0.0, 0.0], [0.0, 0.0]],
}


def _team(N, E, rng, layout):
    """``N`` pursuers outside ``E`` around it: uniform in a square or an annulus of size ~sqrt(N)."""
    mu = E.center
    L = 1.5 * np.sqrt(N)
    out = []
    while sum(len(x) for x in out) < N:
        if layout == "square":
            X = mu + rng.uniform(-L, L, (2 * N, 2))
        else:
            ang = rng.uniform(0.0, 2.0 * np.pi, 2 * N)
            r = np.sqrt(rng.uniform(1.0, L * L, 2 * N))
            X = mu + r[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
        out.append(X[E.gauge(X) > 1.05])
    return np.concatenate(out)[:N]


#: Converged quadrature: the cells of ``P`` and ``P[kept]`` agree to rounding.  At the default
#: accuracy they agree only to the quadrature's accuracy (~1e-8 area, ~1e-6 flux): its refinement
#: thresholds are relative to the configuration's scale, which the far excluded pursuers enlarge.
ACCURATE = {"gauss_nodes": 16, "subintervals": 48}
#: Relative tolerances ``(area, flux)`` of the comparison at converged and at default accuracy.
TOL = {True: (1e-12, 1e-10), False: (1e-6, 1e-4)}


def _assert_same_cell(E, P, kept, accurate=True):
    """The cell of ``P[kept]`` is that of ``P``: owners, area and fluxes (``TOL``), zero flux if excluded."""
    acc = ACCURATE if accurate else {}
    full = SafeReachableSet(E, P, **acc)
    part = SafeReachableSet(E, P[kept], **acc)
    assert full.bounded == part.bounded
    if not full.bounded:
        return full
    owners = full.owners_present
    assert np.isin(owners, kept).all(), "an owner was filtered out"
    np.testing.assert_array_equal(kept[part.owners_present], owners)
    tol_area, tol_flux = TOL[accurate]
    assert abs(part.area - full.area) <= tol_area * full.area
    F, Fk = full.flux(), part.flux()
    scale = float(np.abs(F).max())
    excluded = np.setdiff1d(np.arange(P.shape[0]), kept)
    assert np.all(F[excluded] == 0.0), "an excluded pursuer has flux in the full cell"
    np.testing.assert_allclose(Fk, F[kept], rtol=0.0, atol=tol_flux * scale)
    return full


@pytest.mark.parametrize("shape", sorted(SHAPES))
@pytest.mark.parametrize("layout", ["square", "annulus"])
@pytest.mark.parametrize("N", [8, 30, 150, pytest.param(400, marks=pytest.mark.slow)])
def test_kept_cell_equals_full_cell(shape, layout, N, rng):
    E = Ellipsoid(rng.uniform(-1.0, 1.0, 2), SHAPES[shape])
    P = _team(N, E, rng, layout)
    kept = prefilter(E, P)
    assert np.all(np.diff(kept) > 0) and kept.dtype.kind == "i"
    full = _assert_same_cell(E, P, kept)
    if N >= 150:  # the filter is worth it: it keeps a small part of a large team
        assert full.bounded and kept.size <= N // 3


@pytest.mark.parametrize("shape", ["tilted", "round"])
def test_default_accuracy_agrees_to_the_quadrature_accuracy(shape, rng):
    for _ in range(3):
        E = Ellipsoid(rng.uniform(-1.0, 1.0, 2), SHAPES[shape])
        P = _team(300, E, rng, "square")
        _assert_same_cell(E, P, prefilter(E, P), accurate=False)


@pytest.mark.parametrize("seed", range(6))
def test_sigma_zero_keeps_voronoi_neighbours(seed):
    rng = np.random.default_rng(seed)
    N = int(rng.integers(8, 400))
    mu = rng.uniform(-1.0, 1.0, 2)
    E = Ellipsoid.point(mu)
    P = _team(N, E, rng, "square" if seed % 2 else "annulus")
    kept = prefilter(E, P)
    vor = Voronoi(np.vstack([P, mu]))
    ridges = vor.ridge_points[(vor.ridge_points == N).any(axis=1)]
    neighbours = np.unique(ridges[ridges != N])
    assert np.isin(neighbours, kept).all()
    _assert_same_cell(E, P, kept)


def _grazing(E, P, rng, delta):
    """A pursuer placed beyond a breakpoint ``q`` of the cell at distance ``(1 - delta) dist(q, E)``.

    With ``delta > 0`` it beats every other pursuer at ``q`` and owns a thin piece there, though it
    is nearly as far from ``mu`` as a pursuer owning anything can be (``|q - p| ~ dist(q, E)``).
    """
    S = SafeReachableSet(E, P)
    q, _ = S.boundary(4000)
    dq = E.distance(q)
    k = int(np.argmax(dq))  # the farthest boundary point: the most distant possible owner
    n = (q[k] - E.closest_point(q[k][None])[0]) / dq[k]
    t = np.array([-n[1], n[0]]) * rng.choice([-1.0, 1.0])
    w = np.cos(0.3) * n + np.sin(0.3) * t  # not along the normal: the bisector grazes the cell
    return np.vstack([P, q[k] + (1.0 - delta) * dq[k] * w])


@pytest.mark.parametrize("shape", ["round", "thin", "point", "segment"])
@pytest.mark.parametrize("delta", [1e-3, 1e-7])
def test_far_grazing_owner_is_kept(shape, delta, rng):
    E = Ellipsoid(rng.uniform(-1.0, 1.0, 2), SHAPES[shape])
    P = _grazing(E, _team(200, E, rng, "square"), rng, delta)
    full = SafeReachableSet(E, P)
    far = P.shape[0] - 1
    assert far in full.owners_present, "the construction must give the far pursuer a piece"
    kept = prefilter(E, P)
    assert far in kept
    _assert_same_cell(E, P, kept)


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("cut", [1e-6, -1e-6])
def test_bisector_grazing_a_vertex(seed, cut):
    """Sigma = 0: a pursuer whose bisector with ``mu`` passes within ``cut`` (relative) of the farthest
    vertex of the Voronoi cell (from scipy): it cuts a tiny corner (``cut > 0``, must be kept) or misses.

    It is as far from ``mu`` as an owner can be (twice the farthest vertex).
    """
    rng = np.random.default_rng(seed)
    mu = rng.uniform(-1.0, 1.0, 2)
    E = Ellipsoid.point(mu)
    P = _team(100, E, rng, "square")
    vor = Voronoi(np.vstack([P, mu]))
    v = vor.vertices[vor.regions[vor.point_region[-1]]]
    h = np.sqrt(((v - mu) ** 2).sum(axis=1))
    u = (v[np.argmax(h)] - mu) / h.max()
    P = np.vstack([P, mu + 2.0 * h.max() * (1.0 - cut) * u])
    full = SafeReachableSet(E, P)
    assert (P.shape[0] - 1 in full.owners_present) == (cut > 0)
    kept = prefilter(E, P)
    assert cut < 0 or P.shape[0] - 1 in kept
    _assert_same_cell(E, P, kept)


def test_outer_bound_contains_the_cell_of_the_subset(rng):
    """Step 1-2 of the proof by sampling: every sampled point of ``V_S`` is within ``R_k`` of ``mu``."""
    E = Ellipsoid([0.2, -0.1], [[0.5, 0.2], [0.2, 0.3]])
    for _ in range(5):
        S = _team(int(rng.integers(4, 12)), E, rng, "annulus")
        R = _sector_radii(S - E.center, float(np.sqrt(E.eig[0].max())))
        if not np.isfinite(R).all():
            continue
        X = E.center + rng.uniform(-1.5, 1.5, (40000, 2)) * R.max()
        dS = np.sqrt(((X[:, None, :] - S[None]) ** 2).sum(axis=2)).min(axis=1)
        inV = E.distance(X) <= dS
        Y = X[inV] - E.center
        sector = np.floor(np.mod(np.arctan2(Y[:, 1], Y[:, 0]), 2 * np.pi) / (2 * np.pi / R.size)).astype(int)
        assert inV.any()
        assert np.all(np.hypot(Y[:, 0], Y[:, 1]) <= R[np.minimum(sector, R.size - 1)])


@pytest.mark.parametrize(
    "P",
    [
        [[3.0, 0.0], [3.0, 1.0], [3.0, -1.0], [4.0, 2.0], [5.0, 0.5]],  # all on one side: unbounded
        [[2.0, 0.0], [-2.0, 0.0], [0.0, 2.0], [0.0, -2.0], [9.0, 9.0]],
        [[0.5, 0.0], [-0.5, 0.0], [0.0, 0.5], [0.0, -0.5], [0.1, 0.0]],  # inside the disk of radius rho
    ],
)
def test_small_and_degenerate_teams(P):
    E = Ellipsoid([0.0, 0.0], [[1.0, 0.0], [0.0, 0.01]])
    P = np.array(P)
    P = P[E.gauge(P) > 1.0]
    _assert_same_cell(E, P, prefilter(E, P))


def test_unbounded_team_keeps_everyone(rng):
    E = Ellipsoid.ball([0.0, 0.0], 0.5)
    P = np.column_stack([rng.uniform(2.0, 30.0, 300), rng.uniform(-30.0, 30.0, 300)])
    np.testing.assert_array_equal(prefilter(E, P), np.arange(300))


def test_bad_input_is_named():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    with pytest.raises(TypeError, match="Ellipsoid"):
        prefilter(np.eye(2), [[2.0, 0.0]])
    with pytest.raises(ValueError, match="2-D"):
        prefilter(Ellipsoid.ball([0.0, 0.0, 0.0], 1.0), [[2.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match=r"\(N, 2\)"):
        prefilter(E, [2.0, 0.0])
    with pytest.raises(ValueError, match="NaN"):
        prefilter(E, [[2.0, 0.0], [np.nan, 1.0]])
