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

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ._guard import guarded
from ._tolerances import EPS, FOLD_EPS, KAPPA_ROUNDING, SINGULAR_RCOND, rank_tolerance
from ._validation import FloatArray
from .constraints import Constraint
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError, SolverFallbackWarning, warn_at_caller
from .sdp import ProblemSource, SolvableSDP
from .sdp_problem import Quadric, SDPResult

__all__ = [
    "Framed",
    "ball_constraint",
    "certified_image",
    "conditioned_solve",
    "sdp_outer_image",
    "whitening_frame",
]

#: An almost-solved SDP is accepted when within this relative volume of the closed form.
ALMOST_RTOL = 1e-6
#: Solves per SDP at most: the first as posed (or in the frame of ``tau = 1``), then in that
#: of the last iterate.
MAX_ROUNDS = 3
#: Constraint factors differing in norm by more than this are first solved in the frame of ``tau = 1``.
FRAME_SWITCH = 1e3
#: Multipliers a frame is built from are raised to this fraction of the largest (``Z_tau`` bounded).
FRAME_FLOOR = 1e-6
#: A frame whose factors have ``s_min <= FRAME_RCOND * s_max`` is not used.
FRAME_RCOND = 1e-13
#: Safety factor of the bound on the rounding of constraints pulled back into a frame.
PULLBACK_ROUNDING = 4.0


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
    T: FloatArray,
    constraints: Sequence[Constraint],
    tau: FloatArray,
    slack: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, float] | None:
    """The guaranteed ellipsoid ``T Z_tau`` of the S-procedure multipliers ``tau``.

    For any ``tau >= 0``, ``Z_tau = {z | sum_k tau_k (|H_k z + h_k|^2 - (1 + e_k)^2) <= 0}``
    contains every ``z`` meeting all constraints ``|H_k z + h_k| <= 1 + e_k``
    (``e = slack``, default 0: the rounding of constraints computed in a
    frame, see :class:`Framed`).  With ``F`` the stack of ``sqrt(tau_k) H_k``
    and ``f`` that of ``sqrt(tau_k) h_k``, and the SVD ``F = U diag(S) V^T``,
    it is ``{z | |S V^T z + U_1^T f|^2 <= kappa}``,
    ``kappa = sum tau_k (1 + e_k)^2 - |U_2^T f|^2`` (computed without cancellation).

    Returns
    -------
    (center, shape, kappa) in the image space, or ``None`` if ``F`` is rank
    deficient (``Z_tau`` unbounded); ``kappa`` includes its rounding
    allowance, so ``kappa < 0`` proves the constraints have no common point.
    """
    tau = np.maximum(np.asarray(tau, dtype=float), 0.0)
    w = np.sqrt(tau)
    F = np.vstack([wk * c.H for wk, c in zip(w, constraints)])
    f = np.concatenate([wk * _offset(c) for wk, c in zip(w, constraints)])
    m = F.shape[1]
    if F.shape[0] < m:
        return None
    U, S, Vt = np.linalg.svd(F, full_matrices=True)
    if not S[-1] > SINGULAR_RCOND * S[0]:
        return None
    g = U.T @ f
    rhs = float(np.sum(tau) if slack is None else tau @ (1.0 + slack) ** 2)
    kappa = rhs - float(g[m:] @ g[m:])
    # rounding allowance, so that the outer bound holds in floating point
    kappa_safe = kappa + KAPPA_ROUNDING * EPS * (rhs + float(f @ f))
    z0 = -Vt.T @ (g[:m] / S)
    TW = T @ (Vt.T / S)
    return T @ z0, kappa_safe * (TW @ TW.T), kappa_safe


def _offset(c: Constraint) -> FloatArray:
    """``h`` of ``c`` as an unanchored constraint (``H z + h``)."""
    return c.h if c.anchor is None else c.h - c.H @ c.anchor


@dataclass(frozen=True)
class Framed:
    """The outer-image problem in a frame ``w``: the image ``T w + y0`` of
    ``{w | |H_k w + h_k| <= 1 + slack_k for all k}``.

    :meth:`reframed` moves to the frame ``w = w0 + N v`` where the S-procedure
    ellipsoid ``Z_tau0`` of a guess ``tau0`` is the unit ball, pulling the
    constraints back (they stay the same functions of the point, so the
    multipliers of every frame are the same numbers).  ``slack_k`` bounds the
    rounding of the pulled-back ``|H_k w + h_k|`` on the unit ball of every
    frame so far, and :func:`certified_image` relaxes the constraints by it:
    the certificate in a frame stays guaranteed.  ``solver_T`` is ``T`` with
    orthonormal rows (same image up to a linear map), for the solver.
    """

    T: FloatArray
    y0: FloatArray
    constraints: tuple[Constraint, ...]
    slack: FloatArray
    solver_T: FloatArray

    @classmethod
    def identity(cls, T: FloatArray, constraints: Sequence[Constraint]) -> Framed:
        return cls(T, np.zeros(T.shape[0]), tuple(constraints), np.zeros(len(constraints)), T)

    def reframed(self, tau0: FloatArray) -> tuple[Framed, list[Quadric], FloatArray | None] | None:
        """``(the problem in the frame of Z_tau0, its solver quadrics, alpha)``, or ``None``.

        The quadrics are the constraints scaled by ``alpha_k = tau0_k / kappa0``,
        so that ``sum_k alpha_k f_k = |v|^2 - 1``: at ``tau0`` every block of
        the LMI is of unit scale, and a solution ``tau_v`` is ``alpha * tau_v``.
        ``None`` if ``Z_tau0`` is unbounded, flat or empty.
        """
        w = np.sqrt(tau0)
        F = np.vstack([wk * c.H for wk, c in zip(w, self.constraints)])
        f = np.concatenate([wk * _offset(c) for wk, c in zip(w, self.constraints)])
        m = F.shape[1]
        if F.shape[0] < m or not (np.all(np.isfinite(F)) and np.all(np.isfinite(f))):
            return None
        U, S, Vt = np.linalg.svd(F, full_matrices=True)
        g = U.T @ f
        kappa = float(np.sum(tau0) - g[m:] @ g[m:])
        if not (S[-1] > FRAME_RCOND * S[0] and kappa > 0.0):
            return None
        w0 = -Vt.T @ (g[:m] / S)
        N = Vt.T * (math.sqrt(kappa) / S)
        T = self.T @ N
        _, sy, Vy = np.linalg.svd(T, full_matrices=False)
        if not sy[-1] > FRAME_RCOND * sy[0]:
            return None
        cons = tuple(c.pullback(N, w0) for c in self.constraints)
        n_N, n_w0 = float(np.linalg.norm(N)), float(np.linalg.norm(w0))
        slack = self.slack + np.array(
            [_pullback_rounding(c, n_N, n_w0, m) for c in self.constraints], dtype=float
        )
        alpha = tau0 / kappa
        quadrics: list[Quadric] = []
        for a, c in zip(alpha, cons):
            P, q, sk = c.as_quadric()
            quadrics.append((a * P, a * q, a * sk))
        return Framed(T, self.y0 + self.T @ w0, cons, slack, Vy), quadrics, alpha

    def certificate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, float] | None:
        """:func:`certified_image` in this frame, centre in the original image coordinates."""
        cert = certified_image(self.T, self.constraints, tau, self.slack)
        return None if cert is None else (self.y0 + cert[0], cert[1], cert[2])


def _pullback_rounding(c: Constraint, n_N: float, n_w0: float, m: int) -> float:
    """Bound on the rounding of ``|H (w0 + N v - a) + h|`` computed as ``(H N) v + (H (w0 - a) + h)``.

    For ``|v| <= 1``: ``(m + 2) eps`` per inner product (with a safety factor).
    """
    anchor = 0.0 if c.anchor is None else float(np.linalg.norm(c.anchor))
    nH = float(np.linalg.norm(c.H))
    return PULLBACK_ROUNDING * (m + 2) * EPS * (nH * (n_N + n_w0 + anchor) + float(np.linalg.norm(c.h)))


def conditioned_solve(
    problem: SolvableSDP, T: FloatArray, constraints: Sequence[Constraint]
) -> tuple[SDPResult, Framed]:
    """Solve the S-procedure SDP in the frame of a guess of the multipliers, refined until solved.

    Interior-point solvers stall (``NumericalError``, ``InsufficientProgress``)
    on data spanning many orders of magnitude: a near-exact sensor's strip
    (``|H| ~ 1e7``) next to unit balls, or nearly tangent sets whose common
    part is a tiny cap (multipliers ~1e4).  The problem is the same in every
    affine frame and for every positive scaling of the constraints, so it is
    posed where the S-procedure ellipsoid ``Z_tau0`` of a guess ``tau0`` is
    the unit ball (:meth:`Framed.reframed`): first the data as they are or,
    when the constraint factors differ in scale by more than ``FRAME_SWITCH``,
    in the frame of ``tau0 = 1`` (which resolves thin strips); then, while
    the solve is not certified optimal, in the frame of the multipliers of
    the solver's last iterate (near the optimum: this resolves tangent
    sets), at most ``MAX_ROUNDS`` solves.

    Returns the result (multipliers of the constraints) and the frame to
    certify it in (:meth:`Framed.certificate`).
    """
    base = Framed.identity(T, constraints)
    norms = [float(np.linalg.norm(c.H)) for c in constraints]
    step = None
    if max(norms) > FRAME_SWITCH * min(norms):
        step = base.reframed(np.ones(len(constraints)))
    if step is None:  # well-scaled data (or no usable frame): as they are
        step = base, [c.as_quadric() for c in constraints], None
    best: tuple[SDPResult, Framed] | None = None
    for _ in range(MAX_ROUNDS):
        framed, quadrics, alpha = step
        res = problem.solve(framed.solver_T, quadrics)
        res = res if alpha is None else res.scaled(alpha)
        if best is None or res.tau is not None or best[0].tau is None:
            best = (res, framed)
        tau = res.multipliers
        if res.optimal or tau is None or not tau.max() > 0.0:
            break
        nxt = framed.reframed(np.maximum(tau, FRAME_FLOOR * tau.max()))
        if nxt is None:
            break
        step = nxt
    assert best is not None
    return best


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
    the solver does not certify optimality and its last multipliers give no
    smaller bound); ``problems`` supplies the SDP of each size; ``z_radius``
    bounds ``|z|`` on the feasible set (sqrt of the number of unit-ball blocks).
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
    res, framed = conditioned_solve(problems.get(T.shape[1], r, len(constraints)), Tn, constraints)
    tau = res.multipliers
    cert = None if tau is None else framed.certificate(tau)
    if cert is not None and cert[2] < 0:
        raise EmptyIntersectionError(
            f"the sets do not intersect (S-procedure certificate kappa = {cert[2]:.3g})"
        )

    def image(y0: FloatArray, Sy: FloatArray) -> Ellipsoid:
        return guarded(t + B @ y0, _fold_in(B @ Sy @ B.T, Ud, s_dropped, z_radius), guard_basis)

    if res.optimal and cert is not None:
        return image(cert[0], cert[1])
    closed = fallback()  # may raise EmptyIntersectionError, which is then the answer
    if cert is not None:
        # Any tau >= 0 gives a guaranteed bound: after an "almost solved" stop
        # (an optimum on the boundary tau_k = 0, a redundant set) or a stall,
        # the better of the two guaranteed answers is returned, with a warning
        # only if the SDP's is clearly worse than the closed form.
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
