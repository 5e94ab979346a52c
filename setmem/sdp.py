"""Minimum-volume outer ellipsoids by the S-procedure, as SDPs in cvxpy + Clarabel.

One problem covers every outer bound of the package.  Let ``z in R^m`` satisfy
``K`` quadratic inequalities ``f_k(z) = z^T P_k z - 2 q_k^T z + s_k <= 0`` and
look for the smallest ellipsoid ``{y | |G y + h| <= 1}`` containing the image
``y = T z`` (``T`` is ``r x m``).  By the S-procedure (Boyd & Vandenberghe,
Sec. 8.4; Polyak et al.) it suffices that some ``tau >= 0`` gives
``|G T z + h|^2 - 1 <= sum_k tau_k f_k(z)`` for all ``z``, i.e. the LMI

.. math::
    \\begin{bmatrix} \\sum_k \\tau_k P_k & -\\sum_k \\tau_k q_k & (G T)^T \\\\
    \\cdot & 1 + \\sum_k \\tau_k s_k & h^T \\\\ G T & h & I \\end{bmatrix} \\succeq 0,

and we maximise ``log det G``.  Minkowski sums take ``z = (u_1, ..., u_K)``
with ``f_k = |u_k|^2 - 1`` and ``T = [L_1 ... L_K]``; intersections take
``z = u`` in the first set's own coordinates; the fused predict-update step
takes ``z = (u_E, u_W)`` and pulls each measurement back to ``z``.

**The guarantee does not rest on the solver.**  For *any* ``tau >= 0`` the set
``Z_tau = {z | sum_k tau_k f_k(z) <= 0}`` contains every feasible ``z``; when
``X = sum tau_k P_k`` is positive definite it is the ellipsoid
``{(z - z0)^T X (z - z0) <= kappa}``, ``z0 = X^-1 sum tau_k q_k``,
``kappa = z0^T X z0 - sum tau_k s_k``, and its image ``T Z_tau`` contains the
true set.  :func:`setmem.outer.certified_image` returns that image, computed
in closed form (from the SVD of the stacked factors) from the solver's
multipliers: at the optimum it equals the SDP's ellipsoid, and a solver that
stops at its tolerance can only make it slightly larger, never wrong.
``kappa < 0`` certifies that the constraints have no common point.

Each problem is built once per size ``(m, r, K)`` with cvxpy ``Parameter``s
(it is DPP) and re-solved.

Two backends solve it.  :class:`OuterImageSDP` (``backend="cvxpy"``) is the
readable reference: it sets the ``Parameter`` values and calls
``problem.solve``.  :class:`FastOuterImageSDP` (``backend="clarabel"``, the
default of :func:`outer_image_problem`) hands *the same* problem to Clarabel
without cvxpy's per-solve Python overhead: once per size it asks cvxpy for
the canonical conic data ``(c, A, b, cones)`` of that problem at zero and at
every unit perturbation of the parameters, which, the problem being DPP, is
an exact affine map of the parameter vector; a solve is then one sparse
matrix-vector product, one ``clarabel.DefaultSolver`` and a slice of the
primal solution at the columns of ``tau`` (found by inverting a labelled
dummy solution through cvxpy's own chain).  Cone order, PSD scaled-svec
convention and variable layout are therefore cvxpy's by construction, and
the compiled map is checked against cvxpy at a random point when built.
"""

from __future__ import annotations

import functools
import warnings
from dataclasses import dataclass

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones

__all__ = [
    "BACKENDS",
    "FastOuterImageSDP",
    "OuterImageSDP",
    "SDPResult",
    "clarabel_status",
    "outer_image_problem",
]

#: Backends of :func:`outer_image_problem`; the first is the default.
BACKENDS = ("clarabel", "cvxpy")


@dataclass(frozen=True)
class SDPResult:
    """Outcome of one S-procedure solve.

    Attributes
    ----------
    status : str
        cvxpy status string.
    tau : ndarray or None, shape (K,)
        S-procedure multipliers (clipped at 0) if the solver returned any.
    """

    status: str
    tau: np.ndarray | None

    @property
    def optimal(self):
        return self.status == cp.OPTIMAL


class OuterImageSDP:
    """The parametrised S-procedure SDP for ``K`` quadrics in ``R^m`` imaged into ``R^r``.

    Parameters
    ----------
    m : int
        Dimension of the constraint space ``z``.
    r : int
        Dimension of the image ``y = T z``.
    K : int
        Number of quadratic constraints.
    """

    def __init__(self, m, r, K):
        self.m, self.r, self.K = m, r, K
        self.T = cp.Parameter((r, m), name="T")
        self.P = [cp.Parameter((m, m), symmetric=True, name=f"P{k}") for k in range(K)]
        self.q = [cp.Parameter(m, name=f"q{k}") for k in range(K)]
        self.s = cp.Parameter(K, name="s")
        self.G = cp.Variable((r, r), symmetric=True, name="G")
        self.h = cp.Variable(r, name="h")
        self.tau = cp.Variable(K, nonneg=True, name="tau")
        tau = self.tau
        X = sum(tau[k] * self.P[k] for k in range(K))
        bq = sum(tau[k] * self.q[k] for k in range(K))
        GT = self.G @ self.T
        corner = cp.reshape(1 + self.s @ tau, (1, 1), order="C")
        bq_col = cp.reshape(bq, (m, 1), order="C")
        h_col = cp.reshape(self.h, (r, 1), order="C")
        M = cp.bmat(
            [
                [X, -bq_col, GT.T],
                [-bq_col.T, corner, h_col.T],
                [GT, h_col, np.eye(r)],
            ]
        )
        self.problem = cp.Problem(cp.Maximize(cp.log_det(self.G)), [M >> 0])

    def solve(self, T, quadrics):
        """Solve for the image under ``T`` of ``{z | f_k(z) <= 0}``; quadrics as ``(P, q, s)``."""
        self.T.value = T
        s = np.empty(self.K)
        for k, (P, q, sk) in enumerate(quadrics):
            self.P[k].value = 0.5 * (P + P.T)
            self.q[k].value = q
            s[k] = sk
        self.s.value = s
        try:
            with warnings.catch_warnings():
                # the status is mapped on purpose by the caller; cvxpy's own warning is noise here
                warnings.simplefilter("ignore", UserWarning)
                self.problem.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as exc:
            return SDPResult(f"solver_error: {exc}", None)
        tau = None if self.tau.value is None else np.maximum(np.asarray(self.tau.value, dtype=float), 0.0)
        return SDPResult(self.problem.status, tau)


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


def clarabel_status(status):
    """The status string for a Clarabel ``SolverStatus`` (or its name).

    ``"optimal"`` only for ``Solved``; ``AlmostSolved`` is
    ``"optimal_inaccurate"``; the infeasible/unbounded/limit statuses map as
    in cvxpy; numerical failures give ``"solver_error: <name>"``.
    """
    name = str(status)
    return CLARABEL_STATUS.get(name, f"solver_error: {name}")


class FastOuterImageSDP:
    """:class:`OuterImageSDP` re-solved by calling Clarabel directly.

    Same problem, same answers, same :meth:`solve` signature; see the module
    docstring for how the conic data is compiled from cvxpy once per size.

    Parameters
    ----------
    m, r, K : int
        Sizes as in :class:`OuterImageSDP`.

    Attributes
    ----------
    reference : OuterImageSDP
        The cvxpy problem the data is compiled from (its ``solve`` is the
        cvxpy route to the same problem and the same Clarabel input).
    problem : cvxpy.Problem
        ``reference.problem`` (DPP).
    n_params : int
        Length of the parameter vector ``p`` (``T`` row-major, the upper
        triangles of the ``P_k``, the ``q_k``, ``s``); the data is
        ``[A.data; b; c] = D @ [1; p]``.
    """

    def __init__(self, m, r, K):
        self.m, self.r, self.K = m, r, K
        self.reference = OuterImageSDP(m, r, K)
        self.problem = self.reference.problem
        self._iu = np.triu_indices(m)
        ntri = len(self._iu[0])
        self.n_params = r * m + K * ntri + K * m + K
        self._settings = clarabel.DefaultSettings()
        self._settings.verbose = False
        self._compile()

    # -- parameter vector <-> cvxpy Parameters ----------------------------------
    def _vector(self, T, quadrics):
        """``[1; p]`` from the problem data (``P`` symmetrised, upper triangle)."""
        parts = [np.ones(1), np.asarray(T, dtype=float).ravel()]
        qs, ss = [], []
        for P, q, sk in quadrics:
            P = np.asarray(P, dtype=float)
            parts.append((0.5 * (P + P.T))[self._iu])
            qs.append(np.asarray(q, dtype=float))
            ss.append(sk)
        return np.concatenate(parts + qs + [np.asarray(ss, dtype=float)])

    def _assign(self, p):
        """Set the reference problem's Parameters from a parameter vector ``p``."""
        m, r, K, ref = self.m, self.r, self.K, self.reference
        o = r * m
        ref.T.value = p[:o].reshape(r, m)
        ntri = len(self._iu[0])
        for k in range(K):
            U = np.zeros((m, m))
            U[self._iu] = p[o : o + ntri]
            ref.P[k].value = U + np.triu(U, 1).T
            o += ntri
        for k in range(K):
            ref.q[k].value = p[o : o + m]
            o += m
        ref.s.value = p[o : o + K]

    def _data(self, p):
        self._assign(p)
        data, chain, inverse = self.problem.get_problem_data(cp.CLARABEL, solver_opts={})
        return data, chain, inverse

    # -- compile once ---------------------------------------------------------
    def _compile(self):
        n = self.n_params
        data0, chain, inverse = self._data(np.zeros(n))
        dims = data0[cp.settings.DIMS] if hasattr(cp.settings, "DIMS") else data0["dims"]
        if data0.get("P") is not None:
            raise RuntimeError("unexpected quadratic objective in the S-procedure SDP")
        shape = data0["A"].shape
        base = [(sp.csc_array(data0["A"]), np.asarray(data0["b"], float), np.asarray(data0["c"], float))]
        for j in range(n):
            e = np.zeros(n)
            e[j] = 1.0
            d, _, _ = self._data(e)
            if d["A"].shape != shape or d["dims"].__dict__ != dims.__dict__:
                raise RuntimeError("cvxpy's conic form changed shape between parameter values")
            base.append((sp.csc_array(d["A"]), np.asarray(d["b"], float), np.asarray(d["c"], float)))
        A0, b0, c0 = base[0]
        deltas = [(A - A0, b - b0, c - c0) for A, b, c in base[1:]]
        # common sparsity pattern of A over all parameter values (union), in CSC order
        pattern = abs(A0)
        for dA, _, _ in deltas:
            pattern = pattern + abs(dA)
        pattern = sp.csc_array(pattern)
        pattern.sort_indices()
        self._indptr = pattern.indptr.astype(np.int64)
        self._indices = pattern.indices.astype(np.int64)
        rows = self._indices
        cols = np.repeat(np.arange(shape[1]), np.diff(self._indptr))

        def entries(A):
            return np.asarray(A.tocsr()[rows, cols]).ravel()

        colsA = [entries(A0)] + [entries(dA) for dA, _, _ in deltas]
        colsb = [b0] + [db for _, db, _ in deltas]
        colsc = [c0] + [dc for _, _, dc in deltas]
        D = np.vstack([np.column_stack(colsA), np.column_stack(colsb), np.column_stack(colsc)])
        self._D = sp.csr_array(D)
        self._nA, self._nb = len(rows), shape[0]
        self._shape = shape
        self._cones = dims_to_solver_cones(dims)
        self._P = sp.csc_array(shape[1:] * 2)
        self._tau_cols = self._columns_of(self.reference.tau, chain, inverse, shape)
        self._check()

    def _columns_of(self, variable, chain, inverse, shape):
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

    def _check(self):
        """The compiled map reproduces cvxpy's data at a random parameter point."""
        rng = np.random.default_rng(12345)
        p = rng.standard_normal(self.n_params)
        data, _, _ = self._data(p)
        A, b, c = self._matrices(np.concatenate([[1.0], p]))
        for mine, theirs in ((A.toarray(), data["A"].toarray()), (b, data["b"]), (c, data["c"])):
            scale = max(1.0, float(np.max(np.abs(theirs), initial=0.0)))
            if np.max(np.abs(mine - theirs), initial=0.0) > _COMPILE_CHECK_RTOL * scale:
                raise RuntimeError("the compiled conic data disagrees with cvxpy's")

    def _matrices(self, v):
        y = self._D @ v
        nA, nb = self._nA, self._nb
        A = sp.csc_matrix((y[:nA], self._indices, self._indptr), shape=self._shape)
        return A, y[nA : nA + nb], y[nA + nb :]

    # -- solve ------------------------------------------------------------------
    def solve(self, T, quadrics):
        """As :meth:`OuterImageSDP.solve`; never raises for solver trouble."""
        v = self._vector(T, quadrics)
        if v.shape[0] != self.n_params + 1:
            raise ValueError(f"expected data of size (m, r, K) = {(self.m, self.r, self.K)}")
        if not np.all(np.isfinite(v)):
            return SDPResult("solver_error: non-finite problem data", None)
        A, b, c = self._matrices(v)
        try:
            solution = clarabel.DefaultSolver(self._P, c, A, b, self._cones, self._settings).solve()
        except (ValueError, RuntimeError, TypeError) as exc:  # bad data reported by the bindings
            return SDPResult(f"solver_error: {exc}", None)
        status = clarabel_status(solution.status)
        if status not in _SOLUTION_PRESENT:
            return SDPResult(status, None)
        x = np.asarray(solution.x, dtype=float)
        tau = x[self._tau_cols]
        if not np.all(np.isfinite(tau)):
            return SDPResult(f"solver_error: non-finite multipliers ({status})", None)
        return SDPResult(status, np.maximum(tau, 0.0))


@functools.lru_cache(maxsize=64)
def outer_image_problem(m, r, K, backend="clarabel"):
    """The cached S-procedure SDP of one size (built once, re-solved).

    Parameters
    ----------
    m, r, K : int
        Sizes (see :class:`OuterImageSDP`).
    backend : {"clarabel", "cvxpy"}
        ``"clarabel"``: :class:`FastOuterImageSDP` (default);
        ``"cvxpy"``: the reference :class:`OuterImageSDP`.
    """
    if backend == "clarabel":
        return FastOuterImageSDP(m, r, K)
    if backend == "cvxpy":
        return OuterImageSDP(m, r, K)
    raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
