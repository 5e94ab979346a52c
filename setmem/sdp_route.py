"""The SDP route of every operation: whiten the image, solve the S-procedure, certify, fall back.

Every SDP-based outer bound is the image ``{T z + t | |H_k z + h_k| <= 1}``
of the feasible set of a few factored constraints.  :func:`sdp_outer_image`
poses it in a well-scaled frame (:func:`whitening_frame`), solves the
S-procedure SDP of that size (from the caller's :class:`~setmem.sdp.SDPProblems`),
turns the multipliers into a guaranteed ellipsoid in closed form
(:func:`certified_image`) and, when the solver does not certify optimality,
returns the closed-form answer with a :class:`~setmem.SolverFallbackWarning`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from ._guard import guarded
from ._tolerances import EPS, FOLD_EPS, KAPPA_ROUNDING, SINGULAR_RCOND, rank_tolerance
from ._validation import FloatArray
from .constraints import Constraint
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError, SolverFallbackWarning, warn_at_caller
from .sdp import ProblemSource

__all__ = ["ball_constraint", "certified_image", "sdp_outer_image", "whitening_frame"]

#: An almost-solved SDP is accepted when within this relative volume of the closed form.
ALMOST_RTOL = 1e-6


def whitening_frame(T: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """Whitening frame of the image ``T z``.

    With the SVD ``T = U diag(s) V^T`` (accurate for small singular values,
    unlike an eigen-decomposition of ``T T^T``) and ``U_r`` the directions
    with ``s`` above round-off, ``W = diag(1/s_r) U_r^T`` normalises the image
    to unit scale and ``B = U_r diag(s_r)`` maps back.

    Returns
    -------
    W, B, Ur : the frame and its basis
    Ud, s_dropped : basis of the dropped directions and their largest singular
        value (their extent per unit of ``|z|``; folded back in by the caller)
    """
    U, s, _ = np.linalg.svd(T, full_matrices=True)
    s_all = np.zeros(T.shape[0])
    s_all[: len(s)] = s
    keep = s_all > rank_tolerance(s_all[0] if len(s) else 0.0, max(T.shape))
    Ur, sr = U[:, keep], s_all[keep]
    Ud = U[:, ~keep]
    return (Ur / sr).T, Ur * sr, Ur, Ud, float(s_all[~keep].max(initial=0.0))


def _fold_in(Q: FloatArray, Ud: FloatArray, s_dropped: float, z_radius: float) -> FloatArray:
    """Add the dropped directions' extent ``s_dropped * z_radius`` back to ``Q``.

    The image is inside ``E_kept + (ball of radius rho in span(Ud))`` with
    orthogonal parts; ``(1 + eps') Q_kept + (1 + 1/eps') rho^2 Ud Ud^T``
    contains that sum (the gauges add up to at most 1) at a relative cost of
    ``eps'`` on the kept axes.
    """
    rho2 = (s_dropped * z_radius) ** 2
    if rho2 == 0.0 or Ud.shape[1] == 0:
        return Q
    return (1.0 + FOLD_EPS) * Q + (1.0 + 1.0 / FOLD_EPS) * rho2 * (Ud @ Ud.T)


def certified_image(
    T: FloatArray, constraints: Sequence[Constraint], tau: FloatArray
) -> tuple[FloatArray, FloatArray, float] | None:
    """The guaranteed ellipsoid ``T Z_tau`` of the S-procedure multipliers ``tau``.

    For any ``tau >= 0``, ``Z_tau = {z | sum_k tau_k (|H_k z + h_k|^2 - 1) <= 0}``
    contains every ``z`` meeting all constraints.  With ``F`` the stack of
    ``sqrt(tau_k) H_k`` and ``f`` that of ``sqrt(tau_k) h_k``, and the SVD
    ``F = U diag(S) V^T``, it is ``{z | |S V^T z + U_1^T f|^2 <= kappa}``,
    ``kappa = sum tau - |U_2^T f|^2`` (computed without cancellation).

    Returns
    -------
    (center, shape, kappa) in the image space, or ``None`` if ``F`` is rank
    deficient (``Z_tau`` unbounded).  ``kappa < 0`` proves the constraints
    have no common point.
    """
    w = np.sqrt(np.maximum(np.asarray(tau, dtype=float), 0.0))
    F = np.vstack([wk * c.H for wk, c in zip(w, constraints)])
    f = np.concatenate([wk * c.h for wk, c in zip(w, constraints)])
    m = F.shape[1]
    if F.shape[0] < m:
        return None
    U, S, Vt = np.linalg.svd(F, full_matrices=True)
    if S[-1] <= SINGULAR_RCOND * S[0]:
        return None
    g = U.T @ f
    kappa = float(np.sum(w**2) - g[m:] @ g[m:])
    # rounding allowance, so that the outer bound holds in floating point
    kappa_safe = kappa + KAPPA_ROUNDING * EPS * (float(np.sum(w**2)) + float(f @ f))
    z0 = -Vt.T @ (g[:m] / S)
    TW = T @ (Vt.T / S)
    return T @ z0, kappa_safe * (TW @ TW.T), kappa


def sdp_outer_image(
    T: FloatArray,
    t: FloatArray,
    constraints: Sequence[Constraint],
    fallback: Callable[[], Ellipsoid],
    problems: ProblemSource,
    fallback_name: str = "the closed form",
    z_radius: float = 1.0,
) -> Ellipsoid:
    """Outer ellipsoid of ``{T z + t | |H_k z + h_k| <= 1 for all k}`` by the S-procedure SDP.

    ``fallback()`` returns the closed-form answer (used, with a warning, when
    the solver does not certify optimality); ``problems`` supplies the SDP of
    each size; ``z_radius`` bounds ``|z|`` on the feasible set (sqrt of the
    number of unit-ball blocks).
    """
    W, B, basis, Ud, s_dropped = whitening_frame(T)
    r = W.shape[0]
    guard_basis: FloatArray | None = basis
    if r == T.shape[0] or s_dropped > 0:
        # full-dimensional, or the dropped directions are folded back in: guard everything
        guard_basis = None
    if r == 0:  # the image is a single point (up to the folded-in round-off)
        return guarded(t, _fold_in(np.zeros((len(t), len(t))), Ud, s_dropped, z_radius))
    Tn = W @ T
    res = problems.get(T.shape[1], r, len(constraints)).solve(Tn, [c.as_quadric() for c in constraints])
    cert = None if res.tau is None else certified_image(Tn, constraints, res.tau)
    if cert is not None and cert[2] < 0:
        raise EmptyIntersectionError(
            f"the sets do not intersect (S-procedure certificate kappa = {cert[2]:.3g})"
        )

    def image(y0: FloatArray, Sy: FloatArray) -> Ellipsoid:
        return guarded(t + B @ y0, _fold_in(B @ Sy @ B.T, Ud, s_dropped, z_radius), guard_basis)

    if res.optimal and cert is not None:
        return image(cert[0], cert[1])
    closed = fallback()  # may raise EmptyIntersectionError, which is then the answer
    if cert is not None and res.status == "optimal_inaccurate":
        # Any tau >= 0 gives a guaranteed bound.  Clarabel stops "almost
        # solved" when the optimum sits on the boundary tau_k = 0 (a redundant
        # set); the better of the two guaranteed answers is returned, with a
        # warning only if the SDP's is clearly worse than the closed form.
        candidate = image(cert[0], cert[1])
        if candidate.volume <= closed.volume * (1.0 + ALMOST_RTOL):
            return candidate if candidate.volume <= closed.volume else closed
    warn_at_caller(
        f"SDP status {res.status!r} is not certified optimal; using {fallback_name} instead",
        SolverFallbackWarning,
    )
    return closed


def ball_constraint(m: int, block: slice) -> Constraint:
    """``|u_block| <= 1`` as a constraint on ``z in R^m``; ``block`` a slice."""
    H = np.zeros((block.stop - block.start, m))
    H[:, block] = np.eye(block.stop - block.start)
    return Constraint(H, np.zeros(H.shape[0]))
