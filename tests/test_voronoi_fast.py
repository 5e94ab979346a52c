"""The 2-D surround test without Qhull and the vectorised facets, against scipy's Voronoi diagram."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import ConvexHull, QhullError, Voronoi

from pursuit.voronoi import SURROUND_ATOL, _surrounded, _surrounded_2d, voronoi_facets


def _qhull_surrounded(A):
    """The reference: every hull plane of the unit directions strictly beyond 0 (Qhull)."""
    if A.shape[0] <= A.shape[1]:
        return False
    try:
        hull = ConvexHull(A / np.linalg.norm(A, axis=1)[:, None])
    except QhullError:
        return False
    return bool(np.all(hull.equations[:, -1] < -SURROUND_ATOL))


def test_surrounded_2d_agrees_with_qhull_including_near_half_planes():
    rng = np.random.default_rng(0)
    decided = 0
    for t in range(3000):
        N = int(rng.integers(1, 9))
        ang = rng.uniform(0, 2 * np.pi, N)
        if t % 3 == 0:  # all in a half-plane, its edge within 1e-4 .. 1e-9 rad of a straight angle
            ang = rng.uniform(0, np.pi, N)
            ang[0], ang[-1] = 0.0, np.pi + rng.choice([-1, 1]) * 10.0 ** rng.uniform(-9, -4)
        if t % 5 == 0 and N > 2:
            ang[1] = ang[0]  # a repeated direction
        A = np.column_stack([np.cos(ang), np.sin(ang)]) * rng.uniform(0.1, 100.0, (N, 1))
        fast = _surrounded_2d(A) if N > 2 else None
        decided += fast is not None
        assert _surrounded(A) == _qhull_surrounded(A)
        if fast is not None:
            assert fast == _qhull_surrounded(A)
    assert decided > 1500  # the fast verdict is the common case


def test_surrounded_2d_defers_at_a_straight_angle_and_non_finite():
    A = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]])  # widest gap exactly pi
    assert _surrounded_2d(A) is None and _surrounded(A) is False
    assert _surrounded_2d(np.array([[1.0, 0.0], [np.nan, 1.0], [-1.0, -1.0]])) is None


@pytest.mark.parametrize("seed", range(30))
def test_voronoi_facets_match_scipy_voronoi_ridges(seed):
    """Each facet of mu's cell is the ridge scipy's Voronoi diagram puts between mu and p_i."""
    rng = np.random.default_rng(seed)
    mu = rng.normal(size=2) * 5
    P = mu + rng.normal(size=(int(rng.integers(3, 9)), 2)) * 10
    bounded, measure, centroid = voronoi_facets(mu, P)
    vor = Voronoi(np.vstack([mu, P]))
    region = vor.regions[vor.point_region[0]]
    assert bounded == (-1 not in region and len(region) > 0)
    if not bounded:
        return
    expected_len, expected_mid = np.zeros(len(P)), np.tile(mu, (len(P), 1))
    for (a, b), verts in zip(vor.ridge_points, vor.ridge_vertices, strict=True):
        if 0 in (a, b):
            i = a + b - 1
            V = vor.vertices[verts]
            expected_len[i], expected_mid[i] = np.linalg.norm(V[1] - V[0]), V.mean(axis=0)
    scale = 1.0 + np.abs(P).max()
    np.testing.assert_allclose(measure, expected_len, rtol=1e-9, atol=1e-9 * scale)
    np.testing.assert_allclose(centroid, expected_mid, rtol=1e-9, atol=1e-9 * scale)
