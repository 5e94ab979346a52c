"""Time ``python -m pursuit reproduce`` (900 episodes with the baselines; target: <= 8 s on 2 cores).

Run::

    python benchmarks/bench_reproduce.py [--repeat 3] [--figures] [--baseline DIR] [-- reproduce options]

Times the episodes only (``--no-figures``) unless ``--figures`` is given, and
prints the wall and CPU time (user + system of the run's processes, workers
included) of each run, the median against the target, and the summary table
of the last run.  ``--baseline DIR`` also runs the same command on another
copy of the code (``PYTHONPATH=DIR``, e.g. an untouched checkout of the last
commit), interleaved with this one (the machine may be loaded: compare the
two in the same run), prints both medians and their ratios, and checks that
the two ``summary.json`` agree in every number (only the wall time may
differ).  Each run writes to a temporary directory that is removed
afterwards (nothing of it is printed), and runs there, so that ``python -m``
imports the code of ``PYTHONPATH`` (this checkout, or ``DIR``), not of the
current directory.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

#: issue 11's target for the episodes of the default reproduce run
TARGET_S = 8.0
#: this checkout (the code timed unless --baseline names another)
ROOT = Path(__file__).resolve().parents[1]
#: keys of summary.json that may differ between two runs of the same episodes
VOLATILE = ("wall_time_s", "out")


def _children_cpu() -> float:
    """User + system CPU seconds of the finished child processes so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(cmd: list[str], code: Path) -> tuple[float, float, str, Any]:
    """A run of the code at ``code``: wall s, CPU s, stdout (less the run directory), summary.json."""
    env = {**os.environ, "PYTHONPATH": str(code)}
    with tempfile.TemporaryDirectory() as out:
        cpu0, t0 = _children_cpu(), time.perf_counter()
        run = subprocess.run(
            [*cmd, "--out", out], capture_output=True, text=True, check=True, env=env, cwd=out
        )
        wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
        stdout = "\n".join(line for line in run.stdout.splitlines() if out not in line)
        summary = json.loads((Path(out) / "summary.json").read_text())
    return wall, cpu, stdout, summary


def _differences(a: Any, b: Any, path: str = "") -> list[str]:
    """Where two summary.json documents differ (every number, NaN equal to NaN), volatile keys aside."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}/{k}: only in one" for k in set(a) ^ set(b) if k not in VOLATILE]
        for k in set(a) & set(b):
            if k not in VOLATILE:
                out += _differences(a[k], b[k], f"{path}/{k}")
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{path}: lengths {len(a)} and {len(b)}"]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, f"{path}[{i}]")]
    same = a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)
    return [] if same else [f"{path}: {a!r} and {b!r}"]


def main(argv: list[str]) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="number of timed runs (default 1)")
    ap.add_argument("--figures", action="store_true", help="also draw the figures (not in the target)")
    ap.add_argument("--baseline", metavar="DIR", help="also time the code at DIR (PYTHONPATH), interleaved")
    ap.add_argument("extra", nargs="*", help="further reproduce options (after --)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error("--repeat must be >= 1")
    cmd = [sys.executable, "-m", "pursuit", "reproduce", "--quiet", *args.extra]
    if not args.figures:
        cmd.append("--no-figures")
    envs = {"this": ROOT}
    if args.baseline:
        envs["baseline"] = Path(args.baseline).resolve()
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in envs}
    summaries: dict[str, Any] = {}
    stdout = ""
    for r in range(args.repeat):
        for name in list(envs) if r % 2 == 0 else list(envs)[::-1]:  # alternate which goes first
            wall, cpu, text, summaries[name] = _run(cmd, envs[name])
            times[name].append((wall, cpu))
            stdout = text if name == "this" else stdout
    print(stdout)
    what = "with figures" if args.figures else "episodes only"
    med: dict[str, tuple[float, float]] = {}
    for name, runs in times.items():
        med[name] = (statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs))
        walls, cpus = [round(w, 1) for w, _ in runs], [round(c, 1) for _, c in runs]
        w, c = med[name]
        print(f"{name}: wall {walls} s, CPU {cpus} s; median wall {w:.1f} s, CPU {c:.1f} s")
    passed = "PASS" if med["this"][0] <= TARGET_S else "MISS"
    verdict = "" if args.figures else f" (target <= {TARGET_S:.0f} s: {passed})"
    print(f"reproduce wall time, {what}: median {med['this'][0]:.1f} s{verdict}")
    if args.baseline:
        (w, c), (wb, cb) = med["this"], med["baseline"]
        print(f"this / baseline: wall {w / wb:.3f}, CPU {c / cb:.3f}")
        diff = _differences(summaries["baseline"], summaries["this"])
        print("summary.json: every number equal" if not diff else f"summary.json DIFFERS: {diff[:5]}")


if __name__ == "__main__":
    main(sys.argv[1:])
