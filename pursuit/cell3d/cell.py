"""The 3-D cell: volume, volume flux and boundary of ``V_E`` (paper eq. 3, Fig. 6).

The boundary surface is meshed by :mod:`pursuit.cell3d.surface`.  On the
piece of pursuer ``i`` (``dS`` surface area, ``nu`` the unit outward normal
of the cell surface, ``w = (q - p_i)/|q - p_i|``):

explicit (Prop. 1, the boundary moves with ``dq/dp_i = n (dr_i/dp_i)^T``)
    ``dV/dp_i = int (p_i - q)/((p_i - a)^T n) (n^T nu) dS``
implicit (Prop. 2 with ``f_i = dist(q, E) - |q - p_i|``)
    ``dV/dp_i = - int w / |n - w| dS``

and ``dV/dmu = int n / |n - w| dS = - sum_i dV/dp_i`` (Lemma 1).  As
``Sigma -> 0`` these tend to ``A_i (p_i - c_i)/|p_i - mu|`` with the area
``A_i`` and centroid ``c_i`` of the shared Voronoi face (move-to-centroid).

In an arena ``A = {q | G q <= h}`` the cell is ``V_E ∩ A``; the walls own
boundary like pursuers (:mod:`pursuit.cell3d.bundle`, :mod:`~pursuit.cell3d.cutting`)
but do not move: no flux, and ``dV/dmu`` (the same integrands over the
pursuers' pieces only) is no longer ``-sum_i dV/dp_i``.
"""

from __future__ import annotations

import functools

import numpy as np

from setmem import Ellipsoid

from ..cells import BoundaryMesh, BoundaryPiece, FluxMethod, check_flux_method
from ..errors import UnboundedCellError
from .accuracy import DEFAULT_LEVEL, DEFAULT_TOL, check_accuracy, check_tol
from .adaptive import AdaptiveResult, adaptive_surface, warn_outside_package
from .bundle import NormalBundle
from .cutting import clip_surface, flat_elements, inside
from .flux import element_flux
from .margin import containment_margin
from .sphere import fibonacci_sphere, icosphere
from .surface import SurfaceMesh, build_surface
from .vectors import unit
from .walls import arena_walls, check_walls, public_owner

__all__ = ["DEFAULT_LEVEL", "DEFAULT_TOL", "Cell3D"]


class Cell3D:
    """Uncertainty-aware safe-reachable cell of an ellipsoid in 3-D (:class:`pursuit.cells.Cell`).

    Parameters
    ----------
    estimate : setmem.Ellipsoid
        The evader's uncertainty ellipsoid ``E(mu, Sigma)``, dimension 3
        (singular ``Sigma`` allowed, ``0`` is the point ``mu``).
    pursuers : ndarray, shape (N, 3)
        Pursuer positions, all outside the ellipsoid.
    level : int, optional
        Icosphere level of the surface mesh (default :data:`DEFAULT_LEVEL`).
    order : {1, 2}, optional
        1: flat triangles (volume error ``O(h^2)``).  2 (default): quadratic
        triangles through the exactly mapped edge midpoints, 6-point
        degree-4 rule (exact for ``Sigma = 0``).
    exact_crossings : bool, optional
        Place the ownership curves on the true ``kappa_i = kappa_j`` (default)
        instead of the crossing of the linearly interpolated ``kappa``.  With
        ``order = 2`` this takes the level-3 errors from ~3e-4 (volume) and
        ~6e-3 (flux) to ~1e-5 and ~1e-4; for flat triangles it helps the
        flux a little and not the volume (their ``O(h^2)`` shape error
        dominates).
    tol : float or None, optional
        Relative volume tolerance (default :data:`DEFAULT_TOL` with quadratic
        triangles): refine from ``level`` where the estimated error is large,
        a piece is narrow or its flux integrands disagree
        (:mod:`pursuit.cell3d.adaptive`), warning with a
        :class:`~pursuit.errors.QuadratureWarning` if the cap is hit first
        (see :attr:`accuracy`).  ``None``: the fixed mesh of ``level``.
        ``"fast"``: coarser (:data:`~pursuit.cell3d.accuracy.FAST_LEVEL`,
        :data:`~pursuit.cell3d.accuracy.FAST_TOL`; ``benchmarks/bench_cell3d.py``).
    walls : tuple (G, h) or None, optional
        A bounded convex arena ``{q | G q <= h}``, shapes (M, 3) and (M,)
        (rows normalised here): the cell is ``V_E ∩ A``, always bounded.  An
        estimate reaching through walls is handled by clipping
        (:mod:`pursuit.cell3d.cutting`).  ``None`` (default): all space.

    Raises
    ------
    TypeError, ValueError
        For an estimate that is not a 3-D :class:`setmem.Ellipsoid`,
        pursuers not of shape (N, 3), invalid accuracy settings or walls
        that are malformed or do not enclose a bounded region.
    pursuit.errors.InvalidConfigurationError
        If the estimate lies entirely beyond a wall, or reaches through
        walls with linearly dependent normals (:mod:`pursuit.cell3d.cutting`).

    Notes
    -----
    Pursuers are otherwise trusted (the facade
    :class:`pursuit.SafeReachableSet` validates them).  The work happens in
    the eigenbasis of ``Sigma`` relative to ``mu`` (the eigendecomposition
    cached by the estimate); results are rotated back.  The surface is
    meshed on first use.  The default is ~1e-5 in the volume and ~1e-4 in
    the flux on generic and flat ellipsoids (no refinement needed), <= 1e-4
    in the volume down to hull margins of 3e-4 and ~1e-4 in the flux of a
    pursuer within 1e-2..1e-4 of ``E`` (``tests/test_cell3d_hard.py``).
    In an arena a point estimate is exact (a polytope), ellipsoids and discs
    within ~1e-7..1e-5 (volume) and ~1e-5 (flux) of a fine mesh, also 1e-8
    from a wall; a segment whose tip nearly touches a wall is the hard case
    (its tip's normal cone maps the wall's piece into a thin parameter band):
    ~1e-4 at a gap of 1e-2, up to ~4e-4 at 1e-8, not flagged by :attr:`accuracy`.
    """

    def __init__(
        self,
        estimate: Ellipsoid,
        pursuers: np.ndarray,
        *,
        level: int | None = None,
        order: int = 2,
        exact_crossings: bool = True,
        tol: float | str | None = "default",
        walls: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        self._level, self._order, self._exact_crossings = check_accuracy(level, order, exact_crossings, tol)
        self._tol = check_tol(tol, self._order)
        if not isinstance(estimate, Ellipsoid) or estimate.dim != 3:
            raise TypeError(f"estimate must be a 3-D setmem.Ellipsoid, got {estimate!r}")
        P = np.asarray(pursuers, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3:
            raise ValueError(f"pursuers must be an (N, 3) array, got shape {P.shape}")
        if P.flags.writeable:
            P = P.copy()
            P.flags.writeable = False
        w, V = estimate.eig
        owners, self._cut = None, None
        if walls is not None:
            walls = check_walls(walls)
            arena = arena_walls(estimate.center, estimate.shape, *walls)
            self._wall_slack, owners = arena.slack, arena.owners
            if arena.cut.size:  # E reaches through these walls: they clip the surface (cutting.py)
                Gk, hk = walls[0][arena.cut], walls[1][arena.cut]
                self._cut = (Gk @ V, hk - Gk @ estimate.center)
        self._estimate = estimate
        self._pursuers = P
        self._walls = walls
        self._V = V
        self._bundle = NormalBundle.from_eig(w, V, estimate.center, P, owners)
        self._margin = containment_margin(estimate.center, estimate.shape, P)

    # ------------------------------------------------------------------
    @property
    def estimate(self) -> Ellipsoid:
        """The estimate ``E(mu, Sigma)``."""
        return self._estimate

    @property
    def pursuers(self) -> np.ndarray:
        """Pursuer positions, read-only, shape (N, 3)."""
        return self._pursuers

    @property
    def level(self) -> int:
        """Icosphere level of the surface mesh."""
        return self._level

    @property
    def order(self) -> int:
        """1: flat triangles, 2: quadratic triangles."""
        return self._order

    @property
    def tol(self) -> float | None:
        """Relative volume tolerance of the adaptive refinement; ``None``: the fixed mesh of :attr:`level`."""
        return self._tol

    @property
    def accuracy(self) -> dict[str, object]:
        """What the mesh reached: ``error`` (estimated), ``rounds``, ``triangles``, ``converged``.

        For a fixed mesh (``tol=None``) the error is not estimated (``nan``).
        """
        self._require_bounded("the accuracy")
        a = self._adaptive
        if a is None:
            n = len(icosphere(self._level).tris)
            return {"error": float("nan"), "rounds": 0, "triangles": n, "converged": True}
        return {"error": a.error, "rounds": a.rounds, "triangles": a.triangles, "converged": a.converged}

    @property
    def exact_crossings(self) -> bool:
        """Whether the ownership curves are placed on the true ``kappa_i = kappa_j``."""
        return self._exact_crossings

    @property
    def margin(self) -> float:
        """``min_k b_k - h_E(a_k)`` over the facets of the pursuers' hull (:func:`containment_margin`)."""
        return self._margin

    @property
    def walls(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The arena ``(G, h)`` (unit rows, read-only), or None."""
        return self._walls

    @property
    def wall_margin(self) -> float:
        """``min_k h_k - h_E(g_k)``: ``E``'s distance to the walls, < 0 through one, ``inf`` without."""
        return self._wall_slack if self._walls is not None else float("inf")

    @property
    def bounded(self) -> bool:
        """Exact certificate ``E subset int conv{p_i}`` (``margin > 0``); always True in an arena."""
        return bool(self._walls is not None or self._margin > 0.0)

    @property
    def measure(self) -> float:
        """The volume of the cell; ``inf`` when unbounded."""
        return self._cell_surface.volume if self.bounded else float("inf")

    @property
    def owners_present(self) -> np.ndarray:
        """Sorted indices of the pursuers owning part of the boundary, read-only, shape (k,)."""
        if not self.bounded:
            return np.arange(0, dtype=int)
        return self._owners

    # ------------------------------------------------------------------
    @functools.cached_property
    def _adaptive(self) -> AdaptiveResult | None:
        if self._tol is None:
            return None
        res = adaptive_surface(self._bundle, self._level, self._tol, self._exact_crossings)
        if not res.converged:
            warn_outside_package(
                f"3-D cell volume: estimated relative error {res.error:.2g} > tol = {self._tol:g} "
                f"after {res.rounds} refinement rounds ({res.triangles} parameter triangles, the cap); "
                f"hull margin {self._margin:.3g}"
            )
        return res

    @functools.cached_property
    def _surface(self) -> SurfaceMesh:
        if self._adaptive is not None:
            return self._adaptive.surface
        return build_surface(self._bundle, self._level, self._order, self._exact_crossings)

    @functools.cached_property
    def _cell_surface(self) -> SurfaceMesh:
        """The surface the volume and flux integrate: clipped by the walls ``E`` reaches, if any."""
        if self._cut is None:
            return self._surface
        return clip_surface(self._surface, *self._cut)[0]

    @functools.cached_property
    def _owners(self) -> np.ndarray:
        owners = np.unique(self._cell_surface.owner)
        owners = owners[owners < len(self._pursuers)]  # (not the walls)
        owners.flags.writeable = False
        return owners

    def _require_bounded(self, what: str) -> None:
        if not self.bounded:
            raise UnboundedCellError(
                f"the safe-reachable cell is unbounded (the ellipsoid is not inside the "
                f"interior of the pursuers' convex hull, margin {self.margin:.3g}): "
                f"{what} is undefined"
            )

    def _element_flux(self, sel: slice | np.ndarray, method: str) -> tuple[np.ndarray, np.ndarray]:
        """Per-element flux integrals and area vectors, eigenframe (:func:`.flux.element_flux`)."""
        return element_flux(self._cell_surface, self._bundle.pursuers, sel, method)

    @functools.cached_property
    def _pursuer_elements(self) -> slice | np.ndarray:
        """The elements owned by pursuers (all but the walls')."""
        own = self._cell_surface.owner
        return slice(None) if self._walls is None else np.flatnonzero(own < len(self._pursuers))

    def _flux_all(self, method: str) -> np.ndarray:
        sel = self._pursuer_elements
        F, _ = self._element_flux(sel, method)
        own = self._cell_surface.owner[sel]
        N = len(self._pursuers)
        out = np.column_stack([np.bincount(own, F[:, k], minlength=N) for k in range(3)])
        flux = out @ self._V.T
        flux.flags.writeable = False
        return flux

    @functools.cached_property
    def _flux_explicit(self) -> np.ndarray:
        if self._adaptive is None or self._cut is not None:
            return self._flux_all("explicit")
        flux = self._adaptive.flux @ self._V.T  # the refinement's flux indicator computed it
        flux.flags.writeable = False
        return flux

    @functools.cached_property
    def _flux_implicit(self) -> np.ndarray:
        return self._flux_all("implicit")

    # ------------------------------------------------------------------
    def flux(self, method: FluxMethod = "explicit") -> np.ndarray:
        """Volume flux ``dV/dp_i`` of every pursuer.

        Parameters
        ----------
        method : {"explicit", "implicit"}
            Paper Prop. 1 (boundary Jacobian) or Prop. 2 (implicit boundary).

        Returns
        -------
        ndarray, shape (N, 3)
            A fresh array; row ``i`` is zero when pursuer ``i`` owns no boundary.
        """
        check_flux_method(method)
        self._require_bounded("the flux")
        return (self._flux_explicit if method == "explicit" else self._flux_implicit).copy()

    def flux_pursuer(self, i: int, method: FluxMethod = "explicit") -> np.ndarray:
        """``dV/dp_i`` from pursuer ``i``'s own boundary piece only, shape (3,)."""
        check_flux_method(method)
        self._require_bounded("the flux")
        i = int(i)
        if not 0 <= i < len(self._pursuers):
            raise IndexError(f"pursuer index {i} out of range for {len(self._pursuers)} pursuers")
        F, _ = self._element_flux(self._cell_surface.owner == i, method)
        return np.sum(F, axis=0) @ self._V.T

    def flux_center(self, method: FluxMethod = "explicit") -> np.ndarray:
        """``dV/dmu``, shape (3,).

        ``"explicit"``: ``int (I - n (dr/dp)^T)^T nu dS = int nu dS - sum_i
        dV/dp_i``; ``"implicit"``: ``int n / |n - w| dS``, both over the
        pursuers' pieces.  Without walls both equal ``-sum_i dV/dp_i``
        (Lemma 1) up to the mesh error; walls do not move with ``mu``.
        """
        check_flux_method(method)
        self._require_bounded("the flux")
        sel = self._pursuer_elements
        if method == "explicit":
            F, A = self._element_flux(sel, method)
            return (np.sum(A, axis=0) - np.sum(F, axis=0)) @ self._V.T
        q = self._cell_surface.quad
        p = self._bundle.pursuers[self._cell_surface.owner[sel]][:, None, :]
        x, n, J = q.x[sel], q.n[sel], q.J[sel]
        wv = unit(x - p)
        dS = np.linalg.norm(J, axis=2)
        G = np.sum(n * (dS / np.linalg.norm(n - wv, axis=2))[:, :, None], axis=(0, 1))
        return G @ self._V.T

    # ------------------------------------------------------------------
    def boundary(self, n: int = 500) -> tuple[np.ndarray, np.ndarray]:
        """``n`` points of the cell boundary and their owners.

        The parameters are a golden-angle spiral on the unit sphere mapped
        through the normal bundle (:mod:`pursuit.cell3d.bundle`), so the
        points are spread over the whole surface but not uniformly in area.

        Returns
        -------
        points : ndarray, shape (n, 3)
        owner : ndarray of int, shape (n,)
            The pursuer, or ``-1 - k`` for wall ``k``.  When ``E`` reaches
            through walls, only the points inside them (fewer than ``n``; the
            caps are not sampled).
        """
        n = int(n)
        if n < 1:
            raise ValueError(f"n must be >= 1, got {n}")
        self._require_bounded("the boundary")
        ev = self._bundle.evaluate(fibonacci_sphere(n))
        ok = inside(ev.q, self._cut)
        return self._estimate.center + ev.q[ok] @ self._V.T, public_owner(ev.owner[ok], len(self._pursuers))

    def mesh(self) -> BoundaryMesh:
        """Triangulated boundary surface, counter-clockwise seen from outside, with owners.

        Quadratic triangles are returned as the four flat triangles through
        their nodes.  Wall ``k`` owns its triangles as ``-1 - k``.  When ``E``
        reaches through walls: the elements with every node inside them, an
        open surface (the caps and the cut elements are left out).
        """
        self._require_bounded("the boundary mesh")
        return self._boundary_mesh

    @functools.cached_property
    def _boundary_mesh(self) -> BoundaryMesh:
        m = self._surface
        E, owner = flat_elements(m, self._cut)
        owner = public_owner(owner, len(self._pursuers))
        return BoundaryMesh(self._estimate.center + m.nodes.q @ self._V.T, E, owner)

    def pieces(self, n: int = 200) -> list[BoundaryPiece]:
        """One triangle patch of :meth:`mesh` per pursuer owning one, sorted (``n`` unused; no walls)."""
        mesh = self.mesh()
        return [mesh.piece(int(c)) for c in self.owners_present]

    def __repr__(self) -> str:
        return (
            f"Cell3D(bounded={self.bounded}, volume={self.measure:.6g}, "
            f"pursuers={len(self._pursuers)}, walls={0 if self._walls is None else len(self._walls[1])}, "
            f"level={self._level}, order={self._order}, tol={self._tol})"
        )
