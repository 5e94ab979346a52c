"""Tests of the command line (pursuit.cli): ``python -m pursuit reproduce`` end to end."""

import json
import os
import subprocess
import sys

import pytest

from pursuit.cli import main

STRATEGIES = {"area_max", "largest_gap", "random_walk"}
BASELINES = {"point_voronoi", "pure_pursuit"}
STAT_KEYS = {
    "episodes",
    "captured",
    "capture_rate",
    "median_capture_time",
    "timeouts",
    "containment_violations",
    "max_area_increase_between_updates",
    "fallback_fraction",
}
MAGIC = {"png": b"\x89PNG\r\n\x1a\n", "gif": b"GIF8"}
#: wall-clock limit of the subprocess (generous: the run takes a few seconds)
TIMEOUT_S = 120


def check_stats(v, n):
    assert set(v) == STAT_KEYS
    assert v["episodes"] == n
    assert 0 <= v["captured"] <= n
    assert v["captured"] + v["timeouts"] == n
    assert v["capture_rate"] == pytest.approx(v["captured"] / n)
    assert v["containment_violations"] == 0
    if v["captured"]:
        assert 0 < v["median_capture_time"] <= 40
    else:
        assert v["median_capture_time"] is None
    m = v["max_area_increase_between_updates"]
    assert m is None or isinstance(m, float)


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "out"
    env = dict(os.environ, MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "pursuit", "reproduce", "--out", str(out), "--scenarios", "2",
           "--workers", "1", "--max-steps", "40", "--quiet"]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=TIMEOUT_S)
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_summary_json(reproduced):
    out, _ = reproduced
    s = json.loads((out / "summary.json").read_text())
    assert set(s) >= {"strategies", "baselines", "config"}
    assert set(s["strategies"]) == STRATEGIES
    for v in s["strategies"].values():
        check_stats(v, 2)
    assert set(s["baselines"]) == BASELINES
    for group in s["baselines"].values():
        assert set(group) == STRATEGIES
        for v in group.values():
            check_stats(v, 2)
    cfg = s["config"]
    assert cfg["max_steps"] == 40 and cfg["seed"] == 0 and cfg["scenarios"] == 2
    assert cfg["filter"] == "volume" and cfg["capture_radius"] == 5.0 and cfg["dt"] == 1.0


def test_figures_written(reproduced):
    out, _ = reproduced
    for name in ("fig8.png", "fig9.png", "fig10.png", "episode.gif"):
        data = (out / name).read_bytes()
        assert len(data) > 1000, name
        assert data.startswith(MAGIC[name.rsplit(".", 1)[1]]), name


def test_table_printed(reproduced):
    _, proc = reproduced
    assert "policy" in proc.stdout and "area_min" in proc.stdout and "pure_pursuit" in proc.stdout
    assert "summary.json" in proc.stdout
    assert proc.stderr.count("episodes:") == 0  # --quiet: no progress output


def test_in_process_no_baselines_no_figures(tmp_path, capsys):
    rc = main(["reproduce", "--out", str(tmp_path), "--scenarios", "1", "--workers", "1", "--max-steps", "5",
               "--no-baselines", "--no-figures", "--quiet", "--seed", "3", "--substeps", "2"])  # fmt: skip
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    assert s["config"]["substeps"] == 2
    assert s["baselines"] == {} and set(s["strategies"]) == STRATEGIES
    assert s["config"]["seed"] == 3
    assert not list(tmp_path.glob("*.png"))
    assert "area_min" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv",
    [
        ["reproduce"],
        ["reproduce", "--out", "x", "--filter", "kalman"],
        ["reproduce", "--out", "x", "--dim", "4"],
        ["fly"],
    ],
)
def test_bad_arguments_exit_2(argv):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
