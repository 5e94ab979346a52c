"""The frame a safe-reachable set is computed in: exact power-of-two rescaling of extreme configurations.

``x = shift + 2^exponent x'``; the identity for every configuration of
ordinary size (:class:`pursuit.SafeReachableSet` computes those as given).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from setmem import Ellipsoid

from .arena import Arena

__all__ = ["SCALE_EXPONENT", "Frame"]

#: Configurations whose size or centre lies outside ``[2^-SCALE_EXPONENT, 2^SCALE_EXPONENT]``
#: are computed in a shifted frame scaled by a power of two (exact), so that no
#: square over- or underflows; all others are computed as given.
SCALE_EXPONENT = 64


@dataclass(frozen=True)
class Frame:
    """``x = shift + 2^exponent * x'``: the cell is computed in the primed coordinates.

    The identity (``shift`` None, ``exponent`` 0) for every configuration of
    ordinary size, so those are computed exactly as given.
    """

    shift: np.ndarray | None = None
    exponent: int = 0

    @classmethod
    def of(cls, estimate: Ellipsoid, P: np.ndarray, far: float | None = None) -> Frame:
        """The frame of ``estimate`` and pursuers ``P``; ``far`` is ``max |P - mu|`` if already known."""
        mu = estimate.center
        if far is None:
            far = float(np.abs(P - mu).max(initial=0.0))
        # plain floats (the same correctly rounded sqrt and exact abs/max as numpy's): microseconds
        spread = max(far, math.sqrt(max(float(estimate.eig[0][-1]), 0.0)))
        centre = max(abs(x) for x in mu.tolist())
        if _LO <= spread <= _HI and centre <= _HI:
            return IDENTITY if cls is Frame else cls()
        exponent = int(np.frexp(spread)[1]) if spread > 0 else 0
        return cls(np.array(mu), exponent)

    @property
    def identity(self) -> bool:
        return self.shift is None

    def estimate(self, E: Ellipsoid) -> Ellipsoid:
        if self.shift is None:
            return E
        return Ellipsoid(np.zeros(E.dim), np.ldexp(np.asarray(E.shape), -2 * self.exponent))

    def points_in(self, X: np.ndarray) -> np.ndarray:
        return X if self.shift is None else np.ldexp(X - self.shift, -self.exponent)

    def points_out(self, X: np.ndarray) -> np.ndarray:
        return X if self.shift is None else self.shift + np.ldexp(X, self.exponent)

    def walls(self, arena: Arena) -> tuple[np.ndarray, np.ndarray]:
        """The arena's walls ``(G, h')`` in the primed frame: ``G x' <= (h - G shift) 2^-exponent``."""
        G, h = arena.normals, arena.offsets
        if self.shift is None:
            return G, h
        return G, np.ldexp(h - G @ self.shift, -self.exponent)

    def scaled(self, x: Any, power: int) -> Any:
        """``x * 2^(exponent * power)``: a measure (power d) or a flux (power d - 1).

        Raises ``OverflowError`` when a nonzero value leaves the range of
        normal floats (a volume of 1e450 is not a number we can return).
        """
        if self.shift is None:
            return x
        with np.errstate(over="ignore", under="ignore"):
            y = np.ldexp(x, self.exponent * power)
        lost = (np.abs(y) > np.finfo(float).max) | ((np.abs(y) < np.finfo(float).tiny) & (np.asarray(x) != 0))
        if np.any(lost):
            raise OverflowError(
                f"a measure or flux of this configuration (size 2^{self.exponent}) is outside the range of "
                "floating-point numbers; rescale the coordinates"
            )
        return y


#: The frame of every configuration of ordinary size (frozen: one instance serves all).
IDENTITY = Frame()
_LO, _HI = 2.0**-SCALE_EXPONENT, 2.0**SCALE_EXPONENT
