"""The rounding guard of every outer bound: a slightly larger ellipsoid that survives floating point."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from ._tolerances import guard_delta
from ._validation import FloatArray
from .constraints import WITHIN_ALLOWANCE
from .ellipsoid import Ellipsoid

__all__ = ["guarded", "guarded_sum"]


def guarded(
    center: ArrayLike,
    Q: ArrayLike,
    basis: FloatArray | None = None,
    trace: float | None = None,
    fresh: bool = False,
    center_scale: float | None = None,
    symmetric: bool = False,
) -> Ellipsoid:
    """An ellipsoid slightly larger than ``E(center, Q)``, robust to rounding.

    A shape matrix stored in floating point fixes its small eigenvalues only
    to about ``eps * lambda_max``: for a thin ellipsoid (axis ratio 1e-5, say)
    that is a relative error of 1e-6 across the thin axis, enough for exact
    points to fall outside a computed outer bound.  Every outer bound is
    therefore returned as ``Q + delta * I`` (or ``Q + delta * basis basis^T``
    on the range of a flat one), with ``delta`` from
    :func:`setmem._tolerances.guard_delta`: a relative change of ~1e-14 for
    ordinary shapes, which also covers the rounding of the centre
    (``center_scale``: the largest input centre entry, default ``|center|``).

    ``trace`` may be passed when the caller knows it; ``fresh=True`` hands
    over newly made float arrays (no copies); ``symmetric=True`` says ``Q``
    is exactly symmetric already.
    """
    if fresh:
        S, c = np.asarray(Q), np.asarray(center)
    else:
        S = np.array(Q, dtype=float)  # a private copy, modified in place
        c = np.array(center, dtype=float)
    d = S.shape[0]
    if basis is None and d <= _SCALAR_MAX:
        return _guarded_diagonal(c, S, d, trace, center_scale, symmetric)
    with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
        tr = float(S.trace() if trace is None else trace)
        cs = float(np.abs(c).max()) if center_scale is None else center_scale
        delta = guard_delta(d, tr, cs) if np.isfinite(tr) else math.inf
        if basis is None:
            S.flat[:: d + 1] += delta
        else:
            S += delta * (basis @ basis.T)
    if not (np.all(np.isfinite(S)) and np.all(np.isfinite(c))):
        raise ValueError(_OVERFLOW)
    out = Ellipsoid._trusted(c, S, copy=False, symmetric=symmetric)
    if basis is not None and basis.shape[1] < d:  # flat: its exact set is within its hull allowance
        object.__setattr__(out, "_hull_error", WITHIN_ALLOWANCE)
    return out


#: up to this dimension a full-rank guard is applied with Python floats (the same roundings)
_SCALAR_MAX = 3
_OVERFLOW = "the outer bound overflows (non-finite centre or shape): rescale the problem"


def _guarded_diagonal(
    c: FloatArray, S: FloatArray, d: int, trace: float | None, center_scale: float | None, symmetric: bool
) -> Ellipsoid:
    """:func:`guarded` without a basis (``S + delta I``) for a small ``d``, in Python floats.

    The same numbers as the array code: the trace summed in index order from 0 (numpy's
    ``add.reduce``), ``delta`` from :func:`guard_delta`, ``S_ii + delta`` per diagonal entry;
    Python float arithmetic overflows to ``inf`` silently, which the finiteness check reports.
    """
    diag = [S.item(i, i) for i in range(d)]
    if trace is None:
        tr = 0.0
        for v in diag:
            tr += v
    else:
        tr = float(trace)
    cl = c.tolist()
    cs = max(map(abs, cl)) if center_scale is None else float(center_scale)
    if not all(map(math.isfinite, cl)):
        raise ValueError(_OVERFLOW)
    delta = guard_delta(d, tr, cs) if math.isfinite(tr) else math.inf
    for i, v in enumerate(diag):
        S[i, i] = v + delta
    if not all(map(math.isfinite, S.ravel().tolist())):
        raise ValueError(_OVERFLOW)
    return Ellipsoid._trusted(c, S, copy=False, symmetric=symmetric)


def guarded_sum(center: FloatArray, Q: FloatArray, frame: FloatArray, center_scale: float) -> Ellipsoid:
    """``E(center, Q)`` for a sum or image computed in floating point (``Q`` exact in exact arithmetic).

    The shape and centre of ``A c + B W`` or ``E + {p}`` are exact formulas,
    but their floats are rounded, so they get the same guard as every other
    outer bound: ``center_scale`` bounds the terms the centre was summed from
    (e.g. ``max |A| |c|``).  ``frame`` (``(d, k)``) spans the set's directions:
    with ``k < d`` the set is flat in exact arithmetic and is guarded on that
    range (it stays flat; its hull carries the allowance of
    :meth:`Ellipsoid.gauge`); otherwise everywhere, since a thin axis rounded
    below the rank tolerance is still a real axis of the exact set.
    """
    d, k = frame.shape
    basis = None
    if k < d:
        U = np.linalg.svd(frame, full_matrices=False)[0] if k else np.zeros((d, 0))
        basis = U[:, :k]
    return guarded(center, Q, basis=basis, center_scale=center_scale)
