"""Sets given by one quadratic inequality, the common currency of the outer bounds.

A :class:`Quadric` is ``{x | x^T P x - 2 b^T x + beta <= 1}`` with ``P``
symmetric PSD.  A bounded ellipsoid ``E(c, Q)`` is the quadric ``P = Q^-1``,
``b = P c``, ``beta = c^T P c``; a measurement ``y = C x + v``, ``v in E(v0, R)``
is the (possibly unbounded) strip ``P = C^T R^-1 C``, ``b = C^T R^-1 (y - v0)``,
``beta = (y - v0)^T R^-1 (y - v0)``.  Both closed-form intersections and the
S-procedure SDPs work with non-negative combinations of such inequalities.

A singular noise shape ``R`` is read through its pseudo-inverse: the quadric
then contains the true set (it forgets the flat directions), so outer bounds
built from it stay guaranteed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Quadric", "pinv_psd"]


def pinv_psd(Q, w=None, V=None):
    """Pseudo-inverse of a PSD matrix through its eigendecomposition."""
    if w is None:
        w, V = np.linalg.eigh(Q)
        w = np.where(w <= 1e-13 * max(w[-1], 0.0), 0.0, w)
    inv = np.where(w > 0, 1.0 / np.where(w > 0, w, 1.0), 0.0)
    return (V * inv) @ V.T


@dataclass(frozen=True)
class Quadric:
    """``{x | x^T P x - 2 b^T x + beta <= 1}``; ``P`` (n, n) PSD, ``b`` (n,), ``beta`` float."""

    P: np.ndarray
    b: np.ndarray
    beta: float

    @classmethod
    def from_ellipsoid(cls, E):
        """The quadric of ``E`` (pseudo-inverse for a degenerate shape: a superset)."""
        w, V = E.eig
        P = pinv_psd(E.shape, w, V)
        b = P @ E.center
        return cls(P, b, float(E.center @ b))

    @classmethod
    def from_measurement(cls, y, noise, C):
        """``{x | y - C x in noise}`` for ``noise`` an Ellipsoid in the measurement space."""
        w, V = noise.eig
        Rinv = pinv_psd(noise.shape, w, V)
        e = y - noise.center
        CtR = C.T @ Rinv
        return cls(CtR @ C, CtR @ e, float(e @ Rinv @ e))

    def pullback(self, T, t):
        """The quadric in ``z`` of ``x = T z + t``: ``{z | T z + t in self}``."""
        PT = self.P @ T
        return Quadric(T.T @ PT, T.T @ (self.b - self.P @ t), float(self.beta - 2.0 * self.b @ t + t @ self.P @ t))

    def value(self, X):
        """``x^T P x - 2 b^T x + beta - 1`` for the rows of ``X`` (<= 0 inside)."""
        X = np.atleast_2d(X)
        return np.einsum("ij,jk,ik->i", X, self.P, X) - 2.0 * X @ self.b + self.beta - 1.0
