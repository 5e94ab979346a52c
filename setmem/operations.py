"""Outer ellipsoids of sums, intersections and filter steps: the public operations.

Every function returns an :class:`~setmem.Ellipsoid` that is guaranteed to
contain the exact set, with ``method`` (keyword-only, :data:`setmem.METHODS`)

- ``"sdp"``: the minimum-volume bound of the S-procedure (:mod:`setmem.sdp`),
  all sets at once, certified from the solver's multipliers;
- ``"volume"``: the closed-form family with the determinant-optimal parameter;
- ``"trace"``: the closed-form family with the trace-optimal parameter;

and, for :func:`predict_update` only, ``"fused"``: the same one-SDP step as
``"sdp"``, named for what it does.

With more than two sets the closed forms are applied pairwise, left to right.
When an SDP is not solved to optimality the closed form (``"volume"``) is
returned instead, with a :class:`~setmem.SolverFallbackWarning` attributed to
the caller's line.  ``problems`` (keyword-only) is the
:class:`~setmem.sdp.SDPProblems` whose SDPs are re-solved; by default each
thread has its own (:func:`setmem.sdp.thread_problems`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import cast

import numpy as np
from numpy.typing import ArrayLike

from ._guard import guarded_sum
from ._identity import identity_images_are_themselves
from ._validation import METHODS, STEP_METHODS, FloatArray, as_matrix, check_method, instance
from .affine import hull_frame, restrict_to_affine
from .closed_form import intersection_pair, minkowski_pair
from .constraints import AffineEquality, Constraint, hull_error
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError
from .measurements import Measurements, measurement_constraints, rounding_relaxed
from .sdp import ProblemSource, thread_problems
from .sdp_route import ball_constraint, sdp_outer_image

__all__ = ["intersection", "minkowski_sum", "predict", "predict_update", "update"]

#: A set this much thinner than the base moves the intersection SDP to a better-scaled frame.
_THIN_SWITCH = 1e3

Part = Constraint | AffineEquality


def _check_ellipsoids(sets: Sequence[Ellipsoid], name: str = "sets") -> None:
    if len(sets) < 1:
        raise ValueError(f"{name}: need at least one ellipsoid")
    d = None
    for k, E in enumerate(sets):
        instance(E, Ellipsoid, f"{name}[{k}]")
        if d is None:
            d = E.dim
        elif E.dim != d:
            raise ValueError(f"{name}: dimension mismatch, set 0 is {d}-D but set {k} is {E.dim}-D")


def _problems(problems: ProblemSource | None) -> ProblemSource:
    return thread_problems() if problems is None else problems


def minkowski_sum(
    E1: Ellipsoid, E2: Ellipsoid, *more: Ellipsoid, method: str = "sdp", problems: ProblemSource | None = None
) -> Ellipsoid:
    """Outer ellipsoid of the Minkowski sum ``E1 + E2 (+ ...)``.

    Parameters
    ----------
    E1, E2, *more : Ellipsoid
        Summands of one dimension ``d`` (flat ones, e.g. points, allowed).
    method : {"sdp", "volume", "trace"}
    problems : SDPProblems, optional
        Owner of the SDPs to re-solve (default: this thread's).

    Returns
    -------
    Ellipsoid
        Contains ``{x_1 + x_2 + ... | x_k in E_k}``.
    """
    check_method(method, METHODS)
    sets = [E1, E2, *more]
    _check_ellipsoids(sets)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflowing sum raises in the guard
        return _minkowski(sets, method, problems)


def _minkowski(sets: list[Ellipsoid], method: str, problems: ProblemSource | None) -> Ellipsoid:
    E1, E2, *more = sets
    if method != "sdp":
        out = minkowski_pair(E1, E2, method)
        for E in more:
            out = minkowski_pair(out, E, method)
        return out
    t = cast(FloatArray, sum(E.center for E in sets))
    frames = [L for L in (E.outer_frame() for E in sets) if L.shape[1] > 0]
    if len(frames) <= 1:  # at most one non-point summand: the sum is exact up to rounding
        cs = max(float(np.abs(E.center).max()) for E in sets)
        frame = frames[0] if frames else np.zeros((len(t), 0))
        return guarded_sum(t, cast(FloatArray, sum(E.shape for E in sets)), frame, cs)
    T = np.hstack(frames)
    m = T.shape[1]
    constraints, start = [], 0
    for L in frames:
        constraints.append(ball_constraint(m, slice(start, start + L.shape[1])))
        start += L.shape[1]
    source = _problems(problems)

    def fallback() -> Ellipsoid:
        return minkowski_sum(*sets, method="volume")

    return sdp_outer_image(T, t, constraints, fallback, source, z_radius=math.sqrt(len(frames)))


def _intersection_sdp(
    base: Ellipsoid, cons: list[Constraint], fallback: Callable[[], Ellipsoid], problems: ProblemSource
) -> Ellipsoid:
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
    # |H|_F >= |H|_2, so the cheap Frobenius norm clears most sets without an SVD
    if not any(np.linalg.norm(c.H) > _THIN_SWITCH and np.linalg.norm(c.H, 2) > _THIN_SWITCH for c in pulled):
        constraints = [Constraint(np.eye(m), np.zeros(m)), *pulled]
        return sdp_outer_image(L, base.center, constraints, fallback, problems)
    R = fallback()  # raises EmptyIntersectionError for disjoint sets
    LR = R.outer_frame()
    if LR.shape[1] == 0:
        return R
    constraints = [c.pullback(LR, R.center) for c in (Constraint.from_ellipsoid(base), *cons)]
    return sdp_outer_image(LR, R.center, constraints, lambda: R, problems)


def intersection(
    E1: Ellipsoid, E2: Ellipsoid, *more: Ellipsoid, method: str = "sdp", problems: ProblemSource | None = None
) -> Ellipsoid:
    """Outer ellipsoid of ``E1 ∩ E2 (∩ ...)``.

    The SDP takes all sets at once; the closed forms intersect pairwise.

    Raises
    ------
    EmptyIntersectionError
        If the sets are proved to have no common point.
    """
    check_method(method, METHODS)
    sets = [E1, E2, *more]
    _check_ellipsoids(sets)
    # the flattest set is the base: it is handled exactly in its own frame
    flat = [E.eig[0][0] == 0 for E in sets]
    k = min(range(len(sets)), key=lambda i: sets[i].rank) if any(flat) else 0
    others = sets[:k] + sets[k + 1 :]
    parts: list[Part] = [Constraint.from_ellipsoid(E) for E in others]
    if any(flat):
        parts += [eq for eq in (AffineEquality.of_ellipsoid(E) for E in others) if eq is not None]
    return _intersect(sets[k], parts, method, _problems(problems))


def _intersect(base: Ellipsoid, parts: Sequence[Part], method: str, problems: ProblemSource) -> Ellipsoid:
    """``base ∩ parts``: affine equalities first (exactly), then the constraints."""
    quads = []
    for p in parts:
        if isinstance(p, AffineEquality):
            base = restrict_to_affine(base, p)
        elif p.H.shape[0]:  # an exact sensor's strip has no rows: its equality says it all
            quads.append(p)
    if not quads:
        return base
    if 0 < base.rank < base.dim:
        # a flat base: intersect in the coordinates of its (stored) hull and embed the answer
        # there, so that the result's hull is the base's, not one re-derived (tilted) from a shape;
        # the exact set is within hull_error of that hull, so each constraint is relaxed by its
        # factor's norm times that distance (a strip thinner than the error would cut points off)
        frame, off = hull_frame(base), hull_error(base)
        coords = [
            q.pullback(frame.basis, base.center).relaxed(float(np.linalg.norm(q.H, 2)) * off) for q in quads
        ]
        return frame.embed(_intersect(frame.ball, coords, method, problems))

    def pairwise(criterion: str) -> Ellipsoid:
        out = base
        for q in quads:
            out = intersection_pair(out, q, criterion)
        return out

    if method != "sdp":
        return pairwise(method)
    return _intersection_sdp(base, quads, lambda: pairwise("volume"), problems)


def _dynamics(
    E: Ellipsoid, disturbance: Ellipsoid, A: ArrayLike | None, B: ArrayLike | None
) -> tuple[FloatArray, FloatArray]:
    n = E.dim
    Am = np.eye(n) if A is None else as_matrix(A, n, n, "A")
    instance(disturbance, Ellipsoid, "disturbance")
    if B is None:
        if disturbance.dim != n:
            raise ValueError(
                f"the disturbance set is {disturbance.dim}-D but the state is {n}-D; "
                f"pass B ({n} x {disturbance.dim})"
            )
        return Am, np.eye(n)
    return Am, as_matrix(B, n, disturbance.dim, "B")


def _image(E: Ellipsoid, identity: bool, M: FloatArray) -> Ellipsoid:
    """``E.affine(M)``, bit for bit; for ``M = I`` without the products.

    ``I c = c`` and ``I Q I^T = Q`` exactly in floating point (each entry is ``1 q`` plus signed
    zeros) except that a ``-0.0`` entry may turn ``+0.0``: such data take the products.
    """
    if identity and not any(np.any((X == 0) & np.signbit(X)) for X in (E.center, E.shape)):
        return Ellipsoid._trusted(E.center, E.shape)  # a copy, symmetrised as affine's result is
    return E.affine(M)


def predict(
    E: Ellipsoid,
    disturbance: Ellipsoid,
    A: ArrayLike | None = None,
    B: ArrayLike | None = None,
    *,
    method: str = "sdp",
    problems: ProblemSource | None = None,
) -> Ellipsoid:
    """Outer ellipsoid of the reachable set ``{A x + B w | x in E, w in disturbance}``.

    Parameters
    ----------
    E : Ellipsoid, dim n
    disturbance : Ellipsoid, dim k (``k = n`` when ``B`` is omitted)
    A : (n, n) array, optional (identity)
    B : (n, k) array, optional (identity)
    method : {"sdp", "volume", "trace"}
    problems : SDPProblems, optional
    """
    check_method(method, METHODS)
    if method != "sdp" and A is None and B is None and identity_images_are_themselves(E, disturbance):
        # the identity images would be E and the disturbance bit for bit, both non-point:
        # minkowski_sum(E, W) (its checks passed) without the copies
        with np.errstate(over="ignore", invalid="ignore"):  # an overflowing sum raises in the guard
            return minkowski_pair(E, disturbance, method)
    _check_ellipsoids([E], "E")
    Am, Bm = _dynamics(E, disturbance, A, B)
    AE, BW = _image(E, A is None, Am), _image(disturbance, B is None, Bm)
    if not (np.any(AE.shape) and np.any(BW.shape)):
        # a point estimate or a point disturbance: A c + B W is exact but for rounding, which the
        # guard covers (the centre from its terms |A||c|, |B||c_W|, the shape from its trace)
        cs = max(
            float((np.abs(Am) @ np.abs(E.center)).max()),
            float((np.abs(Bm) @ np.abs(disturbance.center)).max()),
        )
        frame = np.hstack([Am @ E.outer_frame(), Bm @ disturbance.outer_frame()])
        return guarded_sum(AE.center + BW.center, AE.shape + BW.shape, frame, cs)
    return minkowski_sum(AE, BW, method=method, problems=problems)


def update(
    E: Ellipsoid,
    measurements: Measurements,
    *,
    C: ArrayLike | None = None,
    method: str = "sdp",
    problems: ProblemSource | None = None,
) -> Ellipsoid:
    """Outer ellipsoid of ``E ∩ {x | y_j - C_j x in noise_j}`` over all measurements.

    ``measurements`` is a :class:`~setmem.Measurement` / ``(y, noise[, C])``
    tuple, or a list of them; each ``C_j`` may be rectangular (``m x n``);
    ``C`` is the output matrix of the measurements given without one.  ``y_j``
    may be ``(m,)``, a column ``(m, 1)``, a row ``(1, m)`` or, for ``m = 1``, a scalar.

    Raises
    ------
    EmptyIntersectionError
        If the data are inconsistent with ``E`` beyond their own rounding
        (data that miss by less, e.g. strips touching on an exact sensor's
        plane, are bounded as relaxed by it: :func:`_beyond_rounding`).
    """
    check_method(method, METHODS)
    _check_ellipsoids([E], "E")
    source = _problems(problems)
    parts = measurement_constraints(measurements, E.dim, C)
    return _beyond_rounding(lambda ps: _intersect(E, ps, method, source), parts, lambda: _reach(E))


def _reach(E: Ellipsoid) -> float:
    """A bound on ``|x|_2`` over ``E``: ``|c| + sqrt(w_max)``."""
    return float(np.linalg.norm(E.center)) + math.sqrt(max(float(E.eig[0][-1]), 0.0))


def _beyond_rounding(
    step: Callable[[list[Part]], Ellipsoid], parts: list[Part], reach: Callable[[], float]
) -> Ellipsoid:
    """``step(parts)``; if that proves the data empty, ``step`` of them relaxed by their rounding.

    Data ``y = fl(C x + v)`` of a state ``|x| <= reach()`` (computed only then) that miss each other by
    less than their own rounding (a point-like exact set: strips touching on an
    exact sensor's plane) are consistent: only data inconsistent beyond it are
    rejected (:func:`setmem.measurements.rounding_relaxed`), with the first error.
    """
    try:
        return step(parts)
    except EmptyIntersectionError as exc:
        relaxed = rounding_relaxed(parts, reach())
        if relaxed is None:
            raise
        try:
            return step(relaxed)
        except EmptyIntersectionError:
            raise exc from None


def predict_update(
    E: Ellipsoid,
    disturbance: Ellipsoid,
    measurements: Measurements,
    A: ArrayLike | None = None,
    B: ArrayLike | None = None,
    *,
    C: ArrayLike | None = None,
    method: str = "sdp",
    problems: ProblemSource | None = None,
) -> Ellipsoid:
    """Fused step: outer ellipsoid of ``(A E + B W) ∩ M_1 ∩ ... ∩ M_k`` from one SDP.

    The S-procedure runs on ``z = (u_E, u_W)`` (``x+ = A(c_E + L_E u_E) +
    B(c_W + L_W u_W)``) with the measurement constraints pulled back to ``z``,
    so the predicted set is never replaced by an outer ellipsoid before the
    update: the answer is never larger than :func:`predict` then
    :func:`update`.  ``method="sdp"`` and ``"fused"`` both mean this one
    SDP; with ``"volume"``/``"trace"`` the two closed-form steps are chained.
    ``C`` is the output matrix of measurements given without one.  Data
    inconsistent only within their rounding are not rejected (as :func:`update`).
    """
    method = "sdp" if check_method(method, STEP_METHODS) == "fused" else method
    _check_ellipsoids([E], "E")
    Am, Bm = _dynamics(E, disturbance, A, B)
    quads = measurement_constraints(measurements, E.dim, C)
    source = _problems(problems)

    def reach() -> float:
        return float(np.linalg.norm(Am, 2)) * _reach(E) + float(np.linalg.norm(Bm, 2)) * _reach(disturbance)

    return _beyond_rounding(lambda ps: _step(E, disturbance, Am, Bm, ps, method, source), quads, reach)


def _step(
    E: Ellipsoid,
    disturbance: Ellipsoid,
    Am: FloatArray,
    Bm: FloatArray,
    quads: list[Part],
    method: str,
    source: ProblemSource,
) -> Ellipsoid:
    """:func:`predict_update` with validated arguments and the measurements' constraints."""
    if method != "sdp":
        return _intersect(predict(E, disturbance, Am, Bm, method=method), quads, method, source)

    def two_steps() -> Ellipsoid:
        # the two SDP steps (each with its own closed-form fallback): the
        # fused answer is then never worse than predicting and updating
        return _intersect(
            predict(E, disturbance, Am, Bm, method="sdp", problems=source), quads, "sdp", source
        )

    LE, LW = E.outer_frame(), disturbance.outer_frame()
    T = np.hstack([Am @ LE, Bm @ LW])
    t = Am @ E.center + Bm @ disturbance.center
    m = T.shape[1]
    if m == 0 or np.linalg.matrix_rank(T) < E.dim or any(isinstance(q, AffineEquality) for q in quads):
        # a flat prediction, or an exact (flat-noise) measurement: the intersection
        # route works in the prediction's own frame and applies equalities exactly
        return two_steps()
    rE = LE.shape[1]
    constraints = []
    if rE:
        constraints.append(ball_constraint(m, slice(0, rE)))
    if LW.shape[1]:
        constraints.append(ball_constraint(m, slice(rE, m)))
    constraints += [c.pullback(T, t) for c in quads if isinstance(c, Constraint)]
    name = "predict then update (two SDPs)"
    return sdp_outer_image(T, t, constraints, two_steps, source, name, math.sqrt(2.0))
