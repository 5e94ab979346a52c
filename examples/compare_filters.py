"""Compare the set-membership filter variants on the same tracking problems.

A target with bounded speed moves in 2-D and in 3-D (``x+ = x + w``, ``|w| <=
v dt``) and is measured with bounded, anisotropic noise (``y = x + v``, ``v`` in
an ellipsoid; drawn on the boundary of its set half of the time, the worst
case for a set-membership filter).  Every method filters the *same* truth and
measurements:

- ``sdp``: predict (SDP Minkowski sum) then update (SDP intersection);
- ``fused sdp``: one SDP for ``(E + W) ∩ M`` (a filter with ``method="fused"``
  stepped by ``predict_update``; ``setmem.predict_update`` is the pure twin);
- ``volume`` / ``trace``: the closed-form families, determinant- and
  trace-optimal.

For each method the table gives the mean estimate volume relative to ``sdp``,
the number of steps whose estimate missed the truth (must be 0), and the
median wall time per step.  With matplotlib installed, each method's volume
divided by the SDP's over time is saved to ``--out``/compare_filters.png.

Run::

    python examples/compare_filters.py --steps 300 --out out/compare
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np

from setmem import Ellipsoid, Measurement, SetMembershipFilter

#: table label -> the filter's method
METHODS = {"sdp": "sdp", "fused sdp": "fused", "volume": "volume", "trace": "trace"}


def simulate(dim, steps, rng, speed=1.0):
    """Truth and measurements of one seeded tracking problem.

    Returns the prior, disturbance and noise sets, the truth ``(steps+1, dim)``
    and the measurements ``(steps, dim)``.
    """
    x0 = rng.normal(size=dim) * 5.0
    prior = Ellipsoid(x0 + rng.uniform(-1, 1, size=dim), 9.0 * np.eye(dim))  # contains x0 (|offset| < 3)
    disturbance = Ellipsoid.ball(np.zeros(dim), speed)
    A = rng.normal(size=(dim, dim))
    noise = Ellipsoid(np.zeros(dim), 0.5 * (A @ A.T) / np.trace(A @ A.T) * dim + 0.2 * np.eye(dim))
    truth = [x0]
    for _ in range(steps):
        truth.append(truth[-1] + disturbance.sample(1, rng)[0])
    truth = np.array(truth)
    on_boundary = rng.random(steps) < 0.5
    v = np.where(on_boundary[:, None], noise.sample_boundary(steps, rng), noise.sample(steps, rng))
    return prior, disturbance, noise, truth, truth[1:] + v


def run(label, prior, disturbance, noise, truth, ys):
    """Filter one problem with one method; returns volumes, violations and step times."""
    f = SetMembershipFilter(prior, method=METHODS[label])
    volumes, times, violations = [], [], 0
    for k, y in enumerate(ys):
        t0 = time.perf_counter()
        if f.method == "fused":
            f.predict_update(disturbance, Measurement(y, noise))
        else:
            f.predict(disturbance)
            f.update(y, noise)
        times.append(time.perf_counter() - t0)
        volumes.append(f.estimate.volume)
        violations += not f.estimate.contains(truth[k + 1], tol=1e-9)
    return np.array(volumes), violations, times


def compare(dim, steps, seed):
    """Run every method on one problem; returns ``{method: (volumes, violations, times)}``."""
    rng = np.random.default_rng(seed)
    problem = simulate(dim, steps, rng)
    return {m: run(m, *problem) for m in METHODS}


def table(dim, results):
    ref = results["sdp"][0]
    lines = [
        f"{dim}-D tracking, {len(ref)} steps",
        f"{'method':<10} {'volume / sdp':>13} {'violations':>11} {'median step':>12}",
    ]
    for m, (vol, viol, times) in results.items():
        lines.append(
            f"{m:<10} {np.mean(vol / ref):>13.4f} {viol:>11d} {statistics.median(times) * 1e3:>10.3f} ms"
        )
    return "\n".join(lines)


def plot(all_results, out):
    """Save each method's volume divided by the SDP's at every step (1 = the SDP), per dimension.

    The volumes themselves span decades and the four curves lie on top of
    each other; their ratios to the SDP (``sdp`` itself is the line 1) show
    the differences, which are a few per cent at most.
    """
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot (pip install '.[plot]')")
        return None
    fig, axes = plt.subplots(1, len(all_results), figsize=(5.5 * len(all_results), 3.8), squeeze=False)
    styles = {"sdp": ("k", "-", 2.0), "fused sdp": ("tab:orange", "--", 1.4),
              "volume": ("tab:blue", "-", 1.2), "trace": ("tab:green", ":", 1.6)}  # fmt: skip
    for ax, (dim, results) in zip(axes[0], all_results.items()):
        ref = results["sdp"][0]
        step = np.arange(1, len(ref) + 1)
        for m, (vol, _, _) in results.items():
            colour, ls, lw = styles.get(m, (None, "-", 1.2))
            ratio = vol / ref
            ax.plot(step, ratio, color=colour, ls=ls, lw=lw, label=f"{m} (mean {np.mean(ratio):.4f})")
        ax.set(title=f"{dim}-D tracking", xlabel="step", ylabel="estimate volume / SDP volume (-)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "compare_filters.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _positive(text):
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _non_negative(text):
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {value}")
    return value


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter
    )
    parser.add_argument("--steps", type=_positive, default=200, help="filter steps per problem")
    parser.add_argument("--seed", type=_non_negative, default=0, help="seed (2-D uses seed+2, 3-D seed+3)")
    parser.add_argument("--out", type=Path, default=Path("out/compare"), help="directory of the plot")
    args = parser.parse_args(argv)
    all_results = {dim: compare(dim, args.steps, args.seed + dim) for dim in (2, 3)}
    for dim, results in all_results.items():
        print(table(dim, results), end="\n\n")
    path = plot(all_results, args.out)
    if path:
        print(f"saved {path}")
    bad = sum(r[1] for res in all_results.values() for r in res.values())
    return 1 if bad else 0


if __name__ == "__main__":
    raise SystemExit(main())
