"""Closed-form outer ellipsoids: the classic one-parameter families.

Minkowski sum (Schweppe; Kurzhanski & Valyi; Maksarov & Norton).  For every
``p > 0``

.. math::  E(c_1 + c_2,\\; (1 + 1/p) Q_1 + (1 + p) Q_2) \\supseteq E_1 + E_2 .

The trace-optimal parameter is ``p = sqrt(tr Q1 / tr Q2)``.  The
determinant-optimal one minimises ``log det Q(p)``; with ``lambda_j`` the
generalised eigenvalues of ``(Q1, Q2)``,
``log det Q(p) = n log(1+p) - n log p + sum_j log(lambda_j + p) + const``,
whose minimiser is the positive root of ``sum_j 1/(lambda_j+p) = n/(p(1+p))``
and lies in ``[sqrt(lambda_min), sqrt(lambda_max)]``.

Intersection (Schweppe; Fogel & Huang; Kahan).  For a base ellipsoid ``E``
and a quadric ``{x | x^T P x - 2 b^T x + beta <= 1}`` (another ellipsoid, or a
measurement strip), every convex combination of the two inequalities,
``lambda in [0, 1]``, is an ellipsoid containing the intersection:
``X = (1-lambda) P_E + lambda P``, ``c = X^-1((1-lambda) b_E + lambda b)``,
``k = 1 - (1-lambda) beta_E - lambda beta + c^T X c``, ``Q = k X^-1``.  A
``k <= 0`` proves the intersection empty.  We compute in the base's own
coordinates ``x = c_E + L u`` (``Q_E = L L^T``), where ``E`` is the unit ball
and the quadric is diagonalised, so each ``lambda`` costs ``O(n)`` and a flat
base (a point, a segment) is handled exactly.  The scalar parameter is found
by a vectorised zooming grid search (``k`` is convex in ``lambda``; the
volume and trace objectives are unimodal in the cases we test against dense
scans).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ._guard import guarded, guarded_sum
from ._linalg import eigh, eigvalsh, svd_full
from ._tolerances import EPS, K_ROUNDING, POINT_MEMBERSHIP_TOL, STRIP_LAMBDA_GAP
from ._validation import FloatArray, check_method
from ._zoom import _zoom_fast, _zoom_minimize
from .affine import restrict_to_affine
from .constraints import Constraint
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError

__all__ = ["CRITERIA", "intersection_pair", "minkowski_pair", "minkowski_parameter", "restrict_to_affine"]

#: Parameter choices of the closed-form families: determinant- or trace-optimal.
CRITERIA = ("volume", "trace")
#: a shape is used to whiten the other when its eigenvalue ratio exceeds this
_WHITEN_RCOND = 1e-12


#: objectives are evaluated column by column (``r`` vector operations on the grid, sums in index
#: order as numpy's short reductions add them) up to this rank, as one ``(m, r)`` array beyond
_COLUMNS_MAX = 4


# ----------------------------------------------------------------------------
# Minkowski sum
def minkowski_parameter(Q1: FloatArray, Q2: FloatArray, criterion: str = "volume") -> float:
    """Optimal ``p`` of the family ``(1+1/p) Q1 + (1+p) Q2`` (both shapes non-zero)."""
    check_method(criterion, CRITERIA, "criterion")
    t1, t2 = float(Q1.trace()), float(Q2.trace())
    if criterion == "trace":
        return np.sqrt(t1 / t2)
    return _volume_parameter(Q1, Q2, t1, t2)


def _volume_parameter(Q1: FloatArray, Q2: FloatArray, t1: float, t2: float) -> float:
    """:func:`minkowski_parameter` for ``"volume"``, the traces given."""
    n = Q1.shape[0]
    w2, V2 = eigh(Q2)
    # whiten by a well-conditioned shape; the family is symmetric under
    # (Q1, Q2, p) -> (Q2, Q1, 1/p), so either one will do (decided once: no recursion)
    if w2[0] > _WHITEN_RCOND * w2[-1]:
        lam, swapped = _generalised_eigenvalues(Q1, w2, V2), False
    else:
        w1, V1 = eigh(Q1)
        if w1[0] > _WHITEN_RCOND * w1[-1]:
            lam, swapped = _generalised_eigenvalues(Q2, w1, V1), True
        else:
            return _minkowski_singular(Q1, Q2, np.sqrt(t1 / t2))
    lam_max = max(float(lam[-1]), 1e-300)
    lo = np.log(np.sqrt(max(float(lam[0]), 1e-18 * lam_max))) - 0.1
    hi = np.log(np.sqrt(lam_max)) + 0.1
    log, exp, log1p = np.log, np.exp, np.log1p
    if n <= _COLUMNS_MAX:
        cols = range(1, n)

        def logdet(logp: FloatArray) -> tuple[FloatArray, None]:
            p = exp(logp)
            terms = log(lam + p[:, None])
            acc = terms[:, 0] + terms[:, 1] if n > 1 else terms[:, 0] + 0.0
            for j in cols[1:]:
                acc += terms[:, j]
            acc += n * (log1p(p) - logp)
            return acc, None

    else:

        def logdet(logp: FloatArray) -> tuple[FloatArray, None]:
            p = np.exp(logp)[:, None]
            return np.sum(np.log(lam + p), axis=1) + n * (np.log1p(p[:, 0]) - logp), None

    logp, _ = _zoom_fast(logdet, lo, hi)
    return float(np.exp(-logp if swapped else logp))


def _generalised_eigenvalues(Q1: FloatArray, w2: FloatArray, V2: FloatArray) -> FloatArray:
    """Eigenvalues of ``Q2^{-1/2} Q1 Q2^{-1/2}`` (ascending, clipped at 0)."""
    W = V2 / np.sqrt(w2)
    return np.maximum(eigvalsh(W.T @ Q1 @ W), 0.0)


def _minkowski_singular(Q1: FloatArray, Q2: FloatArray, p_trace: float) -> float:
    """Both shapes singular: minimise ``log det Q(p)`` directly (stacked slogdet)."""

    def logdet(logp: FloatArray) -> FloatArray:
        p = np.exp(logp)[:, None, None]
        sign, val = np.linalg.slogdet((1.0 + 1.0 / p) * Q1 + (1.0 + p) * Q2)
        return np.where(sign > 0, val, np.inf)

    c = np.log(p_trace)
    logp, v = _zoom_minimize(logdet, c - 12.0, c + 12.0)
    return float(np.exp(logp)) if np.isfinite(v) else p_trace  # flat sum: volume is 0 for all p


def minkowski_pair(E1: Ellipsoid, E2: Ellipsoid, criterion: str = "volume") -> Ellipsoid:
    """Outer ellipsoid of ``E1 + E2`` from the closed-form family (see module doc)."""
    c = E1.center + E2.center
    Q1, Q2 = E1.shape, E2.shape
    t1, t2 = Q1.trace(), Q2.trace()  # PSD: a zero trace is a point
    cs = max(map(abs, E1.center.tolist() + E2.center.tolist()))  # plain floats: faster for d <= 3
    if t1 == 0.0 or t2 == 0.0:  # a point summand: the sum is exact, up to the rounding of c
        F = E1 if t2 == 0.0 else E2
        return guarded_sum(c, F.shape, F.outer_frame(), cs)
    if not (_MODERATE_LO < t1 < _MODERATE_HI and _MODERATE_LO < t2 < _MODERATE_HI and cs < _MODERATE_HI):
        with np.errstate(over="ignore", invalid="ignore"):  # guarded() reports overflow
            return _sum_member(c, Q1, Q2, t1, t2, cs, criterion)
    return _sum_member(c, Q1, Q2, t1, t2, cs, criterion)


#: traces and centres within these bounds cannot overflow in :func:`minkowski_pair` (the
#: parameter's range is at most their ratio times 1e12): it runs without ``np.errstate``
_MODERATE_LO, _MODERATE_HI = 1e-100, 1e100


def _sum_member(
    c: FloatArray, Q1: FloatArray, Q2: FloatArray, t1: float, t2: float, cs: float, criterion: str
) -> Ellipsoid:
    """The family's member of :func:`minkowski_pair` (non-point summands), guarded."""
    if criterion == "trace":
        p = (t1 / t2) ** 0.5
    else:
        check_method(criterion, CRITERIA, "criterion")
        p = _volume_parameter(Q1, Q2, float(t1), float(t2))
    a, b = 1.0 + 1.0 / p, 1.0 + p
    # a Q1 + b Q2 is exactly symmetric (entrywise operations on symmetric matrices)
    S = a * Q1 + b * Q2
    return guarded(c, S, trace=a * t1 + b * t2, fresh=True, center_scale=cs, symmetric=True)


# ----------------------------------------------------------------------------
# Intersection
class _Pencil:
    """The Fogel-Huang family of ``E ∩ other`` in the base frame ``x = c + M u'`` (:func:`intersection_pair`).

    With ``x_j = 1 + lambda (gam_j - 1)`` the family member for ``lambda`` has
    centre ``-lambda sg_j / x_j``, shape ``k diag(1/x)`` and
    ``k = 1 - lambda h_perp2 - lambda (1 - lambda) sum_j g2_j / x_j``.  ``x`` is
    evaluated as ``1 + lambda gm1`` (``gm1`` rounded: absolute error ``eps``) unless
    ``accurate``, then as ``(1 - lambda) + lambda gam``: two non-negative terms, so
    relative error ``2 eps`` even where ``x_j`` is tiny (``lambda -> 1``, ``gam_j << eps``).

    (A plain slotted class: built once per intersection, it is on the filter's hot path.)
    """

    __slots__ = ("M", "accurate", "g2", "gam", "gm1", "h_perp2", "lam_hi", "r", "rows", "sg")

    def __init__(
        self,
        r: int,
        gm1: FloatArray,  # gam - 1, gam = S^2 padded to r
        g2: FloatArray,
        sg: FloatArray,
        h_perp2: float,
        M: FloatArray,  # x = c + M u'
        lam_hi: float,
        gam: FloatArray,
        rows: int,  # of the constraint
        accurate: bool = False,
    ) -> None:
        self.r, self.gm1, self.g2, self.sg, self.h_perp2 = r, gm1, g2, sg, h_perp2
        self.M, self.lam_hi, self.gam, self.rows, self.accurate = M, lam_hi, gam, rows, accurate

    def made_accurate(self) -> _Pencil:
        """This pencil with ``x`` evaluated accurately (``accurate=True``)."""
        return _Pencil(
            self.r, self.gm1, self.g2, self.sg, self.h_perp2, self.M, self.lam_hi, self.gam, self.rows, True
        )

    @classmethod
    def of(cls, L: FloatArray, cu: Constraint) -> _Pencil:
        """The pencil of the base frame ``L`` and the pulled-back constraint ``|H_u u + h_u| <= 1``."""
        r = L.shape[1]
        U, S, Vt = svd_full(cu.H)
        g_all = U.T @ cu.h
        p = len(S)  # = min(rows, r): H_u is (rows, r)
        if p == r:
            gam = S**2
            g = g_all[:p]
            sg = S * g
        else:
            gam = np.zeros(r)
            gam[:p] = S**2
            g = np.zeros(r)
            g[:p] = g_all[:p]
            sg = np.zeros(r)
            sg[:p] = S * g[:p]
        gm1 = gam - 1.0
        # X(1) = diag(gam) is singular for a strip, or for a constraint so wide in a direction that
        # gam_j - 1 rounds to -1 (gam_j < eps / 2): stay just inside lambda < 1 then (x_j = 0 at 1)
        lam_hi = 1.0 if float(gm1.min()) > -1.0 else 1.0 - STRIP_LAMBDA_GAP
        rest = g_all[p:]
        h_perp2 = float(rest @ rest) if len(rest) else 0.0
        return cls(r, gm1, g**2, sg, h_perp2, L @ Vt.T, lam_hi, gam, cu.H.shape[0])

    def slab_misses_ball(self) -> bool:
        """A one-row constraint ``|a^T u + h| <= 1`` misses the unit ball beyond rounding: ``|h| - |a| > 1``.

        (``min_{|u| <= 1} |a^T u + h| = max(|h| - |a|, 0)``; here ``|a|^2 = gam_1``, ``h^2 = g2_1``.)
        Exact where ``k``'s negative dip near ``lambda = 1`` is too narrow for the grid.
        """
        if self.rows != 1 or self.r == 0:
            return False
        h, a = float(np.sqrt(self.g2[0])), float(np.sqrt(self.gam[0]))
        return h - a - 1.0 > 4.0 * EPS * (h + a + 1.0)

    def x(self, lams: FloatArray) -> FloatArray:
        """``x_j = 1 + lambda (gam_j - 1)`` for each ``lambda`` of ``lams`` (shape ``(m,)``): ``(m, r)``."""
        lc = lams[:, None]
        return (1.0 - lc) + lc * self.gam if self.accurate else 1.0 + lc * self.gm1

    def objective(self, criterion: str, seen_negative: list[float]) -> Callable[[FloatArray], FloatArray]:
        """``log volume`` or ``log trace`` of the members (vectorised over ``lambda``); ``k < 0`` noted."""
        values = self.values(criterion)

        def objective(lams: FloatArray) -> FloatArray:
            vals, k = values(lams)
            k_min = k.min()
            if k_min < 0:
                seen_negative.append(float(k_min))
            return vals

        return objective

    def values(self, criterion: str) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
        """``lams -> (objective, k)``: :meth:`objective` without the notes, entry by entry in ``lams``.

        Up to rank ``_COLUMNS_MAX`` the ``(m, r)`` arrays are handled a column at a time: the same
        operations on the same numbers (numpy sums and multiplies a short axis in index order).
        """
        r, g2, h_perp2 = self.r, self.g2, self.h_perp2
        omega = (self.M**2).sum(axis=0) if criterion == "trace" else None  # |L V e_j|^2
        if r > _COLUMNS_MAX:
            return self._values_2d(omega)
        log, inf, where, kmin = np.log, np.inf, np.where, np.minimum.reduce
        coef = (self.gam if self.accurate else self.gm1).tolist()
        g2s = g2.tolist()
        oms = None if omega is None else omega.tolist()
        accurate = self.accurate

        def values(lams: FloatArray) -> tuple[FloatArray, FloatArray]:
            one_minus = 1.0 - lams
            x = [(one_minus + lams * a) if accurate else (1.0 + lams * a) for a in coef]
            s = g2s[0] / x[0]
            for j in range(1, r):
                s = s + g2s[j] / x[j]
            # h_perp2 = 0 (a constraint of full rank): 0 + t = t, as t = (1 - lambda) s is never -0.0
            k = 1.0 - lams * ((h_perp2 + one_minus * s) if h_perp2 else one_minus * s)
            # k <= 0: not an ellipsoid, +inf
            logk = log(k) if kmin(k) > 0 else log(where(k > 0, k, inf))
            if oms is None:
                prod = x[0]
                for j in range(1, r):
                    prod = prod * x[j]
                return r * logk - log(prod), k
            t = oms[0] / x[0]
            for j in range(1, r):
                t = t + oms[j] / x[j]
            return logk + log(t), k

        return values

    def _values_2d(self, omega: FloatArray | None) -> Callable[[FloatArray], tuple[FloatArray, FloatArray]]:
        """:meth:`values` on ``(m, r)`` arrays (ranks above ``_COLUMNS_MAX``)."""
        r, g2, h_perp2 = self.r, self.g2, self.h_perp2

        def values(lams: FloatArray) -> tuple[FloatArray, FloatArray]:
            x = self.x(lams)  # eigenvalues of X(lambda) > 0, shape (m, r)
            k = 1.0 - lams * (h_perp2 + (1.0 - lams) * (g2 / x).sum(axis=1))
            logk = np.log(np.where(k > 0, k, np.inf))  # k <= 0: not an ellipsoid, +inf
            if omega is None:
                return r * logk - np.log(x.prod(axis=1)), k
            return logk + np.log((omega / x).sum(axis=1)), k

        return values

    def member(self, lam: float) -> tuple[FloatArray, FloatArray]:
        """``(M u_c, shape)`` of the member ``lambda``, ``k`` inflated by its rounding bound."""
        x = ((1.0 - lam) + lam * self.gam) if self.accurate else (1.0 + lam * self.gm1)
        s = float((self.g2 / x).sum())
        k = 1.0 - lam * self.h_perp2 - lam * (1.0 - lam) * s
        # inflate k by a bound on its rounding error so the guarantee holds in floating point
        k += K_ROUNDING * EPS * (1.0 + lam * self.h_perp2 + lam * s)
        uc = -lam * self.sg / x
        M = self.M
        return M @ uc, (M * (k / x)) @ M.T


def intersection_pair(E: Ellipsoid, other: Ellipsoid | Constraint, criterion: str = "volume") -> Ellipsoid:
    r"""Outer ellipsoid of ``E ∩ other`` from the Fogel-Huang family.

    Parameters
    ----------
    E : Ellipsoid
        Base set (bounded; may be flat).
    other : Ellipsoid or Constraint
        Second set; a :class:`~setmem.constraints.Constraint` may be unbounded (a strip).
    criterion : {"volume", "trace"}

    Raises
    ------
    EmptyIntersectionError
        When some member of the family has ``k < 0`` (a proof of emptiness).

    Notes
    -----
    In the base frame ``x = c + L u`` the other set is ``|H_u u + h_u| <= 1``;
    with the SVD ``H_u = U diag(S) V^T``, ``g = U^T h_u`` and ``x_j = 1 - lambda
    + lambda S_j^2``, the family member for ``lambda`` has, in the frame
    ``u' = V^T u``, centre ``-lambda S_j g_j / x_j``, shape ``k diag(1/x)`` and

    .. math:: k(\lambda) = 1 - \lambda |h_\perp|^2 - \lambda (1-\lambda) \sum_j g_j^2 / x_j,

    a form without cancellation (``h_perp``: the part of ``g`` beyond the
    rank of ``H_u``).  Working with the SVD of the factor rather than the
    quadratic form keeps thin sets accurate.
    """
    check_method(criterion, CRITERIA, "criterion")
    con = other if isinstance(other, Constraint) else Constraint.from_ellipsoid(other)
    L = E.outer_frame()  # x = c + L u, u in the unit ball of R^r
    if L.shape[1] == 0:  # the base is a point: it is its own intersection, if it is in
        off = con.offset_at(E.center)
        if off @ off > 1.0 + POINT_MEMBERSHIP_TOL:
            raise EmptyIntersectionError("the sets do not intersect (the point lies outside)")
        return E
    pencil = _Pencil.of(L, con.pullback(L, E.center))
    seen_negative: list[float] = []
    # Both objectives fall to -inf where k -> 0+, so when the sets are disjoint
    # (k < 0 on a sub-interval, k being convex) the zoom runs into that interval.
    lam, v = _zoom_fast(pencil.values(criterion), 0.0, pencil.lam_hi, seen_negative)
    if seen_negative:
        # 1 + lambda (gam - 1) drops a gam_j below eps / 2 (a strip far wider than the base), and near
        # lambda = 1 that x_j is then far too small, k far too low: the proof is redone with x accurate
        # (accepted results are unchanged; only such false proofs become an outer bound)
        pencil, seen_negative = pencil.made_accurate(), []
        lam, v = _zoom_fast(pencil.values(criterion), 0.0, pencil.lam_hi, seen_negative)
        if pencil.slab_misses_ball():
            raise EmptyIntersectionError("the sets do not intersect (the strip misses the set)")
    if seen_negative:
        raise EmptyIntersectionError(
            f"the sets do not intersect (certificate k = {min(seen_negative):.3g} < 0)"
        )
    if not np.isfinite(v):  # only a single point in common: k == 0 at the optimum
        lam = 0.0
    offset, shape = pencil.member(lam)
    basis = None if pencil.r == E.dim else E.eig[1][:, E.eig[0] > 0]
    return guarded(E.center + offset, shape, basis)
