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

import numpy as np
from scipy import special, stats

__all__ = ["Ellipsoid"]

#: Relative tolerance of the symmetry check of a shape matrix.
SYMMETRY_RTOL = 1e-9
#: An eigenvalue below ``-PSD_RTOL * max|eigenvalue|`` makes a shape indefinite.
PSD_RTOL = 1e-10
#: Eigenvalues up to ``RANK_EPS * d * eps * max eigenvalue`` (the eigen-solver's own
#: error) are treated as exact zeros; anything larger is a real, if thin, axis.
RANK_EPS = 8.0
#: A point off a flat set's affine hull by more than ``HULL_EPS * eps * (|c| + size)``
#: is outside (round-off allowance of the hull test).
HULL_EPS = 64.0
#: Outer bounds are inflated by ``ROUNDING_GUARD * d * eps * trace(Q)`` (see :func:`guarded`).
ROUNDING_GUARD = 16.0
_EPS = float(np.finfo(float).eps)


def rank_tolerance(w_max, d):
    """Eigenvalues ``<=`` this are round-off zeros of a ``d x d`` PSD matrix."""
    return RANK_EPS * d * _EPS * max(float(w_max), 0.0)


def guarded(center, Q, basis=None, trace=None, fresh=False, center_scale=None, symmetric=False):
    """An ellipsoid slightly larger than ``E(center, Q)``, robust to rounding.

    A shape matrix stored in floating point fixes its small eigenvalues only
    to about ``eps * lambda_max``: for a thin ellipsoid (axis ratio 1e-5, say)
    that is a relative error of 1e-6 across the thin axis, enough for exact
    points to fall outside a computed outer bound.  Every outer bound is
    therefore returned as ``Q + delta * I`` (or ``Q + delta * basis basis^T``
    on the range of a flat one), ``delta = ROUNDING_GUARD * d * eps * tr Q``:
    a relative change of ~1e-14 for ordinary shapes.

    The centre is rounded too, by about ``eps * |c|`` (``center_scale``: the
    largest input centre entry, default ``|center|``): every semi-axis also
    grows by ``rho = ROUNDING_GUARD * eps * center_scale``, i.e. ``delta``
    gains ``2 rho sqrt(tr Q) + rho^2``.  This matters far from the origin
    (a 1e-4 ball at 1e6).  ``trace`` may be passed when the caller knows it;
    ``fresh=True`` hands over newly made float arrays (no copies);
    ``symmetric=True`` says ``Q`` is exactly symmetric already.
    """
    if not fresh:
        Q = np.array(Q, dtype=float)  # a private copy, modified in place
        center = np.array(center, dtype=float)
    d = Q.shape[0]
    tr = float(Q.trace() if trace is None else trace)
    cs = float(np.abs(center).max()) if center_scale is None else center_scale
    rho = ROUNDING_GUARD * _EPS * cs
    delta = ROUNDING_GUARD * d * _EPS * tr + rho * (2.0 * math.sqrt(max(tr, 0.0)) + rho)
    if basis is None:
        Q.flat[:: d + 1] += delta
    else:
        Q += delta * (basis @ basis.T)
    return Ellipsoid._trusted(center, Q, copy=False, symmetric=symmetric)


def _as_vector(x, name, dim=None):
    arr = np.asarray(x, dtype=float)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be a 1-D vector, got an array of shape {arr.shape}")
    if dim is not None and arr.shape[0] != dim:
        raise ValueError(f"{name} must have length {dim}, got {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite entries")
    return arr


def _readonly(arr):
    arr = np.array(arr, dtype=float)  # a private copy
    arr.flags.writeable = False
    return arr


class Ellipsoid:
    """Immutable ellipsoid ``{x | (x-c)^T Q^-1 (x-c) <= 1}``.

    Parameters
    ----------
    center : array_like, shape (d,)
        Centre ``c``.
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
    (:func:`rank_tolerance`, ``8 d eps lambda_max``) are treated as exact zeros.

    Examples
    --------
    >>> E = Ellipsoid([0.0, 0.0], [[4.0, 0.0], [0.0, 1.0]])
    >>> round(E.volume, 6)       # pi * 2 * 1
    6.283185
    >>> E.contains([1.9, 0.0])
    True
    """

    __slots__ = ("__weakref__", "_center", "_eig", "_shape")
    # Let numpy defer to __rmatmul__ so that ``A @ E`` is the affine image.
    __array_ufunc__ = None

    def __init__(self, center, shape):
        c = _as_vector(center, "center")
        d = c.shape[0]
        if d == 0:
            raise ValueError("an ellipsoid needs dimension >= 1")
        Q = np.asarray(shape, dtype=float)
        if Q.shape != (d, d):
            raise ValueError(f"shape must be a ({d}, {d}) matrix to match the centre, got {Q.shape}")
        if not np.all(np.isfinite(Q)):
            raise ValueError("shape contains NaN or infinite entries")
        scale = float(np.max(np.abs(Q))) if Q.size else 0.0
        asym = float(np.max(np.abs(Q - Q.T)))
        if asym > SYMMETRY_RTOL * max(scale, 1e-300):
            raise ValueError(f"shape must be symmetric (max |Q - Q^T| = {asym:.3g})")
        Q = 0.5 * (Q + Q.T)
        w, V = np.linalg.eigh(Q)
        wmax = max(float(w[-1]), 0.0)
        if w[0] < -PSD_RTOL * max(wmax, float(np.max(np.abs(w)))):
            raise ValueError(
                f"shape must be positive semidefinite (smallest eigenvalue {w[0]:.3g}, largest {w[-1]:.3g})"
            )
        w = np.where(w <= rank_tolerance(wmax, d), 0.0, w)
        self._center = _readonly(c)
        self._shape = _readonly(Q)
        self._eig = (_readonly(w), _readonly(V))

    @classmethod
    def _trusted(cls, center, shape, eig=None, copy=True, symmetric=False):
        """Build without validation: for results that are PSD by construction.

        ``copy=False`` takes ownership of fresh float arrays (no copies);
        ``symmetric=True`` skips the symmetrisation of an exactly symmetric shape.
        """
        self = object.__new__(cls)
        c = np.array(center, dtype=float) if copy else center
        c.flags.writeable = False
        Q = np.array(shape, dtype=float) if copy else shape
        if not symmetric:
            Q += Q.T
            Q *= 0.5
        Q.flags.writeable = False
        self._center, self._shape = c, Q
        self._eig = None if eig is None else (_readonly(eig[0]), _readonly(eig[1]))
        return self

    # ------------------------------------------------------------------
    # constructors
    @classmethod
    def ball(cls, center, radius):
        """Euclidean ball ``{x | |x - center| <= radius}``."""
        c = _as_vector(center, "center")
        if np.ndim(radius) != 0:
            raise ValueError(f"radius must be a scalar, got shape {np.shape(radius)}")
        r = float(radius)
        if not math.isfinite(r) or r < 0:
            raise ValueError(f"radius must be finite and >= 0, got {radius!r}")
        return cls(c, (r * r) * np.eye(c.shape[0]))

    @classmethod
    def point(cls, center):
        """The degenerate ellipsoid ``{center}``."""
        c = _as_vector(center, "center")
        return cls(c, np.zeros((c.shape[0], c.shape[0])))

    @classmethod
    def from_gaussian(cls, mean, cov, probability):
        """Confidence ellipsoid of a Gaussian: ``P(x in E) = probability``.

        ``E = {x | (x-m)^T cov^-1 (x-m) <= chi2_d^-1(probability)}``, i.e. the
        shape is ``cov`` times the chi-square quantile with ``d`` degrees of
        freedom.
        """
        p = float(probability)
        if not (0.0 < p < 1.0):
            raise ValueError(f"probability must lie strictly between 0 and 1, got {probability!r}")
        m = _as_vector(mean, "mean")
        E = cls(m, cov)  # validates cov
        return cls._trusted(E.center, stats.chi2.ppf(p, m.shape[0]) * E.shape)

    # ------------------------------------------------------------------
    # basic properties
    @property
    def center(self):
        """Centre, read-only array of shape ``(d,)``."""
        return self._center

    @property
    def shape(self):
        """Shape matrix ``Q``, read-only array of shape ``(d, d)``."""
        return self._shape

    @property
    def dim(self):
        """Dimension ``d`` of the ambient space."""
        return self._center.shape[0]

    @property
    def eig(self):
        """``(w, V)``: eigenvalues (ascending, round-off zeros set to 0) and eigenvectors."""
        if self._eig is None:
            w, V = np.linalg.eigh(self._shape)
            wmax = max(float(w[-1]), 0.0)
            w = np.where(w <= rank_tolerance(wmax, len(w)), 0.0, w)
            self._eig = (_readonly(w), _readonly(V))
        return self._eig

    @property
    def semi_axes(self):
        """Semi-axis lengths ``sqrt(eigenvalues)``, ascending, shape ``(d,)``."""
        return np.sqrt(self.eig[0])

    @property
    def rank(self):
        """Number of non-degenerate axes (``d`` for a full-dimensional ellipsoid)."""
        return int(np.count_nonzero(self.eig[0]))

    @property
    def is_degenerate(self):
        """True when the ellipsoid is flat (singular shape)."""
        return self.rank < self.dim

    @property
    def volume(self):
        """Lebesgue measure ``omega_d sqrt(det Q)`` (area in 2-D); 0 if degenerate."""
        d = self.dim
        unit_ball = math.pi ** (d / 2) / special.gamma(d / 2 + 1)
        return float(unit_ball * math.sqrt(max(float(np.prod(self.eig[0])), 0.0)))

    def outer_frame(self):
        """``L`` (``(d, r)``) with ``c + L B`` a (tight) superset of the set, ``r`` its rank.

        ``L = V_r diag(sqrt(w_r + delta))`` on the non-flat axes, with ``delta``
        a bound on the eigen-solver's backward error (``8 d eps lambda_max``), so
        the frame contains the exact set even though ``eigh`` is inexact.
        """
        w, V = self.eig
        keep = w > 0
        delta = 8.0 * self.dim * _EPS * float(w[-1])
        return V[:, keep] * np.sqrt(w[keep] + delta)

    @property
    def sqrt_shape(self):
        """Symmetric square root ``L = Q^{1/2}``, so that ``E = c + L B``."""
        w, V = self.eig
        return (V * np.sqrt(w)) @ V.T

    # ------------------------------------------------------------------
    # membership and geometry
    def gauge(self, x):
        """Scaled distance ``sqrt((x-c)^T Q^+ (x-c))``; ``inf`` off the affine hull.

        ``x`` is one point ``(d,)`` (returns a float) or rows ``(m, d)``
        (returns ``(m,)``).  A point is in ``E`` exactly when its gauge is <= 1.
        """
        X, single = self._points(x)
        w, V = self.eig
        Z = (X - self._center) @ V
        pos = w > 0
        g2 = np.sum(Z[:, pos] ** 2 / w[pos], axis=1)
        if not np.all(pos):
            # off-hull offsets, relative to the set's size (round-off allowance)
            size = math.sqrt(float(w[-1])) if w[-1] > 0 else 0.0
            scale = size + float(np.max(np.abs(self._center))) + np.max(np.abs(X), axis=1)
            off = np.sqrt(np.sum(Z[:, ~pos] ** 2, axis=1))
            g2 = np.where(off > HULL_EPS * _EPS * scale, np.inf, g2)
        g = np.sqrt(g2)
        return float(g[0]) if single else g

    def contains(self, x, tol=1e-9):
        """Membership test ``(x-c)^T Q^-1 (x-c) <= 1 + tol``.

        Parameters
        ----------
        x : array_like, shape (d,) or (m, d)
        tol : float
            Relative tolerance on the quadratic form.

        Returns
        -------
        bool or ndarray of bool, shape (m,)
        """
        tol = float(tol)
        if not tol >= 0:
            raise ValueError(f"tol must be a number >= 0, got {tol!r}")
        g = self.gauge(x)
        return bool(g * g <= 1.0 + tol) if np.ndim(g) == 0 else (g * g <= 1.0 + tol)

    def support(self, direction):
        """Support function ``h(u) = c^T u + sqrt(u^T Q u)``; rows of ``(m, d)`` vectorised."""
        U, single = self._points(direction, name="direction")
        h = U @ self._center + np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", U, self._shape, U), 0.0))
        return float(h[0]) if single else h

    def distance(self, q, method="newton"):
        """Euclidean distance from ``q`` (``(d,)`` or ``(m, d)``) to the set; 0 inside."""
        from .projection import closest_point

        Q, single = self._points(q, name="q")
        P = closest_point(self, Q, method=method)
        dist = np.linalg.norm(Q - P, axis=1)
        return float(dist[0]) if single else dist

    def closest_point(self, q, method="newton"):
        """Euclidean projection onto the set, ``argmin_{x in E} |x - q|``.

        Parameters
        ----------
        q : array_like, shape (d,) or (m, d)
        method : {"newton", "socp"}
            ``"newton"``: the secular equation solved by safeguarded Newton
            iterations, vectorised over rows.  ``"socp"``: a second-order cone
            program in cvxpy solved by Clarabel (built once, re-solved).

        Returns
        -------
        ndarray, shape (d,) or (m, d)
        """
        from .projection import closest_point, closest_point_single

        x = np.asarray(q, dtype=float)
        if method == "newton" and x.shape == self._center.shape and math.isfinite(x.sum()):
            return closest_point_single(self, x)  # fast path for one point
        Q, single = self._points(q, name="q")
        P = closest_point(self, Q, method=method)
        return P[0] if single else P

    # ------------------------------------------------------------------
    # transformations
    def affine(self, A=None, b=None):
        """Image ``{A x + b | x in E}`` (exact): ``E(A c + b, A Q A^T)``.

        ``A`` may be rectangular ``(k, d)``; the result lives in ``R^k``.
        """
        c, Q = self._center, self._shape
        if A is not None:
            A = np.asarray(A, dtype=float)
            if A.ndim != 2 or A.shape[1] != self.dim:
                raise ValueError(f"A must be a (k, {self.dim}) matrix, got shape {A.shape}")
            if not np.all(np.isfinite(A)):
                raise ValueError("A contains NaN or infinite entries")
            with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
                c, Q = A @ c, A @ Q @ A.T
        if b is not None:
            c = c + _as_vector(b, "b", c.shape[0])
        if not (np.all(np.isfinite(c)) and np.all(np.isfinite(Q))):
            raise ValueError("the affine image overflows (non-finite centre or shape)")
        return Ellipsoid._trusted(c, Q)

    def translate(self, b):
        """Translated copy ``E + b``."""
        return self.affine(b=b)

    def scale(self, factor):
        """Scaled about the centre: ``E(c, factor^2 Q)`` (linear size times ``factor``)."""
        f = float(factor)
        if not math.isfinite(f) or f < 0:
            raise ValueError(f"factor must be finite and >= 0, got {factor!r}")
        with np.errstate(over="ignore", invalid="ignore"):  # overflow is reported below
            Q = (f * f) * self._shape
        if not np.all(np.isfinite(Q)):
            raise ValueError(f"scaling by {factor!r} overflows the shape")
        return Ellipsoid._trusted(self._center, Q)

    def __rmatmul__(self, A):
        return self.affine(A=A)

    def __add__(self, other):
        if isinstance(other, Ellipsoid):
            raise TypeError("E1 + E2 is not an ellipsoid; use setmem.minkowski_sum(E1, E2)")
        return self.affine(b=other)

    __radd__ = __add__

    def __sub__(self, other):
        if isinstance(other, Ellipsoid):
            return NotImplemented
        return self.affine(b=-np.asarray(other, dtype=float))

    # ------------------------------------------------------------------
    # sampling and drawing
    def sample(self, n, rng):
        """``n`` points drawn uniformly from the set, shape ``(n, d)``.

        Uniform in the unit ball mapped by ``x = c + L u`` (uniform with respect
        to the set's own measure, also for degenerate shapes).
        """
        rng = np.random.default_rng(rng)
        L = self.outer_frame() if self.is_degenerate else self.sqrt_shape
        r = L.shape[1]
        if r == 0:
            return np.tile(self._center, (int(n), 1))
        # uniform in the r-dimensional unit ball (r = rank: uniform on a flat set too)
        g = rng.standard_normal((int(n), r))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        u = g * rng.random((int(n), 1)) ** (1.0 / r)
        return self._center + u @ L.T

    def sample_boundary(self, n, rng):
        """``n`` points drawn uniformly (surface measure) from the boundary, ``(n, d)``.

        Points ``c + L u`` with ``u`` uniform on the sphere are accepted with
        probability proportional to ``|L^{-T} u|``, the surface stretching
        factor of the map.  For a degenerate shape the images of the sphere
        are returned unweighted (they cover the whole flat set).
        """
        rng = np.random.default_rng(rng)
        n = int(n)
        d = self.dim
        w, V = self.eig
        out = np.empty((0, d))
        while out.shape[0] < n:
            m = max(2 * (n - out.shape[0]), 16)
            g = rng.standard_normal((m, d))
            g /= np.linalg.norm(g, axis=1, keepdims=True)
            if self.is_degenerate or d == 1:
                keep = g
            else:
                # in the eigenbasis L = V diag(sqrt w) V^T, |L^{-T} u| = |diag(w^-1/2) V^T u|
                stretch = np.linalg.norm((g @ V) / np.sqrt(w), axis=1) * math.sqrt(w[0])
                keep = g[rng.random(m) < stretch]
            out = np.vstack([out, self._center + keep @ self.sqrt_shape.T])
        return out[:n]

    def boundary_points(self, n=100):
        """Points on the boundary for drawing.

        2-D: ``(n, 2)`` points ``c + L (cos t, sin t)``, closed (first == last).
        3-D: an ``(n, 2n, 3)`` latitude-longitude grid for ``plot_surface``.
        """
        L = self.sqrt_shape
        if self.dim == 2:
            t = np.linspace(0.0, 2.0 * np.pi, int(n))
            return self._center + np.column_stack([np.cos(t), np.sin(t)]) @ L.T
        if self.dim == 3:
            th = np.linspace(0.0, np.pi, int(n))
            ph = np.linspace(0.0, 2.0 * np.pi, 2 * int(n))
            T, P = np.meshgrid(th, ph, indexing="ij")
            U = np.stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)], axis=-1)
            return self._center + U @ L.T
        raise ValueError(f"boundary_points draws 2-D and 3-D ellipsoids, not {self.dim}-D")

    # ------------------------------------------------------------------
    # value semantics
    def __eq__(self, other):
        if not isinstance(other, Ellipsoid):
            return NotImplemented
        return (
            self.dim == other.dim
            and np.array_equal(self._center, other._center)
            and np.array_equal(self._shape, other._shape)
        )

    def __hash__(self):
        # + 0.0 maps -0.0 to 0.0, so that equal ellipsoids hash alike
        return hash(((self._center + 0.0).tobytes(), (self._shape + 0.0).tobytes()))

    def isclose(self, other, rtol=1e-9, atol=0.0):
        """True when centres and shapes agree within ``rtol``/``atol`` (numpy ``allclose``)."""
        if not isinstance(other, Ellipsoid):
            raise TypeError(f"isclose compares two Ellipsoids, got {type(other).__name__}")
        return (
            self.dim == other.dim
            and np.allclose(self._center, other._center, rtol=rtol, atol=atol)
            and np.allclose(self._shape, other._shape, rtol=rtol, atol=atol)
        )

    def to_dict(self):
        """Plain-Python export ``{"center": [...], "shape": [[...], ...]}`` (JSON-ready)."""
        return {"center": self._center.tolist(), "shape": self._shape.tolist()}

    @classmethod
    def from_dict(cls, data):
        """Inverse of :meth:`to_dict` (validates)."""
        return cls(data["center"], data["shape"])

    def __repr__(self):
        c = np.array2string(self._center, precision=4, separator=", ")
        Q = np.array2string(self._shape, precision=4, separator=", ").replace("\n", "")
        return f"Ellipsoid(center={c}, shape={Q})"

    # ------------------------------------------------------------------
    def _points(self, x, name="x"):
        X = np.asarray(x, dtype=float)
        single = X.ndim == 1
        X = np.atleast_2d(X)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise ValueError(f"{name} must have shape ({self.dim},) or (m, {self.dim}), got {np.shape(x)}")
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{name} contains NaN or infinite entries")
        return X, single
