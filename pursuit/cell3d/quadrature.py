"""Quadrature on the surface elements: flat and quadratic (isoparametric) triangles.

Flat triangles use their three corners (weights 1/3) with the exact nodal
data.  Quadratic triangles ``x(s, t) = sum_k N_k(s, t) X_k`` through the
corners and the exactly mapped side midpoints use the symmetric 6-point
degree-4 rule of Dunavant (1985) with the weighted area vectors
``J = w x_s x x_t / 2``, ``a`` interpolated like ``x`` and
``n = (x - a)/|x - a|``.  For ``Sigma = 0`` every piece is planar,
``x . nu`` is constant on it and the flux integrands are linear in ``x``
(with ``a = 0``, ``n = x/|x|``), so the degree-4 rule integrates
``x . (x_s x x_t)`` (degree 4) and the fluxes (degree 3) exactly.

The volume follows from the divergence theorem, ``V = (1/3) oint q . nu dS``.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from .bundle import BundlePoints
from .vectors import cross, unit

__all__ = ["ElementQuadrature", "P2Rule", "element_quadrature", "p2_basis", "p2_rule", "volume"]

#: Orbits ``(a, weight)`` of the 6-point rule: the points are the permutations of
#: ``(1 - 2a, a, a)``.
_DUNAVANT4_ORBITS = ((0.445948490915965, 0.223381589678011), (0.091576213509771, 0.109951743655322))


class P2Rule(NamedTuple):
    """The quadrature rule on the reference triangle with the P2 basis at its points.

    Attributes
    ----------
    lam : ndarray, shape (Q, 3)
        Barycentric points.
    weights : ndarray, shape (Q,)
        Weights summing to one.
    N, Ns, Nt : ndarray, shape (Q, 6)
        Basis values and derivatives at the points (see :func:`p2_basis`).
    """

    lam: np.ndarray
    weights: np.ndarray
    N: np.ndarray
    Ns: np.ndarray
    Nt: np.ndarray


class ElementQuadrature(NamedTuple):
    """Quadrature points of ``T`` surface elements with ``Q`` points each.

    ``int f nu dS ~= sum_k f(x_k) J_k`` per element.

    Attributes
    ----------
    x : ndarray, shape (T, Q, 3)
        Points of the cell surface.
    a : ndarray, shape (T, Q, 3)
        Closest points of ``E``.
    n : ndarray, shape (T, Q, 3)
        Unit normals of ``E`` there.
    J : ndarray, shape (T, Q, 3)
        Weighted area vectors ``w_k nu dS``.
    """

    x: np.ndarray
    a: np.ndarray
    n: np.ndarray
    J: np.ndarray


def p2_basis(lam: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quadratic Lagrange basis on the reference triangle and its derivatives.

    Parameters
    ----------
    lam : ndarray, shape (Q, 3)
        Barycentric points ``(1 - s - t, s, t)``.

    Returns
    -------
    N, Ns, Nt : ndarray, shape (Q, 6)
        Values and ``d/ds``, ``d/dt`` of the shape functions of the nodes
        ``0, 1, 2`` (corners) and ``01, 12, 20`` (edge midpoints):
        ``l_i (2 l_i - 1)`` and ``4 l_i l_j``.
    """
    l0, l1, l2 = lam.T
    N = np.column_stack(
        [l0 * (2 * l0 - 1), l1 * (2 * l1 - 1), l2 * (2 * l2 - 1), 4 * l0 * l1, 4 * l1 * l2, 4 * l2 * l0]
    )
    z = np.zeros_like(l0)
    Ns = np.column_stack([1 - 4 * l0, 4 * l1 - 1, z, 4 * (l0 - l1), 4 * l2, -4 * l2])
    Nt = np.column_stack([1 - 4 * l0, z, 4 * l2 - 1, -4 * l1, 4 * l1, 4 * (l0 - l2)])
    return N, Ns, Nt


@functools.lru_cache(maxsize=1)
def p2_rule() -> P2Rule:
    """The symmetric 6-point rule, exact for degree 4 (Dunavant 1985), with the P2 basis (read-only)."""
    pts, wts = [], []
    for a, w in _DUNAVANT4_ORBITS:
        for k in range(3):
            p = np.full(3, a)
            p[k] = 1.0 - 2.0 * a
            pts.append(p)
            wts.append(w)
    lam, weights = np.array(pts), np.array(wts)
    rule = P2Rule(lam, weights, *p2_basis(lam))
    for arr in rule:
        arr.flags.writeable = False
    return rule


def element_quadrature(nodes: BundlePoints, elems: np.ndarray) -> ElementQuadrature:
    """Quadrature points of the surface elements, for the volume and the flux.

    Parameters
    ----------
    nodes : BundlePoints
        Exact cell data at the mesh nodes (``q``, ``a``, ``n`` are used).
    elems : ndarray of int, shape (T, 3) or (T, 6)
        Flat triangles (corners) or quadratic ones (corners, then the
        midpoints of the sides 01, 12, 20).
    """
    X = nodes.q[elems]  # (T, k, 3)
    if elems.shape[1] == 3:
        A = 0.5 * cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]) / 3.0
        return ElementQuadrature(X, nodes.a[elems], nodes.n[elems], np.broadcast_to(A[:, None, :], X.shape))
    rule = p2_rule()
    x = rule.N @ X  # (T, Q, 3)
    xs, xt = rule.Ns @ X, rule.Nt @ X
    T, Q = x.shape[:2]
    J = cross(xs.reshape(-1, 3), xt.reshape(-1, 3)).reshape(T, Q, 3)
    J *= 0.5 * rule.weights[None, :, None]
    a = rule.N @ nodes.a[elems]
    return ElementQuadrature(x, a, unit(x - a), J)


def volume(quad: ElementQuadrature) -> float:
    """``(1/3) oint q . nu dS`` (divergence theorem) over the elements."""
    return float(np.sum(quad.x * quad.J)) / 3.0
