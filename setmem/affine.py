"""Exact sensors and flat sets: ``E ∩ {x | M x = b}``, guaranteed in floating point.

A flat noise set (an exact sensor) or a flat ellipsoid in an intersection is
applied as an affine equality (:class:`~setmem.constraints.AffineEquality`).
With ``E = {c + L u | |u| <= 1}``, ``A = M L`` and the minimum-norm solution
``u0`` of ``A u = b - M c``, the exact set is ``c + L (u0 + N w)``, ``N`` the
null space of ``A``, ``|w|^2 <= 1 - |u0|^2``.  In floating point every piece
of that formula is rounded; :func:`restrict_to_affine` computes it so that
the exact set stays inside the returned (flat) ellipsoid:

- the residual ``b - M c`` is computed exactly (rational arithmetic): far
  from the origin its rounding would otherwise dominate ``1 - |u0|^2``;
- the hull directions ``L N`` are projected onto the null space of ``M``, so
  the result's hull is parallel to the exact plane to rounding, and the
  shift this makes is covered;
- ``u0`` is known only to ``eps_u`` (rounding of ``A``, the hull allowances
  of flat inputs, divided by the smallest kept singular value of ``A``): the
  radius is padded, ``rho = sqrt(1 - max(|u0| - eps_u, 0)^2 ...) + eps_u``;
- the equality is judged inconsistent only when the residual exceeds those
  error bounds (scale-aware: conditioning and distance from the origin), not
  a fixed relative tolerance;
- the exact set's distance from the result's hull (the base's own hull error,
  amplified by a plane cutting that hull obliquely, plus rounding) is recorded
  as the result's hull error (:func:`~setmem.constraints.hull_error`) and
  inherited by later cuts; beyond the hull allowance of :meth:`Ellipsoid.gauge`
  the result is widened off its hull to a real thin axis instead.  Flat bases
  are intersected in the coordinates of their stored hull (:class:`HullFrame`),
  with each constraint relaxed by that error.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._tolerances import EPS, FLAT_KEEP, FOLD_EPS, K_ROUNDING, guard_delta, hull_allowance, rank_tolerance
from ._validation import FloatArray
from .constraints import AffineEquality, exact_residual, hull_error
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError

__all__ = ["HullFrame", "exact_residual", "hull_frame", "restrict_to_affine"]


def _slacks(E: Ellipsoid, eq: AffineEquality, nM: float) -> tuple[float, float]:
    """``(sets, data)``: the ``|M x - b|`` a point of both sets may show.

    ``sets``: the hull allowances of the flat sets (points of ``E`` and of the
    equality's set may lie that far off their computed hulls); ``data``: the
    rounding of a measurement ``y = fl(C x)`` of a point of ``E`` (used only to
    decide consistency: such data is not rejected).
    """
    size = float(np.sqrt(E.eig[0][-1]))
    reach = float(np.abs(E.center).max()) + size
    return eq.slack + nM * hull_error(E), 4.0 * E.dim * EPS * (nM * reach + float(np.abs(eq.b).max()))


def _point(E: Ellipsoid, rhs: FloatArray, slack: float) -> Ellipsoid:
    if float(np.linalg.norm(rhs)) > slack:
        raise EmptyIntersectionError("the point does not satisfy the equality constraint")
    return E


def _onto_plane(M: FloatArray, X: FloatArray) -> tuple[FloatArray, float]:
    """Columns of ``X`` projected onto the null space of ``M``, and the largest shift (2-norm)."""
    Ur, s, _ = np.linalg.svd(M.T, full_matrices=False)
    Y = Ur[:, s > rank_tolerance(s[0] if len(s) else 0.0, max(M.shape))]
    P = X - Y @ (Y.T @ X)
    return P, float(np.linalg.norm(X - P, 2)) if X.size else 0.0


def restrict_to_affine(E: Ellipsoid, eq: AffineEquality) -> Ellipsoid:
    """``E ∩ {x | M x = b}`` for an :class:`AffineEquality`: a flat ellipsoid containing the exact set.

    Raises
    ------
    EmptyIntersectionError
        If the plane misses ``E`` (or its affine hull) by more than the
        rounding of the data can explain.
    """
    M, b, c = eq.M, eq.b, E.center
    nM = float(np.linalg.norm(M))
    s_sets, s_data = _slacks(E, eq, nM)
    slack = s_sets + s_data
    rhs = exact_residual(M, b, c)
    L = E.outer_frame()
    if L.shape[1] == 0:
        return _point(E, rhs, slack)
    A = M @ L
    U, S, Vt = np.linalg.svd(A, full_matrices=True)
    dA = 2.0 * (L.shape[0] + 1) * EPS * nM * float(np.linalg.norm(L))  # rounding of A, and of its SVD
    rank = int(np.sum(S > max(rank_tolerance(S[0] if len(S) else 0.0, max(A.shape)), dA)))
    g = U.T @ rhs
    dropped = float(S[rank]) if rank < len(S) else 0.0
    if float(np.linalg.norm(g[rank:])) > slack + dA + dropped + 4.0 * EPS * float(np.linalg.norm(rhs)):
        raise EmptyIntersectionError("the affine constraint misses the set's affine hull")
    R = Vt[:rank].T

    def solve(r: FloatArray) -> FloatArray:
        return R @ ((U[:, :rank].T @ r) / S[:rank]) if rank else np.zeros(L.shape[1])

    u0 = solve(rhs)  # from the exact residual: off only by the rounding of A and of the solve
    nu = float(np.linalg.norm(u0))
    eps_u = (s_sets + 2.0 * dA * nu) / S[rank - 1] + 8.0 * EPS * nu if rank else 0.0
    if rank and nu - eps_u - s_data / S[rank - 1] > 1.0 + 8.0 * EPS:
        raise EmptyIntersectionError(f"the affine constraint misses the set (|u0|^2 - 1 = {nu * nu - 1:.3g})")
    rho = float(np.sqrt(max(1.0 - max(nu - eps_u, 0.0) ** 2, 0.0) + K_ROUNDING * EPS)) + eps_u
    x0 = c + L @ u0
    cs = max(float(np.abs(c).max()), float(np.abs(x0).max()))
    nL = float(np.linalg.norm(L, 2))
    # how far the exact set may be off the result's hull: off E's hull (inherited), the centre's
    # error in the kept directions of E (eps_u through L on the row space of A), the rounding of x0
    off = hull_error(E) + EPS * (float(np.linalg.norm(c)) + (L.shape[1] + 1) * nL * nu)
    LN, shift = _onto_plane(M, L @ Vt[rank:].T)
    if LN.shape[1] == 0:
        # a single point in exact arithmetic, known to eps_u in the coordinates u of E
        return _flat(x0, eps_u * L, _orthonormal(L), 0.0, cs, off)
    # the exact set's hull directions are those of L N; the projection moved them by <= shift,
    # and the centre is known to eps_u in the kept directions: both covered on the result's range
    # and, off it, by the hull error
    extra = (rho * shift + eps_u * nL) ** 2
    off += float(np.linalg.norm(L @ R, 2)) * eps_u + rho * shift + (L.shape[0] + 2) * EPS * rho * nL
    return _flat(x0, rho * LN, _orthonormal(LN), extra, cs, off)


def _flat(
    center: FloatArray, F: FloatArray, basis: FloatArray, extra: float, cs: float, off: float
) -> Ellipsoid:
    """``E(center, F F^T + (extra + guard) B B^T)`` on the range ``B`` (orthonormal), with its eigenpairs.

    The eigen-decomposition is taken in the coordinates of ``B`` and mapped
    back, so the result's affine hull is ``center + range(B)`` to rounding: an
    ``eigh`` of the assembled (flat, possibly thin) shape would tilt it by
    ``eps * cond``, and flat sets cut from it would inherit that tilt.
    ``off`` bounds the exact set's distance from that hull: recorded as the
    result's :func:`~setmem.constraints.hull_error` when it is within ``FLAT_KEEP`` of the
    hull allowance of :meth:`Ellipsoid.gauge`; otherwise the result is widened
    off its hull (:func:`_widened`), since a flat set could not contain it.
    """
    d, k = basis.shape
    G = basis.T @ F
    Qb = G @ G.T
    guard = guard_delta(d, float(np.trace(Qb)) + k * extra, cs)
    Qb[np.diag_indices(k)] += extra + guard
    wb, Vb = np.linalg.eigh(Qb)
    Vfull = np.linalg.svd(basis, full_matrices=True)[0] if k else np.eye(d)
    null = Vfull[:, k:]
    BV = basis @ Vb
    wb = np.maximum(wb, 0.0)
    size = float(np.sqrt(wb[-1])) if k else 0.0
    c_max = float(np.abs(center).max())
    if off > FLAT_KEEP * hull_allowance(size, c_max, max(c_max - size, 0.0), 0.0, 0.0):
        return _widened(center, wb, BV, null, off)
    V = np.hstack([null, BV])
    w = np.concatenate([np.zeros(d - k), wb])
    Q = (BV * wb) @ BV.T
    out = Ellipsoid._trusted(center.copy(), Q, eig=(w, V))
    object.__setattr__(out, "_hull_error", off)
    return out


def _widened(center: FloatArray, wb: FloatArray, BV: FloatArray, null: FloatArray, off: float) -> Ellipsoid:
    """A full-dimensional ellipsoid containing every point within ``off`` of ``E(center, BV diag(wb) BV^T)``.

    ``(1 + a) Q + s2 P`` (``P`` the projector off the hull) contains the points
    ``p + e``, ``p`` in the flat set and ``|e| <= off`` orthogonal to it, when
    ``a = off^2 / (s2 - off^2)``; ``s2`` is ``off^2 / FOLD_EPS`` (so ``a ~ FOLD_EPS``)
    or more, to be a real axis above the rank tolerance of the result.
    """
    d = len(center)
    s2 = max(off * off * (1.0 + 1.0 / FOLD_EPS), 4.0 * rank_tolerance(float(wb.max(initial=0.0)), d))
    a = off * off / (s2 - off * off)
    w = np.concatenate([np.full(null.shape[1], s2), (1.0 + a) * wb])
    w = np.maximum(w, 4.0 * rank_tolerance(float(w.max()), d))
    V = np.hstack([null, BV])
    order = np.argsort(w, kind="stable")
    w, V = w[order], V[:, order]
    return Ellipsoid._trusted(center.copy(), (V * w) @ V.T, eig=(w, V))


def _orthonormal(M: FloatArray) -> FloatArray:
    """An orthonormal basis of the column space of ``M`` (``(n, k)``)."""
    if M.shape[1] == 0:
        return M
    U, S, _ = np.linalg.svd(M, full_matrices=False)
    return U[:, S > rank_tolerance(S[0], max(M.shape))]


@dataclass(frozen=True)
class HullFrame:
    """The coordinates ``x = center + basis xi`` of a flat set's stored affine hull.

    ``ball`` is the set in those coordinates (full-dimensional, its axes padded
    by the eigen-solver's error like :meth:`Ellipsoid.outer_frame`).
    """

    base: Ellipsoid
    center: FloatArray
    basis: FloatArray
    ball: Ellipsoid

    def embed(self, R: Ellipsoid) -> Ellipsoid:
        """``center + basis R``, flat, with the eigenpairs mapped from ``R``'s: its hull is this frame's."""
        w, V = R.eig
        F = self.basis @ (V * np.sqrt(w))
        cs = max(float(np.abs(self.center).max()), float(np.abs(R.center).max()))
        # the stored hull is kept; the exact set is off it by the base's error and the centre's rounding
        off = hull_error(self.base) + EPS * (
            float(np.linalg.norm(self.center)) + (self.basis.shape[1] + 1) * float(np.linalg.norm(R.center))
        )
        return _flat(self.center + self.basis @ R.center, F, self.basis, 0.0, cs, off)


def hull_frame(E: Ellipsoid) -> HullFrame:
    """:class:`HullFrame` of a flat ``E`` (rank ``r``, ``0 < r < d``)."""
    w, V = E.eig
    keep = w > 0
    wk = w[keep] + rank_tolerance(w[-1], E.dim)
    ball = Ellipsoid._trusted(np.zeros(len(wk)), np.diag(wk), eig=(wk, np.eye(len(wk))))
    return HullFrame(E, E.center, V[:, keep], ball)
