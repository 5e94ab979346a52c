"""The 3-D cell where it is hardest, against an independent adaptive-cubature judge.

The judge shares nothing with :mod:`pursuit.cell3d` (no icosphere, no
ownership cut, no crossings, no bundle parametrisation).  It integrates the
Steiner formula of the normal cycle of ``E``: every point outside ``E`` is
``a + t n`` with ``a`` on ``dE`` and ``n`` a unit normal there, and the volume
element is ``(R1 + t)(R2 + t) dsigma(n) dt`` (``R1, R2`` the principal radii of
curvature).  So, with ``r`` the radial extent of the cell along the ray,

.. math::  V = |E| + \\int_{dE} r \\, dA
             + \\int_{S^2} \\Big[(R_1 + R_2) \\frac{r^2}{2} + \\frac{r^3}{3}\\Big] d\\sigma(n),

the first integral parametrised by ``a = mu + L v`` (``dA = |cof(L) v| dsigma(v)``,
which also covers flat discs, twice), the second by the normal ``n`` with
``a = mu + Sigma n / h``, ``h = sqrt(n^T Sigma n)`` and ``R1 + R2 = tr Sigma / h
- |Sigma n|^2 / h^3``.  The flux is the same integral of
``d/dr (density) * dr_i/dp_i`` with ``dr_i/dp_i = (p_i - q)/((p_i - a)^T n)`` over
the directions pursuer ``i`` owns.  Both integrals are over a unit sphere and
are summed pointwise; the sphere is an octahedron in the eigenframe, refined
adaptively (degree-5 rule on each spherical triangle against its four
children), forced fine at the eigen-axes (thin ellipsoids) and at the
pursuers' closest points on ``E`` (narrow pieces).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import pytest

from pursuit.cell3d import Cell3D, containment_margin
from pursuit.errors import QuadratureWarning
from setmem import Ellipsoid

# ----------------------------------------------------------------------
# the judge
_A1, _A2 = (6.0 - 15**0.5) / 21.0, (6.0 + 15**0.5) / 21.0
_W1, _W2 = (155.0 - 15**0.5) / 1200.0, (155.0 + 15**0.5) / 1200.0
_RADON_LAM = np.array(
    [
        [1 / 3, 1 / 3, 1 / 3],
        *([[_A1, _A1, 1 - 2 * _A1], [_A1, 1 - 2 * _A1, _A1], [1 - 2 * _A1, _A1, _A1]]),
        *([[_A2, _A2, 1 - 2 * _A2], [_A2, 1 - 2 * _A2, _A2], [1 - 2 * _A2, _A2, _A2]]),
    ]
)
_RADON_W = np.array([9 / 40] + [_W1] * 3 + [_W2] * 3)
_OCTA = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]])
_OCTA_T = np.array([[0, 1, 2], [1, 3, 2], [3, 4, 2], [4, 0, 2], [1, 0, 5], [3, 1, 5], [4, 3, 5], [0, 4, 5]])


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def _ray_extent(a, n, P):
    """``r`` along the rays ``a + t n`` (m,) and the owner, pursuers ``P`` (N, 3)."""
    d = P[None, :, :] - a[:, None, :]
    den = np.sum(d * n[:, None, :], axis=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        ri = np.where(den > 0.0, np.sum(d * d, axis=2) / (2.0 * den), np.inf)
    own = np.argmin(ri, axis=1)
    return ri[np.arange(len(a)), own], own, den[np.arange(len(a)), own]


def _density(X, w, P, flux=False):
    """Volume density (m,) at unit vectors X (m, 3), or with ``flux`` the flux densities (m, N, 3)."""
    s = np.sqrt(np.maximum(w, 0.0))
    cof = X * np.array([s[1] * s[2], s[0] * s[2], s[0] * s[1]])
    dA = np.linalg.norm(cof, axis=1)
    face = dA > 0.0  # the face term: a = L v, n = unit(cof(L) v), density r dA
    h = np.sqrt(np.maximum(X**2 @ w, 0.0))
    SX = X * w
    with np.errstate(divide="ignore", invalid="ignore"):
        a_rest = np.where(h[:, None] > 0.0, SX / h[:, None], 0.0)
        Rsum = np.where(h > 0.0, np.sum(w) / h - np.sum(SX**2, axis=1) / h**3, 0.0)
    out = np.zeros((len(X), len(P), 3)) if flux else np.zeros(len(X))
    for a, n, c0, c1, c2, sel in (
        (X[face] * s, _unit(cof[face]), dA[face], 0.0, 0.0, face),
        (a_rest, X, 0.0, Rsum, 1.0, slice(None)),
    ):
        r, own, den = _ray_extent(a, n, P)
        if not flux:
            out[sel] += c0 * r + c1 * r**2 / 2.0 + c2 * r**3 / 3.0
            continue
        g = np.zeros((len(r), len(P), 3))
        g[np.arange(len(r)), own] = ((c0 + c1 * r + c2 * r**2) / den)[:, None] * (
            P[own] - (a + r[:, None] * n)
        )
        out[sel] += g
    return out


def _tri_rule(X0, X1, X2, w, P, flux=False):
    """Degree-5 rule on the spherical triangles (central projection of the flat ones)."""
    nrm = np.cross(X1 - X0, X2 - X0)
    area2 = np.linalg.norm(nrm, axis=1)
    dist = np.sum(X0 * nrm, axis=1) / area2
    pts = _RADON_LAM @ np.stack([X0, X1, X2], axis=1)  # (T, 7, 3)
    rad = np.linalg.norm(pts, axis=2)
    wt = _RADON_W[None, :] * (0.5 * area2 * dist)[:, None] / rad**3
    f = _density((pts / rad[:, :, None]).reshape(-1, 3), w, P, flux)
    return np.einsum("tq,tq...->t...", wt, f.reshape(*pts.shape[:2], *f.shape[1:]))


def _children(X0, X1, X2):
    m01, m12, m20 = _unit(X0 + X1), _unit(X1 + X2), _unit(X2 + X0)
    return (
        np.concatenate([X0, m01, m20, m01]),
        np.concatenate([m01, X1, m12, m12]),
        np.concatenate([m20, m12, X2, m20]),
    )


def _forced_mesh(targets, depths):
    """Octahedron refined towards each target unit vector to its depth."""
    X0, X1, X2 = (_OCTA[_OCTA_T[:, k]] for k in range(3))
    for level in range(int(max(depths, default=0))):
        C = np.stack([X0, X1, X2], axis=2)  # columns are the corners
        near = np.zeros(len(X0), bool)
        for t, dep in zip(targets, depths):
            if level < dep:  # triangles whose cone contains t
                lam = np.linalg.solve(C, np.broadcast_to(t, (len(C), 3))[:, :, None])[:, :, 0]
                near |= np.min(lam, axis=1) >= -1e-9
        c0, c1, c2 = _children(X0[near], X1[near], X2[near])
        X0, X1, X2 = (np.concatenate([x[~near], y]) for x, y in ((X0, c0), (X1, c1), (X2, c2)))
    return X0, X1, X2


def _leaf_estimates(X, w, P, scale=None):
    """The four children's sum (T, 1 + 3N), its error against the triangle's own rule, the scales."""
    coarse = _tri_rule(*X, w, P)
    fine = _tri_rule(*_children(*X), w, P).reshape(4, len(X[0])).sum(axis=0)
    if scale is None:  # relative to the volume
        scale = abs(fine.sum())
    return fine, np.abs(coarse - fine) / scale, scale


def judge(E, P, rtol=1e-8, max_leaves=400_000):
    """Volume and flux (N, 3) of the cell of ``E`` and ``P`` by adaptive cubature (module notes)."""
    w, V = E.eig
    w = np.maximum(np.asarray(w, float), 0.0)
    Pf = (np.asarray(P, float) - E.center) @ V
    scale = np.sqrt(max(w.max(), 0.0)) + 1e-300
    targets, depths = [], []
    for k in range(3):  # thin axes: resolve the rim/face transition
        if w[k] < 0.25 * w.max():
            dep = np.clip(np.log2(scale / max(np.sqrt(w[k]), 1e-12 * scale)) + 3, 0, 24)
            targets += [np.eye(3)[k], -np.eye(3)[k]]
            depths += [dep, dep]
    Ef = Ellipsoid(np.zeros(3), np.diag(w))
    for p in Pf:  # narrow pieces: the closest point's normal and parameter
        a = Ef.closest_point(p)
        delta = np.linalg.norm(p - a)
        dep = np.clip(np.log2(1.0 / np.sqrt(max(delta, 1e-16))) + 3, 0, 20)
        s = np.sqrt(w)
        with np.errstate(divide="ignore", invalid="ignore"):
            v = np.where(s > 0, a / np.where(s > 0, s, 1.0), 0.0)
        for t in (_unit(p - a), v if np.linalg.norm(v) > 0.5 else None):
            if t is not None:
                targets.append(_unit(t))
                depths.append(dep)
    X = _forced_mesh(targets, depths)
    val, err, sc = _leaf_estimates(X, w, Pf)
    while err.sum() > rtol and len(err) < max_leaves:
        split = err > min(0.25 * rtol / len(err), err.max() * 0.5)  # equidistribute the error
        kids = _children(*(x[split] for x in X))
        kval, kerr, _ = _leaf_estimates(kids, w, Pf, sc)
        X = tuple(np.concatenate([x[~split], y]) for x, y in zip(X, kids))
        val, err = np.concatenate([val[~split], kval]), np.concatenate([err[~split], kerr])
    vol = float(val.sum()) + E.volume
    flux = np.zeros((len(Pf), 3))
    for k in range(0, len(err), 20_000):  # the flux densities on the finest triangles
        flux += _tri_rule(*_children(*(x[k : k + 20_000] for x in X)), w, Pf, flux=True).sum(axis=0)
    flux = flux @ V.T
    return vol, flux, float(err.sum())


# ----------------------------------------------------------------------
# seeded families
def _base(seed, axes=None):
    """A random ellipsoid (axes scaled by 0.8) and 6 pursuers around it (jittered octahedron)."""
    rng = np.random.default_rng(seed)
    ax = rng.uniform(0.5, 1.0, 3) if axes is None else np.asarray(axes, float)
    Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    S = 0.8**2 * (Q * ax**2) @ Q.T
    mu = rng.uniform(-1, 1, 3)
    dirs = np.vstack([np.eye(3), -np.eye(3)]) + 0.3 * rng.standard_normal((6, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    return rng, mu, S, mu + 3.0 * dirs * rng.uniform(0.85, 1.2, (6, 1))


def margin_family(m, seed=11):
    """Pursuer 0 pulled towards ``mu`` (bisection) until the hull margin is ``m``."""
    _, mu, S, P = _base(seed)
    lo, hi = 0.0, 1.0
    for _ in range(200):
        Q = P.copy()
        Q[0] = mu + 0.5 * (lo + hi) * (P[0] - mu)
        lo, hi = (lo, 0.5 * (lo + hi)) if containment_margin(mu, S, Q) > m else (0.5 * (lo + hi), hi)
    P[0] = mu + hi * (P[0] - mu)
    return Ellipsoid(mu, S), P


def near_family(delta, seed=12):
    """A 7th pursuer at distance ``delta`` from ``E`` along the normal at a random boundary point."""
    rng, mu, S, P = _base(seed)
    u = rng.standard_normal(3)
    a = mu + np.linalg.cholesky(S) @ (u / np.linalg.norm(u))
    n = np.linalg.solve(S, a - mu)
    return Ellipsoid(mu, S), np.vstack([P, a + delta * n / np.linalg.norm(n)])


def thin_family(eps, seed=13):
    """Axes ``0.8 (1, 0.7, eps)``: thin, and flat for ``eps = 0``."""
    _, mu, S, P = _base(seed, axes=[1.0, 0.7, eps])
    return Ellipsoid(mu, S), P


FAMILIES = {
    **{f"margin {m:g}": (margin_family, m) for m in (0.3, 0.03, 0.003, 0.0003)},
    **{f"near {d:g}": (near_family, d) for d in (1e-1, 1e-2, 1e-3, 1e-4)},
    **{f"thin {e:g}": (thin_family, e) for e in (1e-1, 1e-2, 1e-3, 0.0)},
}

#: Judge values (``judge(E, P, rtol=1e-6)``, ~1e-6 volume accuracy;
#: ``test_judge_values_are_reproduced`` recomputes three): volume, and the flux
#: integral of the last pursuer (the near one in the ``near`` family).  That
#: flux integral is only good to ~1e-2: the judge refines for the volume, and
#: the flux integrand jumps at the ownership curves (its central differences
#: below, and the cell's, agree with each other to ~3e-4 and differ from it by
#: 1.6e-3..9.5e-3).  "margin 0.0003" hit the judge's leaf cap (estimate 1.3e-4,
#: 140 s; the cell at tol=1e-6 agrees to 4e-8); "thin 0.001" took 61 s, the flat
#: "thin 0" (rank-deficient Sigma) 91 s.
JUDGE = {
    "margin 0.3": (64.5287292384755, None),
    "margin 0.03": (138.73788193070604, None),
    "margin 0.003": (717.3093741374107, None),
    "margin 0.0003": (6241.950923283093, None),
    "thin 0.1": (307.25154869803214, None),
    "thin 0.01": (304.9159688867296, None),
    "thin 0.001": (304.8712423031976, None),
    "thin 0": (304.86898336244406, None),
    "near 0.1": (69.00533516237041, [-16.144027635284022, -7.6348138157316, 10.440725454842717]),
    "near 0.01": (71.14889815047547, [-21.04371161891469, -7.480902852151328, 8.570480295732361]),
    "near 0.001": (71.35387954650501, [-19.365218436024985, -6.69579402436058, 6.532719788824059]),
    "near 0.0001": (71.37318894607868, [-19.076868604454308, -6.577440252172206, 6.305063783471586]),
}
#: Central differences of the judge's volume, ``(V(p + h n) - V(p - h n)) / 2h``,
#: moving the near pursuer ``p`` along the normal ``n = unit(p - proj_E(p))``
#: (its flux is almost all along ``n``: the tangential parts are ~5e-4 of it):
#: ``(h, judge rtol, dV/dh)``.  ``test_judge_difference_is_reproduced`` recomputes one.
#: At ``delta = 1e-4`` the step must stay below ``delta`` and the judge's volume
#: noise decides: h = 5e-5 (rtol 1e-6) gave -21.547, h = 9e-5 (rtol 1e-7, 21 min)
#: -21.146, the cell -21.342 (its own differences at h = 2e-5..9e-5: -21.34..-21.36),
#: so "near 0.0001" has no difference value and is checked against the flux integral only.
JUDGE_FD = {
    "near 0.01": (3e-3, 1e-6, -24.0582939383458),
    "near 0.001": (5e-4, 1e-6, -21.573907259892167),
}
#: The issue's target: volume at hull margin 0.003 and the default accuracy.
SMALL_MARGIN_RTOL = 1e-3
#: Generic-looking families at the default accuracy (measured ~1e-5).
VOLUME_RTOL = 1e-4
#: The near pursuer's flux against the judge's differences at the default accuracy (issue 8;
#: measured 2e-5 at 1e-2 and 2e-4 at 1e-3; the differences themselves are good to ~3e-4).
NEAR_FLUX_RTOL = 1e-3
#: The near pursuer's flux against the judge's own flux integral (its accuracy, see JUDGE).
JUDGE_FLUX_RTOL = 2e-2
#: Accuracy of the judge itself (volume) when recomputed.
JUDGE_RTOL = 1e-5


def _family(name):
    make, x = FAMILIES[name]
    return make(x)


def _rel(a, b):
    return abs(a - b) / abs(b)


@pytest.mark.parametrize("name", ["margin 0.3", "margin 0.03", "margin 0.003"])
def test_small_hull_margin_volume_meets_the_default_accuracy(name):
    E, P = _family(name)
    cell = Cell3D(E, P)
    t0 = time.perf_counter()
    vol = cell.measure
    elapsed = time.perf_counter() - t0
    ref = JUDGE[name][0]
    assert _rel(vol, ref) <= (SMALL_MARGIN_RTOL if name == "margin 0.003" else VOLUME_RTOL)
    assert cell.accuracy["converged"] and elapsed < 5.0


def test_small_hull_margin_defect_is_visible_on_the_fixed_mesh():
    """The fixed level-3 mesh misses the spike of a nearly unbounded cell; the default does not."""
    E, P = _family("margin 0.0003")
    ref = JUDGE["margin 0.0003"][0]
    fixed, default, fine = Cell3D(E, P, tol=None), Cell3D(E, P), Cell3D(E, P, tol=1e-6)
    assert _rel(fixed.measure, ref) > 5e-2  # 10 % before the refinement
    assert _rel(default.measure, ref) <= SMALL_MARGIN_RTOL  # measured 1.5e-5
    assert _rel(fine.measure, ref) <= 1e-5  # measured 4e-8 (the judge's own estimate is 1.3e-4)
    assert fine.accuracy["error"] <= 1e-6


@pytest.mark.parametrize("name", ["thin 0.1", "thin 0.01"])
def test_thin_estimate_volume(name):
    E, P = _family(name)
    assert _rel(Cell3D(E, P).measure, JUDGE[name][0]) <= VOLUME_RTOL


def _normal(E, p):
    """``unit(p - proj_E(p))``, shape (3,)."""
    d = p - E.closest_point(p)
    return d / np.linalg.norm(d)


def _judge_difference(E, P, h, rtol):
    """The judge's central difference of the volume along the last pursuer's normal."""
    n, vols = _normal(E, P[-1]), []
    for s in (1.0, -1.0):
        Q = P.copy()
        Q[-1] = Q[-1] + s * h * n
        vols.append(judge(E, Q, rtol=rtol)[0])
    return (vols[0] - vols[1]) / (2.0 * h)


@pytest.mark.parametrize("name", ["near 0.01", "near 0.001", "near 0.0001"])
def test_near_pursuer_is_found_and_its_flux_is_close(name):
    E, P = _family(name)
    vol, flux = JUDGE[name]
    cell = Cell3D(E, P)
    assert len(P) - 1 in cell.owners_present.tolist()
    assert _rel(cell.measure, vol) <= VOLUME_RTOL
    z = cell.flux()[-1]
    assert np.linalg.norm(z - flux) <= JUDGE_FLUX_RTOL * np.linalg.norm(flux)
    if name in JUDGE_FD:
        assert _rel(z @ _normal(E, P[-1]), JUDGE_FD[name][2]) <= NEAR_FLUX_RTOL


def test_quadrature_warning_when_the_refinement_cap_is_hit(monkeypatch):
    from pursuit.cell3d import adaptive

    monkeypatch.setattr(adaptive, "MAX_ROUNDS", 1)
    E, P = _family("margin 0.0003")
    cell = Cell3D(E, P, tol=1e-6)
    with pytest.warns(QuadratureWarning, match="tol = 1e-06") as record:
        assert cell.measure > 0.0  # the surface is built (and the warning issued) on first use
    assert record[0].filename == __file__  # attributed to the caller
    acc = cell.accuracy
    assert not acc["converged"] and acc["rounds"] == 1 and acc["error"] > 1e-6


def test_default_does_not_warn_and_fixed_mesh_is_unchanged():
    """tol=None is today's fixed mesh (bit for bit); the default converges without a warning."""
    E = Ellipsoid([0.1, -0.2, 0.3], [[0.8, 0.1, 0.0], [0.1, 0.5, 0.1], [0.0, 0.1, 0.3]])
    P = (
        E.center
        + 2.5 * np.vstack([np.eye(3), -np.eye(3)])
        + np.random.default_rng(0).uniform(-0.3, 0.3, (6, 3))
    )
    assert Cell3D(E, P, tol=None).measure == pytest.approx(57.058762800381395, rel=1e-13)
    assert Cell3D(E, P, level=2, tol=None).measure == pytest.approx(57.06051236008047, rel=1e-13)
    with warnings.catch_warnings():
        warnings.simplefilter("error", QuadratureWarning)
        cell = Cell3D(E, P)
        assert cell.tol == 1e-4 and cell.accuracy["converged"]
    # a cell that needs no refinement: round 0 is the fixed mesh itself
    assert cell.accuracy["rounds"] == 0 and cell.measure == Cell3D(E, P, tol=None).measure
    np.testing.assert_array_equal(cell.flux(), Cell3D(E, P, tol=None).flux())


def test_adaptive_mesh_is_closed_and_outward():
    """Conforming bisection leaves no hanging node: zero total area vector, positive volume."""
    E, P = _family("margin 0.003")
    cell = Cell3D(E, P, tol=1e-5)
    assert cell.accuracy["rounds"] > 0
    m = cell.mesh()
    V, T = m.vertices, m.elements
    A = 0.5 * np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    assert np.linalg.norm(A.sum(axis=0)) <= 1e-12 * np.linalg.norm(A, axis=1).sum()
    vol = np.sum(V[T[:, 0]] * np.cross(V[T[:, 1]], V[T[:, 2]])) / 6.0
    assert vol == pytest.approx(cell.measure, rel=1e-2)


@pytest.mark.parametrize(
    "settings,error",
    [
        ({"tol": 0.0}, ValueError),
        ({"tol": 1.5}, ValueError),
        ({"tol": "1e-3"}, TypeError),
        ({"tol": True}, TypeError),
        ({"tol": 1e-3, "order": 1}, ValueError),
    ],
)
def test_bad_tolerances_are_rejected(settings, error):
    E, P = _family("near 0.1")
    with pytest.raises(error):
        Cell3D(E, P, **settings)


def test_tolerance_passes_through_the_facade_and_flat_triangles_stay_fixed():
    from pursuit import SafeReachableSet

    E, P = _family("near 0.1")
    assert SafeReachableSet(E, P, tol=1e-3)._cell.tol == 1e-3
    assert Cell3D(E, P, order=1).tol is None


#: Families whose stored judge values the slow run recomputes (each judge run takes 30-150 s).
RECOMPUTED = ("margin 0.003", "near 0.01", "thin 0.01")


@pytest.mark.slow
@pytest.mark.parametrize("name", RECOMPUTED)
def test_judge_values_are_reproduced(name):
    E, P = _family(name)
    vol, flux, est = judge(E, P, rtol=1e-6)
    assert _rel(vol, JUDGE[name][0]) <= JUDGE_RTOL and est <= 1e-6
    if JUDGE[name][1] is not None:
        np.testing.assert_allclose(flux[-1], JUDGE[name][1], rtol=1e-3)


@pytest.mark.slow
def test_judge_difference_is_reproduced():
    """Two judge runs (~150 s each on a loaded machine)."""
    E, P = _family("near 0.001")
    h, rtol, ref = JUDGE_FD["near 0.001"]
    assert _rel(_judge_difference(E, P, h, rtol), ref) <= 1e-6


@pytest.mark.slow
@pytest.mark.parametrize("name", list(JUDGE))
def test_every_judged_family_at_the_default_accuracy(name):
    """Every family with a stored judge value, volume and near pursuer's flux."""
    E, P = _family(name)
    vol, near_flux = JUDGE[name]
    cell = Cell3D(E, P)
    assert _rel(cell.measure, vol) <= (SMALL_MARGIN_RTOL if name.startswith("margin") else VOLUME_RTOL)
    if near_flux is not None:
        z = cell.flux()[-1]
        assert np.linalg.norm(z - near_flux) <= JUDGE_FLUX_RTOL * np.linalg.norm(near_flux)
    if name in JUDGE_FD:
        assert _rel(z @ _normal(E, P[-1]), JUDGE_FD[name][2]) <= NEAR_FLUX_RTOL


def test_judge_is_exact_enough_for_a_point_estimate():
    """The judge against scipy's exact Voronoi polyhedron (Sigma = 0: the integrand is r^3/3)."""
    from scipy.spatial import ConvexHull, HalfspaceIntersection

    _, mu, _, P = _base(3)
    D = P - mu
    hs = np.column_stack([D, -(np.sum(P**2, axis=1) - mu @ mu) / 2.0])
    exact = ConvexHull(HalfspaceIntersection(hs, mu).intersections).volume
    vol, _, _ = judge(Ellipsoid(mu, np.zeros((3, 3))), P, rtol=1e-4)
    assert _rel(vol, exact) <= 1e-4
