"""Adversarial soundness campaign: filter steps judged in exact arithmetic, exact-sensor episodes included.

Run ``python benchmarks/soundness_campaign.py --steps 100000 --seed 0``.  Episodes of
``EPISODE_STEPS`` filter steps cycle over the methods (sdp, volume, trace, fused), the
dimensions (2, 3, 5) and the families below; episode ``i`` draws from its own generator
``default_rng([seed, i])``, so ``--methods fused --dims 2 --families exact`` runs exactly
those episodes of the full campaign, and every episode with a rejection or a violation
is printed with its index, to be replayed alone with ``--seed S --episode i``.  Families:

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
import itertools
import sys
import time
import warnings
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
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


Step = tuple[Callable[[SetMembershipFilter], None], Callable[[Ellipsoid], bool]]


def run_steps(f: SetMembershipFilter, steps: Iterable[Step]) -> Counter:
    """Each ``(step, violated)``: ``step(f)``, then ``violated(f.estimate)``; stop at a rejection.

    Counts of steps, violations, rejections (the data are consistent: every one is
    a false rejection) and flat estimates.
    """
    out: Counter = Counter()
    for step, violated in steps:
        try:
            step(f)
        except InconsistentMeasurementError:
            out["rejected"] += 1
            break
        out["steps"] += 1
        out["flat"] += f.estimate.is_degenerate
        out["violations"] += violated(f.estimate)
    return out


def filter_step(
    method: str, meas: list, W: Ellipsoid | None = None, A: np.ndarray | None = None
) -> Callable[[SetMembershipFilter], None]:
    """The filter step of ``method``: the fused one, or ``predict`` (unless ``W`` is None) then ``update``."""

    def step(f: SetMembershipFilter) -> None:
        if method == "fused":
            f.predict_update(Ellipsoid.point(np.zeros(f.dim)) if W is None else W, meas, A=A)
        else:
            if W is not None:
                f.predict(W, A=A)
            f.update(meas)

    return step


def _float_judge(x: np.ndarray) -> Callable[[Ellipsoid], bool]:
    """Violated when the truth ``x`` is outside the estimate (:func:`judge`)."""
    return lambda E: judge(E, x)[0]


def _mp_judge(truths: list) -> Callable[[Ellipsoid], bool]:
    """Violated when any truth is outside the estimate at 60 digits (gauge or hull allowance)."""
    return lambda E: any(g2 > 1.0 + JUDGE_TOL or off > al for g2, off, al in mp_membership(E, truths))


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
            E, batches, truths = case
            f = SetMembershipFilter(E, method="sdp" if method == "fused" else method)
            out += run_steps(f, ((filter_step(method, meas), _mp_judge(truths)) for meas in batches))
    return out


def _dynamic_steps(
    method: str, d: int, family: str, E: Ellipsoid, x: np.ndarray, rng: np.random.Generator, steps: int
) -> Iterator[Step]:
    """The steps of a ``thin``/``exact``/``point`` episode, drawn lazily (a rejection ends the draws)."""
    scale = float(np.sqrt(E.eig[0][-1]))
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
        yield filter_step(method, meas, W, A), _float_judge(x)


def episode(method: str, d: int, family: str, rng: np.random.Generator, steps: int) -> Counter:
    """Run one episode; counts of steps, violations, rejections (consistent data) and flat judgements."""
    if family in ("chain", "segment"):
        return exact_episode(method, d, family, rng, steps)
    E, x = _prior(d, rng)
    return run_steps(
        SetMembershipFilter(E, method=method), _dynamic_steps(method, d, family, E, x, rng, steps)
    )


def cell(i: int) -> tuple[str, int, str]:
    """``(method, d, family)`` of episode ``i``: the methods vary fastest, then dimensions, then families."""
    m, d = METHODS[i % len(METHODS)], DIMS[(i // len(METHODS)) % len(DIMS)]
    return m, d, FAMILIES[(i // (len(METHODS) * len(DIMS))) % len(FAMILIES)]


def run_episodes(
    indices: Iterable[int],
    seed: int,
    episode_steps: int,
    results: dict,
    flagged: list,
    steps: int | None = None,
) -> None:
    """Episodes ``indices`` in order, until ``steps`` filter steps (if given); counts into ``results``.

    Episode ``i`` (:func:`cell`) draws from its own generator ``default_rng([seed, i])``,
    so any selection replays exactly the episodes of the full campaign.  Episodes with
    a rejection or a violation are appended to ``flagged`` as ``(i, method, d, family, counts)``.
    """
    total = 0
    for i in indices:
        if steps is not None and total >= steps:
            break
        m, d, fam = cell(i)
        c = episode(m, d, fam, np.random.default_rng([seed, i]), episode_steps)
        results[(m, d)] += c
        results[(m, d)][f"steps_{fam}"] += c["steps"]
        total += max(c["steps"] + c["rejected"], 1)
        if c["rejected"] or c["violations"]:
            flagged.append((i, m, d, fam, c))


def campaign(
    steps: int,
    seed: int,
    episode_steps: int = EPISODE_STEPS,
    methods: Sequence[str] = METHODS,
    dims: Sequence[int] = DIMS,
    families: Sequence[str] = FAMILIES,
    episodes: Sequence[int] | None = None,
    flagged: list | None = None,
) -> dict[tuple[str, int], Counter]:
    """At least ``steps`` filter steps of the selected episodes (or ``episodes``); counts per (method, d)."""
    results: dict[tuple[str, int], Counter] = {(m, d): Counter() for m in METHODS for d in DIMS}
    wanted = set(methods), set(dims), set(families)
    if not all(wanted):
        raise ValueError("the selection of methods, dimensions and families is empty")
    chosen = (i for i in itertools.count() if all(v in w for v, w in zip(cell(i), wanted)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solver fallbacks are sound; they are not what is counted here
        if episodes is not None:
            run_episodes(episodes, seed, episode_steps, results, [] if flagged is None else flagged)
        else:
            run_episodes(chosen, seed, episode_steps, results, [] if flagged is None else flagged, steps)
    return results


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000, help="filter steps in total (default 100000)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=METHODS, help="only these methods")
    ap.add_argument("--dims", nargs="+", type=int, choices=DIMS, default=DIMS, help="only these dimensions")
    ap.add_argument("--families", nargs="+", choices=FAMILIES, default=FAMILIES, help="only these families")
    ap.add_argument(
        "--episode",
        type=int,
        action="append",
        help="replay episode N of --seed (repeatable; --steps ignored)",
    )
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    t0 = time.perf_counter()
    flagged: list = []
    res = campaign(
        args.steps, args.seed, EPISODE_STEPS, args.methods, args.dims, args.families, args.episode, flagged
    )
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
    for i, m, d, fam, c in flagged:
        print(
            f"episode {i} ({m}, d = {d}, {fam}): {c['rejected']} rejected, {c['violations']} violations "
            f"after {c['steps']} steps; replay: --seed {args.seed} --episode {i}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
