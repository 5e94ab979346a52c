"""Which pursuer owns which part of the boundary: the certificate, the scan, exact breakpoints.

Boundedness certificate (:func:`certify`): the cell is bounded iff at
every sign change of some ``D_i`` another pursuer bounds the ray.  The set
of unbounded rays is closed; if it is not empty, one of its boundary points
is an endpoint of some validity interval (or the whole boundary of E is
uncovered, caught at the junctions), so checking those finitely many
parameters (closed form, :meth:`Boundary.validity_endpoints`) is an exact
certificate.

Ownership changes are bracketed by a scan of ``SCAN_POINTS`` parameter
values (evaluated in the same pass as the certificate, with ``kappa'``;
:mod:`pursuit.cell2d.search` proves that the scan missed no piece, or adds
the samples that find it),
started from the root of the cubic Hermite interpolant of the scan
(:func:`brackets`) and refined by a vectorised, bracket-safeguarded Newton
iteration on ``kappa_a - kappa_b`` with analytic derivatives
(:func:`pursuit.cell2d.roots.refine_roots`), so every piece is exact up to
round-off.  A sliver owned by a third pursuer at a root is detected and split
off (:func:`pursuit.cell2d.roots.exact_arcs`).  The period is then cut at the breakpoints and the
arc junctions into :class:`Arcs`.
"""

from __future__ import annotations

import bisect
import functools
from typing import NamedTuple

import numpy as np

from .boundary import Boundary
from .rays import Rays

__all__ = [
    "Arcs",
    "Brackets",
    "Scan",
    "assemble_arcs",
    "brackets",
    "certificate_samples",
    "certify",
    "converged_step",
    "quiet_ratio",
]

#: Parameter values of the ownership scan (a piece shorter than the spacing,
#: ``L / SCAN_POINTS``, with the same owner on both sides is found by
#: :mod:`pursuit.cell2d.search`, not by the scan).
SCAN_POINTS = 96
#: Relative tolerance (times the configuration's length scale) of the
#: boundedness certificate: a pursuer bounds a ray when kappa > tol / scale.
BOUNDED_RTOL = 1e-12
#: Stop refining a breakpoint when its bracket is this small (parameter units).
ROOT_XTOL = 1e-14
#: A Newton step shorter than this ends the iteration (its error is ~ step^2).
ROOT_STEP_TOL = 1e-6
_ROOT_MAX_ITER = 60
#: A validity endpoint moves by at most this (times the period) onto a zero of ``kappa`` (a larger
#: Newton step means a spurious root of the closed form, left as it is).
POLE_STEP_MAX = 1e-6
#: Rounds of sliver splitting in :func:`exact_arcs`.
_SLIVER_ROUNDS = 8


class Scan(NamedTuple):
    """The ownership scan: parameters (S,), ``kappa`` and ``kappa'`` of every pursuer (S, N)."""

    T: np.ndarray
    K: np.ndarray
    dK: np.ndarray


class Brackets(NamedTuple):
    """Ownership changes of the scan, shape (K,) each.

    ``[lo, hi]`` are neighbouring scan points (periodic), ``x0`` the
    Hermite starting guesses inside them, ``oa``/``ob`` the owners at
    ``lo``/``hi``, ``flo``/``fhi`` the values of ``kappa_oa - kappa_ob``
    there (opposite signs); ``owner0`` owns the first scan point (used when
    there is no bracket).
    """

    lo: np.ndarray
    hi: np.ndarray
    x0: np.ndarray
    oa: np.ndarray
    ob: np.ndarray
    flo: np.ndarray
    fhi: np.ndarray
    owner0: int


class Arcs(NamedTuple):
    """Boundary pieces ``[lo, hi)`` in the parameter ``T`` and the owner of each, (K,) each."""

    lo: np.ndarray
    hi: np.ndarray
    owner: np.ndarray


@functools.lru_cache(maxsize=16)
def _unit_grid(m: int) -> np.ndarray:
    """``m`` evenly spaced points ``j / m`` of [0, 1) (read-only; a constant of ``m``)."""
    x = np.arange(m) / m
    x.flags.writeable = False
    return x


def certify(
    rays: Rays, P: np.ndarray, scan_points: int = SCAN_POINTS
) -> tuple[bool, Scan, tuple[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The exact boundedness certificate (module doc) and the ownership scan, in one evaluation.

    ``P`` (N, 2) are the pursuers (``rays.pursuers`` as a real array).  A
    pursuer bounds a ray when ``kappa > BOUNDED_RTOL / scale``, ``scale``
    the configuration's length scale.  Also returns every parameter
    evaluated (validity endpoints, junctions, the boundary's seeds, the
    scan) with ``kappa`` and ``kappa'`` there, the starting samples of
    :func:`pursuit.cell2d.search.complete_samples`, and the validity
    endpoints (moved by one Newton step onto the zeros of ``kappa``) with
    their pursuers.
    """
    bnd = rays.boundary
    dP = rays.offsets  # p_i - mu, cached on the rays (so is their scale, used again by exact_gaps)
    scale = rays.scale
    Tv, own = bnd.validity_endpoints(P, dP)
    scan, (T, K, dK), Kc = certificate_samples(rays, Tv, own, scan_points)
    rows = np.arange(Tv.size)
    # one Newton step puts the poles on the zeros of the kappa evaluated (its D may be the
    # exact one of pursuit.cell2d.gaps, whose zeros the closed form misses by its rounding)
    step = quiet_ratio(K[rows, own], dK[rows, own])
    poles = np.where(np.abs(step) <= POLE_STEP_MAX * bnd.period, Tv - step, Tv)  # NaN fails
    return bool(Kc.max(axis=1).min() > BOUNDED_RTOL / scale), scan, (T, K, dK), (poles, own)


def certificate_samples(
    rays: Rays, Tv: np.ndarray, own: np.ndarray, scan_points: int
) -> tuple[Scan, tuple[np.ndarray, np.ndarray, np.ndarray], np.ndarray]:
    """``kappa`` and ``kappa'`` of every owner at the certificate's parameters and the scan's, in one pass.

    Parameters
    ----------
    rays : Rays
        The owners (a :class:`pursuit.cell2d.walls.WalledRays` adds the walls as owners).
    Tv, own : ndarray, shape (V,)
        The validity endpoints and the owner whose limiting ray each is.
    scan_points : int
        ``S``: the scan is ``T_s = s L / S``, ``s = 0..S-1`` (``L`` the period).

    Returns
    -------
    scan : Scan
        ``T_s`` (S,) and ``kappa``, ``kappa'`` there (S, n_owners): their derivatives give the
        breakpoints' Hermite starting guesses.
    samples : tuple of ndarray
        ``T = [Tv, junctions, T_s]`` (M,) and ``kappa``, ``kappa'`` (M, n_owners) at ``T``.
    Kc : ndarray, shape (V + J, n_owners)
        ``kappa`` at the endpoints and the ``J`` junctions, with ``-inf`` at ``(v, own[v])`` (an
        owner never bounds its own limiting ray): the certificate asks each row's maximum to be
        ``> BOUNDED_RTOL / scale``.
    """
    bnd = rays.boundary
    scan_T = _unit_grid(scan_points) * bnd.period
    junctions = bnd.junctions
    T = np.concatenate([Tv, junctions, scan_T])
    K, dK = rays.kappa_slope(T)
    scan = Scan(scan_T, K[-scan_points:], dK[-scan_points:])
    Kc = K[: Tv.size + junctions.size].copy()
    Kc[np.arange(Tv.size), own] = -np.inf
    return scan, (T, K, dK), Kc


def quiet_ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """``num / den`` elementwise, ``inf`` or NaN where ``den = 0``, without a warning.

    The callers treat those as failed tests.  The ``errstate`` context is
    entered only when some ``den`` is zero: it costs more than the division.
    """
    if (den != 0.0).all():
        return num / den
    with np.errstate(divide="ignore", invalid="ignore"):
        return num / den


def brackets(scan: Scan, period: float) -> Brackets:
    """Ownership changes of the scan and their Hermite starting guesses."""
    K, dK = scan.K, scan.dK
    owner = np.argmax(K, axis=1)
    nxt = np.concatenate([owner[1:], owner[:1]])  # periodic: the last point's successor is T = 0
    change = np.flatnonzero(owner != nxt)
    j = change + 1
    j[j == owner.size] = 0
    lo = scan.T[change]
    hi = lo + period / owner.size
    # the few brackets' values in plain Python (the same differences as the vectorised form)
    rows = np.concatenate([change, j])
    oa, ob = owner[change], nxt[change]
    Kr, dKr, a_l, b_l = K[rows].tolist(), dK[rows].tolist(), oa.tolist(), ob.tolist()
    nb = len(a_l)
    flo, fhi, dlo, dhi = [], [], [], []
    for k, (a, b) in enumerate(zip(a_l, b_l)):
        K0, K1, d0, d1 = Kr[k], Kr[nb + k], dKr[k], dKr[nb + k]
        flo.append(K0[a] - K0[b])
        fhi.append(K1[a] - K1[b])
        dlo.append(d0[a] - d0[b])
        dhi.append(d1[a] - d1[b])
    x0 = hermite_guess(lo.tolist(), hi.tolist(), flo, fhi, dlo, dhi)
    return Brackets(lo, hi, x0, oa, ob, np.array(flo), np.array(fhi), int(owner[0]))


def hermite_guess(
    lo: np.ndarray | list[float],
    hi: np.ndarray | list[float],
    flo: np.ndarray | list[float],
    fhi: np.ndarray | list[float],
    dlo: np.ndarray | list[float],
    dhi: np.ndarray | list[float],
) -> np.ndarray:
    """Root of the cubic Hermite interpolant of ``f`` on each bracket, shape (K,).

    ``f`` and ``f'`` are known at both ends from the scan, so the cubic
    locates a simple root to ``O(h^4)`` (``h`` the scan spacing) and one
    Newton step on the true ``f`` usually meets ``ROOT_STEP_TOL``.  Plain
    floats: there are only about as many brackets as pursuers, and the
    guess needs no accuracy guarantee (:func:`refine_roots` is safeguarded).
    """
    out = []
    cols = [x.tolist() if isinstance(x, np.ndarray) else x for x in (lo, hi, flo, fhi, dlo, dhi)]
    for a, b, y0, y1, g0, g1 in zip(*cols):
        h = b - a
        d0, d1 = g0 * h, g1 * h
        # H(s) = y0 + d0 s + c2 s^2 + c3 s^3 on s in [0, 1]
        c2 = 3.0 * (y1 - y0) - 2.0 * d0 - d1
        c3 = 2.0 * (y0 - y1) + d0 + d1
        s = y0 / (y0 - y1) if y0 != y1 else 0.5  # the secant root
        for _ in range(4):
            dH = (3.0 * c3 * s + 2.0 * c2) * s + d0
            if dH == 0.0:
                break
            step = (((c3 * s + c2) * s + d0) * s + y0) / dH
            s -= step
            if not 0.0 < s < 1.0:
                s = y0 / (y0 - y1) if y0 != y1 else 0.5
                break
            if abs(step) <= 1e-12:
                break
        out.append(a + s * h)
    return np.array(out)


def converged_step(
    h: np.ndarray, bnd: Boundary, ka: np.ndarray, dka: np.ndarray, kb: np.ndarray, dkb: np.ndarray
) -> np.ndarray:
    """True where a Newton step ``h >= 0`` ends the root iteration: ``ROOT_STEP_TOL`` at the local scale.

    After a step ``h`` the error is ``~h^2 / ell`` with ``ell`` the scale on
    which ``f`` bends; ``ell ~ min |kappa_i / kappa_i'|`` (the log-derivative
    of a ray length: near a pursuer at distance ``delta`` from a flat side,
    ``kappa = 2 delta / s^2`` at distance ``s`` from its foot point and
    ``ell = s / 2``, far below the scan spacing).  So the tolerance is
    ``ROOT_STEP_TOL`` times ``min(1, ell / spacing)``, tested without
    division (False for NaN): unchanged in an ordinary cell (``ell ~ 1``).
    """
    tol = ROOT_STEP_TOL * bnd.resolution
    tol_ell = tol * (SCAN_POINTS / bnd.period)
    return (h <= tol) & (h * np.abs(dka) <= tol_ell * np.abs(ka)) & (h * np.abs(dkb) <= tol_ell * np.abs(kb))


def assemble_arcs(
    roots: np.ndarray, right: np.ndarray, owner0: int, period: float, junctions: np.ndarray
) -> Arcs:
    """Arcs from breakpoints ``roots`` and the owners right of them.

    The period is cut at the breakpoints and the arc junctions; a piece's
    owner is the right owner of the last breakpoint at or before its
    start (cyclically).  Plain Python: about as many breakpoints as pursuers.
    """
    per = period
    pairs = sorted(zip(np.mod(roots, per).tolist(), right.tolist()))
    if not pairs:  # one owner all round (possible only in exotic cases)
        pairs = [(0.0, owner0)]
    rts = [t for t, _ in pairs]
    cuts = sorted(set(rts).union(junctions.tolist()))
    ends = [*cuts[1:], cuts[0] + per]
    keep = [i for i in range(len(cuts)) if ends[i] > cuts[i]]
    return Arcs(
        np.array([cuts[i] for i in keep]),
        np.array([ends[i] for i in keep]),
        # bisect_right - 1 == -1 wraps to the last breakpoint
        np.array([pairs[bisect.bisect_right(rts, cuts[i]) - 1][1] for i in keep], dtype=int),
    )
