"""Exact breakpoints between owners: safeguarded Newton on ``kappa_a - kappa_b``, and slivers.

Split from :mod:`pursuit.cell2d.ownership` (which brackets the breakpoints):
:func:`refine_roots` refines every bracket to round-off, :func:`exact_arcs`
splits off the sliver a third pursuer owns at a root and assembles the pieces.
"""

from __future__ import annotations

import math

import numpy as np

from .ownership import (
    _ROOT_MAX_ITER,
    _SLIVER_ROUNDS,
    ROOT_STEP_TOL,
    ROOT_XTOL,
    SCAN_POINTS,
    Arcs,
    Brackets,
    assemble_arcs,
)
from .rays import Rays

__all__ = ["exact_arcs", "no_sliver", "refine_roots"]


def refine_roots(rays: Rays, br: Brackets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots of ``f = kappa_oa - kappa_ob`` bracketed in ``[lo, hi]`` of ``br``, shape (K,).

    Newton's method with the analytic ``df/dT`` from the guesses ``br.x0``
    (the midpoint where a guess is outside its bracket), safeguarded by
    bisection (plain Python over the few brackets, one vectorised evaluation
    of every bracket per iteration).  A Newton step below
    ``ROOT_STEP_TOL`` (scaled down for a bracket narrower than the scan
    spacing, whose ``f`` varies on that smaller scale) ends the iteration.

    Returns
    -------
    root : ndarray, shape (K,)
    x_last, K_last : ndarray, shapes (K,) and (K, N)
        The last point evaluated (within ``ROOT_STEP_TOL`` of the root
        unless the bracket collapsed) and every pursuer's ``kappa`` there,
        for the sliver check without another evaluation.
    """
    bnd = rays.boundary
    # plain Python per bracket (a few): the same floating-point operations as the vectorised form
    # (np.where / np.minimum / converged_step elementwise); a zero slope gives the bisection step,
    # as numpy's inf or NaN Newton step does
    lo, hi = br.lo.tolist(), br.hi.tolist()
    ia, ib = br.oa.tolist(), br.ob.tolist()
    x = [g if g > a and g < b else 0.5 * (a + b) for g, a, b in zip(br.x0.tolist(), lo, hi)]  # NaN fails
    # whether f > 0 on the lo side of the sign change; a tie exactly at a scan sample makes f = 0
    # at one end, and then only the other end's sign tells (flo = 0 read as "f < 0 at lo" sent
    # the bisection to hi: a whole scan interval given to the wrong owner)
    pos = [a > 0.0 or b < 0.0 for a, b in zip(br.flo.tolist(), br.fhi.tolist())]
    # brackets narrower than the scan spacing hold features of their own, smaller scale
    base = ROOT_STEP_TOL * bnd.resolution
    rel = [(b - a) * (SCAN_POINTS / bnd.period) for a, b in zip(lo, hi)]
    step_tol = [base * (1.0 if v >= 1.0 else v) for v in rel]  # np.minimum(1, v), NaN kept
    tol = ROOT_STEP_TOL * bnd.resolution  # converged_step's tolerances
    tol_ell = tol * (SCAN_POINTS / bnd.period)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(_ROOT_MAX_ITER):
            xa = np.array(x)
            K, dK = rays.kappa_slope(xa)
            Kl, dKl = K.tolist(), dK.tolist()
            new_x = []
            finished = True
            for k, (xk, a, b) in enumerate(zip(x, ia, ib)):
                ka, kb, dka, dkb = Kl[k][a], Kl[k][b], dKl[k][a], dKl[k][b]
                new, done = _step(k, xk, ka - kb, dka - dkb, lo, hi, pos[k])
                # quadratic convergence: after a Newton step of size h the error is ~h^2
                h = abs(new - xk)
                small = (
                    h <= step_tol[k]
                    and h <= tol
                    and h * abs(dka) <= tol_ell * abs(ka)
                    and h * abs(dkb) <= tol_ell * abs(kb)
                )
                finished = finished and ((small and not done[0]) or done[1])
                new_x.append(new)
            if finished:
                return np.array(new_x), xa, K
            x = new_x
    xa = np.array(x)
    return xa, xa, rays.kappa(xa)


def _step(
    k: int, xk: float, f: float, den: float, lo: list[float], hi: list[float], pos: bool
) -> tuple[float, tuple[bool, bool]]:
    """Bracket ``k``'s next point from ``x_k`` with ``f`` and slope ``den`` there; ``lo``/``hi`` updated.

    Returns the Newton point (the bracket's midpoint where it leaves the
    bracket, or the slope is zero, as numpy's inf or NaN step does), and
    ``(out, stop)``: whether it was replaced, and whether the bracket
    collapsed (``ROOT_XTOL``) or ``f = 0``.
    """
    # keep the sign change inside [lo, hi]
    if (f > 0.0) == pos:
        lo[k] = xk
    else:
        hi[k] = xk
    new = xk - f / den if den != 0.0 else math.nan
    out = not (new >= lo[k] and new <= hi[k])
    if out:
        new = 0.5 * (lo[k] + hi[k])
    return new, (out, hi[k] - lo[k] <= ROOT_XTOL or f == 0.0)


def no_sliver(Kx: np.ndarray, oa: np.ndarray, ob: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """True where no third pursuer beats both ``oa`` and ``ob`` in ``Kx`` (K, N), and the winner.

    ``Kx`` is evaluated near (within ``ROOT_STEP_TOL`` of) the root, so
    the better of ``oa`` and ``ob`` is the reference, not ``oa``.
    """
    best = np.argmax(Kx, axis=1)
    idx = np.arange(best.size)
    kab = np.maximum(Kx[idx, oa], Kx[idx, ob])
    return Kx[idx, best] <= kab + 1e-12 * np.abs(kab), best


def exact_arcs(rays: Rays, br: Brackets) -> Arcs:
    """Arcs covering one period with breakpoints refined to round-off, split at junctions.

    If a third pursuer beats both owners near a root it owns a sliver: the
    bracket is split there into one for (left owner, third) and one for
    (third, right owner), and those are refined in the next round.
    """
    roots, right = [np.empty(0)], [np.empty(0, dtype=int)]
    for _ in range(_SLIVER_ROUNDS):
        if br.lo.size == 0:
            break
        x, xs, Kx = refine_roots(rays, br)
        ok, best = no_sliver(Kx, br.oa, br.ob)
        if ok.all():
            roots.append(x)
            right.append(br.ob)
            break
        roots.append(x[ok])
        right.append(br.ob[ok])
        br = _split_at_slivers(rays, br, ~ok, best, xs, Kx)
    bnd = rays.boundary
    return assemble_arcs(np.concatenate(roots), np.concatenate(right), br.owner0, bnd.period, bnd.junctions)


def _split_at_slivers(
    rays: Rays, br: Brackets, bad: np.ndarray, best: np.ndarray, xs: np.ndarray, Kx: np.ndarray
) -> Brackets:
    """Brackets ``[lo, xs]`` for ``(a, c)`` and ``[xs, hi]`` for ``(c, b)`` where ``c`` beats both at ``xs``.

    Their starting guesses are the secant roots.
    """
    c = best[bad]
    xs = xs[bad]
    lo, hi, oa, ob = (
        np.concatenate([br.lo[bad], xs]),
        np.concatenate([xs, br.hi[bad]]),
        np.concatenate([br.oa[bad], c]),
        np.concatenate([c, br.ob[bad]]),
    )
    Ke = rays.kappa(np.concatenate([lo[: c.size], hi[c.size :]]))
    fx = Kx[bad, oa[: c.size]] - Kx[bad, c]  # < 0
    j = np.arange(c.size)
    flo = np.concatenate([Ke[j, oa[: c.size]] - Ke[j, c], Kx[bad, c] - Kx[bad, ob[c.size :]]])
    fhi = np.concatenate([fx, Ke[j + c.size, c] - Ke[j + c.size, ob[c.size :]]])
    with np.errstate(divide="ignore", invalid="ignore"):
        x0 = lo - flo * (hi - lo) / (fhi - flo)
    return Brackets(lo, hi, x0, oa, ob, flo, fhi, br.owner0)
