"""The ellipsoid as an immutable value object.

An ellipsoid with centre ``c`` (shape ``(d,)``) and shape matrix ``Q``
(``(d, d)``, symmetric positive semidefinite) is the set

.. math::  E(c, Q) = \\{x \\mid (x - c)^T Q^{-1} (x - c) \\le 1\\}
           = \\{c + L u \\mid \\|u\\| \\le 1\\},\\qquad Q = L L^T .

The second form also holds when ``Q`` is singular (a point, a segment, a flat
disc): then ``Q^{-1}`` is read as the pseudo-inverse on the range of ``Q`` and
points off ``c + range(Q)`` are outside.  Every method handles that case.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import projection, sampling
from ._linalg import eigh
from ._membership import gauge_rows, points
from ._tolerances import rank_tolerance
from ._validation import (
    PROJECTION_METHODS,
    Eig,
    FloatArray,
    as_matrix,
    as_points,
    as_rng,
    as_shape,
    as_vector,
    check_method,
    finite_nonnegative,
    readonly,
)

__all__ = ["Ellipsoid", "rank_tolerance"]


class Ellipsoid:
    """Immutable ellipsoid ``{x | (x-c)^T Q^-1 (x-c) <= 1}``.

    Parameters
    ----------
    center : array_like, shape (d,), (d, 1) or (1, d)
        Centre ``c`` (stored as ``(d,)``).
    shape : array_like, shape (d, d)
        Shape matrix ``Q``: symmetric positive semidefinite.  A singular
        ``Q`` gives a degenerate (flat) ellipsoid, e.g. ``Q = 0`` is the point
        ``{c}``.

    Raises
    ------
    ValueError
        If the centre or shape has NaN/inf entries or wrong dimensions, or the
        shape is not symmetric or not positive semidefinite.

    Notes
    -----
    The arrays are stored read-only; operations return new ellipsoids.  The
    shape is symmetrised, ``(Q + Q^T)/2``, after the symmetry check.
    Eigenvalues within the eigen-solver's round-off of zero
    (:func:`setmem.rank_tolerance`, ``8 d eps lambda_max``) are treated as exact zeros.

    Examples
    --------
    >>> E = Ellipsoid([0.0, 0.0], [[4.0, 0.0], [0.0, 1.0]])
    >>> round(E.volume, 6)       # pi * 2 * 1
    6.283185
    >>> E.contains([1.9, 0.0])
    True
    """

    __slots__ = ("__weakref__", "_center", "_eig", "_hull_error", "_shape")
    # Let numpy defer to __rmatmul__ so that ``A @ E`` is the affine image.
    __array_ufunc__ = None

    _eig: Eig | None

    def __init__(self, center: ArrayLike, shape: ArrayLike) -> None:
        c = as_vector(center, "center")
        d = c.shape[0]
        if d == 0:
            raise ValueError("an ellipsoid needs dimension >= 1")
        Q, (w, V) = as_shape(shape, d)
        self._center = readonly(c)
        self._shape = readonly(Q)
        self._eig = (readonly(w), readonly(V))

    @classmethod
    def _trusted(
        cls,
        center: FloatArray,
        shape: FloatArray,
        eig: Eig | None = None,
        copy: bool = True,
        symmetric: bool = False,
    ) -> Ellipsoid:
        """Build without validation, for results PSD by construction; ``copy=False`` takes
        ownership of fresh float arrays, ``symmetric=True`` skips the symmetrisation."""
        self = object.__new__(cls)
        c = np.array(center, dtype=float) if copy else center
        c.flags.writeable = False
        Q = np.array(shape, dtype=float) if copy else shape
        if not symmetric:
            Q += Q.T
            Q *= 0.5
        Q.flags.writeable = False
        self._center, self._shape = c, Q
        self._eig = None if eig is None else (readonly(eig[0]), readonly(eig[1]))
        return self

    # ------------------------------------------------------------------
    # constructors
    @classmethod
    def ball(cls, center: ArrayLike, radius: float) -> Ellipsoid:
        """Euclidean ball ``{x | |x - center| <= radius}``."""
        c = as_vector(center, "center")
        r = finite_nonnegative(radius, "radius")
        if (r > 0.0 and r * r < np.finfo(float).tiny) or not math.isfinite(r * r):
            raise ValueError(f"radius {radius!r} cannot be stored: its square (the shape) under/overflows")
        Q = (r * r) * np.eye(c.shape[0])  # PSD: unvalidated, but symmetrised as validated (same bits)
        return cls._trusted(c, 0.5 * Q + 0.5 * Q.T, symmetric=True) if c.size else cls(c, Q)

    @classmethod
    def point(cls, center: ArrayLike) -> Ellipsoid:
        """The degenerate ellipsoid ``{center}``."""
        return cls.ball(center, 0.0)  # the shape 0 I = 0, its eig computed when asked

    @classmethod
    def from_gaussian(cls, mean: ArrayLike, cov: ArrayLike, probability: float) -> Ellipsoid:
        """Confidence ellipsoid of a Gaussian: ``P(x in E) = probability``.

        ``E = {x | (x-m)^T cov^-1 (x-m) <= chi2_d^-1(probability)}``, i.e. the
        shape is ``cov`` times the chi-square quantile with ``d`` degrees of
        freedom.
        """
        p = float(probability)
        if not (0.0 < p < 1.0):
            raise ValueError(f"probability must lie strictly between 0 and 1, got {probability!r}")
        m = as_vector(mean, "mean")
        E = cls(m, cov)  # validates cov
        from scipy import stats  # imported here: it costs ~0.5 s at every start

        return cls._trusted(E.center, stats.chi2.ppf(p, m.shape[0]) * E.shape)

    # ------------------------------------------------------------------
    # basic properties
    @property
    def center(self) -> FloatArray:
        """Centre, read-only array of shape ``(d,)``."""
        return self._center

    @property
    def shape(self) -> FloatArray:
        """Shape matrix ``Q``, read-only array of shape ``(d, d)``."""
        return self._shape

    @property
    def dim(self) -> int:
        """Dimension ``d`` of the ambient space."""
        return int(self._center.shape[0])

    @property
    def eig(self) -> Eig:
        """``(w, V)``: eigenvalues (ascending, round-off zeros set to 0) and eigenvectors."""
        if self._eig is None:
            w, V = eigh(self._shape)
            w = np.where(w <= rank_tolerance(w[-1], len(w)), 0.0, w)
            self._eig = (readonly(w), readonly(V))
        return self._eig

    @property
    def semi_axes(self) -> FloatArray:
        """Semi-axis lengths ``sqrt(eigenvalues)``, ascending, shape ``(d,)``."""
        return np.sqrt(self.eig[0])

    @property
    def rank(self) -> int:
        """Number of non-degenerate axes (``d`` for a full-dimensional ellipsoid)."""
        return int(np.count_nonzero(self.eig[0]))

    @property
    def is_degenerate(self) -> bool:
        """True when the ellipsoid is flat (singular shape)."""
        return self.rank < self.dim

    @property
    def volume(self) -> float:
        """Lebesgue measure ``omega_d sqrt(det Q)`` (area in 2-D); 0 if degenerate."""
        from scipy import special  # here, not at import: scipy.special is ~40 % of `import setmem`

        w, d = self.eig[0], self.dim  # in logs: the product of eigenvalues under/overflows at extreme scales
        log_vol = 0.5 * float(np.log(np.maximum(w, 1e-300)).sum()) - float(special.gammaln(d / 2 + 1))
        log_vol += 0.5 * d * math.log(math.pi)
        return 0.0 if w[0] <= 0.0 else (math.exp(log_vol) if log_vol < 709.0 else math.inf)

    def outer_frame(self) -> FloatArray:
        """``L`` (``(d, r)``) with ``c + L B`` a (tight) superset of the set, ``r`` its rank.

        ``L = V_r diag(sqrt(w_r + delta))`` on the non-flat axes, with ``delta``
        a bound on the eigen-solver's backward error (:func:`setmem.rank_tolerance`),
        so the frame contains the exact set even though ``eigh`` is inexact.
        """
        w, V = self.eig
        keep = w > 0
        delta = rank_tolerance(w[-1], self.dim)
        return V[:, keep] * np.sqrt(w[keep] + delta)

    @property
    def sqrt_shape(self) -> FloatArray:
        """Symmetric square root ``L = Q^{1/2}``, so that ``E = c + L B``."""
        w, V = self.eig
        return (V * np.sqrt(w)) @ V.T

    # ------------------------------------------------------------------
    # membership and geometry
    def gauge(self, x: ArrayLike) -> Any:
        """Scaled distance ``sqrt((x-c)^T Q^+ (x-c))``; ``inf`` off the affine hull.

        ``x`` is one point ``(d,)`` or ``(d, 1)`` (returns a float) or rows ``(m, d)``, a row
        ``(1, d)`` a batch of one (returns ``(m,)``).  A point is in ``E`` exactly when its gauge is <= 1.
        """
        X, single = points(x, len(self._center))  # a fast path for float arrays (setmem._membership)
        g = gauge_rows(self._center, self.eig, X)
        return float(g[0]) if single else g

    def contains(self, x: ArrayLike, tol: float = 1e-9) -> Any:
        """Membership test ``(x-c)^T Q^-1 (x-c) <= 1 + tol``.

        Parameters
        ----------
        x : array_like, shape (d,), (d, 1) or (m, d)
        tol : float
            Relative tolerance on the quadratic form.

        Returns
        -------
        bool or ndarray of bool, shape (m,)
        """
        tol = float(tol)
        if not tol >= 0:
            raise ValueError(f"tol must be a number >= 0, got {tol!r}")
        X, single = points(x, len(self._center))
        g = gauge_rows(self._center, self.eig, X)
        return bool(g[0] * g[0] <= 1.0 + tol) if single else (g * g <= 1.0 + tol)

    def support(self, direction: ArrayLike) -> Any:
        """Support function ``h(u) = c^T u + sqrt(u^T Q u)``; ``u`` as in :meth:`gauge`, rows vectorised."""
        U, single = as_points(direction, self.dim, name="direction")
        h = U @ self._center + np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", U, self._shape, U), 0.0))
        return float(h[0]) if single else h

    def distance(self, q: ArrayLike, *, method: str = "newton") -> Any:
        """Euclidean distance from ``q`` (``(d,)``, ``(d, 1)`` or ``(m, d)``) to the set; 0 inside."""
        check_method(method, PROJECTION_METHODS)
        Q, single = as_points(q, self.dim, name="q")
        P = projection.closest_point(self, Q, method=method)
        dist = np.linalg.norm(Q - P, axis=1)
        return float(dist[0]) if single else dist

    def closest_point(self, q: ArrayLike, *, method: str = "newton") -> FloatArray:
        """Euclidean projection onto the set, ``argmin_{x in E} |x - q|``.

        Parameters
        ----------
        q : array_like, shape (d,), (d, 1) or (m, d)
        method : {"newton", "socp"}
            ``"newton"``: the secular equation solved by safeguarded Newton
            iterations, vectorised over rows.  ``"socp"``: a second-order cone
            program in cvxpy solved by Clarabel (a reference; see
            :mod:`setmem.projection_socp`).

        Returns
        -------
        ndarray, the shape of ``q``: (d,), (d, 1) or (m, d)
        """
        check_method(method, PROJECTION_METHODS)
        Q, single = as_points(q, self.dim, name="q")
        if single and method == "newton":  # one point: plain floats beat the vectorised path by 10x
            P = projection.closest_point_single(self, Q[0])
        else:
            P = projection.closest_point(self, Q, method=method)[0 if single else slice(None)]
        return P.reshape(self.dim, 1) if single and np.ndim(q) == 2 else P

    # ------------------------------------------------------------------
    # transformations
    def affine(self, A: ArrayLike | None = None, b: ArrayLike | None = None) -> Ellipsoid:
        """Image ``{A x + b | x in E}`` (exact): ``E(A c + b, A Q A^T)``.

        ``A`` may be rectangular ``(k, d)``; the result lives in ``R^k``.
        """
        c, Q = self._center, self._shape
        if A is not None:
            M = as_matrix(A, None, self.dim, "A")
            with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
                c, Q = M @ c, M @ Q @ M.T
        if b is not None:
            c = c + as_vector(b, "b", c.shape[0])
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(Q))):
            raise ValueError("the affine image overflows (non-finite centre or shape)")
        return Ellipsoid._trusted(c, Q)

    def translate(self, b: ArrayLike) -> Ellipsoid:
        """Translated copy ``E + b``."""
        return self.affine(b=b)

    def scale(self, factor: float) -> Ellipsoid:
        """Scaled about the centre: ``E(c, factor^2 Q)`` (linear size times ``factor``)."""
        f = finite_nonnegative(factor, "factor")
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
            Q = (f * f) * self._shape
        if not np.all(np.isfinite(Q)):
            raise ValueError(f"scaling by {factor!r} overflows the shape")
        return Ellipsoid._trusted(self._center, Q)

    def __rmatmul__(self, A: ArrayLike) -> Ellipsoid:
        return self.affine(A=A)

    def __add__(self, other: ArrayLike) -> Ellipsoid:
        if isinstance(other, Ellipsoid):
            raise TypeError("E1 + E2 is not an ellipsoid; use setmem.minkowski_sum(E1, E2)")
        return self.affine(b=other)

    __radd__ = __add__

    def __sub__(self, other: ArrayLike) -> Ellipsoid:
        if isinstance(other, Ellipsoid):
            return NotImplemented
        return self.affine(b=-np.asarray(other, dtype=float))

    # ------------------------------------------------------------------
    # sampling and drawing
    def sample(self, n: int, rng: int | np.random.Generator) -> FloatArray:
        """``n`` points drawn uniformly from the set (its own measure, also when flat), ``(n, d)``.

        ``rng``: a :class:`numpy.random.Generator` or an int seed.
        """
        return sampling.uniform_in(self, n, as_rng(rng))

    def sample_boundary(self, n: int, rng: int | np.random.Generator) -> FloatArray:
        """``n`` points drawn uniformly (surface measure) from the boundary, ``(n, d)``.

        A flat set gets the images of the sphere, unweighted (they cover it; see
        :func:`setmem.sampling.uniform_on_boundary`).  ``rng``: a Generator or an int seed.
        """
        return sampling.uniform_on_boundary(self, n, as_rng(rng))

    def boundary_points(self, n: int = 100) -> FloatArray:
        """Points on the boundary for drawing.

        2-D: ``(n, 2)`` points ``c + L (cos t, sin t)``, closed (first == last).
        3-D: an ``(n, 2n, 3)`` latitude-longitude grid for ``plot_surface``.
        """
        return sampling.boundary_grid(self, n)

    # ------------------------------------------------------------------
    # value semantics
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Ellipsoid):
            return NotImplemented
        return (
            self.dim == other.dim
            and np.array_equal(self._center, other._center)
            and np.array_equal(self._shape, other._shape)
        )

    def __hash__(self) -> int:
        # + 0.0 maps -0.0 to 0.0, so that equal ellipsoids hash alike
        return hash(((self._center + 0.0).tobytes(), (self._shape + 0.0).tobytes()))

    def isclose(self, other: Ellipsoid, rtol: float = 1e-9, atol: float = 0.0) -> bool:
        """True when centres and shapes agree within ``rtol``/``atol`` (numpy ``allclose``)."""
        if not isinstance(other, Ellipsoid):
            raise TypeError(f"isclose compares two Ellipsoids, got {type(other).__name__}")
        return (
            self.dim == other.dim
            and np.allclose(self._center, other._center, rtol=rtol, atol=atol)
            and np.allclose(self._shape, other._shape, rtol=rtol, atol=atol)
        )

    def to_dict(self) -> dict[str, list[Any]]:
        """Plain-Python export ``{"center": [...], "shape": [[...], ...]}`` (JSON-ready)."""
        return {"center": self._center.tolist(), "shape": self._shape.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Ellipsoid:
        """Inverse of :meth:`to_dict` (validates)."""
        return cls(data["center"], data["shape"])

    def __repr__(self) -> str:
        c = np.array2string(self._center, precision=4, separator=", ")
        Q = np.array2string(self._shape, precision=4, separator=", ").replace("\n", "")
        return f"Ellipsoid(center={c}, shape={Q})"
