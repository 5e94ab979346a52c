r"""Normal-bundle evaluation of the cell: closest points, normals, ``kappa``, owners.

Every point outside the convex set ``E`` is ``q = a + t n`` for a unique pair
``(a, n)`` of the normal bundle of ``E`` (``a`` the closest point of ``E``,
``n`` a unit outward normal there) and ``t = dist(q, E) > 0``.  Along such a
ray ``|q - p_i| >= t`` holds exactly for ``t <= r_i`` with

.. math::  r_i = \frac{|p_i - a|^2}{2 (p_i - a)^T n}
           = \frac{1}{\kappa_i},\qquad
           \kappa_i = \frac{2 (p_i - a)^T n}{|p_i - a|^2},

and for every ``t`` when ``kappa_i <= 0`` (pursuer ``i`` never bounds the
ray).  The cell is ``E`` plus the segments ``0 <= t <= r = 1 / max_i kappa_i``;
the pursuer attaining the maximum owns that point of the boundary.  Working
with ``kappa`` keeps every quantity finite.

The normal bundle is parametrised by the unit sphere through the nearest-point
map of a sphere around ``mu``: for a unit vector ``u``, ``z = mu + R u`` with
``R = 2 sqrt(lambda_max(Sigma))`` lies outside ``E``, ``a = proj_E(z)`` and
``n = (z - a)/|z - a|``.  This is a bijection ``S^2 -> normal bundle`` for
every positive semidefinite ``Sigma``: for a full ellipsoid, for flat discs
and segments (whose faces carry a whole family of ``a`` with one normal, which
the classic parametrisation by ``n`` alone misses) and for ``Sigma = 0``
(``a = mu``, ``n = u``: the ordinary Voronoi cell of ``mu``).

Walls.  In a bounded convex arena ``A = {q | G q <= h}`` (unit rows ``g_k``)
that holds ``E`` in its interior, the ray of ``(a, n)`` leaves ``A`` at
``t = s_k / (g_k^T n)`` through wall ``k`` with ``g_k^T n > 0``, ``s_k = h_k - g_k^T a > 0``
the slack of ``a``.  So wall ``k`` enters exactly like a pursuer, with

.. math::  \kappa_{N+k} = \frac{g_k^T n}{h_k - g_k^T a},

(``<= 0``: the ray never meets the wall) and the cell ``V_E \cap A`` is ``E``
plus the segments ``0 <= t <= 1 / max(kappa_1 .. kappa_{N+M})``.  Its boundary
point ``a + n / kappa_{N+k}`` lies on the plane ``g_k^T q = h_k``, and some
``kappa_{N+k}`` is positive in every direction (``A`` is bounded), so the
cell is always bounded.

Everything here works in the eigenframe of ``Sigma`` relative to ``mu``.
The closest points of a full ellipsoid come from :func:`sphere_multiplier`
(the secular-equation Newton iteration of :mod:`setmem.projection`,
unrolled for three axes), of a flat one from :func:`setmem.secular_multiplier`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from setmem import secular_multiplier

from .vectors import unit

__all__ = ["BundlePoints", "NormalBundle", "sphere_multiplier"]

#: Newton iterations of :func:`sphere_multiplier` at most (it takes 3-9).
SPHERE_MAX_ITER = 60
#: ... stopping once every step is this small relative to ``t`` (as :func:`setmem.secular_multiplier`).
SPHERE_RTOL = 1e-12


def sphere_multiplier(w: np.ndarray, Z: np.ndarray) -> np.ndarray:
    """The multiplier ``t`` of the closest points of ``E`` to the rows of ``Z`` (m, 3), for ``w > 0``.

    The root of ``phi(t) = sum_j w_j z_j^2 / (w_j + t)^2 = 1`` by Newton's
    method on ``F(t) = phi(t)^{-1/2} - 1``, the iteration of
    :func:`setmem.secular_multiplier` (same bracket safeguard, same stopping
    rule) with the three axes unrolled and a closer start: ``F`` is exactly
    linear, ``(t + w)/h - 1``, when the ``w_j`` are equal, so the start is
    ``h - wbar`` with ``h = sqrt(sum_j w_j z_j^2)`` and ``wbar`` the
    ``w_j z_j^2``-weighted mean of the ``w_j``.  Every row must lie outside
    ``E`` (``phi(0) > 1``), as the parameter sphere of radius
    ``2 sqrt(w_max)`` does.  It agrees with :func:`setmem.secular_multiplier`
    to round-off (``tests/test_cell3d_fast.py``) at a third of its cost.
    """
    A = (w * Z * Z).T.copy()  # (3, m)
    wc = w[:, None]
    S = A.sum(axis=0)
    hi = np.sqrt(S)
    lo = np.maximum(hi - w[-1], 0.0)
    x = np.clip(hi - (w @ A) / S, lo, hi)
    for _ in range(SPHERE_MAX_ITER):
        d = 1.0 / (wc + x)
        q = A * d * d
        r = 1.0 / np.sqrt(q.sum(axis=0))
        F = r - 1.0  # increasing in t
        lo = np.where(F < 0, x, lo)
        hi = np.where(F > 0, x, hi)
        new = x - F / (r * r * r * np.einsum("ij,ij->j", q, d))
        new = np.where((new >= lo) & (new <= hi), new, 0.5 * (lo + hi))
        done = np.abs(new - x) <= SPHERE_RTOL * x
        x = new
        if done.all():
            break
    return x


class BundlePoints(NamedTuple):
    """Cell data at ``m`` unit parameters (eigenframe, relative to ``mu``).

    Attributes
    ----------
    a : ndarray, shape (m, 3)
        Closest points of ``E``.
    n : ndarray, shape (m, 3)
        Unit outward normals of ``E`` there.
    q : ndarray, shape (m, 3)
        Boundary points of the cell, ``a + n / max_i kappa_i``.
    kappa : ndarray, shape (m, N + M)
        ``kappa_i`` of every pursuer, then of every wall (see module notes).
    owner : ndarray of int, shape (m,)
        The pursuer (``< N``) or wall (``N + k``) attaining ``max_i kappa_i``.
    """

    a: np.ndarray
    n: np.ndarray
    q: np.ndarray
    kappa: np.ndarray
    owner: np.ndarray


@dataclass(frozen=True)
class NormalBundle:
    """The normal bundle of ``E(mu, Sigma)`` and the pursuers, in the eigenframe of ``Sigma``.

    Attributes
    ----------
    w : ndarray, shape (3,)
        Eigenvalues of ``Sigma`` (ascending, round-off zeros set to 0).
    radius : float
        ``R = 2 sqrt(lambda_max)``, radius of the parametrising sphere.
    pursuers : ndarray, shape (N, 3)
        ``V^T (p_i - mu)``: pursuers in the eigenframe relative to ``mu``.
    pursuers_sq : ndarray, shape (N,)
        Their squared norms.
    walls : ndarray, shape (M, 3)
        Unit wall normals ``V^T g_k`` in the eigenframe (``M = 0``: no arena).
    wall_offsets : ndarray, shape (M,)
        ``h_k - g_k^T mu`` (positive: ``mu`` is inside).
    """

    w: np.ndarray
    radius: float
    pursuers: np.ndarray
    pursuers_sq: np.ndarray
    walls: np.ndarray
    wall_offsets: np.ndarray

    @classmethod
    def from_eig(
        cls,
        w: np.ndarray,
        V: np.ndarray,
        center: np.ndarray,
        pursuers: np.ndarray,
        walls: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> NormalBundle:
        """From the eigenpairs ``(w, V)`` of ``Sigma``, the centre ``mu``, the pursuers (N, 3), the walls.

        ``walls = (G, h)``, shapes (M, 3) and (M,) with unit rows, or None.
        """
        wmax = max(float(w[-1]), 0.0)
        P = (pursuers - center) @ V  # pursuers in the eigenframe
        Psq = np.sum(P**2, axis=1)
        G, h = (
            (np.empty((0, 3)), np.empty(0)) if walls is None else (walls[0] @ V, walls[1] - walls[0] @ center)
        )
        for x in (P, Psq, G, h):
            x.flags.writeable = False
        return cls(w, float(2.0 * np.sqrt(wmax)), P, Psq, G, h)

    def closest(self, U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Normal-bundle pairs ``(a, n)`` of the unit parameters ``U`` (m, 3)."""
        if self.radius == 0.0:
            return np.zeros_like(U), U
        w = self.w
        Z = self.radius * U
        pos = w > 0
        t = sphere_multiplier(w, Z) if pos.all() else secular_multiplier(w, Z)
        A = np.zeros_like(Z)
        A[:, pos] = w[pos] * Z[:, pos] / (w[pos] + t[:, None])  # zero on null axes
        return A, unit(Z - A)

    def closest_parameters(self) -> tuple[np.ndarray, np.ndarray]:
        """Parameters (N, 3) of the rays through the pursuers' closest points of ``E``, and their owners (N,).

        Pursuer ``i`` attains its smallest ray length ``dist(p_i, E)/2`` on
        the ray from ``a_i = proj_E(p_i)`` along ``n_i = unit(p_i - a_i)``;
        its parameter is ``u_i = (a_i + s n_i)/R`` with ``|a_i + s n_i| = R``.
        For ``Sigma = 0`` (no narrow pieces: a pursuer near ``mu`` cuts off a
        half-space) the result is empty.
        """
        if self.radius == 0.0:
            return np.empty((0, 3)), np.empty(0, dtype=int)
        P, A = self.pursuers, self._pursuer_closest
        n = unit(P - A)
        an = np.sum(A * n, axis=1)
        s = -an + np.sqrt(np.maximum(an * an - np.sum(A * A, axis=1) + self.radius**2, 0.0))
        U = unit(A + s[:, None] * n)
        return U, self.evaluate(U).owner

    @functools.cached_property
    def _pursuer_closest(self) -> np.ndarray:
        """``proj_E(p_i)`` (N, 3): ``a = Sigma (Sigma + t I)^{-1} p`` with the secular multiplier ``t``."""
        w, P = self.w, self.pursuers
        t = secular_multiplier(w, P)
        pos = w > 0
        A = np.zeros_like(P)
        A[:, pos] = w[pos] * P[:, pos] / (w[pos] + t[:, None])
        A.flags.writeable = False  # (computed once per bundle)
        return A

    def distances(self) -> np.ndarray:
        """``dist(p_i, E)`` of every pursuer, shape (N,)."""
        return np.linalg.norm(self.pursuers - self._pursuer_closest, axis=1)

    def _kappa(self, a: np.ndarray, n: np.ndarray) -> np.ndarray:
        """``kappa_i`` (m, N) of the pairs ``(a, n)``."""
        P = self.pursuers
        Pn = n @ P.T  # p_i^T n
        an = np.sum(a * n, axis=1)
        nsq = self.pursuers_sq[None, :] - 2.0 * (a @ P.T) + np.sum(a * a, axis=1)[:, None]
        kappa = 2.0 * (Pn - an[:, None]) / nsq
        if len(self.walls) == 0:
            return kappa
        G = self.walls  # kappa of the walls: g^T n / (h - g^T a), the slack h - g^T a > 0 inside
        return np.concatenate([kappa, (n @ G.T) / (self.wall_offsets[None, :] - a @ G.T)], axis=1)

    def kappa(self, U: np.ndarray) -> np.ndarray:
        """``kappa_i`` (m, N) at the unit parameters ``U`` (m, 3)."""
        return self._kappa(*self.closest(U))

    def evaluate(self, U: np.ndarray) -> BundlePoints:
        """Pointwise cell data at the unit parameters ``U``, shape (m, 3)."""
        a, n = self.closest(U)
        kappa = self._kappa(a, n)
        owner = np.argmax(kappa, axis=1)
        kmax = kappa[np.arange(len(owner)), owner]
        # a bounded cell has kmax > 0 everywhere; guard round-off near-critical
        r = 1.0 / np.maximum(kmax, 1e-300)
        return BundlePoints(a, n, a + r[:, None] * n, kappa, owner)

    def gap(self, U: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``kappa_a - kappa_b`` at the directions ``U`` (m, 3) (normalised here), pairs (m,)."""
        kappa = self.kappa(unit(U))
        r = np.arange(len(U))
        return kappa[r, a] - kappa[r, b]
