"""Animation of one episode: a GIF (Pillow) or an MP4 (imageio-ffmpeg, the ``video`` extra).

2-D frames are :func:`pursuit.plot.episode.draw_snapshot` panels in one
frame fitted to the whole run's trajectories and estimates (a cell reaching
beyond it is marked where it leaves it); 3-D frames use a 3-D axes (trails, the estimate ellipsoid, the
agents and the capture sphere around the evader; the 3-D cell is not
drawn: meshing it at every frame would dominate the run time).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ._base import XLABEL, YLABEL, ZLABEL, capture_radius_of, colours, frame, plt_
from .episode import draw_snapshot, snapshot_frame, take_snapshot

if TYPE_CHECKING:
    from ..results import EpisodeResult

__all__ = ["SUPPORTED_VIDEO", "animate_episode"]

#: file extensions :func:`animate_episode` writes
SUPPORTED_VIDEO = (".gif", ".mp4")
#: frame size in pixels (multiples of 16, as H.264 encoders want): figure inches times DPI
_DPI, _SIZE = 100, (5.6, 6.4)


def animate_episode(
    result: EpisodeResult,
    path: str | Path,
    max_frames: int = 60,
    fps: int = 8,
    capture_radius: float | None = None,
) -> str | Path:
    """Save an animation of one 2-D or 3-D run, frames subsampled evenly to at most ``max_frames``.

    Parameters
    ----------
    result : EpisodeResult
    path : str or Path
        ``.gif`` (Pillow, always available with matplotlib) or ``.mp4``
        (H.264 through imageio-ffmpeg: ``pip install setmem-pursuit[video]``).
    max_frames, fps : int
        Frame budget and frame rate (frames per second of the file).
    capture_radius : float, optional
        Default: the episode's.

    Returns
    -------
    path : the path written

    Raises
    ------
    ValueError
        An extension not in :data:`SUPPORTED_VIDEO`, or ``max_frames`` /
        ``fps`` below 1, or a dimension other than 2 or 3.
    ImportError
        ``.mp4`` without imageio-ffmpeg installed.
    """
    suffix = Path(path).suffix.lower()
    if suffix not in SUPPORTED_VIDEO:
        raise ValueError(
            f"animate_episode cannot write {suffix or 'a file without extension'!r} ({path}): "
            f"supported extensions are {', '.join(SUPPORTED_VIDEO)}"
        )
    if int(max_frames) < 1 or int(fps) < 1:
        raise ValueError(f"max_frames and fps must be >= 1, got {max_frames} and {fps}")
    dim = result.evader.shape[-1]
    if dim not in (2, 3) or len(result.t) == 0:
        raise ValueError(f"animate_episode animates 2-D and 3-D episodes with records, got dimension {dim}")
    writer = _mp4_writer if suffix == ".mp4" else _gif_writer
    if suffix == ".mp4":
        _imageio_ffmpeg()  # fail before drawing anything
    frames = np.unique(
        np.linspace(0, len(result.t) - 1, min(int(max_frames), len(result.t))).round().astype(int)
    )
    writer(_render(result, frames, capture_radius_of(result, capture_radius)), Path(path), int(fps))
    return path


def _imageio_ffmpeg() -> Any:
    try:
        import imageio_ffmpeg
    except ImportError as exc:
        raise ImportError(
            "writing an .mp4 needs imageio-ffmpeg: pip install setmem-pursuit[video] (or write a .gif)"
        ) from exc
    return imageio_ffmpeg


def _render(result: EpisodeResult, frames: np.ndarray, radius: float) -> Iterator[np.ndarray]:
    """RGB frames (H, W, 3) uint8, one per record in ``frames``."""
    plt = plt_()
    fig = plt.figure(figsize=_SIZE, dpi=_DPI)
    try:
        if result.evader.shape[-1] == 2:
            yield from _frames_2d(result, frames, radius, fig)
        else:
            yield from _frames_3d(result, frames, radius, fig)
    finally:
        plt.close(fig)


def _grab(fig: Any) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def _frames_2d(result: EpisodeResult, frames: np.ndarray, radius: float, fig: Any) -> Iterator[np.ndarray]:
    shots = [take_snapshot(result, int(j)) for j in frames]
    lo, hi = snapshot_frame(result, shots, radius, whole_cells=False)
    ax = fig.add_axes((0.13, 0.2, 0.84, 0.74))
    seen: dict[str, Any] = {}
    legend = None
    for s in shots:
        for child in list(ax.child_axes):  # the zoom inset of the previous frame
            child.remove()
        ax.clear()
        draw_snapshot(result, s, ax, lo, hi, radius)
        handles, labels = ax.get_legend_handles_labels()
        if legend is None or not set(labels) <= seen.keys():  # a new kind of entry: grow the legend
            seen.update({lab: h for h, lab in zip(handles, labels) if lab not in seen})
            if legend is not None:
                legend.remove()
            legend = fig.legend(
                list(seen.values()), list(seen), loc="lower center", ncol=3, fontsize=7, frameon=False
            )
        yield _grab(fig)


def _frames_3d(result: EpisodeResult, frames: np.ndarray, radius: float, fig: Any) -> Iterator[np.ndarray]:
    ax = fig.add_axes((0.0, 0.02, 0.94, 0.95), projection="3d")
    cols = colours(result.pursuers.shape[1])
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    sphere = np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)], axis=-1)
    ests = [result.estimate(int(j)).boundary_points(14) for j in frames]
    pts = [result.pursuers.reshape(-1, 3), result.evader, *(g.reshape(-1, 3) for g in ests)]
    lo, hi = frame(np.vstack(pts), pad=0.03)
    for j, G in zip(frames, ests):
        ax.clear()
        for i in range(len(cols)):
            ax.plot(
                *result.pursuers[: j + 1, i].T,
                color=cols[i],
                lw=0.8,
                label="pursuer trails" if i == 0 else None,
            )
        ax.plot(*result.evader[: j + 1].T, color="tab:red", lw=0.8, ls=":", label="evader trail")
        ax.plot_surface(*np.moveaxis(G, -1, 0), color="m", alpha=0.5, lw=0, label="estimate E(mu, Sigma)")
        S = result.evader[j] + radius * sphere
        ax.plot_wireframe(*np.moveaxis(S, -1, 0), color="tab:red", lw=0.3, alpha=0.4,
                          label=f"capture radius {radius:g} m")  # fmt: skip
        P = result.pursuers[j]
        ax.scatter(*P.T, c=cols, edgecolors="k", s=30, depthshade=False, label="pursuers")
        ax.scatter(*result.evader[j], marker="*", color="tab:red", s=90, label="evader (truth)")
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]), xlabel=XLABEL, ylabel=YLABEL)
        ax.set_zlabel(ZLABEL)
        ax.set_box_aspect((1.0, 1.0, 1.0))
        ax.set_title(f"t = {result.t[j]:g} s (3-D cell not drawn)", fontsize=9)
        ax.legend(loc="upper left", fontsize=6)
        yield _grab(fig)


def _gif_writer(frames: Iterator[np.ndarray], path: Path, fps: int) -> None:
    from PIL import Image

    images = [Image.fromarray(f) for f in frames]
    images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)


def _mp4_writer(frames: Iterator[np.ndarray], path: Path, fps: int) -> None:
    iio = _imageio_ffmpeg()
    first = next(frames)
    h, w = first.shape[:2]
    out = iio.write_frames(
        str(path), (w, h), fps=fps, codec="libx264", pix_fmt_out="yuv420p", macro_block_size=16
    )
    out.send(None)  # start the encoder
    try:
        out.send(np.ascontiguousarray(first))
        for f in frames:
            out.send(np.ascontiguousarray(f))
    finally:
        out.close()
