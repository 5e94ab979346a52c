"""Guaranteed (set-membership) estimation with ellipsoids."""

from .ellipsoid import Ellipsoid, rank_tolerance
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
from .projection import secular_multiplier  # noqa: E402

__all__ += ["SetMembershipFilter", "rank_tolerance", "secular_multiplier"]
