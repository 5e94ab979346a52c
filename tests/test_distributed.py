"""The policy is distributed in fact: a pursuer's flux needs only its neighbours (issue 9, item 5).

``SafeReachableSet.neighbours(i)`` are the pursuers whose boundary pieces touch
pursuer ``i``'s.  Checked here:

- the neighbour sets against independent computations: for ``Sigma = 0`` the
  Delaunay triangulation of ``mu`` and the pursuers (scipy; facets ``i`` and
  ``j`` of the Voronoi cell of ``mu`` touch iff ``mu, p_i, p_j`` span a
  Delaunay simplex face); for ``Sigma > 0`` a dense sampling of the normal
  rays of ``E`` with the owner of each computed here from the ray formula
  ``kappa_j = |b - p_j|^2 / (2 n . (p_j - b))`` (``b`` on the boundary of
  ``E``, ``n`` its outward unit normal; the boundary point on that ray is
  ``b + n min_j kappa_j``);
- pursuer ``i``'s flux from the set of ``i`` and its neighbours only equals
  its flux from the full team, when that smaller set is bounded (the facade
  refuses unbounded sets; which subsets were bounded is counted so the test
  is not vacuous).  Tolerances: the cells' accuracy (2-D quadrature, seen
  <= 3e-7 relative; 3-D the mesh tolerance ``tol``).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, Delaunay

from pursuit import SafeReachableSet
from setmem import Ellipsoid

#: 2-D flux agreement, relative to |z_i| (the 2-D quadrature's accuracy)
RTOL_2D = 1e-6
#: 3-D flux agreement, in units of the mesh tolerance tol (relative volume accuracy)
TOL_3D = 1e-4
RTOL_3D = 3 * TOL_3D


def random_config(rng, d, n, sigma=True):
    """A random estimate and ``n`` pursuers around it, 3-12 units from its centre."""
    A = rng.normal(size=(d, d))
    shape = A @ A.T + 0.3 * np.eye(d) if sigma else np.zeros((d, d))
    mu = rng.normal(size=d)
    U = rng.normal(size=(n, d))
    U /= np.linalg.norm(U, axis=1)[:, None]
    return Ellipsoid(mu, shape), mu + U * rng.uniform(3.0, 12.0, size=(n, 1))


def ray_owners(E, P, u):
    """Owner of the boundary point on the normal ray through ``mu + L u`` (``u`` unit, (m, d)); -1 if none."""
    L = np.linalg.cholesky(np.asarray(E.shape))
    b = np.asarray(E.center) + u @ L.T
    n = np.linalg.solve(L.T, u.T).T  # Sigma^-1 (b - mu) = L^-T u
    n /= np.linalg.norm(n, axis=1)[:, None]
    D = P[None, :, :] - b[:, None, :]  # (m, N, d)
    den = 2.0 * np.einsum("mnd,md->mn", D, n)
    kappa = np.where(den > 0, np.einsum("mnd,mnd->mn", D, D) / np.where(den > 0, den, 1.0), np.inf)
    own = np.argmin(kappa, axis=1)
    return np.where(np.isfinite(kappa.min(axis=1)), own, -1)


def pairs_to_sets(pairs, n):
    out = [set() for _ in range(n)]
    for a, b in pairs:
        if a != b:
            out[a].add(int(b))
            out[b].add(int(a))
    return out


def sampled_neighbours(E, P):
    """Neighbour sets from owners of densely sampled normal rays (2-D: a circle, 3-D: a sphere mesh)."""
    d, n = E.dim, P.shape[0]
    if d == 2:
        t = np.linspace(0.0, 2 * np.pi, 100_000, endpoint=False)
        own = ray_owners(E, P, np.stack([np.cos(t), np.sin(t)], 1))
        pairs = zip(own, np.roll(own, -1), strict=True)
    else:
        k = np.arange(40_000) + 0.5  # a Fibonacci sphere, triangulated by its convex hull
        z = 1 - 2 * k / k.size
        phi = np.pi * (1 + 5**0.5) * k
        u = np.stack([np.sqrt(1 - z * z) * np.cos(phi), np.sqrt(1 - z * z) * np.sin(phi), z], 1)
        own = ray_owners(E, P, u)
        tri = ConvexHull(u).simplices
        pairs = [(own[a], own[b]) for s in tri for a, b in ((s[0], s[1]), (s[1], s[2]), (s[2], s[0]))]
    assert np.all(own >= 0), "the sampled cell is unbounded"
    return pairs_to_sets(pairs, n)


def delaunay_neighbours(mu, P):
    """For Sigma = 0: j touches i iff (mu, p_i, p_j) is a face of a Delaunay simplex."""
    X = np.vstack([mu, P])
    pairs = []
    for s in Delaunay(X).simplices:
        if 0 in s:
            rest = [int(v) - 1 for v in s if v != 0]
            pairs += [(a, b) for a in rest for b in rest if a < b]
    return pairs_to_sets(pairs, P.shape[0])


def bounded_configs(rng, d, n, count, sigma=True):
    out = []
    while len(out) < count:
        E, P = random_config(rng, d, n, sigma)
        S = SafeReachableSet(E, P, **({"tol": TOL_3D} if d == 3 else {}))
        if S.bounded:
            out.append((E, P, S))
    return out


@pytest.mark.parametrize("d", [2, 3])
def test_neighbours_of_a_point_estimate_are_the_delaunay_ones(d):
    rng = np.random.default_rng(100 + d)
    for E, P, S in bounded_configs(rng, d, 6 if d == 2 else 7, 15 if d == 2 else 3, sigma=False):
        expected = delaunay_neighbours(np.asarray(E.center), P)
        for i in range(P.shape[0]):
            assert set(S.neighbours(i).tolist()) == expected[i], (i, P)


@pytest.mark.parametrize("d", [2, pytest.param(3, marks=pytest.mark.slow)])
def test_neighbours_match_a_dense_sampling_of_the_normal_rays(d):
    rng = np.random.default_rng(200 + d)
    for E, P, S in bounded_configs(rng, d, 6, 8 if d == 2 else 2):
        expected = sampled_neighbours(E, P)
        for i in range(P.shape[0]):
            got = S.neighbours(i)
            assert np.all(np.diff(got) > 0)
            assert set(got.tolist()) == expected[i], (i, got, expected[i])


def check_local_flux(configs, d, rtol):
    """Each pursuer's flux from it and its neighbours only, where that set is bounded; counts compared."""
    compared = 0
    for E, P, S in configs:
        for i in S.owners_present:
            team = np.concatenate([[i], S.neighbours(int(i))]).astype(int)
            local = SafeReachableSet(E, P[team], **({"tol": TOL_3D} if d == 3 else {}))
            if not local.bounded:
                continue
            z_full, z_local = S.flux_pursuer(int(i)), local.flux_pursuer(0)
            assert np.linalg.norm(z_local - z_full) <= rtol * np.linalg.norm(z_full), (i, z_full, z_local)
            compared += 1
    return compared


@pytest.mark.parametrize("n", [4, 5])
def test_flux_from_the_neighbours_only_equals_the_full_teams_2d(n):
    rng = np.random.default_rng(300 + n)
    assert check_local_flux(bounded_configs(rng, 2, n, 40), 2, RTOL_2D) >= 15


def test_flux_from_the_neighbours_only_equals_the_full_teams_3d():
    rng = np.random.default_rng(401)
    assert check_local_flux(bounded_configs(rng, 3, 6, 2), 3, RTOL_3D) >= 2


@pytest.mark.slow
def test_flux_from_the_neighbours_only_equals_the_full_teams_3d_many():
    rng = np.random.default_rng(402)
    assert check_local_flux(bounded_configs(rng, 3, 7, 8), 3, RTOL_3D) >= 8


def test_neighbours_bad_index_and_unbounded():
    E = Ellipsoid.ball([0.0, 0.0], 0.5)
    S = SafeReachableSet(E, [[2.0, 0.0], [-1.0, 2.0], [-1.0, -2.0]])
    assert S.neighbours(-1).tolist() == [0, 1]
    with pytest.raises(ValueError, match="pursuer index"):
        S.neighbours(3)
    from pursuit.errors import UnboundedCellError

    with pytest.raises(UnboundedCellError):
        SafeReachableSet(E, [[2.0, 0.0]]).neighbours(0)


def test_a_pursuer_inside_the_estimate_has_no_neighbours():
    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    S = SafeReachableSet(E, [[3.0, 0.0], [-2.0, 3.0], [-2.0, -3.0], [0.2, 0.0]])
    assert S.neighbours(3).size == 0
    assert 3 not in S.neighbours(0)
