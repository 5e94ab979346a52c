"""Uncertainty-aware multi-agent pursuit: safe-reachable sets, area flux, policies, simulation."""

import importlib.metadata as _metadata

try:  # one source of truth: the installed distribution's metadata (pyproject.toml)
    __version__: str = _metadata.version("setmem-pursuit")
except _metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"


from .batch import run_batch
from .errors import (
    InfeasibleStepError,
    InvalidConfigurationError,
    PursuitError,
    PursuitWarning,
    QuadratureWarning,
    SolverAccuracyWarning,
    UnboundedCellError,
)
from .evaders import EVADERS, make_evader
from .filters import FusedFilter
from .flux_step import FluxStep
from .policies import AreaMinimizingPolicy, PointVoronoiPolicy, PurePursuitPolicy, make_policy
from .protocols import DecidingPolicy, Decision, Evader, Filter, FilterFactory, Policy, SensingModel
from .reachable import SafeReachableSet
from .results import BatchResult, EpisodeResult
from .scenarios import Scenario, ScenarioSpec, random_scenario, random_scenarios
from .sensing import Sensing
from .simulation import EpisodeStepper, PursuitConfig, simulate

__all__ = [
    "EVADERS",
    "AreaMinimizingPolicy",
    "BatchResult",
    "DecidingPolicy",
    "Decision",
    "EpisodeResult",
    "EpisodeStepper",
    "Evader",
    "Filter",
    "FilterFactory",
    "FluxStep",
    "FusedFilter",
    "InfeasibleStepError",
    "InvalidConfigurationError",
    "PointVoronoiPolicy",
    "Policy",
    "PurePursuitPolicy",
    "PursuitConfig",
    "PursuitError",
    "PursuitWarning",
    "QuadratureWarning",
    "SafeReachableSet",
    "Scenario",
    "ScenarioSpec",
    "Sensing",
    "SensingModel",
    "SolverAccuracyWarning",
    "UnboundedCellError",
    "__version__",
    "make_evader",
    "make_policy",
    "random_scenario",
    "random_scenarios",
    "run_batch",
    "simulate",
]
