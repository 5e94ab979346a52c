"""Ray denominators ``D_i = (p_i - a)^T n`` without cancellation, in double-double arithmetic.

Near a thin end of E (curvature radius ``rho = beta^2 / alpha``) a pursuer
at distance ``delta << 1`` from E sees rays whose denominator is tiny:
``kappa = 2 D / |d|^2`` of order one with ``|d| ~ rho`` needs ``D ~ rho^2``
(``1e-12`` at axis ratio 1e-3), while ``D = (p - a)^T n`` is a difference
of coordinates of size one, so its rounding error ``~eps`` is 1e-4 of it.
Worse, that error varies erratically with ``T``: the ray length is noisy
there, adaptive quadrature cannot converge, and the area is off by 1e-5.

By support-function duality ``(a - mu)^T n = h(n) = sqrt(n^T Sigma n)``,
so ``D = (p - mu)^T n - h(n)``, a smooth function of the (floating-point)
normal ``n`` for the fixed offset ``dP = p - mu``.  Evaluated in
double-double arithmetic (Dekker's exact products, Knuth's exact sums) it
is accurate to ``~eps^2`` times the scale; the rounding of ``n`` itself only
re-labels the ray (``dD/dn = p - a``, tiny exactly where ``D`` is).  For a
segment see :func:`precise_gaps`.  The poles of ``r`` (``D = 0``) are then
moved onto the zeros of this ``D`` by one Newton step
(:func:`pursuit.cell2d.ownership.certify`), so that the quadrature grades
its pieces towards the poles of the ray length it integrates.

:meth:`pursuit.cell2d.rays.Rays.exact_gaps` calls :func:`precise_gaps`
only where the plain ``D`` may have lost digits (``|d|`` and ``|D|`` both
small against the scale): never in an ordinary cell.
"""

from __future__ import annotations

import numpy as np

from .boundary import EllipseBoundary, SegmentBoundary
from .dd import two_prod, two_sum

__all__ = ["precise_gaps"]


def _dot2(ux: np.ndarray, uy: np.ndarray, vx: np.ndarray, vy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``ux vx + uy vy`` as a double-double ``(hi, lo)``."""
    p1, e1 = two_prod(ux, vx)
    p2, e2 = two_prod(uy, vy)
    s, e = two_sum(p1, p2)
    return two_sum(s, e + (e1 + e2))


def _scaled(c: float, hi: np.ndarray, lo: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``c (hi + lo)`` as a double-double."""
    p, e = two_prod(np.full(hi.shape, c), hi)
    return two_sum(p, e + c * lo)


def _ellipse_support(bnd: EllipseBoundary, nx: np.ndarray, ny: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The support function ``h(n) = sqrt(n^T Sigma n)`` as a double-double."""
    sxx, sxy, syy = bnd.sig
    terms = [_scaled(c, *two_prod(x, y)) for c, x, y in ((sxx, nx, nx), (2.0 * sxy, nx, ny), (syy, ny, ny))]
    s, e = two_sum(terms[0][0], terms[1][0])
    s, e2 = two_sum(s, terms[2][0])
    q_hi, q_lo = two_sum(s, e + e2 + (terms[0][1] + terms[1][1] + terms[2][1]))
    # sqrt of a double-double: one Newton correction of the float root
    r = np.sqrt(np.maximum(q_hi, 0.0))
    p, pe = two_prod(r, r)
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(r > 0.0, ((q_hi - p) - pe + q_lo) / (2.0 * r), 0.0)
    return two_sum(r, corr)


def precise_gaps(
    bnd: EllipseBoundary | SegmentBoundary, dP: np.ndarray, d: np.ndarray, n: np.ndarray
) -> np.ndarray:
    """``D`` to ``~eps^2`` of the scale from offsets ``dP = p - mu``, ``d = p - a`` and normals ``n`` (k,).

    All complex arrays of the same shape; returns real (k,).  For an
    ellipse ``D = dP^T n - h(n)`` (module doc).  For a segment the support
    points are fixed floats on the caps, so ``D = d^T n`` there (``d`` has no
    rounding error where it is small), and ``D = dP^T n`` on the flat sides
    (``v^T n = 0``: the float support point would add its rounding to ``D``).
    """
    nx, ny = n.real, n.imag
    if isinstance(bnd, SegmentBoundary):
        flat = (n * np.conj(bnd.v_c)).real == 0.0
        e = np.where(flat, dP, d)
        hi, lo = _dot2(e.real, e.imag, nx, ny)
        return hi + lo
    d_hi, d_lo = _dot2(dP.real, dP.imag, nx, ny)
    h_hi, h_lo = _ellipse_support(bnd, nx, ny)
    # d_hi - h_hi is exact where they are close (Sterbenz), i.e. exactly where D cancels
    return (d_hi - h_hi) + (d_lo - h_lo)
