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

Biased noise (``bias``, :data:`NOISE_BIASES`; issue 9's failure mode of the
pure area policy) stays inside the true ball ``|w| <= r``, so every bound
above still holds, but is placed adversarially:

- ``"none"`` (default): the direction is uniform on the sphere;
- ``"lagging"``: ``w`` points from the evader toward the centre ``mu`` of
  the predicted estimate (the sensor's filter's, in
  :meth:`~Sensing.measure_pursuer` that pursuer's own).  ``mu`` is where the
  pursuers believe the evader was: the prediction is a ball at 0, so the
  predicted centre is the last estimate's centre, which trails a moving
  evader.  A sensor that lags reports positions behind the evader, toward
  that belief.  ``mu`` rather than the previous measurement: it needs no
  state, exists at the first step, and is what the policies act on;
- ``"toward_pursuers"``: ``w`` points from the evader toward the sensing
  pursuer (the nearest one in the shared mode, each pursuer's own
  otherwise): the evader looks closer than it is.  On the sphere (floor
  inactive) this is the placement for which the guaranteed bound is tight:
  ``|p - y| = (1 - f) D``, so ``f |p - y| / (1 - f) = r``.

The magnitude is drawn as the unbiased noise's is: ``|w| = r``
(``"boundary"``), ``r U^(1/d)`` (``"uniform"``: the radial law of a uniform
draw in the ball), or either with probability 1/2 (``"mixed"``); only the
direction is fixed, so ``draw="boundary"`` is the worst case.  Where the
direction is undefined (the evader exactly at ``mu`` or at the pursuer) the
draw is the unbiased one.  A biased draw takes from ``rng`` only the
magnitude's numbers (none for ``"boundary"``).

The bound handed to the filter (``bound``, :data:`NOISE_BOUNDS`):
``"guaranteed"`` (default) is the bound above, derived from ``y`` and the
prior, up to ``(1 + f) / (1 - f)`` times ``r``; ``"known"`` is the true
radius ``r`` itself (the paper's assumption that the noise bound is known;
the sensor computes it from the true distance).  Both get the same rounding
allowance :data:`BOUND_ALLOWANCE`.  The defaults ``bias="none"``,
``bound="guaranteed"`` are the model without these options, bit for bit (the
same draws from ``rng``, in the same order).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from setmem import Ellipsoid, Measurement

from ._vocabulary import NOISE_BIASES, NOISE_BOUNDS, NOISE_DRAWS, SENSING_MODES, check_choice

__all__ = ["NOISE_BIASES", "NOISE_BOUNDS", "NOISE_DRAWS", "SENSING_MODES", "Sensing"]

#: Relative and absolute allowance added to every noise bound, for the rounding of ``y = e + w``.
BOUND_ALLOWANCE = 1e-12


def _row_norms(D: np.ndarray) -> np.ndarray:
    """``np.linalg.norm(D, axis=1)`` of a real (m, d) array, bit for bit (same formula, less overhead)."""
    return np.sqrt(np.add.reduce(D * D, axis=1))


def _ball_noise(radius: float, d: int, draw: str, rng: np.random.Generator) -> np.ndarray:
    """A draw in (``"uniform"``) or on (``"boundary"``) the ball of ``radius``; ``"mixed"``: either."""
    g = rng.standard_normal(d)
    g /= np.linalg.norm(g)
    return radius * g * _magnitude(d, draw, rng)


def _magnitude(d: int, draw: str, rng: np.random.Generator) -> float:
    """``|w| / r``: 1 on the sphere, ``U^(1/d)`` (the radius of a uniform draw in the unit ball) inside."""
    on_sphere = draw == "boundary" or (draw == "mixed" and rng.random() < 0.5)
    return 1.0 if on_sphere else float(rng.random() ** (1.0 / d))


def _biased_noise(radius: float, direction: np.ndarray, draw: str, rng: np.random.Generator) -> np.ndarray:
    """A draw along ``direction`` (not normalised), its magnitude as :func:`_ball_noise`'s; unbiased if 0."""
    n = float(np.linalg.norm(direction))
    if not (n > 0 and np.isfinite(n)):
        return _ball_noise(radius, direction.shape[0], draw, rng)
    return radius * _magnitude(direction.shape[0], draw, rng) * (direction / n)


@dataclass(frozen=True)
class Sensing:
    """Distance-proportional bounded-noise sensing, with an optional noise floor, bias and bound model.

    Attributes
    ----------
    factor : float
        Noise radius per unit of pursuer-evader distance, ``0 <= factor < 1``.
    mode : {"shared", "independent"}
    draw : {"uniform", "boundary", "mixed"}
        The magnitude (and, without bias, the direction) of the noise.
    floor : float
        Smallest noise radius, ``>= 0`` and finite: ``r = max(floor, factor
        * distance)``.  0 (the default) is the paper's model, bit for bit.
    bias : {"none", "lagging", "toward_pursuers"}
        The direction of the noise (module doc); ``|w| <= r`` always.
    bound : {"guaranteed", "known"}
        The noise ball handed to the filter: derived from ``y`` (valid without
        knowing the truth) or the true radius ``r`` (module doc).
    """

    factor: float = 0.1
    mode: str = "shared"
    draw: str = "mixed"
    floor: float = 0.0
    bias: str = "none"
    bound: str = "guaranteed"

    def __post_init__(self) -> None:
        if isinstance(self.factor, bool) or not 0.0 <= self.factor < 1.0:
            raise ValueError(f"the noise factor must be in [0, 1), got {self.factor!r}")
        check_choice(self.mode, SENSING_MODES, "mode")
        check_choice(self.draw, NOISE_DRAWS, "draw")
        if isinstance(self.floor, bool) or not (0.0 <= self.floor < float("inf")):
            raise ValueError(f"the noise floor must be a finite number >= 0, got {self.floor!r}")
        check_choice(self.bias, NOISE_BIASES, "bias")
        check_choice(self.bound, NOISE_BOUNDS, "bound")

    def radius(self, distance: float) -> float:
        """The true noise radius ``max(floor, factor * distance)`` at pursuer-evader ``distance``."""
        r = self.factor * distance
        return max(self.floor, r) if self.floor > 0 else r

    def _bound(self, from_y: float, prior: _Prior, i: int | None, distance: float) -> float:
        """The filter's noise radius, plus the rounding allowance.

        Guaranteed (module doc): from ``from_y = |p - y|`` and the prior's
        ``|p - mu| + sqrt(lambda_max)`` (of pursuer ``i``; None: the smallest);
        known: :meth:`radius` of the true ``distance``.
        """
        if self.bound == "known":
            bound = self.radius(distance)
        else:
            y_side = from_y / (1.0 - self.factor)
            # min(y_side, prior) without the prediction's eigenvalues when a lower bound already loses
            bound = self.radius(y_side if y_side < prior.lower(i) else min(y_side, prior.value(i)))
        return bound * (1.0 + BOUND_ALLOWANCE) + BOUND_ALLOWANCE

    def _sample(
        self,
        evader: np.ndarray,
        distance: float,
        pursuer: np.ndarray,
        predicted: Ellipsoid,
        rng: np.random.Generator,
    ) -> np.ndarray:
        """``y = e + w``, ``w`` in the noise ball of radius :meth:`radius` (distance), placed by ``bias``."""
        r = self.radius(distance)
        if self.bias == "none":
            return evader + _ball_noise(r, evader.shape[0], self.draw, rng)
        target = np.asarray(predicted.center) if self.bias == "lagging" else pursuer
        return evader + _biased_noise(r, target - evader, self.draw, rng)

    def measure(
        self, evader: np.ndarray, pursuers: np.ndarray, predicted: Ellipsoid, rng: np.random.Generator
    ) -> list[Measurement]:
        """Draw the measurements and their noise sets (guaranteed or known bound).

        Parameters
        ----------
        evader : ndarray, shape (d,)
            True position (used only to draw the noise, and for the known bound).
        pursuers : ndarray, shape (N, d)
        predicted : setmem.Ellipsoid
            The filter's predicted estimate (the guaranteed bound; the lagging bias' ``mu``).
        rng : numpy.random.Generator

        Returns
        -------
        list of setmem.Measurement
            One (shared: sensed by the nearest pursuer) or ``N``
            (independent) measurements ``y = e + w``, ``|w| <= r``.
        """
        d = evader.shape[0]
        dist = _row_norms(pursuers - evader)
        prior = _Prior(_row_norms(pursuers - predicted.center), predicted)
        if self.mode == "shared":
            sensors = [(int(dist.argmin()), float(dist.min()))]
        else:
            sensors = list(enumerate(dist.tolist()))
        out = []
        for i, di in sensors:
            y = self._sample(evader, di, pursuers[i], predicted, rng)
            if self.mode == "shared":
                from_y, k = float(_row_norms(pursuers - y).min()), None
            else:
                from_y, k = float(np.linalg.norm(pursuers[i] - y)), i
            out.append(Measurement(y, Ellipsoid.ball(np.zeros(d), self._bound(from_y, prior, k, di))))
        return out

    def measure_pursuer(
        self, evader: np.ndarray, pursuer: np.ndarray, predicted: Ellipsoid, rng: np.random.Generator
    ) -> Measurement:
        """One pursuer's own measurement, its bound from its own predicted estimate (any mode).

        Parameters
        ----------
        evader : ndarray, shape (d,)
            True position (used only to draw the noise, and for the known bound).
        pursuer : ndarray, shape (d,)
            The sensing pursuer.
        predicted : setmem.Ellipsoid
            That pursuer's predicted estimate (it must contain the truth for
            the guaranteed bound to hold; its centre is the lagging bias' ``mu``).
        rng : numpy.random.Generator

        Returns
        -------
        setmem.Measurement
            ``y = e + w``, ``|w| <= r = max(floor, factor |p - e|)``, with the
            guaranteed or the known noise ball of the module doc.
        """
        distance = float(np.linalg.norm(pursuer - evader))
        y = self._sample(evader, distance, pursuer, predicted, rng)
        prior = _Prior(np.array([np.linalg.norm(pursuer - predicted.center)]), predicted)
        bound = self._bound(float(np.linalg.norm(pursuer - y)), prior, 0, distance)
        return Measurement(y, Ellipsoid.ball(np.zeros(evader.shape[0]), bound))


class _Prior:
    """The prior's bound ``|p_i - mu| + sqrt(lambda_max)`` of a prediction ``E(mu, Q)``, lazily.

    ``lambda_max`` needs an eigendecomposition; a bound compared with it often
    loses to a cheap lower bound: ``lambda_max >= tr(Q) / d``, and the
    computed ``lambda_max`` is within ``d eps lambda_max`` of the exact one
    (LAPACK's backward error), so :meth:`lower` (that bound less ``1e-9``
    relative, far above every rounding) never exceeds :meth:`value`.

    Parameters
    ----------
    norms : ndarray, shape (N,)
        ``|p_i - mu|``.
    predicted : setmem.Ellipsoid
    """

    __slots__ = ("_lower", "_predicted", "_value", "norms")

    def __init__(self, norms: np.ndarray, predicted: Ellipsoid) -> None:
        self.norms, self._predicted = norms, predicted
        self._value: np.ndarray | None = None
        self._lower: float | None = None

    def lower(self, i: int | None) -> float:
        """A lower bound on :meth:`value` from the trace (no eigendecomposition)."""
        if self._lower is None:
            diagonal = np.asarray(self._predicted.shape).diagonal().tolist()
            self._lower = math.sqrt(max(sum(diagonal) / len(diagonal), 0.0))
        near = float(self.norms.min() if i is None else self.norms[i])
        return (near + self._lower) * (1.0 - 1e-9)

    def value(self, i: int | None) -> float:
        """``|p_i - mu| + sqrt(lambda_max)`` (``i`` None: the smallest), as computed before, bit for bit."""
        if self._value is None:
            self._value = self.norms + float(np.sqrt(self._predicted.eig[0][-1]))
        return float(self._value.min() if i is None else self._value[i])
