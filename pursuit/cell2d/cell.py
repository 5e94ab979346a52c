"""The 2-D cell: :class:`Cell2D` composes the boundary, ownership and quadrature modules."""

from __future__ import annotations

import math

import numpy as np

from setmem import Ellipsoid

from ..cells import BoundaryMesh, BoundaryPiece, FluxMethod, check_flux_method
from ..errors import UnboundedCellError
from .boundary import boundary_of
from .integrands import center_flux_explicit, center_flux_implicit, flux_terms, green_area, ray_strip_area
from .ownership import SCAN_POINTS, Arcs, Brackets, brackets, certify
from .polepieces import closing_terms
from .quadrature import GAUSS_NODES, MIN_SUBINTERVALS, Nodes, Poles, fused_nodes, initial_nodes, refined
from .rays import Rays
from .roots import exact_arcs
from .search import complete_samples, count_changes, sample_brackets, sorted_samples
from .walled import ArenaCut, Pieces, sample_pieces, walled_boundary
from .walls import walled_certify

__all__ = ["Cell2D"]

#: Default number of boundary points of :meth:`Cell2D.mesh`.
MESH_POINTS = 400


def _setting(name: str, value: object, least: int) -> int:
    """``value`` as an int if it is an integer ``>= least``, else a ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < least:
        raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")
    return int(value)


class Cell2D:
    """Uncertainty-aware safe-reachable cell of an ellipse against point pursuers.

    Implements :class:`pursuit.cells.Cell` (see :mod:`pursuit.cell2d` for the
    mathematics).  Usually built by :class:`pursuit.SafeReachableSet`.

    Parameters
    ----------
    estimate : setmem.Ellipsoid
        The 2-D estimate ``E(mu, Sigma)``, ``Sigma`` of rank 0, 1 or 2.
    pursuers : ndarray, shape (N, 2)
        Pursuer positions, all strictly outside the estimate and pairwise
        distinct.  Trusted: validation is done once by
        :class:`pursuit.SafeReachableSet`.
    gauss_nodes : int, keyword-only
        Gauss-Legendre nodes per sub-interval, at least 3 (default ``GAUSS_NODES``).
    subintervals : int, keyword-only
        Minimum number of sub-intervals per period, at least 1 (default
        ``MIN_SUBINTERVALS``).
    walls : (G, h), keyword-only
        A bounded arena ``A = {q | G q <= h}``, ``G`` (m, 2), ``h`` (m,): the
        cell is then ``V_E ∩ A``, always bounded, and wall ``k`` owns the
        boundary where it cuts it, reported as owner ``-1 - k``
        (:mod:`pursuit.cell2d.walls`, :mod:`pursuit.cell2d.walled`); E may
        reach through walls; the pursuers may be none, shape (0, 2).
        Default None: the unbounded plane, computed as before.

    Raises
    ------
    ValueError
        If an accuracy setting is not an integer in its range, the
        estimate or pursuers are not 2-D, or the walls are malformed.
    InvalidConfigurationError
        If the estimate does not meet the arena (an inconsistent estimate).

    Notes
    -----
    ``bounded`` is an exact certificate (up to ``BOUNDED_RTOL``) that every
    normal ray of ``E`` is bounded by some pursuer; it is computed on
    construction, together with the ownership scan.  The exact pieces and
    the quadrature nodes are computed when first needed and cached; the
    pieces come from a certified search (:mod:`pursuit.cell2d.search`), so
    a pursuer's piece is found however narrow it is (a pursuer at distance
    ``delta`` from E owns one of width ``~sqrt(delta)``).
    """

    def __init__(
        self,
        estimate: Ellipsoid,
        pursuers: np.ndarray,
        *,
        gauss_nodes: int = GAUSS_NODES,
        subintervals: int = MIN_SUBINTERVALS,
        walls: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self._gauss = _setting("gauss_nodes", gauss_nodes, 3)
        self._subintervals = _setting("subintervals", subintervals, 1)
        P = np.asarray(pursuers, dtype=float)
        if estimate.dim != 2 or P.ndim != 2 or P.shape[1] != 2:
            raise ValueError(
                f"Cell2D needs a 2-D estimate and (N, 2) pursuers, got {estimate.dim}-D and {P.shape}"
            )
        if P.flags.writeable:
            P = P.copy()
            P.flags.writeable = False
        self._estimate = estimate
        self._pursuers = P
        self._rays = Rays(boundary_of(estimate.center, estimate.shape), P[:, 0] + 1j * P[:, 1])
        # the owners' rays: the pursuers', and with an arena its walls' too
        self._walls: ArenaCut | None = None
        self._owner_rays: Rays = self._rays
        if walls is None:
            self._bounded, self._scan, self._samples, validity = certify(self._rays, P)
            self._poles = Poles(*validity)
        else:
            self._walls = ArenaCut.of(self._rays, walls, estimate)
            self._owner_rays = self._walls.rays
            self._bounded, self._scan, self._samples, validity = walled_certify(self._walls.rays, SCAN_POINTS)
            self._poles = Poles(*validity)
        # lazily computed private caches: the ownership brackets, the exact pieces,
        # the quadrature nodes, the flux terms
        self._brackets_cache: Brackets | None = None
        self._arcs: Arcs | None = None
        self._nodes: Nodes | None = None
        self._green_fix = 0.0
        self._wall_ring = 0j  # int n_cell ds over the wall pieces
        self._terms: dict[str, np.ndarray] = {}

    # ------------------------------------------------------------------
    @property
    def estimate(self) -> Ellipsoid:
        """The estimate ``E(mu, Sigma)``."""
        return self._estimate

    @property
    def pursuers(self) -> np.ndarray:
        """Pursuer positions, read-only, shape (N, 2)."""
        return self._pursuers

    @property
    def bounded(self) -> bool:
        """True when every normal ray of the estimate is bounded by some pursuer."""
        return self._bounded

    @property
    def measure(self) -> float:
        """Area by Green's theorem, ``1/2 \\oint (q - mu) x q' dT``; ``inf`` if unbounded.

        On a piece ending next to a pole of its owner's ray length, the
        derivative part of the integrand is integrated exactly
        (:mod:`pursuit.cell2d.polepieces`).
        """
        if not self._bounded:
            return math.inf
        return green_area(self._quadrature()) + self._green_fix

    @property
    def area_by_rays(self) -> float:
        """Area as ``area(E) + \\int (r t^T a' + r^2/2 t^T n') dT`` (sum of normal-ray strips).

        The same nodes as :attr:`measure` but another formula: an
        independent check of the boundary geometry and its derivatives.
        """
        if not self._bounded:
            return math.inf
        area = ray_strip_area(self._quadrature(), self._rays.boundary.area)
        if self._walls is None or not self._wall_owned:
            return area
        return area + self._walls.strip_area(self._owned_arcs, self._gauss, self._subintervals)

    @property
    def owners_present(self) -> np.ndarray:
        """Sorted indices of the pursuers that own a piece of the boundary, shape (k,)."""
        if not self._bounded:
            return np.arange(0, dtype=int)
        own = self._walled_pieces.owner if self._wall_owned else self._owned_arcs.owner
        return np.unique(own[own < self._pursuers.shape[0]])

    @property
    def walls(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The arena's walls ``(G, h)`` (unit rows), or None in the unbounded plane."""
        return None if self._walls is None else self._walls.walls

    @property
    def arcs(self) -> Arcs:
        """The boundary pieces ``(lo, hi, owner)`` in the boundary parameter ``T`` (read-only).

        ``owner`` is a pursuer's index, or ``-1 - k`` for arena wall ``k``; in
        an arena ``lo, hi`` of a wall's chord across the estimate's overhang
        are those of the boundary part it replaces (:mod:`pursuit.cell2d.walled`).
        """
        if not self._wall_owned:
            return self._owned_arcs
        pc = self._walled_pieces
        return Arcs(pc.lo, pc.hi, self._public(pc.owner))

    @property
    def _walled_pieces(self) -> Pieces:
        """The pieces of the cell in an arena (cached), clipped by the walls E reaches."""
        assert self._walls is not None
        return self._walls.pieces(self._owned_arcs)

    @property
    def _owned_arcs(self) -> Arcs:
        """The pieces with the internal owners (wall ``k`` is ``N + k``)."""
        self._require_bounded()
        if self._arcs is None:
            return self._cache_arcs(exact_arcs(self._owner_rays, self._brackets))
        return self._arcs

    def _public(self, owner: np.ndarray) -> np.ndarray:
        """Internal owners as reported: pursuer ``i`` stays, wall ``N + k`` becomes ``-1 - k``."""
        N = self._pursuers.shape[0]
        return np.where(owner < N, owner, N - 1 - owner)

    # ------------------------------------------------------------------
    def _require_bounded(self) -> None:
        if not self._bounded:
            raise UnboundedCellError(
                "the safe-reachable set is unbounded (some normal ray of the estimate "
                "is bounded by no pursuer): area is infinite and the flux is undefined"
            )

    @property
    def _brackets(self) -> Brackets:
        """Ownership changes, with Hermite starting guesses (cached).

        Those of the scan when the complete search
        (:func:`pursuit.cell2d.search.complete_samples`) finds the same
        number of owner changes (so each scan bracket holds exactly one
        breakpoint and nothing was missed), else those of the search's samples.
        """
        if self._brackets_cache is None:
            period = self._rays.boundary.period
            coarse = brackets(self._scan, period)
            smp = complete_samples(self._owner_rays, sorted_samples(*self._samples, period))
            if count_changes(smp) == coarse.lo.size:
                self._brackets_cache = coarse
            else:
                self._brackets_cache = sample_brackets(smp, period)
        return self._brackets_cache

    def _cache_arcs(self, arcs: Arcs) -> Arcs:
        """Keep ``arcs`` as the exact pieces, read-only."""
        for a in arcs:
            a.flags.writeable = False
        self._arcs = arcs
        return arcs

    def _quadrature(self) -> Nodes:
        """Quadrature nodes and the boundary geometry there (cached).

        If the pieces are not known yet, they come from the fused pass
        (:func:`pursuit.cell2d.quadrature.fused_nodes`) when it applies.
        """
        if self._nodes is None and self._wall_owned:
            assert self._walls is not None
            args = (self._rays, self._walled_pieces, self._gauss, self._subintervals)
            self._nodes, self._green_fix, self._wall_ring = self._walls.quadrature(*args)
        if self._nodes is None:
            self._require_bounded()
            start = None
            if self._arcs is None:
                start = fused_nodes(self._rays, self._brackets, self._gauss, self._subintervals, self._poles)
                if start is not None:
                    self._cache_arcs(start.arcs)
            if start is None:
                start = initial_nodes(
                    self._rays, self._owned_arcs, self._gauss, self._subintervals, self._poles
                )
            self._nodes = refined(self._rays, start, self._gauss)
            if start.pole.any():  # the exact B terms of the pole pieces (pursuit.cell2d.polepieces)
                self._green_fix = closing_terms(self._rays, start.arcs, start.pole)
        return self._nodes

    @property
    def _wall_owned(self) -> bool:
        """True when some wall owns a piece (the complete search's brackets show every owner)."""
        if self._walls is None:
            return False
        return self._walls.owns(self._arcs if self._arcs is not None else self._brackets)

    def _flux_terms(self, method: FluxMethod) -> np.ndarray:
        """Per-node flux integrand of the owner times the weight, complex (m,) (cached)."""
        if method not in self._terms:
            self._terms[method] = flux_terms(self._quadrature(), method)
        return self._terms[method]

    # ------------------------------------------------------------------
    def flux(self, method: FluxMethod = "explicit") -> np.ndarray:
        """Area flux ``dA/dp_i`` of every pursuer, shape (N, 2) (zero for non-owners).

        Raises
        ------
        UnboundedCellError
            If the cell is unbounded.
        """
        check_flux_method(method)
        self._require_bounded()
        val = self._flux_terms(method)
        owner = self._quadrature().owner
        N = self._pursuers.shape[0]
        out = np.empty((N, 2))
        out[:, 0] = np.bincount(owner, val.real, minlength=N)
        out[:, 1] = np.bincount(owner, val.imag, minlength=N)
        return out

    def flux_pursuer(self, i: int, method: FluxMethod = "explicit") -> np.ndarray:
        """Flux ``dA/dp_i`` of one pursuer, shape (2,).

        Integrates over pursuer ``i``'s own pieces only: the integrand
        involves ``p_i`` and the estimate, and the piece ends involve only the
        neighbours that share an endpoint with it (the distributed policy).
        """
        check_flux_method(method)
        self._require_bounded()
        val = self._flux_terms(method)
        z = val[self._quadrature().owner == int(i)].sum()
        return np.array([z.real, z.imag])

    def flux_center(self, method: FluxMethod = "explicit") -> np.ndarray:
        """Centre flux ``dA/dmu``, shape (2,); equals ``-sum_i dA/dp_i`` (Lemma 1) in the plane.

        Only the pursuers' pieces move with ``mu``.  In an arena the explicit
        form is ``-int_walls n ds - sum_i dA/dp_i`` (the closed boundary has
        ``oint n ds = 0``), the wall integral exact.
        """
        check_flux_method(method)
        self._require_bounded()
        if (
            method == "explicit" and self._walls is not None and self._wall_owned
        ):  # int n ds over the pursuers' pieces, exactly
            terms = self._flux_terms("explicit")  # first: the quadrature sets the wall integral
            z = complex(-self._wall_ring - terms.sum())
        elif method == "explicit":
            z = center_flux_explicit(self._quadrature(), self._flux_terms("explicit"))
        else:
            z = center_flux_implicit(self._quadrature())
        return np.array([z.real, z.imag])

    # ------------------------------------------------------------------
    def boundary(self, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """``n`` boundary points, evenly spaced in the parameter ``T``, and their owners.

        In an arena whose walls own pieces: about ``n`` points along the pieces.

        Returns
        -------
        points : ndarray, shape (n, 2)
        owner : ndarray of int, shape (n,)
        """
        if self._wall_owned:
            V, owner, _ = walled_boundary(self._samples_of(int(n)))
            return V, self._public(owner)
        lo, _, own = self._owned_arcs
        period = self._rays.boundary.period
        T = np.linspace(0.0, period, int(n), endpoint=False)
        Tm = np.mod(T - lo[0], period) + lo[0]
        k = np.clip(np.searchsorted(lo, Tm, side="right") - 1, 0, lo.size - 1)
        owner = own[k]
        return self._rays.points(Tm, owner), owner

    def _samples_of(self, n: int) -> list[tuple[int, np.ndarray]]:
        """Per piece its (internal) owner and ``m >= 2`` points from start to end, about ``n`` in all."""
        period = self._rays.boundary.period
        if self._wall_owned:
            assert self._walls is not None
            return sample_pieces(self._walls.rays, self._walled_pieces, n, period)
        out = []
        for start, stop, o in zip(*self._owned_arcs):
            m = max(int(n * (stop - start) / period) + 2, 2)
            out.append((int(o), self._rays.points(np.linspace(start, stop, m), np.full(m, o))))
        return out

    def pieces(self, n: int = 200) -> list[BoundaryPiece]:
        """One polyline per arc, counter-clockwise from the first, about ``n`` points in all.

        Each polyline runs from its arc's start to its end, both computed with
        the arc's own owner (the ends are shared with the neighbours).
        """
        out = []
        for o, pts in self._samples_of(n):
            seg = np.arange(pts.shape[0] - 1)
            out.append(BoundaryPiece(int(self._public(np.array(o))), pts, np.column_stack([seg, seg + 1])))
        return out

    def mesh(self, n: int = MESH_POINTS) -> BoundaryMesh:
        """The boundary as a closed counter-clockwise polygon of about ``n`` vertices.

        Vertices are the points of :meth:`pieces` without each arc's end
        (it is the next arc's start); segment ``(i, i + 1)`` (cyclically)
        belongs to the owner of the arc containing vertex ``i``.
        """
        if int(n) < 3:
            raise ValueError(f"a boundary mesh needs n >= 3 points, got {n!r}")
        V, owner, elements = walled_boundary(self._samples_of(int(n)))
        return BoundaryMesh(V, elements, self._public(owner))

    def __repr__(self) -> str:
        N = self._pursuers.shape[0]
        kind = type(self._rays.boundary).__name__
        return f"Cell2D(pursuers={N}, boundary={kind}, bounded={self._bounded})"
