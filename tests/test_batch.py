"""Tests of batch runs (pursuit.batch): executor independence and the summary statistics.

The same small batch (3 scenarios x 2 strategies, 40 steps) runs in-process,
in a process pool and on a dask.distributed LocalCluster; every recorded array
must be identical.  The summary is recomputed here from the episodes' raw
arrays.
"""

import concurrent.futures as cf

import numpy as np
import pytest

from pursuit.batch import run_batch
from pursuit.scenarios import random_scenarios
from pursuit.simulation import EpisodeResult, PursuitConfig

SCENARIOS = random_scenarios(3, seed=13)
STRATEGIES = ("area_max", "random_walk")
CONFIG = PursuitConfig(max_steps=40)
SEED = 5


def run(**kw):
    return run_batch(SCENARIOS, STRATEGIES, ("area_min",), CONFIG, seed=SEED, progress=False, **kw)


def assert_same_batches(a, b):
    assert len(a.episodes) == len(b.episodes) == len(SCENARIOS) * len(STRATEGIES)
    for x, y in zip(a.episodes, b.episodes):
        assert isinstance(y, EpisodeResult)
        for k in EpisodeResult._ARRAYS:
            assert np.array_equal(getattr(x, k), getattr(y, k), equal_nan=True), k
        assert x.captured == y.captured and x.capture_time == y.capture_time
        assert x.meta == y.meta


@pytest.fixture(scope="module")
def serial():
    return run(workers=1)


def test_task_order_and_labels(serial):
    labels = [(e.meta["scenario"], e.meta["strategy"], e.meta["policy"]) for e in serial.episodes]
    assert labels == [(k, s, "area_min") for k in range(len(SCENARIOS)) for s in STRATEGIES]
    for e in serial.episodes:
        np.testing.assert_array_equal(e.evader[0], SCENARIOS[e.meta["scenario"]].evader)
        np.testing.assert_array_equal(e.pursuers[0], SCENARIOS[e.meta["scenario"]].pursuers)


def test_process_pool_gives_identical_results(serial):
    with cf.ProcessPoolExecutor(2) as pool:
        pooled = run(executor=pool)
    assert_same_batches(serial, pooled)


def test_internal_pool_gives_identical_results(serial):
    assert_same_batches(serial, run(workers=2))


def test_results_do_not_depend_on_batch_composition(serial):
    # an episode's noise stream depends on (seed, scenario, strategy) only
    alone = run_batch(SCENARIOS[:2], ("random_walk",), ("area_min",), CONFIG, seed=SEED, progress=False)
    ref = [e for e in serial.episodes if e.meta["strategy"] == "random_walk"][:2]
    for x, y in zip(ref, alone.episodes):
        for k in EpisodeResult._ARRAYS:
            assert np.array_equal(getattr(x, k), getattr(y, k), equal_nan=True), k
    other_seed = run_batch(
        SCENARIOS[:1], ("random_walk",), ("area_min",), CONFIG, seed=SEED + 1, progress=False
    )
    assert not np.array_equal(other_seed.episodes[0].evader[:5], ref[0].evader[:5])


def test_dask_cluster_gives_identical_results(serial):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        dasked = run(executor=client.get_executor())
    assert_same_batches(serial, dasked)


def expected_summary(episodes, cfg):
    """The summary statistics recomputed from the raw arrays."""
    n = len(episodes)
    captured = [bool(e.min_distance[-1] <= cfg.capture_radius) for e in episodes]
    times = [e.t[-1] for e, c in zip(episodes, captured) if c]
    incs = np.concatenate([e.area_increase for e in episodes])
    incs = incs[~np.isnan(incs)]
    return {
        "episodes": n,
        "captured": sum(captured),
        "capture_rate": sum(captured) / n,
        "median_capture_time": float(np.median(times)) if times else None,
        "timeouts": sum(1 for e, c in zip(episodes, captured) if not c and e.steps == cfg.max_steps),
        "containment_violations": int(sum(np.sum(~e.inside) for e in episodes)),
        "max_area_increase_between_updates": float(np.max(incs)) if incs.size else None,
        "fallback_fraction": float(
            sum(np.sum(e.fallback) for e in episodes) / sum(len(e.fallback) for e in episodes)
        ),
    }


def test_summary_recomputed():
    cfg = PursuitConfig(max_steps=20)
    batch = run_batch(SCENARIOS[:2], STRATEGIES, ("area_min", "pure_pursuit"), cfg, seed=SEED, progress=False)
    s = batch.summary()
    assert set(s) == {"strategies", "baselines", "config"}
    assert set(s["strategies"]) == set(STRATEGIES)
    assert set(s["baselines"]) == {"pure_pursuit"} and set(s["baselines"]["pure_pursuit"]) == set(STRATEGIES)
    assert s["config"]["seed"] == SEED and s["config"]["max_steps"] == 20
    n_captured = n_timeouts = 0
    for pol, group in (("area_min", s["strategies"]), ("pure_pursuit", s["baselines"]["pure_pursuit"])):
        for strat in STRATEGIES:
            eps = [e for e in batch.episodes if e.meta["policy"] == pol and e.meta["strategy"] == strat]
            assert len(eps) == 2
            exp = expected_summary(eps, cfg)
            got = group[strat]
            assert set(got) == set(exp)
            for k, v in exp.items():
                if isinstance(v, float):
                    assert got[k] == pytest.approx(v, rel=1e-12), (pol, strat, k)
                else:
                    assert got[k] == v, (pol, strat, k)
            n_captured += exp["captured"]
            n_timeouts += exp["timeouts"]
    # both outcomes occur, so both branches of the statistics are exercised
    assert n_captured > 0 and n_timeouts > 0


def test_unknown_strategy_raises():
    with pytest.raises(ValueError):
        run_batch(SCENARIOS[:1], ("teleport",), progress=False)
