r"""Exact boundedness certificate of the 3-D cell.

The ray of ``(a, n)`` (see :mod:`pursuit.cell3d.bundle`) is unbounded iff
``(p_i - a)^T n <= 0`` for all ``i``, i.e. ``p_i^T n <= h_E(n)`` with the
support function ``h_E(n) = mu^T n + sqrt(n^T Sigma n)``.  So ``V_E`` is
unbounded iff some direction has ``h_P(n) <= h_E(n)`` with ``P = conv{p_i}``;
by compactness this is the negation of ``E subset int P``.  With the facets
``a_k^T x <= b_k`` (unit ``a_k``) of ``P`` the exact certificate is the margin

.. math::  m = \min_k \; b_k - h_E(a_k) = \min_{|n|=1} \; h_P(n) - h_E(n)

(the distance from ``E`` to the boundary of ``P``), and ``V_E`` is bounded iff
``m > 0``.  Fewer than four or coplanar pursuers give an empty interior.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial import ConvexHull, QhullError

__all__ = ["containment_margin"]


def containment_margin(center: ArrayLike, shape: ArrayLike, pursuers: ArrayLike) -> float:
    """Exact boundedness certificate ``min_k b_k - h_E(a_k)`` (see module notes).

    Parameters
    ----------
    center : array_like, shape (3,)
        Centre ``mu`` of the ellipsoid.
    shape : array_like, shape (3, 3)
        Its shape ``Sigma`` (symmetric positive semidefinite).
    pursuers : array_like, shape (N, 3)
        Pursuer positions.

    Returns
    -------
    float
        The distance from ``E`` to the boundary of ``conv{p_i}`` when ``E``
        lies inside it (the cell is bounded iff the margin is positive), a
        value ``<= 0`` otherwise, ``-inf`` when the hull is flat or has fewer
        than four points.
    """
    P = np.asarray(pursuers, dtype=float)
    if P.shape[0] < 4:
        return -np.inf
    try:
        hull = ConvexHull(P)
    except QhullError:  # coplanar or collinear pursuers: flat hull
        return -np.inf
    A, b = hull.equations[:, :3], -hull.equations[:, 3]  # A x <= b, |A_k| = 1
    c, S = np.asarray(center, dtype=float), np.asarray(shape, dtype=float)
    h = A @ c + np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", A, S, A), 0.0))
    return float(np.min(b - h))
