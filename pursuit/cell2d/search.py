"""The complete ownership search: boundary samples between which no piece can hide.

The fixed ownership scan (:mod:`pursuit.cell2d.ownership`) cannot see a
piece narrower than its spacing whose neighbours on both sides have the
same owner: a pursuer at distance ``delta << 1`` from E owns a piece of
width ``~sqrt(delta)``, and on a thin estimate a pursuer in front of a flat
side owns a piece inside the few scan points there.  This module makes the
sample set *provably* complete, from three facts.

1. **Unimodality.**  On its validity arc (``D_i > 0``) ``kappa_i`` has one
   critical point, its maximum ``2 / delta_i`` at ``T*_i``, the parameter
   of the closest point of E to ``p_i``.  The boundary point
   ``q_i(T) = a + r_i n`` runs along ``C_i = {q | |q - p_i| = dist(q, E)}``,
   a C^1 curve (``dist(., E)`` is C^1 outside the convex E) whose normal is
   ``w - n`` (``w`` the unit vector from ``p_i`` to ``q``), and ``T -> q_i``
   is a homeomorphism of the validity arc onto ``C_i``.  ``r_i = |q - p_i|``
   is stationary along ``C_i`` only where the tangent is orthogonal to
   ``w``, i.e. ``w = -n``: ``p_i = a + 2 r n`` is on the normal ray of ``a``,
   and the normal rays of a convex set do not cross outside it, so ``a`` is
   the closest point.  Hence ``kappa_i`` increases before ``T*_i`` and
   decreases after it (also across the junctions of a segment), and is
   ``<= 0`` off the validity arc.
2. **A piece is an arc of a convex curve cut by lines.**  ``P_i = {q |
   |q - p_i| <= dist(q, E)} = ∩_{x in E} {q | |q - p_i| <= |q - x|}`` is
   convex with boundary ``C_i``; pursuer ``i`` beats ``j`` on a ray iff
   ``q_i(T)`` lies on ``p_i``'s side of their bisector.  A line meets a
   strictly convex curve at most twice, so ``kappa_i = kappa_j > 0`` holds
   at most at two parameters (``C_i`` contains a segment only for a
   degenerate E, and then only along a bisector with a point of E).
3. **Certificate.**  Let every ``T*_i`` (where it may matter), every
   validity endpoint and every junction be samples.  Between neighbouring
   samples ``T_1 < T_2`` every ``kappa_i`` is then monotone (or ``<= 0``),
   so ``sup kappa_i = max(kappa_i(T_1), kappa_i(T_2))`` there, while the
   envelope is at least ``L = max_j min(kappa_j(T_1), kappa_j(T_2))``.  If
   every pursuer that owns neither end has ``sup kappa_i < L`` the interval
   is *certified*: only the two end owners own points of it, and if they
   differ, ``kappa_a - kappa_b`` changes sign there exactly once (an odd
   number of sign changes, at most two by fact 2).

:func:`complete_samples` starts from the scan, the validity endpoints and
the junctions (all evaluated by :func:`pursuit.cell2d.ownership.certify`),
adds ``T*_i`` for every pursuer whose maximum may lie in an uncertified
interval (:meth:`Boundary.closest_parameters`), and bisects the other
uncertified intervals, until every interval is certified or narrower than
``SEARCH_XTOL`` (a piece that narrow changes the area by less than its
width times the local ray length squared).  Every piece of any width is
thus found, or the certificate says that there is none.  In the common
case every interval is certified at once (about 20 small numpy operations).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from .ownership import Brackets, hermite_guess
from .rays import Rays

__all__ = [
    "Samples",
    "complete_samples",
    "count_changes",
    "sample_brackets",
    "sorted_samples",
    "tied_elsewhere",
]

#: Relative margin of the certificate (rounding of the kappa values).
CERT_RTOL = 1e-12
#: Uncertified intervals narrower than this (times the period) are not bisected further.
SEARCH_XTOL = 1e-13
#: Up to this many pursuers, reductions over them run row by row.
_ROW_LOOP = 12
#: Rounds of seeding and bisection (each is one vectorised evaluation).
SEARCH_ROUNDS = 64


class Samples(NamedTuple):
    """Boundary samples sorted by their position ``T mod period`` (M,), ``kappa`` and ``kappa'`` (N, M).

    Pursuer-major, so that the reductions over pursuers run over the outer axis (fast for small N).
    """

    T: np.ndarray
    K: np.ndarray
    dK: np.ndarray


def sorted_samples(T: np.ndarray, K: np.ndarray, dK: np.ndarray, period: float) -> Samples:
    """The samples ``T`` (M,), ``K``, ``dK`` (M, N) ordered by ``T mod period`` (``kappa`` is periodic)."""
    pos = np.mod(T, period)
    order = np.argsort(pos, kind="stable")
    return Samples(pos[order], K[order].T, dK[order].T)


def _next(x: np.ndarray) -> np.ndarray:
    """``x`` at the next sample (periodic), along the last axis."""
    return np.concatenate([x[..., 1:], x[..., :1]], axis=-1)


def _over_pursuers(ufunc: np.ufunc, x: np.ndarray) -> np.ndarray:
    """``ufunc`` reduced over the pursuers (rows) of ``x`` (N, M): row by row for a few (numpy's
    reduction over a short axis costs several times more than a handful of row operations)."""
    if x.shape[0] <= _ROW_LOOP:
        return functools.reduce(ufunc, x)
    return ufunc.reduce(x, axis=0)


def uncertified(
    smp: Samples, peak_known: np.ndarray
) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray, np.ndarray]] | None:
    """Pursuers that may own a point inside each interval ``[T_k, T_k+1]`` without owning an end.

    Returns ``cand`` (N, M), ``peak`` (N, M) where the reason is that
    ``T*_i`` (not yet a sample: ``~peak_known``) may lie inside, and the end
    owners and ``kappa`` at the interval ends ``(own1, own2, K2)`` (for
    :func:`tied_elsewhere`); None when every interval is certified at once
    (no candidate: the common case).  The end
    owners always pass the bound test ``U >= L``, so an interval needs a
    closer look only if more pursuers pass it than it has end owners, or if
    the maximum of a pursuer that owns neither end may lie inside (the
    common case: each pursuer's maximum lies in its own piece).
    """
    K1, dK1 = smp.K, smp.dK
    K2 = _next(K1)
    U = np.maximum(K1, K2)
    L = _over_pursuers(np.maximum, np.minimum(K1, K2))
    thr = L - CERT_RTOL * np.abs(L)
    own1 = K1.argmax(axis=0)
    own2 = _next(own1)
    cols = np.arange(own1.size)
    Ux = U.copy()
    Ux[own1, cols] = -np.inf
    Ux[own2, cols] = -np.inf
    bad = bool((Ux >= thr).any())
    rising = dK1 >= 0.0
    if not bad:
        # rising (or flat) at T_1 and falling at T_2: the maximum may be inside; plain Python
        # over those few (pursuer, interval) pairs (about one per pursuer)
        i, r = np.nonzero(rising & ~_next(rising))
        o1, known = own1.tolist(), peak_known.tolist()
        M = len(o1)
        if not any(
            o1[k] != j and o1[k + 1 if k + 1 < M else 0] != j and not known[j]
            for j, k in zip(i.tolist(), r.tolist())
        ):
            return None
    cand = np.zeros(K1.shape, dtype=bool)
    pk = np.zeros(K1.shape, dtype=bool)
    others = np.isfinite(Ux)
    dK2 = _next(dK1)
    # kappa ~ 0 at both ends if they are the validity endpoints
    pk[:] = others & rising & (dK2 <= 0.0) & ((U > 0.0) | (dK1 > 0.0) & (dK2 < 0.0))
    pk &= ~peak_known[:, None]
    cand[:] = others & (U > 0.0) & (U >= thr) | pk
    return cand, pk, (own1, own2, K2)


def tied_elsewhere(
    smp: Samples,
    cand: np.ndarray,
    first_wall: int,
    owners: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """``cand`` (N, M) without the pairs (interval ``k`` owned by ``a`` at both ends, candidate ``b``)
    for which a *certified* interval elsewhere changes owner between ``a`` and ``b`` (walls only).

    There ``kappa_a = kappa_b`` at a point of the envelope (only ``a`` and ``b``
    own that interval), which is ``> 0`` (the cell is bounded): one of the at
    most two positive ties of the pair (fact 2; one for two walls).  In ``k``,
    where ``kappa_a > kappa_b`` at both ends, their ties are even in number and
    positive (the validity endpoints are samples, so ``kappa_a > 0`` on all of
    ``k`` by unimodality, and ``b`` can own a point only where ``kappa_b > 0``),
    hence none: ``b`` owns nothing there.  Applied only to pairs with a wall
    (owner ``>= first_wall``), so that a cell without walls is searched as before.
    ``owners``: the end owners of the intervals and ``kappa`` at their ends,
    ``(own1, own2, K2)``, if :func:`uncertified` has them already.
    """
    K = smp.K
    if owners is None:
        own1 = K.argmax(axis=0)
        own2 = _next(own1)
        K2 = _next(K)
    else:
        own1, own2, K2 = owners
    done = ~cand.any(axis=0) & (own1 != own2)
    if not done.any():
        return cand
    n = K.shape[0]
    known = np.zeros((n, n), dtype=bool)
    known[own1[done], own2[done]] = True
    known |= known.T
    wall = np.arange(n) >= first_wall
    # candidates b of intervals k owned by a at both ends, the pair (a, b) tied elsewhere, with a wall
    b, k = np.nonzero(cand & (own1 == own2)[None, :])
    a = own1[k]
    drop = known[a, b] & (wall[a] | wall[b]) & (K[b, k] < K[a, k]) & (K2[b, k] < K2[a, k])
    out = cand.copy()
    out[b[drop], k[drop]] = False
    return out


def complete_samples(rays: Rays, smp: Samples) -> Samples:
    """Seed and bisect until every interval between samples is certified (module doc)."""
    bnd = rays.boundary
    period = bnd.period
    peak_known = np.zeros(smp.K.shape[0], dtype=bool)
    first_wall = getattr(rays, "n_pursuers", None)  # walls are owners first_wall.. (pursuit.cell2d.walls)
    for _ in range(SEARCH_ROUNDS):
        found = uncertified(smp, peak_known)
        if found is None:
            break
        cand, peak, owners = found
        if first_wall is not None and cand.any():
            cand = tied_elsewhere(smp, cand, first_wall, owners)
            peak &= cand
        if not cand.any():
            break
        new = []
        seed = peak.any(axis=1)
        if seed.any():
            i = np.flatnonzero(seed)
            new.append(rays.peak_parameters(i))
            peak_known[i] = True
        k = np.flatnonzero((cand & ~peak).any(axis=0))
        lo = smp.T[k]
        hi = np.append(smp.T[1:], smp.T[0] + period)[k]
        wide = hi - lo > SEARCH_XTOL * period
        new.append(0.5 * (lo[wide] + hi[wide]))
        T = np.concatenate(new)
        if T.size == 0:
            break
        K, dK = rays.kappa_slope(T)
        smp = sorted_samples(
            np.concatenate([smp.T, T]), np.concatenate([smp.K.T, K]), np.concatenate([smp.dK.T, dK]), period
        )
    return smp


def count_changes(smp: Samples) -> int:
    """Number of owner changes between neighbouring samples (periodic)."""
    own = smp.K.argmax(axis=0)
    return int(np.count_nonzero(own[1:] != own[:-1])) + int(own[-1] != own[0])


def sample_brackets(smp: Samples, period: float) -> Brackets:
    """Ownership changes between neighbouring samples and their Hermite starting guesses."""
    T, K, dK = smp
    owner = K.argmax(axis=0)
    j = np.roll(np.arange(owner.size), -1)
    change = np.flatnonzero(owner != owner[j])
    j = j[change]
    lo = T[change]
    hi = np.where(j == 0, T[0] + period, T[j])
    oa, ob = owner[change], owner[j]
    flo = K[oa, change] - K[ob, change]
    fhi = K[oa, j] - K[ob, j]
    x0 = hermite_guess(lo, hi, flo, fhi, dK[oa, change] - dK[ob, change], dK[oa, j] - dK[ob, j])
    return Brackets(lo, hi, x0, oa, ob, flo, fhi, int(owner[0]))
