"""Batches of seeded episodes: scenarios x evader strategies x pursuer policies.

Every episode's randomness comes from its own generator,
``default_rng([root, scenario index, strategy_key(strategy label)])`` (the
same for every policy, so the baselines face the same noise stream), so
results do not depend on how many workers ran the batch, in which order
they finished, or which other strategies the batch holds.  Any
:class:`concurrent.futures.Executor` runs it: a process pool by default, a
``dask.distributed`` client's executor (``client.get_executor()``) to use a
cluster.  Strategy and policy objects are pickled to the workers: define
their classes in an importable module.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import sys
from collections.abc import Sequence
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np
from tqdm.auto import tqdm

from ._vocabulary import RngLike, label_of, root_seed
from .evaders import as_evader
from .protocols import Evader, Policy
from .results import BatchResult, EpisodeResult
from .scenarios import Scenario
from .simulation import PursuitConfig, simulate

__all__ = ["LEGACY_STRATEGY_KEYS", "EpisodeTask", "run_batch", "run_episode", "strategy_key"]

#: Keys of the five original strategies, frozen: they were the strategies' positions in the
#: sorted registry, and every published number depends on them.
LEGACY_STRATEGY_KEYS = MappingProxyType(
    {"area_max": 0, "largest_gap": 1, "random_walk": 2, "stationary": 3, "straight_line": 4}
)


def strategy_key(name: str) -> int:
    """The seed component of a strategy, from its label alone.

    The frozen :data:`LEGACY_STRATEGY_KEYS` for the original five; for any
    other name the first 8 bytes of ``sha256(name)`` as a big-endian
    integer, a stable key that adding or removing other strategies never
    changes (and that equals a legacy key 0..4 with probability ~2^-62).
    """
    if name in LEGACY_STRATEGY_KEYS:
        return LEGACY_STRATEGY_KEYS[name]
    return int.from_bytes(hashlib.sha256(name.encode("utf-8")).digest()[:8], "big")


@dataclass(frozen=True)
class EpisodeTask:
    """Everything one episode needs (picklable: sent to workers)."""

    index: int
    scenario_index: int
    scenario: Scenario
    strategy: str | Evader
    config: PursuitConfig
    seed: int

    def generator(self) -> np.random.Generator:
        """The episode's own generator (module doc)."""
        key = strategy_key(label_of(self.strategy))
        return np.random.default_rng([int(self.seed), int(self.scenario_index), key])


def run_episode(task: EpisodeTask) -> tuple[int, EpisodeResult]:
    """Run one :class:`EpisodeTask` (a top-level function, so process pools can call it)."""
    meta = {"scenario": task.scenario_index, "seed": task.seed}
    result = simulate(task.scenario, task.strategy, task.config, rng=task.generator(), meta=meta)
    return task.index, result


def _distinct_labels(parts: Sequence[Any], what: str) -> tuple[str, ...]:
    labels = tuple(label_of(p) for p in parts)
    if len(set(labels)) != len(labels):
        raise ValueError(f"the {what} must have distinct labels (their name or class name), got {labels}")
    return labels


def _tasks(
    scenarios: Sequence[Scenario],
    strategies: Sequence[str | Evader],
    policies: Sequence[str | Policy],
    config: PursuitConfig,
    seed: int,
) -> list[EpisodeTask]:
    """The episodes in task order: policy-major, then scenario, then strategy."""
    tasks: list[EpisodeTask] = []
    for pol in policies:
        cfg = replace(config, policy=pol)
        for k, sc in enumerate(scenarios):
            for s in strategies:
                tasks.append(EpisodeTask(len(tasks), k, sc, s, cfg, seed))
    return tasks


def _run_tasks(tasks: list[EpisodeTask], executor: cf.Executor | None, bar: Any) -> list[EpisodeResult]:
    """Results in task order, run in-process (``executor`` None) or on ``executor``."""
    results: list[EpisodeResult | None] = [None] * len(tasks)
    if executor is None:
        done: Any = (run_episode(t) for t in tasks)
    else:
        done = (fut.result() for fut in cf.as_completed([executor.submit(run_episode, t) for t in tasks]))
    for i, r in done:
        results[i] = r
        bar.update(1)
    return [r for r in results if r is not None]


def run_batch(
    scenarios: Sequence[Scenario],
    strategies: Sequence[str | Evader] = ("area_max", "largest_gap", "random_walk"),
    policies: Sequence[str | Policy] = ("area_min",),
    config: PursuitConfig | None = None,
    *,
    rng: RngLike = 0,
    executor: cf.Executor | None = None,
    workers: int = 1,
    progress: bool = True,
) -> BatchResult:
    """Run every (scenario, strategy, policy) episode.

    Parameters
    ----------
    scenarios : list of Scenario
    strategies : sequence of str or Evader
        Evader strategy names or evader objects, with distinct labels.
    policies : sequence of str or Policy
        Pursuer policy names or policy objects, with distinct labels; each
        episode uses ``config`` with its policy.
    config : PursuitConfig, optional
    rng : int or numpy.random.Generator
        The root seed of the per-episode generators, or a generator from
        which one root seed is drawn (:func:`pursuit._vocabulary.root_seed`).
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
        as_evader(s, config.evader_speed)  # unknown names and non-callables fail here, not in a worker
    strategy_labels = _distinct_labels(strategies, "strategies")
    policy_labels = _distinct_labels(policies, "policies")
    seed = root_seed(rng)
    tasks = _tasks(scenarios, strategies, policies, config, seed)
    own = cf.ProcessPoolExecutor(max_workers=workers) if executor is None and workers > 1 else None
    bar = tqdm(total=len(tasks), desc="episodes", unit="episode", file=sys.stderr, disable=not progress)
    try:
        results = _run_tasks(tasks, executor or own, bar)
    finally:
        if own is not None:
            own.shutdown()
        bar.close()
    return BatchResult(results, config, seed, policy_labels, strategy_labels)
