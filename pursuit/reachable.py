"""Public facade: the uncertainty-aware safe-reachable set of an ellipsoidal estimate.

.. math::  V_E = \\{q \\mid \\operatorname{dist}(q, E) \\le \\min_i |q - p_i|\\},
           \\qquad E = E(\\mu, \\Sigma),

the points an evader known only to lie in ``E`` can reach before any pursuer
(paper eq. 3).  :class:`SafeReachableSet` validates its inputs once and
dispatches to :class:`pursuit.cell2d.Cell2D` (2-D) or
:class:`pursuit.cell3d.Cell3D` (3-D), which both implement the
:class:`pursuit.cells.Cell` protocol.  Accuracy settings of the cell are
passed through as keyword arguments.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from setmem import Ellipsoid

from ._frame import SCALE_EXPONENT, Frame
from ._pursuers import COINCIDENT_RTOL, INSIDE_RTOL, checked_pursuers, split_outside
from .arena import Arena
from .cell2d import Cell2D
from .cell3d import Cell3D
from .cells import BoundaryMesh, BoundaryPiece, Cell, FluxMethod, touching_pairs
from .errors import UnboundedCellError
from .prefilter import PREFILTER_MIN, prefilter

__all__ = ["COINCIDENT_RTOL", "INSIDE_RTOL", "SCALE_EXPONENT", "SafeReachableSet"]


class SafeReachableSet:
    """Uncertainty-aware safe-reachable set of an evader known to lie in ``estimate``.

    Parameters
    ----------
    estimate : setmem.Ellipsoid
        Estimate ``E(mu, Sigma)`` of dimension 2 or 3.  Degenerate shapes are
        allowed; ``Sigma = 0`` gives the ordinary Voronoi cell of ``mu``.
    pursuers : array_like, shape (N, d)
        Pursuer positions, ``N >= 1``, finite, pairwise distinct.  A pursuer
        inside or on the estimate (gauge ``<= 1 + INSIDE_RTOL``) imposes no
        constraint: it owns no boundary and its flux is zero (:attr:`inside`).
    arena : pursuit.arena.Arena, optional
        A bounded convex arena of the estimate's dimension (keyword-only).
        The set is then ``V_E ∩ arena``: always bounded; the walls own the
        boundary where they cut it, carry no flux, and are passed to the cell
        as ``walls=(normals, offsets)``.  Default None: the unbounded plane
        (space), the paper's setting.
    **accuracy
        Accuracy settings of the cell, passed through: in 2-D
        ``gauss_nodes`` and ``subintervals`` (:class:`pursuit.cell2d.Cell2D`),
        in 3-D ``tol`` (relative volume accuracy of the adaptive mesh,
        default 1e-4; ``"fast"``: a level-2 start refined to 2e-4),
        ``level``, ``order`` and ``exact_crossings``
        (:class:`pursuit.cell3d.Cell3D`).  An unknown name is a ``TypeError``.

    Raises
    ------
    TypeError
        If ``estimate`` is not a :class:`setmem.Ellipsoid` or ``arena`` not an
        :class:`pursuit.arena.Arena` (or None).
    ValueError
        Naming the problem: dimension not 2 or 3, wrong array shape, NaN/inf
        entries, an arena of another dimension.
    InvalidConfigurationError
        Two coincident pursuers outside the estimate (with their indices):
        rejected rather than merged because the area is not differentiable
        in either of them there (the flux, and hence the policy, would be
        ill-defined).

    Notes
    -----
    ``bounded`` is an exact certificate; when it is False, ``measure`` is
    ``inf`` and every flux raises :class:`UnboundedCellError`.  With every
    pursuer inside the estimate nothing bounds the set.  Configurations of
    extreme size (coordinates beyond ``2^+-64``) are computed in a shifted
    frame scaled by a power of two, so no square over- or underflows.  In
    2-D with more than ``PREFILTER_MIN`` pursuers outside the estimate, a
    certified prefilter (:func:`pursuit.prefilter.prefilter`) drops those that
    cannot own a piece before the exact computation: the cell is the same and
    their flux is exactly zero.  In an arena the walls own the boundary where
    they cut it (owner ``-1 - k`` for wall ``k`` in :meth:`boundary`,
    :meth:`mesh`, :meth:`pieces`), carry no flux, and are nobody's
    neighbour; the centre flux then no longer equals ``-sum_i dA/dp_i``
    (Lemma 1 needs the walls to move with ``mu``).

    Examples
    --------
    >>> from setmem import Ellipsoid
    >>> S = SafeReachableSet(Ellipsoid.ball([0.0, 0.0], 0.5),
    ...                      [[2.0, 0.0], [-1.0, 2.0], [-1.0, -2.0]])
    >>> S.bounded, S.flux().shape
    (True, (3, 2))
    """

    def __init__(
        self, estimate: Ellipsoid, pursuers: Any, *, arena: Arena | None = None, **accuracy: Any
    ) -> None:
        if not isinstance(estimate, Ellipsoid):
            raise TypeError(f"estimate must be a setmem.Ellipsoid, got {type(estimate).__name__}")
        P = checked_pursuers(estimate, pursuers)
        _check_arena(arena, estimate.dim)
        self._build(estimate, P, arena, accuracy)

    def _build(
        self, estimate: Ellipsoid, P: np.ndarray, arena: Arena | None, accuracy: dict[str, Any]
    ) -> None:
        """The set of validated inputs: ``P`` a read-only float (N, d) array, ``arena`` None or of dim d.

        Also the body of :func:`pursuit._trusted.trusted_reachable_set` (data the loop made).
        """
        offsets = P - estimate.center  # once: the frame's spread, the inside and coincidence tests
        far = float(np.abs(offsets).max(initial=0.0))
        frame = Frame.of(estimate, P, far)
        local = frame.estimate(estimate)
        P_local = frame.points_in(P)
        inside, outside = split_outside(local, P_local, (offsets, far) if frame.identity else None)
        if estimate.dim == 2 and outside.size > PREFILTER_MIN:
            # only the pursuers that can own a piece enter the exact computation (proof:
            # pursuit.prefilter; the walls only cut pieces off, so it holds in an arena too)
            outside = outside[prefilter(local, P_local[outside])]
        self._estimate = estimate
        self._pursuers = P
        self._inside = inside
        self._frame = frame
        self._arena = arena
        self._index = outside  # cell pursuer k is pursuer self._index[k]
        self._cell: Cell | None = None
        if outside.size or arena is not None:  # in an arena even no pursuer leaves a bounded set
            Q = (
                P_local
                if outside.size == P.shape[0]
                else np.array(P_local[outside]).reshape(-1, estimate.dim)
            )
            Q.flags.writeable = False
            if arena is not None:
                accuracy["walls"] = frame.walls(arena)
            self._cell = (Cell2D if estimate.dim == 2 else Cell3D)(local, Q, **accuracy)

    # ------------------------------------------------------------------
    @property
    def estimate(self) -> Ellipsoid:
        """The estimate ``E(mu, Sigma)`` (a :class:`setmem.Ellipsoid`)."""
        return self._estimate

    @property
    def pursuers(self) -> np.ndarray:
        """Pursuer positions, read-only array of shape (N, d)."""
        return self._pursuers

    @property
    def inside(self) -> np.ndarray:
        """Which pursuers are inside or on the estimate (no constraint), read-only bools, shape (N,)."""
        return self._inside

    @property
    def arena(self) -> Arena | None:
        """The arena the set is cut by (None: the unbounded plane or space)."""
        return self._arena

    @property
    def dim(self) -> int:
        """Dimension ``d`` (2 or 3)."""
        return self._estimate.dim

    @property
    def cell(self) -> Cell | None:
        """The dimension-specific cell (:class:`pursuit.cells.Cell`) of the pursuers outside the estimate.

        In the frame of the computation (the given one unless the
        configuration is of extreme size) and with those pursuers only;
        None when every pursuer is inside the estimate.
        """
        return self._cell

    @property
    def bounded(self) -> bool:
        """True when every direction out of E is bounded by some pursuer or wall (always in an arena)."""
        return self._cell is not None and bool(self._cell.bounded)

    @property
    def measure(self) -> float:
        """Area (2-D) or volume (3-D) of the set; ``inf`` when unbounded."""
        if not self.bounded:
            return float("inf")
        assert self._cell is not None
        return float(self._frame.scaled(float(self._cell.measure), self.dim))

    @property
    def area(self) -> float:
        """Area of a 2-D set (``inf`` when unbounded); a 3-D set has :attr:`volume`."""
        if self.dim != 2:
            raise AttributeError("a 3-D safe-reachable set has a volume, not an area: use .volume, .measure")
        return self.measure

    @property
    def volume(self) -> float:
        """Volume of a 3-D set (``inf`` when unbounded); a 2-D set has :attr:`area`."""
        if self.dim != 3:
            raise AttributeError("a 2-D safe-reachable set has an area, not a volume: use .area or .measure")
        return self.measure

    @property
    def owners_present(self) -> np.ndarray:
        """Sorted indices of the pursuers owning part of the boundary."""
        if self._cell is None:
            return np.zeros(0, dtype=int)
        return self._index[np.asarray(self._cell.owners_present, dtype=int)]

    def _owners_out(self, owner: np.ndarray) -> np.ndarray:
        """Cell owners as owners of the set: pursuer ``k`` -> ``_index[k]``, a wall ``-1 - j`` unchanged."""
        if self._index.size == self._pursuers.shape[0] or self._index.size == 0:
            return owner
        return np.where(owner >= 0, self._index[np.clip(owner, 0, self._index.size - 1)], owner)

    def _bounded_cell(self) -> Cell:
        if not self.bounded or self._cell is None:
            raise UnboundedCellError(
                "the safe-reachable set is unbounded: its measure is infinite and the flux is undefined; "
                "add pursuers so that they surround the estimate"
            )
        return self._cell

    def _full(self, z: np.ndarray) -> np.ndarray:
        """Fluxes of the cell's pursuers as fluxes of all N pursuers (zero for those inside)."""
        z = self._frame.scaled(np.asarray(z), self.dim - 1)
        if self._index.size == self._pursuers.shape[0]:
            return z
        out = np.zeros(self._pursuers.shape)
        out[self._index] = z
        return out

    def flux(self, i: int | None = None, *, method: FluxMethod = "explicit") -> np.ndarray:
        """Area (volume) flux ``dA/dp_i``.

        Parameters
        ----------
        i : int, optional
            One pursuer: returns its flux, shape (d,), as
            :meth:`flux_pursuer`.  Default: all pursuers, shape (N, d).
        method : {"explicit", "implicit"}
            Paper eq. 6 (boundary Jacobian) or eq. 8 (implicit boundary).

        Raises
        ------
        UnboundedCellError
            If the set is unbounded.
        """
        if i is not None:
            return self.flux_pursuer(i, method=method)
        return self._full(self._bounded_cell().flux(method=method))

    def _pursuer(self, i: int) -> int:
        """``i`` as an index in [0, N), else a ``ValueError``."""
        N = self._pursuers.shape[0]
        if not (isinstance(i, (int, np.integer)) and -N <= i < N):
            raise ValueError(f"pursuer index must be an integer in [0, {N}), got {i!r}")
        return int(i) % N

    def flux_pursuer(self, i: int, *, method: FluxMethod = "explicit") -> np.ndarray:
        """Flux of one pursuer, shape (d,): integrates only its own boundary piece."""
        i = self._pursuer(i)
        cell = self._bounded_cell()
        k = int(np.searchsorted(self._index, i))
        if k == self._index.size or self._index[k] != i:  # inside E or filtered out: no piece, no flux
            return np.zeros(self.dim)
        return np.asarray(self._frame.scaled(np.asarray(cell.flux_pursuer(k, method=method)), self.dim - 1))

    def neighbours(self, i: int) -> np.ndarray:
        """Sorted pursuers whose pieces touch ``i``'s (2-D: adjacent arcs; 3-D: a shared mesh edge), (k,)."""
        i, ab = self._pursuer(i), touching_pairs(self._bounded_cell())
        b = ab[np.isin(ab[:, 0], np.flatnonzero(self._index == i)), 1]
        return np.setdiff1d(self._index[b[b >= 0]], [i])  # a wall (owner < 0) is nobody's neighbour

    def flux_center(self, *, method: FluxMethod = "explicit") -> np.ndarray:
        """Centre flux ``dA/dmu``, shape (d,); ``-sum_i dA/dp_i`` (Lemma 1) without an arena.

        In an arena the walls do not move with ``mu``, so the pieces they own
        add ``-int_walls n ds`` and Lemma 1 no longer holds.
        """
        z = self._bounded_cell().flux_center(method=method)
        return np.asarray(self._frame.scaled(np.asarray(z), self.dim - 1))

    def boundary(self, n: int = 200) -> tuple[np.ndarray, np.ndarray]:
        """About ``n`` points on the boundary and the index of the pursuer owning each.

        Returns
        -------
        points : ndarray, shape (n, d)
        owner : ndarray of int, shape (n,)
        """
        q, owner = self._bounded_cell().boundary(n)
        return self._frame.points_out(q), self._owners_out(np.asarray(owner, dtype=int))

    def mesh(self) -> BoundaryMesh:
        """The boundary as a simplicial mesh (segments in 2-D, triangles in 3-D) with owners."""
        m = self._bounded_cell().mesh()
        if self._frame.identity and self._index.size == self._pursuers.shape[0]:
            return m
        return BoundaryMesh(self._frame.points_out(m.vertices), m.elements, self._owners_out(m.owner))

    def pieces(self, n: int = 200) -> list[BoundaryPiece]:
        """The boundary split by owner (see :meth:`pursuit.cells.Cell.pieces`)."""
        pieces = self._bounded_cell().pieces(n)
        if self._frame.identity and self._index.size == self._pursuers.shape[0]:
            return pieces
        return [
            replace(
                p, owner=int(self._owners_out(np.array(p.owner))), vertices=self._frame.points_out(p.vertices)
            )
            for p in pieces
        ]

    def plot(self, ax: Any = None, velocities: np.ndarray | None = None) -> Any:
        """Draw the set (:func:`pursuit.plot.plot_cell`; the plotting layer is imported here, lazily)."""
        from .plot import plot_cell

        return plot_cell(self, ax=ax, velocities=velocities)

    def __repr__(self) -> str:
        return f"SafeReachableSet(dim={self.dim}, pursuers={self._pursuers.shape[0]}, bounded={self.bounded})"


def _check_arena(arena: Any, dim: int) -> None:
    """Raise unless ``arena`` is None or an :class:`Arena` of dimension ``dim``."""
    if arena is None:
        return
    if not isinstance(arena, Arena):
        raise TypeError(
            f"arena must be a pursuit.arena.Arena or None, got {type(arena).__name__} "
            "(use pursuit.arena.as_arena to parse a spec such as 'square:200')"
        )
    if arena.dim != dim:
        raise ValueError(f"the arena is {arena.dim}-D but the estimate is {dim}-D")
