"""Ellipsoidal constraints ``|H x + h| <= 1``: the common currency of the outer bounds.

A bounded ellipsoid ``E(c, Q)``, ``Q = V diag(w) V^T``, is the constraint
``H = diag(w^-1/2) V^T``, ``h = -H c``; a measurement ``y = C x + v``,
``v in E(v0, R)`` is the (possibly unbounded) strip ``H = -R^-1/2 C``,
``h = R^-1/2 (y - v0)``.  Both the closed-form intersections and the
S-procedure SDPs combine such constraints.

Keeping the *factor* ``H`` rather than the quadratic form ``H^T H`` is what
keeps thin sets accurate: forming ``H^T H`` squares the condition number
(a 1e-6-thin ellipsoid has a quadratic form with entries 1e12 and loses its
small eigenvalues to rounding), while an SVD of ``H`` resolves them to full
relative precision.

Flat directions of a singular shape are dropped (pseudo-inverse): the
constraint then contains the true set, so outer bounds stay guaranteed.  The
eigenvalues used are inflated by a bound on the eigen-solver's backward error
(``8 d eps w_max``) for the same reason.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Constraint", "inverse_sqrt_factor"]

_EPS = float(np.finfo(float).eps)


def inverse_sqrt_factor(w, V):
    """``diag((w + delta)^-1/2) V^T`` on the axes with ``w > 0``: shape ``(r, d)``."""
    keep = w > 0
    delta = 8.0 * len(w) * _EPS * max(float(w[-1]), 0.0)
    return V[:, keep].T / np.sqrt(w[keep] + delta)[:, None]


@dataclass(frozen=True)
class Constraint:
    """``{x | |H (x - anchor) + h| <= 1}``; ``H`` is ``(p, n)``, ``h`` ``(p,)``.

    ``anchor`` (``(n,)`` or ``None`` for 0) is kept apart from ``h`` so that
    pulling back an ellipsoid's constraint computes ``H (t - c)`` without the
    cancellation of ``H t - H c``.
    """

    H: np.ndarray
    h: np.ndarray
    anchor: np.ndarray | None = None

    @classmethod
    def from_ellipsoid(cls, E):
        """The constraint of ``E`` (a superset if ``E`` is flat)."""
        w, V = E.eig
        H = inverse_sqrt_factor(w, V)
        return cls(H, np.zeros(H.shape[0]), E.center)

    @classmethod
    def from_measurement(cls, y, noise, C):
        """``{x | y - C x in noise}`` for ``noise`` an Ellipsoid in the measurement space."""
        w, V = noise.eig
        R = inverse_sqrt_factor(w, V)
        return cls(-R @ C, R @ (y - noise.center))

    def pullback(self, T, t):
        """The constraint in ``z`` of ``x = T z + t``: ``{z | T z + t in self}``."""
        shift = self.H @ (t if self.anchor is None else t - self.anchor)
        return Constraint(self.H @ T, shift + self.h)

    def offset_at(self, x):
        """``H (x - anchor) + h`` for one point."""
        return self.H @ (x if self.anchor is None else x - self.anchor) + self.h

    def as_quadric(self):
        """``(P, q, s)`` with ``|H z + h|^2 - 1 = z^T P z - 2 q^T z + s`` (unanchored)."""
        c = self if self.anchor is None else self.pullback(np.eye(self.H.shape[1]), np.zeros(self.H.shape[1]))
        return c.H.T @ c.H, -c.H.T @ c.h, float(c.h @ c.h) - 1.0

    def value(self, X):
        """``|H (x - anchor) + h|^2 - 1`` for the rows of ``X`` (<= 0 inside)."""
        X = np.atleast_2d(X)
        if self.anchor is not None:
            X = X - self.anchor
        R = X @ self.H.T + self.h
        return np.sum(R * R, axis=1) - 1.0


@dataclass(frozen=True)
class AffineEquality:
    """``{x | M x = b}``: what a flat set says in its flat directions.

    A flat ellipsoid ``E(c, Q)`` lies in ``{x | N^T (x - c) = 0}`` (``N`` the
    null space of ``Q``); a measurement whose noise set is flat gives
    ``N_v^T (y - v0 - C x) = 0``.  :class:`Constraint` drops these directions
    (a superset); intersections apply them exactly
    (:func:`setmem.closed_form.restrict_to_affine`).
    """

    M: np.ndarray
    b: np.ndarray

    @classmethod
    def of_ellipsoid(cls, E):
        """The affine hull of a flat ``E``, or ``None`` if ``E`` is full-dimensional."""
        w, V = E.eig
        N = V[:, w == 0]
        return None if N.shape[1] == 0 else cls(N.T, N.T @ E.center)

    @classmethod
    def of_measurement(cls, y, noise, C):
        """``N_v^T (y - v0 - C x) = 0`` for a flat noise set, or ``None``."""
        w, V = noise.eig
        N = V[:, w == 0]
        return None if N.shape[1] == 0 else cls(N.T @ C, N.T @ (y - noise.center))
