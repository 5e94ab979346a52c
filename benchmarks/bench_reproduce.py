"""Time ``python -m pursuit reproduce`` (900 episodes with the baselines; target: <= 8 s on 2 cores).

Run::

    python benchmarks/bench_reproduce.py [--repeat 3] [--figures] [-- extra reproduce options]

Times the episodes only (``--no-figures``) unless ``--figures`` is given, and
prints the wall time of each run, the median against the target, and the
summary table of the last run.  Each run writes to a temporary directory that
is removed afterwards (nothing of it is printed).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import tempfile
import time

#: issue 11's target for the episodes of the default reproduce run
TARGET_S = 8.0


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="number of timed runs (default 1)")
    ap.add_argument("--figures", action="store_true", help="also draw the figures (not in the target)")
    ap.add_argument("extra", nargs="*", help="further reproduce options (after --)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    times, stdout = [], ""
    for _ in range(args.repeat):
        with tempfile.TemporaryDirectory() as out:
            cmd = [sys.executable, "-m", "pursuit", "reproduce", "--out", out, "--quiet", *args.extra]
            if not args.figures:
                cmd.append("--no-figures")
            t0 = time.perf_counter()
            run = subprocess.run(cmd, capture_output=True, text=True, check=True)
            times.append(time.perf_counter() - t0)
            stdout = "\n".join(line for line in run.stdout.splitlines() if out not in line)
    print(stdout)
    med = statistics.median(times)
    what = "with figures" if args.figures else "episodes only"
    passed = "PASS" if med <= TARGET_S else "MISS"
    verdict = "" if args.figures else f" (target <= {TARGET_S:.0f} s: {passed})"
    print(f"reproduce wall time, {what}: runs {[round(t, 1) for t in times]} s, median {med:.1f} s{verdict}")


if __name__ == "__main__":
    main(sys.argv[1:])
