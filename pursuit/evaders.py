"""Evader strategies: each maps the true state to a velocity with ``|v| <= speed``.

A strategy is an object with ``velocity(evader, pursuers, rng) -> (d,)`` and a
``name``; :func:`make_evader` builds one by name.  The evader has *perfect*
information (it knows every position exactly); the pursuers never see its
strategy.

- ``area_max``: gradient ascent on the area of its own exact Voronoi cell,
  ``v = speed * g/|g|``, ``g = dA_e/de`` (the paper's worst case; computed as
  the centre flux of the cell of a point estimate, Lemma 1);
- ``largest_gap``: along the bisector of the widest angular gap between the
  pursuers as seen from the evader (3-D: the direction farthest in angle from
  every pursuer, over a fine Fibonacci sphere);
- ``random_walk``: a uniformly random heading at full speed, every step;
- ``stationary``: does not move;
- ``straight_line``: full speed along one heading, drawn at the first step
  away from the pursuers' centroid (the naive escape).

When the evader's own cell is unbounded (it is not surrounded), ``area_max``
runs through the largest gap instead: its area is infinite already.
"""

from __future__ import annotations

import numpy as np

from setmem import Ellipsoid

from .reachable import SafeReachableSet

__all__ = ["EVADERS", "largest_gap_direction", "make_evader"]


def _unit(v):
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else np.zeros_like(v)


def _fibonacci_sphere(n):
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = np.pi * (1.0 + 5.0**0.5) * k
    return np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])


_SPHERE = _fibonacci_sphere(4000)


def largest_gap_direction(evader, pursuers):
    """Unit direction of the widest angular gap between the pursuers, seen from ``evader``.

    2-D: the bisector of the largest gap between consecutive pursuer
    bearings.  3-D: ``argmax_u min_i angle(u, p_i - e)`` over a 4000-point
    Fibonacci sphere, then refined locally.
    """
    D = pursuers - evader
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    if evader.shape[0] == 2:
        ang = np.sort(np.arctan2(D[:, 1], D[:, 0]))
        gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
        k = int(np.argmax(gaps))
        mid = ang[k] + 0.5 * gaps[k]
        return np.array([np.cos(mid), np.sin(mid)])
    score = np.max(_SPHERE @ D.T, axis=1)  # cos of the angle to the nearest pursuer
    u = _SPHERE[int(np.argmin(score))]
    for step in (0.02, 0.005, 0.001):  # local refinement on the sphere
        cand = u + step * np.random.default_rng(0).standard_normal((64, 3))
        cand = np.vstack([u, cand / np.linalg.norm(cand, axis=1, keepdims=True)])
        u = cand[int(np.argmin(np.max(cand @ D.T, axis=1)))]
    return u


class _Evader:
    name = "evader"

    def __init__(self, speed=1.0):
        if not speed >= 0:
            raise ValueError(f"speed must be >= 0, got {speed}")
        self.speed = float(speed)

    def velocity(self, evader, pursuers, rng):  # pragma: no cover - interface
        raise NotImplementedError

    def __repr__(self):
        return f"{type(self).__name__}(speed={self.speed})"


class AreaMaximizingEvader(_Evader):
    """Ascend the area of the exact Voronoi cell of the true position."""

    name = "area_max"

    def velocity(self, evader, pursuers, rng):
        S = SafeReachableSet(Ellipsoid.point(evader), pursuers)
        if not S.bounded:
            return self.speed * largest_gap_direction(evader, pursuers)
        return self.speed * _unit(S.flux_center())


class LargestGapEvader(_Evader):
    """Head along the bisector of the widest gap between the pursuers."""

    name = "largest_gap"

    def velocity(self, evader, pursuers, rng):
        return self.speed * largest_gap_direction(evader, pursuers)


class RandomWalkEvader(_Evader):
    """Uniform random heading, full speed."""

    name = "random_walk"

    def velocity(self, evader, pursuers, rng):
        g = rng.standard_normal(evader.shape[0])
        return self.speed * _unit(g)


class StationaryEvader(_Evader):
    """Does not move."""

    name = "stationary"

    def velocity(self, evader, pursuers, rng):
        return np.zeros_like(evader)


class StraightLineEvader(_Evader):
    """Full speed along the heading away from the pursuers' centroid at the first step."""

    name = "straight_line"

    def __init__(self, speed=1.0):
        super().__init__(speed)
        self.heading = None

    def velocity(self, evader, pursuers, rng):
        if self.heading is None:
            away = _unit(evader - pursuers.mean(axis=0))
            self.heading = away if np.any(away) else _unit(rng.standard_normal(evader.shape[0]))
        return self.speed * self.heading


EVADERS = {
    cls.name: cls
    for cls in (
        AreaMaximizingEvader,
        LargestGapEvader,
        RandomWalkEvader,
        StationaryEvader,
        StraightLineEvader,
    )
}


def make_evader(name, speed=1.0):
    """A fresh evader strategy by name (one per episode: some keep state)."""
    try:
        return EVADERS[name](speed)
    except KeyError:
        raise ValueError(f"unknown evader strategy {name!r}; choose from {sorted(EVADERS)}") from None
