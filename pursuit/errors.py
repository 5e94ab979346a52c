"""Exceptions and warnings of :mod:`pursuit`.

Every error the package raises on purpose derives from :class:`PursuitError`,
so ``except PursuitError`` catches the domain conditions (an unbounded cell,
an infeasible step) without swallowing programming errors.  They also derive
from ``ValueError`` where the condition is about the values passed in, which
keeps ``except ValueError`` in user code working.
"""

from __future__ import annotations

__all__ = [
    "InfeasibleStepError",
    "InvalidConfigurationError",
    "PursuitError",
    "PursuitWarning",
    "QuadratureWarning",
    "SolverAccuracyWarning",
    "UnboundedCellError",
]


class PursuitError(Exception):
    """Base class of the errors raised by :mod:`pursuit`."""


class InvalidConfigurationError(PursuitError, ValueError):
    """Pursuers and estimate do not define a safe-reachable set.

    A pursuer inside or on the estimate, two pursuers at the same place, or
    pursuers of the wrong dimension.
    """


class UnboundedCellError(PursuitError, ValueError):
    """The safe-reachable set is unbounded: its measure is infinite, its flux undefined."""


class InfeasibleStepError(PursuitError, ValueError):
    """No velocity satisfies a pursuer's speed bound and half-plane constraints."""


class PursuitWarning(UserWarning):
    """Base class of the warnings issued by :mod:`pursuit`."""


class QuadratureWarning(PursuitWarning):
    """A cell's quadrature did not reach its accuracy target (a nearly unbounded cell)."""


class SolverAccuracyWarning(PursuitWarning):
    """A convex program (the flux step) was solved only to reduced accuracy."""
