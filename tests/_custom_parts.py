"""User-defined parts of the loop, importable so that process-pool and Dask workers can unpickle them.

None of them inherits from pursuit's classes: they implement the protocols
of :mod:`pursuit.protocols` structurally.
"""

from __future__ import annotations

import numpy as np

from setmem import predict, update


class DriftEvader:
    """Flees from the pursuers' centroid with a random wobble (uses the episode's generator)."""

    name = "drift"

    def __init__(self, speed: float = 0.8) -> None:
        self.speed = speed

    def __call__(self, position, pursuers, rng):
        away = position - pursuers.mean(axis=0)
        v = away / np.linalg.norm(away) + 0.5 * rng.standard_normal(position.shape[0])
        return self.speed * v / np.linalg.norm(v)


class CentroidPolicy:
    """A plain policy (no ``decide``): every pursuer heads at the estimate's centre, slowed near it."""

    def __init__(self, speed: float = 1.0) -> None:
        self.speed = speed

    def __call__(self, estimate, pursuers):
        D = estimate.center - pursuers
        dist = np.linalg.norm(D, axis=1, keepdims=True)
        return self.speed * D / np.maximum(dist, 1.0)


class TraceFilter:
    """A filter of one's own: the closed-form trace-optimal steps of setmem's pure functions."""

    def __init__(self, prior) -> None:
        self.estimate = prior
        self.steps = 0

    def predict(self, disturbance) -> None:
        self.estimate = predict(self.estimate, disturbance, method="trace")

    def update(self, measurements) -> None:
        self.estimate = update(self.estimate, measurements, method="trace")
        self.steps += 1


class NotAPolicy:
    """Has no ``__call__``: must be rejected with a clear error."""

    name = "not_a_policy"
