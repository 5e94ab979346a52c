"""Tests of the evader strategies (pursuit.evaders) against brute force and exact Voronoi cells.

The exact Voronoi cell of the evader among the pursuers is computed here with
scipy (HalfspaceIntersection + ConvexHull), independently of pursuit's cells.
"""

import numpy as np
import pytest
from scipy.spatial import ConvexHull, HalfspaceIntersection

from pursuit.evaders import EVADERS, fibonacci_sphere, largest_gap_direction, make_evader
from pursuit.protocols import Evader

#: |v| <= speed, relative round-off
SPEED_RTOL = 1e-12
#: 2-D brute-force angle grid and the allowed loss of the min-angle objective (radians)
N_ANGLES = 50_000
GAP_ATOL_2D = 1e-9  # the bisector is exact: no grid point may beat it
#: 3-D: random sphere sample and its allowed loss (radians): Fibonacci 4000 + local refinement
N_SPHERE = 200_000
GAP_ATOL_3D = 5e-3
#: step of the area comparisons, and its second-order allowance (in units of step^2 * area)
AREA_STEP = 1e-3
AREA_DT2_FACTOR = 10.0
#: alignment of the area_max direction with the finite-difference gradient of the exact area
GRAD_COS_MIN = 0.999


def voronoi_area(e, P):
    """Area (2-D) / volume (3-D) of the exact Voronoi cell of ``e`` among ``P`` (bounded case)."""
    A = P - e
    b = -(np.sum(P * P, axis=1) - e @ e) / 2.0  # (p - e).x <= (|p|^2 - |e|^2)/2
    hs = HalfspaceIntersection(np.column_stack([A, b]), e)
    return ConvexHull(hs.intersections).volume


def surrounded(rng, d, n):
    """Evader near the origin with pursuers all around it (a bounded Voronoi cell)."""
    e = rng.normal(size=d)
    if d == 2:
        ang = 2 * np.pi * np.arange(n) / n + rng.uniform(-0.4, 0.4, n) + rng.uniform(0, 2 * np.pi)
        U = np.column_stack([np.cos(ang), np.sin(ang)])
    else:
        U = np.vstack([np.eye(3), -np.eye(3)])[:n] + 0.3 * rng.normal(size=(n, 3))
        U /= np.linalg.norm(U, axis=1, keepdims=True)
    return e, e + U * rng.uniform(5.0, 15.0, (n, 1))


def min_angle(u, e, P):
    D = (P - e) / np.linalg.norm(P - e, axis=1, keepdims=True)
    U = np.atleast_2d(u) / np.linalg.norm(np.atleast_2d(u), axis=1, keepdims=True)
    return np.min(np.arccos(np.clip(U @ D.T, -1, 1)), axis=1)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("name", sorted(EVADERS))
def test_speed_bound(name, d):
    rng = np.random.default_rng(d)
    speed = 0.7
    for _ in range(10):
        e, P = surrounded(rng, d, 4 if d == 2 else 6)
        ev = make_evader(name, speed)
        assert isinstance(ev, Evader) and ev.name == name and ev.speed == speed
        v = ev(e, P, rng)
        assert v.shape == (d,)
        assert np.all(np.isfinite(v))
        n = np.linalg.norm(v)
        assert n <= speed * (1 + SPEED_RTOL)
        if name != "stationary":  # all others run at full speed
            np.testing.assert_allclose(n, speed, rtol=SPEED_RTOL)


def test_largest_gap_2d_brute_force():
    rng = np.random.default_rng(5)
    th = np.linspace(0, 2 * np.pi, N_ANGLES, endpoint=False)
    grid = np.column_stack([np.cos(th), np.sin(th)])
    for _ in range(25):
        e = rng.normal(size=2)
        P = e + rng.normal(size=(rng.integers(2, 7), 2)) * 10
        u = largest_gap_direction(e, P)
        np.testing.assert_allclose(np.linalg.norm(u), 1.0, rtol=1e-12)
        obj = min_angle(grid, e, P)
        best = obj.max()
        assert min_angle(u, e, P)[0] >= best - GAP_ATOL_2D
        # and it is near the grid's maximiser when that is unique (no two equal gaps)
        near_best = obj > best - 1e-3
        if np.ptp(th[near_best]) < 0.1:
            assert np.arccos(np.clip(grid[np.argmax(obj)] @ u, -1, 1)) <= 2 * np.pi / N_ANGLES


def test_largest_gap_3d_brute_force():
    rng = np.random.default_rng(6)
    S = rng.normal(size=(N_SPHERE, 3))
    S /= np.linalg.norm(S, axis=1, keepdims=True)
    for _ in range(6):
        e = rng.normal(size=3)
        P = e + rng.normal(size=(6, 3)) * 10
        u = largest_gap_direction(e, P)
        np.testing.assert_allclose(np.linalg.norm(u), 1.0, rtol=1e-12)
        assert min_angle(u, e, P)[0] >= min_angle(S, e, P).max() - GAP_ATOL_3D


@pytest.mark.parametrize("d", [2, 3])
def test_area_max_beats_random_directions(d):
    """The area_max step grows the exact Voronoi cell more than any random direction (to O(h^2))."""
    rng = np.random.default_rng(100 + d)
    ev = make_evader("area_max", 1.0)
    for _ in range(4 if d == 2 else 2):
        e, P = surrounded(rng, d, 4 if d == 2 else 6)
        A0 = voronoi_area(e, P)
        v = ev(e, P, rng)
        gain = voronoi_area(e + AREA_STEP * v, P) - A0
        R = rng.normal(size=(60, d))
        R /= np.linalg.norm(R, axis=1, keepdims=True)
        gains = np.array([voronoi_area(e + AREA_STEP * r, P) - A0 for r in R])
        allowance = AREA_DT2_FACTOR * AREA_STEP**2 * A0
        assert gain > 0
        assert gain >= gains.max() - allowance
        assert gain > np.median(gains) + 0.1 * (gains.max() - np.median(gains))
        # the direction is the (finite-difference) gradient of the exact cell area
        h = 1e-5
        g = np.array(
            [(voronoi_area(e + h * ek, P) - voronoi_area(e - h * ek, P)) / (2 * h) for ek in np.eye(d)]
        )
        assert g @ v / np.linalg.norm(g) >= GRAD_COS_MIN


def test_area_max_unbounded_runs_through_the_gap():
    # all pursuers on one side: the cell is unbounded, the evader flees through the gap (away from them)
    rng = np.random.default_rng(0)
    e = np.zeros(2)
    P = np.array([[10.0, 3.0], [10.0, -3.0], [8.0, 0.0]])
    v = make_evader("area_max", 2.0)(e, P, rng)
    np.testing.assert_allclose(np.linalg.norm(v), 2.0, rtol=SPEED_RTOL)
    assert v[0] < -1.9  # heading to -x, through the widest gap
    np.testing.assert_allclose(v / 2.0, largest_gap_direction(e, P), atol=1e-12)


def test_stationary_and_straight_line():
    rng = np.random.default_rng(1)
    e = np.array([1.0, 2.0])
    P = np.array([[10.0, 2.0], [1.0, 12.0], [-8.0, 2.0], [1.0, -9.0]])
    assert np.array_equal(make_evader("stationary", 3.0)(e, P, rng), np.zeros(2))
    ev = make_evader("straight_line", 1.5)
    v1 = ev(e, P, rng)
    away = e - P.mean(axis=0)
    np.testing.assert_allclose(v1, 1.5 * away / np.linalg.norm(away), rtol=1e-12)
    # the heading is kept even when the pursuers move
    v2 = ev(e + v1, P + np.array([5.0, -3.0]), rng)
    np.testing.assert_array_equal(v1, v2)
    # a fresh strategy has no memory of the old heading
    v3 = make_evader("straight_line", 1.5)(e, P + np.array([0.0, 20.0]), rng)
    assert not np.allclose(v3, v1)


def test_random_walk_is_seeded_and_isotropic():
    e = np.zeros(2)
    P = np.array([[10.0, 0.0], [0.0, 10.0], [-10.0, 0.0], [0.0, -10.0]])
    ev = make_evader("random_walk", 1.0)
    a = [ev(e, P, np.random.default_rng(9)) for _ in range(3)]
    assert all(np.array_equal(a[0], x) for x in a)
    rng = np.random.default_rng(9)
    V = np.array([ev(e, P, rng) for _ in range(2000)])
    assert np.linalg.norm(V.mean(axis=0)) < 0.06  # mean resultant ~ 1/sqrt(2000)
    assert len(np.unique(V.round(6), axis=0)) > 1990


def test_make_evader_errors():
    with pytest.raises(ValueError):
        make_evader("teleport")
    with pytest.raises(ValueError):
        make_evader("largest_gap", speed=-1.0)
    with pytest.raises(ValueError):
        make_evader("largest_gap", speed=float("nan"))


def _original_largest_gap_3d(e, P):
    """The original implementation: sphere built inline, refinement from a fresh default_rng(0) per step."""
    n = 4000
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = np.pi * (1.0 + 5.0**0.5) * k
    S = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
    D = (P - e) / np.linalg.norm(P - e, axis=1, keepdims=True)
    u = S[int(np.argmin(np.max(S @ D.T, axis=1)))]
    for step in (0.02, 0.005, 0.001):
        cand = u + step * np.random.default_rng(0).standard_normal((64, 3))
        cand = np.vstack([u, cand / np.linalg.norm(cand, axis=1, keepdims=True)])
        u = cand[int(np.argmin(np.max(cand @ D.T, axis=1)))]
    return u


def test_largest_gap_3d_is_deterministic_and_unchanged():
    """The cached sphere and the fixed refinement pattern give the original numbers bit for bit."""
    rng = np.random.default_rng(8)
    for _ in range(5):
        e = rng.normal(size=3)
        P = e + rng.normal(size=(6, 3)) * 10
        np.testing.assert_array_equal(largest_gap_direction(e, P), _original_largest_gap_3d(e, P))
    # the global numpy state is not touched
    state = np.random.get_state()[1].copy()  # noqa: NPY002 - the legacy global state is what is checked
    largest_gap_direction(e, P)
    np.testing.assert_array_equal(np.random.get_state()[1], state)  # noqa: NPY002


def test_sphere_is_cached_read_only_and_not_built_at_import():
    import subprocess
    import sys

    code = "import pursuit.evaders as ev; print(ev.fibonacci_sphere.cache_info().currsize)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "0"
    S = fibonacci_sphere(4000)
    assert S is fibonacci_sphere(4000)
    assert not S.flags.writeable
    with pytest.raises(ValueError):
        S[0, 0] = 1.0
    np.testing.assert_allclose(np.linalg.norm(S, axis=1), 1.0, rtol=1e-12)


def test_registry_is_read_only():
    with pytest.raises(TypeError):
        EVADERS["teleport"] = EVADERS["stationary"]
