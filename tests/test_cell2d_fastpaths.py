"""The plain-Python fast paths of the 2-D cell agree bit for bit with the vectorised forms they replace.

Issue 11 (speed of the common case): a few steps over a handful of pieces,
brackets or poles now run as plain Python floats instead of numpy calls on
tiny arrays.  Each test keeps the previous vectorised implementation as the
reference and compares on random inputs (and on those of real cells), with
``numpy.array_equal``: the same IEEE operations in the same order, so the
same numbers, not just close ones.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from pursuit.cell2d import Cell2D
from pursuit.cell2d import quadrature as Q
from pursuit.cell2d import search as SR
from pursuit.cell2d import walled as WD
from pursuit.cell2d.boundary import boundary_of
from pursuit.cell2d.fusedsteps import fused_steps
from pursuit.cell2d.ownership import (
    Arcs,
    Brackets,
    Scan,
    assemble_arcs,
    brackets,
    converged_step,
    hermite_guess,
    quiet_ratio,
)
from pursuit.cell2d.polepieces import graded_cuts
from pursuit.cell2d.quadrature import POLE_ATOL, POLE_GAP, Poles, Subintervals
from pursuit.cell2d.roots import no_sliver
from setmem import Ellipsoid


def _same(x: object, y: object) -> bool:
    if x is None or y is None:
        return x is None and y is None
    if isinstance(x, tuple | list):
        return len(x) == len(y) and all(_same(u, v) for u, v in zip(x, y))  # type: ignore[arg-type]
    a, b = np.asarray(x), np.asarray(y)
    return a.shape == b.shape and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)


# ---------------------------------------------------------------- references (the previous code)
def _pole_gaps_ref(arcs: Arcs, period: float, poles: Poles | None) -> list[tuple[float, float]] | None:
    if poles is None or poles.T.size == 0:
        return None
    near = np.minimum(POLE_GAP * (arcs.hi - arcs.lo), POLE_ATOL * period)[None, :]
    other = (poles.owner[:, None] != arcs.owner[None, :]) * period
    after = np.mod(poles.T[:, None] - arcs.hi[None, :], period) + other
    before = np.mod(arcs.lo[None, :] - poles.T[:, None], period) + other
    if not ((after < near).any() or (before < near).any()):
        return None
    after = np.where(after < near, after, np.inf).min(axis=0)
    before = np.where(before < near, before, np.inf).min(axis=0)
    return list(zip(before.tolist(), after.tolist()))


def _graded_ref(
    arcs: Arcs, pole_T: np.ndarray, pole_owner: np.ndarray, period: float, n: int
) -> Subintervals:
    hmax = period / n
    lo_l: list[float] = []
    w_l: list[float] = []
    own_l: list[int] = []
    for start, stop, o in zip(arcs.lo.tolist(), arcs.hi.tolist(), arcs.owner.tolist()):
        mine = pole_T[pole_owner == o]
        width = stop - start
        after = float(np.mod(mine - stop, period).min(initial=np.inf))
        before = float(np.mod(start - mine, period).min(initial=np.inf))
        near = [g if g < width else np.inf for g in (before, after)]
        for a, b in itertools.pairwise(graded_cuts(start, stop, *near)):
            m = max(int(np.ceil((b - a) / hmax)), 1)
            lo_l += [a + j * (b - a) / m for j in range(m)]
            w_l += [(b - a) / m] * m
            own_l += [o] * m
    k = len(lo_l)
    return Subintervals(np.array(lo_l), np.array(w_l), np.array(own_l, dtype=int), np.zeros(k, dtype=bool))


def _brackets_ref(scan: Scan, period: float) -> Brackets:
    K, dK = scan.K, scan.dK
    owner = np.argmax(K, axis=1)
    nxt = np.concatenate([owner[1:], owner[:1]])
    change = np.flatnonzero(owner != nxt)
    j = change + 1
    j[j == owner.size] = 0
    lo = scan.T[change]
    hi = lo + period / owner.size
    oa, ob = owner[change], owner[j]
    flo = K[change, oa] - K[change, ob]
    fhi = K[j, oa] - K[j, ob]
    x0 = hermite_guess(lo, hi, flo, fhi, dK[change, oa] - dK[change, ob], dK[j, oa] - dK[j, ob])
    return Brackets(lo, hi, x0, oa, ob, flo, fhi, int(owner[0]))


def _fused_steps_ref(bnd, Kx, dKx, oa, ob, x0, lo, hi, arcs0):  # type: ignore[no-untyped-def]
    idx = np.arange(x0.size)
    delta = -quiet_ratio(Kx[idx, oa] - Kx[idx, ob], dKx[idx, oa] - dKx[idx, ob])
    x1 = x0 + delta
    ok = bool(
        converged_step(np.abs(delta), bnd, Kx[idx, oa], dKx[idx, oa], Kx[idx, ob], dKx[idx, ob]).all()
        and np.abs(delta).max() <= Q.FUSED_WIDTH_RTOL * float((arcs0.hi - arcs0.lo).min())
        and ((x1 >= lo) & (x1 <= hi)).all()
        and no_sliver(Kx, oa, ob)[0].all()
    )
    return delta if ok else None


def _uncertified_ref(smp: SR.Samples, peak_known: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    K1, dK1 = smp.K, smp.dK
    K2 = SR._next(K1)
    U = np.maximum(K1, K2)
    L = np.minimum(K1, K2).max(axis=0)
    thr = L - SR.CERT_RTOL * np.abs(L)
    own1 = K1.argmax(axis=0)
    own2 = SR._next(own1)
    cols = np.arange(own1.size)
    Ux = U.copy()
    Ux[own1, cols] = -np.inf
    Ux[own2, cols] = -np.inf
    bad = bool((Ux >= thr).any())
    rising = dK1 >= 0.0
    i, r = np.nonzero(rising & ~SR._next(rising))
    foreign = bool(((own1[r] != i) & (own2[r] != i) & ~peak_known[i]).any())
    cand = np.zeros(K1.shape, dtype=bool)
    pk = np.zeros(K1.shape, dtype=bool)
    if not (bad or foreign):
        return cand, pk
    others = np.isfinite(Ux)
    dK2 = SR._next(dK1)
    pk[:] = others & rising & (dK2 <= 0.0) & ((U > 0.0) | (dK1 > 0.0) & (dK2 < 0.0))
    pk &= ~peak_known[:, None]
    cand[:] = others & (U > 0.0) & (U >= thr) | pk
    return cand, pk


# ---------------------------------------------------------------- inputs
def _random_arcs_and_poles(
    rng: np.random.Generator, owners: int = 5
) -> tuple[Arcs, np.ndarray, np.ndarray, float]:
    period = 2.0 * np.pi if rng.random() < 0.5 else 2.0 * np.pi + 4.0 * rng.uniform(0.0, 2.0)
    K = int(rng.integers(1, 9))
    cuts = np.sort(rng.uniform(0.0, period, K))
    lo, hi = cuts, np.append(cuts[1:], cuts[0] + period)
    own = rng.integers(0, owners, K)
    V = int(rng.integers(0, 16))
    at = rng.integers(0, K, V)
    # poles just beyond piece ends (graded or not), and anywhere
    T = np.where(
        rng.random(V) < 0.5,
        hi[at] + np.abs(rng.normal(0.0, 1.0, V)) * 10.0 ** rng.uniform(-12, 0, V),
        rng.uniform(-1.0, period + 1.0, V),
    )
    T = np.where(
        rng.random(V) < 0.3, lo[at] - np.abs(rng.normal(0.0, 1.0, V)) * 10.0 ** rng.uniform(-12, 0, V), T
    )
    return Arcs(lo, hi, own), T, rng.integers(0, owners, V), float(period)


def _cells(n: int, seed: int) -> list[Cell2D]:
    """Plane cells of random ellipses (round, thin, points, segments) and 3..8 pursuers, bounded ones."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        mu = rng.normal(size=2)
        kind = len(out) % 4
        if kind == 0:
            A = rng.normal(size=(2, 2))
            S = A @ A.T + 0.05 * np.eye(2)
        elif kind == 1:
            th = rng.uniform(0.0, np.pi)
            R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
            S = R @ np.diag([1.0, 10.0 ** rng.uniform(-6, -1)]) @ R.T
        elif kind == 2:
            S = np.zeros((2, 2))
        else:
            v = rng.normal(size=2)
            S = np.outer(v, v)
        N = int(rng.integers(3, 9))
        ang = np.arange(N) * 2.0 * np.pi / N + rng.uniform(-0.4, 0.4, N)
        P = mu + rng.uniform(0.3, 4.0, (N, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])
        E = Ellipsoid(mu, S)
        if np.all(E.gauge(P) > 1.01):
            c = Cell2D(E, P)
            if c.bounded:
                out.append(c)
    return out


# ---------------------------------------------------------------- tests
def test_pole_gaps_match_the_vectorised_form() -> None:
    rng = np.random.default_rng(0)
    close = 0
    for _ in range(3000):
        arcs, T, owner, period = _random_arcs_and_poles(rng)
        poles = Poles(T, owner)
        ref = _pole_gaps_ref(arcs, period, poles)
        assert Q._pole_gaps(arcs, period, poles) == ref
        close += ref is not None
    assert close > 300  # both branches are exercised
    assert Q._pole_gaps(Arcs(np.zeros(1), np.ones(1), np.zeros(1, int)), 1.0, None) is None


def test_graded_subintervals_match_the_vectorised_form() -> None:
    rng = np.random.default_rng(1)
    graded = 0
    for _ in range(3000):
        arcs, T, owner, period = _random_arcs_and_poles(rng)
        ref = _graded_ref(arcs, T, owner, period, 12)
        assert _same(WD.graded_subintervals(arcs, T, owner, period, 12), ref)
        graded += ref.lo.size > 12 + arcs.lo.size
    assert graded > 300


def test_least_is_numpy_min_with_nan() -> None:
    assert WD._least([]) == np.inf
    assert WD._least([3.0, 1.0, 2.0]) == 1.0
    assert np.isnan(WD._least([3.0, float("nan"), 1.0]))


@pytest.mark.parametrize("seed", [2, 3])
def test_brackets_and_search_match_the_vectorised_forms(seed: int) -> None:
    for c in _cells(40, seed):
        scan, period = c._scan, c._rays.boundary.period
        assert _same(tuple(brackets(scan, period)), tuple(_brackets_ref(scan, period)))
        smp = SR.sorted_samples(*c._samples, period)
        for known in (np.zeros(smp.K.shape[0], bool), np.ones(smp.K.shape[0], bool)):
            got, (cand, pk) = SR.uncertified(smp, known), _uncertified_ref(smp, known)
            if got is None:
                assert not cand.any() and not pk.any()
            else:
                assert _same((got[0], got[1]), (cand, pk))


@pytest.mark.parametrize("seed", [4, 5])
def test_fused_steps_match_the_vectorised_tests(seed: int) -> None:
    rng = np.random.default_rng(seed)
    accepted = 0
    for c in _cells(40, seed):
        rays, br = c._rays, c._brackets
        bnd = rays.boundary
        if not bnd.smooth or br.lo.size == 0:
            continue
        arcs0 = assemble_arcs(br.x0, br.ob, br.owner0, bnd.period, bnd.junctions)
        for scale in (0.0, 1e-9, 1e-3):  # also guesses moved off the roots: steps that fail a test
            x0 = br.x0 + scale * rng.normal(size=br.x0.size)
            Kx, dKx = rays.kappa_slope_at(bnd.frames(x0))
            args = (bnd, Kx, dKx, br.oa, br.ob, x0, br.lo, br.hi, arcs0)
            ref = _fused_steps_ref(*args)
            assert _same(fused_steps(*args, Q.FUSED_WIDTH_RTOL), ref)
            accepted += ref is not None
    assert accepted > 10


def test_fused_steps_zero_slope_fails_as_the_vectorised_form() -> None:
    bnd = boundary_of(np.zeros(2), np.eye(2))
    Kx = np.array([[1.0, 0.5]])
    dKx = np.array([[2.0, 2.0]])  # kappa_a' = kappa_b': an infinite step
    arcs0 = Arcs(np.array([0.0, 1.0]), np.array([1.0, 2.0 * np.pi]), np.array([0, 1]))
    args = (
        bnd,
        Kx,
        dKx,
        np.array([0]),
        np.array([1]),
        np.array([1.0]),
        np.array([0.9]),
        np.array([1.1]),
        arcs0,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        assert _fused_steps_ref(*args) is None
    assert fused_steps(*args, Q.FUSED_WIDTH_RTOL) is None


def test_validity_endpoints_clip_as_numpy_clip() -> None:
    rng = np.random.default_rng(6)
    for _ in range(200):
        A = rng.normal(size=(2, 2))
        shape = A @ A.T + 1e-3 * np.eye(2)
        bnd = boundary_of(rng.normal(size=2), shape)
        P = rng.normal(size=(5, 2)) * 3.0
        dP = (P[:, 0] + 1j * P[:, 1]) - bnd.mu
        T, own = bnd.validity_endpoints(P, dP)
        # the previous form, np.clip
        sxx, sxy, syy = bnd.sig
        Z = 0.5 * (dP * dP - complex(sxx - syy, 2.0 * sxy))
        Aq = 0.5 * ((dP * dP.conj()).real - (sxx + syy))
        gam = np.arctan2(Z.imag, Z.real)
        beta = np.arccos(np.clip(-Aq / np.maximum(np.abs(Z), 1e-300), -1.0, 1.0))
        x = 0.5 * (gam[:, None] + beta[:, None] * np.array([1.0, -1.0])) - bnd.theta0
        psi = np.arctan2(np.sin(x) * (1.0 / bnd.k), np.cos(x)).ravel()
        assert np.array_equal(T, np.concatenate([psi, psi + np.pi]))
        assert np.array_equal(own, np.tile(np.arange(5).repeat(2), 2))
        assert not own.flags.writeable  # shared between cells: read-only


def _refine_roots_ref(rays, br):  # type: ignore[no-untyped-def]
    from pursuit.cell2d.ownership import _ROOT_MAX_ITER, ROOT_STEP_TOL, ROOT_XTOL, SCAN_POINTS

    lo, hi, ia, ib, flo, fhi = br.lo, br.hi, br.oa, br.ob, br.flo, br.fhi
    with np.errstate(divide="ignore", invalid="ignore"):
        x = np.where((br.x0 > lo) & (br.x0 < hi), br.x0, 0.5 * (lo + hi))
        pos = (flo > 0.0) | (fhi < 0.0)
        idx = np.arange(x.size)
        bnd = rays.boundary
        step_tol = ROOT_STEP_TOL * bnd.resolution * np.minimum(1.0, (hi - lo) * (SCAN_POINTS / bnd.period))
        for _ in range(_ROOT_MAX_ITER):
            K, dK = rays.kappa_slope(x)
            f = K[idx, ia] - K[idx, ib]
            same = (f > 0.0) == pos
            lo = np.where(same, x, lo)
            hi = np.where(same, hi, x)
            new = x - f / (dK[idx, ia] - dK[idx, ib])
            out = ~((new >= lo) & (new <= hi))
            new = np.where(out, 0.5 * (lo + hi), new)
            h = np.abs(new - x)
            small = (h <= step_tol) & converged_step(h, bnd, K[idx, ia], dK[idx, ia], K[idx, ib], dK[idx, ib])
            done = small & ~out | (hi - lo <= ROOT_XTOL) | (f == 0.0)
            if done.all():
                return new, x, K
            x = new
    return x, x, rays.kappa(x)


@pytest.mark.parametrize("seed", [7, 8])
def test_refine_roots_matches_the_vectorised_form(seed: int) -> None:
    from pursuit.cell2d.roots import refine_roots

    rng = np.random.default_rng(seed)
    for c in _cells(40, seed):
        br = c._brackets
        if br.lo.size == 0:
            continue
        # the Hermite guesses, guesses moved off the roots (more Newton steps), outside the
        # brackets (midpoints) and NaN (a failed secant guess)
        width = br.hi - br.lo
        for x0 in (
            br.x0,
            br.x0 + 0.3 * width * rng.uniform(-1.0, 1.0, br.x0.size),
            br.hi + width,
            np.full(br.x0.size, np.nan),
        ):
            b = br._replace(x0=np.clip(x0, br.lo - width, br.hi + width) if np.isfinite(x0).all() else x0)
            assert _same(refine_roots(c._rays, b), _refine_roots_ref(c._rays, b))


def test_closest_parameters_python_matches_the_vectorised_iteration(monkeypatch: pytest.MonkeyPatch) -> None:
    from pursuit.cell2d import boundary as BD

    rng = np.random.default_rng(9)
    cases = []
    for _ in range(300):
        A = rng.normal(size=(2, 2))
        shape = A @ A.T * 10.0 ** rng.uniform(-3, 1) + 10.0 ** rng.uniform(-8, -1) * np.eye(2)
        bnd = boundary_of(rng.normal(size=2), shape)
        k = int(rng.integers(1, 9))
        dP = (rng.normal(size=k) + 1j * rng.normal(size=k)) * 10.0 ** rng.uniform(-1, 2, k)
        dP = dP[np.abs(dP) > 1.01 * bnd.size]  # outside E
        if dP.size:
            cases.append((bnd, dP, bnd.closest_parameters(dP)))
    monkeypatch.setattr(BD, "_SECULAR_PYTHON", 0)  # the vectorised iteration (pursuit.cell2d.secular)
    for bnd, dP, got in cases:
        assert _same(got, bnd.closest_parameters(dP))
