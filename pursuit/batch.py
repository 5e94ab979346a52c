"""Batches of seeded episodes: scenarios x evader strategies x pursuer policies.

Every episode's randomness comes from its own generator,
``default_rng([seed, scenario index, strategy index])`` (the same for every
policy, so the baselines face the same noise stream), so results do not
depend on how many workers ran the batch or in which order they finished.
Any :class:`concurrent.futures.Executor` runs it: a process pool by default,
a ``dask.distributed`` client's executor (``client.get_executor()``) to use a
cluster.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import statistics
import sys
from dataclasses import dataclass, field

import numpy as np

from .evaders import EVADERS
from .scenarios import Scenario
from .simulation import EpisodeResult, PursuitConfig, simulate, with_overrides

__all__ = ["BatchResult", "EpisodeTask", "run_batch", "run_episode", "summarize"]

_STRATEGY_INDEX = {name: k for k, name in enumerate(sorted(EVADERS))}


@dataclass(frozen=True)
class EpisodeTask:
    """Everything one episode needs (picklable: sent to workers)."""

    index: int
    scenario_index: int
    scenario: Scenario
    strategy: str
    config: PursuitConfig
    seed: int

    def rng(self):
        return np.random.default_rng(
            [int(self.seed), int(self.scenario_index), _STRATEGY_INDEX[self.strategy]]
        )


def run_episode(task):
    """Run one :class:`EpisodeTask` (a top-level function, so process pools can call it)."""
    meta = {"scenario": task.scenario_index, "seed": task.seed}
    return task.index, simulate(task.scenario, task.strategy, task.config, rng=task.rng(), meta=meta)


def _progress(total, enabled, desc):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:  # a plain counter on stderr
        return _PlainProgress(total, desc)
    return tqdm(total=total, desc=desc, unit="episode", file=sys.stderr)


class _PlainProgress:
    def __init__(self, total, desc):
        self.total, self.n, self.desc = total, 0, desc

    def update(self, k=1):
        self.n += k
        if self.n == self.total or self.n % max(1, self.total // 20) == 0:
            print(f"{self.desc}: {self.n}/{self.total}", file=sys.stderr)

    def close(self):
        pass


@dataclass
class BatchResult:
    """Episodes of a batch, in task order, with the settings that made them."""

    episodes: list
    config: PursuitConfig
    seed: int
    policies: tuple
    strategies: tuple
    extra: dict = field(default_factory=dict)

    def select(self, policy=None, strategy=None):
        """Episodes of one policy and/or strategy."""
        return [
            e
            for e in self.episodes
            if (policy is None or e.meta["policy"] == policy)
            and (strategy is None or e.meta["strategy"] == strategy)
        ]

    def summary(self, main_policy="area_min"):
        """The ``summary.json`` content: main policy per strategy, baselines, config."""
        out = {
            "strategies": {},
            "baselines": {},
            "config": {**self.config.to_dict(), "seed": self.seed, **self.extra},
        }
        for pol in self.policies:
            group = {s: summarize(self.select(pol, s)) for s in self.strategies}
            if pol == main_policy:
                out["strategies"] = group
            else:
                out["baselines"][pol] = group
        return out


def summarize(episodes):
    """Aggregate statistics of a list of :class:`EpisodeResult`."""
    n = len(episodes)
    times = [e.capture_time for e in episodes if e.captured]
    incs = [e.max_area_increase for e in episodes]
    incs = [x for x in incs if not math.isnan(x)]
    return {
        "episodes": n,
        "captured": len(times),
        "capture_rate": len(times) / n if n else float("nan"),
        "median_capture_time": statistics.median(times) if times else None,
        "timeouts": n - len(times),
        "containment_violations": int(sum(e.containment_violations for e in episodes)),
        "max_area_increase_between_updates": max(incs) if incs else None,
        # share of pursuer decisions taken by the fallback (cell undefined or unbounded)
        "fallback_fraction": float(np.mean(np.concatenate([e.fallback for e in episodes]))) if n else None,
    }


def run_batch(
    scenarios,
    strategies=("area_max", "largest_gap", "random_walk"),
    policies=("area_min",),
    config=None,
    seed=0,
    executor=None,
    workers=1,
    progress=True,
):
    """Run every (scenario, strategy, policy) episode.

    Parameters
    ----------
    scenarios : list of Scenario
    strategies : sequence of str
        Evader strategy names.
    policies : sequence of str
        Pursuer policy names; each episode uses ``config`` with its policy.
    config : PursuitConfig, optional
    seed : int
        Root seed of the per-episode generators.
    executor : concurrent.futures.Executor, optional
        Runs the episodes (kept open: the caller owns it).  Default: a process
        pool of ``workers`` processes, or in-process when ``workers == 1``.
    workers : int
    progress : bool
        Show a progress bar (tqdm) on stderr.

    Returns
    -------
    BatchResult
    """
    config = PursuitConfig() if config is None else config
    for s in strategies:
        if s not in EVADERS:
            raise ValueError(f"unknown evader strategy {s!r}; choose from {sorted(EVADERS)}")
    tasks = []
    for pol in policies:
        cfg = with_overrides(config, policy=pol)
        for k, sc in enumerate(scenarios):
            for s in strategies:
                tasks.append(EpisodeTask(len(tasks), k, sc, s, cfg, int(seed)))
    bar = _progress(len(tasks), progress, "episodes")
    results = [None] * len(tasks)
    own = None
    if executor is None and workers > 1:
        executor = own = cf.ProcessPoolExecutor(max_workers=workers)
    try:
        if executor is None:
            for t in tasks:
                i, r = run_episode(t)
                results[i] = r
                bar and bar.update(1)
        else:
            futures = [executor.submit(run_episode, t) for t in tasks]
            for fut in cf.as_completed(futures):
                i, r = fut.result()
                results[i] = r
                bar and bar.update(1)
    finally:
        if own is not None:
            own.shutdown()
        bar and bar.close()
    return BatchResult(results, config, int(seed), tuple(policies), tuple(strategies))


def episodes_equal(a, b):
    """True when two episode results have identical recorded arrays and outcome."""
    if not isinstance(a, EpisodeResult) or not isinstance(b, EpisodeResult):
        return False
    same = all(np.array_equal(getattr(a, k), getattr(b, k), equal_nan=True) for k in EpisodeResult._ARRAYS)
    return same and a.captured == b.captured and a.capture_time == b.capture_time
