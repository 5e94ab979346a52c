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

import numpy as np

__all__ = [
    "AFFINE_RTOL",
    "EPS",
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
    "rank_tolerance",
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
#: A point off a flat set's affine hull by more than ``HULL_EPS * eps * (|c| + size)``
#: is outside (round-off allowance of the hull test).
HULL_EPS = 64.0
#: Outer bounds are inflated by ``ROUNDING_GUARD * d * eps * trace(Q)`` (see :func:`guard_delta`).
ROUNDING_GUARD = 16.0
#: Closed-form intersection: ``k`` is inflated by ``K_ROUNDING * eps * (its terms)``.
K_ROUNDING = 8
#: S-procedure certificate: ``kappa`` is inflated by ``KAPPA_ROUNDING * eps * (its terms)``.
KAPPA_ROUNDING = 16
#: Relative residual above which an affine equality misses a flat set's hull.
AFFINE_RTOL = 1e-9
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
