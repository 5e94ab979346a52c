"""One pursuit episode with the paper's defaults (Section 5), and its figure.

Four pursuers chase one evader whose position they only know through a
shared set-membership estimate; the measurement noise is proportional to the
smallest pursuer-evader distance.  Prints the outcome and saves the
trajectories (``episode.png``), four snapshots (``snapshots.png``) and the
recorded arrays (``episode.npz``) to ``--out``.

Run::

    python examples/pursuit_demo.py --out out/demo
    python examples/pursuit_demo.py --strategy largest_gap --steps 30
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pursuit.evaders import EVADERS
from pursuit.plot import fig_snapshots
from pursuit.scenarios import random_scenario
from pursuit.simulation import FILTERS, POLICIES, PursuitConfig, simulate


def _integer(least):
    def check(text):
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < least:
            raise argparse.ArgumentTypeError(f"must be an integer >= {least}, got {text!r}")
        return value

    return check


def parse_args(argv=None):
    """The options (an unknown option or a bad value is an error: exit status 2)."""
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--out", type=Path, default=Path("out/demo"), help="output directory")
    parser.add_argument("--seed", type=_integer(0), default=0, help="seed of the scenario and the noise")
    parser.add_argument("--strategy", choices=sorted(EVADERS), default="area_max", help="evader strategy")
    parser.add_argument("--policy", choices=POLICIES, default="area_min", help="pursuer policy")
    parser.add_argument("--filter", choices=FILTERS, default="volume", help="set-membership filter")
    parser.add_argument(
        "--steps", "--max-steps", dest="steps", type=_integer(1), default=300, help="step limit"
    )
    parser.add_argument("--substeps", type=_integer(1), default=1, help="control steps per measurement")
    return parser.parse_args(argv)


def main(argv=None):
    args = parse_args(argv)

    scenario = random_scenario(args.seed)
    config = PursuitConfig(
        max_steps=args.steps, filter=args.filter, policy=args.policy, substeps=args.substeps
    )
    result = simulate(scenario, args.strategy, config, rng=np.random.default_rng(args.seed))

    d0, d1 = result.min_distance[0], result.min_distance[-1]
    outcome = (
        f"captured at t = {result.capture_time:g}"
        if result.captured
        else f"not captured in {result.steps} steps"
    )
    print(f"{args.strategy} evader vs {args.policy} pursuers ({args.filter} filter): {outcome}")
    print(f"closest pursuer: {d0:.2f} -> {d1:.2f};  largest eigenvalue of Sigma: "
          f"{result.max_eig[0]:.2f} -> {result.max_eig[-1]:.3g}")  # fmt: skip
    print(f"truth outside the estimate at {result.containment_violations} of {result.steps + 1} records; "
          f"largest relative cell growth from a pursuer move: {result.max_area_increase:.3g}")  # fmt: skip

    args.out.mkdir(parents=True, exist_ok=True)
    ax = result.plot()
    ax.figure.savefig(args.out / "episode.png", dpi=120, bbox_inches="tight")
    plt.close(ax.figure)
    fig_snapshots(result, args.out / "snapshots.png")
    result.to_npz(args.out / "episode.npz")
    print(f"saved {args.out / 'episode.png'}, {args.out / 'snapshots.png'}, {args.out / 'episode.npz'}")
    return 0 if result.containment_violations == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
