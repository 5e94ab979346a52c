"""Command line: ``python -m pursuit reproduce --out DIR [options]``.

Reproduces the paper's Section 5: seeded random scenarios (4 pursuers in 2-D
by default), the uncertainty-aware area-minimizing pursuers against the
three evader strategies (area maximizing with perfect information, largest
gap, random walk), and the same scenarios with the baselines (point-Voronoi
move-to-centroid treating the estimate's centre as exact, pure pursuit).
Writes ``DIR/summary.json``, ``fig8.png``, ``fig9.png``, ``fig10.png`` and
``episode.gif`` and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ._vocabulary import FALLBACKS, FILTERS, NOISE_DRAWS, POLICIES, SENSING_MODES
from .batch import run_batch
from .results import BatchResult
from .scenarios import ScenarioSpec, random_scenarios
from .sensing import Sensing
from .simulation import PursuitConfig

PAPER_STRATEGIES = ("area_max", "largest_gap", "random_walk")


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m pursuit", description="Uncertainty-aware multi-agent pursuit."
    )
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("reproduce", help="run the paper's experiments and write the summary and figures")
    r.add_argument("--out", type=Path, required=True, help="output directory")
    r.add_argument(
        "--scenarios", type=_positive_int, default=100, help="number of random scenarios (default 100)"
    )
    r.add_argument("--seed", type=int, default=0, help="root seed (default 0)")
    r.add_argument(
        "--filter", choices=FILTERS, default="volume", help="set-membership filter (default: volume)"
    )
    r.add_argument("--sensing", choices=SENSING_MODES, default="shared", help="one shared or one per pursuer")
    r.add_argument(
        "--workers",
        type=_positive_int,
        default=os.cpu_count() or 1,
        help="worker processes (default: all cores)",
    )
    r.add_argument("--dim", type=int, choices=(2, 3), default=2)
    r.add_argument(
        "--pursuers", type=_positive_int, default=None, help="number of pursuers (default 4 in 2-D, 6 in 3-D)"
    )
    r.add_argument(
        "--max-steps", type=_positive_int, default=300, help="step limit of an episode (a timeout)"
    )
    r.add_argument(
        "--fallback",
        choices=FALLBACKS,
        default="point_voronoi",
        help="what area_min pursuers do when their cell is undefined or unbounded",
    )
    r.add_argument(
        "--substeps",
        type=_positive_int,
        default=1,
        help="control steps per measurement (default 1, the paper)",
    )
    r.add_argument("--noise-factor", type=float, default=0.1, help="noise radius per unit distance")
    r.add_argument("--noise-draw", choices=NOISE_DRAWS, default="mixed")
    r.add_argument("--axis-range", type=float, nargs=2, default=(1.0, 5.0), help="initial estimate semi-axes")
    r.add_argument("--distance-range", type=float, nargs=2, default=(15.0, 30.0), help="initial distances")
    r.add_argument("--no-baselines", action="store_true", help="run only the uncertainty-aware policy")
    r.add_argument("--no-figures", action="store_true")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    return p


def _table(summary: dict[str, Any]) -> str:
    rows = [("area_min", s, v) for s, v in summary["strategies"].items()]
    rows += [(p, s, v) for p, g in summary["baselines"].items() for s, v in g.items()]
    head = (
        f"{'policy':<14}{'evader':<13}{'capture':>8}{'median t':>10}{'timeouts':>9}{'violations':>11}"
        f"{'max dA/A':>11}{'fallback':>9}"
    )
    lines = [head, "-" * len(head)]
    for pol, strat, v in rows:
        med = "-" if v["median_capture_time"] is None else f"{v['median_capture_time']:.0f}"
        inc = v["max_area_increase_between_updates"]
        inc = "-" if inc is None else f"{inc:.2e}"
        lines.append(
            f"{pol:<14}{strat:<13}{v['capture_rate']:>8.0%}{med:>10}{v['timeouts']:>9}"
            f"{v['containment_violations']:>11}{inc:>11}{v['fallback_fraction']:>9.1%}"
        )
    return "\n".join(lines)


def reproduce(args: argparse.Namespace, parser: argparse.ArgumentParser | None = None) -> int:
    try:
        spec, config = _settings(args)
    except ValueError as exc:  # a bad combination of options: say so like argparse does
        if parser is None:
            raise
        parser.error(str(exc))
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    return _run(args, spec, config, out, time.perf_counter())


def _settings(args: argparse.Namespace) -> tuple[ScenarioSpec, PursuitConfig]:
    """The scenario distribution and episode settings of the command line (validated)."""
    n_pursuers = args.pursuers or (4 if args.dim == 2 else 6)
    spec = ScenarioSpec(
        dim=args.dim,
        n_pursuers=n_pursuers,
        distance_range=tuple(args.distance_range),
        axis_range=tuple(args.axis_range),
    )
    config = PursuitConfig(
        max_steps=args.max_steps,
        substeps=args.substeps,
        fallback=args.fallback,
        filter=args.filter,
        sensing=Sensing(factor=args.noise_factor, mode=args.sensing, draw=args.noise_draw),
    )
    return spec, config


def _run(args: argparse.Namespace, spec: ScenarioSpec, config: PursuitConfig, out: Path, t0: float) -> int:
    scenarios = random_scenarios(args.scenarios, args.seed, spec)
    policies = ("area_min",) if args.no_baselines else POLICIES
    batch = run_batch(
        scenarios,
        PAPER_STRATEGIES,
        policies,
        config,
        rng=args.seed,
        workers=args.workers,
        progress=not args.quiet,
    )
    batch.extra.update(scenario_spec=spec.__dict__ | {"max_tries": spec.max_tries}, scenarios=args.scenarios)
    summary = batch.summary()
    summary["config"]["wall_time_s"] = round(time.perf_counter() - t0, 2)
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    if not args.no_figures:
        _figures(batch, out, args.dim)
    print(_table(summary))
    print(f"\nwrote {out / 'summary.json'} in {summary['config']['wall_time_s']} s")
    return 0


def _figures(batch: BatchResult, out: Path, dim: int) -> None:
    from .plot import animate_episode, fig_distance, fig_max_eig, fig_snapshots

    main = batch.select("area_min")
    fig_distance(main, out / "fig8.png")
    fig_max_eig(main, out / "fig9.png")
    if dim == 2:
        # the longest captured run of the worst-case evader shows the most
        run = max(
            (e for e in main if e.meta["strategy"] == "area_max"),
            key=lambda e: (e.captured, e.steps),
            default=main[0],
        )
        fig_snapshots(run, out / "fig10.png")
        animate_episode(run, out / "episode.gif")


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.command == "reproduce":
        return reproduce(args, parser)
    return 2  # pragma: no cover - argparse rejects unknown commands


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
