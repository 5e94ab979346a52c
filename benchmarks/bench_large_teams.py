"""2-D cells of large teams: the guaranteed prefilter, then the exact cell of the kept pursuers.

Run ``python benchmarks/bench_large_teams.py`` (options: ``--repeats R``,
``--configs C``, ``--full-max N``).

For N = 16, 64, 256, 1000, 4000 pursuers spread uniformly in a square of
side ``4 sqrt(N)`` (constant density, mean spacing ~4) around a fixed
ellipse of semi-axes ~0.8 and ~0.5, it prints the median time of

* ``prefilter`` alone (:func:`pursuit.prefilter.prefilter`);
* ``prefilter + cell + flux``: the prefilter, then
  ``SafeReachableSet(E, P[kept])``, its area and every flux (the path the
  facade will take);
* the full cell + flux of all N pursuers (skipped above ``--full-max``:
  it is superlinear), with the relative area and flux differences of the
  two (at the default accuracy; both agree to rounding at converged
  accuracy, see tests/test_prefilter.py);
* the anchor: ``scipy.spatial.Voronoi`` of the N + 1 points (pursuers and ``mu``);

with the targets of issue 11 (<= 20 ms at N = 1000, <= 60 ms at N = 4000)
and the ratios to the target and to the anchor, measured in the same run.
The machine may be shared: medians (over configurations and repeats).
"""

from __future__ import annotations

import argparse
import statistics
import time
from functools import partial

import numpy as np
from scipy.spatial import Voronoi

from pursuit import SafeReachableSet
from pursuit.prefilter import prefilter
from setmem import Ellipsoid

SIZES = (16, 64, 256, 1000, 4000)
#: Targets (seconds) of prefilter + cell + flux, issue 11.
TARGETS = {1000: 20e-3, 4000: 60e-3}
ESTIMATE = Ellipsoid([0.3, -0.2], [[0.6, 0.15], [0.15, 0.3]])


def _team(N: int, rng: np.random.Generator) -> np.ndarray:
    L = 2.0 * np.sqrt(N)
    P = ESTIMATE.center + rng.uniform(-L, L, (2 * N, 2))
    return P[ESTIMATE.gauge(P) > 1.05][:N]


def _median_time(f, repeats: int) -> float:
    f()  # warm-up
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def _filtered(P: np.ndarray) -> tuple[SafeReachableSet, np.ndarray]:
    kept = prefilter(ESTIMATE, P)
    S = SafeReachableSet(ESTIMATE, P[kept])
    S.area, S.flux()  # the work being timed
    return S, kept


def _full(P: np.ndarray) -> SafeReachableSet:
    S = SafeReachableSet(ESTIMATE, P)
    S.area, S.flux()  # the work being timed
    return S


def _errors(P: np.ndarray) -> tuple[float, float]:
    """Relative area and flux differences of the filtered and the full cell."""
    (S, kept), F = _filtered(P), _full(P)
    flux = F.flux()
    return abs(S.area - F.area) / F.area, float(np.abs(S.flux() - flux[kept]).max() / np.abs(flux).max())


def _row(N: int, args: argparse.Namespace, rng: np.random.Generator) -> dict:
    t_pre, t_fil, t_full, t_vor, kept, owners, err = [], [], [], [], [], [], []
    for _ in range(args.configs):
        P = _team(N, rng)
        S, k = _filtered(P)
        kept.append(k.size)
        owners.append(S.owners_present.size)
        t_pre.append(_median_time(partial(prefilter, ESTIMATE, P), args.repeats))
        t_fil.append(_median_time(partial(_filtered, P), args.repeats))
        X = np.vstack([P, ESTIMATE.center])
        t_vor.append(_median_time(partial(Voronoi, X), args.repeats))
        if N <= args.full_max:
            t_full.append(_median_time(partial(_full, P), max(1, args.repeats // 4)))
            err.append(_errors(P))
    med = statistics.median
    return {
        "N": N,
        "kept": med(kept),
        "owners": med(owners),
        "pre": med(t_pre),
        "fil": med(t_fil),
        "full": med(t_full) if t_full else None,
        "vor": med(t_vor),
        "err": tuple(max(e[i] for e in err) for i in range(2)) if err else None,
    }


def _print(r: dict) -> None:
    ms = 1e3
    full = f"{r['full'] * ms:9.1f}" if r["full"] is not None else "  skipped"
    target = TARGETS.get(r["N"])
    tgt = f"{target * ms:6.0f} {r['fil'] / target:6.2f}" if target else "     -      -"
    err = f"{r['err'][0]:8.1e} {r['err'][1]:8.1e}" if r["err"] else "       -        -"
    print(
        f"{r['N']:5d} {r['kept']:5.0f} {r['owners']:6.0f} {r['pre'] * ms:9.2f} {r['fil'] * ms:9.2f} {full} "
        f"{r['vor'] * ms:8.2f} {r['fil'] / r['vor']:6.2f} {tgt} {err}"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=9, help="timed calls per configuration")
    ap.add_argument("--configs", type=int, default=3, help="random teams per size")
    ap.add_argument("--full-max", type=int, default=1000, help="largest N for the full cell")
    args = ap.parse_args()
    rng = np.random.default_rng(11)
    print("times in ms (medians); filt = prefilter + SafeReachableSet(E, P[kept]) + area + flux")
    print(
        "    N  kept owners prefilter      filt      full  Voronoi filt/Vor target filt/target "
        "area err flux err"
    )
    for N in SIZES:
        _print(_row(N, args, rng))


if __name__ == "__main__":
    main()
