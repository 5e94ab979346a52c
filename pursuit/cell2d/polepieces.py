"""The area of a piece that ends next to a pole of its owner's ray length, without ``r'``.

Green's integrand splits as

.. math::  (q - \\mu) \\times q' = (a - \\mu) \\times a' + 2 r\\, n \\times a' + r^2\\, n \\times n' + B',
           \\qquad B = r\\, (a - \\mu) \\times n,

(``q = a + r n``; expand ``q'`` and collect the terms with ``r'``).  Only
``B'`` involves ``r' = (-d^T a' - r D') / D``.  Near a pole of ``r`` (``D
= 0``) it is ``~ r |d|^2 D' / D^2``: on a piece that ends ``~1e-12`` before
its owner's pole (a near pursuer at a very thin end, issue 8), where the
parameter ``T`` resolves the distance to the pole to three or four digits
only, one ulp of ``T`` (of a node or of the breakpoint) changes the
integral of ``B'`` by ``~1e-4``.  On such a *pole piece* the quadrature sums
the rest (:func:`green_without_b`, well conditioned: it has ``r`` but not
``r'``), and ``B'`` is integrated exactly, ``B(hi) - B(lo)``; at a
breakpoint between two pole pieces the two ``B`` terms cancel, which is
the closing radial segment ``1/2 (q_a - mu) x (q_b - q_a)``, and at one
between a pole piece and an ordinary piece (whose Green quadrature
contains its own ``B``) the pole piece's ``B`` is replaced by the ordinary
neighbour's (:func:`closing_terms`).  Either way a breakpoint error changes
the area to second order only.  Ordinary pieces keep Green's integrand.
The adaptive halving tests a pole piece's sub-intervals on both
integrands (the rest alone under-refined a piece ``2e-4`` from a pole, by
``1e-5`` of the area), except that Green's whole integrand is not tested on
those narrower than ``GREEN_RESOLUTION`` (``2^20``) ulps of ``T``, where
its ``r'`` term is rounding noise that no halving removes.
A pole piece is also cut geometrically towards the pole (:func:`graded_cuts`).
"""

from __future__ import annotations

import math

import numpy as np

from .ownership import Arcs
from .rays import Rays

__all__ = ["closing_terms", "graded_cuts", "green_without_b"]


def green_without_b(
    a: np.ndarray, da: np.ndarray, n: np.ndarray, dn: np.ndarray, r: np.ndarray, mu: complex
) -> np.ndarray:
    """``(a - mu) x a' + 2 r n x a' + r^2 n x n'`` (Green's integrand without ``B'``), real (m,)."""
    nc = np.conj(n)
    return (np.conj(a - mu) * da).imag + r * (2.0 * (nc * da).imag + r * (nc * dn).imag)


def closing_terms(rays: Rays, arcs: Arcs, pole: np.ndarray) -> float:
    """The exact ``B`` terms of the pole pieces ``pole`` (K,) bool, halved: add to ``1/2 sum W green``.

    At the breakpoint ``x_j`` after arc ``j``: ``+B_{j+1}(x_j)`` if arc ``j``
    is a pole piece and arc ``j + 1`` is not, ``-B_j(x_j)`` if arc ``j + 1``
    is and arc ``j`` is not, nothing otherwise (module doc); ``B`` of the
    ordinary neighbour's owner, whose ray length is smooth there.
    """
    K = arcs.lo.size
    nxt = np.roll(pole, -1)
    left, right = pole & ~nxt, nxt & ~pole
    if not (left.any() or right.any()):
        return 0.0
    j = np.flatnonzero(left | right)
    T = arcs.hi[j]
    owner = np.where(left[j], arcs.owner[(j + 1) % K], arcs.owner[j])
    a, _, n, _ = rays.boundary.frames(T)
    d = rays.pursuers[owner] - a
    dc = np.conj(d)
    N2 = (dc * d).real
    D = rays.exact_gaps((dc * n).real, N2, d, n, owner)
    B = N2 / (2.0 * D) * (np.conj(a - rays.boundary.mu) * n).imag
    return 0.5 * float(np.dot(np.where(left[j], 1.0, -1.0), B))


def graded_cuts(start: float, stop: float, before: float, after: float) -> list[float]:
    """Cuts of ``[start, stop]`` at distances ``gap * 2^k`` from a pole ``gap`` beyond an end.

    Each graded sub-interval is as wide as its distance to the pole, so the
    Gauss rule converges at a fixed rate however close the pole is.
    """
    w = stop - start
    left, right = [start], [stop]
    if 0.0 < after < math.inf:
        d = 2.0 * after
        while d < 0.5 * w:
            right.append(stop + after - d)
            d *= 2.0
    if 0.0 < before < math.inf:
        d = 2.0 * before
        lim = right[-1] - start
        while d < 0.5 * lim:
            left.append(start - before + d)
            d *= 2.0
    return left + right[::-1]
