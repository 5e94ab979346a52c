"""Outer ellipsoids of sums, intersections and filter steps: the public operations.

Every function returns an :class:`~setmem.Ellipsoid` that is guaranteed to
contain the exact set, with ``method``

- ``"sdp"``: the minimum-volume bound of the S-procedure (:mod:`setmem.sdp`),
  all sets at once, certified from the solver's multipliers;
- ``"volume"``: the closed-form family with the determinant-optimal parameter;
- ``"trace"``: the closed-form family with the trace-optimal parameter.

With more than two sets the closed forms are applied pairwise, left to right.
When an SDP is not solved to optimality the closed form (``"volume"``) is
returned instead, with a :class:`~setmem.SolverFallbackWarning`.
"""

from __future__ import annotations

import math
import warnings
from typing import NamedTuple

import numpy as np

from .closed_form import intersection_pair, minkowski_pair, restrict_to_affine
from .ellipsoid import Ellipsoid, guarded, rank_tolerance
from .errors import EmptyIntersectionError, SolverFallbackWarning
from .quadric import AffineEquality, Constraint
from .sdp import outer_image_problem

__all__ = [
    "METHODS",
    "Measurement",
    "intersection",
    "minkowski_sum",
    "predict",
    "predict_update",
    "update",
]

METHODS = ("sdp", "volume", "trace")
#: An almost-solved SDP is accepted when within this relative volume of the closed form.
_ALMOST_RTOL = 1e-6
#: A set this much thinner than the base moves the intersection SDP to a better-scaled frame.
_THIN_SWITCH = 1e3
#: relative inflation of the kept axes when round-off-level directions are folded back in
_FOLD_EPS = 1e-8


class Measurement(NamedTuple):
    """A bounded-noise measurement ``y = C x + v`` with ``v`` in ``noise``.

    Attributes
    ----------
    y : array_like, shape (m,)
    noise : Ellipsoid
        Noise set in ``R^m`` (usually centred at 0).
    C : array_like, shape (m, n), optional
        Output matrix; ``None`` means the identity (``m == n``).
    """

    y: np.ndarray
    noise: Ellipsoid
    C: np.ndarray | None = None


# ----------------------------------------------------------------------------
# validation
def _check_method(method):
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def _check_ellipsoids(sets, name="sets"):
    if len(sets) < 1:
        raise ValueError(f"{name}: need at least one ellipsoid")
    d = None
    for k, E in enumerate(sets):
        if not isinstance(E, Ellipsoid):
            raise TypeError(f"{name}[{k}] must be an Ellipsoid, got {type(E).__name__}")
        if d is None:
            d = E._center.shape[0]
        elif E._center.shape[0] != d:
            raise ValueError(f"{name}: dimension mismatch, set 0 is {d}-D but set {k} is {E.dim}-D")


def _matrix(M, rows, cols, name):
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or (rows is not None and M.shape[0] != rows) or (cols is not None and M.shape[1] != cols):
        want = f"({'k' if rows is None else rows}, {'k' if cols is None else cols})"
        raise ValueError(f"{name} must be a {want} matrix, got shape {M.shape}")
    if not np.all(np.isfinite(M)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    return M


def _measurement_constraint(meas, n, k=0, default_C=None):
    """Validate one measurement and return its constraint in the state space ``R^n``."""
    if not isinstance(meas, Measurement):
        if not isinstance(meas, (tuple, list)) or len(meas) not in (2, 3):
            raise TypeError(f"measurement {k} must be a Measurement or a (y, noise[, C]) tuple")
        meas = Measurement(*meas)
    y = np.asarray(meas.y, dtype=float)
    if y.ndim != 1:
        raise ValueError(f"measurement {k}: y must be a vector, got shape {y.shape}")
    if not np.all(np.isfinite(y)):
        raise ValueError(f"measurement {k}: y contains NaN or infinite entries")
    if not isinstance(meas.noise, Ellipsoid):
        raise TypeError(f"measurement {k}: noise must be an Ellipsoid, got {type(meas.noise).__name__}")
    m = y.shape[0]
    if meas.noise.dim != m:
        raise ValueError(f"measurement {k}: y has length {m} but the noise set is {meas.noise.dim}-D")
    if meas.C is None and default_C is not None:
        meas = meas._replace(C=default_C)
    if meas.C is None:
        if m != n:
            raise ValueError(f"measurement {k}: y has length {m} != state dimension {n}; pass C ({m} x {n})")
        C = np.eye(n)
    else:
        C = _matrix(meas.C, m, n, f"measurement {k}: C")
    eq = AffineEquality.of_measurement(y, meas.noise, C)
    con = Constraint.from_measurement(y, meas.noise, C)
    return [con] if eq is None else [con, eq]


def _measurements(measurements, n, default_C=None):
    if isinstance(measurements, Measurement) or (
        isinstance(measurements, tuple)
        and len(measurements) in (2, 3)
        and isinstance(measurements[1], Ellipsoid)
    ):
        measurements = [measurements]
    if not isinstance(measurements, (list, tuple)):
        raise TypeError(
            f"measurements must be a Measurement, a (y, noise[, C]) tuple or a list of them, "
            f"got {type(measurements).__name__}"
        )
    quads = [
        part for k, mk in enumerate(measurements) for part in _measurement_constraint(mk, n, k, default_C)
    ]
    if not quads:
        raise ValueError("need at least one measurement")
    return quads


# ----------------------------------------------------------------------------
# the SDP route
def _frame(T):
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


def _fold_in(Q, Ud, s_dropped, z_radius):
    """Add the dropped directions' extent ``s_dropped * z_radius`` back to ``Q``.

    The image is inside ``E_kept + (ball of radius rho in span(Ud))`` with
    orthogonal parts; ``(1 + eps') Q_kept + (1 + 1/eps') rho^2 Ud Ud^T``
    contains that sum (the gauges add up to at most 1) at a relative cost of
    ``eps'`` on the kept axes.
    """
    rho2 = (s_dropped * z_radius) ** 2
    if rho2 == 0.0 or Ud.shape[1] == 0:
        return Q
    return (1.0 + _FOLD_EPS) * Q + (1.0 + 1.0 / _FOLD_EPS) * rho2 * (Ud @ Ud.T)


def certified_image(T, constraints, tau):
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
    if S[-1] <= 1e-12 * S[0]:
        return None
    g = U.T @ f
    kappa = float(np.sum(w**2) - g[m:] @ g[m:])
    # rounding allowance, so that the outer bound holds in floating point
    kappa_safe = kappa + 16 * np.finfo(float).eps * (float(np.sum(w**2)) + float(f @ f))
    z0 = -Vt.T @ (g[:m] / S)
    TW = T @ (Vt.T / S)
    return T @ z0, kappa_safe * (TW @ TW.T), kappa


def _sdp_outer_image(T, t, constraints, fallback, fallback_name="the closed form", z_radius=1.0):
    """Outer ellipsoid of ``{T z + t | |H_k z + h_k| <= 1 for all k}`` by the S-procedure SDP.

    ``fallback()`` returns the closed-form answer (used, with a warning, when
    the solver does not certify optimality).  ``z_radius`` bounds ``|z|`` on
    the feasible set (sqrt of the number of unit-ball blocks).
    """
    W, B, basis, Ud, s_dropped = _frame(T)
    r = W.shape[0]
    if r == T.shape[0]:
        basis = None  # full-dimensional: guard with the identity
    elif s_dropped > 0:
        basis = None  # the dropped directions are folded back in: guard everything
    if r == 0:  # the image is a single point (up to the folded-in round-off)
        return guarded(t, _fold_in(np.zeros((len(t), len(t))), Ud, s_dropped, z_radius))
    Tn = W @ T
    problem = outer_image_problem(T.shape[1], r, len(constraints))
    res = problem.solve(Tn, [c.as_quadric() for c in constraints])
    cert = None if res.tau is None else certified_image(Tn, constraints, res.tau)
    if cert is not None and cert[2] < 0:
        raise EmptyIntersectionError(
            f"the sets do not intersect (S-procedure certificate kappa = {cert[2]:.3g})"
        )
    if res.optimal and cert is not None:
        y0, Sy, _ = cert
        return guarded(t + B @ y0, _fold_in(B @ Sy @ B.T, Ud, s_dropped, z_radius), basis)
    closed = fallback()  # may raise EmptyIntersectionError, which is then the answer
    if cert is not None and res.status == "optimal_inaccurate":
        # Any tau >= 0 gives a guaranteed bound.  Clarabel stops "almost
        # solved" when the optimum sits on the boundary tau_k = 0 (a redundant
        # set); the better of the two guaranteed answers is returned, with a
        # warning only if the SDP's is clearly worse than the closed form.
        candidate = guarded(t + B @ cert[0], _fold_in(B @ cert[1] @ B.T, Ud, s_dropped, z_radius), basis)
        if candidate.volume <= closed.volume * (1.0 + _ALMOST_RTOL):
            return candidate if candidate.volume <= closed.volume else closed
    warnings.warn(
        f"SDP status {res.status!r} is not certified optimal; using {fallback_name} instead",
        SolverFallbackWarning,
        stacklevel=3,
    )
    return closed


def _ball_constraint(m, block):
    """``|u_block| <= 1`` as a constraint on ``z in R^m``; ``block`` a slice."""
    H = np.zeros((block.stop - block.start, m))
    H[:, block] = np.eye(block.stop - block.start)
    return Constraint(H, np.zeros(H.shape[0]))


# ----------------------------------------------------------------------------
# public operations
def minkowski_sum(E1, E2, *more, method="sdp"):
    """Outer ellipsoid of the Minkowski sum ``E1 + E2 (+ ...)``.

    Parameters
    ----------
    E1, E2, *more : Ellipsoid
        Summands of one dimension ``d`` (flat ones, e.g. points, allowed).
    method : {"sdp", "volume", "trace"}

    Returns
    -------
    Ellipsoid
        Contains ``{x_1 + x_2 + ... | x_k in E_k}``.
    """
    _check_method(method)
    sets = [E1, E2, *more]
    _check_ellipsoids(sets)
    if method != "sdp":
        out = minkowski_pair(E1, E2, method)
        for E in more:
            out = minkowski_pair(out, E, method)
        return out
    t = sum(E.center for E in sets)
    frames = [E.outer_frame() for E in sets]
    frames = [L for L in frames if L.shape[1] > 0]
    if len(frames) <= 1:  # at most one non-point summand: the sum is exact
        return Ellipsoid._trusted(t, sum(E.shape for E in sets))
    T = np.hstack(frames)
    m = T.shape[1]
    constraints, start = [], 0
    for L in frames:
        constraints.append(_ball_constraint(m, slice(start, start + L.shape[1])))
        start += L.shape[1]

    def fallback():
        return minkowski_sum(*sets, method="volume")

    return _sdp_outer_image(T, t, constraints, fallback, z_radius=math.sqrt(len(frames)))


def _intersection_sdp(base, cons, fallback):
    """The intersection SDP, in the base set's own coordinates ``x = c + L u``.

    When another set is much thinner than the base (a pulled-back factor with
    a singular value above ``_THIN_SWITCH``) the SDP is posed instead in the
    frame of the closed-form answer, where every set has moderate scale:
    interior-point solvers stall on data spanning many orders of magnitude.
    """
    L = base.outer_frame()
    if L.shape[1] == 0:
        return fallback()  # a point: the closed form decides membership exactly
    m = L.shape[1]
    pulled = [c.pullback(L, base.center) for c in cons]
    if max(np.linalg.norm(c.H, 2) for c in pulled) <= _THIN_SWITCH:
        constraints = [Constraint(np.eye(m), np.zeros(m))] + pulled
        return _sdp_outer_image(L, base.center, constraints, fallback)
    R = fallback()  # raises EmptyIntersectionError for disjoint sets
    LR = R.outer_frame()
    if LR.shape[1] == 0:
        return R
    constraints = [c.pullback(LR, R.center) for c in (Constraint.from_ellipsoid(base), *cons)]
    return _sdp_outer_image(LR, R.center, constraints, lambda: R)


def intersection(E1, E2, *more, method="sdp"):
    """Outer ellipsoid of ``E1 ∩ E2 (∩ ...)``.

    The SDP takes all sets at once; the closed forms intersect pairwise.

    Raises
    ------
    EmptyIntersectionError
        If the sets are proved to have no common point.
    """
    _check_method(method)
    sets = [E1, E2, *more]
    _check_ellipsoids(sets)
    # the flattest set is the base: it is handled exactly in its own frame
    flat = [E.eig[0][0] == 0 for E in sets]
    k = min(range(len(sets)), key=lambda i: sets[i].rank) if any(flat) else 0
    others = sets[:k] + sets[k + 1 :]
    parts = [Constraint.from_ellipsoid(E) for E in others]
    if any(flat):
        parts += [eq for eq in (AffineEquality.of_ellipsoid(E) for E in others) if eq is not None]
    return _intersect(sets[k], parts, method)


def _intersect(base, parts, method):
    """``base ∩ parts``: affine equalities first (exactly), then the constraints."""
    quads = []
    for p in parts:
        if isinstance(p, AffineEquality):
            base = restrict_to_affine(base, p)
        else:
            quads.append(p)
    if not quads:
        return base

    def pairwise(criterion):
        out = base
        for q in quads:
            out = intersection_pair(out, q, criterion)
        return out

    if method != "sdp":
        return pairwise(method)
    return _intersection_sdp(base, quads, lambda: pairwise("volume"))


def _dynamics(E, disturbance, A, B):
    n = E.dim
    A = np.eye(n) if A is None else _matrix(A, n, n, "A")
    if not isinstance(disturbance, Ellipsoid):
        raise TypeError(f"disturbance must be an Ellipsoid, got {type(disturbance).__name__}")
    if B is None:
        if disturbance.dim != n:
            raise ValueError(
                f"the disturbance set is {disturbance.dim}-D but the state is {n}-D; pass B ({n} x {disturbance.dim})"
            )
        B = np.eye(n)
    else:
        B = _matrix(B, n, disturbance.dim, "B")
    return A, B


def predict(E, disturbance, A=None, B=None, method="sdp"):
    """Outer ellipsoid of the reachable set ``{A x + B w | x in E, w in disturbance}``.

    Parameters
    ----------
    E : Ellipsoid, dim n
    disturbance : Ellipsoid, dim k (``k = n`` when ``B`` is omitted)
    A : (n, n) array, optional (identity)
    B : (n, k) array, optional (identity)
    method : {"sdp", "volume", "trace"}
    """
    _check_method(method)
    _check_ellipsoids([E], "E")
    A, B = _dynamics(E, disturbance, A, B)
    return minkowski_sum(E.affine(A), disturbance.affine(B), method=method)


def update(E, measurements, method="sdp"):
    """Outer ellipsoid of ``E ∩ {x | y_j - C_j x in noise_j}`` over all measurements.

    ``measurements`` is a :class:`Measurement` / ``(y, noise[, C])`` tuple, or a
    list of them; ``C`` may be rectangular (``m x n``).
    """
    _check_method(method)
    _check_ellipsoids([E], "E")
    return _intersect(E, _measurements(measurements, E.dim), method)


def predict_update(E, disturbance, measurements, A=None, B=None, method="sdp", C=None):
    """Fused step: outer ellipsoid of ``(A E + B W) ∩ M_1 ∩ ... ∩ M_k`` from one SDP.

    The S-procedure runs on ``z = (u_E, u_W)`` (``x+ = A(c_E + L_E u_E) +
    B(c_W + L_W u_W)``) with the measurement constraints pulled back to ``z``,
    so the predicted set is never replaced by an outer ellipsoid before the
    update: the answer is never larger than :func:`predict` then
    :func:`update`.  With ``method="volume"``/``"trace"`` the two closed-form
    steps are chained.  ``C`` is the default output matrix of measurements
    given as ``(y, noise)`` pairs.
    """
    _check_method(method)
    _check_ellipsoids([E], "E")
    A, B = _dynamics(E, disturbance, A, B)
    quads = _measurements(measurements, E.dim, default_C=C)
    if method != "sdp":
        return _intersect(predict(E, disturbance, A, B, method), quads, method)
    LE, LW = E.outer_frame(), disturbance.outer_frame()
    T = np.hstack([A @ LE, B @ LW])
    t = A @ E.center + B @ disturbance.center
    m = T.shape[1]

    def fallback():
        # the two SDP steps (each with its own closed-form fallback): the
        # fused answer is then never worse than predicting and updating
        return _intersect(predict(E, disturbance, A, B, "sdp"), quads, "sdp")

    if m == 0 or np.linalg.matrix_rank(T) < E.dim or any(isinstance(q, AffineEquality) for q in quads):
        # a flat prediction, or an exact (flat-noise) measurement: the intersection
        # route works in the prediction's own frame and applies equalities exactly
        return _intersect(predict(E, disturbance, A, B, "sdp"), quads, "sdp")
    rE = LE.shape[1]
    constraints = []
    if rE:
        constraints.append(_ball_constraint(m, slice(0, rE)))
    if LW.shape[1]:
        constraints.append(_ball_constraint(m, slice(rE, m)))
    constraints += [c.pullback(T, t) for c in quads if isinstance(c, Constraint)]
    return _sdp_outer_image(T, t, constraints, fallback, "predict then update (two SDPs)", math.sqrt(2.0))
