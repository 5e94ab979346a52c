"""Median run times of the setmem operations in 2-D and 3-D, against their targets.

Run ``python benchmarks/bench_setmem.py`` (options: ``--budget SECONDS`` per
operation, ``--dims 2 3``).  Every operation is warmed up first (the cached
SDPs are compiled then), then timed with :func:`time.perf_counter` in
batches; the table shows the median over the batches of the time per call
(per point for the 10,000-point projection), the target where one is set and
PASS/MISS.  The machine is shared: medians of many batches, not means.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings

import numpy as np

from setmem import (
    Ellipsoid,
    Measurement,
    SetMembershipFilter,
    intersection,
    minkowski_sum,
    predict,
    predict_update,
    update,
)

#: targets in seconds per call (per point for "per point" rows); (operation, dim) -> target
TARGETS = {
    ("minkowski_sum trace", 2): 10e-6,
    ("minkowski_sum trace", 3): 10e-6,
    ("intersection volume", 2): 150e-6,
    ("intersection volume", 3): 150e-6,
    ("intersection sdp", 2): 1e-3,
    ("closest_point 1 point", 2): 20e-6,
    ("closest_point 1 point", 3): 20e-6,
    ("closest_point per point (10k)", 2): 2e-6,
    ("closest_point per point (10k)", 3): 2e-6,
}


def measure(fn, budget, per=1, warmup=0.05, min_batches=15):
    """Median time per call of ``fn`` (divided by ``per``) over batches filling ``budget`` seconds."""
    t_end = time.perf_counter() + warmup
    n_warm = 0
    while time.perf_counter() < t_end or n_warm < 3:
        fn()
        n_warm += 1
    t0 = time.perf_counter()
    fn()
    one = max(time.perf_counter() - t0, 1e-7)
    batch = max(1, int(2e-3 / one))  # batches of ~2 ms keep timer overhead negligible
    times = []
    t_end = time.perf_counter() + budget
    while time.perf_counter() < t_end or len(times) < min_batches:
        t0 = time.perf_counter()
        for _ in range(batch):
            fn()
        times.append((time.perf_counter() - t0) / batch)
    return statistics.median(times) / per, len(times) * batch


def problems(d, rng):
    """Fixed, well-conditioned inputs of dimension ``d``."""

    def spd(scale):
        A = rng.standard_normal((d, d))
        return scale * (A @ A.T / d + 0.5 * np.eye(d))

    E1 = Ellipsoid(np.zeros(d), spd(1.0))
    E2 = Ellipsoid(0.3 * np.ones(d), spd(0.8))
    W = Ellipsoid(np.zeros(d), spd(0.05))
    C = np.eye(d)[: d - 1] + 0.1 * rng.standard_normal((d - 1, d))
    noise = Ellipsoid.ball(np.zeros(d - 1), 0.3)
    y = C @ (0.1 * np.ones(d))
    meas = Measurement(y, noise, C)
    pts = 3.0 * rng.standard_normal((10_000, d))
    return E1, E2, W, meas, pts


def operations(d, rng):
    E1, E2, W, meas, pts = problems(d, rng)
    c, Q = E1.center.copy(), E1.shape.copy()
    q1 = pts[0]
    ops = [
        ("Ellipsoid construction", lambda: Ellipsoid(c, Q), 1),
        ("minkowski_sum trace", lambda: minkowski_sum(E1, E2, method="trace"), 1),
        ("minkowski_sum volume", lambda: minkowski_sum(E1, E2, method="volume"), 1),
        ("minkowski_sum sdp", lambda: minkowski_sum(E1, E2, method="sdp"), 1),
        ("intersection trace", lambda: intersection(E1, E2, method="trace"), 1),
        ("intersection volume", lambda: intersection(E1, E2, method="volume"), 1),
        ("intersection sdp", lambda: intersection(E1, E2, method="sdp"), 1),
        ("predict_update sdp", lambda: predict_update(E1, W, meas, method="sdp"), 1),
        ("closest_point 1 point", lambda: E1.closest_point(q1), 1),
        ("closest_point per point (10k)", lambda: E1.closest_point(pts), len(pts)),
        ("closest_point socp 1 point", lambda: E1.closest_point(q1, method="socp"), 1),
    ]
    for method in ("trace", "volume", "sdp"):
        f = SetMembershipFilter(E1, method=method)  # owns its SDPs: built in the warm-up, then re-solved

        def step(f=f):
            f.estimate = E1
            f.predict(W)
            f.update(meas.y, meas.noise, meas.C)

        ops.append((f"filter step (predict+update) {method}", step, 1))
    # the step of ``python -m pursuit reproduce`` (pursuit.simulation._filter_step, default filter
    # "volume"): a trace-sum prediction for the sensor, then predict and update with one ball measurement
    reach = Ellipsoid.ball(np.zeros(d), 0.5)
    truth = 0.2 * np.ones(d)
    reproduce_meas = [Measurement(truth + 0.05, Ellipsoid.ball(np.zeros(d), 0.4))]
    rf = SetMembershipFilter(E1, method="volume")

    def reproduce_step():
        rf.estimate = E1
        minkowski_sum(rf.estimate, reach, method="trace")
        rf.predict(reach)
        rf.update(reproduce_meas)

    ops.append(("filter step as in reproduce (volume)", reproduce_step, 1))

    def predict_step():
        rf.estimate = E1
        rf.predict(reach)

    ops.append(("predict volume (ball disturbance)", predict_step, 1))
    P = predict(E1, reach, method="volume")
    ops.append(("update volume (1 ball measurement)", lambda: update(P, reproduce_meas, method="volume"), 1))
    fused = SetMembershipFilter(E1, method="fused")

    def fused_step():
        fused.estimate = E1
        fused.predict_update(W, meas)

    ops.append(("filter step (predict_update) fused", fused_step, 1))
    return ops


def fmt(t):
    if t is None:
        return "-"
    if t < 1e-3:
        return f"{t * 1e6:9.2f} us"
    return f"{t * 1e3:9.3f} ms"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--budget", type=float, default=1.2, help="seconds of timing per operation (default 1.2)"
    )
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    args = parser.parse_args(argv)
    rows = []
    t_start = time.perf_counter()
    warnings.simplefilter("ignore")  # fallback warnings would only add noise to timings
    for d in args.dims:
        rng = np.random.default_rng(20240611 + d)
        for name, fn, per in operations(d, rng):
            t, n = measure(fn, args.budget, per=per)
            target = TARGETS.get((name, d))
            verdict = "" if target is None else ("PASS" if t <= target else "MISS")
            rows.append((name, d, t, target, verdict, n))
    width = max(len(r[0]) for r in rows)
    print(f"setmem benchmark (median per call; {time.perf_counter() - t_start:.0f} s total)")
    print(f"{'operation':<{width}}  dim  {'median':>12}  {'target':>12}  verdict  calls")
    print("-" * (width + 52))
    for name, d, t, target, verdict, n in rows:
        print(f"{name:<{width}}  {d:>3}  {fmt(t):>12}  {fmt(target):>12}  {verdict:>7}  {n}")
    n_miss = sum(r[4] == "MISS" for r in rows)
    print(f"{sum(r[4] == 'PASS' for r in rows)} PASS, {n_miss} MISS")
    return 0


if __name__ == "__main__":
    sys.exit(main())
