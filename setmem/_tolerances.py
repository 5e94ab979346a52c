"""Round-off allowances: the named constants that keep outer bounds guaranteed in floating point.

Every outer bound of the package is computed in double precision; these
constants say by how much a result is inflated, or a test relaxed, to cover
the rounding of the computation behind it.  They are bounds on round-off,
not accuracy targets: changing them changes every number the package returns.
Algorithmic parameters (grid sizes, iteration limits, solver switches) stay in
the modules that use them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = [
    "AFFINE_RTOL",
    "DATA_ROUNDING",
    "EPS",
    "FLAT_KEEP",
    "FOLD_EPS",
    "HULL_EPS",
    "KAPPA_ROUNDING",
    "K_ROUNDING",
    "POINT_MEMBERSHIP_TOL",
    "PSD_RTOL",
    "RANK_EPS",
    "ROUNDING_GUARD",
    "SINGULAR_RCOND",
    "STRIP_LAMBDA_GAP",
    "SYMMETRY_RTOL",
    "guard_delta",
    "hull_allowance",
    "hull_tilt",
    "off_hull",
    "rank_tolerance",
    "row_norms",
]

#: Machine epsilon of float64.
EPS = float(np.finfo(float).eps)
#: Relative tolerance of the symmetry check of a shape matrix.
SYMMETRY_RTOL = 1e-9
#: An eigenvalue below ``-PSD_RTOL * max|eigenvalue|`` makes a shape indefinite.
PSD_RTOL = 1e-10
#: Eigenvalues up to ``RANK_EPS * d * eps * max eigenvalue`` (the eigen-solver's own
#: error) are treated as exact zeros; anything larger is a real, if thin, axis.  The
#: same bound inflates the kept eigenvalues wherever a factor must contain the exact set.
RANK_EPS = 8.0
#: A point off a flat set's affine hull by more than ``HULL_EPS * eps * (|c| + size + |x|)``
#: (plus the eigen-solver's tilt of the hull, :func:`hull_tilt`) is outside: the
#: round-off allowance of the hull test (see :func:`hull_allowance`).
HULL_EPS = 64.0
#: A flat result stays flat while the bound on its exact set's distance from its hull is within
#: this fraction of the hull allowance (the rest is for the rounding of its shape); beyond, it is
#: widened off the hull to a real (thin) axis (:mod:`setmem.affine`).
FLAT_KEEP = 0.75
#: Outer bounds are inflated by ``ROUNDING_GUARD * d * eps * trace(Q)`` (see :func:`guard_delta`).
ROUNDING_GUARD = 16.0
#: Closed-form intersection: ``k`` is inflated by ``K_ROUNDING * eps * (its terms)``.
K_ROUNDING = 8
#: S-procedure certificate: ``kappa`` is inflated by ``KAPPA_ROUNDING * eps * (its terms)``.
KAPPA_ROUNDING = 16
#: Kept for compatibility: affine equalities are now judged by error bounds
#: (:mod:`setmem.affine`), not by this fixed relative residual.
AFFINE_RTOL = 1e-9
#: A measurement ``y = fl(C x + v)`` of a state ``x`` in ``R^n`` is within
#: ``DATA_ROUNDING * (n + 1) * eps * (|C_i| |x| + |y_i|)`` of ``C x + v`` in row ``i``: twice
#: ``gamma_{n+1}``, the rounding of an ``n``-term dot product and one sum.  Data inconsistent by less
#: are not rejected (:func:`setmem.measurements.rounding_relaxed`).
DATA_ROUNDING = 1.0
#: Relative inflation of the kept axes when round-off-level directions are folded back in.
FOLD_EPS = 1e-8
#: A point base set is in the other set when its offset satisfies ``|o|^2 <= 1 + this``.
POINT_MEMBERSHIP_TOL = 1e-9
#: The stacked S-procedure factor is rank deficient when ``s_min <= SINGULAR_RCOND * s_max``.
SINGULAR_RCOND = 1e-12
#: A strip's Fogel-Huang parameter stays this far below ``lambda = 1`` (singular there).
STRIP_LAMBDA_GAP = 1e-12


def rank_tolerance(w_max: float, d: int) -> float:
    """Eigenvalues ``<=`` this are round-off zeros of a ``d x d`` PSD matrix.

    ``RANK_EPS * d * eps * max(w_max, 0)``: a bound on the backward error of a
    symmetric eigen-solver, used both to call an eigenvalue zero and to
    inflate the kept ones.
    """
    return RANK_EPS * d * EPS * max(float(w_max), 0.0)


def guard_delta(d: int, trace: float, center_scale: float) -> float:
    """Inflation ``delta`` of an outer bound ``Q + delta I`` that makes it robust to rounding.

    ``ROUNDING_GUARD * d * eps * tr Q`` covers the rounding of ``Q`` (its small
    eigenvalues are fixed only to about ``eps * lambda_max``); the centre,
    rounded by about ``eps * center_scale``, adds ``rho = ROUNDING_GUARD * eps *
    center_scale`` to every semi-axis, i.e. ``2 rho sqrt(tr Q) + rho^2``.
    """
    rho = ROUNDING_GUARD * EPS * center_scale
    return ROUNDING_GUARD * d * EPS * trace + rho * (2.0 * math.sqrt(max(trace, 0.0)) + rho)


def hull_tilt(w_max: float, w_min_kept: float, d: int) -> float:
    """Angle by which a symmetric eigen-solver may tilt the affine hull of a flat shape.

    The null vectors of ``Q`` are fixed only to ``~ d eps w_max / gap``, the gap
    being the smallest kept eigenvalue: ``RANK_EPS * d * eps * w_max / w_min_kept``
    (at most ~1, since kept eigenvalues exceed :func:`rank_tolerance`).
    """
    if w_min_kept <= 0.0:
        return 0.0
    return min(RANK_EPS * d * EPS * float(w_max) / float(w_min_kept), 1.0)


def hull_allowance(size: float, center_scale: float, x_scale: Any, tilt: float, in_hull: Any) -> Any:
    """How far off a flat set's computed hull a point of the set may appear.

    ``HULL_EPS * eps * (size + |c| + |x|)`` for the rounding of the centre,
    the point and the offsets, plus ``tilt * in_hull`` for the eigen-solver's
    tilt of the hull (:func:`hull_tilt`) over the point's in-hull offset.
    The same allowance defines membership (:meth:`setmem.Ellipsoid.gauge`) and
    what a flat outer bound must achieve: its exact set lies within it.
    """
    return HULL_EPS * EPS * (size + center_scale + x_scale) + tilt * in_hull


def row_norms(Z: np.ndarray) -> np.ndarray:
    """Euclidean norms of the rows, scaled so that tiny (1e-170) entries do not underflow when squared."""
    if Z.shape[1] == 0:
        return np.zeros(Z.shape[0])
    s = np.max(np.abs(Z), axis=1)
    safe = np.where(s > 0, s, 1.0)
    return s * np.sqrt(np.sum((Z / safe[:, None]) ** 2, axis=1))


def off_hull(Z: np.ndarray, w: np.ndarray, pos: np.ndarray, center: np.ndarray, X: np.ndarray) -> np.ndarray:
    """Rows ``X`` (offsets ``Z`` in the eigenbasis) off a flat set's hull beyond :func:`hull_allowance`."""
    size = math.sqrt(float(w[-1])) if w[-1] > 0 else 0.0
    tilt = hull_tilt(w[-1], float(w[pos].min()) if np.any(pos) else 0.0, len(w))
    cs = float(np.max(np.abs(center)))
    allow = hull_allowance(size, cs, np.max(np.abs(X), axis=1), tilt, row_norms(Z[:, pos]))
    return np.asarray(row_norms(Z[:, ~pos]) > allow)
