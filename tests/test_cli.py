"""Tests of the command line (pursuit.cli, pursuit.cli_run): ``python -m pursuit reproduce`` end to end.

User errors are checked twice: in-process (fast, every case) and as real
subprocesses (the exit status and stderr a user sees; the full list is
``slow`` because each start imports numpy/scipy/cvxpy, ~2-3 s).  The strict
JSON check parses ``summary.json`` with a ``parse_constant`` that refuses
``Infinity``/``NaN``, on a run whose pure-pursuit rows hold timeouts and an
infinite area growth.  Ctrl-C is checked with a real SIGINT (slow) and, fast,
through the interrupt the batch raises.
"""

import importlib.metadata
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import pursuit
import setmem
from pursuit import cli_run
from pursuit._vocabulary import POLICIES, PUBLISHED_POLICIES
from pursuit.batch import BatchInterrupted, run_batch
from pursuit.cli import main
from pursuit.evaders import EVADERS
from pursuit.scenarios import random_scenarios
from pursuit.simulation import PursuitConfig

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
#: wall-clock limit of a subprocess (generous: the machine may be shared)
TIMEOUT_S = 300
#: Ctrl-C must end the run within this many seconds (the brief asks ~2 s; slack for a loaded machine)
INTERRUPT_EXIT_S = 5.0
USAGE = "usage: python -m pursuit reproduce"
ERROR = "python -m pursuit reproduce: error: "
ENV = dict(os.environ, MPLBACKEND="Agg")


def strict_loads(text):
    """``json.loads`` that fails on the non-standard constants ``Infinity``, ``-Infinity``, ``NaN``."""

    def refuse(name):
        raise AssertionError(f"not RFC 8259 JSON: bare {name}")

    return json.loads(text, parse_constant=refuse)


def check_stats(v, n):
    assert STAT_KEYS <= set(v) <= STAT_KEYS | {k + "_nonfinite" for k in STAT_KEYS}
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
    if m is None and "max_area_increase_between_updates_nonfinite" in v:
        assert v["max_area_increase_between_updates_nonfinite"] in ("inf", "-inf", "nan")


def run_cli(*args, timeout=TIMEOUT_S):
    cmd = [sys.executable, "-m", "pursuit", *args]
    return subprocess.run(cmd, capture_output=True, text=True, env=ENV, timeout=timeout)


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "out"
    proc = run_cli("reproduce", "--out", str(out), "--scenarios", "2", "--workers", "1", "--max-steps", "40",
                   "--quiet")  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    return out, proc


@pytest.mark.slow  # a subprocess or cluster start: several seconds
def test_summary_json_is_strict(reproduced):
    out, _ = reproduced
    s = strict_loads((out / "summary.json").read_text())
    assert set(s) >= {"version", "options", "run", "strategies", "baselines", "config", "results"}
    assert list(s["results"]) == list(PUBLISHED_POLICIES)  # every policy alike (and the old keys kept)
    assert all(set(g) == STRATEGIES for g in s["results"].values())
    assert s["version"] == importlib.metadata.version("setmem-pursuit")
    assert s["run"] == {"complete": True, "episodes_finished": 18, "episodes_total": 18}
    assert set(s["strategies"]) == STRATEGIES
    for v in s["strategies"].values():
        check_stats(v, 2)
    assert set(s["baselines"]) == BASELINES
    for group in s["baselines"].values():
        assert set(group) == STRATEGIES
        for v in group.values():
            check_stats(v, 2)
    # the case that used to be a bare Infinity: pure pursuit times out and lets the cell become unbounded
    pp = s["baselines"]["pure_pursuit"]
    assert sum(v["timeouts"] for v in pp.values()) >= 1
    assert any(v.get("max_area_increase_between_updates_nonfinite") == "inf" for v in pp.values())
    cfg = s["config"]
    assert cfg["max_steps"] == 40 and cfg["seed"] == 0 and cfg["scenarios"] == 2
    assert cfg["filter"] == "volume" and cfg["capture_radius"] == 5.0 and cfg["dt"] == 1.0
    assert cfg["strategies"] == ["area_max", "largest_gap", "random_walk"]
    assert cfg["policies"] == list(PUBLISHED_POLICIES)
    assert cfg["scenario_spec"]["axis_range"] == [1.0, 5.0]
    assert s["options"]["seed"] == 0 and s["options"]["out"] == str(out)


@pytest.mark.slow  # a subprocess or cluster start: several seconds
def test_figures_written(reproduced):
    out, _ = reproduced
    for name in ("fig8.png", "fig9.png", "fig10.png", "episode.gif"):
        data = (out / name).read_bytes()
        assert len(data) > 1000, name
        assert data.startswith(MAGIC[name.rsplit(".", 1)[1]]), name


@pytest.mark.slow  # a subprocess or cluster start: several seconds
def test_table_printed(reproduced):
    _, proc = reproduced
    assert "policy" in proc.stdout and "area_min" in proc.stdout and "pure_pursuit" in proc.stdout
    assert "summary.json" in proc.stdout
    assert proc.stderr == ""  # --quiet: no progress output


def test_in_process_no_baselines_no_figures(tmp_path, capsys):
    rc = main(["reproduce", "--out", str(tmp_path), "--scenarios", "1", "--workers", "1", "--max-steps", "5",
               "--no-baselines", "--no-figures", "--quiet", "--seed", "3", "--substeps", "2"])  # fmt: skip
    assert rc == 0
    s = strict_loads((tmp_path / "summary.json").read_text())
    assert s["config"]["substeps"] == 2
    assert s["baselines"] == {} and set(s["strategies"]) == STRATEGIES
    assert s["config"]["seed"] == 3
    assert not list(tmp_path.glob("*.png"))
    assert "area_min" in capsys.readouterr().out


def test_chosen_evaders_and_policies(tmp_path, capsys):
    rc = main(["reproduce", "--out", str(tmp_path), "--scenarios", "2", "--workers", "1", "--max-steps", "5",
               "--evaders", "stationary", "area_max", "--policies", "pure_pursuit",
               "--no-figures", "--quiet"])  # fmt: skip
    assert rc == 0
    s = strict_loads((tmp_path / "summary.json").read_text())
    assert s["strategies"] == {}  # area_min did not run
    assert set(s["baselines"]) == {"pure_pursuit"}
    assert list(s["baselines"]["pure_pursuit"]) == ["stationary", "area_max"]
    assert s["run"]["episodes_total"] == 4
    table = capsys.readouterr().out
    assert "stationary" in table and "area_min" not in table


UNIFORM_KEYS = ["episodes", "capture_rate", "capture_rate_ci", "median_capture_time",
                "median_capture_time_ci", "timeouts", "containment_violations",
                "max_area_increase_between_updates", "fallback_fraction"]  # fmt: skip


@pytest.mark.slow  # two tiny batches, ~3 s (more on a loaded machine); the block itself: test_results.py
def test_arena_and_noise_model_reach_the_episodes(tmp_path, capsys):
    """``--arena``, ``--noise-bias``, ``--noise-bound``: recorded, and the agents stay inside the walls."""
    argv = ["reproduce", "--out", str(tmp_path), "--scenarios", "2", "--workers", "1", "--max-steps", "20",
            "--evaders", "area_max", "--policies", "guarded_voronoi", "--arena", "square:70",
            "--noise-bias", "lagging", "--noise-bound", "known", "--no-figures", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    s = strict_loads((tmp_path / "summary.json").read_text())
    assert s["config"]["arena"] == "square:70" and s["config"]["scenario_spec"]["arena"] == "square:70"
    assert s["config"]["sensing"]["bias"] == "lagging" and s["config"]["sensing"]["bound"] == "known"
    block = s["results"]["guarded_voronoi"]["area_max"]
    assert block["episodes"] == 2 and block["fallback_fraction"] == 0.0  # the arena's cell is bounded
    # the same episodes in process: every recorded position inside [-35, 35]^2
    from pursuit.scenarios import ScenarioSpec
    from pursuit.sensing import Sensing

    cfg = PursuitConfig(arena="square:70", max_steps=20, sensing=Sensing(bias="lagging", bound="known"))
    batch = run_batch(random_scenarios(2, 0, ScenarioSpec(arena="square:70")), ["area_max"],
                      ["guarded_voronoi"], cfg, rng=0, progress=False)  # fmt: skip
    for e in batch.episodes:
        assert np.abs(e.pursuers).max() <= 35.0 + 1e-9 and np.abs(e.evader).max() <= 35.0 + 1e-9


def test_uniform_results_block(tmp_path, capsys):
    """``results.<policy>.<evader>`` of summary.json, recomputed from the same episodes run here."""
    from _results_judge import check_capture_cell

    from pursuit.scenarios import ScenarioSpec
    from pursuit.sensing import Sensing

    argv = ["reproduce", "--out", str(tmp_path), "--scenarios", "2", "--workers", "1", "--max-steps", "14",
            "--evaders", "stationary", "random_walk", "--policies", "guarded_voronoi", "pure_pursuit",
            "--capture-radius", "2", "--noise-floor", "3", "--seed", "4", "--no-figures",
            "--quiet"]  # fmt: skip
    assert main(argv) == 0
    s = strict_loads((tmp_path / "summary.json").read_text())
    assert s["config"]["capture_radius"] == 2.0 and s["config"]["sensing"]["floor"] == 3.0
    assert s["config"]["scenario_spec"]["capture_radius"] == 2.0
    assert list(s["results"]) == ["guarded_voronoi", "pure_pursuit"]
    cfg = PursuitConfig(capture_radius=2.0, max_steps=14, sensing=Sensing(floor=3.0))
    scenarios = random_scenarios(2, 4, ScenarioSpec(capture_radius=2.0))
    pols = ["guarded_voronoi", "pure_pursuit"]
    batch = run_batch(scenarios, ["stationary", "random_walk"], pols, cfg, rng=4, progress=False)
    seen = set()
    for pol, group in s["results"].items():
        assert list(group) == ["stationary", "random_walk"]
        for ev, v in group.items():
            base = s["baselines"][pol][ev]  # the older block: the same numbers where they overlap
            assert [k for k in v if not k.endswith("_nonfinite")] == UNIFORM_KEYS
            for k in set(UNIFORM_KEYS) & set(base):
                assert v[k] == base[k]
            eps = batch.select(pol, ev)
            assert len(eps) == 2
            seen.add(check_capture_cell(v, eps))
    assert seen == {True, False}  # both kinds of cell were checked


# -- user errors --------------------------------------------------------------------------------------


#: options every error case adds (a tiny run, were it to start)
COMMON = ["--scenarios", "1", "--no-figures", "--quiet", "--workers", "1"]


def error_cases(tmp):
    """``{name: (argv, text the error line must contain)}`` of the user errors; ``tmp/a_file`` is a file."""
    out = str(tmp / "out")
    return {
        "negative seed": (["--out", out, "--seed", "-1"], "--seed: must be an integer >= 0, got -1"),
        "seed not a number": (["--out", out, "--seed", "x"], "--seed: must be an integer >= 0"),
        "reversed range": (["--out", out, "--axis-range", "10", "3"], "axis_range must satisfy 0 < lo <= hi"),
        "nan range": (["--out", out, "--axis-range", "nan", "3"], "--axis-range: must be a finite number"),
        "out in /proc": (["--out", "/proc/nope"], "--out /proc/nope: cannot create or write the directory"),
        "out under a file": (["--out", "/dev/null/x"], "/dev/null is not a directory"),
        "out an existing file": (["--out", str(tmp / "a_file")], "exists and is not a directory"),
        "no out": ([], "required: --out"),
        "unknown evader": (["--out", out, "--evaders", "ghost"], "unknown evader 'ghost'"),
        "unknown policy": (["--out", out, "--policies", "kalman"], "unknown policy 'kalman'"),
        "repeated policy": (
            ["--out", out, "--policies", "area_min", "area_min"],
            "area_min given more than once",
        ),
        "noise factor": (["--out", out, "--noise-factor", "1.5"], "noise factor must be in [0, 1)"),
        "too few pursuers": (["--out", out, "--pursuers", "2"], "at least 3 pursuers"),
        "no feasible scenario": (["--out", out, "--distance-range", "1", "2"], "no feasible scenario"),
        "zero scenarios": (["--out", out, "--scenarios", "0"], "--scenarios: must be an integer >= 1"),
        "unknown option": (["--out", out, "--bogus"], "unrecognized arguments: --bogus"),
        "negative arena side": (["--out", out, "--arena", "square:-3"], "side of a square arena must be"),
        "unknown arena": (["--out", out, "--arena", "round"], "arena 'round' is neither"),
        "arena too small": (["--out", out, "--arena", "square:20"], "no feasible scenario"),
        "unknown noise bias": (["--out", out, "--noise-bias", "up"], "invalid choice: 'up'"),
    }


ERROR_NAMES = list(error_cases(Path("tmp")))


def error_argv(name, tmp_path):
    (tmp_path / "a_file").write_text("not a directory")
    argv, expected = error_cases(tmp_path)[name]
    return ["reproduce", *argv, *COMMON], expected


def check_error_output(stderr, expected):
    assert "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert lines[0].startswith(USAGE), stderr  # the subcommand's usage, not the top-level one
    errors = [line for line in lines if "error:" in line]
    assert len(errors) == 1 and errors[0] == lines[-1], stderr  # one line naming the problem, last
    assert errors[0].startswith(ERROR) and expected in errors[0], stderr


@pytest.mark.parametrize("name", ERROR_NAMES)
def test_user_error_in_process(name, tmp_path, capsys):
    argv, expected = error_argv(name, tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    check_error_output(capsys.readouterr().err, expected)
    assert not (tmp_path / "out" / "summary.json").exists()  # found before any episode ran


@pytest.mark.slow
def test_user_error_subprocess(tmp_path):
    # one real process (the in-process tests above check every message; every case in a process below)
    argv, expected = error_argv("out an existing file", tmp_path)
    proc = run_cli(*argv)
    assert proc.returncode == 2
    check_error_output(proc.stderr, expected)


@pytest.mark.slow
@pytest.mark.parametrize("name", ERROR_NAMES)
def test_user_error_subprocess_every_case(name, tmp_path):
    argv, expected = error_argv(name, tmp_path)
    proc = run_cli(*argv)
    assert proc.returncode == 2
    check_error_output(proc.stderr, expected)


@pytest.mark.parametrize("argv", [["fly"], [], ["reproduce", "--out", "x", "--dim", "4"]])
def test_other_bad_arguments_exit_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert "Traceback" not in capsys.readouterr().err


# -- version, lists, help -----------------------------------------------------------------------------


def test_version(capsys):
    expected = importlib.metadata.version("setmem-pursuit")
    assert pursuit.__version__ == setmem.__version__ == expected
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"python -m pursuit {expected}"


@pytest.mark.parametrize("option, names", [("--evaders", sorted(EVADERS)), ("--policies", list(POLICIES))])
def test_lists(option, names, capsys):
    assert main(["reproduce", option]) == 0  # no --out needed to list
    listed = [line.split()[0] for line in capsys.readouterr().out.strip().splitlines()]
    assert listed == names


def help_text(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_help_shows_defaults_and_examples(capsys):
    text = help_text(["reproduce", "--help"], capsys)
    # each option's help runs from its line to the next option line
    chunks = re.split(r"\n  (?=-)", text.split("options:", 1)[1].split("examples:", 1)[0])
    by_option = {c.split()[0]: " ".join(c.split()) for c in chunks if c.strip().startswith("--")}
    flags = {"--help", "--no-baselines", "--no-figures", "--quiet", "--out"}
    for opt in ("--sensing", "--dim", "--noise-draw", "--max-steps", "--seed", "--scenarios", "--filter"):
        assert opt in by_option, opt
    missing = [o for o, h in by_option.items() if o not in flags and "(default:" not in h]
    assert missing == []
    assert "(default: 1.0 5.0)" in by_option["--axis-range"]
    examples = text.split("examples:", 1)[1]
    assert examples.count("python -m pursuit reproduce --out") >= 2
    assert "examples:" in help_text(["--help"], capsys)


def test_study_help_shows_defaults(capsys):
    text = help_text(["study", "--help"], capsys)
    chunks = re.split(r"\n  (?=-)", text.split("options:", 1)[1].split("examples:", 1)[0])
    by_option = {c.split()[0]: " ".join(c.split()) for c in chunks if c.strip().startswith("--")}
    study_options = ("--scenarios", "--workers", "--seed", "--regimes", "--policies", "--evaders")
    for opt in (*study_options, "--capture-radius", "--noise-floor"):
        assert opt in by_option, opt
    flags = {"--help", "--no-figures", "--quiet", "--out"}
    assert [o for o, h in by_option.items() if o not in flags and "(default:" not in h] == []
    assert "python -m pursuit study --out" in text
    assert "study" in help_text(["--help"], capsys)


def test_study_unknown_option_names_the_subcommand(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["study", "--out", str(tmp_path), "--bogus"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: python -m pursuit study")
    assert err.strip().splitlines()[-1] == "python -m pursuit study: error: unrecognized arguments: --bogus"


# -- progress ------------------------------------------------------------------------------------------


def test_progress_lines_without_a_terminal(tmp_path, capsys):
    # 4 scenarios x 3 evaders = 12 episodes: one line per ceil(12 / 10) = 2 episodes, no carriage returns
    rc = main(["reproduce", "--out", str(tmp_path), "--scenarios", "4", "--workers", "1", "--max-steps", "3",
               "--policies", "area_min", "--no-figures"])  # fmt: skip
    assert rc == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    counts = [int(m) for m in re.findall(r"^episodes: (\d+)/12 ", err, flags=re.M)]
    assert counts == [2, 4, 6, 8, 10, 12]


def test_figures_progress_line(tmp_path, capsys, monkeypatch):
    import pursuit.plot as plot

    drawn = []
    for name in ("fig_distance", "fig_max_eig", "fig_snapshots", "animate_episode"):
        monkeypatch.setattr(plot, name, lambda *a, _n=name, **k: drawn.append(_n))
    rc = main(["reproduce", "--out", str(tmp_path), "--scenarios", "1", "--workers", "1", "--max-steps", "3",
               "--policies", "area_min"])  # fmt: skip
    assert rc == 0
    err = capsys.readouterr().err
    assert "drawing figures (fig8.png, fig9.png, fig10.png, episode.gif) ..." in err
    assert drawn == ["fig_distance", "fig_max_eig", "fig_snapshots", "animate_episode"]


# -- interrupts ----------------------------------------------------------------------------------------


class InterruptingEvader:
    """Moves straight away from the pursuers' mean; raises KeyboardInterrupt at its ``at``-th call."""

    name = "interrupting"

    def __init__(self, at):
        self.at, self.calls = at, 0

    def __call__(self, position, pursuers, rng):
        self.calls += 1
        if self.calls == self.at:
            raise KeyboardInterrupt
        away = position - pursuers.mean(axis=0)
        return away / np.linalg.norm(away)


def test_batch_interrupt_keeps_finished_episodes():
    scenarios = random_scenarios(3, rng=4)
    config = PursuitConfig(max_steps=6)
    full = run_batch(scenarios, ("random_walk",), ("pure_pursuit",), config, rng=1, progress=False)
    # the interrupting evader is the second strategy: scenario 0's random walk finishes, its own run not
    with pytest.raises(BatchInterrupted) as exc:
        run_batch(scenarios, ("random_walk", InterruptingEvader(3)), ("pure_pursuit",), config, rng=1,
                  progress=False)  # fmt: skip
    assert isinstance(exc.value, KeyboardInterrupt)
    kept = exc.value.result.episodes
    assert exc.value.total == 6 and len(kept) == 1
    assert kept[0].meta["strategy"] == "random_walk"
    for k in ("t", "evader", "pursuers", "center", "shape"):
        assert np.array_equal(getattr(kept[0], k), getattr(full.episodes[0], k))


def test_cli_interrupt_writes_what_finished(tmp_path, capsys, monkeypatch):
    real = run_batch

    def interrupted_batch(scenarios, strategies, policies, config, **kw):
        done = real(scenarios[:1], strategies, policies, config, **kw)
        raise BatchInterrupted(done, len(scenarios) * len(strategies) * len(policies))

    monkeypatch.setattr(cli_run, "run_batch", interrupted_batch)
    rc = main(["reproduce", "--out", str(tmp_path), "--scenarios", "3", "--workers", "1", "--max-steps", "3",
               "--quiet"])  # fmt: skip
    assert rc == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.splitlines()[0].startswith(USAGE)
    assert (
        err.strip().splitlines()[-1].startswith("python -m pursuit reproduce: interrupted: 9 of 27 episodes")
    )
    s = strict_loads((tmp_path / "summary.json").read_text())
    assert s["run"] == {"complete": False, "episodes_finished": 9, "episodes_total": 27}
    blocks = [*s["strategies"].values(), *(v for g in s["baselines"].values() for v in g.values())]
    assert sum(b["episodes"] for b in blocks) == 9
    assert not list(tmp_path.glob("*.png"))  # no figures of a partial run


def _sigint_run(tmp_path, to_group):
    """Start a 2-worker run, wait for its first progress line, send SIGINT; (proc, seconds, stderr)."""

    def child():
        if to_group:
            os.setsid()  # its own group, as a terminal's foreground job: Ctrl-C reaches the workers too
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # a shell running pytest in the background ignores it

    cmd = [sys.executable, "-m", "pursuit", "reproduce", "--out", str(tmp_path), "--scenarios", "10",
           "--workers", "2", "--no-figures"]  # fmt: skip
    proc = subprocess.Popen(cmd, stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=ENV,
                            preexec_fn=child)  # fmt: skip
    watchdog = threading.Timer(TIMEOUT_S, proc.kill)
    watchdog.start()
    try:
        first = ""
        for line in proc.stderr:
            first += line
            if line.startswith("episodes: "):
                break
        t0 = time.perf_counter()
        os.killpg(proc.pid, signal.SIGINT) if to_group else proc.send_signal(signal.SIGINT)
        _, rest = proc.communicate(timeout=30)
        return proc, time.perf_counter() - t0, first + rest
    finally:
        watchdog.cancel()


@pytest.mark.slow
@pytest.mark.parametrize("to_group", [False, True], ids=["to-parent", "to-process-group"])
def test_ctrl_c_with_workers(tmp_path, to_group):
    proc, seconds, err = _sigint_run(tmp_path, to_group)
    assert proc.returncode == 130, err
    assert seconds < INTERRUPT_EXIT_S, seconds
    assert "Traceback" not in err
    m = re.search(r"interrupted: (\d+) of 90 episodes finished", err.strip().splitlines()[-1])
    assert m, err
    finished = int(m.group(1))
    s = strict_loads((tmp_path / "summary.json").read_text())
    assert s["run"] == {"complete": False, "episodes_finished": finished, "episodes_total": 90}
    blocks = [*s["strategies"].values(), *(v for g in s["baselines"].values() for v in g.values())]
    assert sum(b["episodes"] for b in blocks) == finished >= 9  # at least those reported before the signal
    if to_group:  # no worker outlives the run
        deadline = time.perf_counter() + 5
        while time.perf_counter() < deadline:
            try:
                os.killpg(proc.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            pytest.fail("worker processes are still running after the interrupt")


# -- examples parse their arguments -------------------------------------------------------------------


@pytest.mark.parametrize(
    "script, argv",
    [
        ("quickstart.py", ["--bogus"]),
        pytest.param("pursuit_demo.py", ["--seed", "-1"], marks=pytest.mark.slow),  # imports matplotlib too
    ],
)
def test_examples_refuse_bad_arguments(script, argv):
    path = os.path.join(os.path.dirname(__file__), "..", "examples", script)
    proc = subprocess.run([sys.executable, path, *argv], capture_output=True, text=True, env=ENV,
                          timeout=TIMEOUT_S)  # fmt: skip
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "error:" in proc.stderr.strip().splitlines()[-1]
