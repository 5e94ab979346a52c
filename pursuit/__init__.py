"""Uncertainty-aware multi-agent pursuit: safe-reachable sets, area flux, policies, simulation."""

from .batch import BatchResult, run_batch
from .policy import (
    AreaMinimizingPolicy,
    FluxStep,
    InfeasibleStepError,
    PointVoronoiPolicy,
    PurePursuitPolicy,
)
from .reachable import SafeReachableSet, UnboundedCellError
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
