"""The rounding guard of every outer bound: a slightly larger ellipsoid that survives floating point."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from ._tolerances import guard_delta
from ._validation import FloatArray
from .ellipsoid import Ellipsoid

__all__ = ["guarded"]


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
    tr = float(S.trace() if trace is None else trace)
    cs = float(np.abs(c).max()) if center_scale is None else center_scale
    delta = guard_delta(d, tr, cs)
    if basis is None:
        S.flat[:: d + 1] += delta
    else:
        S += delta * (basis @ basis.T)
    return Ellipsoid._trusted(c, S, copy=False, symmetric=symmetric)
