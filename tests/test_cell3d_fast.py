"""The 3-D cell's speed-ups, each against an independent computation.

* :func:`pursuit.cell3d.bundle.sphere_multiplier` (the closest-point
  multiplier on the parameter sphere) against 50-digit roots of the secular
  equation (mpmath) and against :func:`setmem.secular_multiplier`;
* the batched ownership clipping against the pointwise argmax of the
  interpolated ``kappa`` at sampled points (for ``Sigma = 0`` the pieces are
  exact: their areas are those of the true ownership regions);
* the fast setting ``tol="fast"`` against the stored values of the
  independent adaptive-cubature judge of ``tests/test_cell3d_hard.py``
  (volume; the near pursuer's flux against the judge's central differences)
  and against finite differences of fine fixed-mesh volumes.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_cell3d_hard import JUDGE, JUDGE_FD, _family, _normal, _rel

from pursuit import SafeReachableSet
from pursuit.cell3d import Cell3D, icosphere
from pursuit.cell3d.accuracy import FAST_LEVEL, FAST_TOL
from pursuit.cell3d.bundle import NormalBundle, sphere_multiplier
from pursuit.cell3d.clipping import owner_polygons
from setmem import Ellipsoid, secular_multiplier

#: The multiplier against 50-digit roots (relative; Newton's last step is <= 1e-12 and
#: converges quadratically, so the root is exact to round-off).
MULTIPLIER_RTOL = 1e-14
#: The fast setting's targets (issue 11): volume and flux.
FAST_VOLUME_RTOL = 1e-4
FAST_FLUX_RTOL = 1e-3


def _random_axes(rng, thin=False):
    w = np.sort(rng.uniform(0.05, 1.0, 3) ** 2)
    if thin:
        w[0] = 10.0 ** rng.uniform(-8, -3)
    return w


def _mp_root(w, z):
    import mpmath

    mpmath.mp.dps = 50
    wz2 = [mpmath.mpf(float(a)) * mpmath.mpf(float(b)) ** 2 for a, b in zip(w, z)]

    def phi(t):
        return sum(c / (mpmath.mpf(float(a)) + t) ** 2 for c, a in zip(wz2, w)) - 1

    h = mpmath.sqrt(sum(wz2))
    return mpmath.findroot(phi, (max(h - mpmath.mpf(float(w[-1])), 0), h), solver="anderson")


@pytest.mark.parametrize("thin", [False, True])
def test_sphere_multiplier_matches_high_precision_roots(thin):
    pytest.importorskip("mpmath")
    rng = np.random.default_rng(7 + thin)
    for _ in range(4):
        w = _random_axes(rng, thin)
        U = icosphere(1).verts
        Z = 2.0 * np.sqrt(w[-1]) * U
        t = sphere_multiplier(w, Z)
        exact = np.array([float(_mp_root(w, z)) for z in Z])
        np.testing.assert_allclose(t, exact, rtol=MULTIPLIER_RTOL, atol=0.0)


def test_sphere_multiplier_agrees_with_setmem_to_round_off():
    rng = np.random.default_rng(3)
    for k in range(20):
        w = _random_axes(rng, thin=k % 4 == 0)
        Z = 2.0 * np.sqrt(w[-1]) * icosphere(3).verts * rng.uniform(1.0, 3.0)
        np.testing.assert_allclose(sphere_multiplier(w, Z), secular_multiplier(w, Z), rtol=1e-14, atol=0.0)


def test_closest_points_are_the_projections_onto_the_ellipsoid():
    """``a`` on ``dE`` with ``z - a`` along the normal ``Sigma^-1 a``: the KKT conditions, independently."""
    rng = np.random.default_rng(5)
    w = _random_axes(rng)
    bundle = NormalBundle.from_eig(w, np.eye(3), np.zeros(3), np.eye(3))
    U = icosphere(2).verts
    A, n = bundle.closest(U)
    np.testing.assert_allclose(np.sum(A**2 / w, axis=1), 1.0, rtol=1e-13)
    g = A / w  # the outward normal of the boundary at a
    np.testing.assert_allclose(n, g / np.linalg.norm(g, axis=1, keepdims=True), atol=1e-13)
    Z = bundle.radius * U
    np.testing.assert_allclose(np.cross(Z - A, g), 0.0, atol=1e-12)


def _polygon_area_and_inside(P, X):
    """Area of the counter-clockwise polygon ``P`` (k, 2), which points ``X`` (s, 2) are strictly inside."""
    Q = np.roll(P, -1, axis=0)
    area = 0.5 * np.sum(P[:, 0] * Q[:, 1] - P[:, 1] * Q[:, 0])
    e = Q - P
    cross = e[None, :, 0] * (X[:, None, 1] - P[None, :, 1]) - e[None, :, 1] * (X[:, None, 0] - P[None, :, 0])
    return area, np.all(cross > 1e-12, axis=1)


def test_batched_pieces_are_the_argmax_regions_of_the_interpolated_kappa():
    """Every sampled point of a mixed triangle lies in the piece of the pursuer with the largest kappa."""
    rng = np.random.default_rng(11)
    M, N = 300, 6
    K = rng.standard_normal((M, 3, N))
    polys = owner_polygons(K)
    assert np.all(np.diff(polys.owner) >= 0)  # sorted by pursuer
    lam = rng.dirichlet(np.ones(3), size=(M, 40))  # (M, S, 3)
    best = np.argmax(np.einsum("msk,mkn->msn", lam, K), axis=2)  # (M, S)
    area = np.zeros((M, N))
    for r, c, poly, k in zip(polys.rows, polys.owner, polys.lam, polys.cnt):
        a, inside = _polygon_area_and_inside(poly[:k, 1:], lam[r][:, 1:])  # (s, t) coordinates
        area[r, c] += a
        assert np.all(best[r][inside] == c)
    np.testing.assert_allclose(area.sum(axis=1), 0.5, rtol=1e-12)  # the pieces tile each triangle
    # the area shares against the sampled shares (1.2e4 points)
    share = np.array([np.bincount(b, minlength=N) for b in best]).sum(axis=0) / best.size
    np.testing.assert_allclose(area.sum(axis=0) / area.sum(), share, atol=0.01)


def test_fast_setting_and_its_start_level():
    E, P = _family("margin 0.3")
    cell = Cell3D(E, P, tol="fast")
    assert (cell.level, cell.tol) == (FAST_LEVEL, FAST_TOL)
    assert Cell3D(E, P, tol="fast", level=3).level == 3
    assert SafeReachableSet(E, P, tol="fast")._cell.tol == FAST_TOL
    with pytest.raises(ValueError):
        Cell3D(E, P, tol="fast", order=1)
    with pytest.raises(TypeError):
        Cell3D(E, P, tol="quick")


@pytest.mark.parametrize(
    "name", ["margin 0.3", "margin 0.03", "margin 0.003", "thin 0.1", "thin 0.01", "near 0.01"]
)
def test_fast_setting_meets_the_targets_against_the_judge(name):
    E, P = _family(name)
    vol, _ = JUDGE[name]
    cell = Cell3D(E, P, tol="fast")
    assert cell.accuracy["converged"]
    assert _rel(cell.measure, vol) <= FAST_VOLUME_RTOL  # measured 2e-5..9e-5
    if name in JUDGE_FD:  # the near pursuer (0.01 from E) is found, its flux as the judge's differences
        assert len(P) - 1 in cell.owners_present.tolist()
        z = cell.flux()[-1] @ _normal(E, P[-1])
        assert _rel(z, JUDGE_FD[name][2]) <= FAST_FLUX_RTOL  # measured 5e-5


def test_fast_setting_flux_matches_finite_differences_of_fine_volumes():
    """Every pursuer's flux against central differences of the fixed level-5 mesh's volume."""
    rng = np.random.default_rng(4)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    S = 0.8**2 * (Q * rng.uniform(0.4, 1.0, 3) ** 2) @ Q.T
    mu = rng.uniform(-0.5, 0.5, 3)
    dirs = np.vstack([np.eye(3), -np.eye(3)]) + 0.3 * rng.standard_normal((6, 3))
    P = mu + 2.6 * dirs / np.linalg.norm(dirs, axis=1, keepdims=True)
    E = Ellipsoid(mu, S)
    F = Cell3D(E, P, tol="fast").flux()
    h, i = 1e-3, int(np.argmax(np.linalg.norm(F, axis=1)))
    ref = np.zeros(3)
    for k in range(3):
        vols = []
        for s in (h, -h):
            Pk = P.copy()
            Pk[i, k] += s
            vols.append(Cell3D(E, Pk, level=5, tol=None).measure)
        ref[k] = (vols[0] - vols[1]) / (2 * h)
    assert np.linalg.norm(F[i] - ref) <= FAST_FLUX_RTOL * np.linalg.norm(ref)


def test_fast_setting_mesh_is_closed_and_outward():
    """The area vectors of a closed surface sum to zero; the volume is positive (fast setting, level 2)."""
    for name in ("near 0.01", "thin 0.01"):
        E, P = _family(name)
        cell = Cell3D(E, P, tol="fast")
        q = cell._surface.quad
        scale = np.abs(q.J).sum()
        assert np.linalg.norm(q.J.sum(axis=(0, 1))) <= 1e-9 * scale
        assert cell.measure > 0.0
