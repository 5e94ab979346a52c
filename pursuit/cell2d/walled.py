"""The cell in an arena as pieces: the pursuers' curves and straight wall segments, clipped exactly.

When the estimate lies strictly inside the arena the walls are owners of
the normal rays (:mod:`pursuit.cell2d.walls`): a pursuer's piece is its
curve ``q_i(T)`` over a parameter interval, a wall's piece the straight
segment between its end points.  When the estimate reaches through some
walls (the evader is known to be in ``E ∩ A``, and ``E`` may poke out), the
cell ``V_E ∩ A`` is computed as ``(V_E ∩ A') ∩ ∩_k H_k``: ``A'`` has the
walls ``k`` that ``E`` reaches moved out beyond ``E`` (:func:`relaxed_walls`;
same normals, so ``A'`` is bounded and contains ``E`` strictly), and the
boundary of ``V_E ∩ A'`` is clipped by each half-plane
``H_k = {q | g_k^T q <= h_k}`` in turn (:func:`clip`):

* the parts of the pieces outside ``H_k`` are dropped; each excursion
  outside, from an exit point to the next entry point along the boundary,
  is replaced by the chord between them on the line ``g_k^T q = h_k`` (owned by
  wall ``k``).  The closed curve so obtained has the winding number of the
  old one at every point inside ``H_k`` (the difference is a sum of loops
  lying outside ``H_k``) and 0 outside: its Green area is exactly the area
  of the clipped region, also when that is not connected;
* a line meets a pursuer's curve ``C_i`` (the boundary of a convex set,
  :mod:`pursuit.cell2d.search`) at most twice, so on a curve piece
  ``phi(T) = g_k^T q_i(T) - h_k`` has at most two roots: the roots at sign
  changes of samples, and, where the samples show none, a pair around the
  single interior maximum (or minimum) of ``phi``, found by bounded Brent
  minimisation; each root by Brent's method to round-off.  A segment is
  clipped in closed form.

Green's area is the quadrature over the curve pieces plus
``1/2 (q_a - mu) x (q_b - mu)`` per segment; ``int n ds`` over the segments
is ``-i (q_b - q_a)`` each (:func:`segment_terms`).  ``lo, hi`` of a piece
are the parameters of the part of the unclipped boundary it replaces, so
the pieces stay in order around the period.
"""

from __future__ import annotations

import itertools
import math
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from setmem import Ellipsoid

from ..errors import InvalidConfigurationError
from .ownership import Arcs, Brackets
from .polepieces import graded_cuts
from .quadrature import Nodes, Start, Subintervals, eval_nodes, refined
from .rays import Rays
from .walls import WalledRays, checked_walls, inside_margins, wall_strip_area, walled_rays

__all__ = [
    "ArenaCut",
    "Pieces",
    "clip",
    "estimate_meets",
    "pieces_of",
    "relaxed_walls",
    "sample_pieces",
    "segment_terms",
    "walled_boundary",
]

#: Samples of ``phi`` per curve piece when clipping (the roots are then refined exactly).
CLIP_SAMPLES = 24
#: A relaxed wall is moved this many sizes of E beyond E's support.
RELAX_SIZES = 1.0


class Pieces(NamedTuple):
    """Boundary pieces in order: parameters ``lo, hi`` (K,), internal owners (K,), end points
    ``qa, qb`` (K,) complex, and ``curve`` (K,) True for an owner's curve, False for a segment."""

    lo: np.ndarray
    hi: np.ndarray
    owner: np.ndarray
    qa: np.ndarray
    qb: np.ndarray
    curve: np.ndarray


def estimate_meets(G: np.ndarray, h: np.ndarray, mu: np.ndarray, shape: np.ndarray) -> bool:
    """Whether ``E(mu, shape) ∩ {G x <= h}`` is not empty.

    ``E = {mu + L u | |u| <= 1}``, ``L = shape^(1/2)`` (any rank): it meets the
    arena iff the polygon ``{u | G L u <= h - G mu}`` has a point of norm
    ``<= 1``.  Its least-norm point is the origin, the foot of the origin on
    an edge line, or a vertex: all candidates are checked (m^2, m small).
    """
    w, V = np.linalg.eigh(shape)
    L = V * np.sqrt(np.maximum(w, 0.0))
    M, b = G @ L, h - G @ mu
    tol = 1e-12 * (np.abs(b).max() + np.abs(M).max() + 1.0)
    cands = [np.zeros(2)]
    nrm2 = (M * M).sum(axis=1)
    for k in np.flatnonzero(nrm2 > 0.0):
        cands.append(M[k] * (b[k] / nrm2[k]))
    for i in range(M.shape[0]):
        for j in range(i + 1, M.shape[0]):
            A = M[[i, j]]
            if abs(np.linalg.det(A)) > 1e-14 * (nrm2[i] + nrm2[j]):
                cands.append(np.linalg.solve(A, b[[i, j]]))
    best = min((float(c @ c) for c in cands if (M @ c <= b + tol).all()), default=np.inf)
    return best <= 1.0 + 1e-12


def relaxed_walls(
    G: np.ndarray, h: np.ndarray, mu: np.ndarray, shape: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets ``h'`` (m,) of the relaxed arena ``A'`` and the walls ``k`` E reaches (``h'_k > h_k``).

    Raises :class:`InvalidConfigurationError` if ``E ∩ A`` is empty (the
    evader is in both: an inconsistent estimate).
    """
    margin = inside_margins(G, h, mu, shape)
    cut = np.flatnonzero(~(margin > 0.0))
    if cut.size == 0:
        return h, cut
    if not estimate_meets(G, h, mu, shape):
        raise InvalidConfigurationError(
            "the estimate and the arena do not meet: the evader, which is in both, cannot exist "
            "(an inconsistent estimate)"
        )
    size = float(np.sqrt(max(np.linalg.eigvalsh(shape)[-1], 0.0)))
    hr = h.copy()
    relax = max(size, float(np.abs(margin[cut]).max()))
    if relax == 0.0:  # a point estimate on a wall: a zero move would leave it on the relaxed wall (s_k = 0)
        relax = float((h - G @ mu).max())  # > 0: its distance to the farthest wall of the bounded arena
    hr[cut] = h[cut] - margin[cut] + RELAX_SIZES * relax
    return hr, cut


def pieces_of(wr: WalledRays, arcs: Arcs) -> Pieces:
    """The pieces of the arcs (internal owners): curves for pursuers, segments for walls."""
    K = arcs.lo.size  # both ends in one evaluation (elementwise: the same points)
    q = wr.points_c(np.concatenate([arcs.lo, arcs.hi]), np.concatenate([arcs.owner, arcs.owner]))
    qa, qb = q[:K], q[K:]
    return Pieces(arcs.lo, arcs.hi, arcs.owner, qa, qb, arcs.owner < wr.n_pursuers)


def _phi(wr: WalledRays, g: complex, h: float, owner: int, T: np.ndarray) -> np.ndarray:
    return (np.conj(g) * wr.points_c(T, np.full(T.size, owner))).real - h


def _curve_roots(wr: WalledRays, g: complex, h: float, lo: float, hi: float, owner: int) -> list[float]:
    """The (at most two) roots of ``phi`` on the curve piece ``[lo, hi]`` of ``owner`` (module doc)."""
    T = np.linspace(lo, hi, CLIP_SAMPLES + 1)
    f = _phi(wr, g, h, owner, T)

    def fun(t: float) -> float:
        return float(_phi(wr, g, h, owner, np.array([t]))[0])

    change = np.flatnonzero((f[:-1] > 0.0) != (f[1:] > 0.0))
    if change.size:
        return [brentq(fun, T[k], T[k + 1], xtol=1e-15, rtol=1e-15) for k in change.tolist()]
    # no sign change at the samples: two roots iff an interior extremum has the other sign (at most
    # one such pair); it lies next to a sample that is a local extremum of the samples
    sign = 1.0 if f[0] > 0.0 else -1.0
    sf = sign * f
    ext = [k for k in range(T.size) if sf[k] <= sf[max(k - 1, 0)] and sf[k] <= sf[min(k + 1, T.size - 1)]]
    for k in ext:
        a, b = T[max(k - 1, 0)], T[min(k + 1, T.size - 1)]
        res = minimize_scalar(
            lambda t: sign * fun(t), bounds=(a, b), method="bounded", options={"xatol": 1e-14}
        )
        tm = float(res.x)
        if sign * fun(tm) < 0.0:
            return [brentq(fun, a, tm, xtol=1e-15, rtol=1e-15), brentq(fun, tm, b, xtol=1e-15, rtol=1e-15)]
    return []


def _split(
    wr: WalledRays, pc: Pieces, g: complex, h: float
) -> list[tuple[float, float, int, complex, complex, bool]]:
    """Every piece split at its crossings of the line ``g^T q = h``: (lo, hi, owner, qa, qb, curve)."""
    out = []
    for lo, hi, o, qa, qb, cv in zip(*(x.tolist() for x in pc)):
        if cv:
            ts = _curve_roots(wr, g, h, lo, hi, o)
            qs = wr.points_c(np.array(ts), np.full(len(ts), o)).tolist() if ts else []
        else:
            fa, fb = (np.conj(g) * qa).real - h, (np.conj(g) * qb).real - h
            ts, qs = [], []
            if (fa > 0.0) != (fb > 0.0):
                s = fa / (fa - fb)
                ts, qs = [lo + s * (hi - lo)], [qa + s * (qb - qa)]
        cuts_t, cuts_q = [lo, *ts, hi], [qa, *qs, qb]
        for j in range(len(cuts_t) - 1):
            out.append((cuts_t[j], cuts_t[j + 1], o, cuts_q[j], cuts_q[j + 1], cv))
    return out


def clip(wr: WalledRays, pc: Pieces, g: complex, h: float, wall: int) -> Pieces:
    """The pieces of the boundary clipped by ``g^T q <= h``; chords owned by ``wall`` (module doc)."""
    sub = _split(wr, pc, g, h)
    if not sub:
        return pc
    mids = []
    for lo, hi, o, qa, qb, cv in sub:
        qm = wr.points_c(np.array([0.5 * (lo + hi)]), np.array([o]))[0] if cv else 0.5 * (qa + qb)
        mids.append((np.conj(g) * qm).real - h <= 0.0)
    if all(mids):
        return pc
    n = len(sub)
    start = next((j for j in range(n) if mids[j] and not mids[j - 1]), None)
    if start is None:  # every piece outside: the boundary has no point in the half-plane
        raise InvalidConfigurationError("the cell does not meet the arena")
    out: list[tuple[float, float, int, complex, complex, bool]] = []
    exit_pt: tuple[float, complex] | None = None
    for step in range(n):
        j = (start + step) % n
        lo, hi, o, qa, qb, cv = sub[j]
        if mids[j]:
            if exit_pt is not None:  # the chord back along the wall, from the exit to this entry
                out.append((exit_pt[0], lo, wall, exit_pt[1], qa, False))
                exit_pt = None
            out.append(sub[j])
        elif exit_pt is None:
            exit_pt = (lo, qa)
    if exit_pt is not None:
        out.append((exit_pt[0], sub[start][0], wall, exit_pt[1], sub[start][3], False))
    cols = list(zip(*out))
    return Pieces(
        np.array(cols[0]),
        np.array(cols[1]),
        np.array(cols[2], dtype=int),
        np.array(cols[3], dtype=complex),
        np.array(cols[4], dtype=complex),
        np.array(cols[5], dtype=bool),
    )


def segment_terms(pc: Pieces, mu: complex) -> tuple[float, complex]:
    """Green's ``1/2 sum (q_a - mu) x (q_b - mu)`` and ``int n ds = sum -i (q_b - q_a)`` over the segments."""
    s = ~pc.curve
    qa, qb = pc.qa[s] - mu, pc.qb[s] - mu
    return 0.5 * float((np.conj(qa) * qb).imag.sum()), complex((-1j * (qb - qa)).sum())


def walled_boundary(samples: list[tuple[int, np.ndarray]]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The closed polygon of the sampled pieces: vertices (M, 2) without each piece's end, owners (M,)
    of the segment starting at each vertex, and the elements ``(i, i + 1)`` cyclically (M, 2)."""
    V = np.concatenate([q[:-1] for _, q in samples])
    owner = np.concatenate([np.full(q.shape[0] - 1, o) for o, q in samples])
    idx = np.arange(owner.size)
    return V, owner, np.column_stack([idx, np.roll(idx, -1)])


def sample_pieces(wr: WalledRays, pc: Pieces, n: int, period: float) -> list[tuple[int, np.ndarray]]:
    """Per piece its internal owner and ``m >= 2`` points from start to end (M, 2), about ``n`` in all."""
    out = []
    for lo, hi, o, qa, qb, cv in zip(*(x.tolist() for x in pc)):
        m = max(int(n * (hi - lo) / period) + 2, 2)
        if cv:
            q = wr.points_c(np.linspace(lo, hi, m), np.full(m, o))
            q[0], q[-1] = qa, qb
        else:
            q = qa + np.linspace(0.0, 1.0, m) * (qb - qa)
        out.append((int(o), np.column_stack([q.real, q.imag])))
    return out


def graded_subintervals(
    arcs: Arcs, pole_T: np.ndarray, pole_owner: np.ndarray, period: float, subintervals: int
) -> Subintervals:
    """Sub-intervals of at most ``period / subintervals`` of the pieces, graded towards a near pole.

    A piece whose start (end) is closer than its width to a pole of its
    owner's ray length (``pole_T``, ``pole_owner``) is cut at distances
    ``gap 2^k`` from it (:func:`~pursuit.cell2d.polepieces.graded_cuts`).
    """
    hmax = period / subintervals
    lo_l: list[float] = []
    w_l: list[float] = []
    own_l: list[int] = []
    poles_of: dict[int, list[float]] = {}  # plain Python: a few poles per owner (numpy's mod, min, ceil)
    for t, o in zip(pole_T.tolist(), pole_owner.tolist()):
        poles_of.setdefault(o, []).append(t)
    for start, stop, o in zip(arcs.lo.tolist(), arcs.hi.tolist(), arcs.owner.tolist()):
        mine = poles_of.get(o, [])
        width = stop - start
        after = _least([(t - stop) % period for t in mine])
        before = _least([(start - t) % period for t in mine])
        near = [g if g < width else np.inf for g in (before, after)]
        cuts = graded_cuts(start, stop, *near)
        for a, b in itertools.pairwise(cuts):
            m = max(math.ceil((b - a) / hmax), 1)
            lo_l += [a + j * (b - a) / m for j in range(m)]
            w_l += [(b - a) / m] * m
            own_l += [o] * m
    n = len(lo_l)
    return Subintervals(np.array(lo_l), np.array(w_l), np.array(own_l, dtype=int), np.zeros(n, dtype=bool))


def _least(x: list[float]) -> float:
    """``min(x)``, ``inf`` if empty and NaN if any is (as ``numpy.min(x, initial=inf)``).

    ``x`` are remainders ``mod period``: finite or NaN, so their sum is NaN iff one is.
    """
    if not x:
        return math.inf
    return math.nan if math.isnan(sum(x)) else min(x)


class ArenaCut:
    """The arena of a 2-D cell: the walled rays of the relaxed arena ``A'`` and the walls E reaches.

    Build with :meth:`of`; :meth:`pieces` gives the cell's pieces, clipped (cached).
    """

    def __init__(self, rays: WalledRays, G: np.ndarray, h: np.ndarray, cut: np.ndarray) -> None:
        self.rays = rays
        self.walls = (G, h)
        self.cut = cut
        self._pieces: Pieces | None = None

    @classmethod
    def of(cls, rays: Rays, walls: object, estimate: Ellipsoid) -> ArenaCut:
        """Check ``walls = (G, h)``, relax the walls E reaches (:func:`relaxed_walls`)."""
        G, h = checked_walls(walls)
        hr, cut = relaxed_walls(G, h, estimate.center, estimate.shape)
        G.flags.writeable = h.flags.writeable = False
        return cls(walled_rays(rays, G, hr), G, h, cut)

    def owns(self, arcs: Arcs | Brackets) -> bool:
        """Whether a wall owns a piece: E reaches through one, or a wall is among the owners of ``arcs``
        (or of the complete search's brackets, which show every owner)."""
        N = self.rays.n_pursuers
        if self.cut.size:
            return True
        if isinstance(arcs, Arcs):
            return bool((arcs.owner >= N).any())
        return bool(arcs.owner0 >= N or (arcs.oa >= N).any() or (arcs.ob >= N).any())

    def quadrature(
        self, rays: Rays, pc: Pieces, gauss: int, subintervals: int
    ) -> tuple[Nodes, float, complex]:
        """Nodes on the pursuers' curve pieces, and the segments' exact terms (:func:`segment_terms`).

        In an arena a pursuer's ray length stays below the walls' on its
        pieces, so its pole (``D_i = 0``) is never at a piece's end, but it
        may be near: a piece ending within its width of its owner's pole is
        cut geometrically towards it (:func:`graded_subintervals`), which
        keeps the Gauss rule's rate (Green's integrand ``~ r^2`` has the pole).
        """
        c = pc.curve
        arcs = Arcs(pc.lo[c], pc.hi[c], pc.owner[c])
        Tv, ov = self.rays.validity
        mine = ov < self.rays.n_pursuers
        sub = graded_subintervals(arcs, Tv[mine], ov[mine], rays.boundary.period, subintervals)
        nodes = eval_nodes(rays, sub, gauss)
        start = Start(nodes, nodes.W.size, sub, arcs, np.zeros(arcs.lo.size, dtype=bool))
        return (refined(rays, start, gauss), *segment_terms(pc, rays.boundary.mu))

    def strip_area(self, arcs: Arcs, gauss: int, subintervals: int) -> float:
        """The wall arcs' normal-ray strips (:func:`~pursuit.cell2d.walls.wall_strip_area`).

        Raises ``NotImplementedError`` when E reaches through a wall: the cell
        is then not a union of normal rays of E.
        """
        if self.cut.size:
            raise NotImplementedError(
                "the estimate reaches through a wall: the cell is not a union of normal rays of E "
                "(use measure, Green's theorem on the clipped boundary)"
            )
        return wall_strip_area(self.rays, arcs, gauss, subintervals)

    def pieces(self, arcs: Arcs) -> Pieces:
        """The pieces of the relaxed cell's ``arcs`` (internal owners), clipped by every wall E reaches."""
        if self._pieces is None:
            pc = pieces_of(self.rays, arcs)
            G, h = self.walls
            for k in self.cut.tolist():
                pc = clip(self.rays, pc, complex(G[k, 0], G[k, 1]), float(h[k]), self.rays.n_pursuers + k)
            self._pieces = pc
        return self._pieces
