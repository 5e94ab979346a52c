"""The 2-D cell: :class:`Cell2D` composes the boundary, ownership and quadrature modules."""

from __future__ import annotations

import math

import numpy as np

from setmem import Ellipsoid

from ..cells import BoundaryMesh, BoundaryPiece, FluxMethod, check_flux_method
from ..errors import UnboundedCellError
from .boundary import boundary_of
from .integrands import center_flux_explicit, center_flux_implicit, flux_terms, green_area, ray_strip_area
from .ownership import Arcs, Brackets, brackets, certify, exact_arcs
from .polepieces import closing_terms
from .quadrature import GAUSS_NODES, MIN_SUBINTERVALS, Nodes, Poles, fused_nodes, initial_nodes, refined
from .rays import Rays
from .search import complete_samples, count_changes, sample_brackets, sorted_samples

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

    Raises
    ------
    ValueError
        If an accuracy setting is not an integer in its range, or the
        estimate or pursuers are not 2-D.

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
        self._bounded, self._scan, self._samples, validity = certify(self._rays, P)
        self._poles = Poles(*validity)
        # lazily computed private caches: the ownership brackets, the exact pieces,
        # the quadrature nodes, the flux terms
        self._brackets_cache: Brackets | None = None
        self._arcs: Arcs | None = None
        self._nodes: Nodes | None = None
        self._green_fix = 0.0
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
        return ray_strip_area(self._quadrature(), self._rays.boundary.area)

    @property
    def owners_present(self) -> np.ndarray:
        """Sorted indices of the pursuers that own a piece of the boundary, shape (k,)."""
        if not self._bounded:
            return np.arange(0, dtype=int)
        return np.unique(self.arcs.owner)

    @property
    def arcs(self) -> Arcs:
        """The boundary pieces ``(lo, hi, owner)`` in the boundary parameter ``T`` (read-only)."""
        self._require_bounded()
        if self._arcs is None:
            return self._cache_arcs(exact_arcs(self._rays, self._brackets))
        return self._arcs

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
            smp = complete_samples(self._rays, sorted_samples(*self._samples, period))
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
        if self._nodes is None:
            self._require_bounded()
            start = None
            if self._arcs is None:
                start = fused_nodes(self._rays, self._brackets, self._gauss, self._subintervals, self._poles)
                if start is not None:
                    self._cache_arcs(start.arcs)
            if start is None:
                start = initial_nodes(self._rays, self.arcs, self._gauss, self._subintervals, self._poles)
            self._nodes = refined(self._rays, start, self._gauss)
            if start.pole.any():  # the exact B terms of the pole pieces (pursuit.cell2d.polepieces)
                self._green_fix = closing_terms(self._rays, start.arcs, start.pole)
        return self._nodes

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
        """Centre flux ``dA/dmu``, shape (2,); equals ``-sum_i dA/dp_i`` (Lemma 1)."""
        check_flux_method(method)
        self._require_bounded()
        if method == "explicit":
            z = center_flux_explicit(self._quadrature(), self._flux_terms("explicit"))
        else:
            z = center_flux_implicit(self._quadrature())
        return np.array([z.real, z.imag])

    # ------------------------------------------------------------------
    def boundary(self, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """``n`` boundary points, evenly spaced in the parameter ``T``, and their owners.

        Returns
        -------
        points : ndarray, shape (n, 2)
        owner : ndarray of int, shape (n,)
        """
        lo, _, own = self.arcs
        period = self._rays.boundary.period
        T = np.linspace(0.0, period, int(n), endpoint=False)
        Tm = np.mod(T - lo[0], period) + lo[0]
        k = np.clip(np.searchsorted(lo, Tm, side="right") - 1, 0, lo.size - 1)
        owner = own[k]
        return self._rays.points(Tm, owner), owner

    def _arc_parameters(self, n: int) -> list[tuple[int, np.ndarray]]:
        """Per arc its owner and ``m >= 2`` parameters from its start to its end, about ``n`` in all."""
        lo, hi, own = self.arcs
        period = self._rays.boundary.period
        out = []
        for start, stop, o in zip(lo, hi, own):
            m = max(int(n * (stop - start) / period) + 2, 2)
            out.append((int(o), np.linspace(start, stop, m)))
        return out

    def pieces(self, n: int = 200) -> list[BoundaryPiece]:
        """One polyline per arc, counter-clockwise from the first, about ``n`` points in all.

        Each polyline runs from its arc's start to its end, both computed with
        the arc's own owner (the ends are shared with the neighbours).
        """
        out = []
        for o, T in self._arc_parameters(n):
            seg = np.arange(T.size - 1)
            elements = np.column_stack([seg, seg + 1])
            out.append(BoundaryPiece(o, self._rays.points(T, np.full(T.size, o)), elements))
        return out

    def mesh(self, n: int = MESH_POINTS) -> BoundaryMesh:
        """The boundary as a closed counter-clockwise polygon of about ``n`` vertices.

        Vertices are the points of :meth:`pieces` without each arc's end
        (it is the next arc's start); segment ``(i, i + 1)`` (cyclically)
        belongs to the owner of the arc containing vertex ``i``.
        """
        if int(n) < 3:
            raise ValueError(f"a boundary mesh needs n >= 3 points, got {n!r}")
        arcs = self._arc_parameters(int(n))
        T = np.concatenate([t[:-1] for _, t in arcs])
        owner = np.concatenate([np.full(t.size - 1, o) for o, t in arcs])
        idx = np.arange(T.size)
        elements = np.column_stack([idx, np.roll(idx, -1)])
        return BoundaryMesh(self._rays.points(T, owner), elements, owner)

    def __repr__(self) -> str:
        N = self._pursuers.shape[0]
        kind = type(self._rays.boundary).__name__
        return f"Cell2D(pursuers={N}, boundary={kind}, bounded={self._bounded})"
