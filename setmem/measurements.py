"""Bounded-noise measurements ``y = C x + v``: the accepted forms, their validation, their constraints.

A measurement is a :class:`Measurement` or a ``(y, noise[, C])`` tuple; the
operations take one or a list of them, and the filter also takes the
filterpy form ``(y, noise, C)`` as separate arguments
(:func:`measurement_list`).  In the state space ``R^n`` a measurement is the
(possibly unbounded) strip ``{x | y - C x in noise}``, a
:class:`~setmem.constraints.Constraint`, plus an
:class:`~setmem.constraints.AffineEquality` when the noise set is flat
(:func:`measurement_constraints`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from ._tolerances import DATA_ROUNDING, EPS, rank_tolerance
from ._validation import FloatArray, as_matrix, as_vector, instance
from .constraints import AffineEquality, Constraint
from .ellipsoid import Ellipsoid

__all__ = [
    "Measurement",
    "MeasurementLike",
    "Measurements",
    "measurement_constraints",
    "measurement_list",
    "rounding_relaxed",
]


class Measurement(NamedTuple):
    """A bounded-noise measurement ``y = C x + v`` with ``v`` in ``noise``.

    Attributes
    ----------
    y : array_like, shape (m,)
    noise : Ellipsoid
        Noise set in ``R^m`` (usually centred at 0).
    C : array_like, shape (m, n), optional
        Output matrix; ``None`` means the identity (``m == n``).
    """

    y: ArrayLike
    noise: Ellipsoid
    C: ArrayLike | None = None


#: One measurement: a :class:`Measurement` or a ``(y, noise[, C])`` tuple.
MeasurementLike = Measurement | tuple[Any, ...]
#: What the operations accept: one measurement or a sequence of them.
Measurements = MeasurementLike | Sequence[MeasurementLike]


def _is_single(obj: object) -> bool:
    """A :class:`Measurement`, or a ``(y, noise[, C])`` tuple whose second entry is the noise set."""
    return isinstance(obj, Measurement) or (
        isinstance(obj, tuple) and len(obj) in (2, 3) and isinstance(obj[1], Ellipsoid)
    )


def measurement_list(y: Any, noise: Ellipsoid | None = None, C: ArrayLike | None = None) -> Measurements:
    """The filter's forms as the operations' ``measurements``.

    ``(y, noise[, C])`` as separate arguments is one :class:`Measurement`;
    without ``noise``, ``y`` must already be a measurement or a list of them
    (``C`` is then the default output matrix, see :func:`measurement_constraints`).
    """
    if noise is not None:
        return [Measurement(y, noise, C)]
    if _is_single(y):
        return [y]
    if _noise_misplaced(y):  # a (y, noise) tuple with a bad noise set is blamed for it
        _as_sequence(y)
    items = list(y) if isinstance(y, (list, tuple)) else [y]
    if not all(isinstance(m, (Measurement, tuple, list)) for m in items):
        raise TypeError(
            "a measurement vector y needs its noise set: pass (y, noise[, C]), a Measurement(y, noise, C), "
            "or a list of Measurement / (y, noise[, C]) tuples"
        )
    return items


def _validated(
    meas: Any, n: int, k: int, default_C: ArrayLike | None
) -> tuple[FloatArray, Ellipsoid, FloatArray]:
    """``(y, noise, C)`` of measurement ``k`` in the state space ``R^n``, validated."""
    if not isinstance(meas, Measurement):
        if not isinstance(meas, (tuple, list)) or len(meas) not in (2, 3):
            raise TypeError(f"measurement {k} must be a Measurement or a (y, noise[, C]) tuple")
        meas = Measurement(*meas)
    y = as_vector(meas.y, f"measurement {k}: y")
    noise = instance(meas.noise, Ellipsoid, f"measurement {k}: noise")
    m = y.shape[0]
    if noise.dim != m:
        raise ValueError(f"measurement {k}: y has length {m} but the noise set is {noise.dim}-D")
    C = default_C if meas.C is None else meas.C
    if C is None:
        if m != n:
            raise ValueError(f"measurement {k}: y has length {m} != state dimension {n}; pass C ({m} x {n})")
        return y, noise, _identity(n)
    return y, noise, as_matrix(C, m, n, f"measurement {k}: C")


_IDENTITIES: dict[int, FloatArray] = {}


def _identity(n: int) -> FloatArray:
    """``np.eye(n)``, one read-only copy per ``n`` (the output matrix of measurements without one)."""
    eye = _IDENTITIES.get(n)
    if eye is None:
        eye = np.eye(n)
        eye.flags.writeable = False
        _IDENTITIES[n] = eye
    return eye


def _noise_misplaced(obj: Any) -> bool:
    """A ``(y, noise[, C])`` tuple whose noise is not an Ellipsoid (rather than a list of measurements)."""
    if not (isinstance(obj, tuple) and len(obj) in (2, 3)) or isinstance(
        obj[1], (Ellipsoid, Measurement, tuple)
    ):
        return False
    try:
        return np.asarray(obj[0]).dtype.kind in "biuf"  # y is a vector of numbers
    except (ValueError, TypeError):  # ragged: a list of measurements
        return False


def _as_sequence(measurements: Any) -> Sequence[Any]:
    if _is_single(measurements):
        return [measurements]
    if _noise_misplaced(measurements):
        raise TypeError(
            f"measurement (y, noise[, C]): noise must be an Ellipsoid, got {type(measurements[1]).__name__}"
        )
    if not isinstance(measurements, (list, tuple)):
        raise TypeError(
            f"measurements must be a Measurement, a (y, noise[, C]) tuple or a list of them, "
            f"got {type(measurements).__name__}"
        )
    return measurements


def measurement_constraints(
    measurements: Measurements, n: int, default_C: ArrayLike | None = None
) -> list[Constraint | AffineEquality]:
    """The constraints in ``R^n`` of one measurement or a list of them.

    ``default_C`` is the output matrix of the measurements given without one.
    A flat noise set adds the exact :class:`~setmem.constraints.AffineEquality`.
    """
    parts: list[Constraint | AffineEquality] = []
    for k, meas in enumerate(_as_sequence(measurements)):
        y, noise, C = _validated(meas, n, k, default_C)
        eq = AffineEquality.of_measurement(y, noise, C)
        parts.append(Constraint.from_measurement(y, noise, C))
        if eq is not None:
            parts.append(eq)
    if not parts:
        raise ValueError("need at least one measurement")
    return parts


def _data_rounding(M: FloatArray, b: FloatArray, reach: float) -> FloatArray:
    """Per row, how far ``b = fl(M x + v)`` of a state ``|x| <= reach`` may be off ``M x + v``."""
    n = M.shape[1]
    return DATA_ROUNDING * (n + 1) * EPS * (np.linalg.norm(M, axis=1) * reach + np.abs(b))


def rounding_relaxed(
    parts: Sequence[Constraint | AffineEquality], reach: float
) -> list[Constraint | AffineEquality] | None:
    """The measurement constraints widened by the rounding of their data; ``None`` if there is none to widen.

    The data ``y = fl(C x + v)`` of a state ``|x|_2 <= reach`` are off the
    exact ``C x + v`` by ``delta`` (:data:`~setmem._tolerances.DATA_ROUNDING`),
    so the state satisfies the strip ``|R (r0 - C x)| <= 1`` only up to
    ``|R|_2 |delta|``, and the exact sensors ``M x = b`` (stacked) up to
    ``delta_b``: it lies within ``dist = (|delta_b| + slack) / sigma_min(M)``
    of their plane, where the strips are ``|H|_2 dist`` further off.  Each
    strip is relaxed by the sum (:meth:`Constraint.relaxed`, exact residuals
    kept); the equalities are kept, their consistency test allows the
    rounding already (:func:`setmem.affine.restrict_to_affine`).  A superset
    of the data's set: an outer bound of it is sound.
    """
    eqs = [p for p in parts if isinstance(p, AffineEquality)]
    dist = 0.0
    if eqs:
        M = np.vstack([p.M for p in eqs])
        db = np.concatenate([_data_rounding(p.M, p.b, reach) + p.slack for p in eqs])
        s = np.linalg.svd(M, compute_uv=False)
        s = s[s > rank_tolerance(float(s[0]), max(M.shape))]  # dependent sensors: the plane of the rest
        dist = float(np.linalg.norm(db)) / float(s[-1]) if s.size else math.inf
    out: list[Constraint | AffineEquality] = []
    for part in parts:
        if isinstance(part, Constraint) and part.measured is not None and part.H.shape[0]:
            R, C, r0 = part.measured
            e = float(np.linalg.norm(R, 2)) * float(np.linalg.norm(_data_rounding(C, r0, reach)))
            e += float(np.linalg.norm(part.H, 2)) * dist
            if not math.isfinite(e):
                return None
            part = part.relaxed(e)
        out.append(part)
    return out if any(a is not b for a, b in zip(out, parts)) else None
