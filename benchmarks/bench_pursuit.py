"""Median run time of one policy step (cell + flux + policy), with its accuracy.

Run ``python benchmarks/bench_pursuit.py`` (options: ``--repeats N``,
``--clock cpu`` to time the thread's CPU time instead of the wall clock: on a
shared machine it is far less noisy).

* 2-D, 4 pursuers: ``SafeReachableSet`` (validation, cell, exact pieces,
  quadrature) + flux + ``AreaMinimizingPolicy``; target <= 300 us at <= 1e-4
  relative area error, the error measured against a very fine
  :class:`pursuit.cell2d.Cell2D` (32 Gauss nodes on >= 400 sub-intervals).
* 2-D, 3-8 pursuers: the common case over team sizes, six configurations
  (N = 3, ..., 8, one each, around the same estimate), every step timed; the
  error is the largest of the six.
* 2-D, 4 pursuers in the square arena of side 5 (``arena=Arena.square(5)``,
  whose walls cut the cell: the walls own pieces), same target: the cost of
  the walls (:mod:`pursuit.cell2d.walls`), the reference the same fine
  quadrature with the walls.
* 3-D, 6 pursuers: the same through :class:`pursuit.cell3d.Cell3D` when it is
  available; target <= 20 ms at <= 1e-3, the reference flat meshes of
  levels 6 and 7 with the linear ownership cut, Richardson-extrapolated.

Each case is warmed up, then timed call by call with
:func:`time.perf_counter`; the machine may be shared, so the median (and
the minimum, for reference) is reported, not the mean.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pursuit import AreaMinimizingPolicy, SafeReachableSet
from pursuit.arena import Arena
from setmem import Ellipsoid

TARGETS = {2: (300e-6, 1e-4), 3: (20e-3, 1e-3)}


def _config(dim, rng):
    if dim == 2:
        E = Ellipsoid([0.3, -0.2], [[1.0, 0.3], [0.3, 0.5]])
        ang = np.arange(4) * np.pi / 2 + rng.uniform(-0.3, 0.3, 4)
        P = E.center + rng.uniform(2.5, 3.5, (4, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])
        return E, P
    E = Ellipsoid([0.1, -0.2, 0.3], [[0.8, 0.1, 0.0], [0.1, 0.5, 0.1], [0.0, 0.1, 0.3]])
    P = E.center + 2.5 * np.vstack([np.eye(3), -np.eye(3)]) + rng.uniform(-0.3, 0.3, (6, 3))
    return E, P


def _reference_area(dim, E, P, arena=None):
    if dim == 2:
        from pursuit.cell2d import Cell2D

        walls = None if arena is None else (arena.normals, arena.offsets)
        return Cell2D(E, P, gauss_nodes=32, subintervals=400, walls=walls).measure
    from pursuit.cell3d import Cell3D

    # independent of the default method (quadratic triangles on the true
    # ownership curves): flat triangles with the linear cut at levels 6 and 7,
    # Richardson-extrapolated for their O(h^2) error (~1e-6 relative)
    coarse, fine = (Cell3D(E, P, level=k, order=1, exact_crossings=False).measure for k in (6, 7))
    return (4.0 * fine - coarse) / 3.0


def _team(N, rng):
    """A 2-D configuration of ``N`` pursuers around the estimate of :func:`_config`."""
    E = Ellipsoid([0.3, -0.2], [[1.0, 0.3], [0.3, 0.5]])  # that of _config
    ang = np.arange(N) * 2.0 * np.pi / N + rng.uniform(-0.3, 0.3, N)
    return E, E.center + rng.uniform(2.0, 4.0, (N, 1)) * np.column_stack([np.cos(ang), np.sin(ang)])


def bench(dim, repeats, rng, arena=None, clock=time.perf_counter, sizes=None):
    """Median and minimum step time and the relative error; ``sizes``: a 2-D family, one team each."""
    configs = [_config(dim, rng)] if sizes is None else [_team(N, rng) for N in sizes]
    policy = AreaMinimizingPolicy(speed=1.0)
    times, err = [], 0.0
    for E, P in configs:

        def step(E=E, P=P):
            S = SafeReachableSet(E, P, arena=arena)
            return S, policy.velocities(S)

        for _ in range(max(repeats // 10, 3)):
            step()
        for _ in range(repeats):
            t0 = clock()
            S, _ = step()
            times.append(clock() - t0)
        ref = _reference_area(dim, E, P, arena)
        err = max(err, abs(S.measure - ref) / ref)  # a 3-D set has no .area
    return statistics.median(times), min(times), err


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    parser.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="time the wall clock (default) or the thread's CPU time (less noisy on a shared machine)",
    )
    args = parser.parse_args(argv)
    clock = time.perf_counter if args.clock == "wall" else time.thread_time
    rng = np.random.default_rng(0)
    print(f"{'case':<28}{'median':>12}{'min':>12}{'target':>10}{'rel.err':>10}{'tol':>8}  result")
    cases = (
        (2, 4, None, None),
        (2, "3-8", None, range(3, 9)),
        (2, 4, Arena.square(5.0), None),
        (3, 6, None, None),
    )
    for dim, n, arena, sizes in cases:
        reps = args.repeats if dim == 2 else max(args.repeats // 10, 10)
        if sizes is not None:
            reps = max(reps // 4, 10)  # six configurations
        name = f"{dim}-D, {n} pursuers" + ("" if arena is None else ", square 5")
        try:
            if sizes is None:
                med, fast, err = bench(dim, reps, rng, arena, clock)
            else:  # its own generator: the other rows' configurations stay as they were
                med, fast, err = bench(dim, reps, np.random.default_rng(5), arena, clock, sizes)
        except ImportError as exc:
            print(f"{name}: skipped ({exc})")
            continue
        t_target, e_target = TARGETS[dim]
        ok = med <= t_target and err <= e_target
        print(
            f"{name:<28}{med * 1e6:>10.0f}us{fast * 1e6:>10.0f}us"
            f"{t_target * 1e6:>8.0f}us{err:>10.1e}{e_target:>8.0e}  {'PASS' if ok else 'MISS'}"
        )


if __name__ == "__main__":
    main()
