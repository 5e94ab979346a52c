"""Bounded convex arenas: the region the evader and the pursuers live in.

An arena is the bounded convex polytope

.. math::  \\mathcal{A} = \\{x \\in \\mathbb{R}^d \\mid G x \\le h\\},
           \\qquad G \\in \\mathbb{R}^{m \\times d},\\; |G_k| = 1,

given by half-spaces (rows of ``G`` normalised to unit length, so that
``h - G x`` is the distance of ``x`` to each wall) or by the vertices of its
convex hull.  In an arena the uncertainty-aware cell is ``V_E ∩ A``: always
bounded; its walls do not move, so they carry no flux.  An agent at ``p``
that moves with velocity ``u`` for ``dt`` stays inside when
``G u <= (h - G p) / dt`` (:meth:`Arena.velocity_constraints`), the
half-planes the per-pursuer SOCP steps take.

The unbounded plane (no arena, ``None``) is the paper's setting.
"""

from __future__ import annotations

import json
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

__all__ = ["Arena", "as_arena"]


def _finite(a: Any, name: str, ndim: int) -> np.ndarray:
    x = np.array(a, dtype=float)
    if x.ndim != ndim:
        raise ValueError(f"{name} must be a {ndim}-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be finite (no NaN or inf)")
    return x


@dataclass(frozen=True, eq=False)
class Arena:
    """A bounded convex polytope ``{x | normals @ x <= offsets}`` in 2-D or 3-D.

    Parameters
    ----------
    normals : array_like, shape (m, d)
        Outward wall normals (normalised to unit length here).
    offsets : array_like, shape (m,)
        Wall offsets: ``offsets[k] - normals[k] @ x`` is the distance of
        ``x`` to wall ``k`` (after normalisation).

    Raises
    ------
    ValueError
        If the shapes disagree, an entry is not finite, a normal is zero,
        ``d`` is not 2 or 3, or the region is empty, flat or unbounded.
    """

    normals: np.ndarray
    offsets: np.ndarray

    def __post_init__(self) -> None:
        G = _finite(self.normals, "normals", 2)
        h = _finite(self.offsets, "offsets", 1)
        if G.shape[0] != h.shape[0]:
            raise ValueError(f"{G.shape[0]} normals but {h.shape[0]} offsets")
        if G.shape[1] not in (2, 3):
            raise ValueError(f"an arena is 2-D or 3-D, got dimension {G.shape[1]}")
        norms = np.linalg.norm(G, axis=1)
        if np.any(norms == 0.0):
            raise ValueError("a wall normal is zero")
        G, h = G / norms[:, None], h / norms
        G.flags.writeable = h.flags.writeable = False
        object.__setattr__(self, "normals", G)
        object.__setattr__(self, "offsets", h)
        _check_bounded(G, h)

    @classmethod
    def box(cls, lower: Any, upper: Any) -> Arena:
        """The axis-aligned box ``lower <= x <= upper`` (shapes (d,))."""
        lo, hi = _finite(lower, "lower", 1), _finite(upper, "upper", 1)
        if lo.shape != hi.shape or not np.all(lo < hi):
            raise ValueError(f"a box needs lower < upper of equal shapes, got {lo} and {hi}")
        eye = np.eye(lo.shape[0])
        return cls(np.vstack([eye, -eye]), np.concatenate([hi, -lo]))

    @classmethod
    def square(cls, side: float, dim: int = 2, center: Any = None) -> Arena:
        """The square (``dim`` 2) or cube (``dim`` 3) of edge ``side`` centred at ``center`` (default 0)."""
        # numbers.Real admits numpy floats; a bool is an int to Python but never a side
        if (
            isinstance(side, bool)
            or not isinstance(side, numbers.Real)
            or not (np.isfinite(side) and side > 0)
        ):
            raise ValueError(f"the side of a square arena must be a finite number > 0, got {side!r}")
        side = float(side)
        if isinstance(dim, bool) or dim not in (2, 3):
            raise ValueError(f"an arena is 2-D or 3-D, got dim={dim!r}")
        c = np.zeros(dim) if center is None else _finite(center, "center", 1)
        if c.shape != (dim,):
            raise ValueError(f"the centre of a {dim}-D square arena must have shape ({dim},), got {c.shape}")
        return cls.box(c - side / 2.0, c + side / 2.0)

    @classmethod
    def from_vertices(cls, vertices: Any) -> Arena:
        """The convex hull of ``vertices`` (shape (k, d), ``k >= d + 1``, full-dimensional)."""
        V = _finite(vertices, "vertices", 2)
        if V.shape[1] not in (2, 3) or V.shape[0] < V.shape[1] + 1:
            raise ValueError(f"an arena needs at least d + 1 vertices in 2-D or 3-D, got shape {V.shape}")
        try:
            hull = ConvexHull(V)
        except QhullError as err:
            raise ValueError("the arena's vertices are flat (their hull has no interior)") from err
        return cls(hull.equations[:, :-1], -hull.equations[:, -1])

    @property
    def dim(self) -> int:
        return int(self.normals.shape[1])

    def distances(self, X: Any) -> np.ndarray:
        """Signed distances ``h - G x`` to every wall: shape (m,) for (d,), (k, m) for (k, d) points."""
        return self.offsets - np.asarray(X, dtype=float) @ self.normals.T

    def contains(self, X: Any, tol: float = 0.0) -> np.ndarray | bool:
        """Whether points (shape (d,) or (k, d)) are inside, up to ``tol`` outside any wall."""
        inside = np.all(self.distances(X) >= -tol, axis=-1)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def velocity_constraints(self, position: Any, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """``(G, b)`` with ``G @ u <= b`` exactly the velocities that keep ``position`` inside over ``dt``.

        ``b = max(h - G p, 0) / dt``: an agent already on (or, by rounding,
        just outside) a wall may only move along or away from it.
        """
        return self.normals, np.maximum(self.distances(position), 0.0) / dt

    @property
    def vertices(self) -> np.ndarray:
        """The polytope's vertices, shape (k, d) (2-D: counter-clockwise)."""
        interior = _chebyshev_centre(self.normals, self.offsets)[0]
        hs = HalfspaceIntersection(np.column_stack([self.normals, -self.offsets]), interior)
        V = hs.intersections
        hull = ConvexHull(V)
        return V[hull.vertices] if self.dim == 2 else V[np.unique(hull.simplices)]

    def to_dict(self) -> dict[str, Any]:
        return {"normals": self.normals.tolist(), "offsets": self.offsets.tolist()}

    def __repr__(self) -> str:
        return f"Arena(dim={self.dim}, walls={self.normals.shape[0]})"


def _chebyshev_centre(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, float]:
    """The centre and radius of the largest ball in ``{G x <= h}`` (unit rows), by one LP.

    Solved in the frame ``x = c + s y``: ``c`` the least-squares solution of
    ``G c = h`` (a box's centre), ``s = max |h - G c|``, so that arenas of
    any size and position meet the LP solver's tolerances.
    """
    d = G.shape[1]
    c0 = np.linalg.lstsq(G, h, rcond=None)[0]
    h0 = h - G @ c0
    scale = float(np.max(np.abs(h0))) or 1.0
    c = np.zeros(d + 1)
    c[-1] = -1.0
    A = np.column_stack([G, np.ones(len(h))])
    res = linprog(c, A_ub=A, b_ub=h0 / scale, bounds=[(None, None)] * d + [(None, 1.0)])
    if res.status != 0 or res.x[-1] <= 1e-12:
        raise ValueError("the arena is empty or flat (its walls leave no interior)")
    return c0 + res.x[:-1] * scale, float(res.x[-1]) * scale


def _check_bounded(G: np.ndarray, h: np.ndarray) -> None:
    """Raise unless ``{G x <= h}`` has an interior and is bounded.

    A non-empty polyhedron is bounded iff its recession cone ``{v | G v <=
    0}`` is ``{0}``: no coordinate of ``v`` can be made positive in the
    cone cut by ``|v|_inf <= 1`` (an LP per direction, independent of ``h``).
    """
    _chebyshev_centre(G, h)
    d = G.shape[1]
    for v in np.vstack([np.eye(d), -np.eye(d)]):
        res = linprog(-v, A_ub=G, b_ub=np.zeros(len(G)), bounds=[(-1.0, 1.0)] * d)
        if res.status != 0 or -res.fun > 1e-9:
            raise ValueError("the arena is unbounded (its walls do not enclose a region)")


def as_arena(spec: Arena | str | None, dim: int = 2) -> Arena | None:
    """An arena from a value or a command-line spec.

    ``None``, ``"plane"`` or ``"none"``: no arena (the unbounded plane);
    ``"square:S"`` / ``"box:S"``: the square (cube in 3-D) of side ``S``
    centred at the origin; any other string: a JSON file holding a list of
    vertices or ``{"vertices": [...]}`` or ``{"normals": ..., "offsets": ...}``.
    """
    if spec is None or isinstance(spec, Arena):
        return spec
    if not isinstance(spec, str):
        raise TypeError(f"an arena is an Arena, a spec string or None, got {type(spec).__name__}")
    kind, _, value = spec.partition(":")
    if kind in ("plane", "none") and not value:
        return None
    if kind in ("square", "box") and value:
        try:
            side = float(value)
        except ValueError:
            raise ValueError(f"the side in arena spec {spec!r} is not a number") from None
        return Arena.square(side, dim)
    path = Path(spec)
    if not path.is_file():
        raise ValueError(f"arena {spec!r} is neither 'plane', 'square:SIDE' nor a JSON file")
    data = json.loads(path.read_text())
    if isinstance(data, dict) and "normals" in data:
        return Arena(data["normals"], data["offsets"])
    return Arena.from_vertices(data["vertices"] if isinstance(data, dict) else data)
