"""The pieces of the policies that know the arena: clipped Voronoi facets and wall half-planes.

* :func:`clipped_voronoi_facets`: the ordinary Voronoi cell of ``mu``
  intersected with the arena, ``{x | |x - mu| <= |x - p_i|} ∩ {G x <= h}``,
  always bounded; for every pursuer the length (2-D) or area (3-D) and the
  centroid of the facet it shares with that polytope (walls own the rest).
* :func:`reachable_set`: ``V_E ∩ arena``, with the walls the estimate
  reaches moved out beyond it (:func:`cell_arena`: a guaranteed superset).
* :func:`wall_halfplanes`: per-pursuer velocity constraints
  ``G u_i <= (h - G p_i)/dt`` for the per-pursuer SOCP steps, stacked with a
  policy's own half-planes.
* :func:`pursuers_inside`: which pursuers are inside the estimate (the
  last answer reused when asked again, as the loop does after a policy).
* :func:`proves_unbounded`: a cheap sufficient test that ``V_E`` in the
  plane is unbounded, so that the loop need not build a cell only to learn
  that its measure is infinite.
"""

from __future__ import annotations

import itertools
import math
import threading
from typing import Any

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import HalfspaceIntersection, QhullError

from setmem import Ellipsoid

from ._pursuers import COINCIDENT_RTOL
from ._trusted import trusted_reachable_set
from .arena import Arena
from .flux_step import broadcast_halfplanes
from .reachable import SafeReachableSet
from .voronoi import AT_MU_RTOL, _fill_facets, voronoi_facets

__all__ = [
    "UNBOUNDED_RTOL",
    "WALL_MARGIN",
    "cell_arena",
    "clipped_voronoi_facets",
    "proves_unbounded",
    "pursuers_inside",
    "reachable_set",
    "wall_halfplanes",
]

#: A wall the estimate reaches is moved this far (times its largest semi-axis + 1) beyond it.
WALL_MARGIN = 1e-3
#: :func:`proves_unbounded` needs its direction clear of every pursuer by this times the configuration's size.
UNBOUNDED_RTOL = 1e-9


def _interior_point(A: np.ndarray, b: np.ndarray) -> np.ndarray | None:
    """The centre of the largest ball in ``{A x <= b}`` (one LP), None when it has no interior."""
    norms = np.linalg.norm(A, axis=1)
    c = np.zeros(A.shape[1] + 1)
    c[-1] = -1.0
    res = linprog(c, A_ub=np.column_stack([A, norms]), b_ub=b, bounds=[(None, None)] * (A.shape[1] + 1))
    if res.status != 0 or res.x[-1] <= 1e-12 * (1.0 + float(np.abs(res.x[:-1]).max())):
        return None
    return np.asarray(res.x[:-1])


def clipped_voronoi_facets(mu: Any, P: Any, arena: Any) -> tuple[bool, np.ndarray, np.ndarray]:
    """Shared facets of the Voronoi cell of ``mu`` clipped to ``arena`` (as :func:`voronoi_facets`).

    Parameters
    ----------
    mu : array_like, shape (d,)
    P : array_like, shape (N, d)
    arena : pursuit.arena.Arena
        Of dimension d.

    Returns
    -------
    nonempty : bool
        False when the cell misses the arena (``mu`` far outside it): no facets.
    measure : ndarray, shape (N,)
        Length (2-D) or area (3-D) of the facet shared with each pursuer.
    centroid : ndarray, shape (N, d)
        Its centroid (``mu`` where there is none).

    Notes
    -----
    When the unclipped cell is bounded and every one of its vertices is in
    the arena, the clipped cell is the same polytope and the result is that
    of :func:`voronoi_facets`, bit for bit.
    """
    mu, P = np.asarray(mu, dtype=float), np.asarray(P, dtype=float)
    N, _ = P.shape
    bounded, measure, centroid = voronoi_facets(mu, P)
    A = P - mu
    b = 0.5 * (np.sum(P * P, axis=1) - mu @ mu)
    keep = np.sqrt((A * A).sum(axis=1)) > AT_MU_RTOL * (1.0 + float(np.abs(P).max()))
    if bounded:
        V = HalfspaceIntersection(np.column_stack([A[keep], -b[keep]]), mu).intersections
        if np.all(arena.contains(V)):
            return True, measure, centroid
    measure, centroid = np.zeros(N), np.tile(mu, (N, 1))
    rows, offs = np.vstack([A[keep], arena.normals]), np.concatenate([b[keep], arena.offsets])
    inner = mu if np.all(rows @ mu < offs - 1e-9 * (1.0 + np.abs(offs))) else _interior_point(rows, offs)
    if inner is None:
        return False, measure, centroid
    try:
        V = HalfspaceIntersection(np.column_stack([rows, -offs]), inner).intersections
    except QhullError:
        return False, measure, centroid
    _fill_facets(V, A, b, np.flatnonzero(keep), measure, centroid)  # the walls' facets are not asked for
    return True, measure, centroid


def wall_halfplanes(
    arena: Any, P: np.ndarray, dt: float, extra: tuple[Any, Any] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Per-pursuer constraints ``G_i u_i <= h_i``, (N, m, d) and (N, m): the walls over ``dt``, ``extra``."""
    N, d = P.shape
    G = np.broadcast_to(arena.normals, (N, *arena.normals.shape))
    h = np.array([arena.velocity_constraints(p, dt)[1] for p in P])
    if extra is None:
        return np.array(G), h
    G2, h2 = broadcast_halfplanes(extra, N, d)
    return np.concatenate([G, G2], axis=1), np.concatenate([h, h2], axis=1)


def cell_arena(arena: Arena, estimate: Ellipsoid) -> Arena:
    """The arena with every wall that ``estimate`` reaches moved out just beyond it.

    The cell computation needs ``E`` strictly inside the walls, but an
    evader near a wall has an estimate that pokes out of the arena.  Wall
    ``k`` is then moved to ``h_k' = s_k + WALL_MARGIN * (a + 1)`` with
    ``s_k = g_k^T mu + sqrt(g_k^T Sigma g_k)`` the estimate's support and
    ``a`` its largest semi-axis; the others stay.  The region only grows,
    so ``V_E ∩ A ⊆ V_E ∩ A'``: the cell stays a guaranteed (conservative)
    one, and ``A'`` depends on ``E`` only, so it is fixed between two
    measurements (Theorem 1 holds for it).  Returns ``arena`` itself when
    no wall is reached (the usual case: the result is then exactly the
    arena's cell).
    """
    G, h = arena.normals, arena.offsets
    shape = np.asarray(estimate.shape)
    support = G @ estimate.center + np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", G, shape, G), 0.0))
    semi = float(np.sqrt(max(estimate.eig[0][-1], 0.0)))
    need = support + WALL_MARGIN * (semi + 1.0)
    if np.all(h > need):
        return arena
    out = object.__new__(Arena)  # raising offsets keeps it bounded with an interior: skip the LP checks
    offsets = np.maximum(h, need)
    offsets.flags.writeable = False
    object.__setattr__(out, "normals", G)
    object.__setattr__(out, "offsets", offsets)
    return out


def reachable_set(estimate: Ellipsoid, P: Any, arena: Arena | None = None) -> SafeReachableSet:
    """``SafeReachableSet(estimate, P)``, in ``arena`` when one is given (``V_E ∩ cell_arena(arena, E)``)."""
    # the public constructor's set; its type and shape checks skipped for the loop's float arrays
    if arena is None:
        return trusted_reachable_set(estimate, P)
    return trusted_reachable_set(estimate, P, cell_arena(arena, estimate))


_LAST_INSIDE = threading.local()  # this thread's last pursuers_inside answer


def pursuers_inside(estimate: Ellipsoid, pursuers: np.ndarray, tol: float) -> np.ndarray:
    """``estimate.contains(pursuers, tol=tol)`` as bools, shape (N,) (a fresh array).

    Asked twice in a row for the same estimate object, equal positions and
    ``tol`` (a policy's cell, then the loop's record of it), the second
    answer is a copy of the first.
    """
    last = getattr(_LAST_INSIDE, "answer", None)
    if last is not None and last[0] is estimate and last[1] == tol and np.array_equal(last[2], pursuers):
        return last[3].copy()
    inside = np.asarray(estimate.contains(pursuers, tol=tol), dtype=bool)
    _LAST_INSIDE.answer = (estimate, tol, np.array(pursuers), inside.copy())
    return inside


def proves_unbounded(estimate: Ellipsoid | None, Q: np.ndarray, *, point: np.ndarray | None = None) -> bool:
    """True only if ``V_E`` of the plane bounded by the pursuers ``Q`` (m, 2) is certainly unbounded.

    ``estimate`` is ``E(mu, Sigma)``; or None with ``point=`` the centre of a
    point estimate (``Sigma = 0``: the ordinary Voronoi cell of ``point``).
    A sufficient test (False proves nothing): the unit direction ``n``
    bisecting the widest angular gap of the ``q_i - mu`` has
    ``n^T (q_i - mu) < sqrt(n^T Sigma n) - tau`` for every pursuer, i.e. each
    ``q_i`` is strictly behind the estimate's supporting line of normal ``n``.
    Then the normal ray ``x_n + t n`` (``x_n`` the support point) is in the
    set for every ``t >= 0``: its distance to ``E`` is ``t`` and
    ``|x_n + t n - q_i|^2 = t^2 + 2 t n^T (x_n - q_i) + |x_n - q_i|^2 > t^2``.
    Dropping pursuers (those inside ``E``, or a prefilter's) only enlarges the
    set, so the verdict holds for any subset of ``Q`` too, and
    :attr:`pursuit.SafeReachableSet.bounded` (an exact certificate) is False
    for it.  ``tau = UNBOUNDED_RTOL`` times the configuration's size, far
    above the rounding of these few flops.  Also False, so that the caller
    builds the cell as before (and raises as before), for anything unusual:
    not 2-D, no pursuer or more than 64, a non-finite entry, coordinates
    beyond ``2^+-60``, or two pursuers within 4x the coincidence tolerance of
    :class:`pursuit.SafeReachableSet`.  Plain floats: a few microseconds for
    a few pursuers.
    """
    mu = point if estimate is None else estimate.center
    if mu is None or mu.shape != (2,) or Q.ndim != 2 or not 0 < Q.shape[0] <= 64 or Q.shape[1] != 2:
        return False
    mx, my = mu.tolist()
    rows = Q.tolist()
    if not math.isfinite(sum(abs(x) + abs(y) for x, y in rows) + abs(mx) + abs(my)):
        return False
    D = [(x - mx, y - my) for x, y in rows]
    far = max(max(abs(dx), abs(dy)) for dx, dy in D)
    centre = max(abs(mx), abs(my))
    if estimate is None:
        s00 = s01 = s11 = semi = 0.0
    else:
        (s00, s01), (_, s11) = estimate.shape.tolist()
        semi = math.sqrt(max(float(estimate.eig[0][-1]), 0.0))
    if not (2.0**-60 <= max(far, semi) <= 2.0**60 and centre <= 2.0**60):  # also False for nan / inf
        return False
    size = far + semi
    tau = UNBOUNDED_RTOL * (size + centre + max(max(abs(x), abs(y)) for x, y in rows))
    ang = sorted(math.atan2(dy, dx) for dx, dy in D)
    gaps = [b - a for a, b in itertools.pairwise(ang)] + [ang[0] + 2.0 * math.pi - ang[-1]]
    k = max(range(len(gaps)), key=gaps.__getitem__)
    mid = ang[k] + 0.5 * gaps[k]
    c, s = math.cos(mid), math.sin(mid)
    reach = math.sqrt(max(c * c * s00 + 2.0 * c * s * s01 + s * s * s11, 0.0))
    if not max(c * dx + s * dy for dx, dy in D) < reach - tau:
        return False
    pairs = itertools.combinations(rows, 2)
    gap = min((math.hypot(a[0] - b[0], a[1] - b[1]) for a, b in pairs), default=math.inf)
    return gap > 4.0 * COINCIDENT_RTOL * size  # distinct by a margin: the cell would not refuse them
