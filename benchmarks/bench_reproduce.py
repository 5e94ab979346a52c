"""Time ``python -m pursuit reproduce`` with its defaults (target: <= 120 s on 2 cores).

Run::

    python benchmarks/bench_reproduce.py [--repeat 1] [extra reproduce options]

Prints the wall time of each run and the median, and the summary table.
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time

TARGET_S = 120.0


def main(argv):
    repeat = 1
    if argv[:1] == ["--repeat"]:
        repeat, argv = int(argv[1]), argv[2:]
    times = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as out:
            t0 = time.perf_counter()
            run = subprocess.run(
                [sys.executable, "-m", "pursuit", "reproduce", "--out", out, "--quiet", *argv],
                capture_output=True,
                text=True,
                check=True,
            )
            times.append(time.perf_counter() - t0)
    print(run.stdout)
    med = statistics.median(times)
    print(
        f"reproduce wall time: runs {[round(t, 1) for t in times]} s, median {med:.1f} s "
        f"(target <= {TARGET_S:.0f} s: {'PASS' if med <= TARGET_S else 'MISS'})"
    )


if __name__ == "__main__":
    main(sys.argv[1:])
