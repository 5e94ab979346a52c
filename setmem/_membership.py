"""The gauge of an ellipsoid at rows of points: the general path and a fast path for float arrays.

For ``E = {c + L u : |u| <= 1}`` with ``Q = V diag(w) V^T`` (``w`` ascending,
round-off eigenvalues set to 0) the gauge of ``x`` is

.. math::
    g(x) = \\sqrt{\\textstyle\\sum_{w_i > 0} (z_i / \\sqrt{w_i})^2}, \\qquad z = V^T (x - c),

and ``inf`` when ``x`` is off the affine hull of a flat ``E`` by more than its
round-off allowance (:func:`setmem._tolerances.off_hull`).

Membership tests run thousands of times per simulated episode on one point or
a few, so the fixed cost of validation dominates: :func:`fast_points` accepts
the common input (a finite float64 array ``(d,)`` or ``(m, d)``) with a few
attribute checks and hands everything else to :func:`setmem._validation.as_points`,
which raises the errors.  Both give the same array (the same view, so the same
arithmetic and bit-identical results); :func:`gauge_rows` then skips the
masking of a full-rank ``E`` (``Z[:, w > 0]`` is ``Z`` itself).
"""

from __future__ import annotations

import math

import numpy as np

from ._tolerances import off_hull
from ._validation import Eig, FloatArray, as_points

__all__ = ["fast_points", "gauge_general", "gauge_rows", "points"]

# the ufunc reductions that np.sum / np.min call for a float64 ndarray, without their Python wrappers
_sum, _min = np.add.reduce, np.minimum.reduce
#: Up to this many entries the finiteness check is a Python loop (cheaper than the ufunc call).
_SMALL = 32


def fast_points(x: object, dim: int) -> tuple[FloatArray, bool] | None:
    """``(X (m, dim), single)`` as :func:`~setmem._validation.as_points` gives it, or ``None``.

    Only for a finite float64 ndarray of shape ``(dim,)`` or ``(m, dim)``
    (not the column ``(dim, 1)`` of a single point when ``dim > 1``); ``None``
    sends the caller to the general path, which names any problem.
    """
    if type(x) is not np.ndarray or x.dtype != np.float64:
        return None
    if x.ndim == 1 and x.shape[0] == dim:
        X, single = x[np.newaxis, :], True  # the view np.atleast_2d makes
    elif x.ndim == 2 and x.shape[1] == dim:  # a batch (the column (dim, 1) of dim > 1 is not here)
        X, single = x, False
    else:
        return None
    if x.size <= _SMALL:
        if not all(map(math.isfinite, x.ravel().tolist())):
            return None
    elif not np.isfinite(x).all():
        return None
    return X, single


def points(x: object, dim: int) -> tuple[FloatArray, bool]:
    """Validated rows of points: :func:`fast_points` when it applies, else ``as_points``."""
    fast = fast_points(x, dim)
    return fast if fast is not None else as_points(x, dim)  # type: ignore[arg-type]


def gauge_rows(center: FloatArray, eig: Eig, X: FloatArray) -> FloatArray:
    """Gauges ``(m,)`` of the rows ``X`` (``(m, d)``), the arithmetic of :func:`gauge_general`."""
    w, V = eig
    Z = (X - center) @ V  # then scaled before squaring: no underflow
    if _min(w) > 0.0:  # full rank: Z[:, w > 0] is a copy of Z and w[w > 0] of w, same values, same sums
        return np.sqrt(_sum((Z / np.sqrt(w)) ** 2, axis=1))
    pos = w > 0
    g2 = _sum((Z[:, pos] / np.sqrt(w[pos])) ** 2, axis=1)
    g2 = np.where(off_hull(Z, w, pos, center, X), np.inf, g2)
    return np.sqrt(g2)


def gauge_general(center: FloatArray, eig: Eig, x: object) -> FloatArray | float:
    """The reference gauge: ``as_points`` validation and the masked arithmetic for every rank.

    Kept as the definition that the fast path (:func:`points` + :func:`gauge_rows`)
    is tested bit-equal against.
    """
    X, single = as_points(x, len(center))  # type: ignore[arg-type]
    w, V = eig
    Z = (X - center) @ V
    pos = w > 0
    g2 = np.sum((Z[:, pos] / np.sqrt(w[pos])) ** 2, axis=1)  # scaled before squaring: no underflow
    if not np.all(pos):  # off the hull by more than its round-off allowance: outside
        g2 = np.where(off_hull(Z, w, pos, center, X), np.inf, g2)
    g = np.sqrt(g2)
    return float(g[0]) if single else g
