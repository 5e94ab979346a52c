"""The boundary of the estimate ``E(mu, Sigma)`` as one periodic counter-clockwise parameter.

Every point outside ``E`` is ``q = a + r n`` with ``a`` the closest point of
``E`` and ``n`` the outward unit normal of ``E`` at ``a`` (see
:mod:`pursuit.cell2d.rays`).  This module parametrises the pairs
``(a, n)`` by one periodic parameter ``T``, counter-clockwise, and gives
their derivatives ``a' = da/dT`` and ``n' = dn/dT``:

* full-rank or zero ``Sigma`` (:class:`EllipseBoundary`): ``T = psi`` with
  normal angle ``phi(psi)``, ``tan(phi - theta0) = k tan(psi)``,
  ``k = (alpha/beta)^(1/4)`` for semi-axes ``alpha >= beta`` along the major
  axis at angle ``theta0`` (``k = 1`` for a circle or a point).  The
  substitution spreads nodes evenly between the flat sides of a thin
  ellipse, where the support point ``a`` moves fast, and its ends, where the
  normal turns fast.  ``a = mu + Sigma n / sqrt(n^T Sigma n)`` and
  ``da/dphi = rho t`` with the radius of curvature
  ``rho = det(Sigma) / (n^T Sigma n)^(3/2)`` and tangent ``t = J n``.
* rank-1 ``Sigma = s s^T``, a segment (:class:`SegmentBoundary`): four arcs,
  the two end caps (``a = mu +- s`` fixed, ``n`` turning by ``pi``) and the
  two flat sides (``n`` fixed, ``a`` sliding along the segment at unit
  speed).

Both classes also solve, in closed form, for the parameters where a
pursuer's ray denominator ``D_i = (p_i - a)^T n`` changes sign (the
validity endpoints used by the boundedness certificate).

All plane vectors are complex numbers ``x + iy`` here, to keep the number
of numpy calls per evaluation small: ``u^T v = Re(u conj(v))``,
``u x v = Im(conj(u) v)``, and rotation by +90 degrees is multiplication by
``i``.  The eigen-decomposition of the 2x2 shape is the closed form (not
``numpy.linalg.eigh``), with :func:`setmem.rank_tolerance` deciding the rank.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from setmem import rank_tolerance

from .dd import exact_det
from .secular import closest_in_python

__all__ = ["Boundary", "EllipseBoundary", "Frames", "SegmentBoundary", "boundary_of"]

#: Signs of the two roots ``2 phi = gamma +- beta`` of a validity endpoint equation.
_PLUS_MINUS = np.array([1.0, -1.0])
#: Newton steps of the secular equation of a closest point (monotone, quadratic).
_SECULAR_MAX_ITER = 60
#: Up to this many closest points the iteration runs in plain Python (numpy's calls cost more).
_SECULAR_PYTHON = 16
#: The junctions of a smooth closed arc: only its start ``T = 0``.
_ONE_JUNCTION = np.array([0.0])
_ONE_JUNCTION.flags.writeable = False
_NO_SEEDS = np.empty(0)
_NO_SEEDS.flags.writeable = False
#: An ellipse is thin when the substitution's factor ``k = (alpha/beta)^(1/2)`` exceeds this ...
THIN_K = 4.0
#: ... and then gets this many extra ownership-search samples, evenly spaced along its flat sides.
FLAT_SEEDS = 32


class Frames(NamedTuple):
    """Support point, outward normal and their ``T``-derivatives, complex arrays (m,)."""

    a: np.ndarray
    da: np.ndarray
    n: np.ndarray
    dn: np.ndarray


class Boundary(Protocol):
    """A counter-clockwise periodic parametrisation ``T -> (a, n)`` of the boundary of E."""

    @property
    def period(self) -> float:
        """Length of the parameter period."""
        ...

    @property
    def junctions(self) -> np.ndarray:
        """Parameters where the parametrisation may have a kink (arc starts), ascending."""
        ...

    @property
    def size(self) -> float:
        """Largest semi-axis of E, ``sqrt(lambda_max)``."""
        ...

    @property
    def area(self) -> float:
        """Area of E itself."""
        ...

    @property
    def smooth(self) -> bool:
        """True when the parametrisation is one smooth periodic arc (no kink at ``T = 0``)."""
        ...

    @property
    def seeds(self) -> np.ndarray:
        """Extra parameters for the ownership search (the flat sides of a thin ellipse), (S,)."""
        ...

    @property
    def resolution(self) -> float:
        """Parameter scale of the finest feature of the parametrisation (1 unless E is thin)."""
        ...

    def frames(self, T: np.ndarray) -> Frames:
        """``a, a', n, n'`` at parameters ``T`` (m,)."""
        ...

    def validity_endpoints(self, P: np.ndarray, dP: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Parameters where some ``D_i`` changes sign (K,), and the pursuer ``i`` of each (K,).

        ``P`` (N, 2) are the pursuers, ``dP`` (N,) the offsets ``p_i - mu`` as complex numbers.
        """
        ...

    def closest_parameters(self, dP: np.ndarray) -> np.ndarray:
        """Parameters ``T*_i`` (K,) of the closest points of E to the points ``mu + dP`` (K,) outside E."""
        ...


@dataclass(frozen=True, eq=False)
class EllipseBoundary:
    """Full-rank ``Sigma`` (a smooth ellipse) or ``Sigma = 0`` (a point): one smooth arc.

    ``lam = (alpha, beta)`` are the eigenvalues, major first, ``rot0`` the
    unit complex number of the major axis, ``k`` the substitution's factor,
    ``sig = (sxx, sxy, syy)`` the shape's entries.
    """

    mu: complex
    sig: tuple[float, float, float]
    lam: tuple[float, float]
    det: float
    theta0: float
    rot0: complex
    k: float

    period = 2.0 * math.pi
    smooth = True

    @functools.cached_property
    def junctions(self) -> np.ndarray:
        """``T = 0``, and for a thin ellipse the :attr:`seeds` too (cuts for the quadrature's pieces)."""
        if self.k <= THIN_K:
            return _ONE_JUNCTION
        out = np.concatenate([_ONE_JUNCTION, np.sort(np.mod(self.seeds, self.period))])
        out.flags.writeable = False
        return out

    @property
    def resolution(self) -> float:
        """Parameter scale of the finest feature: 1, or ``1/k^2 ~ sqrt(beta/alpha)`` (flat sides) if thin."""
        return 1.0 if self.k <= THIN_K else 1.0 / (self.k * self.k)

    @functools.cached_property
    def seeds(self) -> np.ndarray:
        """``FLAT_SEEDS`` parameters evenly spaced in the eccentric anomaly if E is thin (k > ``THIN_K``).

        The substitution ``psi`` squeezes the flat sides of a very thin
        ellipse into ``~sqrt(beta / alpha)`` of the period; the support point
        of eccentric anomaly ``t`` has ``psi = atan2(alpha sin t, k beta cos t)``.
        """
        if self.k <= THIN_K:
            return _NO_SEEDS
        alpha, beta = math.sqrt(self.lam[0]), math.sqrt(self.lam[1])
        t = (np.arange(FLAT_SEEDS) + 0.5) * (2.0 * math.pi / FLAT_SEEDS)
        return np.arctan2(alpha * np.sin(t), (self.k * beta) * np.cos(t))

    @property
    def size(self) -> float:
        """Largest semi-axis, ``sqrt(lambda_max)``."""
        return math.sqrt(self.lam[0])

    @property
    def area(self) -> float:
        """``pi sqrt(det Sigma)``."""
        return math.pi * math.sqrt(self.det)

    def frames(self, T: np.ndarray) -> Frames:
        """``a, a', n, n'`` at ``T`` (m,); no reduction of ``T`` is needed (2 pi-periodic)."""
        mu = self.mu
        if self.lam[0] == 0.0:  # a point (size 0): the normal turns at unit speed
            e = np.exp(1j * T)
            return Frames(np.full(T.shape, mu), np.zeros(T.shape, complex), e, 1j * e)
        # in the eigenframe (major axis first): n ∝ (cos psi, k sin psi)
        c = np.cos(T)
        ks = self.k * np.sin(T)
        c2, ks2 = c * c, ks * ks
        den = c2 + ks2
        rot0 = self.rot0
        n = (rot0 * c + (1j * rot0) * ks) * den**-0.5
        dn = n * ((1j * self.k) / den)  # dphi/dpsi = k / den, dn/dphi = i n
        l1, l2 = self.lam
        # Sigma n / sqrt(n^T Sigma n) in the eigenframe, then rotated back
        sig_den = l1 * c2 + l2 * ks2  # = den * n^T Sigma n
        a = ((rot0 * l1) * c + (1j * rot0 * l2) * ks) * sig_den**-0.5 + mu
        # da/dpsi = rho dn/dpsi with rho = det / (n^T Sigma n)^(3/2)
        da = dn * (self.det * (den / sig_den) ** 1.5)
        return Frames(a, da, n, dn)

    def validity_endpoints(self, P: np.ndarray, dP: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Roots of ``D_i = (p_i - mu)^T n - sqrt(n^T Sigma n)`` in ``psi``.

        ``D_i = 0`` implies ``n^T (d d^T - Sigma) n = 0``, ``d = p_i - mu``, a
        quadratic form on the circle, ``A + B cos 2phi + C sin 2phi = 0``,
        solved in closed form; spurious roots (``d^T n < 0``) only add test
        points.
        """
        sxx, sxy, syy = self.sig
        # A + B cos 2phi + C sin 2phi = A + Re(conj(Z) e^{2 i phi}), Z = B + iC
        Z = 0.5 * (dP * dP - complex(sxx - syy, 2.0 * sxy))
        A = 0.5 * ((dP * dP.conj()).real - (sxx + syy))
        gam = np.arctan2(Z.imag, Z.real)
        # np.clip(., -1, 1) as two ufuncs (the same values, NaN included; clip's wrapper costs more)
        beta = np.arccos(np.minimum(np.maximum(-A / np.maximum(np.abs(Z), 1e-300), -1.0), 1.0))
        # roots 2 phi = gam +- beta (mod 2 pi); x = phi - theta0 in the eigenframe
        x = 0.5 * (gam[:, None] + beta[:, None] * _PLUS_MINUS) - self.theta0
        # psi from phi: tan(psi) = tan(phi - theta0) / k, same quadrant (k > 0);
        # the roots phi + pi give psi + pi
        psi = np.arctan2(np.sin(x) * (1.0 / self.k), np.cos(x)).ravel()
        return np.concatenate([psi, psi + math.pi]), _endpoint_owners(P.shape[0])

    def closest_parameters(self, dP: np.ndarray) -> np.ndarray:
        """``psi`` of the closest points of E to ``mu + dP`` (K,), all outside E.

        In the eigenframe ``x = R^T dP`` the closest point has the normal
        ``n ∝ (x_1 / (l_1 + t), x_2 / (l_2 + t))`` with ``t > 0`` the root of
        the secular equation ``s(t) = sum_k l_k x_k^2 / (l_k + t)^2 = 1``;
        ``s`` is convex and decreasing, so Newton's method from the lower
        bound ``max_k (sqrt(l_k) |x_k| - l_k)`` increases monotonically to
        the root.  Then ``tan psi = n_2 / (k n_1)``.
        """
        x = dP * self.rot0.conjugate()
        if self.lam[0] == 0.0:  # a point: T is the absolute normal angle
            return np.angle(dP)
        if x.size <= _SECULAR_PYTHON:
            try:
                return closest_in_python(self.lam, self.k, x, _SECULAR_MAX_ITER)
            except ZeroDivisionError:  # x = 0 (a point at mu, never outside E): as numpy does
                pass
        l1, l2 = self.lam
        c1, c2 = l1 * x.real**2, l2 * x.imag**2
        t = np.maximum(np.maximum(np.sqrt(c1) - l1, np.sqrt(c2) - l2), 0.0)
        for _ in range(_SECULAR_MAX_ITER):
            g1, g2 = 1.0 / (l1 + t), 1.0 / (l2 + t)
            s = c1 * g1 * g1 + c2 * g2 * g2
            step = (s - 1.0) / (2.0 * (c1 * g1**3 + c2 * g2**3))
            t = t + np.maximum(step, 0.0)
            if not (step > 1e-15 * (t + l2)).any():
                break
        return np.arctan2(x.imag / (l2 + t) / self.k, x.real / (l1 + t))


@dataclass(frozen=True, eq=False)
class SegmentBoundary:
    """Rank-1 ``Sigma = s s^T``: the segment ``mu +- s``, ``s = half * v``, as four arcs.

    Arcs: cap(+s) on ``[0, pi)``, flat side (normal ``n0 = i v``) on
    ``[pi, pi + 2 half)``, cap(-s) on ``[pi + 2 half, 2 pi + 2 half)``, flat
    side (normal ``-n0``) up to the period ``2 pi + 4 half``; ``junctions``
    are the four arc starts.  ``v`` is the unit direction, ``v_c`` the same
    as a complex number; build it with :func:`boundary_of`.
    """

    mu: complex
    center: np.ndarray
    v: np.ndarray
    v_c: complex
    half: float
    period: float
    junctions: np.ndarray

    smooth = False
    area = 0.0
    seeds = _NO_SEEDS
    resolution = 1.0

    @property
    def size(self) -> float:
        """Half-length of the segment, ``sqrt(lambda_max)``."""
        return self.half

    def frames(self, T: np.ndarray) -> Frames:
        """``a, a', n, n'`` at ``T`` (m,), reduced modulo the period."""
        T = np.mod(T, self.period)
        mu = self.mu
        v = self.v_c
        L = self.half
        n0 = 1j * v
        m = T.shape[0]
        a = np.empty(m, complex)
        da = np.zeros(m, complex)
        n = np.empty(m, complex)
        dn = np.zeros(m, complex)
        j1, j2, j3 = self.junctions[1:]
        cap1 = T < j1
        flat1 = (T >= j1) & (T < j2)
        cap2 = (T >= j2) & (T < j3)
        flat2 = T >= j3
        for mask, end, start in ((cap1, 1.0, 0.0), (cap2, -1.0, j2)):
            # cap(+s) starts at normal -n0, cap(-s) at +n0; both turn by pi
            nm = (-n0 * end) * np.exp(1j * (T[mask] - start))
            n[mask] = nm
            dn[mask] = 1j * nm
            a[mask] = mu + end * L * v
        a[flat1] = mu + (L - (T[flat1] - j1)) * v
        da[flat1] = -v
        n[flat1] = n0
        a[flat2] = mu + ((T[flat2] - j3) - L) * v
        da[flat2] = v
        n[flat2] = -n0
        return Frames(a, da, n, dn)

    def validity_endpoints(self, P: np.ndarray, dP: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Parameters on the caps where ``D_i = (p_i - a)^T n`` vanishes: ``n ⟂ p_i - a``.

        On the flat sides ``D_i`` is linear in ``T`` with a fixed sign pattern
        given by the junctions, which the certificate checks as well.
        """
        v, L, mu = self.v, self.half, self.center
        phiv = math.atan2(v[1], v[0])
        Ts, owners = [], []
        for end, start in ((1.0, 0.0), (-1.0, math.pi + 2 * L)):
            phi0 = phiv - math.pi / 2 + (math.pi if end < 0 else 0.0)
            e = P - (mu + end * L * v)
            ang = np.arctan2(e[:, 1], e[:, 0])
            for sgn in (1.0, -1.0):
                rel = np.mod(ang + sgn * math.pi / 2 - phi0, 2 * math.pi)
                inside = rel <= math.pi
                Ts.append(start + rel[inside])
                owners.append(np.nonzero(inside)[0])
        return np.concatenate(Ts), np.concatenate(owners)

    def closest_parameters(self, dP: np.ndarray) -> np.ndarray:
        """``T`` of the closest points of the segment to ``mu + dP`` (K,), all off the segment.

        With ``s = dP^T v`` and ``h = dP^T n0``: a flat side if ``|s| < L``
        (``n0`` if ``h > 0``), else the end cap of the sign of ``s``.
        """
        v = self.v_c
        L = self.half
        j1, j2, j3 = self.junctions[1:].tolist()
        x = dP * v.conjugate()  # (s, h) as a complex number
        s, h = x.real, x.imag
        cap_plus = np.mod(np.angle((x - L) * 1j), 2.0 * math.pi)  # n = -n0 e^{iT}: T = angle(e / -n0)
        cap_minus = j2 + np.mod(np.angle((x + L) * -1j), 2.0 * math.pi)
        flat = np.where(h > 0.0, j1 + (L - s), j3 + (s + L))
        return np.where(s >= L, cap_plus, np.where(s <= -L, cap_minus, flat))


@functools.lru_cache(maxsize=64)
def _endpoint_owners(n: int) -> np.ndarray:
    """The pursuers of an ellipse's ``4 n`` validity endpoints: ``[0, 0, 1, 1, ..] * 2`` (read-only)."""
    owner = np.arange(n).repeat(2)
    out = np.concatenate([owner, owner])
    out.flags.writeable = False
    return out


def boundary_of(center: np.ndarray, shape: np.ndarray) -> EllipseBoundary | SegmentBoundary:
    """The boundary parametrisation of ``E(center, shape)``.

    The symmetric 2x2 shape is diagonalised in closed form (the small
    eigenvalue from the compensated determinant, :func:`exact_det`); an
    eigenvalue ``<= rank_tolerance(lambda_max, 2)`` is a round-off zero.
    """
    (sxx, sxy), (_, syy) = shape.tolist()
    mid = 0.5 * (sxx + syy)
    rad = math.hypot(0.5 * (sxx - syy), sxy)
    wmax = max(mid + rad, 0.0)
    det = exact_det(sxx, sxy, syy) if wmax > 0.0 else 0.0
    wmin = det / wmax if wmax > 0.0 else 0.0
    if wmin <= rank_tolerance(wmax, 2):  # setmem's round-off zero
        wmin = det = 0.0
    theta0 = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    rot0 = complex(math.cos(theta0), math.sin(theta0))
    mu = complex(center[0], center[1])
    if wmin > 0.0 or wmax == 0.0:
        # full rank (smooth ellipse) or a point: one smooth arc
        k = (wmax / wmin) ** 0.25 if wmin > 0.0 else 1.0
        return EllipseBoundary(mu, (sxx, sxy, syy), (wmax, wmin), float(det), theta0, rot0, k)
    # rank 1: a segment mu +- s, s = sqrt(w_max) v
    v = np.array([rot0.real, rot0.imag])
    L = math.sqrt(wmax)
    junctions = np.array([0.0, math.pi, math.pi + 2 * L, 2 * math.pi + 2 * L])
    junctions.flags.writeable = False
    return SegmentBoundary(mu, center, v, complex(v[0], v[1]), L, 2.0 * math.pi + 4.0 * L, junctions)
