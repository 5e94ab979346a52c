"""Checks on the pursuers given to a cell: shapes, finiteness, inside the estimate, coincidence."""

from __future__ import annotations

import functools
import itertools
import math
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from setmem import Ellipsoid

from .errors import InvalidConfigurationError

__all__ = [
    "COINCIDENT_RTOL",
    "INSIDE_RTOL",
    "check_distinct",
    "checked_pursuers",
    "inside_or_on",
    "split_outside",
]

#: A pursuer whose gauge ``sqrt((p-mu)^T Sigma^-1 (p-mu))`` is at most ``1 + INSIDE_RTOL``
#: is inside or on the estimate: it imposes no constraint (for ``p`` in ``E``,
#: ``dist(q, E) <= |q - p|`` for every ``q``) and owns no boundary.
INSIDE_RTOL = 1e-9
#: Pursuers closer than ``COINCIDENT_RTOL`` times the configuration's size coincide.
COINCIDENT_RTOL = 1e-12
#: Up to this many pursuers the coincidence check compares all pairs; above, a k-d tree's candidates.
DISTINCT_PAIRS_MAX = 64
#: Up to this many pursuers the pairs are first compared in plain floats (cheaper than numpy's calls).
DISTINCT_FLOATS_MAX = 10


def inside_or_on(estimate: Ellipsoid, P: np.ndarray, offsets: np.ndarray | None = None) -> np.ndarray:
    """Rows of ``P`` (m, d) inside or on ``estimate``: gauge^2 <= 1 + INSIDE_RTOL, shape (m,).

    Works in the eigenbasis so that degenerate shapes are handled: a point
    off the affine hull (beyond round-off) is outside.  ``offsets``: ``P -
    center`` if the caller has it already.
    """
    w, V = estimate.eig  # cached on the estimate
    Z = (P - estimate.center if offsets is None else offsets) @ V
    if w[0] > 0:  # full rank (the common case): no affine hull to leave
        return (Z * Z / w).sum(axis=1) <= 1.0 + INSIDE_RTOL
    g = estimate.gauge(P)  # inf off the affine hull of a flat estimate
    return g * g <= 1.0 + INSIDE_RTOL


def split_outside(
    estimate: Ellipsoid, P: np.ndarray, known: tuple[np.ndarray, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Which pursuers ``P`` are inside or on ``estimate`` (read-only bools) and the indices of the others.

    Raises (:func:`check_distinct`) if two of those outside coincide.
    ``known``: ``(P - center, max |P - center|)`` if the caller has them.
    """
    inside = inside_or_on(estimate, P, None if known is None else known[0])
    inside.flags.writeable = False
    outside = np.flatnonzero(~inside)
    if known is not None and outside.size == P.shape[0]:  # the common case: the offsets' own size
        check_distinct(P, outside, estimate, known[1])
    else:
        check_distinct(P[outside], outside, estimate)
    return inside, outside


@functools.lru_cache(maxsize=64)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays ``(i, j)`` of all pairs ``i < j < n``, in row-major order (read-only)."""
    i, j = np.triu_indices(n, 1)
    for a in (i, j):
        a.flags.writeable = False
    return i, j


def checked_pursuers(estimate: Ellipsoid, pursuers: Any) -> np.ndarray:
    """Pursuers as a read-only (N, d) float array; wrong shapes and non-finite entries named."""
    d = estimate.dim
    if d not in (2, 3):
        raise ValueError(f"the estimate must be 2-D or 3-D, got dimension {d}")
    P = np.array(pursuers, dtype=float)
    if P.ndim != 2 or P.shape[1] != d:
        raise ValueError(f"pursuers must be an (N, {d}) array to match the estimate, got shape {P.shape}")
    if P.shape[0] < 1:
        raise ValueError("at least one pursuer is required")
    if not np.isfinite(P).all():
        bad = ~np.all(np.isfinite(P), axis=1)
        raise ValueError(f"pursuer {int(np.argmax(bad))} has NaN or infinite coordinates")
    P.flags.writeable = False
    return P


def check_distinct(P: np.ndarray, index: np.ndarray, estimate: Ellipsoid, far: float | None = None) -> None:
    """Raise if two of the pursuers ``P`` (the original ``index``) coincide.

    Up to :data:`DISTINCT_PAIRS_MAX` pursuers all ``N (N - 1) / 2`` distances
    are compared; above, a k-d tree lists the candidate pairs (those within
    twice the tolerance) in ``O(N log N)``, with the same first-pair message.
    ``far``: ``max |P - center|`` if the caller has it already.
    """
    if P.shape[0] < 2:
        return
    if far is None:
        far = float(np.abs(P - estimate.center).max())
    size = far + math.sqrt(max(float(estimate.eig[0][-1]), 0.0))
    if P.shape[0] <= DISTINCT_FLOATS_MAX and _all_apart(P.tolist(), COINCIDENT_RTOL * size):
        return
    if P.shape[0] <= DISTINCT_PAIRS_MAX:
        i, j = _pairs(P.shape[0])  # the pairwise distances, vectorised
    else:
        ij = cKDTree(P).query_pairs(2.0 * COINCIDENT_RTOL * size, output_type="ndarray")
        if ij.shape[0] == 0:
            return
        ij = ij[np.lexsort((ij[:, 1], ij[:, 0]))]  # row-major, as _pairs
        i, j = ij[:, 0], ij[:, 1]
    gap = np.sqrt(((P[i] - P[j]) ** 2).sum(axis=1))
    if gap.min() <= COINCIDENT_RTOL * size:
        k = int(np.argmin(gap))  # the first closest pair, as (i, j) with i < j
        raise InvalidConfigurationError(f"pursuers {int(index[i[k]])} and {int(index[j[k]])} coincide")


def _all_apart(rows: list[list[float]], threshold: float) -> bool:
    """True when every pair of ``rows`` is farther apart than ``threshold``.

    The distances are numpy's of :func:`check_distinct`, bit for bit: exact squares
    summed left to right, as numpy reduces 2 or 3 entries, and the correctly rounded
    sqrt; so a False hands the same numbers to the numpy path, which names the pair.
    """
    pairs = itertools.combinations(rows, 2)
    if len(rows[0]) == 2:
        return all(
            math.sqrt((ax - bx) * (ax - bx) + (ay - by) * (ay - by)) > threshold
            for (ax, ay), (bx, by) in pairs
        )
    for a, b in pairs:
        s = 0.0
        for x, y in zip(a, b, strict=True):
            s += (x - y) * (x - y)
        if not math.sqrt(s) > threshold:
            return False
    return True
