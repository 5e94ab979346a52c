"""The pursuers seen along the outward normal rays of the estimate.

The cell of an estimate ``E = E(mu, Sigma)`` against pursuers ``p_1..p_N`` is

.. math::  V_E = \\{q \\mid \\operatorname{dist}(q, E) \\le \\min_i |q - p_i|\\}.

Along the normal ray ``q = a + r n`` (``a`` on the boundary of E, ``n``
its outward unit normal, :mod:`pursuit.cell2d.boundary`)
``dist(q, E) = r``, and ``|q - p_i| = r`` at

.. math::  r_i = \\frac{|p_i - a|^2}{2 (p_i - a)^T n}
           \\quad\\Longleftrightarrow\\quad
           \\kappa_i := \\frac{1}{r_i} = \\frac{2 (p_i - a)^T n}{|p_i - a|^2},

valid where ``D_i = (p_i - a)^T n > 0``.  The cell boundary is
``r = 1 / max_i kappa_i`` and the pursuer attaining the maximum owns that
point.  Working with ``kappa`` keeps everything finite: the cell is bounded
exactly when ``max_i kappa_i > 0`` on the whole boundary of E.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .boundary import EllipseBoundary, Frames, SegmentBoundary

__all__ = ["Rays"]


@dataclass(frozen=True, eq=False)
class Rays:
    """The boundary of E and the pursuers ``p_i`` as complex numbers (N,)."""

    boundary: EllipseBoundary | SegmentBoundary
    pursuers: np.ndarray

    def kappa(self, T: np.ndarray) -> np.ndarray:
        """``kappa_i = 2 D_i / |p_i - a|^2`` of every pursuer at ``T`` (m,): (m, N)."""
        return self.kappa_at(self.boundary.frames(T))

    def kappa_slope(self, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``kappa`` and ``dkappa/dT`` at ``T`` (m,), both (m, N), from one frame evaluation."""
        return self.kappa_slope_at(self.boundary.frames(T))

    def kappa_at(self, fr: Frames) -> np.ndarray:
        """:meth:`kappa` from already evaluated frames (m,)."""
        d = self.pursuers[None, :] - fr.a[:, None]  # p_i - a, (m, N)
        dc = np.conj(d)
        return 2.0 * (dc * fr.n[:, None]).real / (dc * d).real

    def kappa_slope_at(self, fr: Frames) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`kappa_slope` from already evaluated frames (m,).

        ``kappa' = (2 D' - kappa |d|^2') / |d|^2`` with ``D' = (p - a)^T n'``
        and ``|d|^2' = -2 (p - a)^T a'``, ``d = p - a``.
        """
        d = self.pursuers[None, :] - fr.a[:, None]  # p_i - a, (m, N)
        dc = np.conj(d)
        N2 = (dc * d).real
        kap = 2.0 * (dc * fr.n[:, None]).real / N2
        dkap = (2.0 * (dc * fr.dn[:, None]).real + 2.0 * kap * (dc * fr.da[:, None]).real) / N2
        return kap, dkap

    def points(self, T: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """``q = a + r_owner n`` at parameters ``T`` (m,), as an (m, 2) real array."""
        a, _, nrm, _ = self.boundary.frames(T)
        d = self.pursuers[owner] - a
        q = a + (d.real**2 + d.imag**2) / (2.0 * (d * np.conj(nrm)).real) * nrm
        return np.column_stack([q.real, q.imag])
