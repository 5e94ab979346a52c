"""Gallery of uncertainty-aware safe-reachable sets (paper Figs. 4, 6, 7).

Run ``python examples/cell_gallery.py --out out/gallery``; writes PNG files
(headless, matplotlib Agg) in a few seconds:

* ``cell_2d.png``: three pursuers around an ellipse, boundary pieces by owner (Fig. 4);
* ``policy_2d.png``: the same pursuers without (Sigma = 0) and with uncertainty,
  with the area-minimizing velocities (Fig. 7);
* ``cell_3d.png``: six pursuers around a shaded ellipsoid, cell surface by
  owner, two views (Fig. 6), when :mod:`pursuit.cell3d` is available;
* ``unbounded_2d.png``: two pursuers that do not surround the estimate: the
  unbounded cell inside the frame, marked where it leaves it.
"""

from __future__ import annotations

import argparse
import pathlib

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pursuit import AreaMinimizingPolicy, SafeReachableSet
from pursuit.plot import plot_cell
from setmem import Ellipsoid


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/gallery", help="output directory")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    E = Ellipsoid([0.0, 0.0], [[1.2, 0.5], [0.5, 0.6]])
    P = np.array([[2.6, 0.4], [-1.6, 2.2], [-1.2, -2.4]])
    S = SafeReachableSet(E, P)
    ax = plot_cell(S)
    ax.figure.savefig(out / "cell_2d.png", dpi=120, bbox_inches="tight")
    plt.close(ax.figure)

    ax = plot_cell(SafeReachableSet(E, P[:2]))
    ax.figure.savefig(out / "unbounded_2d.png", dpi=120, bbox_inches="tight")
    plt.close(ax.figure)

    P4 = np.array([[2.4, 0.6], [-0.4, 2.5], [-2.3, -0.3], [0.6, -2.6]])
    fig, axes = plt.subplots(1, 2, figsize=(10, 5))
    policy = AreaMinimizingPolicy(speed=1.0)
    for ax, est, title in (
        (axes[0], Ellipsoid.point([0.0, 0.0]), "no uncertainty"),
        (axes[1], Ellipsoid([0.0, 0.0], [[1.4, 0.6], [0.6, 0.5]]), "with uncertainty"),
    ):
        S = SafeReachableSet(est, P4)
        plot_cell(S, ax=ax, velocities=policy.velocities(S))
        ax.set_title(f"{title}: area = {S.area:.3g} m^2")
    fig.savefig(out / "policy_2d.png", dpi=120, bbox_inches="tight")
    plt.close(fig)

    try:
        E3 = Ellipsoid([0.0, 0.0, 0.0], np.diag([0.8, 0.4, 0.25]))
        P6 = np.vstack([2.2 * np.eye(3), -2.2 * np.eye(3)]) + 0.3 * np.array(
            [[0, 1, 0], [0, 0, 1], [1, 0, 0], [0, -1, 0], [0, 0, -1], [-1, 0, 0]]
        )
        S3 = SafeReachableSet(E3, P6)
    except ImportError as exc:  # the 3-D cell is optional
        print(f"skipping the 3-D figure: {exc}")
    else:
        ax = plot_cell(S3)  # two views of the cell (its figure holds both)
        ax.figure.savefig(out / "cell_3d.png", dpi=120, bbox_inches="tight")
        plt.close(ax.figure)
    for f in sorted(out.glob("*.png")):
        print(f)


if __name__ == "__main__":
    main()
