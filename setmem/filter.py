"""The set-membership filter: guaranteed predict/update with ellipsoids, the model kept on the filter.

State model (all noise bounded, nothing Gaussian):

.. math::  x_{k+1} = A x_k + B w_k,\\quad w_k \\in W;\\qquad y_k = C x_k + v_k,\\quad v_k \\in V.

If the truth is in the prior, it stays in the estimate after every
:meth:`SetMembershipFilter.predict` and :meth:`SetMembershipFilter.update`
(Schweppe 1968; Fogel & Huang 1982; Kurzhanski & Valyi 1997).  The vocabulary
is filterpy's: the model (``disturbance`` ``W``, ``A``, ``B``, ``noise`` ``V``,
``C``) lives on the filter, each call may override a part of it,
``update(None)`` skips the update, ``predict``/``update`` keep the last
``prior`` and ``posterior``, and :meth:`SetMembershipFilter.run` filters a
whole sequence into a :class:`~setmem.history.FilterHistory`.
:func:`setmem.predict`, :func:`setmem.update` and :func:`setmem.predict_update`
are the pure-function twins, with the same arguments (the estimate aside).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ._validation import STEP_METHODS, FloatArray, as_matrix, check_method, instance, readonly
from .ellipsoid import Ellipsoid
from .errors import EmptyIntersectionError, InconsistentMeasurementError
from .history import FilterHistory
from .measurements import Measurement, Measurements, measurement_list
from .operations import predict, predict_update, update
from .sdp import ProblemSource, SDPProblems

__all__ = ["SetMembershipFilter"]

_NO_NOISE = (
    "a measurement vector y needs its noise set: pass update(y, noise[, C]), a Measurement(y, noise, C) "
    "or a list of them, or keep the noise on the filter, SetMembershipFilter(prior, noise=V, C=C)"
)


def _maybe_matrix(M: ArrayLike | None, rows: int | None, cols: int | None, name: str) -> FloatArray | None:
    return None if M is None else readonly(as_matrix(M, rows, cols, name))


def _map_model(
    n: int, sets: Ellipsoid | None, M: ArrayLike | None, name: str, matrix: str, transpose: bool
) -> tuple[Ellipsoid | None, FloatArray | None]:
    """A set and the matrix that maps it, validated: ``B`` is ``(n, dim W)``, ``C`` is ``(dim V, n)``."""
    if sets is not None:
        instance(sets, Ellipsoid, name)
        if M is None and sets.dim != n:
            need = f"{sets.dim} x {n}" if transpose else f"{n} x {sets.dim}"
            raise ValueError(f"the {name} set is {sets.dim}-D but the state is {n}-D; pass {matrix} ({need})")
    k = None if sets is None else sets.dim
    return sets, (_maybe_matrix(M, k, n, matrix) if transpose else _maybe_matrix(M, n, k, matrix))


def _is_vector(y: Any) -> bool:
    """``y`` is a measurement vector (numbers), not Measurement objects or a list of them."""
    if isinstance(y, (Measurement, Ellipsoid)) or (
        isinstance(y, (list, tuple)) and any(isinstance(v, (Measurement, Ellipsoid)) for v in y)
    ):
        return False  # decided without numpy's (slow) failure on ragged data
    try:
        kind = np.asarray(y).dtype.kind
    except (ValueError, TypeError):  # ragged: a list of measurements
        return False
    return kind in "biufc"  # complex data is a vector the validators reject by name


class SetMembershipFilter:
    """Ellipsoidal set-membership filter that keeps its model.

    Parameters
    ----------
    prior : Ellipsoid, dim n
        Initial set known to contain the state.
    disturbance : Ellipsoid, dim p, optional, keyword-only
        ``W`` of the dynamics ``x+ = A x + B w``, ``w in W``: the default of
        :meth:`predict`.
    A : (n, n) array, optional, keyword-only
        State matrix (default identity).
    B : (n, p) array, optional, keyword-only
        Disturbance input matrix (default identity, then ``p = n``).
    noise : Ellipsoid, dim m, optional, keyword-only
        ``V`` of the output ``y = C x + v``, ``v in V``: the default of
        :meth:`update` for a measurement vector ``y``.
    C : (m, n) array, optional, keyword-only
        Output matrix (default identity, then ``m = n``); also the output
        matrix of :class:`~setmem.Measurement` objects given without one.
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
    disturbance, A, B, noise, C
        The stored model (``None``: not given; read-only arrays).  The
        model is checked against ``prior.dim`` here; a part assigned later
        is checked at the step that uses it.

    Raises
    ------
    TypeError, ValueError
        Naming the argument: a set that is not an Ellipsoid, a matrix of the
        wrong shape or with NaN entries, a set of another dimension than the
        state without the matrix that maps it.

    Examples
    --------
    >>> import numpy as np
    >>> from setmem import Ellipsoid, SetMembershipFilter
    >>> f = SetMembershipFilter(
    ...     Ellipsoid.ball([0.0, 0.0], 10.0),
    ...     disturbance=Ellipsoid.ball([0.0, 0.0], 1.0),
    ...     noise=Ellipsoid.ball([0.0, 0.0], 0.5),
    ...     method="volume",
    ... )
    >>> f.predict()
    >>> f.update([1.0, 2.0])
    >>> bool(f.estimate.contains([1.2, 2.1]))
    True
    >>> f.run([[1.1, 2.0], None, [1.3, 2.2]])
    FilterHistory(3 steps, 2-D, final volume 0.7854)
    """

    def __init__(
        self,
        prior: Ellipsoid,
        *,
        disturbance: Ellipsoid | None = None,
        A: ArrayLike | None = None,
        B: ArrayLike | None = None,
        noise: Ellipsoid | None = None,
        C: ArrayLike | None = None,
        method: str = "sdp",
        problems: ProblemSource | None = None,
    ) -> None:
        instance(prior, Ellipsoid, "prior")
        n = prior.dim
        self.method = check_method(method, STEP_METHODS)
        self.A = _maybe_matrix(A, n, n, "A")
        self.disturbance, self.B = _map_model(n, disturbance, B, "disturbance", "B", transpose=False)
        self.noise, self.C = _map_model(n, noise, C, "noise", "C", transpose=True)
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

    # ------------------------------------------------------------------
    # the steps as pure computations on a given estimate: the public methods assign afterwards,
    # so a step that raises leaves the filter as it was
    def _dynamics(
        self, disturbance: Ellipsoid | None, A: ArrayLike | None, B: ArrayLike | None, caller: str
    ) -> tuple[Ellipsoid, ArrayLike | None, ArrayLike | None]:
        """The call's dynamics where given, the stored model elsewhere."""
        W = self.disturbance if disturbance is None else disturbance
        if W is None:
            how = "" if caller == "run" else f"pass {caller}(disturbance=W) or "
            raise TypeError(
                f"{caller} needs a disturbance set: {how}keep it on the filter, "
                "SetMembershipFilter(prior, disturbance=W, A=A, B=B)"
            )
        return W, self.A if A is None else A, self.B if B is None else B

    def _measurements(
        self, y: Any, noise: Ellipsoid | None, C: ArrayLike | None
    ) -> tuple[Measurements, ArrayLike | None]:
        """The measurements of ``y`` and the default output matrix of those given without one."""
        C = self.C if C is None else C
        if noise is not None:
            return measurement_list(y, noise, C), None
        if _is_vector(y):
            if self.noise is None:
                raise TypeError(_NO_NOISE)
            return [Measurement(y, self.noise, C)], None
        return measurement_list(y), C

    def _predicted(
        self, E: Ellipsoid, disturbance: Any, A: Any, B: Any, caller: str = "predict"
    ) -> Ellipsoid:
        W, Am, Bm = self._dynamics(disturbance, A, B, caller)
        return predict(E, W, A=Am, B=Bm, method=self._step_method, problems=self.problems)

    def _updated(self, E: Ellipsoid, y: Any, noise: Ellipsoid | None, C: ArrayLike | None) -> Ellipsoid:
        measurements, default_C = self._measurements(y, noise, C)
        try:
            return update(E, measurements, C=default_C, method=self._step_method, problems=self.problems)
        except InconsistentMeasurementError:
            raise
        except EmptyIntersectionError as exc:
            raise InconsistentMeasurementError(
                f"the measurement is inconsistent with the estimate ({exc}); the estimate is unchanged"
            ) from exc

    def _fused(self, E: Ellipsoid, y: Any, dynamics: tuple[Any, Any, Any], noise: Any, C: Any) -> Ellipsoid:
        W, A, B = self._dynamics(*dynamics, "predict_update")
        measurements, default_C = self._measurements(y, noise, C)
        try:
            return predict_update(
                E, W, measurements, A=A, B=B, C=default_C, method=self.method, problems=self.problems
            )
        except EmptyIntersectionError as exc:
            raise InconsistentMeasurementError(
                f"the measurement is inconsistent with the predicted estimate ({exc}); "
                "the estimate is unchanged"
            ) from exc

    # ------------------------------------------------------------------
    # the public steps
    def predict(
        self, disturbance: Ellipsoid | None = None, A: ArrayLike | None = None, B: ArrayLike | None = None
    ) -> None:
        """Time update: ``estimate <- outer(A estimate + B disturbance)`` (see :func:`setmem.predict`).

        Each argument left ``None`` is the stored model's (``A``, ``B``:
        identity if the model has none either); a ``TypeError`` if there is
        no disturbance set at all.
        """
        self.estimate = self.prior = self._predicted(self.estimate, disturbance, A, B)

    def update(self, y: Any, noise: Ellipsoid | None = None, C: ArrayLike | None = None) -> None:
        """Measurement update with ``y = C x + v``, ``v in noise`` (see :func:`setmem.update`).

        ``y`` is either a measurement vector (``(m,)``, ``(m, 1)``, ``(1, m)``,
        a scalar for ``m = 1``) whose ``noise`` set and ``C`` default to the
        stored model's (``C``: identity if the model has none), or what
        :func:`setmem.update` takes: a :class:`~setmem.Measurement`, a
        ``(y, noise[, C])`` tuple, or a list of them fused in one step (``C``,
        or the stored ``C``, is then the output matrix of those given without
        one).  ``y=None`` skips the update, as filterpy does: the estimate
        stays (the prediction) and becomes the ``posterior``.

        Raises
        ------
        InconsistentMeasurementError
            If no state in the estimate explains the measurements; the
            estimate is left unchanged.
        TypeError
            A measurement vector with no noise set given or stored.
        """
        if y is None:
            self.posterior = self.estimate
            return
        self.estimate = self.posterior = self._updated(self.estimate, y, noise, C)

    def predict_update(self, *args: Any, **kwargs: Any) -> None:
        """Fused step (one SDP with ``method="sdp"`` or ``"fused"``), see :func:`setmem.predict_update`.

        ``predict_update(y, *, disturbance=None, A=None, B=None, noise=None,
        C=None)`` with the defaults of :meth:`predict` and :meth:`update`, or
        the pure function's order, ``predict_update(disturbance, measurements,
        A=None, B=None, *, noise=None, C=None)`` (recognised by an
        :class:`~setmem.Ellipsoid` first).  The measurements take the forms of
        :meth:`update`; ``None`` makes the step a :meth:`predict` (the
        prediction is then the ``prior`` and the ``posterior``).  Otherwise the
        fused SDP never forms the predicted set, so ``prior`` is left as it
        was; ``posterior`` and ``estimate`` are the new set.

        Raises
        ------
        InconsistentMeasurementError
            As :meth:`update`; the estimate is left unchanged.
        """
        y, dynamics, noise, C = _fused_arguments(args, kwargs)
        if y is None:
            self.estimate = self.prior = self._predicted(self.estimate, *dynamics, "predict_update")
            self.posterior = self.estimate
            return
        self.estimate = self.posterior = self._fused(self.estimate, y, dynamics, noise, C)

    def run(self, measurements: Iterable[Any], *, truths: ArrayLike | None = None) -> FilterHistory:
        """Filter a sequence: one predict (stored model) and one update per element; the history.

        Parameters
        ----------
        measurements : iterable of length K
            Step ``k``'s measurement in any form :meth:`update` takes (a
            vector, with the stored noise and ``C``; a Measurement; a list of
            them), or ``None`` for a predict-only step.  A ``(K, m)`` array is
            K vectors (a ``(K,)`` array K scalars for ``m = 1``).
        truths : array_like, shape (K, n), optional
            The true states, for the history's margins (``(K,)`` if ``n = 1``).

        Returns
        -------
        FilterHistory
            The prior and the posterior of every step (and the truths'
            margins).  The filter ends on the last step's sets, as after the
            same calls to :meth:`predict` and :meth:`update`.  With
            ``method="fused"`` the posterior is the fused SDP's and the prior,
            for the record, the separate prediction's (one more SDP a step).

        Raises
        ------
        InconsistentMeasurementError, TypeError, ValueError
            As the steps do.  A step that raises leaves the filter with its
            estimate, prior and posterior from before that step (the error
            names the step); no step runs without a stored disturbance set or
            with ``truths`` of the wrong shape.
        """
        steps = list(measurements)
        if not steps:
            raise ValueError("run: measurements must have at least one step, got none")
        if truths is not None:
            truths = FilterHistory.check_truths(truths, len(steps), self.dim)
        self._dynamics(None, None, None, "run")  # no disturbance set: fail before the first step
        priors, posteriors = [], []
        for k, y in enumerate(steps):
            try:
                prior, posterior = self._step(y)
            except Exception as exc:
                note = getattr(exc, "add_note", None)  # Python >= 3.11: the traceback names the step
                if note is not None:
                    note(f"run(): step {k} of {len(steps)} failed; the filter keeps its sets from before it")
                raise
            self.estimate, self.prior, self.posterior = posterior, prior, posterior
            priors.append(prior)
            posteriors.append(posterior)
        return FilterHistory(tuple(priors), tuple(posteriors), truths)

    def _step(self, y: Any) -> tuple[Ellipsoid, Ellipsoid]:
        """Prior and posterior of one step of :meth:`run` from the current estimate (nothing assigned)."""
        prior = self._predicted(self.estimate, None, None, None, "run")
        if y is None:
            return prior, prior
        if self.method == "fused":
            return prior, self._fused(self.estimate, y, (None, None, None), None, None)
        return prior, self._updated(prior, y, None, None)

    def __repr__(self) -> str:
        model = [k for k in ("disturbance", "A", "B", "noise", "C") if getattr(self, k) is not None]
        kept = f", model={'/'.join(model)}" if model else ""
        return f"SetMembershipFilter(method={self.method!r}{kept}, estimate={self.estimate!r})"


_FUSED_FORMS = {False: ("measurements",), True: ("disturbance", "measurements", "A", "B")}
_FUSED_KEYWORDS = {"disturbance", "measurements", "y", "A", "B", "noise", "C"}


def _fused_arguments(
    args: tuple[Any, ...], kwargs: dict[str, Any]
) -> tuple[Any, tuple[Any, Any, Any], Any, Any]:
    """``(y, (disturbance, A, B), noise, C)`` of :meth:`SetMembershipFilter.predict_update`'s two forms.

    The pure function's order is recognised by a set (or ``None``, the stored
    set) first, followed by the measurements.
    """
    unknown = sorted(set(kwargs) - _FUSED_KEYWORDS)
    if unknown:
        raise TypeError(f"predict_update got unexpected keyword argument(s) {unknown}")
    kwargs = dict(kwargs)
    if "y" in kwargs:
        if "measurements" in kwargs:
            raise TypeError("predict_update got both y= and measurements= (the same argument)")
        kwargs["measurements"] = kwargs.pop("y")
    legacy = bool(args) and (isinstance(args[0], Ellipsoid) or (args[0] is None and len(args) >= 2))
    names = _FUSED_FORMS[legacy]
    if len(args) > len(names):
        raise TypeError(
            f"predict_update takes (measurements) with the disturbance, A and B as keywords, or "
            f"(disturbance, measurements[, A, B]); got {len(args)} positional arguments"
        )
    for name, value in zip(names, args, strict=False):
        if name in kwargs:
            raise TypeError(f"predict_update got {name} twice (positional and keyword)")
        kwargs[name] = value
    if "measurements" not in kwargs:
        raise TypeError("predict_update needs the measurements (None for a predict-only step)")
    dynamics = (kwargs.get("disturbance"), kwargs.get("A"), kwargs.get("B"))
    return kwargs["measurements"], dynamics, kwargs.get("noise"), kwargs.get("C")
