"""The closest points of an ellipse to a few points, by the secular equation, in plain Python.

:meth:`pursuit.cell2d.boundary.EllipseBoundary.closest_parameters` solves
``s(t) = sum_k l_k x_k^2 / (l_k + t)^2 = 1`` by Newton's method from a
lower bound, vectorised over the points; for a few points (the ownership
search seeds one or two at a time) numpy's calls cost more than the
arithmetic, so :func:`closest_in_python` runs the same iteration on Python
floats: the same operations in the same order (numpy's ``x**2`` is ``x * x``,
``g**3`` is ``pow`` in both, :func:`_np_max` is ``numpy.maximum``), every
point updated until none steps, so the same numbers
(``tests/test_cell2d_fastpaths.py`` compares the two).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["closest_in_python"]


def closest_in_python(lam: tuple[float, float], k: float, x: np.ndarray, max_iter: int) -> np.ndarray:
    """``psi`` of the closest points of the ellipse (eigenvalues ``lam``, factor ``k``) to ``x`` (K,).

    ``x`` are the offsets ``p - mu`` in the eigenframe, complex; raises
    ``ZeroDivisionError`` for ``x = 0`` (the caller then uses numpy).
    """
    l1, l2 = lam
    c1 = [l1 * (v * v) for v in x.real.tolist()]
    c2 = [l2 * (v * v) for v in x.imag.tolist()]
    t = [_np_max(_np_max(math.sqrt(a) - l1, math.sqrt(b) - l2), 0.0) for a, b in zip(c1, c2)]
    for _ in range(max_iter):
        going = False
        for j, (a, b) in enumerate(zip(c1, c2)):
            g1, g2 = 1.0 / (l1 + t[j]), 1.0 / (l2 + t[j])
            s = a * g1 * g1 + b * g2 * g2
            step = (s - 1.0) / (2.0 * (a * g1**3 + b * g2**3))
            t[j] = t[j] + _np_max(step, 0.0)
            going = going or step > 1e-15 * (t[j] + l2)
        if not going:
            break
    tt = np.array(t)
    return np.arctan2(x.imag / (l2 + tt) / k, x.real / (l1 + tt))


def _np_max(a: float, b: float) -> float:
    """``numpy.maximum`` of two floats (the first if equal or NaN, NaN if the second is)."""
    return a if a >= b or a != a else b
