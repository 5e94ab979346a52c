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
median wall time per step.  With matplotlib installed, the volume over time is
saved to ``--out``.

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
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib not installed: no plot (pip install '.[plot]')")
        return None
    fig, axes = plt.subplots(1, len(all_results), figsize=(5 * len(all_results), 3.6))
    for ax, (dim, results) in zip(np.atleast_1d(axes), all_results.items()):
        for m, (vol, _, _) in results.items():
            ax.semilogy(vol, label=m, lw=1.2)
        ax.set(title=f"{dim}-D tracking", xlabel="step", ylabel="estimate volume")
        ax.legend()
    fig.tight_layout()
    out.mkdir(parents=True, exist_ok=True)
    path = out / "compare_filters.png"
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("out/compare"))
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
