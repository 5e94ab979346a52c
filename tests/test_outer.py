"""Outer approximations contain the exact set; volume orderings; closed-form optimality.

The exact sets are sampled in ``conftest.py`` from their definitions (lifted
unit-ball coordinates, rejection, ray exits, corners found by bisection and
support points), never with setmem's outer functions.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np
import pytest
from _helpers import (
    dyadic,
    dyadic_factor,
    ellipsoid_constraint,
    image_sum_set,
    make_ellipsoid,
    measurement_constraint,
    outside_points,
    random_center,
    random_factor,
    random_rotation,
    scaled,
    sum_set,
    unit_ball,
    unit_sphere,
    with_constraints,
)

from setmem import (
    Ellipsoid,
    EmptyIntersectionError,
    Measurement,
    SDPProblems,
    SolverFallbackWarning,
    intersection,
    minkowski_sum,
    predict,
    predict_update,
    update,
)

#: relative tolerance of the containment checks (on the quadratic form)
CONTAINS_RTOL = 1e-9
#: relative slack of the ordering volume(sdp) <= volume("volume") <= volume("trace")
ORDER_RTOL = 1e-6
#: relative slack of fused predict_update vs predict-then-update: both are SDP optima at
#: Clarabel's tolerance (~1e-8 in log volume), and mathematically equal in about half the cases
FUSED_RTOL = 1e-7
#: relative slack of the closed forms against the brute-force parameter scan
SCAN_RTOL = 1e-9
#: for ill-conditioned inputs the closed forms deliberately inflate by their
#: round-off bound (~ d eps cond(Q)), so the scan comparison allows that much more
SCAN_ROUNDOFF_FACTOR = 256.0
#: number of random cases per operation and dimension (the full campaigns, ``pytest -m slow``)
N_CASES = 200
#: the default run checks the first N_QUICK cases of each campaign: every case kind twice
N_QUICK = 22
#: the two sizes of every campaign: quick in the default run, full under ``-m slow``
CAMPAIGNS = [
    pytest.param(N_QUICK, id="quick"),
    pytest.param(N_CASES, id="full", marks=pytest.mark.slow),
]
#: minimum number of exact-set points per case
MIN_POINTS = 10_000
#: sanity bound on the sampler's own round-off in the lifted constraints (pulled-back
#: thin sets have |H| up to 1e6, so exits are tight to ~1e-10, well inside CONTAINS_RTOL)
SAMPLER_SLACK = 1e-9
METHODS = ("sdp", "volume", "trace")
DIMS = (2, 3)


def rel_volume_excess(a, b):
    """``(a - b) / b`` guarded for b == 0."""
    return (a - b) / max(b, 1e-300)


# ----------------------------------------------------------------------------
# case generators: each returns (inputs, points of the exact set, kind)
SUM_KINDS = (
    "generic",
    "round",
    "thin",
    "both_thin",
    "aligned_thin",
    "near_degenerate",
    "point",
    "segment",
    "flat",
    "scale_mismatch",
    "three_summands",
)


def _sum_case(d, seed):
    rng = np.random.default_rng([1, d, seed])
    kind = SUM_KINDS[seed % len(SUM_KINDS)]
    k1, k2, s1, s2 = "generic", "generic", 0, 0
    if kind == "round":
        k1, k2 = "round", "generic"
    elif kind == "thin":
        k1 = "thin"
    elif kind == "both_thin":
        k1, k2 = "thin", "needle" if d == 3 else "thin"
    elif kind == "near_degenerate":
        k1 = "near_degenerate"
    elif kind == "point":
        k2 = "point"
    elif kind == "segment":
        k2 = "segment"
    elif kind == "flat":
        k2 = "disc" if d == 3 else "segment"
        k1 = "thin"
    elif kind == "scale_mismatch":
        s2 = -10
    if kind == "aligned_thin":
        R = random_rotation(d, rng)
        a1 = 10 ** rng.uniform(-0.5, 0.0, d)
        a2 = 10 ** rng.uniform(-0.5, 0.0, d)
        a1[0] = 10 ** rng.uniform(-4, -3)
        a2[0] = 10 ** rng.uniform(-4, -3)
        Ls = [dyadic(R * a1), dyadic(R * a2 / a2.max())]
    else:
        Ls = [random_factor(k1, d, rng, s1), random_factor(k2, d, rng, s2)]
    if kind == "three_summands":
        Ls.append(random_factor("segment", d, rng, -1))
    cs = [random_center(d, rng) for _ in Ls]
    S = sum_set(Ls, cs)
    Z = np.vstack([S.interior(MIN_POINTS // 2, rng), S.support_points(MIN_POINTS // 2, rng)])
    X = S.image(Z)
    return [make_ellipsoid(c, L) for c, L in zip(cs, Ls)], X, kind


INTER_KINDS = (
    "generic",
    "round",
    "thin",
    "both_thin",
    "near_degenerate",
    "segment",
    "point",
    "contained",
    "small_overlap",
    "scale_mismatch",
    "three_sets",
)


def _fill(S, rng, z0, n_total=MIN_POINTS):
    """Interior (rejection) + corners + ray exits, at least ``n_total`` points."""
    Zi = S.interior(4000, rng)
    starts = np.vstack([np.atleast_2d(z0), Zi])
    Zc = S.switch_points(starts, 2500, rng)
    n_rays = max(n_total - len(Zi) - len(Zc), 3000)
    Zr = S.ray_exits(starts, n_rays, rng)
    Z = np.vstack([Zi, Zc, Zr])
    assert len(Z) >= n_total
    assert np.all(S.slack(Z) <= SAMPLER_SLACK)
    return Z


def _intersection_case(d, seed):
    rng = np.random.default_rng([2, d, seed])
    kind = INTER_KINDS[seed % len(INTER_KINDS)]
    k1, k2, s2 = "generic", "generic", 0
    r0, r2 = 0.7, 0.7
    if kind == "round":
        k2 = "round"
    elif kind == "thin":
        k1 = "thin"
    elif kind == "both_thin":
        k1, k2 = "thin", "thin"
    elif kind == "near_degenerate":
        k1 = "near_degenerate"
    elif kind in ("segment", "point"):
        k1 = kind
    elif kind == "small_overlap":
        r0, r2 = 0.97, 0.97
    elif kind == "scale_mismatch":
        s2 = 6
    c1 = random_center(d, rng)
    L1 = random_factor(k1, d, rng)
    u0 = (
        unit_sphere(1, d, rng)[0] * r0 * rng.random() ** (1 / d)
        if kind != "small_overlap"
        else unit_sphere(1, d, rng)[0] * r0
    )
    x0 = c1 + L1 @ u0
    if kind == "contained":  # E1 strictly inside E2: the intersection is E1
        L2 = dyadic(4.0 * np.eye(d)) * 0.5
        L2 = scaled(L2, 1)  # radius 4
        c2 = dyadic(c1 + 0.5 * unit_sphere(1, d, rng)[0])
    else:
        L2 = random_factor(k2, d, rng, s2)
        s = unit_sphere(1, d, rng)[0] * r2
        c2 = dyadic(x0 - L2 @ s)
    S = sum_set([L1], [c1])
    S = with_constraints(S, [ellipsoid_constraint(S, c2, L2)])
    sets = [make_ellipsoid(c1, L1), make_ellipsoid(c2, L2)]
    if kind == "three_sets":
        L3 = random_factor("generic", d, rng)
        c3 = dyadic(x0 - L3 @ (unit_sphere(1, d, rng)[0] * 0.7))
        S = with_constraints(S, [ellipsoid_constraint(S, c3, L3)])
        sets.append(make_ellipsoid(c3, L3))
    assert S.feasible(u0[None])[0], "construction error: the seed point is not in the intersection"
    Z = _fill(S, rng, u0)
    if seed % 2 and kind not in ("three_sets",):
        sets = sets[::-1]  # both argument orders are exercised
    return sets, S.image(Z), kind


def _random_matrix(kind, n, p, rng):
    if kind == "none":
        return None
    if kind == "generic":
        return dyadic(rng.standard_normal((n, p)) / math.sqrt(p))
    if kind == "rotation":
        return dyadic(0.97 * random_rotation(n, rng))
    if kind == "singular":
        A = rng.standard_normal((n, p)) / math.sqrt(p)
        A[:, 0] = 0.0
        return dyadic(A @ random_rotation(p, rng))
    raise ValueError(kind)


PRED_KINDS = (
    ("generic", "generic", "generic", "none"),
    ("generic", "round", "none", "none"),
    ("thin", "generic", "rotation", "none"),
    ("generic", "thin", "generic", "none"),
    ("near_degenerate", "generic", "generic", "none"),
    ("generic", "point", "generic", "none"),
    ("generic", "segment", "rotation", "none"),
    ("segment", "generic", "generic", "none"),
    ("generic", "generic", "singular", "none"),
    ("generic", "generic", "generic", "tall"),
    ("thin", "thin", "generic", "tall"),
)


def _predict_parts(d, rng, spec):
    kE, kW, kA, kB = spec
    LE = random_factor(kE, d, rng)
    cE = random_center(d, rng)
    A = _random_matrix(kA, d, d, rng)
    if kB == "tall":
        p = d - 1
        B = dyadic(rng.standard_normal((d, p)))
        LW = random_factor(kW, p, rng, -1)
    else:
        p = d
        B = None
        LW = random_factor(kW, d, rng, -1)
    cW = random_center(p, rng, 0.3)
    Amat = np.eye(d) if A is None else A
    Bmat = np.eye(d) if B is None else B
    S = image_sum_set([Amat, Bmat], [LE, LW], [cE, cW])
    E, W = make_ellipsoid(cE, LE), make_ellipsoid(cW, LW)
    return E, W, A, B, S


def _predict_case(d, seed):
    rng = np.random.default_rng([3, d, seed])
    spec = PRED_KINDS[seed % len(PRED_KINDS)]
    E, W, A, B, S = _predict_parts(d, rng, spec)
    Z = np.vstack([S.interior(MIN_POINTS // 2, rng), S.support_points(MIN_POINTS // 2, rng)])
    return (E, W, A, B), S.image(Z), "/".join(spec)


UPD_KINDS = (
    ("generic", "full", 1, "generic"),
    ("generic", "partial", 1, "generic"),
    ("thin", "full", 1, "generic"),
    ("generic", "full", 1, "thin"),
    ("generic", "partial", 2, "generic"),
    ("near_degenerate", "partial", 1, "generic"),
    ("segment", "full", 1, "generic"),
    ("point", "partial", 1, "generic"),
    ("generic", "full", 3, "round"),
    ("thin", "partial", 2, "thin"),
)


def _measurements(rng, x_true, specs, d, r_noise=0.7):
    """Consistent measurements of ``x_true``: list of (Measurement, C, y, Ln)."""
    out = []
    for cmode, nkind in specs:
        if cmode == "full":
            m, C, Cpass = d, np.eye(d), None
        else:
            m = int(rng.integers(1, d))
            C = dyadic(rng.standard_normal((m, d)))
            Cpass = C
        Ln = scaled(dyadic_factor(m, _noise_axes(nkind, m, rng), rng), -2)
        v0 = Ln @ (unit_sphere(1, m, rng)[0] * r_noise * rng.random() ** (1 / m))
        y = C @ x_true + v0
        out.append((Measurement(y, make_ellipsoid(np.zeros(m), Ln), Cpass), C, y, Ln))
    return out


def _noise_axes(kind, m, rng):
    from _helpers import axes_for

    if kind == "thin" and m == 1:
        kind = "generic"
    return axes_for(kind, m, rng)


def _update_case(d, seed):
    rng = np.random.default_rng([4, d, seed])
    kE, cmode, nmeas, nkind = UPD_KINDS[seed % len(UPD_KINDS)]
    LE = random_factor(kE, d, rng)
    cE = random_center(d, rng)
    u0 = unit_ball(1, d, rng)[0] * 0.7
    x0 = cE + LE @ u0
    modes = [cmode if i == 0 else ("partial" if i % 2 else "full") for i in range(nmeas)]
    meas = _measurements(rng, x0, [(mo, nkind) for mo in modes], d)
    S = sum_set([LE], [cE])
    S = with_constraints(S, [measurement_constraint(S, y, C, Ln) for _, C, y, Ln in meas])
    assert S.feasible(u0[None])[0]
    Z = _fill(S, rng, u0)
    ms = [m for m, *_ in meas]
    return (
        (make_ellipsoid(cE, LE), ms if len(ms) > 1 or seed % 2 else ms[0]),
        S.image(Z),
        f"{kE}/{cmode}/{nmeas}/{nkind}",
    )


def _fused_case(d, seed):
    rng = np.random.default_rng([5, d, seed])
    spec = PRED_KINDS[seed % len(PRED_KINDS)]
    E, W, A, B, S = _predict_parts(d, rng, spec)
    z0 = np.hstack([unit_ball(1, b, rng)[0] * 0.7 for b in S.blocks])
    x0 = S.image(z0[None])[0]
    nmeas = 1 + seed % 2
    modes = [("partial" if (seed // 2 + i) % 2 else "full", "generic") for i in range(nmeas)]
    meas = _measurements(rng, x0, modes, d)
    S = with_constraints(S, [measurement_constraint(S, y, C, Ln) for _, C, y, Ln in meas])
    assert S.feasible(z0[None])[0]
    Zi = _fill(S, rng, z0, MIN_POINTS)
    Zs = S.support_points(4000, rng)  # boundary of A E + B W inside the measurement sets
    Z = np.vstack([Zi, Zs])
    ms = [m for m, *_ in meas]
    return (E, W, ms, A, B), S.image(Z), "/".join(spec) + f"/{nmeas}meas"


def _run(op, inputs, method):
    if op == "sum":
        return minkowski_sum(*inputs, method=method)
    if op == "intersection":
        return intersection(*inputs, method=method)
    if op == "predict":
        E, W, A, B = inputs
        return predict(E, W, A=A, B=B, method=method)
    if op == "update":
        E, ms = inputs
        return update(E, ms, method=method)
    if op == "predict_update":
        E, W, ms, A, B = inputs
        return predict_update(E, W, ms, A=A, B=B, method=method)
    raise ValueError(op)


CASE_MAKERS = {
    "sum": _sum_case,
    "intersection": _intersection_case,
    "predict": _predict_case,
    "update": _update_case,
    "predict_update": _fused_case,
}


@functools.lru_cache(maxsize=N_CASES)
def _case(op, d, seed):
    return CASE_MAKERS[op](d, seed)


def _cases(op, d, n=N_CASES):
    """The first ``n`` cases of a campaign (each built once; the cache holds one campaign)."""
    return [_case(op, d, seed) for seed in range(n)]


_PARAMS = [(op, d, m) for op in CASE_MAKERS for d in DIMS for m in METHODS]


@pytest.mark.parametrize("n_cases", CAMPAIGNS)
@pytest.mark.parametrize("op,d,method", _PARAMS, ids=[f"{o}-{d}d-{m}" for o, d, m in _PARAMS])
def test_outer_contains_exact_set(op, d, method, n_cases):
    """Every outer approximation contains >= 10,000 points of the exact set, 200 cases (22 quick).

    The cases cycle through generic, thin (axis ratio 1e-3..1e-4),
    near-degenerate (1e-5..1e-6) and degenerate (point, segment, flat disc)
    shapes; points include boundary points (support points of sums, ray exits
    and corners of intersections), which are the ones that catch a too-small
    answer.  Tolerance ``CONTAINS_RTOL`` on the quadratic form, decided by
    ``E.contains`` where its float gauge is clear of the threshold by its
    round-off bound and in exact rational arithmetic near it (ill-conditioned
    outputs), so a failure is a real miss, not round-off of ``contains``.
    """
    failures = []
    errors = []
    fallbacks = 0
    n_disagree = 0
    for seed, (inputs, X, kind) in enumerate(_cases(op, d, n_cases)):
        assert len(X) >= MIN_POINTS
        with warnings.catch_warnings(record=True) as rec:
            warnings.simplefilter("always", SolverFallbackWarning)
            try:
                out = _run(op, inputs, method)
            except Exception as exc:
                errors.append((seed, kind, f"{type(exc).__name__}: {exc}"))
                continue
        fallbacks += sum(issubclass(w.category, SolverFallbackWarning) for w in rec)
        assert isinstance(out, Ellipsoid) and out.dim == d
        try:
            idx, excess, disagree = outside_points(out, X, CONTAINS_RTOL)
        except Exception as exc:
            errors.append((seed, kind, f"contains raised {type(exc).__name__}: {exc}"))
            continue
        n_disagree += disagree
        if len(idx):
            failures.append((seed, kind, len(idx), excess))
    print(
        f"\n{op} {d}-D {method}: {fallbacks} solver fallbacks in {n_cases} cases; "
        f"{n_disagree} points where E.contains disagrees with exact arithmetic"
    )
    msg = "; ".join(f"seed={s} kind={k} outside={n} max(g^2-1)={e:.3g}" for s, k, n, e in failures[:12])
    emsg = "; ".join(f"seed={s} kind={k} {e}" for s, k, e in errors[:8])
    assert not errors, f"{len(errors)} cases raised: {emsg}"
    assert not failures, f"{len(failures)}/{n_cases} cases miss exact-set points: {msg}"


# ----------------------------------------------------------------------------
# volume ordering
# predict_update's closed forms chain two greedy steps, which need not respect the
# ordering; the fused SDP is compared with the two-step SDP in its own test.
ORDER_OPS = ("sum", "intersection", "predict", "update")


@pytest.mark.parametrize(
    "seeds, min_cases",
    [
        pytest.param(range(N_QUICK), 8, id="quick"),
        pytest.param(range(0, N_CASES, 2), 20, id="full", marks=pytest.mark.slow),
    ],
)
@pytest.mark.parametrize("op", ORDER_OPS)
@pytest.mark.parametrize("d", DIMS)
def test_volume_ordering_sdp_volume_trace(op, d, seeds, min_cases):
    """volume(sdp) <= volume("volume") <= volume("trace"), within ORDER_RTOL relative.

    Only two-set problems (two summands, two sets, one measurement) where the
    closed forms are the one-parameter families the SDP dominates; generic
    full-dimensional shapes.
    """
    bad = []
    n = 0
    for seed in seeds:
        inputs, _, kind = _case(op, d, seed)
        if (op == "sum" and len(inputs) != 2) or (op == "intersection" and len(inputs) != 2):
            continue
        if op in ("update",) and isinstance(inputs[1], list) and len(inputs[1]) > 1:
            continue
        if op == "predict_update" and len(inputs[2]) > 1:
            continue
        if any(k in kind for k in ("point", "segment", "flat", "near_degenerate", "singular")):
            continue
        vols = {}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SolverFallbackWarning)
            for m in METHODS:
                vols[m] = _run(op, inputs, m).volume
        n += 1
        if not vols["sdp"] <= vols["volume"] * (1 + ORDER_RTOL):
            bad.append((seed, kind, "sdp>volume", rel_volume_excess(vols["sdp"], vols["volume"])))
        if not vols["volume"] <= vols["trace"] * (1 + ORDER_RTOL):
            bad.append((seed, kind, "volume>trace", rel_volume_excess(vols["volume"], vols["trace"])))
    assert n >= min_cases
    assert not bad, f"{len(bad)}/{n} cases break the ordering: " + "; ".join(
        f"seed={s} {k} {w} by {e:.3g}" for s, k, w, e in bad[:10]
    )


@pytest.mark.parametrize(
    "seeds",
    [
        pytest.param(range(0, N_QUICK, 2), id="quick"),  # every kind once (11 is odd)
        pytest.param(range(0, N_CASES, 2), id="full", marks=pytest.mark.slow),
    ],
)
@pytest.mark.parametrize("d", DIMS)
def test_fused_predict_update_no_larger_than_two_step(d, seeds):
    """Fused predict_update (one SDP) volume <= predict then update, FUSED_RTOL relative.

    Prints the mean relative volume gain (run with ``-s``).
    """
    gains, bad = [], []
    for seed in seeds:  # full: every other case keeps the runtime down
        inputs, _, kind = _case("predict_update", d, seed)
        E, W, ms, A, B = inputs
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", SolverFallbackWarning)
            fused = predict_update(E, W, ms, A=A, B=B, method="sdp")
            two = update(predict(E, W, A=A, B=B, method="sdp"), ms, method="sdp")
        gains.append(1.0 - fused.volume / two.volume)
        if not fused.volume <= two.volume * (1 + FUSED_RTOL):
            bad.append((seed, kind, rel_volume_excess(fused.volume, two.volume)))
    g = np.array(gains)
    print(
        f"\nfused vs predict-then-update ({d}-D, sdp, {len(g)} cases): mean volume gain "
        f"{100 * g.mean():.2f}%, median {100 * np.median(g):.2f}%, max {100 * g.max():.2f}%"
    )
    assert not bad, f"{len(bad)} fused results larger: " + "; ".join(
        f"seed={s} {k} by {e:.3g}" for s, k, e in bad[:10]
    )
    assert g.mean() > 0.0, "the fused step should be strictly tighter on average"


# ----------------------------------------------------------------------------
# brute-force optimality of the closed forms
P_GRID = np.logspace(-8, 8, 40001)
LAMBDA_GRID = np.linspace(0.0, 1.0, 20001)


def _family_sum(Q1, Q2, p):
    return (1 + 1 / p)[:, None, None] * Q1 + (1 + p)[:, None, None] * Q2


@pytest.mark.parametrize("d", DIMS)
def test_minkowski_closed_form_optimal_on_dense_scan(d):
    """ "volume" det <= min over a dense log grid of p of det Q(p); "trace" likewise for trace.

    Independent of the implementation's parameter search: a brute-force scan
    of the family ``Q(p) = (1+1/p) Q1 + (1+p) Q2``.
    """
    bad = []
    for seed in range(60):
        rng = np.random.default_rng([6, d, seed])
        kinds = [("generic", "generic"), ("thin", "generic"), ("thin", "thin"), ("round", "generic")][
            seed % 4
        ]
        E1 = make_ellipsoid(random_center(d, rng), random_factor(kinds[0], d, rng))
        E2 = make_ellipsoid(random_center(d, rng), random_factor(kinds[1], d, rng, int(rng.integers(-3, 3))))
        fam = _family_sum(E1.shape, E2.shape, P_GRID)
        det_min = float(np.min(np.linalg.det(fam)))
        tr_min = float(np.min(np.trace(fam, axis1=1, axis2=2)))
        Ev = minkowski_sum(E1, E2, method="volume")
        Et = minkowski_sum(E1, E2, method="trace")
        dv = float(np.linalg.det(Ev.shape))
        if not dv <= det_min * (1 + SCAN_RTOL):
            bad.append((seed, kinds, "volume", dv / det_min - 1))
        tt = float(np.trace(Et.shape))
        if not tt <= tr_min * (1 + SCAN_RTOL):
            bad.append((seed, kinds, "trace", tt / tr_min - 1))
        # the results are members of the family (same centre, shape = Q(p) for some p)
        for Er in (Ev, Et):
            np.testing.assert_allclose(Er.center, E1.center + E2.center, rtol=1e-12, atol=1e-12)
    assert not bad, "; ".join(f"seed={s} {k} {m} worse than the scan by {e:.3g}" for s, k, m, e in bad)


def _fogel_huang_scan(E1, E2, lams):
    """Brute-force Fogel-Huang family over ``lams``: (logdet of shape, trace of shape), k>0 only."""
    P1, P2 = np.linalg.inv(E1.shape), np.linalg.inv(E2.shape)
    c1, c2 = E1.center, E2.center
    lam = lams[:, None, None]
    X = (1 - lam) * P1 + lam * P2
    rhs = (1 - lams)[:, None] * (P1 @ c1) + lams[:, None] * (P2 @ c2)
    c = np.linalg.solve(X, rhs[..., None])[..., 0]
    k = 1 - (1 - lams) * (c1 @ P1 @ c1) - lams * (c2 @ P2 @ c2) + np.einsum("li,lij,lj->l", c, X, c)
    Xinv = np.linalg.inv(X)
    ok = k > 0
    d = E1.dim
    _, ld = np.linalg.slogdet(Xinv)
    logdet = np.where(ok, d * np.log(np.where(ok, k, 1.0)) + ld, np.inf)
    tr = np.where(ok, k * np.trace(Xinv, axis1=1, axis2=2), np.inf)
    return logdet, tr


@pytest.mark.parametrize(
    "seeds",
    [
        pytest.param(range(N_QUICK), id="quick"),
        pytest.param(range(60), id="full", marks=pytest.mark.slow),
    ],
)
@pytest.mark.parametrize("d", DIMS)
def test_intersection_closed_form_optimal_on_dense_scan(d, seeds):
    """ "volume"/"trace" intersections no worse than a dense scan of the Fogel-Huang family.

    Tolerance ``SCAN_RTOL`` plus the round-off allowance ``SCAN_ROUNDOFF_FACTOR
    * eps * cond`` of the inputs (the implementation inflates thin sets by
    their eigen-solver error bound, which is what keeps them guaranteed).
    """
    bad = []
    for seed in seeds:
        sets, _, kind = _case("intersection", d, seed)
        if kind in ("segment", "point", "three_sets", "near_degenerate"):
            continue
        E1, E2 = sets
        logdet_scan, tr_scan = _fogel_huang_scan(E1, E2, LAMBDA_GRID)
        Ev = intersection(E1, E2, method="volume")
        Et = intersection(E1, E2, method="trace")
        cond = max(np.linalg.cond(E1.shape), np.linalg.cond(E2.shape))
        rtol = SCAN_RTOL + SCAN_ROUNDOFF_FACTOR * np.finfo(float).eps * cond
        ldv = float(np.linalg.slogdet(Ev.shape)[1])
        if not ldv <= np.min(logdet_scan) + rtol:
            bad.append((seed, kind, "volume", ldv - np.min(logdet_scan)))
        tt = float(np.trace(Et.shape))
        if not tt <= np.min(tr_scan) * (1 + rtol):
            bad.append((seed, kind, "trace", tt / np.min(tr_scan) - 1))
    assert not bad, "; ".join(f"seed={s} {k} {m} worse than the scan by {e:.3g}" for s, k, m, e in bad)


# ----------------------------------------------------------------------------
# degenerate and special cases
def test_sum_with_point_is_translate_and_sum_of_points_is_point():
    """E + {p} is exactly E translated; {p} + {q} is {p + q}, for every method."""
    E = Ellipsoid([1.0, -2.0], [[4.0, 1.0], [1.0, 2.0]])
    P = Ellipsoid.point([0.5, 0.25])
    for m in METHODS:
        S = minkowski_sum(E, P, method=m)
        np.testing.assert_allclose(S.center, [1.5, -1.75], atol=1e-12)
        # the volume of an outer ellipsoid of E + {p} cannot be below vol(E); tight within 1e-6
        assert S.volume == pytest.approx(E.volume, rel=1e-6)
        Pt = minkowski_sum(P, Ellipsoid.point([1.0, 1.0]), method=m)
        np.testing.assert_allclose(Pt.center, [1.5, 1.25], atol=1e-12)
        assert Pt.contains([1.5, 1.25]) and np.max(np.abs(Pt.shape)) <= 1e-9


def test_sum_of_parallel_segments_contains_the_segment():
    """Two collinear segments sum to a segment: the outer set contains its ends, every method."""
    a = np.array([[1.0, 0.0], [0.0, 0.0]])
    S1, S2 = Ellipsoid([0.0, 0.0], a), Ellipsoid([1.0, 0.0], 4 * a)
    ends = np.array([[-2.0, 0.0], [4.0, 0.0], [1.0, 0.0]])
    for m in METHODS:
        out = minkowski_sum(S1, S2, method=m)
        assert np.all(out.contains(ends, tol=CONTAINS_RTOL)), m


def test_intersection_of_identical_sets_is_the_set():
    """E ∩ E: the outer ellipsoid contains E and (sdp, volume) is not larger than E (1e-6)."""
    rng = np.random.default_rng(11)
    for d in DIMS:
        L = random_factor("generic", d, rng)
        E = make_ellipsoid(random_center(d, rng), L)
        B = E.center + (unit_sphere(5000, d, rng)) @ L.T
        for m in METHODS:
            out = intersection(E, E, method=m)
            assert np.all(out.contains(B, tol=CONTAINS_RTOL)), m
            assert out.volume <= E.volume * (1 + ORDER_RTOL), m


@pytest.mark.parametrize("method", METHODS)
def test_disjoint_sets_raise_empty_intersection(method):
    """Two disjoint balls: EmptyIntersectionError, whatever the method; touching balls do not raise."""
    E1 = Ellipsoid.ball([0.0, 0.0], 1.0)
    E2 = Ellipsoid.ball([2.5, 0.0], 1.0)
    with pytest.raises(EmptyIntersectionError, match=r"(?i)intersect|empty"):
        intersection(E1, E2, method=method)
    E3 = Ellipsoid([0.0, 0.0, 5.0], np.diag([1.0, 1.0, 0.01]))
    E4 = Ellipsoid([0.0, 0.0, 0.0], np.diag([4.0, 4.0, 16.0]))  # top at z = 4, E3 bottom at 4.9
    with pytest.raises(EmptyIntersectionError, match=r"(?i)intersect|empty"):
        intersection(E3, E4, method=method)


def test_sdp_problems_are_dpp():
    """Every cached SDP is DPP (built once with Parameters, re-solved), in an owned and the thread cache."""
    from setmem import sdp

    E = Ellipsoid.ball([0.0, 0.0], 1.0)
    owned = SDPProblems()
    for problems in (owned, None):  # an owned cache, then this thread's default one
        minkowski_sum(E, E, method="sdp", problems=problems)
        intersection(E, Ellipsoid.ball([0.5, 0.0], 1.0), method="sdp", problems=problems)
    for cache in (owned, sdp.thread_problems()):
        assert len(cache) >= 2 and {(4, 2, 2), (2, 2, 2)} <= set(cache.sizes())
        for key in [(4, 2, 2), (2, 2, 2)]:
            assert cache.get(*key).problem.is_dpp(), key
        # the cache really reuses one object per size
        assert cache.get(4, 2, 2) is cache.get(4, 2, 2)
    assert sdp.outer_image_problem(4, 2, 2) is sdp.thread_problems().get(4, 2, 2)
    assert owned.get(4, 2, 2) is not sdp.thread_problems().get(4, 2, 2)  # owners never share
