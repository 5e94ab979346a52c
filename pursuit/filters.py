"""The filter in the loop: named shortcuts for filter factories, and the fused step.

The loop builds one filter per episode from a factory, ``factory(prior) ->
filter`` (:data:`pursuit.protocols.FilterFactory`), and steps it with
``predict(disturbance)`` then ``update(measurements)`` every measurement
interval.  The names of :data:`pursuit._vocabulary.FILTERS` are shortcuts:

- ``"volume"``, ``"trace"``, ``"sdp"``:
  ``functools.partial(setmem.SetMembershipFilter, method=name)``;
- ``"fused"``: :class:`FusedFilter` around ``SetMembershipFilter(prior,
  method="sdp")``, one SDP per interval for predict and update together.
"""

from __future__ import annotations

import functools
from typing import Any

from setmem import Ellipsoid, SetMembershipFilter

from ._vocabulary import FILTERS, check_choice
from .protocols import Filter, FilterFactory

__all__ = ["FusedFilter", "filter_factory", "make_filter"]


class FusedFilter:
    """Runs a filter's fused ``predict_update`` through the ``predict``/``update`` interface.

    ``predict(disturbance)`` only records the disturbance; the following
    ``update(measurements)`` makes the one fused call
    ``predict_update(disturbance, measurements)`` of the wrapped filter.  In
    between, :attr:`estimate` is still the last posterior.

    Parameters
    ----------
    prior : setmem.Ellipsoid
    method : {"sdp", "volume", "trace"}
        Method of the wrapped :class:`setmem.SetMembershipFilter`.
    """

    name = "fused"

    def __init__(self, prior: Ellipsoid, method: str = "sdp") -> None:
        self.filter = SetMembershipFilter(prior, method=method)
        self._disturbance: Ellipsoid | None = None

    def __repr__(self) -> str:
        return f"FusedFilter(method={self.filter.method!r}, estimate={self.filter.estimate!r})"

    @property
    def estimate(self) -> Ellipsoid:
        """The wrapped filter's current estimate."""
        return self.filter.estimate

    def predict(self, disturbance: Ellipsoid) -> None:
        """Record the disturbance of the next fused step."""
        self._disturbance = disturbance

    def update(self, measurements: Any) -> None:
        """The fused step with the recorded disturbance (a plain update if there is none)."""
        if self._disturbance is None:
            self.filter.update(measurements)
            return
        disturbance, self._disturbance = self._disturbance, None
        self.filter.predict_update(disturbance, measurements)


def filter_factory(spec: str | FilterFactory) -> FilterFactory:
    """The factory of a filter name (module doc) or a factory given as it is (checked callable)."""
    if isinstance(spec, str):
        name = check_choice(spec, FILTERS, "filter")
        if name == "fused":
            return FusedFilter
        return functools.partial(SetMembershipFilter, method=name)
    if not callable(spec):
        raise TypeError(
            f"filter must be a name in {FILTERS} or a factory prior -> filter (a callable), "
            f"got {type(spec).__name__} {spec!r}"
        )
    return spec


def make_filter(spec: str | FilterFactory, prior: Ellipsoid) -> Filter:
    """A fresh filter from ``spec`` for the initial estimate ``prior``, its interface checked."""
    filt = filter_factory(spec)(prior)
    missing = [m for m in ("predict", "update") if not callable(getattr(filt, m, None))]
    if missing or not isinstance(getattr(filt, "estimate", None), Ellipsoid):
        raise TypeError(
            f"the filter factory returned {type(filt).__name__}, which lacks "
            f"{', '.join(missing) or 'an Ellipsoid estimate'}: a filter needs an `estimate` "
            "(setmem.Ellipsoid), predict(disturbance) and update(measurements)"
        )
    return filt
