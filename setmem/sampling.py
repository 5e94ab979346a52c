"""Random points of an ellipsoid (uniform in the set, uniform on its boundary) and drawing grids.

All three map the unit ball or sphere through a factor of the shape,
``x = c + L u``; they are the bodies of :meth:`setmem.Ellipsoid.sample`,
:meth:`~setmem.Ellipsoid.sample_boundary` and
:meth:`~setmem.Ellipsoid.boundary_points`.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ._validation import FloatArray

if TYPE_CHECKING:
    from .ellipsoid import Ellipsoid

__all__ = ["boundary_grid", "uniform_in", "uniform_on_boundary"]


def uniform_in(E: Ellipsoid, n: int, rng: np.random.Generator) -> FloatArray:
    """``n`` points uniform in ``E`` (with respect to its own measure, also when flat)."""
    L = E.outer_frame() if E.is_degenerate else E.sqrt_shape
    r = L.shape[1]
    if r == 0:
        return np.tile(E.center, (int(n), 1))
    # uniform in the r-dimensional unit ball (r = rank: uniform on a flat set too)
    g = rng.standard_normal((int(n), r))
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    u = g * rng.random((int(n), 1)) ** (1.0 / r)
    return E.center + u @ L.T


def uniform_on_boundary(E: Ellipsoid, n: int, rng: np.random.Generator) -> FloatArray:
    """``n`` points uniform (surface measure) on the boundary of ``E``.

    Points ``c + L u``, ``u`` uniform on the sphere, are accepted with
    probability proportional to ``|L^{-T} u|``, the surface stretching factor;
    a flat ``E`` gets the images of the sphere unweighted.
    """
    n = int(n)
    d = E.dim
    w, V = E.eig
    out = np.empty((0, d))
    while out.shape[0] < n:
        m = max(2 * (n - out.shape[0]), 16)
        g = rng.standard_normal((m, d))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        if E.is_degenerate or d == 1:
            keep = g
        else:
            # in the eigenbasis L = V diag(sqrt w) V^T, |L^{-T} u| = |diag(w^-1/2) V^T u|
            stretch = np.linalg.norm((g @ V) / np.sqrt(w), axis=1) * math.sqrt(w[0])
            keep = g[rng.random(m) < stretch]
        out = np.vstack([out, E.center + keep @ E.sqrt_shape.T])
    return out[:n]


def boundary_grid(E: Ellipsoid, n: int) -> FloatArray:
    """Boundary points for drawing: a closed ``(n, 2)`` curve in 2-D, an ``(n, 2n, 3)`` grid in 3-D."""
    L = E.sqrt_shape
    if E.dim == 2:
        t = np.linspace(0.0, 2.0 * np.pi, int(n))
        return E.center + np.column_stack([np.cos(t), np.sin(t)]) @ L.T
    if E.dim == 3:
        th = np.linspace(0.0, np.pi, int(n))
        ph = np.linspace(0.0, 2.0 * np.pi, 2 * int(n))
        T, P = np.meshgrid(th, ph, indexing="ij")
        U = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
        return E.center + U @ L.T
    raise ValueError(f"boundary_points draws 2-D and 3-D ellipsoids, not {E.dim}-D")
