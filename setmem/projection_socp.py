"""The Euclidean projection onto an ellipsoid as a second-order cone program (a reference).

``min_u |c + L u - q|^2  s.t. |u| <= 1`` with ``L = Q^{1/2}``, posed in cvxpy
with ``Parameter``s (DPP) and solved by Clarabel; ``method="socp"`` of
:meth:`setmem.Ellipsoid.closest_point`.  It shares nothing with the secular
Newton iteration of :mod:`setmem.projection`, which it checks.

**Ownership.**  Re-solving means assigning ``Parameter`` values, i.e. mutating
the problem, so a problem must never be shared between threads.  Each thread
keeps its own problems, one per dimension, in a :class:`threading.local`
(built on first use in that thread, then re-solved): a call in one thread
cannot change the data of a solve in another, and a loop over many points
still pays for one build per dimension.

cvxpy is imported on the first build, not with :mod:`setmem`: most users never
pose the SOCP and the import costs most of ``import setmem``.
"""

from __future__ import annotations

import threading
import warnings
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import numpy as np

from ._validation import FloatArray

if TYPE_CHECKING:
    import cvxpy as cp

    from .ellipsoid import Ellipsoid

__all__ = ["ProjectionSOCP", "closest_socp", "projection_socp"]

# The optimum is flat along the boundary, so the solution is only accurate to
# ~sqrt(gap): solve at a robust and at a tight gap and keep the better point
# (a tight solve sometimes stalls short of its target).
_TOLERANCES: tuple[dict[str, Any], ...] = (
    dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, tol_ktratio=1e-8),
    dict(tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12, tol_ktratio=1e-8, max_iter=200),
)


class ProjectionSOCP(NamedTuple):
    """The parametrised SOCP ``min |L u + r|^2 s.t. |u| <= 1`` of one dimension (DPP)."""

    problem: cp.Problem
    u: cp.Variable
    L: cp.Parameter
    r: cp.Parameter

    @classmethod
    def build(cls, dim: int) -> ProjectionSOCP:
        """A new problem for ``R^dim``.

        The squared objective keeps the solver accurate when ``q`` is inside (a
        zero optimum of the non-smooth norm is only found to ~sqrt(tolerance)).
        """
        import cvxpy as cp  # lazy: see the module docstring

        u = cp.Variable(dim)
        L = cp.Parameter((dim, dim))
        r = cp.Parameter(dim)
        problem = cp.Problem(cp.Minimize(cp.sum_squares(L @ u + r)), [cp.norm(u) <= 1])
        if not problem.is_dpp():
            raise RuntimeError("the projection SOCP is not DPP")
        return cls(problem, u, L, r)


_local = threading.local()


def projection_socp(dim: int) -> ProjectionSOCP:
    """This thread's projection SOCP of dimension ``dim`` (built on first use)."""
    problems: dict[int, ProjectionSOCP] = _local.__dict__.setdefault("problems", {})
    if dim not in problems:
        problems[dim] = ProjectionSOCP.build(dim)
    return problems[dim]


def _best_point(socp: ProjectionSOCP) -> FloatArray | None:
    """Solve at each of ``_TOLERANCES``; the feasible ``u`` of least objective, or ``None``."""
    import cvxpy as cp  # already imported by ProjectionSOCP.build

    problem, u, L, r = socp
    best, best_val = None, np.inf
    for tol in _TOLERANCES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate": status checked below
            problem.solve(solver=cp.CLARABEL, **tol)
        if problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and u.value is not None:
            uk = u.value / max(1.0, float(np.linalg.norm(u.value)))  # feasible exactly
            Lv, rv = cast(FloatArray, L.value), cast(FloatArray, r.value)
            val = float(np.sum((Lv @ uk + rv) ** 2))
            if val < best_val:
                best, best_val = uk, val
    return best


def closest_socp(E: Ellipsoid, Q: FloatArray) -> FloatArray:
    """Closest points of ``E`` to the rows of ``Q`` by the SOCP, one solve pair per row."""
    socp = projection_socp(E.dim)
    sqrtQ = E.sqrt_shape
    P = np.empty_like(Q)
    for k, q in enumerate(Q):
        # scale the problem to unit size: the solver's tolerances are relative
        s = max(1.0, float(np.linalg.norm(q - E.center)))
        socp.L.value = sqrtQ / s
        socp.r.value = (E.center - q) / s
        best = _best_point(socp)
        if best is None:
            raise RuntimeError(f"projection SOCP failed with status {socp.problem.status!r}")
        P[k] = E.center + sqrtQ @ best
    return P
