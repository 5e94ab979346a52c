"""Quickstart: a set-membership filter on a small 2-D tracking problem.

A target moves with bounded speed (``x+ = x + w``, ``|w| <= 1``) and is
measured with bounded, anisotropic noise (``y = x + v``, ``v`` in an ellipse).  The filter keeps
an ellipse that is *guaranteed* to contain the target: after every
``predict`` (grow by the reachable set) and ``update`` (intersect with the
measurement's set) the truth is inside.  The last part compares the outer
approximation methods on the same data.

Run::

    python examples/quickstart.py [--seed S]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from setmem import Ellipsoid, SetMembershipFilter, intersection, minkowski_sum

STEPS = 25
SPEED = 0.5
NOISE = [[2.0, 1.2], [1.2, 1.0]]  # noise ellipse: semi-axes about 1.6 and 0.4


def make_problem(seed=0):
    """Truth ``(STEPS+1, 2)`` and measurements ``(STEPS, 2)``; noise drawn on its circle (worst case)."""
    rng = np.random.default_rng(seed)
    disturbance = Ellipsoid.ball([0.0, 0.0], SPEED)
    noise = Ellipsoid([0.0, 0.0], NOISE)
    truth = [np.array([1.0, -0.5])]
    for _ in range(STEPS):
        truth.append(truth[-1] + disturbance.sample(1, rng)[0])
    truth = np.array(truth)
    ys = truth[1:] + noise.sample_boundary(STEPS, rng)
    return disturbance, noise, truth, ys


def _seed(text):
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}")
    return int(text)


def parse_args(argv=None):
    """The options (an unknown option is an error: exit status 2)."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--seed", type=_seed, default=0, help="seed of the simulated target and noise")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)
    # 1. sets: an ellipse {x | (x-c)^T Q^-1 (x-c) <= 1}, outer bounds of sums and intersections
    E = Ellipsoid([0.0, 0.0], [[4.0, 1.0], [1.0, 2.0]])
    B = Ellipsoid.ball([1.0, 0.0], 1.0)
    S = minkowski_sum(E, B, method="volume")
    I = intersection(E, B, method="volume")
    print(f"E: area {E.volume:.3f};  E + B <= area {S.volume:.3f};  E & B <= area {I.volume:.3f}")

    # 2. the filter, one step by hand
    disturbance, noise, truth, ys = make_problem(args.seed)
    prior = Ellipsoid.ball([0.0, 0.0], 3.0)  # contains truth[0] = (1, -0.5)
    f = SetMembershipFilter(prior, method="volume")
    f.predict(disturbance)
    print(f"after predict: area {f.estimate.volume:.2f}, contains truth: {f.estimate.contains(truth[1])}")
    f.update(ys[0], noise)
    print(f"after update : area {f.estimate.volume:.2f}, contains truth: {f.estimate.contains(truth[1])}")

    # 3. the guarantee over a run, and a comparison of the methods on the same data
    print(f"\n{'method':<8}{'final area':>12}{'mean area':>11}{'misses':>8}{'ms/step':>9}")
    for method in ("volume", "trace", "sdp"):
        f = SetMembershipFilter(prior, method=method)
        areas, misses = [], 0
        t0 = time.perf_counter()
        for k, y in enumerate(ys):
            f.predict(disturbance)
            f.update(y, noise)
            areas.append(f.estimate.volume)
            misses += not f.estimate.contains(truth[k + 1])
        ms = 1e3 * (time.perf_counter() - t0) / len(ys)
        print(f"{method:<8}{areas[-1]:>12.3f}{np.mean(areas):>11.3f}{misses:>8d}{ms:>9.2f}")
        assert misses == 0, "the set-membership guarantee was violated"
    print("\nthe truth stayed inside every estimate (0 misses for every method)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
