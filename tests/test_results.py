"""Results as data: exact JSON/NPZ round trips, tidy pandas frames, the summary object, short reprs.

Every round trip is checked array by array against the episode that
``simulate``/``run_batch`` produced (dtypes, shapes, inf and nan, and the bits
of every other float); frames against the raw arrays and quantities
recomputed from their own columns; the table against the command line's
former ``_table``, kept verbatim below.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.metadata
import json
import math
import sys

import numpy as np
import pytest

import pursuit
from pursuit import (
    EVADERS,
    AreaMinimizingPolicy,
    BatchResult,
    EpisodeResult,
    FusedFilter,
    PointVoronoiPolicy,
    PurePursuitPolicy,
    PursuitConfig,
    ScenarioSpec,
    Sensing,
    make_policy,
    random_scenario,
    random_scenarios,
    run_batch,
    simulate,
)
from pursuit.results import BatchSummary
from setmem import Ellipsoid, SetMembershipFilter

VERSION = importlib.metadata.version("setmem-pursuit")  # the installed distribution
assert pursuit.__version__ == VERSION


def _strict(text):
    """Parse as RFC 8259 JSON: a bare NaN/Infinity is an error."""

    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name}")

    return json.loads(text, parse_constant=refuse)


def assert_same_array(x, y, name):
    assert x.dtype == y.dtype and x.shape == y.shape, name
    assert np.array_equal(x, y, equal_nan=True), name
    if x.dtype.kind == "f":  # every non-nan float bit for bit (0.0 vs -0.0 included)
        ok = ~np.isnan(x)
        assert np.array_equal(x[ok].view(np.uint64), y[ok].view(np.uint64)), name


def assert_same_episode(a, b):
    for k in EpisodeResult.ARRAYS:
        assert_same_array(getattr(a, k), getattr(b, k), k)
    assert (a.captured, a.capture_time, a.meta) == (b.captured, b.capture_time, b.meta)
    assert type(b.captured) is bool and (b.capture_time is None or type(b.capture_time) is float)


def assert_same_batch(a, b):
    assert len(a.episodes) == len(b.episodes)
    for x, y in zip(a.episodes, b.episodes):
        assert_same_episode(x, y)
    assert (a.seed, a.policies, a.strategies, a.extra) == (b.seed, b.policies, b.strategies, b.extra)
    assert a.config == b.config and type(a.config) is type(b.config)


@pytest.fixture(scope="module")
def ep2():
    r = simulate(random_scenario(0), "area_max", PursuitConfig(max_steps=30), rng=1, meta={"note": "x"})
    assert r.captured and np.isnan(r.area[-1])  # the record at capture has no cell
    return r


@pytest.fixture(scope="module")
def ep2_nonfinite(ep2):
    """A copy with every kind of non-finite value and a -0.0 in the arrays."""
    arrays = {k: getattr(ep2, k).copy() for k in EpisodeResult.ARRAYS}
    arrays["area"][1], arrays["area"][2], arrays["max_eig"][0] = np.inf, -np.inf, -0.0
    arrays["area_increase"][0] = np.nan
    arrays["center"][1, 0] = np.inf
    meta = {**ep2.meta, "bound": math.inf, "list": [1.0, math.nan]}
    return EpisodeResult(**arrays, captured=False, capture_time=None, meta=meta)


@pytest.fixture(scope="module")
def ep3():
    sc = random_scenario(0, ScenarioSpec(dim=3, n_pursuers=6))
    r = simulate(sc, "random_walk", PursuitConfig(max_steps=3), rng=1)
    assert r.pursuers.shape == (4, 6, 3) and not r.captured
    return r


@pytest.fixture(scope="module")
def batch():
    # pure pursuit times out here (inf area increases): the strict-JSON case of issue 10
    b = run_batch(
        random_scenarios(2, rng=0),
        ("area_max", "random_walk"),
        ("area_min", "pure_pursuit"),
        PursuitConfig(max_steps=12),
        progress=False,
    )
    b.extra.update(scenarios=2, spec={"axis_range": [1.0, 5.0]})
    assert any(not e.captured for e in b.episodes) and any(e.captured for e in b.episodes)
    assert any(math.isinf(e.max_area_increase) for e in b.episodes)
    return b


# -- episodes -----------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ep2", "ep2_nonfinite", "ep3"])
def test_episode_json_round_trip(name, request, tmp_path):
    r = request.getfixturevalue(name)
    text = r.to_json()
    data = _strict(text)
    assert (data["format"], data["format_version"], data["version"]) == ("pursuit.EpisodeResult", 1, VERSION)
    assert_same_episode(r, EpisodeResult.from_json(text))
    path = tmp_path / "e.json"
    assert r.to_json(path) == text and path.read_text() == text
    assert_same_episode(r, EpisodeResult.from_json(path))
    assert_same_episode(r, EpisodeResult.from_json(str(path)))
    assert_same_episode(r, EpisodeResult.from_dict(json.loads(text)))


def test_non_finite_values_are_nulls_with_their_kind(ep2_nonfinite):
    data = _strict(ep2_nonfinite.to_json())
    assert data["area"][1] is None and data["area"][2] is None
    assert [1, "inf"] in data["area_nonfinite"] and [2, "-inf"] in data["area_nonfinite"]
    assert data["center_nonfinite"] == [[2, "inf"]]  # flat row-major index of center[1, 0]
    assert data["meta"]["bound"] is None and data["meta"]["bound_nonfinite"] == "inf"


@pytest.mark.parametrize("name", ["ep2", "ep2_nonfinite", "ep3"])
def test_json_text_is_that_of_the_strict_json_module(name, request, batch):
    # the exports find non-finite values with numpy; the text is the one pursuit._json writes
    r = request.getfixturevalue(name)
    head = {"format": "pursuit.EpisodeResult", "format_version": 1, "version": VERSION}
    assert r.to_json() == pursuit._json.dumps({**head, **r.to_dict()})
    assert batch.to_json() == pursuit._json.dumps(batch.to_dict())
    assert_same_episode(r, EpisodeResult.from_dict(pursuit._json.loads(r.to_json())))


@pytest.mark.parametrize("name", ["ep2", "ep2_nonfinite", "ep3"])
def test_episode_npz_round_trip(name, request, tmp_path):
    r = request.getfixturevalue(name)
    path = tmp_path / "e.npz"
    r.to_npz(path)
    assert_same_episode(r, EpisodeResult.from_npz(path))
    with np.load(path, allow_pickle=False) as z:  # arrays as arrays, the rest one strict JSON string
        assert set(z.files) == {*EpisodeResult.ARRAYS, "metadata"}
        assert_same_array(r.pursuers, z["pursuers"], "pursuers")
        meta = _strict(str(z["metadata"]))
    assert (meta["format"], meta["version"], meta["captured"]) == (
        "pursuit.EpisodeResult",
        VERSION,
        r.captured,
    )


def test_older_episode_files_still_read(ep2, tmp_path):
    # the layouts written before the header existed
    (tmp_path / "old.json").write_text(json.dumps(ep2.to_dict()))
    assert_same_episode(ep2, EpisodeResult.from_json(tmp_path / "old.json"))
    np.savez_compressed(
        tmp_path / "old.npz",
        **{k: getattr(ep2, k) for k in EpisodeResult.ARRAYS},
        captured=ep2.captured,
        capture_time=ep2.capture_time,
        meta=json.dumps(ep2.meta),
    )
    assert_same_episode(ep2, EpisodeResult.from_npz(tmp_path / "old.npz"))


def test_bad_files_are_clear_errors(ep2, batch, tmp_path):
    with pytest.raises(
        ValueError, match=r"expected a pursuit\.BatchResult export, got format 'pursuit\.Episode"
    ):
        BatchResult.from_json(ep2.to_json())
    with pytest.raises(ValueError, match=r"expected a pursuit\.EpisodeResult export"):
        EpisodeResult.from_json(batch.to_json())
    newer = {**_strict(ep2.to_json()), "format_version": 99}
    with pytest.raises(ValueError, match="format_version 99 is not readable"):
        EpisodeResult.from_json(json.dumps(newer))
    with pytest.raises(ValueError, match="not valid JSON"):
        EpisodeResult.from_json("{oops")
    with pytest.raises(ValueError, match=r"missing .*area"):
        EpisodeResult.from_json(json.dumps({k: v for k, v in _strict(ep2.to_json()).items() if k != "area"}))
    np.savez(tmp_path / "x.npz", t=np.zeros(3))
    for cls in (BatchResult, EpisodeResult):
        with pytest.raises(ValueError, match="no 'metadata' entry"):
            cls.from_npz(tmp_path / "x.npz")
    with pytest.raises(TypeError, match="a path or JSON text"):
        EpisodeResult.from_json(3)


# -- batches ------------------------------------------------------------------------
def test_batch_json_round_trip(batch, tmp_path):
    text = batch.to_json(tmp_path / "b.json")
    data = _strict(text)
    assert (data["format"], data["version"], data["seed"]) == ("pursuit.BatchResult", VERSION, 0)
    back = BatchResult.from_json(tmp_path / "b.json")
    assert isinstance(back.config, PursuitConfig)  # every part named: rebuilt
    assert_same_batch(batch, back)
    assert back.summary().to_dict() == batch.summary().to_dict()


def test_batch_npz_round_trip(batch, tmp_path):
    batch.to_npz(tmp_path / "b.npz")
    assert_same_batch(batch, BatchResult.from_npz(tmp_path / "b.npz"))
    with np.load(tmp_path / "b.npz", allow_pickle=False) as z:  # the records stacked along axis 0
        for k in ("t", "pursuers", "inside", "area_increase"):
            assert_same_array(np.concatenate([getattr(e, k) for e in batch.episodes]), z[k], k)
            assert z[f"{k}_shapes"].tolist() == [list(getattr(e, k).shape) for e in batch.episodes]
        assert len(_strict(str(z["metadata"]))["episodes"]) == len(batch.episodes)


def test_mixed_dimensions_and_empty_batches(ep2, ep3, tmp_path):
    mixed = BatchResult([ep2, ep3, ep2], PursuitConfig(), 7, ("area_min",), ("area_max", "random_walk"))
    mixed.to_npz(tmp_path / "m.npz")
    assert_same_batch(mixed, BatchResult.from_npz(tmp_path / "m.npz"))
    assert_same_batch(mixed, BatchResult.from_json(mixed.to_json()))
    empty = BatchResult([], PursuitConfig(), 0, (), ())
    empty.to_npz(tmp_path / "e.npz")
    assert_same_batch(empty, BatchResult.from_npz(tmp_path / "e.npz"))
    assert_same_batch(empty, BatchResult.from_json(empty.to_json()))


def test_config_with_objects_is_kept_as_its_labels(ep2, tmp_path):
    config = PursuitConfig(
        filter=functools.partial(SetMembershipFilter, method="trace"),
        policy=AreaMinimizingPolicy(2.0, fallback="pure_pursuit"),
        sensing=Sensing(factor=0.2),
    )
    b = BatchResult([ep2], config, 3, ("area_min",), ("area_max",))
    for back in (BatchResult.from_json(b.to_json()), _npz_round(b, tmp_path)):
        assert back.config == config.to_dict()  # a dict: the objects cannot be rebuilt from labels
        assert back.config["filter"] == "SetMembershipFilter" and back.config["sensing"]["factor"] == 0.2
        assert back.summary().to_dict() == b.summary().to_dict()
    named = PursuitConfig(filter="trace", sensing=Sensing(factor=0.2, mode="independent"), substeps=2)
    assert BatchResult.from_json(BatchResult([ep2], named, 3, (), ()).to_json()).config == named


def _npz_round(b, tmp_path):
    b.to_npz(tmp_path / "c.npz")
    return BatchResult.from_npz(tmp_path / "c.npz")


# -- pandas -------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["ep2", "ep3"])
def test_episode_frame_is_one_row_per_record(name, request):
    pytest.importorskip("pandas")
    r = request.getfixturevalue(name)
    df = r.to_pandas()
    N, d = r.pursuers.shape[1:]
    axes = "xyz"[:d]
    assert len(df) == r.steps + 1 and df["step"].tolist() == list(range(r.steps + 1))
    assert_same_array(df["t"].to_numpy(), r.t, "t")
    assert_same_array(df[f"pursuer{N - 1}_{axes[-1]}"].to_numpy(), r.pursuers[:, N - 1, d - 1], "p")
    assert_same_array(df[f"shape_x{axes[-1]}"].to_numpy(), r.shape[:, 0, d - 1], "shape")
    assert_same_array(df["inside"].to_numpy(), r.inside, "inside")
    assert df["area_increase"].iloc[:-1].tolist() == pytest.approx(r.area_increase.tolist(), nan_ok=True)
    assert np.isnan(df["area_increase"].iloc[-1])
    # the smallest distance recomputed from the frame's own position columns
    e = df[[f"evader_{a}" for a in axes]].to_numpy()
    P = np.stack([df[[f"pursuer{i}_{a}" for a in axes]].to_numpy() for i in range(N)], axis=1)
    np.testing.assert_allclose(
        np.linalg.norm(P - e[:, None], axis=2).min(axis=1), df["min_distance"], rtol=1e-14
    )
    assert {f"center_{a}" for a in axes} <= set(df.columns) and f"shape_{axes[-1] * 2}" in df.columns


def test_batch_frames(batch):
    pytest.importorskip("pandas")
    df = batch.to_pandas()
    assert len(df) == len(batch.episodes) and df["episode"].tolist() == list(range(len(batch.episodes)))
    for (pol, strat), g in df.groupby(["policy", "strategy"]):
        eps = batch.select(pol, strat)
        assert len(g) == len(eps) == 2
        assert g["captured"].tolist() == [e.captured for e in eps]
        assert g["timeout"].sum() == sum(not e.captured for e in eps)
        assert g["containment_violations"].tolist() == [int((~e.inside).sum()) for e in eps]
        assert g["steps"].tolist() == [len(e.t) - 1 for e in eps]
        times = [np.nan if e.capture_time is None else e.capture_time for e in eps]
        np.testing.assert_array_equal(g["capture_time"].to_numpy(), times)
        np.testing.assert_array_equal(g["fallback_fraction"], [e.fallback.sum() / len(e.t) for e in eps])
    assert df["scenario"].tolist() == [e.meta["scenario"] for e in batch.episodes]
    steps = batch.to_pandas(steps=True)
    assert len(steps) == sum(len(e.t) for e in batch.episodes)
    for k, e in enumerate(batch.episodes):
        rows = steps[steps["episode"] == k]
        assert set(rows["policy"]) == {e.meta["policy"]} and set(rows["strategy"]) == {e.meta["strategy"]}
        assert_same_array(rows["evader_y"].to_numpy(), e.evader[:, 1], "evader_y")


def test_to_pandas_without_pandas_says_how_to_install(ep2, batch, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    for call in (ep2.to_pandas, batch.to_pandas):
        with pytest.raises(ImportError, match=r"pip install setmem-pursuit\[pandas\]"):
            call()


# -- summary ------------------------------------------------------------------------
def _former_table(summary):
    """``pursuit.cli._table`` as it was before the table moved to ``BatchSummary.__str__``."""
    rows = [("area_min", s, v) for s, v in summary["strategies"].items()]
    rows += [(p, s, v) for p, g in summary["baselines"].items() for s, v in g.items()]
    head = (
        f"{'policy':<14}{'evader':<13}{'capture':>8}{'median t':>10}{'timeouts':>9}{'violations':>11}"
        f"{'max dA/A':>11}{'fallback':>9}"
    )
    lines = [head, "-" * len(head)]
    for pol, strat, v in rows:
        med = "-" if v["median_capture_time"] is None else f"{v['median_capture_time']:.0f}"
        inc = v["max_area_increase_between_updates"]
        inc = "-" if inc is None else f"{inc:.2e}"
        lines.append(
            f"{pol:<14}{strat:<13}{v['capture_rate']:>8.0%}{med:>10}{v['timeouts']:>9}"
            f"{v['containment_violations']:>11}{inc:>11}{v['fallback_fraction']:>9.1%}"
        )
    return "\n".join(lines)


def test_summary_object(batch):
    s = batch.summary()
    assert isinstance(s, BatchSummary)
    d = s.to_dict()
    assert set(d) == set(s) == {"strategies", "baselines", "config"} and len(s) == 3
    assert d == dict(s) == dataclasses.asdict(s) and s == batch.summary()
    assert s["strategies"]["area_max"]["episodes"] == 2 and set(s["baselines"]) == {"pure_pursuit"}
    assert d["config"] == {**batch.config.to_dict(), "seed": batch.seed, **batch.extra}
    assert str(s) == _former_table(d)
    assert "pure_pursuit  area_max" in str(s) and "inf" in str(s)
    _strict(pursuit._json.dumps(d))  # the pure-pursuit inf as strict JSON
    with pytest.raises(KeyError):
        s["nope"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.config = {}  # type: ignore[misc]
    d["config"]["seed"] = -1  # to_dict is a copy ...
    assert s["config"]["seed"] == 0
    s["config"]["wall_time_s"] = 1.5  # ... while the command line may still add to the summary
    assert s.to_dict()["config"]["wall_time_s"] == 1.5
    assert (
        repr(s)
        == "BatchSummary(policies=('area_min', 'pure_pursuit'), strategies=('area_max', 'random_walk'))"
    )


def test_uniform_results_block(batch):
    """``results.<policy>.<evader>``: counts by hand, Wilson by scipy, the bootstrap interval by hand."""
    from _results_judge import check_capture_cell

    from pursuit.results_summary import UNIFORM_KEYS, results_block

    block = results_block(batch)
    assert list(block) == list(batch.policies)
    for pol, group in block.items():
        assert list(group) == list(batch.strategies)
        for ev, v in group.items():
            eps = batch.select(pol, ev)
            times = [e.capture_time for e in eps if e.captured]
            assert list(v) == list(UNIFORM_KEYS)
            assert len(eps) == 2 and v["capture_rate"] == len(times) / 2
            check_capture_cell(v, eps)
            assert v["fallback_fraction"] == pytest.approx(np.mean(np.concatenate([e.fallback for e in eps])))
            inc = [e.max_area_increase for e in eps if not math.isnan(e.max_area_increase)]
            assert v["max_area_increase_between_updates"] == (max(inc) if inc else None)
    _strict(pursuit._json.dumps(block))


def test_summary_of_another_main_policy_labels_its_rows(batch):
    s = batch.summary(main_policy="pure_pursuit")
    assert set(s["baselines"]) == {"area_min"}
    assert str(s).splitlines()[2].startswith("pure_pursuit  area_max")


# -- plot ---------------------------------------------------------------------------
def test_plot_delegates_to_plot_batch(batch, monkeypatch):
    import pursuit.plot

    calls = []
    monkeypatch.setattr(
        pursuit.plot, "plot_batch", lambda b, ax=None, **kw: calls.append((b, ax, kw)) or "axes"
    )
    assert batch.plot(ax="A") == "axes" and calls == [(batch, "A", {})]


@pytest.mark.slow  # ~3 s of matplotlib; the delegation itself is tested above
def test_plot_draws(batch):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import pursuit.plot

    if not hasattr(pursuit.plot, "plot_batch"):
        pytest.fail("pursuit.plot.plot_batch is missing")
    out = batch.plot()
    assert out is not None
    plt.close("all")


# -- reprs --------------------------------------------------------------------------
def test_result_reprs(ep2, ep3, batch):
    assert repr(ep2) == (
        f"EpisodeResult(policy='area_min', strategy='area_max', steps={ep2.steps}, captured=True, "
        f"capture_time={ep2.capture_time!r})"
    )
    assert repr(ep3) == (
        "EpisodeResult(policy='area_min', strategy='random_walk', steps=3, captured=False, capture_time=None)"
    )
    assert repr(batch) == (
        "BatchResult(8 episodes: policies=('area_min', 'pure_pursuit'), "
        "strategies=('area_max', 'random_walk'), seed=0)"
    )
    assert len(repr(ep2)) < 120 and "array" not in repr(batch)


def _user_fallback(estimate, pursuers):
    return np.zeros_like(pursuers)


NAMESPACE = {
    "AreaMinimizingPolicy": AreaMinimizingPolicy,
    "PointVoronoiPolicy": PointVoronoiPolicy,
    "PurePursuitPolicy": PurePursuitPolicy,
    "Sensing": Sensing,
    **{cls.__name__: cls for cls in EVADERS.values()},
}


def _informed(cls):
    return bool(getattr(cls, "uses_estimate", False))


@pytest.mark.parametrize(
    "part, text",
    [
        (
            make_policy("area_min"),
            "AreaMinimizingPolicy(speed=1.0, fallback='point_voronoi', method='explicit')",
        ),
        (make_policy("point_voronoi", 2.0), "PointVoronoiPolicy(speed=2.0, on_unbounded='pure_pursuit')"),
        (make_policy("pure_pursuit"), "PurePursuitPolicy(speed=1.0)"),
        (
            AreaMinimizingPolicy(fallback=None, method="implicit"),
            "AreaMinimizingPolicy(speed=1.0, fallback=None, method='implicit')",
        ),
        (
            AreaMinimizingPolicy(2.0, speeds=[1, 3], fallback=PurePursuitPolicy(3.0)),
            "AreaMinimizingPolicy(speed=2.0, speeds=[1.0, 3.0], fallback=PurePursuitPolicy(speed=3.0), "
            "method='explicit')",
        ),
        (PointVoronoiPolicy(on_unbounded=None), "PointVoronoiPolicy(speed=1.0, on_unbounded=None)"),
        # the evaders of one parameter (those reading the estimate may show more defaults)
        *((cls(0.5), f"{cls.__name__}(speed=0.5)") for cls in EVADERS.values() if not _informed(cls)),
        (EVADERS["gap_of_mean"](0.5), "GapOfMeanEvader(speed=0.5)"),
        (EVADERS["far_edge"](0.5), "FarEdgeEvader(speed=0.5, dt=1.0)"),
    ],
)
def test_part_reprs_are_constructor_calls(part, text):
    assert repr(part) == text
    assert repr(eval(text, NAMESPACE)) == text  # and building from them gives the same part


def test_sensing_repr_rebuilds_it():
    s = Sensing(0.2, "independent", "uniform")
    assert repr(s).startswith("Sensing(factor=0.2, mode='independent', draw='uniform'")
    assert eval(repr(s), NAMESPACE) == s


def test_reprs_never_show_addresses():
    G, h = np.eye(2), np.ones(2)
    p = AreaMinimizingPolicy(fallback=_user_fallback, halfplanes=(G, h))
    assert repr(p) == (
        "AreaMinimizingPolicy(speed=1.0, fallback=<_user_fallback>, halfplanes=<G (2, 2), h (2,)>, "
        "method='explicit')"
    )
    f = FusedFilter(Ellipsoid.ball([0.0, 0.0], 2.0))
    assert repr(f) == f"FusedFilter(method='sdp', estimate={f.estimate!r})" and " at 0x" not in repr(f)
    assert " at 0x" not in repr(PursuitConfig(policy=p))
