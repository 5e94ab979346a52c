"""Batched closed-form filter steps (issue 11 item 4) against the single-set loop, in one run.

``python benchmarks/bench_batched.py [--K 10000] [--dim 2] [--repeats 5] [--loop 300]``

Prints, per operation, the median time per member of :class:`setmem.batched.EllipsoidArray`
for ``K`` members (wall clock, and the process's CPU time, which a shared machine inflates
less), the single-set call's time per member (a loop over ``--loop`` members, measured in the
same run), their ratio, the target (``<= 10 us`` per filter step, i.e. ``>= 1e5`` steps per
second per core), the worst relative difference from the single-set results on the looped
members (centre over the set's size, and shape) and how many of them differ by more than
``1e-12`` (a tie of two grid points of the single-set parameter search, or a thin member).
One markdown line per operation, in the row convention of ``benchmarks/run_all.py``
(``| row | median | target | anchor | ratio | error | verdict |``); the verdict (``PASS`` /
``MISS``, on the wall-clock median) only on the rows with a target (the filter steps), ``-``
on the others.
The load average is printed with the results: judge the ratios, measured in one run.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from collections.abc import Callable

import numpy as np

import setmem
from setmem import Ellipsoid
from setmem.batched import EllipsoidArray

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_all import format_header, format_row  # the benchmarks' row convention

TARGET_US = 10.0


def _median_time(fun: Callable[[], object], repeats: int) -> tuple[float, float]:
    """Medians of ``repeats`` runs: (wall clock, process CPU time), seconds."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fun()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu)


def _diffs(X: EllipsoidArray, refs: list[Ellipsoid]) -> list[float]:
    out = []
    for k, R in enumerate(refs):
        scale = float(np.max(np.abs(R.shape)))
        d = float(np.max(np.abs(X.shapes[k] - R.shape))) / scale
        out.append(max(d, float(np.max(np.abs(X.centers[k] - R.center))) / math.sqrt(scale)))
    return out


def _data(K: int, n: int, seed: int = 0) -> tuple[EllipsoidArray, Ellipsoid, Ellipsoid, np.ndarray]:
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(K, n, n))
    Q = A @ np.swapaxes(A, 1, 2) + 0.05 * np.eye(n)
    X = EllipsoidArray(rng.normal(size=(K, n)), Q)
    W = Ellipsoid(np.zeros(n), 0.01 * np.eye(n))
    noise = Ellipsoid(np.zeros(n), 0.25 * np.eye(n))
    y = X.centers + rng.uniform(-0.35, 0.35, size=(K, n))
    return X, W, noise, y


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--K", type=int, default=10_000)
    ap.add_argument("--dim", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--loop", type=int, default=300, help="members run through the single-set loop")
    args = ap.parse_args()
    X, W, noise, y = _data(args.K, args.dim)
    m = min(args.loop, args.K)
    rows = [
        (
            "predict_update (volume)",
            lambda: X.predict_update(W, y, noise, method="volume"),
            lambda k: setmem.predict_update(X[k], W, (y[k], noise), method="volume"),
        ),
        (
            "predict_update (trace)",
            lambda: X.predict_update(W, y, noise, method="trace"),
            lambda k: setmem.predict_update(X[k], W, (y[k], noise), method="trace"),
        ),
        (
            "minkowski_sum (volume)",
            lambda: X.minkowski_sum(W, method="volume"),
            lambda k: setmem.minkowski_sum(X[k], W, method="volume"),
        ),
        (
            "update (volume)",
            lambda: X.update(y, noise, method="volume"),
            lambda k: setmem.update(X[k], (y[k], noise), method="volume"),
        ),
    ]
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    print(
        f"K = {args.K} members, n = {args.dim}; medians of {args.repeats}; single-set loop over {m} members"
    )
    print(f"load average {load} on {os.cpu_count()} cores (before the run)")
    print(format_header())
    for name, batched, single in rows:
        tb, cb = (t / args.K * 1e6 for t in _median_time(batched, args.repeats))
        loop = _median_time(lambda f=single: [f(k) for k in range(m)], max(1, args.repeats // 2))
        ts, cs = (t / m * 1e6 for t in loop)
        out = batched()
        assert isinstance(out, EllipsoidArray)
        d = _diffs(out[:m], [single(k) for k in range(m)])
        n_off = sum(v > 1e-12 for v in d)
        has_target = "predict" in name
        cells = (
            f"batched {name}, K={args.K}, n={args.dim}",
            f"{tb:.2f} us/member (cpu {cb:.2f})",
            f"<= {TARGET_US:.0f} us/step" if has_target else "-",
            f"single-set call {ts:.1f} us (cpu {cs:.1f})",
            f"{tb / ts:.2g}x ({ts / tb:.0f}x faster)",
            f"max rel. diff {max(d):.1e} ({n_off}/{m} > 1e-12)",
        )
        if has_target:
            print(format_row(*cells, "PASS" if tb <= TARGET_US else "MISS"))
        else:  # no target: a table line without a verdict
            print("| " + " | ".join(cells) + " | - |")
    print(f"load average {', '.join(f'{v:.1f}' for v in os.getloadavg())} (after)")


if __name__ == "__main__":
    main()
