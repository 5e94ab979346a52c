"""The zooming grid search of the closed-form families' scalar parameter.

A unimodal objective on ``[lo, hi]`` is evaluated on ``_ZOOM_POINTS`` equally
spaced points per round; each round keeps the two cells around the best point
(the bracket shrinks by 64x), ``_ZOOM_ROUNDS`` rounds in all.  The result is
the best grid point seen: a deterministic function of the objective's values,
which is what lets the fast variant (:func:`_zoom_fast`) and the batched search
(:mod:`setmem.batched._search`) return exactly the same point.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ._validation import FloatArray

__all__ = ["Values"]

_ZOOM_POINTS = 129
_ZOOM_ROUNDS = 3
_UNIT_GRID = np.linspace(0.0, 1.0, _ZOOM_POINTS)
_UNIT_GRID.flags.writeable = False


def _zoom_minimize(fun: Callable[[FloatArray], FloatArray], lo: float, hi: float) -> tuple[float, float]:
    """Minimise a unimodal ``fun`` (vectorised over a grid) on ``[lo, hi]``.

    Each round evaluates ``_ZOOM_POINTS`` points and keeps the two cells
    around the best one: the bracket shrinks by 64x a round (to ~1e-6 in 3 rounds;
    two rounds were measured 1e-8 short of a dense scan for thin Minkowski sums).
    Returns ``(argmin, min)``; ``min`` is ``inf`` when ``fun`` is nowhere finite.
    """
    best_x, best_v = lo, np.inf
    last = _ZOOM_POINTS - 1
    for _ in range(_ZOOM_ROUNDS):
        grid = lo + (hi - lo) * _UNIT_GRID
        vals = fun(grid)
        i = int(vals.argmin())
        if vals[i] < best_v:
            best_x, best_v = grid[i], vals[i]
        lo, hi = grid[i - 1 if i > 0 else 0], grid[i + 1 if i < last else last]
    return best_x, best_v


Values = Callable[[FloatArray], tuple[FloatArray, FloatArray | None]]


def _zoom_fast(
    values: Values, lo: float, hi: float, seen_negative: list[float] | None = None
) -> tuple[float, float]:
    """:func:`_zoom_minimize`'s answer, the same numbers, in two evaluations instead of three when it can.

    ``values(lams)`` returns the objective at ``lams`` and, for the intersection, ``k`` there (else
    None): each ``k < 0`` a round meets is noted in ``seen_negative`` (its minimum, per round, as
    the objective of :meth:`_Pencil.objective` notes it).  Round 1 is evaluated alone; a parabola
    through its best three values predicts round 2's choice, and rounds 2 and 3 (on the grid of
    that prediction) are evaluated in one call.  The objective acts entry by entry, so every value
    is the one the round-by-round zoom computes; where round 2's choice is not the predicted one,
    round 3 is evaluated again on its true grid.  The choices, hence the result, are the same.
    """
    P, last, unit = _ZOOM_POINTS, _ZOOM_POINTS - 1, _UNIT_GRID

    def note(k: FloatArray | None) -> None:
        if k is not None and seen_negative is not None:
            k_min = np.minimum.reduce(k)
            if k_min < 0:
                seen_negative.append(float(k_min))

    if _ZOOM_ROUNDS != 3:  # the speculation below is written for three rounds

        def fun(lams: FloatArray) -> FloatArray:
            vals, k = values(lams)
            note(k)
            return vals

        return _zoom_minimize(fun, lo, hi)
    grid1 = lo + (hi - lo) * unit
    v1, k1 = values(grid1)
    note(k1)
    i = int(v1.argmin())
    best_x, best_v = lo, np.inf
    if v1[i] < best_v:
        best_x, best_v = grid1[i], v1[i]
    lo2, hi2 = grid1[i - 1 if i > 0 else 0], grid1[i + 1 if i < last else last]
    grid2 = lo2 + (hi2 - lo2) * unit
    j = _predicted_choice(v1, i)
    lo3, hi3 = grid2[j - 1 if j > 0 else 0], grid2[j + 1 if j < last else last]
    grid3 = lo3 + (hi3 - lo3) * unit
    v23, k23 = values(np.concatenate((grid2, grid3)))
    v2 = v23[:P]
    note(None if k23 is None else k23[:P])
    i = int(v2.argmin())
    if v2[i] < best_v:
        best_x, best_v = grid2[i], v2[i]
    if i == j:
        v3, k3 = v23[P:], None if k23 is None else k23[P:]
    else:  # mispredicted: round 3 on the grid round 2 chose
        lo3, hi3 = grid2[i - 1 if i > 0 else 0], grid2[i + 1 if i < last else last]
        grid3 = lo3 + (hi3 - lo3) * unit
        v3, k3 = values(grid3)
    note(k3)
    i = int(v3.argmin())
    if v3[i] < best_v:
        best_x, best_v = grid3[i], v3[i]
    return best_x, best_v


def _predicted_choice(v: FloatArray, i: int) -> int:
    """Round 2's likely choice after round 1 chose ``i`` of ``v``: the vertex of the parabola through
    ``v[i-1], v[i], v[i+1]`` on round 2's grid (which spans ``[i-1, i+1]``); an end at the ends."""
    last = _ZOOM_POINTS - 1
    if i == 0:
        return 0
    if i == last:
        return last
    a, b, c = float(v[i - 1]), float(v[i]), float(v[i + 1])
    curv = a - 2.0 * b + c
    if not (curv > 0.0 and math.isfinite(a) and math.isfinite(c)):
        return last // 2
    delta = 0.5 * (a - c) / curv  # vertex offset from i, in round-1 cells, within [-1/2, 1/2] here
    j = round((delta + 1.0) * 0.5 * last)
    return min(max(j, 0), last)
