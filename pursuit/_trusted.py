"""A :class:`pursuit.SafeReachableSet` of data the simulation made itself, without the public checks.

The public constructor validates whatever it is given: the type of the
estimate and the arena, the pursuers' shape and finiteness (a copy as a
read-only float array).  The loop's own data cannot fail the type and shape
checks: the estimate is an :class:`setmem.Ellipsoid` its filter returned,
the positions a float64 ``(N, d)`` array it computed, the arena one it
resolved for that dimension.  :func:`trusted_reachable_set` skips those
checks and nothing else: the frame, the inside and coincidence tests, the
prefilter and the cell are the public constructor's (its ``_build``), so the
set, and every error the data can still raise (two pursuers met:
:class:`pursuit.errors.InvalidConfigurationError`), is the same bit for bit.
Anything unusual (another dtype or shape, a non-finite entry, a wrong
arena) goes through the public constructor, so it is named as before.
"""

from __future__ import annotations

import numpy as np

from setmem import Ellipsoid

from .arena import Arena
from .reachable import SafeReachableSet

__all__ = ["trusted_reachable_set"]


def trusted_reachable_set(estimate: Ellipsoid, P: np.ndarray, arena: Arena | None = None) -> SafeReachableSet:
    """``SafeReachableSet(estimate, P, arena=arena)`` for positions the loop computed.

    Parameters
    ----------
    estimate : setmem.Ellipsoid
        Of dimension 2 or 3.
    P : ndarray of float64, shape (N, d)
        Pursuer positions, ``N >= 1``; copied (read-only), as the public
        constructor does, so the caller may go on using its array.
    arena : pursuit.arena.Arena, optional
        Of dimension ``d`` (e.g. :func:`pursuit.arena_cells.cell_arena`'s).

    Returns
    -------
    SafeReachableSet
        The public constructor's set, bit for bit; that constructor itself
        (and its error) for anything but the expected types and shapes.
    """
    d = estimate.dim if type(estimate) is Ellipsoid else 0
    fits = (
        type(P) is np.ndarray
        and P.dtype == np.float64
        and P.ndim == 2
        and P.shape[1] == d
        and d in (2, 3)
        and P.shape[0] >= 1
        and (arena is None or (type(arena) is Arena and arena.dim == d))
    )
    if not (fits and np.isfinite(P).all()):
        return SafeReachableSet(estimate, P, arena=arena)
    Q = np.array(P, dtype=float)  # the copy checked_pursuers makes (same memory layout)
    Q.flags.writeable = False
    S = object.__new__(SafeReachableSet)
    S._build(estimate, Q, arena, {})
    return S
