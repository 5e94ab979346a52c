"""Factored constraints ``|H x + h| <= 1`` and affine equalities: the common currency of the outer bounds.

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

import math
from dataclasses import dataclass
from fractions import Fraction
from typing import TYPE_CHECKING

import numpy as np

from ._tolerances import EPS, hull_allowance, hull_tilt, rank_tolerance
from ._validation import FloatArray

if TYPE_CHECKING:
    from .ellipsoid import Ellipsoid

__all__ = [
    "WITHIN_ALLOWANCE",
    "AffineEquality",
    "Constraint",
    "exact_residual",
    "flat_slack",
    "hull_error",
    "inverse_sqrt_factor",
]


def inverse_sqrt_factor(w: FloatArray, V: FloatArray) -> FloatArray:
    """``diag((w + delta)^-1/2) V^T`` on the axes with ``w > 0``: shape ``(r, d)``.

    ``delta`` (:func:`setmem.rank_tolerance`) bounds the eigen-solver's error, so
    the constraint contains the exact set.
    """
    keep = w > 0
    delta = rank_tolerance(w[-1], len(w))
    return V[:, keep].T / np.sqrt(w[keep] + delta)[:, None]


#: ``_hull_error`` of a flat outer bound whose exact set is within its hull allowance (:func:`hull_error`).
WITHIN_ALLOWANCE = -1.0


@dataclass(frozen=True)
class Constraint:
    """``{x | |H (x - anchor) + h| <= 1}``; ``H`` is ``(p, n)``, ``h`` ``(p,)``.

    ``anchor`` (``(n,)`` or ``None`` for 0) is kept apart from ``h`` so that
    pulling back an ellipsoid's constraint computes ``H (t - c)`` without the
    cancellation of ``H t - H c``.
    """

    H: FloatArray
    h: FloatArray
    anchor: FloatArray | None = None
    #: ``(R, C, r0)`` of a measurement, ``H = -R C``, ``h = R r0``: pulled back with the exact residual
    measured: tuple[FloatArray, FloatArray, FloatArray] | None = None

    @classmethod
    def from_ellipsoid(cls, E: Ellipsoid) -> Constraint:
        """The constraint of ``E`` (a superset if ``E`` is flat)."""
        w, V = E.eig
        H = inverse_sqrt_factor(w, V)
        return cls(H, np.zeros(H.shape[0]), E.center)

    @classmethod
    def from_measurement(cls, y: FloatArray, noise: Ellipsoid, C: FloatArray) -> Constraint:
        """``{x | y - C x in noise}`` for ``noise`` an Ellipsoid in the measurement space."""
        w, V = noise.eig
        R = inverse_sqrt_factor(w, V)
        r0 = y - noise.center
        return cls(-R @ C, R @ r0, measured=(R, C, r0))

    def pullback(self, T: FloatArray, t: FloatArray) -> Constraint:
        """The constraint in ``z`` of ``x = T z + t``: ``{z | T z + t in self}``.

        A measurement's offset ``R (r0 - C t)`` is taken from the exact residual
        (:func:`exact_residual`): for a thin strip far from the origin, ``H t + h``
        would cancel to a relative error ``eps |H| |t|`` of the strip's half-width.
        """
        if self.measured is not None:
            R, C, r0 = self.measured
            return Constraint(self.H @ T, R @ exact_residual(C, r0, t))
        shift = self.H @ (t if self.anchor is None else t - self.anchor)
        return Constraint(self.H @ T, shift + self.h)

    def relaxed(self, e: float) -> Constraint:
        """``|H x + h| <= 1 + e`` as a unit constraint (``H``, ``h`` scaled by ``1 / (1 + e)``)."""
        if e <= 0.0:
            return self
        # a measurement stays one (R scaled): its pullback keeps the exact residual
        measured = None if self.measured is None else (self.measured[0] / (1.0 + e), *self.measured[1:])
        return Constraint(self.H / (1.0 + e), self.h / (1.0 + e), self.anchor, measured)

    def offset_at(self, x: FloatArray) -> FloatArray:
        """``H (x - anchor) + h`` for one point."""
        return self.H @ (x if self.anchor is None else x - self.anchor) + self.h

    def as_quadric(self) -> tuple[FloatArray, FloatArray, float]:
        """``(P, q, s)`` with ``|H z + h|^2 - 1 = z^T P z - 2 q^T z + s`` (unanchored)."""
        c = self if self.anchor is None else self.pullback(np.eye(self.H.shape[1]), np.zeros(self.H.shape[1]))
        return c.H.T @ c.H, -c.H.T @ c.h, float(c.h @ c.h) - 1.0


def exact_residual(M: FloatArray, b: FloatArray, x: FloatArray) -> FloatArray:
    """``b - M x`` correctly rounded: computed in exact rational arithmetic from the floats.

    Each row is ``fsum`` of ``b_i`` and the exact products ``-m_ij x_j`` (each split error-free
    into two floats, :func:`_two_product`): ``math.fsum`` rounds the exact sum correctly, so this
    is the rational result rounded, without ``Fraction`` arithmetic.  Rows whose numbers are out
    of the range where the splitting is exact take the rational route.
    """
    xs = x.tolist()
    out = []
    for row, bi in zip(M.tolist(), b.tolist()):
        value = _fsum_residual(row, bi, xs)
        out.append(_fraction_residual(row, bi, xs) if value is None else value)
    return np.array(out, dtype=float)


def _fraction_residual(row: list[float], bi: float, xs: list[float]) -> float:
    """``bi - row . xs`` in exact rational arithmetic, rounded once."""
    fx = [Fraction(v) for v in xs]
    return float(Fraction(bi) - sum((Fraction(m) * xv for m, xv in zip(row, fx)), Fraction(0)))


#: Veltkamp's splitting constant for float64 (``2^27 + 1``)
_SPLIT = 134217729.0
#: the error-free product of two non-zero floats is exact when both lie in [2^-480, 2^480]:
#: the product's low part is then a normal float and the splitting does not overflow
_TWO_PRODUCT_LO, _TWO_PRODUCT_HI = 2.0**-480, 2.0**480


def _two_product(a: float, b: float) -> tuple[float, float]:
    """``(p, e)`` with ``p + e == a b`` exactly, ``p = fl(a b)`` (Dekker; Veltkamp's splitting)."""
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def _fsum_residual(row: list[float], bi: float, xs: list[float]) -> float | None:
    """``bi - row . xs`` correctly rounded by ``math.fsum`` of exact terms; ``None`` out of range."""
    if not _TWO_PRODUCT_HI > abs(bi):
        return None
    terms = [bi]
    for m, v in zip(row, xs):
        if m == 0.0 or v == 0.0:
            continue  # an exact zero term
        if m == 1.0:
            terms.append(-v)
            continue
        am, av = abs(m), abs(v)
        if not (_TWO_PRODUCT_LO <= am <= _TWO_PRODUCT_HI and _TWO_PRODUCT_LO <= av <= _TWO_PRODUCT_HI):
            return None
        p, e = _two_product(m, v)
        terms.append(-p)
        terms.append(-e)
    return math.fsum(terms) + 0.0  # + 0.0: an exact zero is +0.0, as the rational route gives


@dataclass(frozen=True)
class AffineEquality:
    """``{x | M x = b}``: what a flat set says in its flat directions.

    A flat ellipsoid ``E(c, Q)`` lies in ``{x | N^T (x - c) = 0}`` (``N`` the
    null space of ``Q``); a measurement whose noise set is flat gives
    ``N_v^T (y - v0 - C x) = 0``.  :class:`Constraint` drops these directions
    (a superset); intersections apply them exactly
    (:func:`setmem.closed_form.restrict_to_affine`).
    """

    M: FloatArray
    b: FloatArray
    #: ``|M x - b|`` a point of the flat set may show (its hull allowance and the rounding of ``b``)
    slack: float = 0.0

    @classmethod
    def of_ellipsoid(cls, E: Ellipsoid) -> AffineEquality | None:
        """The affine hull of a flat ``E``, or ``None`` if ``E`` is full-dimensional."""
        w, V = E.eig
        if w[0] > 0:  # no zero eigenvalue (they are >= 0, ascending): full-dimensional
            return None
        N = V[:, w == 0]
        if N.shape[1] == 0:
            return None
        slack = hull_error(E) + 2.0 * E.dim * EPS * float(np.abs(E.center).sum())
        return cls(N.T, N.T @ E.center, slack)

    @classmethod
    def of_measurement(cls, y: FloatArray, noise: Ellipsoid, C: FloatArray) -> AffineEquality | None:
        """``N_v^T (y - v0 - C x) = 0`` for a flat noise set, or ``None``."""
        w, V = noise.eig
        if w[0] > 0:  # a full-dimensional noise set
            return None
        N = V[:, w == 0]
        if N.shape[1] == 0:
            return None
        r = y - noise.center
        # rounding of b = N^T r (none for a point noise set centred at 0: N = I, r = y)
        exact = not np.any(noise.center) and np.all(np.count_nonzero(N, axis=0) == 1)
        rounding = 0.0 if exact else 2.0 * len(y) * EPS * float(np.abs(y).sum() + np.abs(noise.center).sum())
        return cls(N.T @ C, N.T @ r, flat_slack(noise) + rounding)


def flat_slack(E: Ellipsoid) -> float:
    """How far a point of a flat ``E`` may be off its computed hull (0 if ``E`` is full-dimensional).

    :func:`setmem._tolerances.hull_allowance` at the set's extent: the rounding
    of the centre and the offsets, and the eigen-solver's tilt over the size.
    """
    w = E.eig[0]
    kept = w[w > 0]
    if kept.size == len(w):
        return 0.0
    size = float(np.sqrt(w[-1]))
    cs = float(np.abs(E.center).max())
    tilt = hull_tilt(w[-1], float(kept.min()) if kept.size else 0.0, E.dim)
    return hull_allowance(size, cs, cs + size, tilt, size)


def hull_error(E: Ellipsoid) -> float:
    """How far the exact set of a flat ``E`` may be off its stored hull (``E.eig``); 0 if full-dimensional.

    A flat result of :mod:`setmem.affine` records its own bound (the
    accumulated rounding of the hulls it was cut from); a flat outer bound
    of the rounding guard (:data:`WITHIN_ALLOWANCE`) is within its hull
    allowance (:func:`flat_slack`) of the shape's hull; a set given by the
    user is its ``(c, Q)``, whose hull the eigen-solver tilts by
    :func:`~setmem._tolerances.hull_tilt`.  The last two add that tilt over the set's size.
    """
    stored = getattr(E, "_hull_error", None)
    if stored is not None and stored >= 0.0:
        return float(stored)
    w = E.eig[0]
    kept = w[w > 0]
    if kept.size == len(w):
        return 0.0
    size = float(np.sqrt(w[-1]))
    tilt = hull_tilt(w[-1], float(kept.min()) if kept.size else 0.0, E.dim)
    own = (tilt + 2.0 * E.dim * EPS) * size
    return own if stored is None else own + flat_slack(E)
