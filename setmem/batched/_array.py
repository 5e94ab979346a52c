"""``EllipsoidArray``: ``K`` ellipsoids of one dimension ``n`` as stacked arrays."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, overload

import numpy as np
from numpy.typing import ArrayLike

from .._validation import FloatArray, instance
from ..ellipsoid import Ellipsoid
from . import _ops
from ._geometry import closest_rows, gauge2_rows, volume_rows
from ._validate import stacked_eig, validated

__all__ = ["EllipsoidArray"]


class EllipsoidArray:
    """Immutable array of ``K`` ellipsoids ``E_k = {x | (x - c_k)^T Q_k^-1 (x - c_k) <= 1}`` in ``R^n``.

    Parameters
    ----------
    centers : array_like, shape (K, n)
    shapes : array_like, shape (K, n, n)
        Symmetric positive semidefinite, each checked as :class:`setmem.Ellipsoid` checks its
        shape (a ``ValueError`` names the first bad member); flat (singular) members allowed.

    Notes
    -----
    Member ``k`` is ``arr[k]``, an :class:`~setmem.Ellipsoid`; the operations are those of
    :mod:`setmem` applied member by member with the closed-form methods (``"volume"``,
    ``"trace"``), vectorised over ``K``.  Each result is guarded as the single-set result is,
    so it contains the exact set in floating point.  Flat members (and members whose sets
    are proved disjoint) are computed by the single-set code itself.

    Examples
    --------
    >>> X = EllipsoidArray(np.zeros((3, 2)), np.tile(np.eye(2), (3, 1, 1)))
    >>> len(X), X.dim
    (3, 2)
    >>> X.contains([0.5, 0.5]).tolist()
    [True, True, True]
    """

    __slots__ = ("_centers", "_eig", "_kept", "_shapes")
    __array_ufunc__ = None

    def __init__(self, centers: ArrayLike, shapes: ArrayLike) -> None:
        c, Q, w, V = validated(centers, shapes)
        self._set(c, Q, (w, V))

    def _set(self, c: FloatArray, Q: FloatArray, eig: tuple[FloatArray, FloatArray] | None) -> None:
        for a in (c, Q, *(eig or ())):
            a.flags.writeable = False
        self._centers, self._shapes, self._eig = c, Q, eig
        self._kept: dict[int, Ellipsoid] = {}

    @classmethod
    def _trusted(
        cls, centers: FloatArray, shapes: FloatArray, kept: dict[int, Ellipsoid] | None = None
    ) -> EllipsoidArray:
        """Take ownership of fresh, valid (symmetric PSD) arrays without checks.

        ``kept`` maps members to the single-set results they were copied from: ``arr[k]``
        returns those objects, so that what they carry beyond ``(c, Q)`` (a flat outer bound's
        hull allowance, :func:`setmem.constraints.hull_error`) reaches the next operation.
        """
        out = object.__new__(cls)
        out._set(centers, shapes, None)
        out._kept = dict(kept or {})
        return out

    @classmethod
    def from_list(cls, sets: Sequence[Ellipsoid]) -> EllipsoidArray:
        """Stack :class:`~setmem.Ellipsoid` objects of one dimension (at least one)."""
        sets = list(sets)
        if not sets:
            raise ValueError("from_list needs at least one Ellipsoid")
        for k, E in enumerate(sets):
            instance(E, Ellipsoid, f"sets[{k}]")
            if E.dim != sets[0].dim:
                raise ValueError(f"sets[{k}] is {E.dim}-D but sets[0] is {sets[0].dim}-D")
        kept = {k: E for k, E in enumerate(sets) if E.is_degenerate}  # flat: keep what they carry
        return cls._trusted(np.array([E.center for E in sets]), np.array([E.shape for E in sets]), kept)

    @classmethod
    def repeat(cls, E: Ellipsoid, K: int) -> EllipsoidArray:
        """``K`` copies of one ellipsoid."""
        instance(E, Ellipsoid, "E")
        if int(K) < 1:
            raise ValueError(f"K must be >= 1, got {K!r}")
        kept = dict.fromkeys(range(int(K)), E) if E.is_degenerate else None
        return cls._trusted(np.tile(E.center, (int(K), 1)), np.tile(E.shape, (int(K), 1, 1)), kept)

    def to_list(self) -> list[Ellipsoid]:
        """The members as :class:`~setmem.Ellipsoid` objects."""
        return [self[k] for k in range(len(self))]

    # ------------------------------------------------------------------
    @property
    def centers(self) -> FloatArray:
        """Centres, read-only ``(K, n)``."""
        return self._centers

    @property
    def shapes(self) -> FloatArray:
        """Shape matrices, read-only ``(K, n, n)``."""
        return self._shapes

    @property
    def dim(self) -> int:
        """Dimension ``n``."""
        return int(self._centers.shape[1])

    @property
    def eig(self) -> tuple[FloatArray, FloatArray]:
        """``(w (K, n), V (K, n, n))``: ascending eigenvalues (round-off zeros set to 0), eigenvectors."""
        if self._eig is None:
            w, V = stacked_eig(self._shapes)
            w.flags.writeable = V.flags.writeable = False
            self._eig = (w, V)
        return self._eig

    @property
    def is_degenerate(self) -> FloatArray:
        """``(K,)`` bool: the flat members (singular shape)."""
        return np.asarray(self.eig[0][:, 0] <= 0.0)

    def __len__(self) -> int:
        return int(self._centers.shape[0])

    @overload
    def __getitem__(self, index: int) -> Ellipsoid: ...
    @overload
    def __getitem__(self, index: slice | Sequence[int] | np.ndarray) -> EllipsoidArray: ...

    def __getitem__(self, index: Any) -> Ellipsoid | EllipsoidArray:
        """``arr[k]`` an :class:`~setmem.Ellipsoid`; a slice, index array or mask an ``EllipsoidArray``."""
        if isinstance(index, (int, np.integer)):
            k = int(index)
            if not -len(self) <= k < len(self):
                raise IndexError(f"member {k} out of range for an EllipsoidArray of {len(self)}")
            k %= len(self)
            if k in self._kept:
                return self._kept[k]
            w, V = self.eig
            return Ellipsoid._trusted(self._centers[k], self._shapes[k], eig=(w[k], V[k]), symmetric=True)
        c, Q = self._centers[index], self._shapes[index]
        if c.ndim != 2 or len(c) == 0:
            raise IndexError(f"index {index!r} selects no members (an EllipsoidArray holds at least one)")
        ids = np.arange(len(self))[index].tolist()
        kept = {j: self._kept[i] for j, i in enumerate(ids) if i in self._kept}
        return EllipsoidArray._trusted(np.array(c), np.array(Q), kept)

    def __repr__(self) -> str:
        return f"EllipsoidArray(K={len(self)}, n={self.dim})"

    # ------------------------------------------------------------------
    def _points(self, x: ArrayLike, name: str) -> FloatArray:
        """``x`` as one point per member ``(K, n)``; one ``(n,)`` point is broadcast."""
        X = np.asarray(x, dtype=float)
        K, n = len(self), self.dim
        if X.shape == (n,):
            X = np.broadcast_to(X, (K, n))
        if X.shape != (K, n):
            raise ValueError(
                f"{name} must have shape ({n},) or ({K}, {n}) (one point per member), got {X.shape}"
            )
        bad = ~np.all(np.isfinite(X), axis=1)
        if np.any(bad):
            raise ValueError(f"{name}[{int(np.flatnonzero(bad)[0])}] contains NaN or infinite entries")
        return np.array(X)

    def _per_member(self, X: FloatArray, full: Any, single: Any) -> Any:
        """Results of the vectorised path on the full-dimensional rows, ``single(k, x)`` on the flat."""
        return [(k, single(self[k], X[k])) for k in np.flatnonzero(~full).tolist()]

    def contains(self, x: ArrayLike, tol: float = 1e-9) -> np.ndarray:
        """``(K,)`` bool: ``x_k in E_k`` by the rule of :meth:`setmem.Ellipsoid.contains`.

        ``x`` is ``(K, n)`` (one point per member) or ``(n,)`` (the same point for all).
        """
        tol = float(tol)
        if not tol >= 0:
            raise ValueError(f"tol must be a number >= 0, got {tol!r}")
        X = self._points(x, "x")
        w, V = self.eig
        full = w[:, 0] > 0.0
        g = np.sqrt(gauge2_rows(self._centers, np.where(full[:, None], w, 1.0), V, X))
        out = g * g <= 1.0 + tol
        for k, v in self._per_member(X, full, lambda E, p: E.contains(p, tol=tol)):
            out[k] = v
        return np.asarray(out)

    def volume(self) -> FloatArray:
        """``(K,)`` volumes ``omega_n sqrt(det Q_k)`` (computed in logs; 0 for flat members)."""
        return volume_rows(self.eig[0])

    def closest_point(self, x: ArrayLike) -> FloatArray:
        """``(K, n)``: the point of ``E_k`` nearest ``x_k`` (secular Newton, all members at once)."""
        X = self._points(x, "x")
        w, V = self.eig
        full = w[:, 0] > 0.0
        P = closest_rows(self._centers, np.where(full[:, None], w, 1.0), V, X)
        for k, p in self._per_member(X, full, lambda E, q: E.closest_point(q)):
            P[k] = p
        return P

    def distance(self, x: ArrayLike) -> FloatArray:
        """``(K,)``: Euclidean distance from ``x_k`` to ``E_k`` (0 inside)."""
        X = self._points(x, "x")
        return np.asarray(np.linalg.norm(X - self.closest_point(X), axis=1))

    # ------------------------------------------------------------------
    def _partner(self, other: Any, name: str) -> EllipsoidArray:
        """``other`` as an array of ``K`` members of dimension ``n`` (one Ellipsoid is repeated)."""
        if isinstance(other, Ellipsoid):
            other = EllipsoidArray.repeat(other, len(self))
        instance(other, EllipsoidArray, name)
        if len(other) != len(self):
            raise ValueError(f"{name} has {len(other)} members but this array has {len(self)}")
        return other

    def minkowski_sum(self, other: EllipsoidArray | Ellipsoid, *, method: str = "volume") -> EllipsoidArray:
        """Outer bounds of ``E_k + F_k``: :func:`setmem.minkowski_sum` per member (closed forms)."""
        F = self._partner(other, "other")
        if F.dim != self.dim:
            raise ValueError(f"other is {F.dim}-D but this array is {self.dim}-D")
        return _ops.sum_arrays(self, F, method)

    def intersection(self, other: Any, *, method: str = "volume") -> EllipsoidArray:
        """Outer bounds of ``E_k ∩ F_k`` (:func:`setmem.intersection` per member, closed forms).

        ``other``: an ``EllipsoidArray`` or one ``Ellipsoid``, or measurement strips as a
        ``(y (K, m), noise[, C])`` tuple (then :meth:`update`).
        """
        if isinstance(other, tuple):
            return self.update(*other, method=method)
        F = self._partner(other, "other")
        if F.dim != self.dim:
            raise ValueError(f"other is {F.dim}-D but this array is {self.dim}-D")
        return _ops.intersect_arrays(self, F, method)

    def update(
        self,
        y: ArrayLike,
        noise: EllipsoidArray | Ellipsoid,
        C: ArrayLike | None = None,
        *,
        method: str = "volume",
    ) -> EllipsoidArray:
        """Outer bounds of ``E_k ∩ {x | y_k - C x in noise_k}``: :func:`setmem.update` per member.

        ``y`` ``(K, m)``; ``noise`` one ``Ellipsoid`` in ``R^m`` or ``K`` of them; ``C`` ``(m, n)``
        (default identity).
        """
        return _ops.update_full(self, y, self._partner(noise, "noise"), C, method)

    def predict(self, disturbance: EllipsoidArray | Ellipsoid, *, method: str = "volume") -> EllipsoidArray:
        """Outer bounds of ``E_k + W_k``: :func:`setmem.predict` per member (``A = B = I``)."""
        W = self._partner(disturbance, "disturbance")
        if W.dim != self.dim:
            raise ValueError(f"the disturbance is {W.dim}-D but the state is {self.dim}-D")
        return _ops.predict_arrays(self, W, method)

    def predict_update(
        self,
        disturbance: EllipsoidArray | Ellipsoid,
        y: ArrayLike,
        noise: EllipsoidArray | Ellipsoid,
        C: ArrayLike | None = None,
        *,
        method: str = "volume",
    ) -> EllipsoidArray:
        """``K`` filter steps in lockstep: :func:`setmem.predict_update` (closed form) per member.

        The prediction ``E_k + W_k`` then the update with ``y_k = C x + v``, ``v in noise_k``.
        """
        W = self._partner(disturbance, "disturbance")
        if W.dim != self.dim:
            raise ValueError(f"the disturbance is {W.dim}-D but the state is {self.dim}-D")
        return _ops.step_arrays(self, W, y, self._partner(noise, "noise"), C, method)
