"""Measurement model: noise that shrinks as the pursuers close in (paper Section 5).

The sensor reports ``y = e + w`` with ``w`` in a ball of radius
``r = max(floor, factor * |p - e|)`` around 0 (``p`` the sensing pursuer; in
the shared mode the *closest* pursuer, ``|p - e| = min_i |p_i - e|``;
``floor = 0`` is the paper's model).  The noise is drawn uniformly in the
ball, on its sphere (the worst case for a set-membership filter), or each
with probability 1/2.

The filter needs a noise bound that holds for the *truth*, which it does not
know.  Write ``D = |p - e|``.  If ``r = factor D`` (the floor inactive), then
``D <= |p - y| + |w| <= |p - y| + factor D``, so the measurement gives
``r <= factor |p - y| / (1 - factor)`` (``factor < 1``); if the floor is
active, ``r = floor``.  Hence ``r <= max(floor, factor |p - y| / (1 -
factor))``.  In the shared mode the same holds with ``min_k |p_k - y|``
(``D <= |p_k - e| <= |p_k - y| + r`` for every ``k``).  The truth in the
predicted estimate ``E(mu, Sigma)`` gives ``D <= |p - mu| +
sqrt(lambda_max)``, so ``r <= max(floor, factor (|p - mu| +
sqrt(lambda_max)))``.  Both bounds hold, so does the smaller,
``max(floor, factor min(|p - y| / (1 - factor), |p - mu| + sqrt(lambda_max)))``,
and the filter never loses the truth.

Two modes (:class:`Sensing`, a :class:`pursuit.protocols.SensingModel`; any
object with the same ``measure`` method can replace it):

- ``"shared"``: one measurement shared by all pursuers (the paper);
- ``"independent"``: one measurement per pursuer, each with noise
  proportional to its own distance, fused in one update.

:meth:`Sensing.measure_pursuer` is one pursuer's own sensor with the bound
from its own predicted estimate (the per-pursuer filters of
:mod:`pursuit.estimates`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from setmem import Ellipsoid, Measurement

from ._vocabulary import NOISE_DRAWS, SENSING_MODES, check_choice

__all__ = ["NOISE_DRAWS", "SENSING_MODES", "Sensing"]

#: Relative and absolute allowance added to every noise bound, for the rounding of ``y = e + w``.
BOUND_ALLOWANCE = 1e-12


def _ball_noise(radius: float, d: int, draw: str, rng: np.random.Generator) -> np.ndarray:
    """A draw in (``"uniform"``) or on (``"boundary"``) the ball of ``radius``; ``"mixed"``: either."""
    g = rng.standard_normal(d)
    g /= np.linalg.norm(g)
    on_sphere = draw == "boundary" or (draw == "mixed" and rng.random() < 0.5)
    return radius * g * (1.0 if on_sphere else rng.random() ** (1.0 / d))


@dataclass(frozen=True)
class Sensing:
    """Distance-proportional bounded-noise sensing, with an optional noise floor.

    Attributes
    ----------
    factor : float
        Noise radius per unit of pursuer-evader distance, ``0 <= factor < 1``.
    mode : {"shared", "independent"}
    draw : {"uniform", "boundary", "mixed"}
    floor : float
        Smallest noise radius, ``>= 0`` and finite: ``r = max(floor, factor
        * distance)``.  0 (the default) is the paper's model, bit for bit.
    """

    factor: float = 0.1
    mode: str = "shared"
    draw: str = "mixed"
    floor: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.factor < 1.0:
            raise ValueError(f"the noise factor must be in [0, 1), got {self.factor}")
        check_choice(self.mode, SENSING_MODES, "mode")
        check_choice(self.draw, NOISE_DRAWS, "draw")
        if isinstance(self.floor, bool) or not (0.0 <= self.floor < float("inf")):
            raise ValueError(f"the noise floor must be a finite number >= 0, got {self.floor!r}")

    def radius(self, distance: float) -> float:
        """The true noise radius ``max(floor, factor * distance)`` at pursuer-evader ``distance``."""
        r = self.factor * distance
        return max(self.floor, r) if self.floor > 0 else r

    def _bound(self, from_y: float, from_prior: float) -> float:
        """The guaranteed noise radius (module doc) from ``|p - y|`` and ``|p - mu| + sqrt(lambda_max)``."""
        bound = self.radius(min(from_y / (1.0 - self.factor), from_prior))
        return bound * (1.0 + BOUND_ALLOWANCE) + BOUND_ALLOWANCE

    def _sample(self, evader: np.ndarray, distance: float, rng: np.random.Generator) -> np.ndarray:
        """``y = e + w``, ``w`` drawn in the noise ball of radius :meth:`radius` (distance)."""
        return evader + _ball_noise(self.radius(distance), evader.shape[0], self.draw, rng)

    def measure(
        self, evader: np.ndarray, pursuers: np.ndarray, predicted: Ellipsoid, rng: np.random.Generator
    ) -> list[Measurement]:
        """Draw the measurements and their guaranteed noise sets.

        Parameters
        ----------
        evader : ndarray, shape (d,)
            True position (used only to draw the noise).
        pursuers : ndarray, shape (N, d)
        predicted : setmem.Ellipsoid
            The filter's predicted estimate (used for the noise bound).
        rng : numpy.random.Generator

        Returns
        -------
        list of setmem.Measurement
            One (shared) or ``N`` (independent) measurements ``y = e + w``.
        """
        d = evader.shape[0]
        dist = np.linalg.norm(pursuers - evader, axis=1)
        reach = np.linalg.norm(pursuers - predicted.center, axis=1) + float(np.sqrt(predicted.eig[0][-1]))
        if self.mode == "shared":
            sensors = [(int(np.argmin(dist)), float(dist.min()))]
        else:
            sensors = list(enumerate(dist.tolist()))
        out = []
        for i, di in sensors:
            y = self._sample(evader, di, rng)
            if self.mode == "shared":
                from_y = np.min(np.linalg.norm(pursuers - y, axis=1))
                from_prior = float(np.min(reach))
            else:
                from_y = float(np.linalg.norm(pursuers[i] - y))
                from_prior = float(reach[i])
            out.append(Measurement(y, Ellipsoid.ball(np.zeros(d), self._bound(from_y, from_prior))))
        return out

    def measure_pursuer(
        self, evader: np.ndarray, pursuer: np.ndarray, predicted: Ellipsoid, rng: np.random.Generator
    ) -> Measurement:
        """One pursuer's own measurement, its bound from its own predicted estimate (any mode).

        Parameters
        ----------
        evader : ndarray, shape (d,)
            True position (used only to draw the noise).
        pursuer : ndarray, shape (d,)
            The sensing pursuer.
        predicted : setmem.Ellipsoid
            That pursuer's predicted estimate (it must contain the truth for
            the bound to hold).
        rng : numpy.random.Generator

        Returns
        -------
        setmem.Measurement
            ``y = e + w``, ``|w| <= max(floor, factor |p - e|)``, with the
            guaranteed noise ball of the module doc.
        """
        y = self._sample(evader, float(np.linalg.norm(pursuer - evader)), rng)
        reach = float(np.linalg.norm(pursuer - predicted.center)) + float(np.sqrt(predicted.eig[0][-1]))
        bound = self._bound(float(np.linalg.norm(pursuer - y)), reach)
        return Measurement(y, Ellipsoid.ball(np.zeros(evader.shape[0]), bound))
