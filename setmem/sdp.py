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
true set.  :func:`setmem.sdp_route.certified_image` returns that image, computed
in closed form (from the SVD of the stacked factors) from the solver's
multipliers: at the optimum it equals the SDP's ellipsoid, and a solver that
stops at its tolerance can only make it slightly larger, never wrong.
``kappa < 0`` certifies that the constraints have no common point.

**Conditioning.**  The problem is the same in every affine frame of ``z``
and for every positive scaling of the constraints, so badly scaled data
(near-exact sensors, nearly tangent sets) are re-posed where the
S-procedure ellipsoid of a guess of the multipliers is the unit ball, and
re-solved from the last iterate when a solve stalls
(:func:`setmem.sdp_route.conditioned_solve`); the certificate is rebuilt in
that frame with the rounding of the pulled-back constraints allowed for.

Each problem is built once per size ``(m, r, K)`` with cvxpy ``Parameter``s
(it is DPP) and re-solved.  cvxpy and Clarabel are imported when the first
problem is built (or a backend name below is first read), not with
:mod:`setmem`: they cost most of its import, and the closed-form methods
never need them.

Two backends solve it: :class:`~setmem.sdp_problem.OuterImageSDP`
(``backend="cvxpy"``), the readable reference that sets the ``Parameter``
values and calls ``problem.solve``, and
:class:`~setmem.sdp_clarabel.FastOuterImageSDP` (``backend="clarabel"``, the
default), which hands the same problem to Clarabel directly from conic data
compiled once per size.

**Who owns a problem.**  Re-solving mutates a problem (its ``Parameter``
values, its solver settings), so every problem has one owner, an
:class:`SDPProblems`, which builds the problems it needs lazily, one per
size, and re-solves them: each :class:`setmem.SetMembershipFilter` owns one,
and the pure functions (:func:`setmem.minkowski_sum`, ...) use one per
thread (:func:`thread_problems`) unless given their own ``problems=``.  Only
the compiled conic data, immutable, is shared process-wide.  (The cvxpy
reference paths silence cvxpy's "inaccurate" warning with
``warnings.catch_warnings``, which Python before 3.14 implements with
process-global state: threads using them may see warning filters flicker,
never different numbers.)
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, Protocol

from numpy.typing import ArrayLike

from .sdp_problem import OuterImageSDP, Quadric, SDPResult

if TYPE_CHECKING:
    from .sdp_clarabel import CLARABEL_STATUS, FastOuterImageSDP, clarabel_status

# names of :mod:`setmem.sdp_clarabel` (which imports cvxpy and Clarabel) re-exported on first access
_LAZY = frozenset({"CLARABEL_STATUS", "FastOuterImageSDP", "clarabel_status"})


def __getattr__(name: str) -> Any:
    """``CLARABEL_STATUS``, ``FastOuterImageSDP``, ``clarabel_status``: imported on first access (PEP 562)."""
    if name in _LAZY:
        from . import sdp_clarabel

        return getattr(sdp_clarabel, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "BACKENDS",
    "CLARABEL_STATUS",
    "FastOuterImageSDP",
    "OuterImageSDP",
    "ProblemSource",
    "SDPProblems",
    "SDPResult",
    "SolvableSDP",
    "clarabel_status",
    "outer_image_problem",
    "thread_problems",
]

#: Backends of :class:`SDPProblems`; the first is the default.
BACKENDS = ("clarabel", "cvxpy")


class SolvableSDP(Protocol):
    """What the operations need of a problem: ``solve(T, quadrics) -> SDPResult``."""

    def solve(self, T: ArrayLike, quadrics: Sequence[Quadric], /) -> SDPResult: ...


class ProblemSource(Protocol):
    """What the operations need of a cache: ``get(m, r, K)`` -> a problem of that size."""

    def get(self, m: int, r: int, K: int, /) -> SolvableSDP: ...


class SDPProblems:
    """The S-procedure problems of one owner: built lazily, one per size, re-solved.

    Parameters
    ----------
    backend : {"clarabel", "cvxpy"}
        ``"clarabel"``: :class:`~setmem.sdp_clarabel.FastOuterImageSDP` (default);
        ``"cvxpy"``: the reference :class:`~setmem.sdp_problem.OuterImageSDP`.

    Notes
    -----
    Not thread-safe by design: an owner (a filter, a thread) re-solves its
    problems one at a time.  Pass an instance as ``problems=`` to the
    operations to control the ownership yourself.
    """

    def __init__(self, backend: str = "clarabel") -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.backend = backend
        self._problems: dict[tuple[int, int, int], FastOuterImageSDP | OuterImageSDP] = {}

    def get(self, m: int, r: int, K: int) -> FastOuterImageSDP | OuterImageSDP:
        """The problem of size ``(m, r, K)`` (built on first use)."""
        key = (m, r, K)
        problem = self._problems.get(key)
        if problem is None:
            from .sdp_clarabel import FastOuterImageSDP  # lazy: see the module docstring

            cls = FastOuterImageSDP if self.backend == "clarabel" else OuterImageSDP
            problem = self._problems[key] = cls(m, r, K)
        return problem

    def sizes(self) -> list[tuple[int, int, int]]:
        """The sizes built so far."""
        return list(self._problems)

    def __len__(self) -> int:
        return len(self._problems)

    def __repr__(self) -> str:
        return f"SDPProblems(backend={self.backend!r}, sizes={self.sizes()})"


_local = threading.local()


def thread_problems(backend: str = "clarabel") -> SDPProblems:
    """This thread's :class:`SDPProblems` for ``backend`` (used by the pure functions)."""
    caches: dict[str, SDPProblems] = _local.__dict__.setdefault("caches", {})
    if backend not in caches:
        caches[backend] = SDPProblems(backend)
    return caches[backend]


def outer_image_problem(
    m: int, r: int, K: int, backend: str = "clarabel"
) -> FastOuterImageSDP | OuterImageSDP:
    """This thread's S-procedure SDP of one size (built once per thread, re-solved).

    Parameters
    ----------
    m, r, K : int
        Sizes (see :class:`~setmem.sdp_problem.OuterImageSDP`).
    backend : {"clarabel", "cvxpy"}
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return thread_problems(backend).get(m, r, K)
