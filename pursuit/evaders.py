"""Evader strategies: ``evader(position, pursuers, rng) -> velocity`` with ``|v| <= speed``.

Each strategy is an :class:`pursuit.protocols.Evader` with a ``speed`` and a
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

In a bounded arena (``arena=``, :class:`pursuit.arena.Arena`) ``area_max``
ascends the area of its own cell within the arena (always bounded); every
evader's velocity is then confined to the walls by the loop
(:func:`pursuit.confine.confine_velocities`: the closest velocity that stays
inside), which is how ``largest_gap`` and the others know the walls.

An evader may also use the pursuers' estimate: one with the attribute
``uses_estimate = True`` is called ``evader(position, pursuers, rng,
estimate=E)`` with the pursuers' current estimate ``E``
(:class:`pursuit.simulation.EpisodeStepper`).  Two built-in ones exploit the
pursuers' uncertainty (:mod:`pursuit.evaders_informed`): ``gap_of_mean``
flees toward the farthest corner of the Voronoi cell the pursuers compute
from ``mu``, ``far_edge`` to the point of ``E`` farthest from the nearest
pursuer.
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any, cast

import numpy as np

from setmem import Ellipsoid

from ._vocabulary import check_speed
from .arena_cells import proves_unbounded, reachable_set
from .evaders_informed import FarEdgeEvader, GapOfMeanEvader
from .protocols import Evader

__all__ = [
    "EVADERS",
    "AreaMaximizingEvader",
    "LargestGapEvader",
    "RandomWalkEvader",
    "StationaryEvader",
    "StraightLineEvader",
    "as_evader",
    "fibonacci_sphere",
    "largest_gap_direction",
    "make_evader",
]

#: Points of the Fibonacci sphere searched by the 3-D largest gap.
SPHERE_POINTS = 4000
#: The 3-D refinement perturbs the best sphere point by ``step * offsets`` for these steps ...
REFINEMENT_STEPS = (0.02, 0.005, 0.001)
#: ... with the same 64 fixed offsets at every step, drawn once from
#: ``numpy.random.default_rng(REFINEMENT_SEED).standard_normal((64, 3))``: a fixed,
#: deterministic pattern (it never touches an episode's generator).
REFINEMENT_SEED = 0
REFINEMENT_OFFSETS = 64


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else np.zeros_like(v)


@functools.lru_cache(maxsize=4)
def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniform unit vectors (Fibonacci lattice), read-only (n, 3), computed once per ``n``."""
    k = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * k / n)
    theta = np.pi * (1.0 + 5.0**0.5) * k
    out = np.column_stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)])
    out.flags.writeable = False
    return out


@functools.lru_cache(maxsize=1)
def _refinement_offsets() -> np.ndarray:
    """The fixed refinement pattern (see :data:`REFINEMENT_SEED`), read-only (64, 3)."""
    out = np.random.default_rng(REFINEMENT_SEED).standard_normal((REFINEMENT_OFFSETS, 3))
    out.flags.writeable = False
    return out


def largest_gap_direction(evader: np.ndarray, pursuers: np.ndarray) -> np.ndarray:
    """Unit direction of the widest angular gap between the pursuers, seen from ``evader``.

    2-D: the bisector of the largest gap between consecutive pursuer
    bearings.  3-D: ``argmax_u min_i angle(u, p_i - e)`` over a
    :data:`SPHERE_POINTS`-point Fibonacci sphere, then refined locally
    around the best point with a fixed pattern of perturbations (no
    randomness: the result depends on the positions only).
    """
    D = pursuers - evader
    D = D / np.linalg.norm(D, axis=1, keepdims=True)
    if evader.shape[0] == 2:
        ang = np.sort(np.arctan2(D[:, 1], D[:, 0]))
        gaps = np.diff(np.concatenate([ang, ang[:1] + 2 * np.pi]))
        k = int(np.argmax(gaps))
        mid = ang[k] + 0.5 * gaps[k]
        return np.array([np.cos(mid), np.sin(mid)])
    sphere = fibonacci_sphere(SPHERE_POINTS)
    score = np.max(sphere @ D.T, axis=1)  # cos of the angle to the nearest pursuer
    u = sphere[int(np.argmin(score))]
    for step in REFINEMENT_STEPS:  # local refinement on the sphere
        cand = u + step * _refinement_offsets()
        cand = np.vstack([u, cand / np.linalg.norm(cand, axis=1, keepdims=True)])
        u = cand[int(np.argmin(np.max(cand @ D.T, axis=1)))]
    return u


class _Evader:
    """A speed bound and a name; subclasses implement ``__call__(position, pursuers, rng)``."""

    name = "evader"

    def __init__(self, speed: float = 1.0, *, arena: Any = None) -> None:
        self.speed = check_speed(speed, allow_zero=True)
        self.arena = arena  # the loop confines the velocity; area_max's cell is clipped to it

    def __call__(
        self, position: np.ndarray, pursuers: np.ndarray, rng: np.random.Generator
    ) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def __repr__(self) -> str:
        walls = "" if self.arena is None else f", arena={self.arena!r}"
        return f"{type(self).__name__}(speed={self.speed}{walls})"


class AreaMaximizingEvader(_Evader):
    """Ascend the area of the exact Voronoi cell of the true position (within the arena, if any)."""

    name = "area_max"

    def __call__(self, position: np.ndarray, pursuers: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if self.arena is None and proves_unbounded(None, pursuers, point=position):  # no cell to build
            return self.speed * largest_gap_direction(position, pursuers)
        S = reachable_set(Ellipsoid.point(position), pursuers, self.arena)
        if not S.bounded:
            return self.speed * largest_gap_direction(position, pursuers)
        return self.speed * _unit(S.flux_center())


class LargestGapEvader(_Evader):
    """Head along the bisector of the widest gap between the pursuers."""

    name = "largest_gap"

    def __call__(self, position: np.ndarray, pursuers: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.speed * largest_gap_direction(position, pursuers)


class RandomWalkEvader(_Evader):
    """Uniform random heading, full speed (one draw of ``d`` normals from ``rng`` per step)."""

    name = "random_walk"

    def __call__(self, position: np.ndarray, pursuers: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        g = np.asarray(rng.standard_normal(position.shape[0]))
        return self.speed * _unit(g)


class StationaryEvader(_Evader):
    """Does not move."""

    name = "stationary"

    def __call__(self, position: np.ndarray, pursuers: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.zeros_like(position)


class StraightLineEvader(_Evader):
    """Full speed along the heading away from the pursuers' centroid at the first step.

    The heading is kept in ``heading`` after the first call: use one
    instance per episode (:func:`pursuit.simulate` works on a copy).
    """

    name = "straight_line"

    def __init__(self, speed: float = 1.0, *, arena: Any = None) -> None:
        super().__init__(speed, arena=arena)
        self.heading: np.ndarray | None = None

    def __call__(self, position: np.ndarray, pursuers: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if self.heading is None:
            away = _unit(position - pursuers.mean(axis=0))
            self.heading = away if np.any(away) else _unit(np.asarray(rng.standard_normal(position.shape[0])))
        return self.speed * self.heading


#: The built-in strategies by name (read-only); plug in others as objects.
EVADERS: Mapping[str, type[_Evader] | type[GapOfMeanEvader | FarEdgeEvader]] = MappingProxyType(
    {
        cls.name: cls
        for cls in (
            AreaMaximizingEvader,
            LargestGapEvader,
            RandomWalkEvader,
            StationaryEvader,
            StraightLineEvader,
            GapOfMeanEvader,
            FarEdgeEvader,
        )
    }
)


def make_evader(name: str, speed: float = 1.0, *, arena: Any = None) -> Evader:
    """A fresh evader strategy by name (one per episode: some keep state), knowing ``arena`` if given.

    A registered class without an ``arena`` parameter is made without it
    (the loop still confines its velocity to the walls).
    """
    try:
        cls = EVADERS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown evader strategy {name!r}; choose from {sorted(EVADERS)}") from None
    if arena is None or "arena" not in inspect.signature(cls).parameters:
        return cls(speed)
    return cast(Any, cls)(speed, arena=arena)


def as_evader(strategy: str | Any, speed: float = 1.0, *, arena: Any = None) -> Evader:
    """An evader from a strategy name (:func:`make_evader`, in ``arena``) or an evader object (as it is)."""
    if isinstance(strategy, str):
        return make_evader(strategy, speed, arena=arena)
    if not callable(strategy):
        raise TypeError(
            f"an evader must be a strategy name or a callable evader(position, pursuers, rng) -> velocity, "
            f"got {type(strategy).__name__} {strategy!r}"
        )
    return cast(Evader, strategy)
