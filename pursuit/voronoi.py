"""The ordinary Voronoi cell of a point among the pursuers (the ``Sigma -> 0`` limit).

The cell of ``mu`` is ``{x | |x - mu| <= |x - p_i| for all i}``, the
half-spaces ``(p_i - mu)^T x <= (|p_i|^2 - |mu|^2) / 2``.  The
move-to-centroid baseline (:class:`pursuit.policies.PointVoronoiPolicy`,
paper Example 1) needs, for every pursuer, the facet it shares with that
cell: its length (2-D) or area (3-D) and its centroid.  Computed with
scipy's Qhull, independently of :mod:`pursuit`'s cells.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

__all__ = ["voronoi_facets"]

#: Facet vertices are those within this (relative) distance of the facet's plane.
FACET_RTOL = 1e-9
#: The facet normals surround the origin when every hull plane is this far beyond it.
SURROUND_ATOL = 1e-12
#: In 2-D a widest angular gap this far (radians) from pi decides :func:`_surrounded` without Qhull.
SURROUND_GAP = 1e-6
#: A pursuer within this (relative) distance of ``mu`` is at ``mu``.
AT_MU_RTOL = 1e-14


def _surrounded(A: np.ndarray) -> bool:
    """True when the directions ``A`` (N, d) (non-zero rows) surround the origin strictly.

    That is, ``{z : A z <= 0} = {0}``: a cell ``{A z <= b}`` with ``b > 0`` is bounded.  The unit
    directions surround 0 iff 0 is strictly inside their convex hull, i.e. every hull facet
    ``n^T z + c <= 0`` has ``c < -SURROUND_ATOL`` (used by :mod:`pursuit.evaders_informed` too).
    """
    from scipy.spatial import ConvexHull, QhullError

    N, d = A.shape
    if N <= d:
        return False
    verdict = _surrounded_2d(A) if d == 2 else None
    if verdict is not None:
        return verdict
    try:
        hull = ConvexHull(A / np.linalg.norm(A, axis=1)[:, None])
    except QhullError:  # all directions in a hyperplane through 0: an unbounded slab or half-space
        return False
    return bool(np.all(hull.equations[:, -1] < -SURROUND_ATOL))


def _surrounded_2d(A: np.ndarray) -> bool | None:
    """:func:`_surrounded` of 2-D directions ``A`` (N, 2) from their widest angular gap, None if too close.

    Unit vectors on the circle are all vertices of their hull, whose edges join angular
    neighbours; the edge across a gap ``g`` lies at distance ``cos(g / 2)`` from 0.  So the
    directions surround 0 strictly iff the widest gap ``G < pi``, and Qhull's verdict (every
    ``c < -SURROUND_ATOL``, computed to ~1e-15) is that of ``G`` whenever ``|G - pi| >
    SURROUND_GAP``; nearer to ``pi``, or for non-finite rows, None: the caller asks Qhull.
    """
    ang = sorted(math.atan2(y, x) for x, y in A.tolist())
    if not all(math.isfinite(a) for a in ang):
        return None
    widest = max([b - a for a, b in itertools.pairwise(ang)] + [ang[0] + 2.0 * math.pi - ang[-1]])
    if abs(widest - math.pi) <= SURROUND_GAP:
        return None
    return widest < math.pi


def _facet_2d(pts: np.ndarray) -> tuple[float, np.ndarray] | None:
    """Length and midpoint of the edge through ``pts`` (None if it is a point)."""
    if len(pts) < 2:
        return None
    j = np.argmax(np.linalg.norm(pts - pts[0], axis=1))
    return float(np.linalg.norm(pts[j] - pts[0])), 0.5 * (pts[0] + pts[j])


def _facet_3d(pts: np.ndarray, normal: np.ndarray) -> tuple[float, np.ndarray] | None:
    """Area and centroid of the convex face with vertices ``pts`` in the plane of ``normal``.

    The vertices are ordered by angle in the plane and the face is
    fan-triangulated from their mean.  None if the face is degenerate.
    """
    if len(pts) < 3:
        return None
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    m = pts.mean(axis=0)
    ang = np.arctan2((pts - m) @ e2, (pts - m) @ e1)
    pts = pts[np.argsort(ang)]
    nxt = np.roll(pts, -1, axis=0)
    tri = 0.5 * np.linalg.norm(np.cross(pts - m, nxt - m), axis=1)
    if tri.sum() <= 0:
        return None
    return float(tri.sum()), (tri[:, None] * (m + pts + nxt) / 3.0).sum(axis=0) / tri.sum()


def voronoi_facets(mu: np.ndarray, P: np.ndarray) -> tuple[bool, np.ndarray, np.ndarray]:
    """Shared facets of the ordinary Voronoi cell of ``mu`` against points ``P``.

    Parameters
    ----------
    mu : array_like, shape (d,)
    P : array_like, shape (N, d)
        d in {2, 3}.

    Returns
    -------
    bounded : bool
    measure : ndarray, shape (N,)
        Length (2-D) or area (3-D) of the facet shared with each pursuer (0 if none).
    centroid : ndarray, shape (N, d)
        Centroid of each facet (``mu`` where there is none).

    A pursuer at ``mu`` bounds nothing (measure 0, centroid ``mu``: the
    move-to-centroid step keeps it there); the cell is that of the others.
    """
    from scipy.spatial import HalfspaceIntersection

    mu = np.asarray(mu, dtype=float)
    P = np.asarray(P, dtype=float)
    N, _ = P.shape
    A = P - mu
    b = 0.5 * (np.sum(P * P, axis=1) - mu @ mu)  # A x <= b  <=>  closer to mu than to p_i
    measure = np.zeros(N)
    centroid = np.tile(mu, (N, 1))
    # a pursuer at mu ties with it everywhere: it bounds nothing and shares no facet
    at_mu = np.sqrt((A * A).sum(axis=1)) <= AT_MU_RTOL * (1.0 + float(np.abs(P).max()))
    if not _surrounded(A[~at_mu]):
        return False, measure, centroid
    V = HalfspaceIntersection(np.column_stack([A[~at_mu], -b[~at_mu]]), mu).intersections
    _fill_facets(V, A, b, np.flatnonzero(~at_mu), measure, centroid)
    return True, measure, centroid


def _fill_facets(
    V: np.ndarray, A: np.ndarray, b: np.ndarray, rows: np.ndarray, measure: np.ndarray, centroid: np.ndarray
) -> None:
    """Write the facets of a polytope on the planes ``A_i x = b_i``, ``i`` in ``rows``, in place.

    Parameters
    ----------
    V : ndarray, shape (k, d)
        The polytope's vertices, d in {2, 3}.
    A, b : ndarray, shapes (N, d), (N,)
        Facet ``i`` holds the vertices with ``|A_i v - b_i| <= FACET_RTOL |A_i| (1 + max |V|)``.
    rows : ndarray of int
        The rows to measure (``A_i != 0``).
    measure, centroid : ndarray, shapes (N,), (N, d)
        Set, for every row whose facet is not degenerate, to its length (2-D) or area (3-D) and
        its centroid (:func:`_facet_2d`, :func:`_facet_3d`); the other rows are left as they are.
    """
    size = 1.0 + float(np.abs(V).max())
    rows = np.asarray(rows, dtype=int)
    # every row's plane test at once; only which vertices pass matters, and it is far from the edge
    # (on-facet residuals are round-off, off-facet ones the polytope's size)
    on = np.abs(V @ A[rows].T - b[rows]) <= FACET_RTOL * np.sqrt((A[rows] * A[rows]).sum(axis=1)) * size
    for k, i in enumerate(rows.tolist()):
        pts = V[on[:, k]]
        facet = _facet_2d(pts) if V.shape[1] == 2 else _facet_3d(pts, A[i] / np.linalg.norm(A[i]))
        if facet is not None:
            measure[i], centroid[i] = facet
