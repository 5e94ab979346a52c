"""The API of :mod:`pursuit.arena`: constructors, validation, geometry, velocity constraints, parsing.

References are computed here: polygon areas by the shoelace formula of
hand-written vertices, containment by explicit inequalities, the velocity
constraints by stepping sampled velocities and checking the end point.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from pursuit.arena import Arena, as_arena


def shoelace(V):
    return 0.5 * float(np.sum(V[:, 0] * np.roll(V[:, 1], -1) - np.roll(V[:, 0], -1) * V[:, 1]))


def same_points(A, B, tol=1e-9):
    A, B = np.asarray(A), np.asarray(B)
    return A.shape == B.shape and all(np.min(np.linalg.norm(B - a, axis=1)) <= tol for a in A)


def test_square_box_and_cube():
    S = Arena.square(4.0)
    assert S.dim == 2 and S.normals.shape == (4, 2)
    assert same_points(S.vertices, [[2, 2], [-2, 2], [-2, -2], [2, -2]])
    assert shoelace(S.vertices) == pytest.approx(16.0)  # counter-clockwise: positive
    B = Arena.box([0.0, -1.0], [3.0, 2.0])
    assert same_points(B.vertices, [[0, -1], [3, -1], [3, 2], [0, 2]])
    C = Arena.square(2.0, dim=3, center=[1.0, 0.0, 0.0])
    assert C.dim == 3 and C.vertices.shape == (8, 3)
    assert same_points(C.vertices, [[1 + x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])


def test_from_vertices_ignores_interior_points_and_normalises():
    V = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0], [2.0, 1.0]])
    A = Arena.from_vertices(V)
    assert same_points(A.vertices, V[:4])
    assert np.allclose(np.linalg.norm(A.normals, axis=1), 1.0)
    assert shoelace(A.vertices) == pytest.approx(12.0)
    # half-spaces with unnormalised rows mean the same region, with h - G x the distance
    B = Arena(np.array([[2.0, 0.0], [0.0, 3.0], [-1.0, 0.0], [0.0, -5.0]]), np.array([2.0, 3.0, 1.0, 5.0]))
    assert np.allclose(B.distances([0.0, 0.0]), [1.0, 1.0, 1.0, 1.0])


def test_distances_and_contains():
    A = Arena.from_vertices([[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]])
    X = np.array([[1.0, 1.0], [3.0, 3.0], [-0.1, 1.0], [2.0, 2.0]])
    inside = (X[:, 0] >= 0) & (X[:, 1] >= 0) & (X[:, 0] + X[:, 1] <= 4)
    assert np.array_equal(A.contains(X), inside)
    assert A.contains([2.0, 2.0]) is True and A.contains([2.0, 2.0 + 1e-6]) is False
    assert A.contains([2.0, 2.0 + 1e-6], tol=1e-5) is True
    d = A.distances(X[0])
    assert d.shape == (3,) and np.isclose(d.min(), 1.0)  # distance to the nearest wall
    assert A.distances(X).shape == (4, 3)


@pytest.mark.parametrize("dim", [2, 3])
def test_velocity_constraints_keep_a_point_inside(dim):
    rng = np.random.default_rng(dim)
    A = Arena.square(2.0, dim=dim)
    dt = 0.5
    for p in [np.zeros(dim), np.full(dim, 0.999), np.r_[1.0, np.zeros(dim - 1)]]:
        G, b = A.velocity_constraints(p, dt)
        U = rng.uniform(-3, 3, (4000, dim))
        ok = (U @ G.T <= b + 1e-12).all(axis=1)
        assert ok.any() and (~ok).any()
        assert A.contains(p + dt * U[ok], tol=1e-12).all()  # allowed: stays inside
        assert not A.contains(p + dt * U[~ok], tol=1e-12).any()  # forbidden: leaves (exactly the set)


def test_velocity_constraints_on_a_wall_allow_only_moving_along_or_away():
    A = Arena.square(2.0)
    G, b = A.velocity_constraints([1.0 + 1e-15, 0.0], 1.0)  # just outside by rounding
    assert b.min() == 0.0
    assert (G @ [-1.0, 0.0] <= b).all() and (G @ [0.0, 0.5] <= b).all() and not (G @ [0.1, 0.0] <= b).all()


@pytest.mark.parametrize(
    ("normals", "offsets", "match"),
    [
        ([[1.0, 0.0], [-1.0, 0.0]], [1.0, 1.0], "unbounded"),
        ([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], [1.0, -2.0, 1.0, 1.0], "empty or flat"),
        ([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], [1.0, -1.0, 1.0, 1.0], "empty or flat"),
        ([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]], [1.0, 1.0, 1.0], "zero"),
        ([[1.0, np.nan], [-1.0, 0.0], [0.0, 1.0]], [1.0, 1.0, 1.0], "finite"),
        ([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]], [1.0, np.inf, 1.0], "finite"),
        ([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]], [1.0, 1.0], "3 normals but 2 offsets"),
        ([1.0, 0.0], [1.0], "2-D array"),
        ([[1.0], [-1.0]], [1.0, 1.0], "2-D or 3-D"),
        ([[1.0, 0, 0, 0], [-1.0, 0, 0, 0]], [1.0, 1.0], "2-D or 3-D"),
    ],
)
def test_invalid_arenas_are_named(normals, offsets, match):
    with pytest.raises(ValueError, match=match):
        Arena(np.array(normals), np.array(offsets))


def test_invalid_constructor_arguments():
    with pytest.raises(ValueError, match="flat"):
        Arena.from_vertices([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]])
    with pytest.raises(ValueError, match="at least d \\+ 1"):
        Arena.from_vertices([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(ValueError, match="lower < upper"):
        Arena.box([0.0, 0.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="lower < upper"):
        Arena.box([0.0, 0.0], [1.0, 1.0, 1.0])
    for side in (0.0, -1.0, np.nan, np.inf, "5", True):
        with pytest.raises(ValueError, match="side"):
            Arena.square(side)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="dim"):
        Arena.square(2.0, dim=True)  # type: ignore[arg-type]


def test_square_takes_numpy_numbers():
    # the walls of a square of side s are at s/2 from its centre, whatever the number type
    for side in (np.float32(3.0), np.int64(3), np.float64(3.0), 3):
        A = Arena.square(side)
        assert np.allclose(A.offsets, 1.5)
        assert A.contains([1.49, -1.49]) and not A.contains([1.51, 0.0])


def test_to_dict_round_trips():
    A = Arena.from_vertices([[-1.0, -1.0], [3.0, -1.0], [1.0, 2.0]])
    B = Arena(**json.loads(json.dumps(A.to_dict())))
    assert np.allclose(A.normals, B.normals) and np.allclose(A.offsets, B.offsets)
    assert repr(A) == "Arena(dim=2, walls=3)"


def test_as_arena_parsing(tmp_path):
    assert as_arena(None) is None and as_arena("plane") is None and as_arena("none") is None
    A = Arena.square(3.0)
    assert as_arena(A) is A
    S = as_arena("square:200")
    assert S is not None and shoelace(S.vertices) == pytest.approx(40000.0)
    C = as_arena("box:2", dim=3)
    assert C is not None and C.dim == 3
    f = tmp_path / "tri.json"
    f.write_text(json.dumps([[0, 0], [4, 0], [0, 3]]))
    T = as_arena(str(f))
    assert T is not None and shoelace(T.vertices) == pytest.approx(6.0)
    g = tmp_path / "v.json"
    g.write_text(json.dumps({"vertices": [[0, 0], [4, 0], [0, 3]]}))
    assert shoelace(as_arena(str(g)).vertices) == pytest.approx(6.0)  # type: ignore[union-attr]
    h = tmp_path / "h.json"
    h.write_text(json.dumps(Arena.square(2.0).to_dict()))
    assert shoelace(as_arena(str(h)).vertices) == pytest.approx(4.0)  # type: ignore[union-attr]
    with pytest.raises(ValueError, match="not a number"):
        as_arena("square:abc")
    with pytest.raises(ValueError, match="neither"):
        as_arena("circle:3")
    with pytest.raises(TypeError, match="spec string"):
        as_arena(5)  # type: ignore[arg-type]
