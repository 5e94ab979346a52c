"""Quadrature nodes on the cell boundary: Gauss-Legendre, adaptive halving, the fused first pass.

Each piece (arc of one owner) is split into sub-intervals no longer than
``L / MIN_SUBINTERVALS`` (``L`` the parameter period) and integrated by
Gauss-Legendre with ``GAUSS_NODES`` nodes (:func:`initial_nodes`);
sub-intervals whose Legendre tail is large (sharp peaks of ``r`` in
nearly unbounded cells) are halved adaptively (:func:`refined`).

When the area or flux is asked for before the pieces (the simulation's
path), the one Newton step the Hermite guesses of the breakpoints need
shares its evaluation with the quadrature nodes, which are then corrected
to first order in the step (:func:`fused_nodes`); so a typical cell costs
two boundary evaluations (the certificate's scan and this one).

At every node the geometry of the cell boundary is evaluated once
(:class:`Nodes`): ``q = a + r n`` with ``r = |d|^2 / (2 D)``, ``d = p - a``,
``D = d^T n``, its derivative ``q' = a' + r' n + r n'`` with
``r' = (-d^T a' - r D') / D``, and the Green integrand ``(q - mu) x q'``
(on a piece graded towards a pole, that integrand without its exact
derivative part, :mod:`pursuit.cell2d.polepieces`).
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import sys
import warnings
from typing import NamedTuple

import numpy as np

from ..errors import QuadratureWarning
from .boundary import Frames
from .fusedsteps import fused_steps
from .ownership import Arcs, Brackets, assemble_arcs
from .polepieces import graded_cuts, green_without_b
from .rays import Rays

__all__ = [
    "GAUSS_NODES",
    "MIN_SUBINTERVALS",
    "Nodes",
    "Poles",
    "Start",
    "fused_nodes",
    "initial_nodes",
    "refined",
]

#: Gauss-Legendre nodes per sub-interval.
GAUSS_NODES = 8
#: Each piece is split so that no sub-interval is longer than L / MIN_SUBINTERVALS.
MIN_SUBINTERVALS = 12
#: Threshold on the (very conservative) Legendre-tail error estimate of a sub-interval,
#: relative to the area; observed errors are ~1e-10 at the default.
QUAD_RTOL = 1e-3
_MAX_REFINE = 30
#: ... and stops (with the warning) rather than evaluate more than this many new nodes in one level.
_MAX_NEW_NODES = 20_000
#: The fused pass's first-order correction is used only if every Newton step is below this
#: fraction of the narrowest piece (the integrands vary on the scale of a piece).
FUSED_WIDTH_RTOL = 1e-5
#: Where some ray denominator is below this times the scale (a pursuer close to E), the flux
#: integrand is checked by the adaptive halving too.
FLUX_CHECK_RTOL = 1e-3
#: A pole piece's sub-interval is tested on Green's whole integrand too if wider than this many
#: ulps of ``T`` (narrower, its ``r'`` term is rounding noise: :mod:`pursuit.cell2d.polepieces`).
GREEN_RESOLUTION = 2.0**20
#: A piece ending closer than this fraction of its width to a pole of its owner's ray length is graded.
POLE_GAP = 0.25
#: ... and closer than this fraction of the period (ordinary pieces are left as they are).
POLE_ATOL = 1e-3

#: The directory of the :mod:`pursuit` package (warnings point outside it).
_PACKAGE_DIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep


@functools.lru_cache(maxsize=16)
def _legendre_tail(m: int) -> np.ndarray:
    """Rows mapping values at ``m`` Gauss nodes to Legendre coefficients 0, m-2, m-1: (3, m)."""
    x, w = np.polynomial.legendre.leggauss(m)
    rows = []
    for k in (0, m - 2, m - 1):
        Pk = np.polynomial.legendre.Legendre.basis(k)(x)
        rows.append((2 * k + 1) / 2 * w * Pk)
    return np.array(rows)


@functools.lru_cache(maxsize=16)
def _gauss01(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights of order ``m`` mapped to [0, 1]."""
    x, w = np.polynomial.legendre.leggauss(m)
    return 0.5 * (x + 1.0), 0.5 * w


class Nodes(NamedTuple):
    """Quadrature nodes and the cell-boundary geometry there, flat arrays (m,).

    ``W`` weights (parameter units), ``owner`` the pursuer owning each node,
    ``a, da, n, dn`` the frames of E (complex), ``p`` the owner's position,
    ``D = (p - a)^T n``, ``r`` the ray length, ``q``, ``dq`` the boundary
    point and ``dq/dT`` (complex), ``green = (q - mu) x q'`` (on a pole
    piece without its derivative part ``B'``, :mod:`pursuit.cell2d.polepieces`).
    """

    W: np.ndarray
    owner: np.ndarray
    a: np.ndarray
    da: np.ndarray
    n: np.ndarray
    dn: np.ndarray
    p: np.ndarray
    D: np.ndarray
    r: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    green: np.ndarray


class Poles(NamedTuple):
    """Validity endpoints ``T`` (V,) (``D_owner = 0``: poles of ``r_owner``) and their pursuers (V,)."""

    T: np.ndarray
    owner: np.ndarray


class Subintervals(NamedTuple):
    """Sub-intervals ``[lo, lo + width]`` of the pieces, their owners, whether on a pole piece: (S,) each."""

    lo: np.ndarray
    width: np.ndarray
    owner: np.ndarray
    pole: np.ndarray


class Start(NamedTuple):
    """First quadrature pass: its nodes, of which the first ``n_gauss`` are Gauss nodes of ``sub``.

    ``arcs`` are the pieces the nodes were laid out on, ``pole`` (K,) marks
    the pole pieces among them (:mod:`pursuit.cell2d.polepieces`).
    """

    nodes: Nodes
    n_gauss: int
    sub: Subintervals
    arcs: Arcs
    pole: np.ndarray


def split_arcs(
    arcs: Arcs, period: float, subintervals: int, poles: Poles | None = None
) -> tuple[Subintervals, np.ndarray]:
    """Split the pieces into sub-intervals of at most ``period / subintervals``; and the pole pieces (K,).

    A piece ending closer than ``POLE_GAP`` times its width (and than
    ``POLE_ATOL`` times the period) to a pole of its owner's ray length (a
    validity endpoint, ``D = 0``, ``poles``) is a pole piece, graded
    geometrically towards the pole (:func:`~pursuit.cell2d.polepieces.graded_cuts`).
    Plain Python: a few pieces, a dozen or two sub-intervals.
    """
    hmax = period / subintervals
    sub_lo: list[float] = []
    width: list[float] = []
    sub_owner: list[int] = []
    sub_pole: list[bool] = []
    gaps = _pole_gaps(arcs, period, poles)
    pole = [False] * arcs.lo.size
    for k, (start, stop, o) in enumerate(zip(arcs.lo.tolist(), arcs.hi.tolist(), arcs.owner.tolist())):
        cuts = [start, stop] if gaps is None else graded_cuts(start, stop, *gaps[k])
        pole[k] = len(cuts) > 2
        for a, b in itertools.pairwise(cuts):
            m = max(math.ceil((b - a) / hmax), 1)
            w = (b - a) / m
            sub_lo += [a + j * w for j in range(m)]
            width += [w] * m
            sub_owner += [o] * m
            sub_pole += [pole[k]] * m
    sub = Subintervals(np.array(sub_lo), np.array(width), np.array(sub_owner, dtype=int), np.array(sub_pole))
    return sub, np.array(pole, dtype=bool)


def _pole_gaps(arcs: Arcs, period: float, poles: Poles | None) -> list[tuple[float, float]] | None:
    """Per piece the distances from its start back and from its end on to its owner's nearest pole.

    A distance that is not close (:func:`split_arcs`) is ``inf``; None when none is (the common case).
    Plain Python over each piece's own owner's poles (a few per pursuer): another owner's pole
    is never close (the distances are ``mod period``, the threshold at most ``POLE_ATOL`` of it).
    """
    if poles is None or poles.T.size == 0:
        return None
    by_owner: dict[int, list[float]] = {}
    for t, o in zip(poles.T.tolist(), poles.owner.tolist()):
        by_owner.setdefault(o, []).append(t)
    atol = POLE_ATOL * period
    out = []
    close = False
    inf = math.inf
    for start, stop, o in zip(arcs.lo.tolist(), arcs.hi.tolist(), arcs.owner.tolist()):
        near = min(POLE_GAP * (stop - start), atol)
        before = after = inf
        for t in by_owner.get(o, ()):
            x = (t - stop) % period  # the same as numpy.mod
            if x < near and x < after:
                after = x
            y = (start - t) % period
            if y < near and y < before:
                before = y
        close = close or before < inf or after < inf
        out.append((before, after))
    return out if close else None


def eval_nodes(
    rays: Rays,
    sub: Subintervals,
    gauss: int,
    extra_T: np.ndarray | None = None,
    extra_owner: np.ndarray | None = None,
) -> Nodes:
    """The geometry at the ``gauss`` Gauss nodes of every sub-interval (module doc).

    ``extra_T``, ``extra_owner`` (e,): further points evaluated in the same
    pass, appended after the Gauss nodes with zero weight.
    """
    x01, w01 = _gauss01(gauss)
    T = (sub.lo[:, None] + x01 * sub.width[:, None]).ravel()
    W = (w01 * sub.width[:, None]).ravel()
    owner = sub.owner.repeat(gauss)
    if extra_T is not None and extra_owner is not None:
        T = np.concatenate([T, extra_T])
        W = np.concatenate([W, np.zeros(extra_T.size)])
        owner = np.concatenate([owner, extra_owner])
    a, da, n, dn = rays.boundary.frames(T)
    p = rays.pursuers[owner]
    d = p - a
    dc = np.conj(d)
    N2 = (dc * d).real
    D = rays.exact_gaps((dc * n).real, N2, d, n, owner)
    r = N2 / (2.0 * D)
    # r = |d|^2 / (2 D), d = p - a: r' = (-d^T a' - r D') / D
    dr = -((dc * da).real + r * (dc * dn).real) / D
    q = a + r * n
    dq = da + dr * n + r * dn
    green = (np.conj(q - rays.boundary.mu) * dq).imag
    if sub.pole.any():
        at = np.flatnonzero(sub.pole.repeat(gauss))
        green[at] = green_without_b(a[at], da[at], n[at], dn[at], r[at], rays.boundary.mu)
    return Nodes(W, owner, a, da, n, dn, p, D, r, q, dq, green)


def initial_nodes(rays: Rays, arcs: Arcs, gauss: int, subintervals: int, poles: Poles | None = None) -> Start:
    """Gauss nodes on the given pieces (no correction nodes)."""
    sub, pole = split_arcs(arcs, rays.boundary.period, subintervals, poles)
    nodes = eval_nodes(rays, sub, gauss)
    return Start(nodes, nodes.W.size, sub, arcs, pole)


def fused_nodes(
    rays: Rays, br: Brackets, gauss: int, subintervals: int, poles: Poles | None = None
) -> Start | None:
    """Breakpoints and quadrature nodes from one evaluation (smooth arc only), or None.

    The quadrature nodes are laid out with the Hermite guesses ``x0`` as
    breakpoints, and the same evaluation also gives ``kappa`` at ``x0``,
    hence one Newton step ``delta``.  When every step meets
    ``ROOT_STEP_TOL`` (so ``x0 + delta`` is the root up to ``~delta^2``)
    and no third pursuer beats the pair at ``x0`` (the sliver check of
    :func:`pursuit.cell2d.ownership.exact_arcs`), the roots are
    ``x0 + delta`` and the quadrature is corrected to first order: the
    integral over ``[x0, x0 + delta]`` belongs to the left owner ``a``, not
    the right owner ``b``, which adds ``delta (g_a(x0) - g_b(x0))`` to any
    integrand ``g``, i.e. two extra nodes with weights ``+-delta``.  The
    remaining error is ``O(delta^2)``, as for the Newton root itself.
    The steps must also be below ``FUSED_WIDTH_RTOL`` times the narrowest
    piece's width.  Otherwise returns None and the caller refines the roots in full.  Needs
    a smooth periodic arc (``T = 0`` is no kink): full-rank or zero ``Sigma``.

    Returns the :class:`Start` whose nodes are the Gauss nodes followed by
    the ``2K`` correction nodes (their weights set), and whose ``arcs`` have
    the corrected breakpoints ``x0 + delta``.
    """
    bnd = rays.boundary
    lo, hi, x0, oa, ob, _, _, owner0 = br
    if not bnd.smooth or lo.size == 0:
        return None
    arcs0 = assemble_arcs(x0, ob, owner0, bnd.period, bnd.junctions)
    sub, pole = split_arcs(arcs0, bnd.period, subintervals, poles)
    if pole.any():  # the first-order correction would need the pole pieces' B terms
        return None
    nd = eval_nodes(rays, sub, gauss, extra_T=np.concatenate([x0, x0]), extra_owner=np.concatenate([oa, ob]))
    nb = x0.size
    M = nd.W.size - 2 * nb
    # kappa of every pursuer at x0, from the frames already evaluated
    at_x0 = slice(M, M + nb)
    Kx, dKx = rays.kappa_slope_at(Frames(nd.a[at_x0], nd.da[at_x0], nd.n[at_x0], nd.dn[at_x0]))
    delta = fused_steps(bnd, Kx, dKx, oa, ob, x0, lo, hi, arcs0, FUSED_WIDTH_RTOL)
    if delta is None:
        return None
    x1 = x0 + delta
    arcs = assemble_arcs(x1, ob, owner0, bnd.period, bnd.junctions)
    # the same owners in the same order: x0 -> x1 moved no breakpoint past another
    if arcs.owner.tolist() != arcs0.owner.tolist():
        return None
    nd.W[M : M + nb] = delta
    nd.W[M + nb :] = -delta
    return Start(nd, M, sub, arcs, pole)


def _needs_halving(green: np.ndarray, gauss: int, thresh: float) -> np.ndarray:
    """Sub-intervals (rows of ``green``, (S, gauss)) whose Legendre-tail error estimate is too large.

    Legendre coefficients decay like ``c_k ~ c_0 rho^k`` and the Gauss rule
    is exact to degree ``2G - 1``, so its error is ``~ c_0 rho^(2G) ~
    c_tail^2 / c_0`` (times the width, which cancels against the
    threshold's).
    """
    f = green.reshape(-1, gauss)
    coef = np.abs(f @ _legendre_tail(gauss).T)
    c_tail = np.maximum(coef[:, 1], coef[:, 2])
    c0 = np.maximum(np.maximum(coef[:, 0], np.abs(f).sum(axis=1) * (1.0 / gauss)), 1e-300)
    return c_tail * c_tail > thresh * c0


def refined(rays: Rays, start: Start, gauss: int) -> Nodes:
    """The nodes of ``start`` with every inaccurate sub-interval halved, recursively.

    A sub-interval whose Green integrand has Legendre tail coefficients
    above ``QUAD_RTOL`` (relative to the area) is halved (so is one whose
    explicit flux integrand's are, relative to the largest flux, when some
    ray denominator ``D`` is below ``FLUX_CHECK_RTOL`` times the scale), up to
    ``_MAX_REFINE`` times (or until one level would need more than
    ``_MAX_NEW_NODES`` nodes); this resolves the sharp peaks of ``r`` in nearly
    unbounded cells without cost in the common case.  Issues a
    :class:`pursuit.errors.QuadratureWarning` if that is not enough.
    """
    todo, n_gauss, (sub_lo, width, sub_owner, sub_pole), _, _ = start
    done = []
    period = rays.boundary.period
    # (tail error of a sub-interval) > QUAD_RTOL * area * width / period
    thresh = QUAD_RTOL * abs(0.5 * np.dot(todo.W, todo.green)) / period
    # a pursuer close to E: its flux integrand peaks where the area's does not (checked as well)
    near = bool((todo.D[:n_gauss] < FLUX_CHECK_RTOL * rays.scale).any())
    if near:
        fx = flux_density(todo)
        F = np.bincount(todo.owner, (todo.W * fx).real) + 1j * np.bincount(todo.owner, (todo.W * fx).imag)
        fthresh = QUAD_RTOL * float(np.abs(F).max()) / period
    for level in range(_MAX_REFINE + 1):
        bad = _needs_halving(todo.green[:n_gauss], gauss, thresh)
        if sub_pole.any():  # and Green's whole integrand where it is more than rounding noise
            whole = (np.conj(todo.q[:n_gauss] - rays.boundary.mu) * todo.dq[:n_gauss]).imag
            wide = width > GREEN_RESOLUTION * np.spacing(np.abs(sub_lo) + width)
            bad |= sub_pole & wide & _needs_halving(whole, gauss, thresh)
        if near:
            fx = flux_density(todo)[:n_gauss]
            bad |= _needs_halving(fx.real, gauss, fthresh) | _needs_halving(fx.imag, gauss, fthresh)
        if level == _MAX_REFINE or not bad.any() or np.count_nonzero(bad) * gauss > _MAX_NEW_NODES:
            if bad.any():
                _warn_outside_package(
                    f"2-D cell quadrature did not reach its accuracy after {_MAX_REFINE} halvings "
                    "(a nearly unbounded cell); area and flux may be inaccurate"
                )
            done.append(todo)
            break
        # keep the good sub-intervals (and any nodes after the Gauss nodes)
        keep = np.ones(todo.W.size, dtype=bool)
        keep[:n_gauss] = np.repeat(~bad, gauss)
        done.append(Nodes(*(val[keep] for val in todo)))
        half = 0.5 * width[bad]
        sub_lo = np.concatenate([sub_lo[bad], sub_lo[bad] + half])
        width = np.concatenate([half, half])
        sub_owner = np.concatenate([sub_owner[bad], sub_owner[bad]])
        sub_pole = np.concatenate([sub_pole[bad], sub_pole[bad]])
        todo = eval_nodes(rays, Subintervals(sub_lo, width, sub_owner, sub_pole), gauss)
        n_gauss = todo.W.size
    return done[0] if len(done) == 1 else Nodes(*(np.concatenate(col) for col in zip(*done)))


def flux_density(nd: Nodes) -> np.ndarray:
    """The explicit flux integrand ``(p - q)/D (n x q')`` of the owner at every node, complex (m,)."""
    return (nd.p - nd.q) * ((np.conj(nd.n) * nd.dq).imag / nd.D)


def _warn_outside_package(message: str) -> None:
    """A :class:`QuadratureWarning` attributed to the first caller outside :mod:`pursuit`."""
    level = 2  # stacklevel 2 is our caller
    frame = sys._getframe(1)
    while frame.f_back is not None and frame.f_code.co_filename.startswith(_PACKAGE_DIR):
        frame = frame.f_back
        level += 1
    warnings.warn(message, QuadratureWarning, stacklevel=level)
