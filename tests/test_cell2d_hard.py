"""Hard 2-D cells: pursuers very close to the estimate, thin estimates (issue 8, items 8 and 9).

The judge is a dense adaptive polygon of the exact cell that shares no
method with :mod:`pursuit.cell2d`: the boundary of E is sampled by its own
parameters (eccentric anomaly and normal angle of the semi-axes it was
built from; for a segment, positions on the flat sides and cap angles, plus
a geometric cluster around the near pursuer's foot point), every ray's
length is ``min_i r_i`` in closed form (no ownership, no breakpoints), and
the polygon is refined wherever the curve leaves its chord.  Fluxes are
central finite differences of the judge's area with the judge's samples
frozen, with steps ``FD_STEP_OF_DELTA * delta`` (well below the pursuer's
distance ``delta`` to E).

The judge computes in 80-bit extended precision (``LD``): near a thin end
a near pursuer's ray denominators ``D = (p - a)^T n`` cancel to ~1e-13 of
the coordinates, so float64 rays are noisy at 1e-4 there, and area
differences over steps of 1e-11 need more than 16 digits.  It judges the
estimate the code is given, the float shape: its eigen-decomposition is
computed at 50 digits (:meth:`Judge.of`), since below axis ratio ~1e-7 the
float shape fixes the minor axis only to ~1e-8, as much as ``delta``.
"""

from __future__ import annotations

import math

import mpmath as mp
import numpy as np
import pytest

from pursuit import SafeReachableSet
from pursuit.cell2d import Cell2D
from setmem import Ellipsoid, rank_tolerance

#: The judge's arithmetic (80-bit extended on x86-64; see the module doc).
LD = np.longdouble

#: Initial samples of the judge per parametrisation (normal angle, eccentric anomaly).
JUDGE_SAMPLES = 2**13
#: The judge halves a polygon edge while the triangle it cuts off exceeds this fraction of the area
#: (its polygon is then within ~1e-9 of the area, and smooth enough for differences) ...
JUDGE_RTOL = 1e-15
#: ... or, for the default run's area checks, this (within ~1e-8).
JUDGE_QUICK_RTOL = 1e-13
JUDGE_ROUNDS = 40
#: Finite-difference step relative to the near pursuer's distance to E (and at most FD_STEP_MAX).
FD_STEP_OF_DELTA = 1e-3
FD_STEP_MAX = 1e-5
#: The issue's acceptance levels: relative area error, flux error relative to max |flux|.
AREA_RTOL = 1e-6
FLUX_RTOL = 1e-5


# ---------------------------------------------------------------------------
# the judge


class Judge:
    """Dense adaptive polygon of ``{q | dist(q, E) <= min_i |q - p_i|}``.

    Boundary samples are pairs ``(a, n)`` (a point of E and its outward
    unit normal) indexed by a monotone parameter ``u`` of the judge's own:
    for a full-rank ``Sigma`` the eccentric anomaly, for a segment a
    piecewise coordinate (cap, flat side, cap, flat side, each of length 1).
    """

    def __init__(
        self, mu: np.ndarray, alpha: float, beta: float, theta: float, samples: int = JUDGE_SAMPLES
    ) -> None:
        self.mu = np.asarray(mu, dtype=float)
        self.alpha, self.beta, self.theta = float(alpha), float(beta), float(theta)
        self.shape = None  # the float shape the code gets, if the judge was built from it (:meth:`of`)
        # 80-bit arithmetic: near a thin end the ray denominators D cancel to ~1e-13 (module doc)
        c, s = np.cos(LD(theta)), np.sin(LD(theta))
        self.V = np.array([[c, -s], [s, c]])  # columns: major, minor axis
        self._mu, self._al, self._be = self.mu.astype(LD), LD(alpha), LD(beta)
        self.segment = self.beta == 0.0
        phi = 2 * np.pi * np.arange(samples, dtype=LD) / samples
        if self.segment:
            u_phi = self._u_of_normal_angle(phi)
            u_flat = np.concatenate([1 + np.arange(samples) / samples, 3 + np.arange(samples) / samples])
            self.u = np.unique(np.concatenate([u_phi, u_flat.astype(LD), np.arange(4, dtype=LD)]))
        else:
            t_phi = np.mod(np.arctan2(self._be * np.sin(phi), self._al * np.cos(phi)), 2 * np.pi)
            self.u = np.unique(np.concatenate([phi, t_phi]))  # phi doubles as a uniform anomaly grid

    @classmethod
    def of(cls, mu: np.ndarray, shape: np.ndarray, samples: int = JUDGE_SAMPLES) -> Judge:
        """The judge of ``E(mu, shape)`` exactly as given in floating point.

        The float matrix's eigen-decomposition is computed at 50 digits (closed
        form), and an eigenvalue ``<= setmem.rank_tolerance`` is zero (setmem's
        documented round-off zero, so that a segment is judged as a segment):
        below axis ratio ~1e-7 the float shape fixes the minor semi-axis only to
        ~1e-8, as much as the near pursuer's distance.
        """
        E = Ellipsoid(mu, shape)
        sxx, sxy, syy = (mp.mpf(float(x)) for x in (E.shape[0, 0], E.shape[0, 1], E.shape[1, 1]))
        with mp.workdps(50):
            mid, rad = (sxx + syy) / 2, mp.sqrt(((sxx - syy) / 2) ** 2 + sxy**2)
            wmax, wmin = mid + rad, mid - rad
            theta = mp.atan2(2 * sxy, sxx - syy) / 2
            beta = 0.0 if wmin <= rank_tolerance(float(wmax), 2) else mp.sqrt(wmin)
            J = cls(E.center, float(mp.sqrt(wmax)), float(beta), float(theta), samples)
            # the axes to 80 bits (the float values above only label the judge)
            J._al, J._be = LD(str(mp.sqrt(wmax))), LD(str(beta))
            c, s = LD(str(mp.cos(theta))), LD(str(mp.sin(theta)))
        J.V = np.array([[c, -s], [s, c]])
        J.shape = E.shape
        return J

    def ellipsoid(self) -> Ellipsoid:
        """The estimate as the code gets it: the shape of :meth:`of`, else ``V diag(alpha^2, beta^2) V^T``.

        (Without :meth:`of` the float shape's minor axis may differ from ``beta``.)
        """
        if self.shape is not None:
            return Ellipsoid(self.mu, self.shape)
        return Ellipsoid(self.mu, float_shape(self.alpha, self.beta, self.theta))

    @property
    def period(self) -> float:
        return 4.0 if self.segment else 2 * np.pi

    def _u_of_normal_angle(self, phi: np.ndarray) -> np.ndarray:
        """Segment coordinate of the normal angle ``phi`` (eigenframe): caps only (flat sides are points)."""
        # cap at +alpha: normals with cos(phi) > 0, from -pi/2 to pi/2 -> u in (0, 1)
        # cap at -alpha: normals with cos(phi) < 0, from pi/2 to 3pi/2 -> u in (2, 3)
        x = np.mod(phi + np.pi / 2, 2 * np.pi)  # 0 at normal -e2
        return np.where(x < np.pi, x / np.pi, 2 + (x - np.pi) / np.pi)

    def frames(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Points ``a`` (m, 2) of E and outward unit normals ``n`` (m, 2) at the judge's parameters."""
        al, be = self._al, self._be
        u = np.asarray(u, dtype=LD)
        if not self.segment:
            ae = np.column_stack([al * np.cos(u), be * np.sin(u)])
            ne = np.column_stack([be * np.cos(u), al * np.sin(u)])
        else:
            u = np.mod(u, 4.0)
            seg, x = np.floor(u), u - np.floor(u)
            ang = np.where(seg == 0, -np.pi / 2 + np.pi * x, np.pi / 2 + np.pi * x)
            ne = np.column_stack([np.cos(ang), np.sin(ang)])
            ax = np.where(seg == 0, al, -al)
            ax = np.where(seg == 1, al * (1 - 2 * x), ax)
            ax = np.where(seg == 3, -al * (1 - 2 * x), ax)
            ne[seg == 1] = [0.0, 1.0]
            ne[seg == 3] = [0.0, -1.0]
            ae = np.column_stack([ax, np.zeros_like(ax)])
        ne /= np.sqrt((ne * ne).sum(axis=1, keepdims=True))
        return self._mu + ae @ self.V.T, ne @ self.V.T

    def points(self, u: np.ndarray, P: np.ndarray) -> np.ndarray:
        """Cell boundary points ``a + min_i r_i n`` (m, 2); NaN where no pursuer bounds the ray."""
        a, n = self.frames(u)
        r = _ray_lengths(a, n, P).min(axis=1)
        r[~np.isfinite(r)] = np.nan
        return a + r[:, None] * n

    def cluster(self, u0: float, width: float = 1.0, count: int = 400) -> None:
        """Add samples at geometric distances ``width * 10^-(0..13)`` on both sides of ``u0``."""
        x = width * np.logspace(-13, 0, count).astype(LD)
        self.u = np.unique(np.mod(np.concatenate([self.u, u0 + x, u0 - x, [u0]]), self.period))

    def refine(self, *configs: np.ndarray, rtol: float = JUDGE_RTOL) -> np.ndarray:
        """The judge's parameters, refined for every pursuer configuration given (returned and kept).

        An edge is halved while, for some configuration, the triangle
        between its chord and the curve point at its parameter midpoint
        exceeds ``rtol`` times the area (only the halves of halved
        edges are tested again).  Refining for the finite-difference
        neighbours too keeps every moved corner resolved.
        """
        u = self.u
        lo, hi = u, np.append(u[1:], u[0] + self.period)
        Qs = [self.points(u, P) for P in configs]
        tol = [rtol * abs(shoelace(Q)) for Q in Qs]
        ends = [(Q, np.roll(Q, -1, axis=0)) for Q in Qs]
        new = [u]
        for _ in range(JUDGE_ROUNDS):
            mid = 0.5 * (lo + hi)
            Qm = [self.points(mid, P) for P in configs]
            bad = np.zeros(mid.size, dtype=bool)
            for (Qlo, Qhi), Qc, t in zip(ends, Qm, tol):
                e1, e2 = Qc - Qlo, Qhi - Qlo
                bad |= 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]) > t
            if not bad.any():
                break
            new.append(mid[bad])
            lo, hi = np.concatenate([lo[bad], mid[bad]]), np.concatenate([mid[bad], hi[bad]])
            ends = [
                (np.concatenate([Qlo[bad], Qc[bad]]), np.concatenate([Qc[bad], Qhi[bad]]))
                for (Qlo, Qhi), Qc in zip(ends, Qm)
            ]
        self.u = np.unique(np.mod(np.concatenate(new), self.period))
        return self.u

    def area(self, P: np.ndarray) -> float:
        """Shoelace area of the polygon at the current parameters (inf if unbounded)."""
        Q = self.points(self.u, P)
        if np.isnan(Q).any():
            return math.inf
        return abs(shoelace(Q))

    @staticmethod
    def fd_configs(P: np.ndarray, i: int, h: float) -> list[np.ndarray]:
        """``P`` with pursuer ``i`` moved by ``+-h`` along x and y (order: +x, -x, +y, -y)."""
        out = []
        for k in range(2):
            for sgn in (1.0, -1.0):
                Q = P.copy()
                Q[i, k] += sgn * h
                out.append(Q)
        return out

    def flux(self, P: np.ndarray, i: int, h: float) -> np.ndarray:
        """Central differences of :meth:`area` in pursuer ``i`` with step ``h``, samples frozen.

        Call :meth:`refine` with ``P`` and :meth:`fd_configs` first.
        """
        a, n = self.frames(self.u)
        others = np.delete(P, i, axis=0)
        r_other = _ray_lengths(a, n, others).min(axis=1) if others.size else np.full(a.shape[0], np.inf)
        A = []
        for Q in self.fd_configs(P, i, h):
            r = np.minimum(r_other, _ray_lengths(a, n, Q[i : i + 1])[:, 0])
            A.append(abs(shoelace_ld(a + r[:, None] * n)))
        return np.array([A[0] - A[1], A[2] - A[3]], dtype=float) / (2 * h)


def _ray_lengths(a: np.ndarray, n: np.ndarray, P: np.ndarray) -> np.ndarray:
    """``r_i = |p_i - a|^2 / (2 (p_i - a)^T n)`` (m, N); ``inf`` where the denominator is not positive."""
    d = np.asarray(P, dtype=LD)[None, :, :] - a[:, None, :]
    D = np.einsum("mik,mk->mi", d, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(D > 0, (d * d).sum(-1) / (2 * D), LD("inf"))


def float_shape(alpha: float, beta: float, theta: float) -> np.ndarray:
    """``V diag(alpha^2, beta^2) V^T`` in floating point (the estimate's shape as a user would build it)."""
    c, s = math.cos(theta), math.sin(theta)
    V = np.array([[c, -s], [s, c]])
    return V @ np.diag([alpha**2, beta**2]) @ V.T


def shoelace(V: np.ndarray) -> float:
    return float(shoelace_ld(V))


def shoelace_ld(V: np.ndarray) -> np.longdouble:
    """Signed polygon area in the judge's arithmetic (differences of it are the flux judge)."""
    x, y = V[:, 0], V[:, 1]
    return 0.5 * (np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def judge_owners(J: Judge, P: np.ndarray) -> np.ndarray:
    """Pursuers attaining ``min_i r_i`` on some ray of the judge's refined samples."""
    a, n = J.frames(J.u)
    return np.unique(np.argmin(_ray_lengths(a, n, P), axis=1))


# ---------------------------------------------------------------------------
# seeded families


def hard_config(
    rng: np.random.Generator, ratio: float, delta: float, n: int, where: str
) -> tuple[Judge, np.ndarray]:
    """An estimate of axis ratio ``ratio`` and ``n`` pursuers: ``n - 1`` on a ring, pursuer 0 at ``delta``.

    Pursuer 0 is at distance ``delta`` from E, in front of a flat side
    (``where="flat"``), an end of the major axis (``"end"``) or anywhere
    (``"any"``).  Retried until the judge finds the cell bounded.
    """
    while True:
        alpha = rng.uniform(0.5, 1.5)
        mu = rng.uniform(-1, 1, 2)
        J = Judge.of(mu, float_shape(alpha, ratio * alpha, rng.uniform(0, np.pi)))
        ang = (
            rng.uniform(0, 2 * np.pi) + 2 * np.pi * np.arange(n - 1) / (n - 1) + rng.uniform(-0.3, 0.3, n - 1)
        )
        ring = J.mu + alpha * rng.uniform(2.0, 4.0, (n - 1, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])
        side = rng.integers(2)
        if J.segment:
            u0 = {"flat": 1 + 2 * side + rng.uniform(0.1, 0.9), "end": 2 * side + rng.uniform(0.2, 0.8)}.get(
                where, rng.uniform(0, 4)
            )
        elif where == "flat":
            u0 = np.pi * side + rng.uniform(0.3, np.pi - 0.3)
        elif where == "end":
            phi = np.pi * side + rng.uniform(-0.6, 0.6)  # normal angle near the major axis
            u0 = math.atan2(J.beta * math.sin(phi), J.alpha * math.cos(phi))
        else:
            u0 = rng.uniform(0, 2 * np.pi)
        a, nrm = J.frames(np.array([u0]))
        P = np.vstack([(a + delta * nrm).astype(float), ring])
        J.cluster(u0)
        if math.isfinite(J.area(P)):
            return J, P


def judge_errors(J: Judge, P: np.ndarray, flux: bool) -> tuple[float, float, Cell2D]:
    """Relative area error and (if ``flux``) near-pursuer flux error of the default cell against the judge."""
    cell = SafeReachableSet(J.ellipsoid(), P).cell
    assert cell.bounded
    h = min(FD_STEP_OF_DELTA * float(np.min(np.linalg.norm(P[:1] - P[1:], axis=1))), FD_STEP_MAX)
    h = min(h, FD_STEP_OF_DELTA * J.delta) if hasattr(J, "delta") else h
    J.refine(P, *(J.fd_configs(P, 0, h) if flux else []), rtol=JUDGE_RTOL if flux else JUDGE_QUICK_RTOL)
    ref = J.area(P)
    area_err = abs(cell.measure - ref) / ref
    if not flux:
        return area_err, 0.0, cell
    g = J.flux(P, 0, h)
    return area_err, float(np.abs(cell.flux()[0] - g).max() / np.abs(g).max()), cell


# ---------------------------------------------------------------------------
# the default run: one regression per family


@pytest.mark.parametrize(
    "seed, ratio, delta, where",
    [(2, 1.0, 1e-8, "any"), (3, 1e-3, 1e-6, "flat"), (4, 1e-7, 1e-6, "any")],
)
def test_near_pursuer_owns_its_piece(seed, ratio, delta, where):
    # issue 8, item 8: the piece (width ~ sqrt(delta)) hides between two scan points
    rng = np.random.default_rng(seed)
    J, P = hard_config(rng, ratio, delta, 5, where)
    J.delta = delta
    area_err, _, cell = judge_errors(J, P, flux=False)
    assert 0 in cell.owners_present.tolist()
    assert area_err <= AREA_RTOL
    assert set(cell.owners_present.tolist()) == set(judge_owners(J, P).tolist())


def test_near_pursuer_flux_matches_finite_differences():
    # the near pursuer's flux is the largest (it was 0 when its piece was missed)
    rng = np.random.default_rng(1)
    J, P = hard_config(rng, 1e-3, 1e-4, 5, "any")
    J.delta = 1e-4
    area_err, flux_err, cell = judge_errors(J, P, flux=True)
    F = cell.flux()
    assert np.argmax(np.linalg.norm(F, axis=1)) == 0
    assert area_err <= AREA_RTOL
    assert flux_err <= FLUX_RTOL


@pytest.mark.slow
@pytest.mark.parametrize(
    "delta, ratio, where",
    [(1e-6, 1.0, "any"), (1e-6, 1e-3, "end"), (1e-8, 1.0, "any"), (1e-8, 1e-3, "any"), (1e-8, 1e-8, "flat")],
)
def test_near_pursuer_flux_at_tiny_distances(delta, ratio, where):
    # issue 8's done criterion for the flux: the judge's area differences are in 80-bit arithmetic,
    # so steps of 1e-3 delta (down to 1e-11) still resolve the flux to ~1e-6
    rng = np.random.default_rng([int(-math.log10(delta)), int(-math.log10(ratio)), len(where)])
    J, P = hard_config(rng, ratio, delta, 5, where)
    J.delta = delta
    area_err, flux_err, _ = judge_errors(J, P, flux=True)
    assert area_err <= AREA_RTOL
    assert flux_err <= FLUX_RTOL


# the near pursuer's flux integrand (~1/D) is unresolved in float T there: the flux check warns
@pytest.mark.filterwarnings("ignore::pursuit.errors.QuadratureWarning")
def test_piece_ending_next_to_a_pole_of_its_ray_length():
    # issue 8, the last family: the near pursuer's piece at a thin end stops ~5e-12 (in T, whose ulp
    # is 4e-16) before the pole of its ray length, where Green's r' term lost 1e-6 of the area
    rng = np.random.default_rng([8, 7, 3])
    J, P = hard_config(rng, 1e-7, 1e-8, int(rng.integers(4, 9)), "end")
    J.delta = 1e-8
    area_err, _, cell = judge_errors(J, P, flux=False)
    assert cell._green_fix != 0.0  # the pole-piece path is taken
    assert area_err <= 1e-8
    assert abs(cell.measure - cell.area_by_rays) <= 1e-8 * cell.measure


@pytest.mark.parametrize("ratio", [1e-3, 1e-7])
def test_flat_side_pursuer_of_thin_estimate_is_kept(ratio):
    # issue 8, item 9: a pursuer 0.2 off the flat side of a thin estimate was dropped
    rng = np.random.default_rng(5)
    J, P = hard_config(rng, ratio, 0.2, 5, "flat")
    area_err, _, cell = judge_errors(J, P, flux=False)
    assert 0 in cell.owners_present.tolist()
    assert area_err <= AREA_RTOL


def test_thin_ellipse_and_segment_paths_agree():
    # at ratio 1e-8 the rank-1 path takes over: no jump between 1e-7 and 1e-9
    rng = np.random.default_rng(6)
    J, P = hard_config(rng, 1e-7, 1e-4, 6, "flat")
    theta = math.atan2(J.V[1, 0], J.V[0, 0])
    areas = [
        SafeReachableSet(Judge(J.mu, J.alpha, r * J.alpha, theta).ellipsoid(), P).area for r in (1e-7, 1e-9)
    ]
    assert abs(areas[0] - areas[1]) <= AREA_RTOL * areas[1]


def test_closest_parameters_are_the_kappa_maxima():
    # unimodality: kappa_i is largest (2 / delta_i) at the closest point's parameter
    rng = np.random.default_rng(7)
    for ratio in (1.0, 1e-3, 1e-7, 0.0):
        J, P = hard_config(rng, ratio, 1e-3, 6, "any")
        E = J.ellipsoid()
        rays = Cell2D(E, P)._rays
        dP = rays.pursuers - rays.boundary.mu
        T = rays.boundary.closest_parameters(dP)
        K = rays.kappa(T)
        np.testing.assert_allclose(np.diag(K), 2.0 / E.distance(P), rtol=1e-6)


# ---------------------------------------------------------------------------
# the sweep (pytest -m slow)


#: Families still above AREA_RTOL (or with a missed owner) against the judge: open in issue 8.
#: Strict, so a fix shows up as an unexpected pass.  (The 14 fixed were the judge's float
#: arithmetic, the closed-form minor axis, cancelling ray denominators near thin ends, breakpoints
#: stopped at the scan's scale and Green's r' term next to a pole; see pursuit.cell2d.gaps,
#: converged_step and pursuit.cell2d.polepieces.)
OPEN_FAMILIES: set[tuple[float, float, str]] = set()
SWEEP = [
    pytest.param(
        delta, ratio, where,
        marks=[pytest.mark.xfail(strict=True, reason="open in issue 8")]
        if (delta, ratio, where) in OPEN_FAMILIES else [],
    )
    for delta in (1e-2, 1e-4, 1e-6, 1e-8)
    for ratio in (1.0, 1e-1, 1e-3, 1e-5, 1e-7, 1e-8, 1e-9)
    for where in ("any", "flat", "end")
]  # fmt: skip


@pytest.mark.slow
@pytest.mark.parametrize(("delta", "ratio", "where"), SWEEP)
def test_hard_families_sweep(where, ratio, delta):
    rng = np.random.default_rng([int(-math.log10(delta)), int(-math.log10(ratio)), len(where)])
    for _ in range(3):
        J, P = hard_config(rng, ratio, delta, int(rng.integers(4, 9)), where)
        J.delta = delta
        area_err, _, cell = judge_errors(J, P, flux=False)
        assert set(cell.owners_present.tolist()) == set(judge_owners(J, P).tolist())
        assert area_err <= AREA_RTOL
