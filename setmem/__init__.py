"""Guaranteed (set-membership) estimation with ellipsoids."""

from .ellipsoid import Ellipsoid
from .errors import (
    EmptyIntersectionError,
    InconsistentMeasurementError,
    SetMembershipError,
    SolverFallbackWarning,
)

__all__ = [
    "Ellipsoid",
    "EmptyIntersectionError",
    "InconsistentMeasurementError",
    "SetMembershipError",
    "SolverFallbackWarning",
]
