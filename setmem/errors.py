"""Exceptions and warnings of :mod:`setmem`, and the helper that issues the warnings."""

from __future__ import annotations

import os
import sys
import warnings
from types import FrameType

__all__ = [
    "EmptyIntersectionError",
    "InconsistentMeasurementError",
    "SetMembershipError",
    "SolverFallbackWarning",
    "warn_at_caller",
]

_PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__)) + os.sep


class SetMembershipError(ValueError):
    """Base class of the domain errors raised by :mod:`setmem` (a :class:`ValueError`)."""


class EmptyIntersectionError(SetMembershipError):
    """The sets to intersect have no point in common (a certificate was found)."""


class InconsistentMeasurementError(EmptyIntersectionError):
    """A measurement is incompatible with the current estimate.

    Raised by a filter update when the prior and the measurement sets do not
    intersect: either the noise bound or the dynamics bound was violated.
    The filter state is left unchanged.
    """


class SolverFallbackWarning(RuntimeWarning):
    """A convex program was not certified optimal; a closed form was used."""


def warn_at_caller(message: str, category: type[Warning]) -> None:
    """``warnings.warn`` attributed to the first frame outside the :mod:`setmem` package.

    The public operations call each other at varying depths (a filter step,
    an intersection that falls back from its SDP, ...), so a fixed
    ``stacklevel`` points into setmem in some of them; this walks the stack
    instead, and the warning names the user's line whatever the route.
    """
    frame: FrameType | None = sys._getframe(1)
    level = 2  # stacklevel 2 is the frame that called this helper
    while frame is not None and frame.f_code.co_filename.startswith(_PACKAGE_DIR):
        frame = frame.f_back
        level += 1
    warnings.warn(message, category, stacklevel=level)
