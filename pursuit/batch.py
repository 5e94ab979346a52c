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

Progress goes to a tqdm bar when stderr is a terminal (or a notebook), and
otherwise to the ``pursuit.batch`` logger, one INFO line per tenth of the
batch.  Ctrl-C (``KeyboardInterrupt``) cancels the episodes not yet started,
stops the batch's own worker processes, and raises :class:`BatchInterrupted`
carrying the episodes that finished.
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import logging
import math
import signal
import sys
import time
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

__all__ = [
    "LEGACY_STRATEGY_KEYS",
    "BatchInterrupted",
    "EpisodeTask",
    "run_batch",
    "run_episode",
    "strategy_key",
]

log = logging.getLogger(__name__)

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


class BatchInterrupted(KeyboardInterrupt):
    """A batch stopped by Ctrl-C; :attr:`result` holds the episodes that finished.

    A ``KeyboardInterrupt``, so code that does not know it still stops.

    Attributes
    ----------
    result : BatchResult
        The finished episodes in task order (a subset of the batch).
    total : int
        The number of episodes the batch had.
    """

    def __init__(self, result: BatchResult, total: int) -> None:
        super().__init__(f"batch interrupted: {len(result.episodes)} of {total} episodes finished")
        self.result = result
        self.total = total


class _Progress:
    """A tqdm bar on a terminal or notebook; elsewhere one log line per ~10 % (no carriage returns)."""

    def __init__(self, total: int, enabled: bool) -> None:
        interactive = sys.stderr.isatty() or "ipykernel" in sys.modules
        self.bar = (
            tqdm(total=total, desc="episodes", unit="episode", file=sys.stderr)
            if enabled and interactive
            else None
        )
        self.log = enabled and not interactive
        self.total, self.done, self.t0 = total, 0, time.perf_counter()
        self.every = max(1, math.ceil(total / 10))

    def update(self) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        elif self.log and (self.done % self.every == 0 or self.done == self.total):
            log.info(
                "episodes: %d/%d (%.0f %%) after %.1f s",
                self.done, self.total, 100.0 * self.done / self.total, time.perf_counter() - self.t0,
            )  # fmt: skip

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the parent's to handle (it cancels and stops the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _stop_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Stop a pool's processes now, running episodes included (they are discarded)."""
    terminate = getattr(pool, "terminate_workers", None)  # Python >= 3.14 (shuts down as well)
    if terminate is not None:
        terminate()
        return
    # older versions: the processes the pool holds (read before shutdown, which drops them)
    procs = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        proc.terminate()


def _run_tasks(
    tasks: list[EpisodeTask], executor: cf.Executor | None, progress: _Progress, cancel: bool = True
) -> list[EpisodeResult | None]:
    """Results in task order, run in-process (``executor`` None) or on ``executor``.

    On ``KeyboardInterrupt`` the pending futures are cancelled and the
    partial list (``None`` where unfinished) travels on the exception as
    ``exc.partial``.
    """
    results: list[EpisodeResult | None] = [None] * len(tasks)
    futures: list[cf.Future[tuple[int, EpisodeResult]]] = []
    try:
        if executor is None:
            for t in tasks:
                i, r = run_episode(t)
                results[i] = r
                progress.update()
        else:
            futures = [executor.submit(run_episode, t) for t in tasks]
            for fut in cf.as_completed(futures):
                i, r = fut.result()
                results[i] = r
                progress.update()
    except KeyboardInterrupt as exc:
        # the caller's executor: cancel what has not started.  Our own pool is shut down by the
        # caller instead (cancelling its futures from this thread races its manager thread)
        for fut in futures if cancel else ():
            fut.cancel()
        for fut in futures:  # keep what finished while the interrupt was handled
            if fut.done() and not fut.cancelled() and fut.exception() is None:
                i, r = fut.result()
                results[i] = r
        exc.partial = results  # type: ignore[attr-defined]
        raise
    return results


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
        Report progress: a tqdm bar on a terminal, else ``pursuit.batch``
        log lines (module doc).

    Returns
    -------
    BatchResult

    Raises
    ------
    BatchInterrupted
        On Ctrl-C, with the episodes that finished (module doc).
    """
    config = PursuitConfig() if config is None else config
    for s in strategies:
        as_evader(s, config.evader_speed)  # unknown names and non-callables fail here, not in a worker
    strategy_labels = _distinct_labels(strategies, "strategies")
    policy_labels = _distinct_labels(policies, "policies")
    seed = root_seed(rng)
    tasks = _tasks(scenarios, strategies, policies, config, seed)

    def batch(episodes: list[EpisodeResult | None]) -> BatchResult:
        done = [e for e in episodes if e is not None]
        return BatchResult(done, config, seed, policy_labels, strategy_labels)

    try:
        return batch(_execute(tasks, executor, workers, progress))
    except KeyboardInterrupt as exc:
        raise BatchInterrupted(batch(getattr(exc, "partial", [])), len(tasks)) from None


def _execute(
    tasks: list[EpisodeTask], executor: cf.Executor | None, workers: int, progress: bool
) -> list[EpisodeResult | None]:
    """The tasks' results on ``executor``, else on a pool of our own (``workers > 1``), else here."""
    own = None
    if executor is None and workers > 1:
        own = cf.ProcessPoolExecutor(max_workers=workers, initializer=_ignore_sigint)
    bar = _Progress(len(tasks), progress)
    try:
        return _run_tasks(tasks, executor or own, bar, cancel=own is None)
    except KeyboardInterrupt:
        if own is not None:  # running episodes are not worth waiting for: stop the workers now
            _stop_workers(own)
            own = None
        raise
    finally:
        if own is not None:
            own.shutdown()
        bar.close()
