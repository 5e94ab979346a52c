"""Guaranteed (set-membership) estimation with ellipsoids.

The public API: the :class:`Ellipsoid` value object and its batched twin
:class:`EllipsoidArray`; the outer bounds
:func:`minkowski_sum`, :func:`intersection` and the filter steps
:func:`predict`, :func:`update`, :func:`predict_update` (with
:class:`Measurement`); the :class:`SetMembershipFilter` and its :class:`FilterHistory`; the method names
:data:`METHODS` / :data:`STEP_METHODS`; the owner of re-solved SDPs,
:class:`SDPProblems`; the errors; and two numerical helpers shared with
:mod:`pursuit`, :func:`rank_tolerance` and :func:`secular_multiplier`.
"""

import importlib.metadata as _metadata

try:  # one source of truth: the installed distribution's metadata (pyproject.toml)
    __version__: str = _metadata.version("setmem-pursuit")
except _metadata.PackageNotFoundError:  # run from a source tree that was never installed
    __version__ = "0+unknown"


from ._tolerances import rank_tolerance
from ._validation import METHODS, STEP_METHODS
from .batched import EllipsoidArray
from .ellipsoid import Ellipsoid
from .errors import (
    EmptyIntersectionError,
    InconsistentMeasurementError,
    SetMembershipError,
    SolverFallbackWarning,
)
from .filter import SetMembershipFilter
from .history import FilterHistory
from .measurements import Measurement
from .operations import intersection, minkowski_sum, predict, predict_update, update
from .projection import secular_multiplier
from .sdp import SDPProblems

__all__ = [
    "METHODS",
    "STEP_METHODS",
    "Ellipsoid",
    "EllipsoidArray",
    "EmptyIntersectionError",
    "FilterHistory",
    "InconsistentMeasurementError",
    "Measurement",
    "SDPProblems",
    "SetMembershipError",
    "SetMembershipFilter",
    "SolverFallbackWarning",
    "__version__",
    "intersection",
    "minkowski_sum",
    "predict",
    "predict_update",
    "rank_tolerance",
    "secular_multiplier",
    "update",
]
