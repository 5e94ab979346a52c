"""Exceptions and warnings of :mod:`setmem`."""


class SetMembershipError(ValueError):
    """Base class of the errors raised by :mod:`setmem`."""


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
