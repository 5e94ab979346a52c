"""Uncertainty-aware multi-agent pursuit: safe-reachable sets, area flux, policies."""

from .policy import (
    AreaMinimizingPolicy,
    FluxStep,
    InfeasibleStepError,
    PointVoronoiPolicy,
    PurePursuitPolicy,
)
from .reachable import SafeReachableSet, UnboundedCellError

__all__ = [
    "AreaMinimizingPolicy",
    "FluxStep",
    "InfeasibleStepError",
    "PointVoronoiPolicy",
    "PurePursuitPolicy",
    "SafeReachableSet",
    "UnboundedCellError",
]
