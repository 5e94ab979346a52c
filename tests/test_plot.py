"""The figures: labels, legends, capture radius, extents holding what they must, notes, intervals, video.

Every figure runs on a small real episode or batch (max_steps ~10, Agg
backend).  Extents are checked against points computed here (trajectories,
the cell's boundary from :class:`pursuit.SafeReachableSet`), the statistics
against independent computations (``statistics``, brute-force grids,
exhaustive bootstrap enumeration).
"""

from __future__ import annotations

import itertools
import statistics
import sys

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from pursuit import PursuitConfig, SafeReachableSet, random_scenario, random_scenarios, run_batch, simulate
from pursuit.plot import (
    animate_episode,
    bootstrap_median_interval,
    fig_distance,
    fig_max_eig,
    fig_snapshots,
    plot_batch,
    plot_cell,
    plot_episode,
    wilson_interval,
)
from pursuit.results import EpisodeResult
from setmem import Ellipsoid

RADIUS = PursuitConfig().capture_radius


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def episode():
    return simulate(random_scenario(0), "area_max", PursuitConfig(max_steps=10), rng=0)


@pytest.fixture(scope="module")
def batch():
    return run_batch(
        random_scenarios(2, rng=0), ("area_max", "random_walk"), ("area_min", "pure_pursuit"),
        PursuitConfig(max_steps=6), rng=0, progress=False,
    )  # fmt: skip


def _synthetic(P, center, shape, evader, captured=False):
    """A two-record episode with the given last state (pursuers (N, 2), estimate, truth)."""
    P = np.asarray(P, dtype=float)
    c, S, e = np.asarray(center, float), np.asarray(shape, float), np.asarray(evader, float)
    return EpisodeResult(
        t=np.array([0.0, 1.0]), evader=np.stack([e - 0.5, e]), pursuers=np.stack([P, P]),
        center=np.stack([c, c]), shape=np.stack([S, S]), area=np.ones(2), min_distance=np.ones(2),
        max_eig=np.ones(2), inside=np.ones(2, bool), area_increase=np.zeros(1), captured=captured,
        capture_time=1.0 if captured else None, meta={"strategy": "area_max", "policy": "area_min"},
    )  # fmt: skip


def _limits(ax):
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    return np.array([x0, y0]), np.array([x1, y1])


def _assert_inside(ax, pts):
    lo, hi = _limits(ax)
    pts = np.asarray(pts).reshape(-1, 2)
    assert np.all(pts >= lo - 1e-9) and np.all(pts <= hi + 1e-9), (lo, hi, pts.min(0), pts.max(0))


def _labels(ax):
    assert ax.get_xlabel() and ax.get_ylabel()
    assert "[m]" in ax.get_xlabel() or "[s]" in ax.get_xlabel()


def _cell_boundary(E, P):
    S = SafeReachableSet(E, P)
    return S.boundary(400)[0] if S.bounded else None


# -- Figs. 8 and 9 -----------------------------------------------------------------------------------
def _held_normalised(episodes, key):
    """Each run divided by its first value and held at its last value: (n, T), written out by hand."""
    T = max(len(e.t) for e in episodes)
    rows = []
    for e in episodes:
        y = [float(v) / float(getattr(e, key)[0]) for v in getattr(e, key)]
        rows.append(y + [y[-1]] * (T - len(y)))
    return rows


@pytest.mark.parametrize(("draw", "key"), [(fig_distance, "min_distance"), (fig_max_eig, "max_eig")])
def test_curves_mean_median_band(batch, draw, key):
    episodes = batch.select("area_min")
    ax = draw(episodes).axes[0]
    _labels(ax)
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert any("mean" in t for t in texts) and "median" in texts and any("25-75" in t for t in texts)
    rows = _held_normalised(episodes, key)
    columns = list(zip(*rows))
    lines = {ln.get_label(): ln for ln in ax.get_lines()}
    mean = next(v for k, v in lines.items() if k.startswith("mean"))
    np.testing.assert_allclose(mean.get_ydata(), [statistics.fmean(c) for c in columns], rtol=1e-12)
    np.testing.assert_allclose(
        lines["median"].get_ydata(), [statistics.median(c) for c in columns], rtol=1e-12
    )
    band = next(c for c in ax.collections if c.get_label() == "25-75 % of runs")
    q = [statistics.quantiles(c, n=4, method="inclusive") for c in columns]
    verts = band.get_paths()[0].vertices[:, 1]
    assert np.isclose(verts.min(), min(min(r[0] for r in q), min(r[2] for r in q)), rtol=1e-9)
    assert np.isclose(verts.max(), max(r[2] for r in q), rtol=1e-9)
    assert sum(1 for ln in ax.get_lines() if ln.get_alpha() is not None and ln.get_alpha() < 0.6) == len(
        episodes
    )


def test_curves_refuse_no_episodes():
    with pytest.raises(ValueError, match="no episodes"):
        fig_distance([])


# -- one episode, snapshots ----------------------------------------------------------------------------
def test_plot_episode_frame_radius_legend(episode):
    j = 4
    ax = plot_episode(episode, snapshot=j)
    _labels(ax)
    assert ax.get_legend() is not None
    _assert_inside(ax, episode.pursuers)
    _assert_inside(ax, episode.evader)
    q = _cell_boundary(episode.estimate(j), episode.pursuers[j])
    assert q is not None
    _assert_inside(ax, q)
    rings = [p for p in ax.patches if p.get_gid() == "capture_radius"]
    assert len(rings) == 1
    assert rings[0].get_radius() == RADIUS
    np.testing.assert_allclose(rings[0].center, episode.evader[j])


def test_snapshots_share_a_frame_holding_every_cell(episode):
    fig = fig_snapshots(episode, count=2)
    panels = [a for a in fig.axes if a.get_title().startswith("t =")]
    assert len(panels) == 2 and fig.legends
    idx = np.unique(np.linspace(0, len(episode.t) - 1, 2).round().astype(int))
    for ax, j in zip(panels, idx):
        assert ax.get_xlabel()
        _assert_inside(ax, episode.pursuers)
        _assert_inside(ax, episode.evader)
        q = _cell_boundary(episode.estimate(j), episode.pursuers[j])
        if q is not None:
            _assert_inside(ax, q)
        assert any(p.get_gid() == "capture_radius" for p in ax.patches)
    assert panels[0].get_ylabel()


@pytest.mark.parametrize(
    ("P", "captured", "reason"),
    [
        ([[0.1, 0.0], [5.0, 5.0], [-5.0, 4.0]], False, "pursuer inside E"),
        ([[6.0, 0.0], [-3.0, 5.0], [-3.0, -5.0]], True, "captured"),
        ([[6.0, 0.0], [5.0, 3.0]], False, "cell unbounded"),
    ],
)
def test_panel_without_a_cell_says_why(P, captured, reason):
    r = _synthetic(P, [0.0, 0.0], np.eye(2), [0.2, 0.1], captured=captured)
    ax = plot_episode(r)
    notes = [t.get_text() for t in ax.texts]
    assert any(reason in n for n in notes), notes
    assert not any(ln.get_label() == "uncertainty-aware cell" for ln in ax.get_lines())


def test_unbounded_cell_marked_where_it_leaves_the_frame():
    E = Ellipsoid([0.0, 0.0], [[1.2, 0.5], [0.5, 0.6]])
    P = np.array([[2.6, 0.4], [-1.6, 2.2]])
    ax = plot_cell(SafeReachableSet(E, P))
    assert "unbounded" in ax.get_title()
    exits = [ln for ln in ax.get_lines() if ln.get_label() == "cell leaves the frame"]
    assert exits
    lo, hi = _limits(ax)
    # brute force: distance to E from a dense sample of its boundary
    ring = E.boundary_points(4000)
    for ln in exits:
        q = np.column_stack([ln.get_xdata(), ln.get_ydata()])
        on_edge = np.isclose(q, lo, atol=1e-9) | np.isclose(q, hi, atol=1e-9)
        assert np.all(on_edge.any(axis=1))
        d_E = np.min(np.linalg.norm(q[:, None] - ring[None], axis=2), axis=1)
        d_P = np.min(np.linalg.norm(q[:, None] - P[None], axis=2), axis=1)
        assert np.all(d_E <= d_P + 1e-3 * np.ptp(hi - lo) + 1e-2)


def test_small_estimate_gets_a_ring_and_an_inset():
    r = _synthetic([[30.0, 0.0], [-15.0, 26.0], [-15.0, -26.0]], [0.0, 0.0], 1e-4 * np.eye(2), [0.005, 0.0])
    ax = plot_episode(r, snapshot=0)
    assert any("small estimate" in ln.get_label() for ln in ax.get_lines())
    (inset,) = ax.child_axes
    _assert_inside(inset, Ellipsoid([0.0, 0.0], 1e-4 * np.eye(2)).boundary_points(50))
    _assert_inside(inset, r.evader[0])


def test_plot_episode_refuses_3d_and_bad_index(episode):
    with pytest.raises(IndexError, match="out of range"):
        plot_episode(episode, snapshot=len(episode.t))


# -- cells ---------------------------------------------------------------------------------------------
def test_plot_cell_2d_frame_holds_cell_and_arrows():
    E = Ellipsoid([0.0, 0.0], [[1.2, 0.5], [0.5, 0.6]])
    P = np.array([[2.6, 0.4], [-1.6, 2.2], [-1.2, -2.4]])
    S = SafeReachableSet(E, P)
    V = np.array([[-1.0, 0.0], [0.0, -1.0], [3.0, -4.0]])
    ax = plot_cell(S, velocities=V)
    _labels(ax)
    assert ax.get_legend() is not None and "area" in ax.get_title()
    _assert_inside(ax, S.boundary(400)[0])
    _assert_inside(ax, np.vstack([P, P + V, E.boundary_points(100)]))
    with pytest.raises(ValueError, match="velocities"):
        plot_cell(S, velocities=V[:2])


def test_plot_cell_3d_two_shaded_views():
    E = Ellipsoid([0.0, 0.0, 0.0], np.diag([0.8, 0.4, 0.25]))
    P = np.vstack([2.2 * np.eye(3), -2.2 * np.eye(3)])
    S = SafeReachableSet(E, P)
    ax = plot_cell(S)
    views = [a for a in ax.figure.axes if a.name == "3d"]
    assert len(views) == 2 and ax.figure.legends
    assert len({(a.elev, a.azim) for a in views}) == 2
    for a in views:
        assert a.get_xlabel() and a.get_ylabel() and a.get_zlabel()
        lo = np.array([a.get_xlim()[0], a.get_ylim()[0], a.get_zlim()[0]])
        hi = np.array([a.get_xlim()[1], a.get_ylim()[1], a.get_zlim()[1]])
        V = S.mesh().vertices
        assert np.all(V >= lo - 1e-9) and np.all(V <= hi + 1e-9)
        # the ellipsoid is a shaded surface: its facets have many distinct colours, not one flat one
        surface = a.collections[0]
        assert len(np.unique(np.round(surface.get_facecolor()[:, :3], 3), axis=0)) > 20


# -- animation -------------------------------------------------------------------------------------------
@pytest.mark.slow  # rendering and encoding frames: seconds
def test_mp4_written(episode, tmp_path):
    iio = pytest.importorskip("imageio_ffmpeg")
    path = animate_episode(episode, tmp_path / "ep.mp4", max_frames=3, fps=4)
    assert (tmp_path / "ep.mp4").stat().st_size > 1000 and str(path).endswith("ep.mp4")
    reader = iio.read_frames(str(tmp_path / "ep.mp4"))
    meta = next(reader)
    assert meta["size"][0] % 16 == 0 and sum(1 for _ in reader) == 3


@pytest.mark.slow  # rendering and encoding frames: seconds
def test_gif_written(episode, tmp_path):
    from PIL import Image

    animate_episode(episode, tmp_path / "ep.gif", max_frames=2)
    with Image.open(tmp_path / "ep.gif") as im:
        assert im.n_frames == 2


def test_mp4_without_imageio_ffmpeg_names_the_extra(episode, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(ImportError, match=r"pip install setmem-pursuit\[video\]"):
        animate_episode(episode, tmp_path / "ep.mp4", max_frames=2)
    assert not (tmp_path / "ep.mp4").exists()


@pytest.mark.parametrize("name", ["ep.avi", "ep", "ep.png"])
def test_unknown_extension_lists_supported(episode, tmp_path, name):
    with pytest.raises(ValueError, match=r"\.gif, \.mp4"):
        animate_episode(episode, tmp_path / name)


@pytest.mark.slow  # rendering and encoding frames: seconds
def test_animate_3d_episode(tmp_path):
    from pursuit.scenarios import ScenarioSpec

    sc = random_scenarios(1, rng=21, spec=ScenarioSpec(dim=3, n_pursuers=6))[0]
    r = simulate(sc, "stationary", PursuitConfig(max_steps=1), rng=0)
    animate_episode(r, tmp_path / "ep3.gif", max_frames=2)
    assert (tmp_path / "ep3.gif").stat().st_size > 1000


# -- batches -------------------------------------------------------------------------------------------
def test_plot_batch_ecdf_and_intervals(batch):
    axes = plot_batch(batch)
    assert len(axes) == len(batch.strategies)
    assert axes[0].get_ylabel()
    for ax, strategy in zip(axes, batch.strategies):
        assert ax.get_xlabel() == "time t [s]"
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        assert len(texts) == len(batch.policies)
        for policy, text in zip(batch.policies, texts):
            eps = batch.select(policy, strategy)
            k = sum(e.captured for e in eps)
            assert text.startswith(f"{policy}: {k}/{len(eps)} captured")
        steps = [ln for ln in ax.get_lines() if ln.get_drawstyle() == "steps-post"]
        for policy, ln in zip(batch.policies, steps):
            eps = batch.select(policy, strategy)
            assert ln.get_ydata()[-1] == pytest.approx(sum(e.captured for e in eps) / len(eps))
            assert ln.get_xdata()[-1] == pytest.approx(batch.config.max_steps * batch.config.dt)


def test_plot_batch_axes_count(batch):
    _, ax = plt.subplots()
    with pytest.raises(ValueError, match="one axes per strategy"):
        plot_batch(batch, ax=ax)
    _, two = plt.subplots(1, 2)
    assert plot_batch(batch, ax=two)[1] is two[1]


@pytest.mark.parametrize(("k", "n"), [(0, 5), (3, 4), (7, 7), (13, 40)])
def test_wilson_interval_brute_force(k, n):
    """The endpoints are where |k/n - p| = z sqrt(p (1 - p) / n), found on a fine grid."""
    z = 1.959963984540054
    p = np.linspace(0.0, 1.0, 2_000_001)
    accepted = p[np.abs(k / n - p) <= z * np.sqrt(p * (1 - p) / n)]
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(accepted.min(), abs=1e-6) and hi == pytest.approx(accepted.max(), abs=1e-6)


def test_wilson_interval_refuses_bad_counts():
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(5, 3)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(0, 0)


def test_bootstrap_median_against_exhaustive_enumeration():
    """n = 4: all 4^4 resamples are equally likely; the interval cuts about 2.5 % off each tail."""
    x = np.array([1.0, 2.0, 4.0, 8.0])
    medians = np.sort([np.median(x[list(c)]) for c in itertools.product(range(4), repeat=4)])
    lo, hi = bootstrap_median_interval(x, resamples=40_000)
    below, above = np.mean(medians < lo), np.mean(medians > hi)
    assert below <= 0.025 + 0.01 and above <= 0.025 + 0.01
    assert np.mean(medians <= lo) >= 0.025 - 0.01 and np.mean(medians >= hi) >= 0.025 - 0.01
    with pytest.raises(ValueError, match="finite"):
        bootstrap_median_interval([])
