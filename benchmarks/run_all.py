"""Run every benchmark of issue 11, one after another, and end with one table of their rows.

Run ``python benchmarks/run_all.py`` (options: ``--quick``, ``--only NAME ...``,
``--pytest``, ``--markdown FILE``).

Each benchmark script (:data:`SCRIPTS`: ``bench_sdp_speed``,
``bench_sdp_fallback``, ``bench_pursuit``, ``bench_cell3d`` when it exists,
``bench_large_teams``, ``bench_batched``, ``bench_reproduce``) runs as a
subprocess (``python benchmarks/<name>.py``) in that order, its output
(stdout and stderr) echoed as it comes; a script that is not there is
reported as skipped.  ``--pytest`` adds the default test suite
(``python -m pytest -q``; serially, with a note, where pytest-xdist is
missing), timed against the 90 s budget.  ``--quick`` passes fewer repeats
to each script (only options its ``--help`` lists) and skips
``bench_reproduce`` (unless ``--only`` names it); ``--only`` runs the named
scripts only (with or without the ``bench_`` prefix; ``pytest`` for the
test suite).  The machine may be shared: the load averages before and
after are printed, and the ratios (each measured within one script's
run) are the numbers to judge.

**The row convention.**  A benchmark reports each row that has a target by
printing one line that is a markdown table row of exactly seven cells::

    | row | median | target | anchor | ratio | error | PASS |

* ``row``: what is measured (unique within the script, e.g. ``SDP minkowski sum d=2``);
* ``median``: the row's median time, with its unit (``1.23 ms``);
* ``target``: the issue's target (``<= 2.5x anchor``, ``<= 10 us``);
* ``anchor``: what the row is compared with and its median time measured in
  the same run (``direct Clarabel 0.49 ms``), or ``-``;
* ``ratio``: median / anchor (``1.83x``), or ``-``;
* ``error``: the accuracy next to the time (``vol err 3e-09``), or ``-``;
* the verdict, ``PASS`` or ``MISS`` (whether the row meets its target).

Cells are free text without ``|``; leading and trailing blanks are
stripped.  A markdown header (``| row | median | ... | verdict |``) and
separator may precede the rows: they have no verdict cell and are ignored.
The summary table at the end lists every such row of every script, in
order, with the script's name; it is printed as markdown (and written to
``--markdown FILE``), ready for the README.

Scripts that do not print such lines yet are read by a parser of their
current format (:data:`LEGACY`): ``bench_pursuit``'s and ``bench_cell3d``'s
lines ending in ``PASS``/``MISS``, ``bench_reproduce``'s ``reproduce wall
time ... (target <= 8 s: PASS)`` and ``bench_large_teams``'s rows with a
target (no verdict printed: ``PASS`` when their ``filt/target`` ratio is at
most 1).  A script with neither shows up as ``no PASS/MISS rows``.

The exit status is 1 if a script failed (non-zero exit status), else 0: a
MISS is a measurement, not a failure.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

#: The benchmark scripts of issue 11, in the order they run.
SCRIPTS = (
    "bench_sdp_speed",
    "bench_sdp_fallback",
    "bench_pursuit",
    "bench_cell3d",
    "bench_large_teams",
    "bench_batched",
    "bench_reproduce",
)
#: Options for a normal run (before any ``--quick`` options).
DEFAULT_ARGS: dict[str, list[str]] = {"bench_sdp_fallback": ["--cases", "30"]}
#: ``--quick``: option -> value per script; an option is passed only if the script's ``--help`` lists it.
QUICK_ARGS: dict[str, dict[str, str]] = {
    # (the default 30 ms batches: shorter ones inflate the library's times on a loaded machine)
    "bench_sdp_speed": {"--rounds": "7", "--no-profile": ""},
    "bench_sdp_fallback": {"--cases": "10", "--ops": "fused"},
    "bench_pursuit": {"--repeats": "50"},
    "bench_cell3d": {"--repeats": "3", "--quick": ""},
    "bench_large_teams": {"--repeats": "3", "--configs": "1"},
    "bench_batched": {"--repeats": "3", "--loop": "100"},
}
#: ``--quick`` skips these.
SLOW = ("bench_reproduce",)
#: The default test suite's budget (issue 11 / the architecture issue), seconds.
PYTEST_TARGET_S = 90.0
VERDICTS = ("PASS", "MISS")
FIELDS = ("row", "median", "target", "anchor", "ratio", "error", "verdict")


@dataclass(frozen=True)
class Row:
    """One benchmark row: the seven cells of the convention and the script it came from."""

    script: str
    row: str
    median: str
    target: str
    anchor: str
    ratio: str
    error: str
    verdict: str

    def cells(self) -> list[str]:
        return [self.script, *(getattr(self, f) for f in FIELDS)]


def format_row(*cells: object) -> str:
    """The convention's line ``| c1 | ... | c7 |`` (seven cells, the last ``PASS`` or ``MISS``)."""
    if len(cells) != len(FIELDS) or str(cells[-1]) not in VERDICTS:
        raise ValueError(f"a row has {len(FIELDS)} cells ending in PASS or MISS, got {cells!r}")
    text = [str(c).replace("|", "/").strip() or "-" for c in cells]
    return "| " + " | ".join(text) + " |"


def format_header() -> str:
    """The markdown header and separator of a script's rows."""
    return "| " + " | ".join(FIELDS) + " |\n" + "|" + "---|" * len(FIELDS)


def parse_line(line: str, script: str = "") -> Row | None:
    """The :class:`Row` of one line in the convention, or ``None``."""
    s = line.strip()
    if not (s.startswith("|") and s.endswith("|")) or len(s) < 2:
        return None
    cells = [c.strip() for c in s[1:-1].split("|")]
    if len(cells) != len(FIELDS) or cells[-1] not in VERDICTS:
        return None
    return Row(script, *cells)


# ----------------------------------------------------------------------------
# the current formats of scripts that do not print the convention's lines
_PURSUIT = re.compile(
    r"^(?P<row>\S.*?)\s+(?P<med>[\d.]+)us\s+(?P<min>[\d.]+)us\s+(?P<target>[\d.]+)us"
    r"\s+(?P<err>\S+)\s+(?P<tol>\S+)\s+(?P<verdict>PASS|MISS)\s*$"
)
_REPRODUCE = re.compile(
    r"^reproduce wall time, (?P<what>[^:]+):.*?median (?P<med>[\d.]+) s"
    r" \(target <= (?P<target>[\d.]+) s: (?P<verdict>PASS|MISS)\)"
)


def _legacy_pursuit(line: str, script: str) -> Row | None:
    m = _PURSUIT.match(line.rstrip())
    if m is None:
        return None
    target, err = f"<= {m['target']} us at err <= {m['tol']}", f"area rel. err {m['err']}"
    return Row(script, m["row"].strip(), f"{m['med']} us", target, "-", "-", err, m["verdict"])


def _legacy_reproduce(line: str, script: str) -> Row | None:
    m = _REPRODUCE.match(line.strip())
    if m is None:
        return None
    row = f"reproduce ({m['what']})"
    return Row(script, row, f"{m['med']} s", f"<= {m['target']} s", "-", "-", "-", m["verdict"])


_CELL3D = re.compile(
    r"^(?P<config>\S+)\s+(?P<setting>\S+)\s+(?P<med>[\d.]+)ms\s+(?P<verr>\S+)\s+(?P<ferr>\S+)\s+"
    r"(?:\d+\s+)?(?P<anchor>[\d.]+)s\s+[\d.]+\s+(?P<verdict>PASS|MISS)\s*$"
)
_LARGE_TEAMS = re.compile(
    r"^\s*(?P<N>\d+)\s+\d+\s+\d+\s+[\d.]+\s+(?P<fil>[\d.]+)\s+(?:[\d.]+|skipped)\s+(?P<vor>[\d.]+)"
    r"\s+(?P<fv>[\d.]+)\s+(?P<target>[\d.]+)\s+(?P<ft>[\d.]+)\s+(?P<aerr>\S+)\s+(?P<ferr>\S+)\s*$"
)


def _legacy_cell3d(line: str, script: str) -> Row | None:
    m = _CELL3D.match(line.rstrip())
    if m is None:
        return None
    med, anchor = float(m["med"]) * 1e-3, float(m["anchor"])
    return Row(
        script,
        f"3-D cell + flux, {m['config']}, {m['setting']}",
        f"{m['med']} ms",
        "<= 5 ms at vol err <= 1e-4, flux err <= 1e-3",
        f"dense reference {m['anchor']} s",
        f"{med / anchor:.2g}x",
        f"vol err {m['verr']}, flux err {m['ferr']}",
        m["verdict"],
    )


def _legacy_large_teams(line: str, script: str) -> Row | None:
    """A row with a target; the verdict is its printed ``filt/target`` ratio ``<= 1``."""
    m = _LARGE_TEAMS.match(line)
    if m is None:
        return None
    return Row(
        script,
        f"2-D cell + flux, N={m['N']} (prefilter)",
        f"{m['fil']} ms",
        f"<= {m['target']} ms",
        f"scipy Voronoi {m['vor']} ms",
        f"{m['fv']}x",
        f"vs full cell: area {m['aerr']}, flux {m['ferr']}",
        "PASS" if float(m["ft"]) <= 1.0 else "MISS",
    )


#: Parsers of the current output of scripts that do not follow the convention (used only when a
#: script printed no line in the convention).
LEGACY: dict[str, Callable[[str, str], Row | None]] = {
    "bench_pursuit": _legacy_pursuit,
    "bench_reproduce": _legacy_reproduce,
    "bench_cell3d": _legacy_cell3d,
    "bench_large_teams": _legacy_large_teams,
}


def parse_output(text: str, script: str) -> list[Row]:
    """Every row of a script's output: the convention's lines, else its legacy format's."""
    rows = [r for r in (parse_line(line, script) for line in text.splitlines()) if r is not None]
    legacy = LEGACY.get(script)
    if rows or legacy is None:
        return rows
    return [r for r in (legacy(line, script) for line in text.splitlines()) if r is not None]


def summary_table(rows: Iterable[Row]) -> str:
    """The markdown table of ``rows`` (benchmark, then the seven cells)."""
    lines = ["| benchmark | " + " | ".join(FIELDS) + " |", "|" + "---|" * (len(FIELDS) + 1)]
    lines += ["| " + " | ".join(r.cells()) + " |" for r in rows]
    return "\n".join(lines)


# ----------------------------------------------------------------------------
# running the scripts
def normalise(name: str) -> str:
    """``"sdp_speed"``, ``"bench_sdp_speed"`` or ``"bench_sdp_speed.py"`` -> ``"bench_sdp_speed"``."""
    name = name.removesuffix(".py")
    return name if name.startswith("bench_") else f"bench_{name}"


def _help(path: Path) -> str:
    out = subprocess.run([sys.executable, str(path), "--help"], capture_output=True, text=True, cwd=ROOT)
    return out.stdout


def command(name: str, quick: bool) -> list[str]:
    """The command line of one script (quick options only where its ``--help`` lists them)."""
    path = HERE / f"{name}.py"
    args = list(DEFAULT_ARGS.get(name, []))
    if quick and QUICK_ARGS.get(name):
        helptext = _help(path)
        for opt, value in QUICK_ARGS[name].items():
            if re.search(rf"(^|[\s,\[]){re.escape(opt)}\b", helptext):
                if opt in args:  # a quick value replaces the default one
                    i = args.index(opt)
                    del args[i : i + 2]
                args += [opt] + ([value] if value else [])
    return [sys.executable, str(path), *args]


def run(cmd: list[str]) -> tuple[int, str, float]:
    """Run ``cmd`` from the repository root, echoing its output; ``(status, output, seconds)``."""
    t0 = time.perf_counter()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    with subprocess.Popen(
        cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
    ) as proc:
        assert proc.stdout is not None
        lines = []
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            lines.append(line)
        status = proc.wait()
    return status, "".join(lines), time.perf_counter() - t0


def pytest_command() -> tuple[list[str], str]:
    """The default suite's command line, and a note if it cannot run as configured.

    The suite's options (``pyproject.toml``) include ``-n auto``, which needs
    pytest-xdist (the ``test`` extra); without it the suite runs serially
    (the same tests, ``-o addopts=...`` without ``-n``), which the note says.
    """
    cmd = [sys.executable, "-m", "pytest", "-q"]
    if importlib.util.find_spec("xdist") is not None:
        return cmd, ""
    return [*cmd, "-o", "addopts=-ra -m 'not slow'"], " (serial: pytest-xdist is not installed)"


def pytest_row(status: int, output: str, seconds: float, note: str = "") -> Row:
    """The default suite's row: wall time against :data:`PYTEST_TARGET_S`, its pass count as 'error'."""
    tail = [line for line in output.splitlines() if re.search(r"\d+ (passed|failed)", line)]
    counts = tail[-1].strip("= ").split(" in ")[0] if tail else f"exit status {status}"
    verdict = "PASS" if status == 0 and seconds <= PYTEST_TARGET_S else "MISS"
    target = f"<= {PYTEST_TARGET_S:.0f} s"
    return Row("pytest", f"default suite{note}", f"{seconds:.0f} s", target, "-", "-", counts, verdict)


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, and skip bench_reproduce")
    ap.add_argument(
        "--only", nargs="+", metavar="NAME", help="run only these scripts (e.g. sdp_speed batched pytest)"
    )
    ap.add_argument("--pytest", action="store_true", help="also time the default test suite")
    ap.add_argument("--markdown", metavar="FILE", help="also write the summary table to FILE")
    args = ap.parse_args(argv)
    names = list(SCRIPTS)
    if args.only:
        wanted = [n if n == "pytest" else normalise(n) for n in args.only]
        unknown = [n for n in wanted if n not in (*SCRIPTS, "pytest")]
        if unknown:
            ap.error(f"unknown benchmark(s) {unknown}; choose from {[*SCRIPTS, 'pytest']}")
        names = [n for n in SCRIPTS if n in wanted]
        args.pytest = args.pytest or "pytest" in wanted
    elif args.quick:
        names = [n for n in names if n not in SLOW]
    print(f"load average before: {_load()} on {os.cpu_count()} cores", flush=True)
    rows, failed, notes = [], [], []
    t_start = time.perf_counter()
    for name in names:
        if not (HERE / f"{name}.py").exists():
            notes.append(f"{name}: skipped (not present)")
            continue
        cmd = command(name, args.quick)
        print(f"\n=== {name}: {shlex.join(['python', *cmd[1:]])}", flush=True)
        status, output, seconds = run(cmd)
        found = parse_output(output, name)
        rows += found
        notes.append(f"{name}: {len(found) or 'no PASS/MISS'} rows, {seconds:.0f} s, exit status {status}")
        if status != 0:
            failed.append(name)
    if args.pytest:
        cmd, note = pytest_command()
        print(f"\n=== pytest: {shlex.join(['python', *cmd[1:]])}{note}", flush=True)
        status, output, seconds = run(cmd)
        rows.append(pytest_row(status, output, seconds, note))
        notes.append(f"pytest: {seconds:.0f} s, exit status {status}{note}")
    table = summary_table(rows)
    n_pass = sum(r.verdict == "PASS" for r in rows)
    print(f"\n=== summary ({time.perf_counter() - t_start:.0f} s; load average after: {_load()})")
    print("\n".join(notes))
    print()
    print(table)
    failures = f"; failed: {', '.join(failed)}" if failed else ""
    print(f"\n{n_pass} PASS, {len(rows) - n_pass} MISS{failures}")
    if args.markdown:
        Path(args.markdown).write_text(table + "\n")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
