"""Double-double building blocks: exact products and sums of floats (Dekker, Knuth).

A value is carried as an unevaluated sum ``hi + lo`` of two floats, which
doubles the precision of the few quantities that cancel catastrophically:
the shape's determinant (:func:`exact_det`) and the ray denominators near
thin ends (:mod:`pursuit.cell2d.gaps`).  The functions work elementwise on
floats and float arrays alike.
"""

from __future__ import annotations

from typing import TypeVar

import numpy as np

__all__ = ["exact_det", "two_prod", "two_sum"]

_SPLIT = 134217729.0  # 2^27 + 1, Veltkamp's splitter

#: A float or a float array (every operation is elementwise).
F = TypeVar("F", float, np.ndarray)


def two_prod(x: F, y: F) -> tuple[F, F]:
    """``x y = p + e`` exactly (Dekker's product with Veltkamp's split; no overflow for |x|, |y| < 1e150)."""
    p = x * y
    t = _SPLIT * x
    xh = t - (t - x)
    t = _SPLIT * y
    yh = t - (t - y)
    xl, yl = x - xh, y - yh
    return p, ((xh * yh - p) + xh * yl + xl * yh) + xl * yl


def two_sum(x: F, y: F) -> tuple[F, F]:
    """``x + y = s + e`` exactly (Knuth)."""
    s = x + y
    b = s - x
    return s, (x - (s - b)) + (y - b)


def exact_det(sxx: float, sxy: float, syy: float) -> float:
    """``sxx syy - sxy^2`` with one rounding (up to ~eps^2 lambda_max^2).

    The closed-form small eigenvalue ``mid - rad`` has an absolute error
    ``~eps lambda_max``: 1% of ``lambda_min`` at axis ratio 1e-7, i.e. the
    minor semi-axis off by ~1e-9 (as much as a near pursuer's distance);
    ``lambda_min = det / lambda_max`` is accurate to a few ulps instead.
    """
    p1, e1 = two_prod(sxx, syy)
    p2, e2 = two_prod(sxy, sxy)
    s, t = two_sum(p1, -p2)
    return s + (t + (e1 - e2))
