"""Who estimates the evader: one shared filter, or one guaranteed filter per pursuer.

The mode is :attr:`pursuit.simulation.PursuitConfig.estimates`, one of
:data:`ESTIMATES`:

``"shared"`` (the paper, the default)
    One filter fed by the sensing model's measurement(s); every pursuer acts
    on its estimate ``E``.
``"independent"`` (the paper's future work)
    Pursuer ``i`` runs its own filter (the configured factory, from the same
    prior) from its own sensor only: ``y_i = e + w_i``, ``|w_i| <=
    max(floor, factor |p_i - e|)`` (:meth:`pursuit.sensing.Sensing.measure_pursuer`,
    the bound from ``i``'s own predicted estimate, so guaranteed).  It
    computes its decision from its own ``E_i``: the policy is asked with
    ``E_i`` and all positions, and ``i`` takes its own row of the velocities.
``"neighbours"``
    As ``"independent"``, and pursuer ``i`` also fuses the measurements of
    its neighbours, the pursuers whose boundary pieces touch its own in its
    own cell (:meth:`pursuit.SafeReachableSet.neighbours` of the cell of
    ``E_i``, as it decided at the start of the last control step).  Where
    that cell is undefined (``i`` inside ``E_i``) or unbounded, the last
    known neighbours are kept (none at the start).  Each neighbour's
    measurement carries its own guaranteed bound, so the fused update is
    still guaranteed.

Every per-pursuer estimate contains the truth (each is a guaranteed
filter); :attr:`PursuerEstimates.violations` counts, per pursuer, the
updates after which it did not (expected all 0).  What the loop records as
"the" estimate in these modes is the team's view, the smallest (by volume)
of the pursuers' estimates.

Also the pieces of the loop's decision record: :class:`Plan`,
:func:`shared_plan` and :func:`area_increase` (Theorem 1 in discrete time).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from setmem import Ellipsoid, Measurement, minkowski_sum

from ._vocabulary import check_choice
from .arena_cells import proves_unbounded, pursuers_inside, reachable_set
from .errors import InvalidConfigurationError, UnboundedCellError
from .filters import make_filter
from .policies import CONTAINS_TOL, decide
from .protocols import Filter, FilterFactory, Policy
from .reachable import SafeReachableSet

__all__ = [
    "ESTIMATES",
    "Plan",
    "PursuerEstimates",
    "area_increase",
    "check_estimates",
    "recorded_plan",
    "shared_plan",
]

#: Estimation modes (module doc).
ESTIMATES = ("shared", "independent", "neighbours")


def check_estimates(mode: Any, sensing: Any) -> str:
    """``mode`` if it is in :data:`ESTIMATES` and ``sensing`` supports it, else a clear error."""
    if not isinstance(mode, str):
        raise TypeError(f"estimates must be a name in {ESTIMATES}, got {type(mode).__name__} {mode!r}")
    check_choice(mode, ESTIMATES, "estimates")
    if mode != "shared" and not callable(getattr(sensing, "measure_pursuer", None)):
        raise TypeError(
            f"estimates={mode!r} needs a sensing model with measure_pursuer(evader, pursuer, predicted, rng) "
            f"(one pursuer's own sensor), which {type(sensing).__name__} lacks"
        )
    return mode


class Plan:
    """The pursuers' decision at one control step, and what the loop records of it.

    Attributes
    ----------
    velocities : ndarray, shape (N, d)
    cell : SafeReachableSet or None
        The cell of the pursuers outside the (recorded) estimate; None when
        every pursuer is inside it.  A plan made with ``unbounded=build``
        (a cell proven unbounded, :func:`pursuit.arena_cells.proves_unbounded`)
        builds it with ``build()`` only when this attribute is read: the loop
        needs no more of it than :attr:`bounded` and :attr:`measure`.
    inside : ndarray of bool, shape (N,)
        Pursuers inside that estimate.
    fallback : bool
    """

    __slots__ = ("_build", "_cell", "fallback", "inside", "velocities")

    def __init__(
        self,
        velocities: np.ndarray,
        cell: SafeReachableSet | None,
        inside: np.ndarray,
        fallback: bool,
        *,
        unbounded: Callable[[], SafeReachableSet] | None = None,
    ) -> None:
        self.velocities, self.inside, self.fallback = velocities, inside, fallback
        self._cell, self._build = cell, unbounded

    @property
    def cell(self) -> SafeReachableSet | None:
        """The cell (built now if it was proven unbounded and not yet built)."""
        if self._build is not None:
            self._cell, self._build = self._build(), None
        return self._cell

    @property
    def bounded(self) -> bool:
        """There is a cell and it is bounded (known without building one proven unbounded)."""
        if self._build is not None:
            return False
        return self._cell is not None and self._cell.bounded

    @property
    def measure(self) -> float:
        """The recorded ``A_E``: the cell's measure, ``inf`` when there is none or it is unbounded."""
        if self._build is not None or self._cell is None:
            return float("inf")
        return self._cell.measure

    def __repr__(self) -> str:
        cell = "proven unbounded" if self._build is not None else repr(self._cell)
        U, inside = self.velocities, self.inside
        return f"Plan(velocities={U!r}, cell={cell}, inside={inside!r}, fallback={self.fallback})"


def recorded_plan(U: np.ndarray, estimate: Ellipsoid, P: np.ndarray, arena: Any, fallback: bool) -> Plan:
    """A plan of velocities ``U`` made without a cell, with the cell of the record.

    The cell of the pursuers outside ``estimate`` (``V_E ∩ arena`` in an
    arena), as :func:`pursuit.policies.outside_cell` builds it; in the plane,
    one that :func:`~pursuit.arena_cells.proves_unbounded` proves unbounded
    is left to be built when :attr:`Plan.cell` is read.
    """
    inside = pursuers_inside(estimate, P, CONTAINS_TOL)
    outside = P[~inside]
    if not outside.shape[0]:
        return Plan(U, None, inside, fallback)
    if arena is None and proves_unbounded(estimate, outside):
        return Plan(U, None, inside, fallback, unbounded=lambda: reachable_set(estimate, outside))
    return Plan(U, reachable_set(estimate, outside, arena), inside, fallback)


def shared_plan(policy: Policy, estimate: Ellipsoid, P: np.ndarray, arena: Any = None) -> Plan:
    """The policy's plan on one estimate for all pursuers (the cell, in ``arena``, built if not given)."""
    d = decide(policy, estimate, P)
    U = np.asarray(d.velocities, dtype=float)
    if d.cell is None:
        return recorded_plan(U, estimate, P, arena, bool(d.fallback))
    return Plan(U, d.cell, pursuers_inside(estimate, P, CONTAINS_TOL), bool(d.fallback))


def area_increase(estimate: Ellipsoid, plan: Plan, P_next: np.ndarray, arena: Any = None) -> float:
    """Relative change of ``A_E`` when only the pursuers move (nan if undefined, inf if unbounded).

    With an ``arena`` the cells are ``V_E ∩ arena`` (``plan.cell`` must be built in it too).
    """
    if not plan.bounded or np.any(plan.inside):
        return float("nan")
    S = plan.cell
    assert S is not None
    if np.any(estimate.contains(P_next, tol=CONTAINS_TOL)):
        return float("nan")
    try:
        after = reachable_set(estimate, P_next, arena)
    except InvalidConfigurationError:  # e.g. two pursuers met
        return float("nan")
    if not after.bounded:
        return float("inf")
    return float((after.measure - S.measure) / S.measure)


def _row(P: np.ndarray, p: np.ndarray) -> int:
    """The index of row ``p`` in ``P`` (pursuers are pairwise distinct), -1 if absent."""
    hit = np.flatnonzero(np.all(P == p, axis=1))
    return int(hit[0]) if hit.size else -1


def cell_neighbours(cell: SafeReachableSet | None, P: np.ndarray, i: int) -> np.ndarray | None:
    """Pursuer ``i``'s neighbours in ``cell`` (built on some of the rows of ``P``) as indices of ``P``.

    None when they are not defined: no cell, unbounded, or ``i`` not one of its pursuers.
    """
    if cell is None or not cell.bounded:
        return None
    k = _row(np.asarray(cell.pursuers), P[i])
    if k < 0:
        return None
    try:
        near = cell.neighbours(k)
    except UnboundedCellError:
        return None
    return np.array(sorted(_row(P, np.asarray(cell.pursuers)[j]) for j in near), dtype=int)


class PursuerEstimates:
    """One guaranteed filter per pursuer (modes ``"independent"`` and ``"neighbours"``, module doc).

    Parameters
    ----------
    spec : str or FilterFactory
        The configured filter (name or factory), one fresh filter per pursuer.
    prior : setmem.Ellipsoid
        The initial estimate, shared by all.
    n : int
        Number of pursuers ``N``.
    mode : {"independent", "neighbours"}

    Attributes
    ----------
    filters : list of Filter
        Pursuer ``i``'s filter; ``filters[i].estimate`` is its ``E_i``.
    neighbours : list of ndarray of int
        Whose measurements pursuer ``i`` fuses besides its own (empty in ``"independent"``).
    violations : ndarray of int, shape (N,)
        Updates after which ``E_i`` did not contain the true evader.
    undefined : int
        Decisions at which a pursuer's neighbours were undefined (kept from before).
    """

    def __init__(self, spec: str | FilterFactory, prior: Ellipsoid, n: int, mode: str) -> None:
        if mode not in ESTIMATES[1:]:
            raise ValueError(f"per-pursuer estimates need mode 'independent' or 'neighbours', got {mode!r}")
        self.mode = mode
        self.filters: list[Filter] = [make_filter(spec, prior) for _ in range(n)]
        self.neighbours = [np.zeros(0, dtype=int) for _ in range(n)]
        self.violations = np.zeros(n, dtype=int)
        self.undefined = 0

    @property
    def view(self) -> int:
        """The pursuer whose estimate is the smallest by volume (``log det``; flat ones first)."""
        logdets = [float(np.sum(np.log(np.maximum(f.estimate.eig[0], 0.0)))) for f in self.filters]
        return int(np.argmin(logdets))

    @property
    def estimate(self) -> Ellipsoid:
        """The team's recorded view: the smallest of the pursuers' estimates."""
        return self.filters[self.view].estimate

    def plan(self, policy: Policy, P: np.ndarray, arena: Any = None) -> Plan:
        """Each pursuer's own row of the policy's velocities on its own estimate; the view's cell.

        With an ``arena`` every cell is ``V_E_i ∩ arena``.

        In ``"neighbours"`` mode also updates each pursuer's neighbours from its own cell.
        """
        U, fallback, view = np.empty_like(P), False, self.view
        plan = None
        for i, f in enumerate(self.filters):
            own = (
                shared_plan(policy, f.estimate, P, arena) if self.mode == "neighbours" or i == view else None
            )
            d = own if own is not None else decide(policy, f.estimate, P)
            U[i] = np.asarray(d.velocities, dtype=float)[i]
            fallback |= bool(d.fallback)
            if own is not None and self.mode == "neighbours":
                near = None if own.inside[i] or not own.bounded else cell_neighbours(own.cell, P, i)
                self.undefined += near is None
                self.neighbours[i] = self.neighbours[i] if near is None else near
            plan = own if i == view else plan
        assert plan is not None
        return Plan(U, plan.cell, plan.inside, fallback)

    def step(
        self, sensing: Any, evader: np.ndarray, P: np.ndarray, reach: Ellipsoid, rng: np.random.Generator
    ) -> None:
        """Each pursuer measures with its own sensor, predicts with ``reach``, updates (+ neighbours')."""
        own: list[Measurement] = []
        for f, p in zip(self.filters, P, strict=True):
            predicted = minkowski_sum(f.estimate, reach, method="trace")
            own.append(sensing.measure_pursuer(evader, p, predicted, rng))
        for i, f in enumerate(self.filters):
            f.predict(reach)
            f.update([own[i]] + [own[j] for j in self.neighbours[i]])
            self.violations[i] += not bool(f.estimate.contains(evader, tol=CONTAINS_TOL))
