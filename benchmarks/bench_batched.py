"""Batched closed-form filter steps (issue 11 item 4) against the single-set loop, in one run.

``python benchmarks/bench_batched.py [--K 10000] [--dim 2] [--repeats 5] [--loop 300]``

Prints, per operation, the median time per member of :class:`setmem.batched.EllipsoidArray`
for ``K`` members, the single-set call's time per member (a loop over ``--loop`` members,
measured in the same run), their ratio, the target (``<= 10 us`` per filter step, i.e.
``>= 1e5`` steps per second per core) and the worst relative difference from the single-set
results on the looped members (centre over the set's size, and shape).
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from collections.abc import Callable

import numpy as np

import setmem
from setmem import Ellipsoid
from setmem.batched import EllipsoidArray

TARGET_US = 10.0


def _median_time(fun: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fun()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def _worst(X: EllipsoidArray, refs: list[Ellipsoid]) -> float:
    out = 0.0
    for k, R in enumerate(refs):
        scale = float(np.max(np.abs(R.shape)))
        out = max(out, float(np.max(np.abs(X.shapes[k] - R.shape))) / scale)
        out = max(out, float(np.max(np.abs(X.centers[k] - R.center))) / math.sqrt(scale))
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
    print(
        f"K = {args.K} members, n = {args.dim}; medians of {args.repeats}; single-set loop over {m} members"
    )
    head = f"{'operation':26s} {'batched us/member':>18s} {'single us/member':>17s} {'speed-up':>9s}"
    print(f"{head} {'target us':>10s} {'met':>4s} {'worst rel. diff':>16s}")
    for name, batched, single in rows:
        tb = _median_time(batched, args.repeats) / args.K * 1e6
        ts = _median_time(lambda f=single: [f(k) for k in range(m)], max(1, args.repeats // 2)) / m * 1e6
        out = batched()
        assert isinstance(out, EllipsoidArray)
        err = _worst(out[:m], [single(k) for k in range(m)])
        target = (
            f"{TARGET_US:10.1f} {'yes' if tb <= TARGET_US else 'no':>4s}"
            if "predict" in name
            else f"{'-':>10s} {'':>4s}"
        )
        print(f"{name:26s} {tb:18.2f} {ts:17.1f} {ts / tb:8.0f}x {target} {err:16.2e}")


if __name__ == "__main__":
    main()
