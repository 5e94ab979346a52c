"""Measurement model: noise that shrinks as the pursuers close in (paper Section 5).

The sensor reports ``y = e + w`` with ``w`` in a ball of radius
``r = factor * |p - e|`` around 0 (``p`` the sensing pursuer; in the shared
mode the *closest* pursuer, ``r = factor * min_i |p_i - e|``).  The noise is
drawn uniformly in the ball, on its sphere (the worst case for a
set-membership filter), or each with probability 1/2.

The filter needs a noise bound that holds for the *truth*, which it does not
know.  From ``|p - e| <= |p - y| + |w| <= |p - y| + factor |p - e|`` the
measurement itself gives ``r <= factor |p - y| / (1 - factor)`` (``factor <
1``), and ``e`` in the predicted estimate gives ``r <= factor (|p - mu| +
sqrt(lambda_max))``; the smaller of the two is used.  Both are guaranteed, so
the filter never loses the truth.

Two modes (:class:`Sensing`, a :class:`pursuit.protocols.SensingModel`; any
object with the same ``measure`` method can replace it):

- ``"shared"``: one measurement shared by all pursuers (the paper);
- ``"independent"``: one measurement per pursuer, each with noise
  proportional to its own distance, fused in one update.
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
    """Distance-proportional bounded-noise sensing.

    Attributes
    ----------
    factor : float
        Noise radius per unit of pursuer-evader distance, ``0 <= factor < 1``.
    mode : {"shared", "independent"}
    draw : {"uniform", "boundary", "mixed"}
    """

    factor: float = 0.1
    mode: str = "shared"
    draw: str = "mixed"

    def __post_init__(self) -> None:
        if not 0.0 <= self.factor < 1.0:
            raise ValueError(f"the noise factor must be in [0, 1), got {self.factor}")
        check_choice(self.mode, SENSING_MODES, "mode")
        check_choice(self.draw, NOISE_DRAWS, "draw")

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
            y = evader + _ball_noise(self.factor * di, d, self.draw, rng)
            if self.mode == "shared":
                from_y = np.min(np.linalg.norm(pursuers - y, axis=1))
                from_prior = float(np.min(reach))
            else:
                from_y = float(np.linalg.norm(pursuers[i] - y))
                from_prior = float(reach[i])
            bound = self.factor * min(from_y / (1.0 - self.factor), from_prior)
            bound = bound * (1.0 + BOUND_ALLOWANCE) + BOUND_ALLOWANCE
            out.append(Measurement(y, Ellipsoid.ball(np.zeros(d), bound)))
        return out
