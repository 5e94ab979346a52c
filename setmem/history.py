"""The record of a filter run: one prior and one posterior ellipsoid per step, and the truth's margin.

:meth:`setmem.SetMembershipFilter.run` returns a :class:`FilterHistory`
(filterpy's ``batch_filter`` returns the means and covariances the same way).
Step ``k`` is one predict and one update (or predict only, when its
measurement is ``None``); the initial estimate is not a step.  When the true
states are known, the margin of step ``k``

.. math::  \\mu_k = \\|x_k - c_k\\|_{Q_k^{-1}} - 1 = \\sqrt{(x_k - c_k)^T Q_k^{+} (x_k - c_k)} - 1

is ``<= 0`` exactly when the posterior ``(c_k, Q_k)`` contains ``x_k``
(:meth:`setmem.Ellipsoid.gauge`; ``+inf`` off the hull of a flat estimate).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ._validation import FloatArray, as_matrix, instance, readonly
from .ellipsoid import Ellipsoid

if TYPE_CHECKING:
    from matplotlib.axes import Axes

__all__ = ["FilterHistory"]


def _stack(sets: Sequence[Ellipsoid], name: str) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Centres ``(K, n)``, shapes ``(K, n, n)`` and volumes ``(K,)`` of ``sets``, read-only."""
    for k, E in enumerate(sets):
        instance(E, Ellipsoid, f"{name}[{k}]")
        if E.dim != sets[0].dim:
            raise ValueError(f"{name}: step 0 is {sets[0].dim}-D but step {k} is {E.dim}-D")
    return (
        readonly([E.center for E in sets]),
        readonly([E.shape for E in sets]),
        readonly([E.volume for E in sets]),
    )


@dataclass(frozen=True, eq=False, repr=False)
class FilterHistory:
    """Estimates of a filter run, step by step (frozen; the arrays are read-only).

    Parameters
    ----------
    priors : tuple of Ellipsoid, length K
        Estimate after the predict of each step (the a-priori set).
    posteriors : tuple of Ellipsoid, length K
        Estimate after the update of each step (the prior itself when the
        step had no measurement).
    truths : array_like, shape (K, n), optional
        True state of each step, for :attr:`margins`.

    Attributes
    ----------
    centers : ndarray, shape (K, n)
        Posterior centres ``c_k``.
    shapes : ndarray, shape (K, n, n)
        Posterior shape matrices ``Q_k``.
    volumes : ndarray, shape (K,)
        Posterior volumes (0 for a flat set).
    prior_volumes : ndarray, shape (K,)
        Prior volumes.
    margins : ndarray, shape (K,), or None
        ``||x_k - c_k||_{Q_k^{-1}} - 1`` (module doc): ``<= 0`` means the
        posterior contains the truth; ``None`` without ``truths``.

    Examples
    --------
    ``history[k]`` is the posterior :class:`~setmem.Ellipsoid` of step ``k``,
    ``len(history)`` the number of steps ``K``, ``history.plot()`` draws the
    volumes (and the margins).
    """

    priors: tuple[Ellipsoid, ...]
    posteriors: tuple[Ellipsoid, ...]
    truths: FloatArray | None = None
    centers: FloatArray = field(init=False)
    shapes: FloatArray = field(init=False)
    volumes: FloatArray = field(init=False)
    prior_volumes: FloatArray = field(init=False)
    margins: FloatArray | None = field(init=False)

    def __post_init__(self) -> None:
        priors, posteriors = tuple(self.priors), tuple(self.posteriors)
        if not posteriors or len(priors) != len(posteriors):
            raise ValueError(
                f"priors and posteriors need one ellipsoid per step (at least one), "
                f"got {len(priors)} and {len(posteriors)}"
            )
        centers, shapes, volumes = _stack(posteriors, "posteriors")
        prior_volumes = _stack(priors, "priors")[2]
        if priors[0].dim != posteriors[0].dim:
            raise ValueError(f"priors are {priors[0].dim}-D but posteriors are {posteriors[0].dim}-D")
        truths, margins = None, None
        if self.truths is not None:
            truths = readonly(self.check_truths(self.truths, len(posteriors), centers.shape[1]))
            margins = readonly([E.gauge(x) - 1.0 for E, x in zip(posteriors, truths, strict=True)])
        for name, value in [
            ("priors", priors),
            ("posteriors", posteriors),
            ("truths", truths),
            ("centers", centers),
            ("shapes", shapes),
            ("volumes", volumes),
            ("prior_volumes", prior_volumes),
            ("margins", margins),
        ]:
            object.__setattr__(self, name, value)  # frozen: __post_init__ is the one writer

    @staticmethod
    def check_truths(truths: ArrayLike, steps: int, dim: int) -> FloatArray:
        """``truths`` as a finite ``(steps, dim)`` array (a ``(steps,)`` vector when ``dim = 1``)."""
        if dim == 1 and np.ndim(truths) == 1:
            truths = np.reshape(truths, (-1, 1))
        return as_matrix(truths, steps, dim, "truths")

    @property
    def dim(self) -> int:
        """State dimension ``n``."""
        return int(self.centers.shape[1])

    def __len__(self) -> int:
        return len(self.posteriors)

    def __getitem__(self, k: int) -> Ellipsoid:
        """The posterior ellipsoid of step ``k`` (negative ``k`` counts from the end)."""
        return self.posteriors[k]

    def __iter__(self) -> Iterator[Ellipsoid]:
        return iter(self.posteriors)

    def __repr__(self) -> str:
        text = f"FilterHistory({len(self)} steps, {self.dim}-D, final volume {self.volumes[-1]:.4g}"
        if self.margins is not None:
            text += f", max margin {np.max(self.margins):.3g}"
        return text + ")"

    def plot(self, ax: Axes | None = None) -> tuple[Axes, ...]:
        """Draw the volumes per step on a log axis and, with truths, the margins.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw.  By default a new figure with one panel (two
            stacked panels, volume above margin, when truths are known); with
            ``ax`` given the margin goes on its twin (right-hand) axis.

        Returns
        -------
        tuple of Axes
            The volume axes, then the margin axes if there is one.
        """
        import matplotlib.pyplot as plt  # optional dependency: imported on use

        two = self.margins is not None
        if ax is None:
            _, grid = plt.subplots(
                2 if two else 1,
                1,
                sharex=True,
                squeeze=False,
                figsize=(6.4, 5.2 if two else 3.4),
                layout="constrained",  # room for the labels, computed when the figure is drawn
            )
            axes: tuple[Axes, ...] = tuple(grid[:, 0])
        else:
            axes = (ax, ax.twinx()) if two else (ax,)
        steps = np.arange(len(self))
        vol = axes[0]
        vol.plot(steps, self.prior_volumes, color="C0", ls="--", lw=1.0, label="prior (after predict)")
        vol.plot(steps, self.volumes, color="C0", lw=1.5, label="posterior (after update)")
        vol.set_yscale("log")
        vol.set_ylabel(f"volume ({self.dim}-D)")
        handles = list(vol.get_legend_handles_labels()[0])
        if self.margins is not None:
            mar = axes[1]
            mar.plot(steps, self.margins, color="C3", lw=1.2, label="truth margin")
            mar.axhline(0.0, color="k", ls=":", lw=0.8, label=r"boundary (margin $\leq 0$: truth inside)")
            lo, hi = mar.get_ylim()
            mar.set_ylim(lo, max(hi, 0.0) + 0.1 * (max(hi, 0.0) - lo))  # the boundary line in the frame
            mar.set_ylabel(r"margin $\|x-c\|_{Q^{-1}} - 1$")
            if ax is None:
                mar.legend(loc="best", fontsize="small")
            else:
                handles += mar.get_legend_handles_labels()[0]
        axes[-1 if ax is None else 0].set_xlabel("step k")
        vol.legend(handles=handles, loc="best", fontsize="small")
        return axes
