"""Shared pieces of the figures: matplotlib access, colours, frames, labels, the capture radius.

Units: the library is unit-free; the figures label lengths in metres and
times in seconds (speeds in m/s), the reading of the paper's defaults
(speed 1 per time step ``dt = 1``, capture radius 5).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..results import EpisodeResult

#: colours of the paper's three evader strategies (Figs. 8, 9)
STRATEGY_COLOURS = {"area_max": "tab:red", "largest_gap": "tab:green", "random_walk": "tab:blue"}
#: axis labels with units
XLABEL, YLABEL, ZLABEL, TLABEL = "x [m]", "y [m]", "z [m]", "time t [s]"
#: colour of the estimate E(mu, Sigma) (magenta, as in the paper)
ESTIMATE_COLOUR = "m"
#: an estimate whose largest semi-axis is below this fraction of the frame gets a marker and an inset
SMALL_ESTIMATE = 0.02


def plt_() -> Any:
    """``matplotlib.pyplot`` (imported lazily: the plot extra is optional)."""
    # without a display matplotlib selects its Agg backend by itself
    import matplotlib.pyplot as plt

    return plt


def colours(n: int) -> list[Any]:
    """``n`` distinct colours (tab10, or tab20 beyond ten)."""
    cmap = plt_().get_cmap("tab10" if n <= 10 else "tab20")
    return [cmap(i % cmap.N) for i in range(n)]


def finish(
    fig: Any, path: str | Path | None, dpi: int = 120, rect: tuple[float, float, float, float] | None = None
) -> Any:
    """Lay out ``fig`` (inside ``rect`` if given); save it to ``path`` (and close it) if given."""
    fig.tight_layout(rect=rect)
    if path is not None:
        fig.savefig(path, dpi=dpi)
        plt_().close(fig)
    return fig


def frame(points: np.ndarray, pad: float = 0.06, square: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Axis limits ``(lo, hi)``, each shape (d,), holding every point of ``points`` (m, d).

    The box is the points' bounding box grown by ``pad`` times its largest
    side on every side (at least 1e-9), made square (every side equal to
    the largest) when ``square``, so an equal-aspect axes shows all of it.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, np.shape(points)[-1])
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    span = float(np.max(hi - lo))
    margin = max(pad * span, 1e-9)
    if square:
        c, half = 0.5 * (lo + hi), 0.5 * span + margin
        return c - half, c + half
    return lo - margin, hi + margin


def set_frame(ax: Any, lo: np.ndarray, hi: np.ndarray) -> None:
    """Apply 2-D limits with equal aspect, the box (not the limits) adjusting."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal", adjustable="box")


def capture_radius_of(result: EpisodeResult, capture_radius: float | None = None) -> float:
    """The capture radius of an episode: the argument, else its meta, else the default config's."""
    if capture_radius is not None:
        r = float(capture_radius)
    else:
        meta = result.meta
        config = meta.get("config")
        if "capture_radius" in meta:
            r = float(meta["capture_radius"])
        elif isinstance(config, dict) and "capture_radius" in config:
            r = float(config["capture_radius"])
        elif config is not None and hasattr(config, "capture_radius"):
            r = float(config.capture_radius)
        else:
            from ..simulation import PursuitConfig

            r = PursuitConfig().capture_radius
    if not (np.isfinite(r) and r >= 0):
        raise ValueError(f"capture_radius must be finite and >= 0, got {r}")
    return r


def circle(ax: Any, centre: np.ndarray, radius: float, **kw: Any) -> Any:
    """Add a circle patch (an unfilled outline unless told otherwise) and return it."""
    from matplotlib.patches import Circle

    kw.setdefault("fill", False)
    patch = Circle((float(centre[0]), float(centre[1])), radius, **kw)
    ax.add_patch(patch)
    return patch


def note(ax: Any, text: str) -> Any:
    """A boxed note in the top-left corner of a panel (e.g. why no cell is drawn)."""
    return ax.text(
        0.02, 0.98, text, transform=ax.transAxes, ha="left", va="top", fontsize=8, zorder=6,
        bbox={"boxstyle": "round", "fc": "lightyellow", "ec": "0.5", "alpha": 0.9},
    )  # fmt: skip
