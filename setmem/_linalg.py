"""numpy.linalg's symmetric eigen-solver and SVD for the closed forms' small matrices, without the wrapper.

For a 2x2 or 3x3 matrix, ``np.linalg.eigh``/``svd`` spend most of their time in Python: argument
conversion and checks, and an ``np.errstate`` context that turns LAPACK's non-convergence into a
``LinAlgError``.  The functions here call the same LAPACK gufuncs
(``numpy.linalg._umath_linalg``) directly on the library's own float64 arrays, so the results are
the same numbers (the same routine on the same data); a non-finite result, which is how the
gufunc reports non-convergence, is recomputed by the public function, which then raises as
before.  If this numpy has no such gufuncs, or they do not reproduce the public functions on a
probe matrix at import, the public functions are used.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

__all__ = ["eigh", "eigvalsh", "svd_full"]


def _public_eigh(a: FloatArray) -> tuple[FloatArray, FloatArray]:
    w, V = np.linalg.eigh(a)
    return w, V


def _public_svd(a: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    U, S, Vt = np.linalg.svd(a, full_matrices=True)
    return U, S, Vt


def _public_eigvalsh(a: FloatArray) -> FloatArray:
    return np.asarray(np.linalg.eigvalsh(a), dtype=np.float64)


def _gufuncs() -> tuple[Any, Any, Any] | None:
    """``(eigh_lo, svd_f, eigvalsh_lo)`` if they exist and reproduce the public functions on probes."""
    try:
        from numpy.linalg import _umath_linalg as um

        gufuncs = (um.eigh_lo, um.svd_f, um.eigvalsh_lo)
        probes = [
            np.array([[2.0, 0.3], [0.3, 1e-3]]),
            np.array([[4.0, 1.0, -2.0], [1.0, 3.0, 0.5], [-2.0, 0.5, 5.0]]),
        ]
        for P in probes:
            G = P + np.array(P[::-1])  # also a non-symmetric one for the SVD
            fast = (
                *gufuncs[0](P, signature="d->dd"),
                *gufuncs[1](G, signature="d->ddd"),
                gufuncs[2](P, signature="d->d"),
            )
            ref = (*np.linalg.eigh(P), *np.linalg.svd(G, full_matrices=True), np.linalg.eigvalsh(P))
            if not all(
                x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes()
                for x, y in zip(fast, ref)
            ):
                return None
        return gufuncs
    except Exception:  # pragma: no cover - another numpy: the public functions
        return None


_FAST = _gufuncs()


if _FAST is not None:
    _eigh_lo, _svd_f, _eigvalsh_lo = _FAST

    def eigh(a: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``np.linalg.eigh(a)`` (the lower triangle) of a float64 matrix ``a``: the same arrays."""
        w, V = _eigh_lo(a, signature="d->dd")
        if not w[0] == w[0]:  # NaN: LAPACK did not converge (or the data were not finite)
            return _public_eigh(a)  # raises LinAlgError as before
        return w, V

    def svd_full(a: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``np.linalg.svd(a, full_matrices=True)`` of a float64 matrix ``a``: the same arrays."""
        if a.size == 0:
            return _public_svd(a)
        U, S, Vt = _svd_f(a, signature="d->ddd")
        if not S[0] == S[0]:
            return _public_svd(a)
        return U, S, Vt

    def eigvalsh(a: FloatArray) -> FloatArray:
        """``np.linalg.eigvalsh(a)`` of a float64 symmetric matrix ``a``: the same array."""
        w = _eigvalsh_lo(a, signature="d->d")
        if not w[0] == w[0]:
            return _public_eigvalsh(a)
        return w

else:  # pragma: no cover - another numpy
    eigh: Callable[[FloatArray], tuple[FloatArray, FloatArray]] = _public_eigh  # type: ignore[no-redef]
    svd_full: Callable[[FloatArray], tuple[FloatArray, FloatArray, FloatArray]] = _public_svd  # type: ignore[no-redef]
    eigvalsh: Callable[[FloatArray], FloatArray] = _public_eigvalsh  # type: ignore[no-redef]
