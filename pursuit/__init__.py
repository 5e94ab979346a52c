"""Uncertainty-aware multi-agent pursuit: safe-reachable sets, area flux, policies, simulation."""

from .batch import BatchResult, run_batch
from .policy import (
    AreaMinimizingPolicy,
    FluxStep,
    PointVoronoiPolicy,
    PurePursuitPolicy,
)
from .errors import (
    InfeasibleStepError,
    InvalidConfigurationError,
    PursuitError,
    PursuitWarning,
    QuadratureWarning,
    SolverAccuracyWarning,
    UnboundedCellError,
)
from .reachable import SafeReachableSet
from .scenarios import Scenario, ScenarioSpec, random_scenario, random_scenarios
from .sensing import Sensing
from .simulation import EpisodeResult, PursuitConfig, simulate

__all__ = [
    "AreaMinimizingPolicy",
    "BatchResult",
    "EpisodeResult",
    "FluxStep",
    "InfeasibleStepError",
    "PointVoronoiPolicy",
    "PurePursuitPolicy",
    "PursuitConfig",
    "SafeReachableSet",
    "Scenario",
    "ScenarioSpec",
    "Sensing",
    "UnboundedCellError",
    "random_scenario",
    "random_scenarios",
    "run_batch",
    "simulate",
]
