"""A guaranteed prefilter of the pursuers that can own a piece of a 2-D cell (large teams).

The cell of an estimate ``E = E(mu, Sigma)`` against pursuers ``p_1..p_N`` is

.. math::  V = \\{q \\mid \\operatorname{dist}(q, E) \\le \\min_i |q - p_i|\\}

(:class:`pursuit.cell2d.Cell2D`).  With many pursuers only a few, those
around ``E``, own a piece of its boundary, yet the exact computation costs
``O(N)`` per boundary evaluation.  :func:`prefilter` returns a subset ``K``
of the pursuers for which the cell ``V_K`` of ``K`` alone *is* ``V``, and on
which every excluded pursuer is strictly beaten, so that boundary, owners,
area and fluxes computed from ``K`` are those of all pursuers (an excluded
pursuer has zero flux).

Proof
-----
Write ``a_i = p_i - mu``, ``rho >= `` the largest semi-axis of ``E`` (so
``E`` lies in the disk ``B(mu, rho)``), and for a subset ``S`` let ``V_S``
be the cell of ``S`` alone; fewer constraints give a larger set,
``V ⊂ V_K ⊂ V_S`` for ``S ⊂ K``.

1. *An outer set of* ``V_S``.  For ``q = mu + t u`` (``|u| = 1``) in ``V_S``
   and ``i`` in ``S``: ``t - rho <= dist(q, E) <= |q - p_i|``.  If
   ``t > rho``, squaring gives ``2 t (u^T a_i - rho) <= |a_i|^2 - rho^2``,
   hence ``t <= f_i(u) = (|a_i|^2 - rho^2) / (2 (u^T a_i - rho))`` wherever
   ``u^T a_i > rho``.  So ``V_S ⊂ W_S = {mu + t u | t <= R(u)}`` with
   ``R(u) = max(rho, min_i f_i(u))``.
2. *A polygon around* ``W_S``.  Split the directions into ``M`` sectors of
   width ``Delta = 2 pi / M <= pi / 4``.  On a sector the minimum of
   ``u^T a_i = |a_i| cos(theta - alpha_i)`` is at an end, unless the sector
   contains ``alpha_i + pi``, and then both ends are ``< 0 < rho`` (no bound
   is taken from ``i``).  With ``m_ik`` the smaller end value, ``R <= R_k =
   max(rho, min_{i: m_ik > rho} (|a_i|^2 - rho^2) / (2 (m_ik - rho)))`` on
   sector ``k``, and the sector of radius ``R_k`` lies in the convex hull of
   ``mu``, ``mu + R_k u(theta_k)``, ``mu + R_k u(theta_k+1)`` and
   ``mu + R_k / cos(Delta/2) u(theta_mid)``.  So ``W_S`` lies in the hull of
   those ``3 M`` points ``X`` (and ``mu``), and it is bounded when every
   ``R_k`` is finite.
3. *Exclusion.*  Let ``j`` be a pursuer outside ``K ⊃ S`` with
   ``h_j = max_{x in X} (x - mu)^T a_j < |a_j|^2 / 2``.  For every ``q`` in
   ``V_K ⊂ W_S``: ``(q - mu)^T a_j <= h_j < |a_j|^2 / 2``, i.e.
   ``|q - p_j| > |q - mu| >= dist(q, E)`` (``mu`` is in ``E``).  Hence ``q``
   satisfies ``j``'s constraint strictly: ``V_K = V_{K ∪ {j}}``, and ``j``
   attains ``min_i |q - p_i|`` at no point of the cell, so it owns no piece
   and has zero flux.  By induction over the excluded pursuers, ``V_K = V``
   with the same owners.  Conversely, every pursuer that owns a piece of
   ``V`` fails the test, so it is in ``K``.  A cheaper sufficient condition
   screens most pursuers first: ``|a_j| > 2 max_X |x - mu|`` implies the test.

All bounds carry margins far above rounding, so the certificate holds in
floating point: ``rho`` and ``R_k`` are inflated by the relative
``PREFILTER_RTOL``, ``m_ik`` is lowered and ``|a_i|^2 - rho^2`` raised by
``BOUND_RTOL`` times ``|a_i|`` and ``|a_i|^2`` (they may cancel), and
``h_j`` must clear ``|a_j|^2 / 2`` by ``PREFILTER_RTOL |a_j| max_X |x - mu|``
(the scale of its terms).  The offsets ``a_i`` are computed as ``p_i - mu``,
as :class:`pursuit.cell2d.Cell2D` computes them, so the guarantee is about
the configuration that the cell computation sees.

The seed ``S`` holds the pursuers nearest to ``mu``, the nearest one in
each of a few angular sectors around it (so that it surrounds ``mu`` when
the team does) and those within ``rho`` of ``mu``; ``S`` grows by the
failing pursuers nearest to ``mu`` (or, while ``W_S`` is unbounded, by those
bounding an open sector) until no pursuer outside it fails.  If ``W_S``
stays unbounded (the pursuers do not surround ``E`` far enough beyond the
disk ``B(mu, rho)``), every pursuer is kept: the prefilter never loses a
guarantee, only speed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from setmem import Ellipsoid

__all__ = ["PREFILTER_MIN", "prefilter"]

#: Relative safety margin of every bound of the certificate (module doc).
PREFILTER_RTOL = 1e-9
#: Absolute margins (relative to ``|a_i|``) of the sector bounds, which may cancel (module doc).
BOUND_RTOL = 1e-12
#: Number of direction sectors ``M`` of the outer polygon (module doc, step 2).
SECTORS = 128
#: Teams up to this size are not worth filtering (the cell costs about as much as the filter):
#: :class:`pursuit.SafeReachableSet` filters only larger 2-D teams.
PREFILTER_MIN = 24
#: The seed holds the pursuers nearest to ``mu`` ...
SEED_NEAREST = 6
#: ... and the nearest in each of this many angular sectors around it.
SEED_SECTORS = 12
#: At most this many rounds of growth of the seed before every pursuer is kept.
MAX_ROUNDS = 32

_THETA = np.linspace(0.0, 2.0 * np.pi, SECTORS + 1)
_U = np.column_stack([np.cos(_THETA), np.sin(_THETA)])  # sector ends, (M + 1, 2)
_MID = 0.5 * (_THETA[:-1] + _THETA[1:])
_UMID = np.column_stack([np.cos(_MID), np.sin(_MID)]) / math.cos(math.pi / SECTORS)  # (M, 2)


def _sector_radii(A: np.ndarray, rho: float) -> np.ndarray:
    """Upper bounds ``R_k`` of the radial function of ``W_S`` on each sector (module doc, step 2), (M,).

    ``A`` (s, 2) are the offsets ``a_i = p_i - mu`` of ``S``; ``inf`` where no pursuer bounds the sector.
    """
    dots = _U @ A.T  # u(theta_k)^T a_i, (M + 1, s)
    a2 = (A * A).sum(axis=1)
    # smallest value on each sector (valid where > rho), lowered by the margin
    m = np.minimum(dots[:-1], dots[1:]) - BOUND_RTOL * np.sqrt(a2)
    c = 0.5 * (a2 - rho * rho) + BOUND_RTOL * a2
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(m > rho, c / (m - rho), np.inf)
    return np.maximum(f.min(axis=1), rho) * (1.0 + PREFILTER_RTOL)


def _outer_points(R: np.ndarray) -> np.ndarray:
    """The points ``X - mu`` whose hull contains ``W_S - mu`` (module doc, step 2), (3 M, 2)."""
    ends = np.concatenate([R[:, None] * _U[:-1], R[:, None] * _U[1:]])
    return np.concatenate([ends, R[:, None] * _UMID])


def _failing(A: np.ndarray, out: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Indices among ``out`` of the pursuers that may reach ``W_S`` (fail the exclusion test, step 3)."""
    X = _outer_points(R)
    reach = float(np.sqrt((X * X).sum(axis=1).max()))
    a2 = (A[out] * A[out]).sum(axis=1)
    near = out[a2 <= (2.0 * reach * (1.0 + PREFILTER_RTOL)) ** 2]  # the others pass the cheap test
    if near.size == 0:
        return near
    h = (A[near] @ X.T).max(axis=1)
    a2 = (A[near] * A[near]).sum(axis=1)
    return near[h >= 0.5 * a2 - PREFILTER_RTOL * reach * np.sqrt(a2)]


def _bounding(A: np.ndarray, out: np.ndarray, open_: np.ndarray, rho: float) -> np.ndarray:
    """Indices among ``out`` of the pursuers that bound one of the ``open_`` sectors (``m_ik > rho``)."""
    dots = _U @ A[out].T
    m = np.minimum(dots[:-1], dots[1:])[open_]
    return out[(m > rho).any(axis=0)]


def _seed(A: np.ndarray, rho: float) -> np.ndarray:
    """The ``SEED_NEAREST`` pursuers nearest to ``mu``, the nearest in each of ``SEED_SECTORS`` angular
    sectors around it (so that the seed surrounds ``mu`` when the team does), and those within ``rho``.

    ``O(N)`` apart from one sort, so cheaper than a Delaunay triangulation; any seed is correct (the
    certificate decides), a good one only makes it close in fewer rounds with fewer pursuers.
    """
    d2 = (A * A).sum(axis=1)
    k = min(SEED_NEAREST, d2.size - 1)
    nearest = np.argpartition(d2, k)[: k + 1]
    sector = np.floor((np.arctan2(A[:, 1], A[:, 0]) + np.pi) * (SEED_SECTORS / (2.0 * np.pi))).astype(int)
    order = np.lexsort((d2, sector))
    first = order[np.r_[True, sector[order][1:] != sector[order][:-1]]]
    close = np.flatnonzero(d2 <= (rho * (1.0 + PREFILTER_RTOL)) ** 2)
    return np.union1d(np.union1d(nearest, first), close)


def _radius(estimate: Ellipsoid) -> float:
    """An upper bound ``rho`` of the largest semi-axis of ``estimate`` (with the margin)."""
    lam = float(np.max(estimate.eig[0]))
    return math.sqrt(max(lam, 0.0)) * (1.0 + PREFILTER_RTOL)


def prefilter(estimate: Ellipsoid, pursuers: Any) -> np.ndarray:
    """Sorted indices of the pursuers that may own a piece of the 2-D cell; the others provably own none.

    Parameters
    ----------
    estimate : setmem.Ellipsoid
        The 2-D estimate ``E(mu, Sigma)`` (any rank).
    pursuers : array_like, shape (N, 2)
        Pursuer positions, finite (those inside ``E`` may be included: they
        are kept if within the largest semi-axis of ``mu``, else excluded,
        which is correct since they own nothing).

    Returns
    -------
    kept : ndarray of int, shape (k,)
        Sorted indices ``K``: the cell of the pursuers ``K`` alone equals the
        cell of all ``N`` (same boundary, owners, area and fluxes; every
        excluded pursuer has zero flux), by the certificate of the module
        docstring.  All ``N`` indices when the certificate does not close.

    Raises
    ------
    TypeError
        If ``estimate`` is not a :class:`setmem.Ellipsoid`.
    ValueError
        If the estimate is not 2-D, ``pursuers`` is not an (N, 2) array, or
        has NaN or infinite entries.
    """
    if not isinstance(estimate, Ellipsoid):
        raise TypeError(f"estimate must be a setmem.Ellipsoid, got {type(estimate).__name__}")
    if estimate.dim != 2:
        raise ValueError(f"prefilter needs a 2-D estimate, got dimension {estimate.dim}")
    P = np.asarray(pursuers, dtype=float)
    if P.ndim != 2 or P.shape[1] != 2:
        raise ValueError(f"pursuers must be an (N, 2) array, got shape {P.shape}")
    if not np.isfinite(P).all():
        raise ValueError("pursuers have NaN or infinite coordinates")
    N = P.shape[0]
    everyone = np.arange(N)
    if N <= 3:
        return everyone
    A = P - np.asarray(estimate.center, dtype=float)
    rho = _radius(estimate)
    S = _seed(A, rho)
    chosen = np.zeros(N, dtype=bool)
    chosen[S] = True
    for _ in range(MAX_ROUNDS):
        R = _sector_radii(A[chosen], rho)
        open_ = ~np.isfinite(R)
        out = np.flatnonzero(~chosen)
        # W_S unbounded: grow by the pursuers that bound an open sector, else by those reaching W_S
        fail = _bounding(A, out, open_, rho) if open_.any() else _failing(A, out, R)
        if fail.size == 0:
            return everyone if open_.any() else np.flatnonzero(chosen)
        # grow by the nearest: they tighten W_S most, so fewer of the others fail next
        d2 = (A[fail] * A[fail]).sum(axis=1)
        chosen[fail[np.argsort(d2)[: max(8, int(chosen.sum()))]]] = True
    return everyone
