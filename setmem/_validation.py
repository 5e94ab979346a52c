"""User input -> validated arrays, in one place, with errors that name the problem.

Every public function of :mod:`setmem` passes its arguments through these
helpers: vectors, matrices, rows of points, method names and random
generators.  They return fresh float arrays (or the caller's, read as float)
and raise :class:`ValueError` / :class:`TypeError` whose message names the
argument and what is wrong with it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._linalg import eigh
from ._tolerances import PSD_RTOL, SYMMETRY_RTOL, rank_tolerance

__all__ = [
    "FUSED",
    "METHODS",
    "PROJECTION_METHODS",
    "STEP_METHODS",
    "Eig",
    "FloatArray",
    "as_matrix",
    "as_points",
    "as_rng",
    "as_shape",
    "as_vector",
    "check_method",
    "finite_nonnegative",
    "instance",
    "readonly",
]

FloatArray = NDArray[np.float64]
#: ``(w, V)``: eigenvalues (ascending) and eigenvectors of a shape matrix.
Eig = tuple[FloatArray, FloatArray]

#: Outer-bound methods of every operation: the S-procedure SDP (minimum volume), and
#: the closed-form families with the determinant-optimal or the trace-optimal parameter.
METHODS = ("sdp", "volume", "trace")
#: ``"fused"``: the predict-update step as one SDP (see :func:`setmem.predict_update`).
FUSED = "fused"
#: Methods of a filter step (:func:`setmem.predict_update`, :class:`setmem.SetMembershipFilter`).
STEP_METHODS = (*METHODS, FUSED)
#: Methods of the Euclidean projection (:meth:`setmem.Ellipsoid.closest_point`).
PROJECTION_METHODS = ("newton", "socp")


def _choices(allowed: Sequence[str]) -> str:
    if len(allowed) == 2:
        return f"{allowed[0]!r} or {allowed[1]!r}"
    return f"one of {tuple(allowed)}"


def check_method(method: object, allowed: Sequence[str] = METHODS, name: str = "method") -> str:
    """``method`` if it is one of ``allowed``; a ``ValueError`` naming the choices otherwise."""
    if isinstance(method, str) and method in allowed:
        return method
    hint = ""
    if method == FUSED and FUSED not in allowed:
        hint = f" ({FUSED!r} is a method of predict_update and SetMembershipFilter only)"
    raise ValueError(f"{name} must be {_choices(allowed)}, got {method!r}{hint}")


def instance(obj: Any, cls: type, name: str) -> Any:
    """``obj`` if it is a ``cls``; a ``TypeError`` naming ``name`` otherwise."""
    if not isinstance(obj, cls):
        article = "an" if cls.__name__[:1].lower() in "aeiou" else "a"
        raise TypeError(f"{name} must be {article} {cls.__name__}, got {type(obj).__name__}")
    return obj


def _real(x: Any, name: str) -> FloatArray:
    """``x`` as a float array; complex, string and object data are a ``TypeError`` naming ``name``."""
    raw = np.asarray(x)
    if raw.dtype.kind not in "biuf":
        what = {"c": "complex", "U": "string", "S": "bytes", "O": "object"}.get(
            raw.dtype.kind, str(raw.dtype)
        )
        raise TypeError(f"{name} must be real numbers, got {what} data (dtype {raw.dtype})")
    return np.asarray(raw, dtype=float)


def _finite(arr: FloatArray, name: str) -> None:
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or infinite entries")


def _vector_layout(arr: FloatArray) -> bool:
    """Whether ``arr`` is one vector: ``()``, ``(n,)``, a column ``(n, 1)`` or a row ``(1, n)``."""
    return arr.ndim <= 1 or (arr.ndim == 2 and 1 in arr.shape)


def as_vector(x: ArrayLike, name: str, dim: int | None = None) -> FloatArray:
    """A finite float vector of shape ``(n,)`` (``n = dim`` if given), from the layouts people pass.

    Accepted for one vector of length ``n``: ``(n,)`` (a list or an array), a
    column ``(n, 1)`` (filterpy's ``x`` and ``z``), a row ``(1, n)``, and for
    ``n = 1`` a scalar (a Python or NumPy number).  Anything else, e.g. a
    ``(2, 3)`` array, is a ``ValueError`` naming ``name`` and these layouts.
    """
    if type(x) is np.ndarray and x.ndim == 1 and x.dtype == np.float64 and (dim is None or len(x) == dim):
        # the common case, a float vector: what the checks below return (a view), checked finite
        if not all(map(math.isfinite, x.tolist())):
            raise ValueError(f"{name} contains NaN or infinite entries")
        return x.reshape(-1)
    arr = _real(x, name)
    if not _vector_layout(arr):
        n = "n" if dim is None else dim
        raise ValueError(
            f"{name} must be a vector of shape ({n},), ({n}, 1) or (1, {n}) "
            f"(a scalar if {n} = 1), got an array of shape {arr.shape}"
        )
    arr = arr.reshape(-1)
    if dim is not None and arr.shape[0] != dim:
        raise ValueError(f"{name} must have length {dim}, got {arr.shape[0]} (from shape {np.shape(x)})")
    _finite(arr, name)
    return arr


def as_matrix(M: ArrayLike, rows: int | None, cols: int | None, name: str) -> FloatArray:
    """A finite 2-D float matrix of shape ``(rows, cols)`` (``None``: any size)."""
    arr = _real(M, name)
    if (
        arr.ndim != 2
        or (rows is not None and arr.shape[0] != rows)
        or (cols is not None and arr.shape[1] != cols)
    ):
        want = f"({'k' if rows is None else rows}, {'k' if cols is None else cols})"
        raise ValueError(f"{name} must be a {want} matrix, got shape {arr.shape}")
    _finite(arr, name)
    return arr


def as_points(x: ArrayLike, dim: int, name: str = "x") -> tuple[FloatArray, bool]:
    """Rows ``(m, dim)`` of finite points, and whether one point (rather than a batch) was given.

    One point: ``(dim,)``, a column ``(dim, 1)`` (filterpy's layout), or for
    ``dim = 1`` a scalar.  A batch: ``(m, dim)``; a row ``(1, dim)`` is a batch
    of one, so the caller answers with shape ``(1,)`` (``(1, dim)`` for points),
    as for any other batch.  For ``dim = 1`` the array ``(m, 1)`` is a batch of
    ``m`` numbers, not a column.  Other shapes are a ``ValueError`` naming
    ``name`` and the accepted ones.
    """
    X = _real(x, name)
    if X.ndim == 0 and dim == 1:
        X = X.reshape(1)
    elif X.ndim == 2 and X.shape == (dim, 1) and dim != 1:
        X = X[:, 0]
    single = X.ndim == 1
    X = np.atleast_2d(X)
    if X.ndim != 2 or X.shape[1] != dim:
        one = "(1,) or a scalar" if dim == 1 else f"({dim},) or ({dim}, 1)"
        raise ValueError(
            f"{name} must have shape {one} (one point) or (m, {dim}) (m points), got {np.shape(x)}"
        )
    _finite(X, name)
    return X, single


def as_shape(shape: ArrayLike, d: int) -> tuple[FloatArray, Eig]:
    """A shape matrix: symmetrised, with its eigen-decomposition (round-off eigenvalues set to 0).

    Errors name the defect: size, NaN/inf entries, asymmetry, or a negative eigenvalue.
    """
    Q = _real(shape, "shape")
    if Q.shape != (d, d):
        raise ValueError(f"shape must be a ({d}, {d}) matrix to match the centre, got {Q.shape}")
    if not np.all(np.isfinite(Q)):
        raise ValueError("shape contains NaN or infinite entries")
    scale = float(np.max(np.abs(Q))) if Q.size else 0.0
    asym = float(np.max(np.abs(0.5 * Q - 0.5 * Q.T)))  # halves first: no overflow near 1e308
    if asym > 0.5 * SYMMETRY_RTOL * max(scale, 1e-300):
        raise ValueError(f"shape must be symmetric (max |Q - Q^T| = {2 * asym:.3g})")
    Q = 0.5 * Q + 0.5 * Q.T
    w, V = eigh(Q)
    wmax = max(float(w[-1]), 0.0)
    if w[0] < -PSD_RTOL * max(wmax, float(np.max(np.abs(w)))):
        raise ValueError(
            f"shape must be positive semidefinite (smallest eigenvalue {w[0]:.3g}, largest {w[-1]:.3g})"
        )
    return Q, (np.where(w <= rank_tolerance(wmax, d), 0.0, w), V)


def finite_nonnegative(value: Any, name: str) -> float:
    """A finite scalar ``>= 0`` as a float."""
    if np.ndim(value) != 0:
        raise ValueError(f"{name} must be a scalar, got shape {np.shape(value)}")
    if isinstance(value, (str, bytes)) or np.iscomplexobj(value):
        raise TypeError(f"{name} must be a real number, got {type(value).__name__}")
    v = float(value)
    if not math.isfinite(v) or v < 0:
        raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
    return v


def readonly(arr: ArrayLike) -> FloatArray:
    """A private read-only float copy of ``arr``."""
    out = np.array(arr, dtype=float)
    out.flags.writeable = False
    return out


def as_rng(rng: object) -> np.random.Generator:
    """The generator for ``rng``: a :class:`numpy.random.Generator` as is, or a new one from an int seed.

    Anything else (``None``, a float, a legacy ``RandomState``) is a
    ``TypeError``: results must be reproducible, so randomness is passed in.
    """
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        if rng < 0:
            raise ValueError(f"rng: a seed must be >= 0, got {rng}")
        return np.random.default_rng(int(rng))
    raise TypeError(f"rng must be an int seed or a numpy.random.Generator, got {type(rng).__name__}")
