"""The S-procedure SDP re-solved by calling Clarabel directly on data compiled from cvxpy.

:class:`FastOuterImageSDP` hands *the same* problem as
:class:`~setmem.sdp_problem.OuterImageSDP` to Clarabel without cvxpy's
per-solve Python overhead.  Once per size :class:`ConicMap` asks cvxpy for
the canonical conic data ``(c, A, b, cones)`` of that problem at zero and at
every unit perturbation of the parameters, which, the problem being DPP, is
an exact affine map of the parameter vector; a solve is then one sparse
matrix-vector product, one ``clarabel.DefaultSolver`` and a slice of the
primal solution at the columns of ``tau`` (found by inverting a labelled
dummy solution through cvxpy's own chain).  Cone order, PSD scaled-svec
convention and variable layout are therefore cvxpy's by construction, and
the compiled map is checked against cvxpy at a random point when built.

**State.**  A :class:`ConicMap` is immutable (read-only arrays) and depends
only on the size, so it is compiled once per process and shared (a memo
guarded by a lock).  A :class:`FastOuterImageSDP` adds its own solver
settings, its own sparse ``A`` whose values each solve overwrites (Clarabel
copies its input), and, built on demand, its own cvxpy reference problem.

The conic form is read through cvxpy internals (``dims_to_solver_cones``,
``chain.invert``, the ``dims`` object), which is why ``pyproject.toml`` pins
cvxpy to the tested minor version.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from numpy.typing import ArrayLike, NDArray

from ._validation import FloatArray
from .sdp_problem import OuterImageSDP, Quadric, SDPResult, n_params, parameter_vector

__all__ = ["CLARABEL_STATUS", "ConicMap", "FastOuterImageSDP", "clarabel_status", "conic_map"]

#: Clarabel's status -> the cvxpy status string the callers see (cvxpy's own
#: mapping, made explicit).  Anything not listed becomes ``"solver_error: <name>"``.
CLARABEL_STATUS = {
    "Solved": cp.OPTIMAL,
    "AlmostSolved": cp.OPTIMAL_INACCURATE,
    "PrimalInfeasible": cp.INFEASIBLE,
    "AlmostPrimalInfeasible": cp.INFEASIBLE_INACCURATE,
    "DualInfeasible": cp.UNBOUNDED,
    "AlmostDualInfeasible": cp.UNBOUNDED_INACCURATE,
    "MaxIterations": cp.USER_LIMIT,
    "MaxTime": cp.USER_LIMIT,
}
#: Statuses after which the primal point (and so ``tau``) is returned, as in cvxpy.
_SOLUTION_PRESENT = frozenset({cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.USER_LIMIT})
#: Relative agreement with cvxpy's own data demanded of the compiled map at build time.
_COMPILE_CHECK_RTOL = 1e-10


def clarabel_status(status: object) -> str:
    """The status string for a Clarabel ``SolverStatus`` (or its name).

    ``"optimal"`` only for ``Solved``; ``AlmostSolved`` is
    ``"optimal_inaccurate"``; the infeasible/unbounded/limit statuses map as
    in cvxpy; numerical failures give ``"solver_error: <name>"``.
    """
    name = str(status)
    return CLARABEL_STATUS.get(name, f"solver_error: {name}")


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


def _empty(n: int) -> sp.csc_array:
    """The zero ``n x n`` quadratic cost (read-only arrays)."""
    P = sp.csc_array((n, n))
    for arr in (P.data, P.indices, P.indptr):
        arr.flags.writeable = False
    return P


def _sparse_triplet(data: dict[str, Any]) -> tuple[sp.csc_array, FloatArray, FloatArray]:
    return sp.csc_array(data["A"]), np.asarray(data["b"], float), np.asarray(data["c"], float)


@dataclass(frozen=True)
class ConicMap:
    """The affine map ``[A.data; b; c] = D @ [1; p]`` of one size, with the cones and ``tau``'s columns."""

    D: sp.csr_array
    indices: NDArray[np.int64]
    indptr: NDArray[np.int64]
    shape: tuple[int, int]
    cones: tuple[Any, ...]
    tau_cols: NDArray[np.int64]
    P: sp.csc_array

    @property
    def nA(self) -> int:
        return len(self.indices)

    def matrices(self, v: FloatArray) -> tuple[sp.csc_matrix, FloatArray, FloatArray]:
        """``(A, b, c)`` at ``v = [1; p]``."""
        y = self.D @ v
        nA, nb = self.nA, self.shape[0]
        A = sp.csc_matrix((y[:nA], self.indices, self.indptr), shape=self.shape)
        return A, y[nA : nA + nb], y[nA + nb :]

    @classmethod
    def compile(cls, m: int, r: int, K: int) -> ConicMap:
        """Compile the map from a private :class:`OuterImageSDP` of this size, and check it."""
        ref = OuterImageSDP(m, r, K)
        n = ref.n_params
        data0, chain, inverse = ref.conic_data(np.zeros(n))
        dims = data0[cp.settings.DIMS] if hasattr(cp.settings, "DIMS") else data0["dims"]
        if data0.get("P") is not None:
            raise RuntimeError("unexpected quadratic objective in the S-procedure SDP")
        shape = data0["A"].shape
        base = [_sparse_triplet(data0)]
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            d, _, _ = ref.conic_data(e)
            if d["A"].shape != shape or d["dims"].__dict__ != dims.__dict__:
                raise RuntimeError("cvxpy's conic form changed shape between parameter values")
            base.append(_sparse_triplet(d))
        D, indices, indptr = _stack(base, shape)
        out = cls(
            D=D,
            indices=_frozen(indices),
            indptr=_frozen(indptr),
            shape=shape,
            cones=tuple(dims_to_solver_cones(dims)),
            tau_cols=_frozen(_columns_of(ref.tau, chain, inverse, shape)),
            P=_empty(shape[1]),
        )
        out._check(ref)
        return out

    def _check(self, ref: OuterImageSDP) -> None:
        """The compiled map reproduces cvxpy's data at a random parameter point."""
        rng = np.random.default_rng(12345)
        p = rng.standard_normal(ref.n_params)
        data, _, _ = ref.conic_data(p)
        A, b, c = self.matrices(np.concatenate([[1.0], p]))
        for mine, theirs in ((A.toarray(), data["A"].toarray()), (b, data["b"]), (c, data["c"])):
            scale = max(1.0, float(np.max(np.abs(theirs), initial=0.0)))
            if np.max(np.abs(mine - theirs), initial=0.0) > _COMPILE_CHECK_RTOL * scale:
                raise RuntimeError("the compiled conic data disagrees with cvxpy's")


def _stack(
    base: list[tuple[sp.csc_array, FloatArray, FloatArray]], shape: tuple[int, int]
) -> tuple[sp.csr_array, NDArray[np.int64], NDArray[np.int64]]:
    """``D`` with columns ``[data at 0, delta_1, ..., delta_n]`` on the union sparsity pattern of ``A``."""
    A0, b0, c0 = base[0]
    deltas = [(A - A0, b - b0, c - c0) for A, b, c in base[1:]]
    # common sparsity pattern of A over all parameter values (union), in CSC order
    pattern = abs(A0)
    for dA, _, _ in deltas:
        pattern = pattern + abs(dA)
    pattern = sp.csc_array(pattern)
    pattern.sort_indices()
    indptr = pattern.indptr.astype(np.int64)
    rows = pattern.indices.astype(np.int64)
    cols = np.repeat(np.arange(shape[1]), np.diff(indptr))

    def entries(A: sp.csc_array) -> FloatArray:
        return np.asarray(A.tocsr()[rows, cols]).ravel()

    colsA = [entries(A0)] + [entries(dA) for dA, _, _ in deltas]
    colsb = [b0] + [db for _, db, _ in deltas]
    colsc = [c0] + [dc for _, _, dc in deltas]
    D = sp.csr_array(np.vstack([np.column_stack(colsA), np.column_stack(colsb), np.column_stack(colsc)]))
    for arr in (D.data, D.indices, D.indptr):
        arr.flags.writeable = False
    return D, rows, indptr


def _columns_of(variable: cp.Variable, chain: Any, inverse: Any, shape: tuple[int, int]) -> NDArray[np.int64]:
    """Columns of ``variable`` in Clarabel's ``x``: invert a labelled dummy solution."""

    class _Labelled:  # the attributes cvxpy's CLARABEL.invert reads
        status = "Solved"
        x = np.arange(shape[1], dtype=float)
        z = np.zeros(shape[0])
        s = np.zeros(shape[0])
        obj_val = 0.0
        solve_time = 0.0
        iterations = 0

    sol = chain.invert(_Labelled(), inverse)
    cols = np.asarray(sol.primal_vars[variable.id], dtype=float).ravel()
    idx = np.rint(cols).astype(np.int64)
    if not np.array_equal(idx, cols) or len(set(idx.tolist())) != variable.size:
        raise RuntimeError("could not locate the tau columns in cvxpy's conic form")
    return idx


_MAPS: dict[tuple[int, int, int], ConicMap] = {}
_MAPS_LOCK = threading.Lock()


def conic_map(m: int, r: int, K: int) -> ConicMap:
    """The compiled map of size ``(m, r, K)``: compiled on first use, then shared (read-only)."""
    key = (int(m), int(r), int(K))
    with _MAPS_LOCK:
        if key not in _MAPS:
            _MAPS[key] = ConicMap.compile(*key)
        return _MAPS[key]


class FastOuterImageSDP:
    """:class:`~setmem.sdp_problem.OuterImageSDP` re-solved by calling Clarabel directly.

    Same problem, same answers, same :meth:`solve` signature; see the module
    docstring for how the conic data is compiled from cvxpy once per size.

    Parameters
    ----------
    m, r, K : int
        Sizes as in :class:`~setmem.sdp_problem.OuterImageSDP`.

    Attributes
    ----------
    reference : OuterImageSDP
        This object's own cvxpy problem of the same size (built on first use):
        its ``solve`` is the cvxpy route to the same problem and Clarabel input.
    problem : cvxpy.Problem
        ``reference.problem`` (DPP).
    n_params : int
        Length of the parameter vector ``p``; the data is ``[A.data; b; c] = D @ [1; p]``.
    """

    def __init__(self, m: int, r: int, K: int) -> None:
        self.m, self.r, self.K = m, r, K
        self._map = conic_map(m, r, K)
        self._iu = np.triu_indices(m)
        self.n_params = n_params(m, r, K)
        self._settings = clarabel.DefaultSettings()
        self._settings.verbose = False
        self._reference: OuterImageSDP | None = None
        # this problem's own A, its values overwritten by each solve: building a
        # fresh scipy matrix (format checks) cost more than the data update itself
        A0, _, _ = self._map.matrices(np.zeros(self.n_params + 1))
        self._A = A0
        self._cones = list(self._map.cones)

    @property
    def reference(self) -> OuterImageSDP:
        if self._reference is None:
            self._reference = OuterImageSDP(self.m, self.r, self.K)
        return self._reference

    @property
    def problem(self) -> cp.Problem:
        return self.reference.problem

    def _data(self, p: FloatArray) -> tuple[dict[str, Any], Any, Any]:
        return self.reference.conic_data(p)

    def _matrices(self, v: FloatArray) -> tuple[sp.csc_matrix, FloatArray, FloatArray]:
        """``(A, b, c)`` at ``v = [1; p]``, ``A`` being this problem's buffer (valid until the next call).

        Clarabel copies its input when a solver is built, so the buffer may be
        overwritten afterwards.
        """
        y = self._map.D @ v
        nA, nb = self._map.nA, self._map.shape[0]
        self._A.data[:] = y[:nA]
        return self._A, y[nA : nA + nb], y[nA + nb :]

    def solve(self, T: ArrayLike, quadrics: Sequence[Quadric]) -> SDPResult:
        """As :meth:`OuterImageSDP.solve`; never raises for solver trouble.

        Raises
        ------
        ValueError
            If ``T`` is not ``(r, m)`` or the quadrics are not ``K`` triples of size ``m``.
        """
        if np.shape(T) != (self.r, self.m) or len(quadrics) != self.K:
            raise ValueError(
                f"expected T of shape {(self.r, self.m)} and {self.K} quadrics, "
                f"got T {np.shape(T)} and {len(quadrics)}"
            )
        v = parameter_vector(T, quadrics, self._iu)
        if v.shape[0] != self.n_params + 1:
            raise ValueError(f"expected data of size (m, r, K) = {(self.m, self.r, self.K)}")
        if not np.all(np.isfinite(v)):
            return SDPResult("solver_error: non-finite problem data", None)
        A, b, c = self._matrices(v)
        try:
            solution = clarabel.DefaultSolver(self._map.P, c, A, b, self._cones, self._settings).solve()
        except (ValueError, RuntimeError, TypeError) as exc:  # bad data reported by the bindings
            return SDPResult(f"solver_error: {exc}", None)
        status = clarabel_status(solution.status)
        tau = np.asarray(solution.x, dtype=float)[self._map.tau_cols]
        finite = bool(np.all(np.isfinite(tau))) and len(tau) == self.K
        if status not in _SOLUTION_PRESENT:
            # no solution, but the last iterate: a starting frame for a re-solve
            return SDPResult(status, None, np.maximum(tau, 0.0) if finite else None)
        if not finite:
            return SDPResult(f"solver_error: non-finite multipliers ({status})", None)
        return SDPResult(status, np.maximum(tau, 0.0))
