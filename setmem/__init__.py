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

from .outer import (
    METHODS,
    Measurement,
    intersection,
    minkowski_sum,
    predict,
    predict_update,
    update,
)

__all__ += ["METHODS", "Measurement", "intersection", "minkowski_sum", "predict", "predict_update", "update"]

from .filter import SetMembershipFilter  # noqa: E402

__all__ += ["SetMembershipFilter"]
