"""Adversarial soundness campaign: filter steps judged in exact arithmetic, exact-sensor episodes included.

Run ``python benchmarks/soundness_campaign.py --steps 100000 --seed 0``.  Episodes of
``EPISODE_STEPS`` filter steps cycle over the methods (sdp, volume, trace, fused), the
dimensions (2, 3, 5) and the families:

- ``thin``: a thin prior (axis ratio 1e-2..1e-6), far from the origin (1..1e5);
- ``exact``: as ``thin``, and every other step one exact sensor (a point noise set, so
  the update is an affine equality and the posterior flat) with the strips;
- ``point``: predictions with a point disturbance (the estimate only moves and turns);
- ``chain``: exactly consistent data (12-bit ``C``, 28-bit truth near the prior's edge,
  ``y = C x`` exact) and chains of 1..d exact sensors, each plane nearly parallel to the
  last (the estimate's hull error is amplified), some with a strip each;
- ``segment``: d - 1 exact sensors make the estimate a segment, then 1-3 thin strips whose
  boundaries cut near its end points; the truth is the exact end points of
  segment ∩ strips (60-digit), judged at every one of them.

The truth is kept on the boundary of the exact set where possible (disturbance and
every noise drawn on the boundary of their sets).  After every step the truth is
judged against the float estimate: by its exact rational gauge
(``tests/_helpers.exact_gauge2_nd``) for a full-dimensional estimate and, for a flat
one, by the 60-digit judge ``tests/_helpers.mp_membership`` (pseudo-gauge on the kept
axes, documented hull allowance); a violation is a gauge^2 above ``1 + JUDGE_TOL``
(the truth's own rounding) or a point off the hull.  A float pre-screen skips the
exact judge only where the float gauge is below 1 by far more than its round-off.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _helpers import chain_case, exact_gauge2_nd, mp_membership, random_rotation, segment_case, unit_sphere

from setmem import Ellipsoid, InconsistentMeasurementError, Measurement, SetMembershipFilter

METHODS = ("sdp", "volume", "trace", "fused")
DIMS = (2, 3, 5)
FAMILIES = ("thin", "exact", "point", "chain", "segment")
#: steps of one episode
EPISODE_STEPS = 12
#: a truth with exact gauge^2 above 1 + JUDGE_TOL is a violation (covers the truth's own rounding)
JUDGE_TOL = 1e-9
#: the float gauge decides only when it is below 1 by more than this times eps * cond(Q)
SCREEN_FACTOR = 1e3


def _point_on(E: Ellipsoid, rng: np.random.Generator) -> np.ndarray:
    """A point on the boundary of ``E`` (its factor from eigh; flat axes skipped)."""
    w, V = np.linalg.eigh(E.shape)
    return E.center + (V * np.sqrt(np.maximum(w, 0.0))) @ unit_sphere(1, E.dim, rng)[0]


def _prior(d: int, rng: np.random.Generator) -> tuple[Ellipsoid, np.ndarray]:
    axes = 10 ** rng.uniform(-1.0, 0.0, d)
    axes[0] = 10 ** rng.uniform(-6.0, -2.0)
    L = random_rotation(d, rng) * axes
    c = 10 ** rng.uniform(0.0, 5.0) * rng.standard_normal(d)
    E = Ellipsoid(c, L @ L.T)
    return E, c + L @ (0.999 * unit_sphere(1, d, rng)[0])


def judge(E: Ellipsoid, x: np.ndarray) -> tuple[bool, float]:
    """``(violated, gauge^2 - 1)`` of the truth ``x`` in ``E``, decided exactly."""
    w = E.eig[0]
    if w[0] > 0:
        g2f = float(E.gauge(x) ** 2)
        if g2f < 1.0 + JUDGE_TOL - SCREEN_FACTOR * 2.2e-16 * w[-1] / w[0]:
            return False, g2f - 1.0
        g = exact_gauge2_nd(E, x[None])
        if g is not None:
            return bool(g[0] > 1.0 + JUDGE_TOL), float(g[0]) - 1.0
    g2, off, allow = mp_membership(E, [x])[0]
    return bool(g2 > 1.0 + JUDGE_TOL or off > allow), g2 - 1.0


def exact_episode(method: str, d: int, family: str, rng: np.random.Generator, steps: int) -> Counter:
    """``chain`` or ``segment`` cases (:func:`_helpers.chain_case`, ``segment_case``) until ``steps`` updates.

    Every update of a case is judged at 60 digits at all of the case's truths.
    """
    out: Counter = Counter()
    for _ in range(2 * steps):
        if out["steps"] >= steps:
            break
        case = (chain_case if family == "chain" else segment_case)(d, rng)
        if case is not None:
            out += _exact_case(method, d, *case)
    return out


def _exact_case(method: str, d: int, E: Ellipsoid, batches: list, truths: list) -> Counter:
    out: Counter = Counter()
    f = SetMembershipFilter(E, method="sdp" if method == "fused" else method)
    for meas in batches:
        try:
            if method == "fused":
                f.predict_update(Ellipsoid.point(np.zeros(d)), meas)
            else:
                f.update(meas)
        except InconsistentMeasurementError:
            out["rejected"] += 1
            break
        out["steps"] += 1
        out["flat"] += f.estimate.is_degenerate
        judged = mp_membership(f.estimate, truths)
        out["violations"] += any(g2 > 1.0 + JUDGE_TOL or off > al for g2, off, al in judged)
    return out


def episode(method: str, d: int, family: str, rng: np.random.Generator, steps: int) -> Counter:
    """Run one episode; counts of steps, violations, rejections (consistent data) and flat judgements."""
    if family in ("chain", "segment"):
        return exact_episode(method, d, family, rng, steps)
    out: Counter = Counter()
    E, x = _prior(d, rng)
    scale = float(np.sqrt(E.eig[0][-1]))
    f = SetMembershipFilter(E, method=method)
    A = 0.98 * random_rotation(d, rng)
    Wl = rng.standard_normal((d, d)) * 0.05 * scale
    W = Ellipsoid.point(np.zeros(d)) if family == "point" else Ellipsoid(np.zeros(d), Wl @ Wl.T)
    for k in range(steps):
        x = A @ x + _point_on(W, rng)
        meas = []
        for _ in range(2):
            C = rng.standard_normal((1, d))
            Nl = 10 ** rng.uniform(-3.0, 0.0) * scale
            N = Ellipsoid([0.0], [[Nl * Nl]])
            meas.append(Measurement(C @ x + _point_on(N, rng), N, C))
        if family == "exact" and k % 2:
            C = rng.standard_normal((1, d))
            meas.append(Measurement(C @ x, Ellipsoid.point([0.0]), C))
        try:
            if method == "fused":
                f.predict_update(W, meas, A=A)
            else:
                f.predict(W, A=A)
                f.update(meas)
        except InconsistentMeasurementError:
            out["rejected"] += 1
            break
        out["steps"] += 1
        out["flat"] += f.estimate.is_degenerate
        bad, _ = judge(f.estimate, x)
        out["violations"] += bad
    return out


def campaign(steps: int, seed: int, episode_steps: int = EPISODE_STEPS) -> dict[tuple[str, int], Counter]:
    """At least ``steps`` filter steps over all methods, dimensions and families; counts per (method, d)."""
    rng = np.random.default_rng(seed)
    results: dict[tuple[str, int], Counter] = {(m, d): Counter() for m in METHODS for d in DIMS}
    total, i = 0, 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solver fallbacks are sound; they are not what is counted here
        while total < steps:
            m, d = METHODS[i % len(METHODS)], DIMS[(i // len(METHODS)) % len(DIMS)]
            fam = FAMILIES[(i // (len(METHODS) * len(DIMS))) % len(FAMILIES)]
            c = episode(m, d, fam, rng, episode_steps)
            results[(m, d)] += c
            results[(m, d)][f"steps_{fam}"] += c["steps"]
            total += max(c["steps"] + c["rejected"], 1)
            i += 1
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000, help="filter steps in total (default 100000)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    res = campaign(args.steps, args.seed)
    head = ("method", "d", "steps", "exact-sensor", "chain", "segment", "flat", "rejected", "violations")
    print("{:>7} {:>2} {:>7} {:>12} {:>6} {:>7} {:>6} {:>8} {:>10}".format(*head))
    for (m, d), c in res.items():
        print(
            f"{m:>7} {d:>2} {c['steps']:>7} {c['steps_exact']:>12} {c['steps_chain']:>6} "
            f"{c['steps_segment']:>7} {c['flat']:>6} {c['rejected']:>8} {c['violations']:>10}"
        )
    tot = sum(res.values(), Counter())
    print(
        f"total: {tot['steps']} steps ({tot['steps_exact']} in exact-sensor episodes, "
        f"{tot['steps_chain']} in exact-sensor chains, {tot['steps_segment']} segment ∩ strips), "
        f"{tot['violations']} violations, {tot['rejected']} rejected, {time.perf_counter() - t0:.0f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
