"""The set-membership filter: guaranteed predict/update with ellipsoids.

State model (all noise bounded, nothing Gaussian):

.. math::  x_{k+1} = A x_k + B w_k,\\quad w_k \\in W;\\qquad y_k = C x_k + v_k,\\quad v_k \\in V.

If the truth is in the prior, it stays in the estimate after every
:meth:`SetMembershipFilter.predict` and :meth:`SetMembershipFilter.update`
(Schweppe 1968; Fogel & Huang 1982; Kurzhanski & Valyi 1997).  The vocabulary
is filterpy's: ``predict``/``update``, with the last ``prior`` and
``posterior`` kept for inspection; :func:`setmem.predict`,
:func:`setmem.update` and :func:`setmem.predict_update` are the pure-function
twins, with the same arguments (the estimate aside).
"""

from __future__ import annotations

from typing import Any

from numpy.typing import ArrayLike

from ._validation import STEP_METHODS, check_method, instance
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError, InconsistentMeasurementError
from .measurements import Measurements, measurement_list
from .operations import predict, predict_update, update
from .sdp import ProblemSource, SDPProblems

__all__ = ["SetMembershipFilter"]


class SetMembershipFilter:
    """Ellipsoidal set-membership filter.

    Parameters
    ----------
    prior : Ellipsoid
        Initial set known to contain the state.
    method : {"sdp", "fused", "volume", "trace"}, keyword-only
        Outer-bound method of every step (see :mod:`setmem.operations`).
        ``"fused"`` says the combined step :meth:`predict_update` is one SDP
        (as it is with ``"sdp"``); :meth:`predict` and :meth:`update` alone
        then use the SDP too.
    problems : SDPProblems, optional, keyword-only
        The SDPs this filter re-solves.  By default the filter owns a new
        :class:`~setmem.sdp.SDPProblems`, filled lazily (one problem per size,
        built at the first step that needs it), so two filters never share
        solver state and may run in different threads.  One filter is not
        meant to be stepped from two threads at once.

    Attributes
    ----------
    estimate : Ellipsoid
        Current set containing the state.
    prior : Ellipsoid
        Estimate after the last :meth:`predict` (the a-priori set).
    posterior : Ellipsoid
        Estimate after the last :meth:`update` or :meth:`predict_update`.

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

    def __init__(
        self, prior: Ellipsoid, *, method: str = "sdp", problems: ProblemSource | None = None
    ) -> None:
        instance(prior, Ellipsoid, "prior")
        self.method = check_method(method, STEP_METHODS)
        self.problems: ProblemSource = SDPProblems() if problems is None else problems
        self.estimate = prior
        self.prior = prior
        self.posterior = prior

    @property
    def dim(self) -> int:
        """State dimension."""
        return self.estimate.dim

    @property
    def _step_method(self) -> str:
        """The method of a single predict or update step."""
        return "sdp" if self.method == "fused" else self.method

    def predict(self, disturbance: Ellipsoid, A: ArrayLike | None = None, B: ArrayLike | None = None) -> None:
        """Time update: ``estimate <- outer(A estimate + B disturbance)`` (see :func:`setmem.predict`)."""
        new = predict(self.estimate, disturbance, A=A, B=B, method=self._step_method, problems=self.problems)
        self.estimate = self.prior = new

    def update(self, y: Any, noise: Ellipsoid | None = None, C: ArrayLike | None = None) -> None:
        """Measurement update with ``y = C x + v``, ``v in noise`` (see :func:`setmem.update`).

        Either the filterpy form, one measurement vector ``y`` with its
        ``noise`` set (and ``C``, default identity), or, with ``noise``
        omitted, what :func:`setmem.update` takes: a
        :class:`~setmem.Measurement`, a ``(y, noise[, C])`` tuple, or a list of
        them fused in one step (``C`` is then the output matrix of those given
        without one).

        Raises
        ------
        InconsistentMeasurementError
            If no state in the estimate explains the measurements; the
            estimate is left unchanged.
        """
        measurements = measurement_list(y, noise, C)
        default_C = None if noise is not None else C
        try:
            new = update(
                self.estimate, measurements, C=default_C, method=self._step_method, problems=self.problems
            )
        except InconsistentMeasurementError:
            raise
        except EmptyIntersectionError as exc:
            raise InconsistentMeasurementError(
                f"the measurement is inconsistent with the estimate ({exc}); the estimate is unchanged"
            ) from exc
        self.estimate = self.posterior = new

    def predict_update(
        self,
        disturbance: Ellipsoid,
        measurements: Measurements | ArrayLike,
        A: ArrayLike | None = None,
        B: ArrayLike | None = None,
        *,
        noise: Ellipsoid | None = None,
        C: ArrayLike | None = None,
    ) -> None:
        """Fused step (one SDP with ``method="sdp"`` or ``"fused"``), see :func:`setmem.predict_update`.

        ``measurements`` takes the forms of :meth:`update`: a
        :class:`~setmem.Measurement`, a ``(y, noise[, C])`` tuple or a list of
        them, or a vector ``y`` with ``noise=`` (and ``C=``).  The fused SDP
        never forms the predicted set, so ``prior`` is left as it was;
        ``posterior`` and ``estimate`` are the new set.

        Raises
        ------
        InconsistentMeasurementError
            As :meth:`update`; the estimate is left unchanged.
        """
        meas = measurement_list(measurements, noise, C)
        default_C = None if noise is not None else C
        try:
            new = predict_update(
                self.estimate,
                disturbance,
                meas,
                A=A,
                B=B,
                C=default_C,
                method=self.method,
                problems=self.problems,
            )
        except EmptyIntersectionError as exc:
            raise InconsistentMeasurementError(
                f"the measurement is inconsistent with the predicted estimate ({exc}); "
                "the estimate is unchanged"
            ) from exc
        self.estimate = self.posterior = new

    def __repr__(self) -> str:
        return f"SetMembershipFilter(method={self.method!r}, estimate={self.estimate!r})"
