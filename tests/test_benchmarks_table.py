"""``benchmarks/run_all.py``: the row convention's parser, the legacy formats, the command line.

Fast: sample lines only (no benchmark is run), plus ``--help`` in a subprocess.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_PATH = ROOT / "benchmarks" / "run_all.py"
_spec = importlib.util.spec_from_file_location("_bench_run_all", _PATH)
assert _spec is not None and _spec.loader is not None
run_all = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = run_all  # (its dataclasses look their module up)
_spec.loader.exec_module(run_all)

SAMPLE = """\
load average before: 5.83 2.97 2.10 on 2 cores
| row | median | target | anchor | ratio | error | verdict |
|---|---|---|---|---|---|---|
| SDP minkowski sum (2 sets), d=2 | 3.181 ms | <= 2.5x anchor | direct 2.157 ms | 1.47x | -7e-09 | PASS |
|  SDP fused, d=5  |  38.9 ms | <= 2.5x anchor | direct Clarabel 12.1 ms | 3.21x | vol err 1.0e-08 |  MISS  |
| batched minkowski_sum (volume) | 1.87 us | - | single-set call 217.0 us | 0.0086x | 3.6e-08 | - |
| too | few | cells | PASS |
| a | b | c | d | e | f | g | PASS |
| a | b | c | d | e | f | pass |
text | a | b | c | d | e | f | PASS |
3 PASS, 0 MISS
"""


def test_parser_reads_the_convention_and_nothing_else():
    rows = run_all.parse_output(SAMPLE, "bench_x")
    assert [r.verdict for r in rows] == ["PASS", "MISS"]
    first, second = rows
    assert first == run_all.Row(
        "bench_x",
        "SDP minkowski sum (2 sets), d=2",
        "3.181 ms",
        "<= 2.5x anchor",
        "direct 2.157 ms",
        "1.47x",
        "-7e-09",
        "PASS",
    )
    assert (second.row, second.median, second.ratio, second.verdict) == (
        "SDP fused, d=5",
        "38.9 ms",
        "3.21x",
        "MISS",
    )


def test_format_row_round_trips_and_checks_its_cells():
    line = run_all.format_row("r | x", "1 ms", "<= 2 ms", "-", "", "1e-9", "PASS")
    assert line == "| r / x | 1 ms | <= 2 ms | - | - | 1e-9 | PASS |"
    assert run_all.parse_line(line, "s") == run_all.Row(
        "s", "r / x", "1 ms", "<= 2 ms", "-", "-", "1e-9", "PASS"
    )
    with pytest.raises(ValueError):
        run_all.format_row("r", "1 ms", "-", "-", "-", "-", "ok")
    with pytest.raises(ValueError):
        run_all.format_row("r", "1 ms", "PASS")
    header = run_all.format_header().splitlines()
    assert [run_all.parse_line(h) for h in header] == [None, None]


def test_legacy_formats_of_scripts_not_following_the_convention():
    pursuit = (
        "case                              median         min    target   rel.err     tol  result\n"
        "2-D, 4 pursuers                   1600us       780us     300us   1.2e-05   1e-04  MISS\n"
        "2-D, 4 pursuers, square 5          290us       200us     300us   3.0e-06   1e-04  PASS\n"
        "3-D, 6 pursuers: skipped (no module named pursuit.cell3d)\n"
    )
    rows = run_all.parse_output(pursuit, "bench_pursuit")
    assert [(r.row, r.median, r.verdict) for r in rows] == [
        ("2-D, 4 pursuers", "1600 us", "MISS"),
        ("2-D, 4 pursuers, square 5", "290 us", "PASS"),
    ]
    assert rows[0].target == "<= 300 us at err <= 1e-04" and rows[0].error == "area rel. err 1.2e-05"
    reproduce = (
        "reproduce wall time, episodes only: runs [16.2, 15.9] s, median 16.1 s (target <= 8 s: MISS)\n"
    )
    (row,) = run_all.parse_output(reproduce, "bench_reproduce")
    assert (row.row, row.median, row.target, row.verdict) == (
        "reproduce (episodes only)",
        "16.1 s",
        "<= 8 s",
        "MISS",
    )
    newer = "reproduce wall time, episodes only: median 7.5 s (target <= 8 s: PASS)\n"
    assert [(r.median, r.verdict) for r in run_all.parse_output(newer, "bench_reproduce")] == [
        ("7.5 s", "PASS")
    ]
    cell3d = (
        "config   setting     median  volume err  flux err triangles   anchor anchor/x  target 5 ms\n"
        "generic  fast       60.88ms     9.3e-05   3.1e-04       376    5.70s       94  MISS\n"
        "all      default     4.51ms     4.4e-05   1.9e-04              1.53s      339  PASS\n"
    )
    rows = run_all.parse_output(cell3d, "bench_cell3d")
    assert [(r.row, r.median, r.anchor, r.ratio, r.verdict) for r in rows] == [
        ("3-D cell + flux, generic, fast", "60.88 ms", "dense reference 5.70 s", "0.011x", "MISS"),
        ("3-D cell + flux, all, default", "4.51 ms", "dense reference 1.53 s", "0.0029x", "PASS"),
    ]
    assert rows[0].error == "vol err 9.3e-05, flux err 3.1e-04"
    teams = (
        "    N  kept owners prefilter      filt      full  Voronoi filt/Vor target filt/target area err\n"
        "  256    17      9      0.47      4.16       3.5     1.23   3.40      -      -  0.0e+00  0.0e+00\n"
        " 1000    17     10      0.66      3.31       4.2     5.26   0.63     20   0.17  0.0e+00  0.0e+00\n"
        " 4000    16      8      1.49     63.95   skipped    34.36   1.86     60   1.07        -        -\n"
    )
    rows = run_all.parse_output(teams, "bench_large_teams")
    assert [(r.row, r.median, r.target, r.ratio, r.verdict) for r in rows] == [
        ("2-D cell + flux, N=1000 (prefilter)", "3.31 ms", "<= 20 ms", "0.63x", "PASS"),
        ("2-D cell + flux, N=4000 (prefilter)", "63.95 ms", "<= 60 ms", "1.86x", "MISS"),
    ]
    # a script that prints the convention is read by it alone
    both = pursuit + "| 2-D cell | 1.2 ms | <= 300 us | - | - | 1e-5 | MISS |\n"
    assert [r.row for r in run_all.parse_output(both, "bench_pursuit")] == ["2-D cell"]
    assert run_all.parse_output(pursuit, "bench_unknown") == []


def test_summary_table_is_markdown_with_one_line_per_row():
    rows = run_all.parse_output(SAMPLE, "bench_x")
    table = run_all.summary_table(rows).splitlines()
    assert table[0] == "| benchmark | row | median | target | anchor | ratio | error | verdict |"
    assert table[1] == "|" + "---|" * 8
    assert table[2].startswith("| bench_x | SDP minkowski sum (2 sets), d=2 | 3.181 ms |")
    assert len(table) == 2 + len(rows)
    assert all(line.count("|") == 9 for line in table)


def test_names_and_commands():
    assert run_all.normalise("sdp_speed") == run_all.normalise("bench_sdp_speed.py") == "bench_sdp_speed"
    cmd = run_all.command("bench_reproduce", quick=False)
    assert cmd[0] == sys.executable and cmd[1].endswith("bench_reproduce.py")
    assert run_all.command("bench_sdp_fallback", quick=False)[2:] == ["--cases", "30"]


def test_pytest_row():
    out = "....\n========= 1328 passed, 1 xfailed in 81.23s (0:01:21) =========\n"
    row = run_all.pytest_row(0, out, 81.2)
    assert (row.row, row.median, row.target, row.error, row.verdict) == (
        "default suite",
        "81 s",
        "<= 90 s",
        "1328 passed, 1 xfailed",
        "PASS",
    )
    assert run_all.pytest_row(1, out, 81.2).verdict == "MISS"  # a failing suite misses
    assert run_all.pytest_row(0, out, 95.0).verdict == "MISS"
    assert run_all.pytest_row(2, "no summary", 3.0).error == "exit status 2"
    cmd, note = run_all.pytest_command()
    assert cmd[:4] == [sys.executable, "-m", "pytest", "-q"] and (note == "") == (len(cmd) == 4)


def test_help_and_unknown_names():
    out = subprocess.run([sys.executable, str(_PATH), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0
    for opt in ("--quick", "--only", "--pytest", "--markdown"):
        assert opt in out.stdout
    bad = subprocess.run(
        [sys.executable, str(_PATH), "--only", "no_such_bench"], capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and "unknown benchmark" in bad.stderr
