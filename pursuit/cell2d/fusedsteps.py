"""The Newton steps of the fused first pass (:func:`pursuit.cell2d.quadrature.fused_nodes`), in plain Python.

A handful of brackets: the tests of
:func:`pursuit.cell2d.ownership.converged_step` and
:func:`pursuit.cell2d.roots.no_sliver` elementwise on Python floats (the
same IEEE operations in the same order as the vectorised forms, so the same
numbers; ``tests/test_cell2d_fastpaths.py`` compares the two).
"""

from __future__ import annotations

import numpy as np

from .boundary import Boundary
from .ownership import ROOT_STEP_TOL, SCAN_POINTS, Arcs

__all__ = ["fused_steps"]


def fused_steps(
    bnd: Boundary,
    Kx: np.ndarray,
    dKx: np.ndarray,
    oa: np.ndarray,
    ob: np.ndarray,
    x0: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    arcs0: Arcs,
    width_rtol: float,
) -> np.ndarray | None:
    """The Newton steps ``delta`` (K,) of :func:`fused_nodes` at ``x0``, or None if one fails its tests.

    ``delta = -(kappa_a - kappa_b) / (kappa_a' - kappa_b')``; each must pass
    :func:`~pursuit.cell2d.ownership.converged_step`, be below
    ``width_rtol`` (``FUSED_WIDTH_RTOL``) times the narrowest piece, keep
    ``x0 + delta`` in its bracket, and no third pursuer may beat the pair at
    ``x0`` (:func:`~pursuit.cell2d.roots.no_sliver`).  Plain Python over the
    few brackets: the same floating-point operations as those vectorised
    functions, elementwise (a zero slope gives a failed test, as their
    ``inf``/NaN step does).
    """
    tol = ROOT_STEP_TOL * bnd.resolution
    tol_ell = tol * (SCAN_POINTS / bnd.period)
    width = width_rtol * min(b - a for a, b in zip(arcs0.lo.tolist(), arcs0.hi.tolist()))
    best = Kx.max(axis=1).tolist()  # = Kx[k, argmax]: the winner's kappa
    out = []
    for K, dK, a, b, x, low, high, top in zip(
        Kx.tolist(), dKx.tolist(), oa.tolist(), ob.tolist(), x0.tolist(), lo.tolist(), hi.tolist(), best
    ):
        ka, kb, dka, dkb = K[a], K[b], dK[a], dK[b]
        den = dka - dkb
        if den == 0.0:  # an infinite or NaN step: not converged
            return None
        d = -((ka - kb) / den)
        h = abs(d)
        if not (h <= tol and h * abs(dka) <= tol_ell * abs(ka) and h * abs(dkb) <= tol_ell * abs(kb)):
            return None
        if not h <= width:
            return None
        x1 = x + d
        if not (x1 >= low and x1 <= high):
            return None
        kab = ka if ka >= kb else kb  # finite here (a NaN fails the step test)
        if not top <= kab + 1e-12 * abs(kab):
            return None
        out.append(d)
    return np.array(out)
