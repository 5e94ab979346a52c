"""Drawing: safe-reachable sets (paper Figs. 4, 6, 7), Section 5's figures, batches and animations.

matplotlib is imported inside the functions; the core never imports this
package (install the ``plot`` extra to use it, ``video`` for MP4).

- :func:`plot_cell`: a :class:`pursuit.SafeReachableSet` in 2-D or 3-D (two
  views of a shaded ellipsoid);
- :func:`fig_distance` (paper Fig. 8): smallest pursuer-evader distance over
  time, normalised to its initial value: every run faint, mean bold, median
  and interquartile band;
- :func:`fig_max_eig` (Fig. 9): the largest eigenvalue of ``Sigma``, likewise;
- :func:`fig_snapshots` (Fig. 10): snapshots of one run with the
  uncertainty-aware cell and the capture radius;
- :func:`plot_episode`: trajectories of one run;
- :func:`animate_episode`: a GIF or MP4 of one run (2-D or 3-D);
- :func:`plot_batch`: capture-time distributions per policy and strategy,
  with Wilson and bootstrap intervals.

Lengths are labelled in m and times in s (the library is unit-free; see
:mod:`pursuit.plot._base`).
"""

from __future__ import annotations

from ._base import STRATEGY_COLOURS
from .animate import SUPPORTED_VIDEO, animate_episode
from .batch import bootstrap_median_interval, plot_batch, wilson_interval
from .cell import VIEWS_3D, plot_cell
from .curves import fig_distance, fig_max_eig
from .episode import fig_snapshots, plot_episode

__all__ = [
    "STRATEGY_COLOURS",
    "SUPPORTED_VIDEO",
    "VIEWS_3D",
    "animate_episode",
    "bootstrap_median_interval",
    "fig_distance",
    "fig_max_eig",
    "fig_snapshots",
    "plot_batch",
    "plot_cell",
    "plot_episode",
    "wilson_interval",
]
