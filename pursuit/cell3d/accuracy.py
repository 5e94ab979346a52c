"""The accuracy settings of the 3-D cell: defaults and their validation."""

from __future__ import annotations

import numbers

import numpy as np

__all__ = ["DEFAULT_LEVEL", "DEFAULT_TOL", "FAST_LEVEL", "FAST_TOL", "check_accuracy", "check_tol"]

#: Default icosphere subdivision level (10 * 4**level + 2 vertices): the
#: fixed mesh with ``tol=None``, the starting mesh of the refinement otherwise.
DEFAULT_LEVEL = 3
#: Default relative volume tolerance of the adaptive refinement (quadratic triangles).
DEFAULT_TOL = 1e-4
#: The fast setting ``tol="fast"``: refine from icosphere level ``FAST_LEVEL`` (unless a level
#: is given) to the estimated relative volume error ``FAST_TOL``.  On the held-out family of
#: ``benchmarks/bench_cell3d.py`` its true errors stay below 1e-4 (volume) and ~1e-3 (flux)
#: at about a quarter of the default's elements.
FAST_LEVEL = 2
FAST_TOL = 2e-4


def check_tol(tol: object, order: int) -> float | None:
    """The tolerance (``"default"``: :data:`DEFAULT_TOL` for quadratic triangles, else ``None``;
    ``"fast"``: :data:`FAST_TOL`, quadratic triangles only)."""
    if isinstance(tol, str) and tol == "default":
        return DEFAULT_TOL if order == 2 else None
    if isinstance(tol, str) and tol == "fast":
        if order != 2:
            raise ValueError('tol="fast" (adaptive refinement) needs order=2')
        return FAST_TOL
    if tol is None:
        return None
    if not isinstance(tol, numbers.Real) or isinstance(tol, bool):
        raise TypeError(
            f'tol must be a positive number, "default", "fast" or None (a fixed mesh), got {tol!r}'
        )
    if not 0.0 < float(tol) < 1.0:
        raise ValueError(f"tol must be in (0, 1), got {tol!r}")
    if order != 2:
        raise ValueError("tol (adaptive refinement) needs order=2; use tol=None with flat triangles")
    return float(tol)


def check_accuracy(
    level: object, order: object, exact_crossings: object, tol: object = None
) -> tuple[int, int, bool]:
    """The accuracy settings as ``(level, order, exact_crossings)``, or a ``ValueError``/``TypeError``.

    ``level=None`` is :data:`DEFAULT_LEVEL`, or :data:`FAST_LEVEL` with ``tol="fast"``.
    """
    if level is None:
        level = FAST_LEVEL if isinstance(tol, str) and tol == "fast" else DEFAULT_LEVEL
    if not isinstance(level, numbers.Integral) or isinstance(level, bool):
        raise TypeError(f"level must be an integer >= 0 (or None for {DEFAULT_LEVEL}), got {level!r}")
    if level < 0:
        raise ValueError(f"level must be >= 0, got {level}")
    if not isinstance(order, numbers.Integral) or isinstance(order, bool):
        raise TypeError(f"order must be the integer 1 (flat) or 2 (quadratic triangles), got {order!r}")
    if order not in (1, 2):
        raise ValueError(f"order must be 1 (flat) or 2 (quadratic triangles), got {order!r}")
    if not isinstance(exact_crossings, (bool, np.bool_)):
        raise TypeError(f"exact_crossings must be True or False, got {exact_crossings!r}")
    return int(level), int(order), bool(exact_crossings)
