"""Accuracy against time of the 3-D cell (cell + flux, 6 pursuers) at three settings.

Run ``python benchmarks/bench_cell3d.py`` (options: ``--repeats N``,
``--configs K``, ``--quick``: three configurations and a level-4 flux
reference; about 1.5 minutes of CPU, most of it the references).

Settings (all quadratic triangles with exact crossings, adaptive):

* ``fast``: ``tol="fast"`` (level 2 start, estimated volume error 2e-4);
* ``default``: level 3 start, ``tol = 1e-4``;
* ``fine``: level 3 start, ``tol = 1e-5``.

Each is timed as ``SafeReachableSet(E, P, arena=..., tol=...)`` followed by
its ``flux()`` (validation, the cell, the flux), warmed up, the settings
interleaved call by call so that a shared machine loads them alike; the
median over the calls is reported.

The configurations (seeded, held out: none of them was used to choose the
fast setting) are a generic one, pursuers near ``E``, far pursuers, one
pursuer 0.02 from ``E`` (a narrow piece) and an arena ``Arena.square(6,
dim=3)`` whose walls own part of the boundary, plus a thin estimate with
``--configs 6``.  References, independent of the settings measured:

* volume: flat triangles with the linear ownership cut at icosphere levels 6
  and 7, Richardson-extrapolated for their ``O(h^2)`` error (as
  ``benchmarks/bench_pursuit.py``); its time is the *anchor*, and the
  ``anchor/x`` column is how many times faster than it each row is;
* flux: central differences ``(V(p + h e_k) - V(p - h e_k)) / 2h`` of the
  volume on the fixed level-5 mesh (``tol=None``: no refinement, so the
  mesh does not change with ``p``; ``h = min(1e-3, dist(p, E) / 20)``);
  a difference of volumes, not the flux integrands.

Errors: relative volume error; flux error ``max_i |F_i - F_i^ref| / max_i
|F_i^ref|``.  Targets (issue 11): 5 ms at <= 1e-4 volume and <= 1e-3
flux error; a row PASSes when all three hold.  The summary ends with one
row per setting in the seven-cell convention of ``benchmarks/run_all.py``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from pursuit import SafeReachableSet
from pursuit.arena import Arena
from pursuit.cell3d import Cell3D, containment_margin
from setmem import Ellipsoid

TARGET_TIME, TARGET_VOLUME, TARGET_FLUX = 5e-3, 1e-4, 1e-3
SETTINGS: dict[str, dict[str, object]] = {"fast": {"tol": "fast"}, "default": {}, "fine": {"tol": 1e-5}}
KINDS = ("generic", "near", "far", "close", "arena", "thin")
#: Seeds of the held-out configurations (the fast setting was chosen on others).
SEED = 2026


def config(kind: str, seed: int = SEED) -> tuple[Ellipsoid, np.ndarray, Arena | None]:
    """A seeded configuration of the given kind (module notes): estimate, 6 pursuers, arena."""
    for attempt in range(100):
        rng = np.random.default_rng([seed, KINDS.index(kind), attempt])
        ax = rng.uniform(0.4, 1.0, 3)
        if kind == "thin":
            ax[rng.integers(3)] = 0.05
        Q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
        S = 0.8**2 * (Q * ax**2) @ Q.T
        mu = rng.uniform(-0.5, 0.5, 3)
        dirs = np.vstack([np.eye(3), -np.eye(3)]) + 0.3 * rng.standard_normal((6, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        radius = {"near": 1.6, "far": 5.0, "arena": 3.5}.get(kind, 2.6)
        P = mu + radius * dirs * rng.uniform(0.85, 1.2, (6, 1))
        E = Ellipsoid(mu, S)
        if kind == "close":  # pursuer 0 at 0.02 from E, straight out from its closest point
            a = E.closest_point(P[0])
            P[0] = a + 0.02 * (P[0] - a) / np.linalg.norm(P[0] - a)
        if kind == "arena":
            return E, P, Arena.square(6.0, dim=3)
        if containment_margin(mu, S, P) > 0.02:  # bounded, not critically
            return E, P, None
    raise RuntimeError(f"no bounded {kind} configuration")


def _walls(arena: Arena | None) -> tuple[np.ndarray, np.ndarray] | None:
    return None if arena is None else (arena.normals, arena.offsets)


def reference_volume(E: Ellipsoid, P: np.ndarray, arena: Arena | None) -> tuple[float, float]:
    """Richardson-extrapolated flat meshes of levels 6 and 7, and the time it took (the anchor)."""
    t0 = time.perf_counter()
    coarse, fine = (
        Cell3D(E, P, level=k, order=1, exact_crossings=False, walls=_walls(arena)).measure for k in (6, 7)
    )
    return (4.0 * fine - coarse) / 3.0, time.perf_counter() - t0


def reference_flux(E: Ellipsoid, P: np.ndarray, arena: Arena | None, level: int = 5) -> np.ndarray:
    """Central differences of the fixed fine mesh's volume, shape (N, 3)."""

    def volume(Q: np.ndarray) -> float:
        return Cell3D(E, Q, level=level, tol=None, walls=_walls(arena)).measure

    F = np.zeros_like(P)
    dist = E.distance(P)
    for i in range(len(P)):
        h = min(1e-3, float(dist[i]) / 20.0)
        for k in range(3):
            Pp, Pm = P.copy(), P.copy()
            Pp[i, k] += h
            Pm[i, k] -= h
            F[i, k] = (volume(Pp) - volume(Pm)) / (2.0 * h)
    return F


def _step(E: Ellipsoid, P: np.ndarray, arena: Arena | None, settings: dict[str, object]) -> SafeReachableSet:
    S = SafeReachableSet(E, P, arena=arena, **settings)
    S.flux()
    return S


def time_settings(E, P, arena, repeats: int) -> dict[str, float]:
    """Median time of each setting, interleaved call by call."""
    times: dict[str, list[float]] = {name: [] for name in SETTINGS}
    for s in SETTINGS.values():  # warm-up
        for _ in range(3):
            _step(E, P, arena, s)
    for _ in range(repeats):
        for name, s in SETTINGS.items():
            t0 = time.perf_counter()
            _step(E, P, arena, s)
            times[name].append(time.perf_counter() - t0)
    return {name: statistics.median(t) for name, t in times.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="timed calls per setting and configuration")
    parser.add_argument("--configs", type=int, default=5, choices=range(1, len(KINDS) + 1))
    parser.add_argument("--quick", action="store_true", help="3 configurations, flux reference at level 4")
    args = parser.parse_args(argv)
    n_configs, flux_level = (min(args.configs, 3), 4) if args.quick else (args.configs, 5)
    head = (
        f"{'config':<9}{'setting':<9}{'median':>9}{'volume err':>12}{'flux err':>10}{'triangles':>10}"
        f"{'anchor':>9}{'anchor/x':>9}  target {TARGET_TIME * 1e3:g} ms, "
        f"{TARGET_VOLUME:.0e}, {TARGET_FLUX:.0e}"
    )
    print(head)
    rows: dict[str, list[tuple[float, float, float]]] = {name: [] for name in SETTINGS}
    anchors = []
    for kind in KINDS[:n_configs]:
        E, P, arena = config(kind)
        V, anchor = reference_volume(E, P, arena)
        F = reference_flux(E, P, arena, flux_level)
        anchors.append(anchor)
        med = time_settings(E, P, arena, args.repeats)
        for name, s in SETTINGS.items():
            S = _step(E, P, arena, s)
            cell = S._cell
            assert isinstance(cell, Cell3D)
            ev = abs(S.measure - V) / abs(V)
            ef = float(np.abs(S.flux() - F).max() / np.abs(F).max())
            rows[name].append((med[name], ev, ef))
            ok = med[name] <= TARGET_TIME and ev <= TARGET_VOLUME and ef <= TARGET_FLUX
            print(
                f"{kind:<9}{name:<9}{med[name] * 1e3:>7.2f}ms{ev:>12.1e}{ef:>10.1e}"
                f"{cell.accuracy['triangles']:>10d}{anchor:>8.2f}s{anchor / med[name]:>9.0f}  "
                f"{'PASS' if ok else 'MISS'}",
                flush=True,
            )
    print("\nsummary: median time over the configurations, worst errors")
    anchor = statistics.median(anchors)
    summary = []
    for name, r in rows.items():
        t = statistics.median(x[0] for x in r)
        ev, ef = max(x[1] for x in r), max(x[2] for x in r)
        ok = t <= TARGET_TIME and ev <= TARGET_VOLUME and ef <= TARGET_FLUX
        summary.append((name, t, ev, ef, "PASS" if ok else "MISS"))
        print(
            f"{'all':<9}{name:<9}{t * 1e3:>7.2f}ms{ev:>12.1e}{ef:>10.1e}{'':>10}{anchor:>8.2f}s"
            f"{anchor / t:>9.0f}  {summary[-1][-1]}"
        )
    print("\n| row | median | target | anchor | ratio | error | verdict |\n|---|---|---|---|---|---|---|")
    for name, t, ev, ef, verdict in summary:
        print(
            f"| 3-D cell + flux, 6 pursuers, {name} ({n_configs} configs) | {t * 1e3:.2f} ms "
            f"| <= 5 ms at vol err <= 1e-4, flux err <= 1e-3 | levels 6-7 reference {anchor:.2f} s "
            f"| {t / anchor:.2g}x | vol err {ev:.1e}, flux err {ef:.1e} | {verdict} |"
        )


if __name__ == "__main__":
    main()
