"""The set-membership filter: guaranteed predict/update with ellipsoids.

State model (all noise bounded, nothing Gaussian):

.. math::  x_{k+1} = A x_k + B w_k,\\quad w_k \\in W;\\qquad y_k = C x_k + v_k,\\quad v_k \\in V.

If the truth is in the prior, it stays in the estimate after every
:meth:`SetMembershipFilter.predict` and :meth:`SetMembershipFilter.update`
(Schweppe 1968; Fogel & Huang 1982; Kurzhanski & Valyi 1997).  The vocabulary
is filterpy's: ``predict``/``update``, with the last ``prior`` and
``posterior`` kept for inspection; :func:`setmem.predict`,
:func:`setmem.update` and :func:`setmem.predict_update` are the pure-function
twins.
"""

from __future__ import annotations

from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError, InconsistentMeasurementError
from .outer import METHODS, Measurement, predict, predict_update, update

__all__ = ["SetMembershipFilter"]


class SetMembershipFilter:
    """Ellipsoidal set-membership filter.

    Parameters
    ----------
    prior : Ellipsoid
        Initial set known to contain the state.
    method : {"sdp", "volume", "trace"}
        Outer-bound method of every step (see :mod:`setmem.outer`).

    Attributes
    ----------
    estimate : Ellipsoid
        Current set containing the state.
    prior : Ellipsoid
        Estimate after the last :meth:`predict` (the a-priori set).
    posterior : Ellipsoid
        Estimate after the last :meth:`update`.

    Examples
    --------
    >>> import numpy as np
    >>> from setmem import Ellipsoid, SetMembershipFilter
    >>> f = SetMembershipFilter(Ellipsoid.ball([0.0, 0.0], 10.0), method="volume")
    >>> f.predict(Ellipsoid.ball([0.0, 0.0], 1.0))
    >>> f.update([1.0, 2.0], Ellipsoid.ball([0.0, 0.0], 0.5))
    >>> bool(f.estimate.contains([1.2, 2.1]))
    True
    """

    def __init__(self, prior, method="sdp"):
        if not isinstance(prior, Ellipsoid):
            raise TypeError(f"prior must be an Ellipsoid, got {type(prior).__name__}")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        self.method = method
        self.estimate = prior
        self.prior = prior
        self.posterior = prior

    @property
    def dim(self):
        """State dimension."""
        return self.estimate.dim

    def predict(self, disturbance, A=None, B=None):
        """Time update: ``estimate <- outer(A estimate + B disturbance)``."""
        new = predict(self.estimate, disturbance, A=A, B=B, method=self.method)
        self.estimate = self.prior = new

    def update(self, y, noise=None, C=None):
        """Measurement update with ``y = C x + v``, ``v in noise``.

        ``y`` is one measurement vector (then ``noise`` is required), or a list
        of :class:`~setmem.Measurement` / ``(y, noise[, C])`` fused in one step.

        Raises
        ------
        InconsistentMeasurementError
            If no state in the estimate explains the measurements; the
            estimate is left unchanged.
        """
        measurements = self._measurements(y, noise, C)
        try:
            new = update(self.estimate, measurements, method=self.method)
        except InconsistentMeasurementError:
            raise
        except EmptyIntersectionError as exc:
            raise InconsistentMeasurementError(
                f"the measurement is inconsistent with the estimate ({exc}); the estimate is unchanged"
            ) from exc
        self.estimate = self.posterior = new

    def predict_update(self, disturbance, measurements, A=None, B=None):
        """Fused step (one SDP with ``method="sdp"``), see :func:`setmem.predict_update`.

        The fused SDP never forms the predicted set, so ``prior`` is left as it
        was; ``posterior`` and ``estimate`` are the new set.
        """
        try:
            new = predict_update(self.estimate, disturbance, measurements, A=A, B=B, method=self.method)
        except EmptyIntersectionError as exc:
            raise InconsistentMeasurementError(
                f"the measurement is inconsistent with the predicted estimate ({exc}); the estimate is unchanged"
            ) from exc
        self.estimate = self.posterior = new

    @staticmethod
    def _measurements(y, noise, C):
        if noise is None:
            if isinstance(y, Measurement):
                return [y]
            items = list(y) if isinstance(y, (list, tuple)) else [y]
            if not items or not all(isinstance(m, (Measurement, tuple, list)) for m in items):
                raise TypeError(
                    "update(y, noise, C=None) needs the noise set; or pass a list of "
                    "Measurement(y, noise, C) / (y, noise[, C]) tuples"
                )
            return items
        return [Measurement(y, noise, C)]

    def __repr__(self):
        return f"SetMembershipFilter(method={self.method!r}, estimate={self.estimate!r})"
