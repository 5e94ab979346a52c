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

from dataclasses import dataclass, field

import numpy as np

from .boundary import EllipseBoundary, Frames, SegmentBoundary
from .gaps import precise_gaps

__all__ = ["Rays"]

#: ``D`` is recomputed without cancellation (:mod:`pursuit.cell2d.gaps`) where ``|p - a|^2`` is below
#: this times the squared scale (the rounding ``~eps scale`` of ``D`` then matters to ``kappa``) ...
NEAR_RTOL = 1e-3
#: ... and ``|D|`` below this times the scale (it has lost more than ~6 of its digits).
GAP_RTOL = 1e-6


@dataclass(frozen=True, eq=False)
class Rays:
    """The boundary of E and the pursuers ``p_i`` as complex numbers (N,)."""

    boundary: EllipseBoundary | SegmentBoundary
    pursuers: np.ndarray
    # computed on construction (every cell needs both; cheaper than functools.cached_property)
    _offsets: np.ndarray = field(init=False, repr=False)
    _scale: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        offsets = self.pursuers - self.boundary.mu
        object.__setattr__(self, "_offsets", offsets)
        object.__setattr__(self, "_scale", float(np.abs(offsets).max(initial=0.0)) + self.boundary.size)

    @property
    def offsets(self) -> np.ndarray:
        """``p_i - mu`` (N,), complex: fixed once, so the exact ``D`` is a smooth function of ``n``."""
        return self._offsets

    @property
    def scale(self) -> float:
        """The configuration's length scale ``max_i |p_i - mu| + size(E)``."""
        return self._scale

    def exact_gaps(
        self, D: np.ndarray, N2: np.ndarray, d: np.ndarray, n: np.ndarray, owner: np.ndarray | None
    ) -> np.ndarray:
        """``D`` with the entries that may have cancelled recomputed exactly (:mod:`pursuit.cell2d.gaps`).

        ``D``, ``N2 = |d|^2`` and ``d = p - a`` are (m, N) with normals ``n``
        (m, 1) (``owner`` None), or (m,) with normals (m,) and the pursuer of
        each entry ``owner`` (m,).  One reduction when nothing is near.
        """
        scale = self.scale
        near = NEAR_RTOL * scale * scale
        if N2.size == 0 or N2.min() >= near:
            return D
        bad = (N2 < near) & (np.abs(D) < GAP_RTOL * scale)
        if not bad.any():
            return D
        dP = self.offsets[owner] if owner is not None else np.broadcast_to(self.offsets, D.shape)
        out = D.copy()
        out[bad] = precise_gaps(self.boundary, dP[bad], d[bad], np.broadcast_to(n, D.shape)[bad])
        return out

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
        N2 = (dc * d).real
        return 2.0 * self.exact_gaps((dc * fr.n[:, None]).real, N2, d, fr.n[:, None], None) / N2

    def kappa_slope_at(self, fr: Frames) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`kappa_slope` from already evaluated frames (m,).

        ``kappa' = (2 D' - kappa |d|^2') / |d|^2`` with ``D' = (p - a)^T n'``
        and ``|d|^2' = -2 (p - a)^T a'``, ``d = p - a``.
        """
        d = self.pursuers[None, :] - fr.a[:, None]  # p_i - a, (m, N)
        dc = np.conj(d)
        N2 = (dc * d).real
        kap = 2.0 * self.exact_gaps((dc * fr.n[:, None]).real, N2, d, fr.n[:, None], None) / N2
        dkap = (2.0 * (dc * fr.dn[:, None]).real + 2.0 * kap * (dc * fr.da[:, None]).real) / N2
        return kap, dkap

    def peak_parameters(self, owners: np.ndarray) -> np.ndarray:
        """``T*_i`` (K,) of the maxima of ``kappa_i`` of pursuers ``owners`` (K,): their closest points."""
        return self.boundary.closest_parameters(self.pursuers[owners] - self.boundary.mu)

    def points(self, T: np.ndarray, owner: np.ndarray) -> np.ndarray:
        """``q = a + r_owner n`` at parameters ``T`` (m,), as an (m, 2) real array."""
        a, _, nrm, _ = self.boundary.frames(T)
        d = self.pursuers[owner] - a
        q = a + (d.real**2 + d.imag**2) / (2.0 * (d * np.conj(nrm)).real) * nrm
        return np.column_stack([q.real, q.imag])
