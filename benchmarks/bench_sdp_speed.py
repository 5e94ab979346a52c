"""Every SDP the library poses against a direct Clarabel solve of the same conic problem (issue 11, item 1).

Run ``python benchmarks/bench_sdp_speed.py`` (options: ``--dims 2 3 5``,
``--rounds N``, ``--batch SECONDS``, ``--no-profile``).

For each problem -- the Minkowski sum of 2 sets (``minkowski_sum(...,
method="sdp")``), the intersection of 3 sets (``intersection(...,
method="sdp")``) and the fused step (``predict_update(..., method="fused")``)
-- at ``d = 2, 3, 5``:

* **anchor**: the library's first solver call is recorded (the ``(T,
  quadrics)`` it hands to the solver); cvxpy's Clarabel data of that problem
  (``get_problem_data(cp.CLARABEL)``) is built once, outside the timing, and
  the timed loop is ``clarabel.DefaultSolver(P, q, A, b, cones,
  settings).solve()`` alone;
* **library**: the public call, end to end;
* the two are timed in the same run, interleaved batch by batch; the table
  (one line per row in the convention of ``benchmarks/run_all.py``:
  ``| row | median | target | anchor | ratio | error | PASS/MISS |``) shows
  medians over the batches, the median of the per-round ratios and the
  target (ratio <= 2.5); a line after it gives each problem's size and the
  number of solver calls the library made;
* **error**: the library's certified volume against the volume
  ``omega_d / det G`` of an *independent* direct solve: the same S-procedure
  posed from the sets' definitions in the original coordinates (no
  whitening, no reframing, no certificate) and solved by Clarabel directly.

Then the profile: perf_counter sections of the library call (the library's
own functions wrapped for the duration of the profile, then restored): the
data update (parameter vector and conic data), the solver's setup and
solve, the rest of the fast solve (checks, status, multipliers, freeing the
solver), the recovery of the certified ellipsoid (certificate, guard), the
whitening and the rest of the operation (validation, frames, constraints,
reframing), plus the one-off canonicalisation (compiling the conic map of
that size from cvxpy).  The wrappers add about a microsecond per section.

The machine may be shared: the load (``os.getloadavg``) is printed; judge
the ratios, which are measured in one run.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import math
import os
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Iterator

import clarabel
import numpy as np
import scipy.sparse as sp
from cvxpy.reductions.solvers.conic_solvers.clarabel_conif import dims_to_solver_cones
from scipy import special

import setmem
import setmem.sdp_clarabel as sdp_clarabel
import setmem.sdp_route as sdp_route
from setmem import Ellipsoid, Measurement, SDPProblems
from setmem.sdp_problem import OuterImageSDP, parameter_vector

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from run_all import format_header, format_row  # the benchmarks' row convention

#: the issue's target: library time <= this times the direct solve's
TARGET_RATIO = 2.5
PROBLEMS = ("minkowski sum (2 sets)", "intersection (3 sets)", "fused predict+update")


# ----------------------------------------------------------------------------
# inputs: fixed, well-conditioned sets of dimension d
def _spd(d: int, rng: np.random.Generator, scale: float) -> np.ndarray:
    A = rng.standard_normal((d, d))
    return scale * (A @ A.T / d + 0.5 * np.eye(d))


def inputs(d: int) -> dict:
    rng = np.random.default_rng(20261217 + d)
    E1 = Ellipsoid(np.zeros(d), _spd(d, rng, 1.0))
    E2 = Ellipsoid(0.3 * np.ones(d), _spd(d, rng, 0.8))
    E3 = Ellipsoid(-0.2 * np.ones(d), _spd(d, rng, 1.2))
    W = Ellipsoid(np.zeros(d), _spd(d, rng, 0.05))
    A = np.eye(d) + 0.1 * rng.standard_normal((d, d))
    C = np.eye(d)[: d - 1] + 0.1 * rng.standard_normal((d - 1, d))
    radius = 0.3
    y = C @ (A @ (0.1 * np.ones(d)))
    meas = Measurement(y, Ellipsoid.ball(np.zeros(d - 1), radius), C)
    return dict(E1=E1, E2=E2, E3=E3, W=W, A=A, C=C, y=y, radius=radius, meas=meas)


def library_call(name: str, x: dict) -> Callable[[SDPProblems | None], Ellipsoid]:
    if name == PROBLEMS[0]:
        return lambda p=None: setmem.minkowski_sum(x["E1"], x["E2"], method="sdp", problems=p)
    if name == PROBLEMS[1]:
        return lambda p=None: setmem.intersection(x["E1"], x["E2"], x["E3"], method="sdp", problems=p)
    return lambda p=None: setmem.predict_update(
        x["E1"], x["W"], x["meas"], A=x["A"], method="fused", problems=p
    )


# ----------------------------------------------------------------------------
# the independent posing, in the original coordinates: (T, quadrics) with image y = T z + t
def _ball_quadrics(blocks: list[int]) -> list[tuple]:
    m, out, start = sum(blocks), [], 0
    for b in blocks:
        P = np.zeros((m, m))
        P[start : start + b, start : start + b] = np.eye(b)
        out.append((P, np.zeros(m), -1.0))
        start += b
    return out


def independent_posing(name: str, x: dict) -> tuple[np.ndarray, list[tuple]]:
    """``|u_k| <= 1`` blocks for sums, ``(x - c)^T Q^-1 (x - c) <= 1`` for intersections."""
    d = x["E1"].dim
    L1, L2, LW = (np.linalg.cholesky(x[k].shape) for k in ("E1", "E2", "W"))
    if name == PROBLEMS[0]:
        return np.hstack([L1, L2]), _ball_quadrics([d, d])
    if name == PROBLEMS[1]:
        quads = []
        for E in (x["E1"], x["E2"], x["E3"]):
            Pk = np.linalg.inv(E.shape)
            quads.append((Pk, Pk @ E.center, float(E.center @ Pk @ E.center) - 1.0))
        return np.eye(d), quads
    # x+ = A (c_E + L_E u_E) + c_W + L_W u_W;  |C x+ - y| <= radius pulled back to z = (u_E, u_W)
    T = np.hstack([x["A"] @ L1, LW])
    t = x["A"] @ x["E1"].center + x["W"].center
    M, r = x["C"] @ T / x["radius"], (x["C"] @ t - x["y"]) / x["radius"]
    return T, [*_ball_quadrics([d, d]), (M.T @ M, -M.T @ r, float(r @ r) - 1.0)]


class DirectSolve:
    """cvxpy's Clarabel data of one S-procedure problem, built once; ``run()`` is the bare solve."""

    def __init__(self, T: np.ndarray, quadrics: list[tuple]) -> None:
        r, m = T.shape
        self.ref = OuterImageSDP(m, r, len(quadrics))
        p = parameter_vector(T, quadrics, np.triu_indices(m))[1:]
        self.data, self.chain, self.inverse = self.ref.conic_data(p)
        self.A = sp.csc_matrix(self.data["A"])
        self.P = sp.csc_matrix((self.A.shape[1], self.A.shape[1]))
        self.cones = dims_to_solver_cones(self.data["dims"])
        self.settings = clarabel.DefaultSettings()
        self.settings.verbose = False

    def run(self):
        return clarabel.DefaultSolver(
            self.P, self.data["c"], self.A, self.data["b"], self.cones, self.settings
        ).solve()

    def volume(self) -> float:
        """``omega_r / det G`` of the solution (unpacked through cvxpy's public chain)."""
        self.ref.problem.unpack_results(self.run(), self.chain, self.inverse)
        r = self.ref.r
        sign, logdet = np.linalg.slogdet(self.ref.G.value)
        log_ball = 0.5 * r * math.log(math.pi) - float(special.gammaln(r / 2 + 1))
        return math.exp(log_ball - logdet) if sign > 0 else math.nan


class _Recorder:
    """A problem cache that records the data of every solve (``problems=``)."""

    def __init__(self) -> None:
        self.problems, self.calls = SDPProblems(), []

    def get(self, m: int, r: int, K: int):
        problem, calls = self.problems.get(m, r, K), self.calls

        class _Proxy:
            def solve(self, T, quadrics):
                calls.append(
                    (np.array(T, float), [(np.array(P), np.array(q), float(s)) for P, q, s in quadrics])
                )
                return problem.solve(T, quadrics)

        return _Proxy()


# ----------------------------------------------------------------------------
# timing
def _batch_time(fn: Callable[[], object], n: int) -> float:
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def interleaved(lib: Callable[[], object], anchor: Callable[[], object], rounds: int, batch: float):
    """Medians of the per-call times of ``lib`` and ``anchor`` (alternating batches) and of their ratios."""
    for _ in range(3):
        lib(), anchor()
    n_lib = max(1, int(batch / max(_batch_time(lib, 1), 1e-6)))
    n_anc = max(1, int(batch / max(_batch_time(anchor, 1), 1e-6)))
    t_lib, t_anc = [], []
    for _ in range(rounds):
        t_lib.append(_batch_time(lib, n_lib))
        t_anc.append(_batch_time(anchor, n_anc))
    ratios = [a / b for a, b in zip(t_lib, t_anc)]
    return statistics.median(t_lib), statistics.median(t_anc), statistics.median(ratios)


# ----------------------------------------------------------------------------
# profile: perf_counter sections of the library call
@contextlib.contextmanager
def sections() -> Iterator[collections.defaultdict]:
    """Wrap the library's stages with timers for the duration of the block (then restore them)."""
    acc: collections.defaultdict = collections.defaultdict(float)
    pc = time.perf_counter

    def timed(key: str, fn: Callable) -> Callable:
        def wrapper(*a, **k):
            t0 = pc()
            try:
                return fn(*a, **k)
            finally:
                acc[key] += pc() - t0

        return wrapper

    class _Solver:
        def __init__(self, *args):
            t0 = pc()
            self._solver = clarabel.DefaultSolver(*args)
            acc["solver setup"] += pc() - t0

        def solve(self):
            t0 = pc()
            try:
                return self._solver.solve()
            finally:
                acc["solver solve"] += pc() - t0

    class _Clarabel:
        DefaultSolver = _Solver
        DefaultSettings = clarabel.DefaultSettings

    patches = [
        (sdp_clarabel, "clarabel", _Clarabel),
        (sdp_clarabel.FastOuterImageSDP, "solve", timed("fast solve", sdp_clarabel.FastOuterImageSDP.solve)),
        (sdp_clarabel, "parameter_vector", timed("data update", sdp_clarabel.parameter_vector)),
        (
            sdp_clarabel.FastOuterImageSDP,
            "_matrices",
            timed("data update", sdp_clarabel.FastOuterImageSDP._matrices),
        ),
        (sdp_route, "certified_image", timed("certificate", sdp_route.certified_image)),
        (sdp_route, "guarded", timed("guard", sdp_route.guarded)),
        (sdp_route, "whitening_frame", timed("whitening", sdp_route.whitening_frame)),
    ]
    saved = [(obj, attr, obj.__dict__[attr]) for obj, attr, _ in patches if attr in obj.__dict__]
    try:
        for obj, attr, new in patches:
            if attr in obj.__dict__:
                setattr(obj, attr, new)
        yield acc
    finally:
        for obj, attr, old in saved:
            setattr(obj, attr, old)


def profile(lib: Callable[[], object], n: int) -> dict[str, float]:
    """Mean time per call of each section over ``n`` calls (microseconds)."""
    with sections() as acc:
        lib()
        acc.clear()
        t0 = time.perf_counter()
        for _ in range(n):
            lib()
        total = (time.perf_counter() - t0) / n
    out = {k: v / n for k, v in acc.items()}
    inner = out.pop("fast solve", 0.0)
    solver = out.get("solver setup", 0.0) + out.get("solver solve", 0.0)
    params = out.get("data update", 0.0)
    # the rest of FastOuterImageSDP.solve: input checks, status, tau, freeing the solver
    out["solve other"] = inner - solver - params
    out["rest"] = total - sum(out.values())
    out["total"] = total
    return out


def compile_time(m: int, r: int, K: int) -> float:
    t0 = time.perf_counter()
    sdp_clarabel.ConicMap.compile(m, r, K)
    return time.perf_counter() - t0


# ----------------------------------------------------------------------------
def fmt(t: float) -> str:
    return f"{t * 1e3:8.3f} ms" if t >= 1e-3 else f"{t * 1e6:8.1f} us"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dims", type=int, nargs="+", default=[2, 3, 5])
    parser.add_argument("--rounds", type=int, default=15, help="interleaved batch pairs (default 15)")
    parser.add_argument("--batch", type=float, default=0.03, help="seconds per batch (default 0.03)")
    parser.add_argument("--no-profile", action="store_true")
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")  # a fallback warning would only add noise; the solve counts show it
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} on {os.cpu_count()} cores")
    rows, profiles = [], []
    for d in args.dims:
        x = inputs(d)
        for name in PROBLEMS:
            call = library_call(name, x)
            rec = _Recorder()
            result = call(rec)
            sizes = [rec.problems.sizes()]
            direct = DirectSolve(*rec.calls[0])
            reference = DirectSolve(*independent_posing(name, x)).volume()
            t_lib, t_anc, ratio = interleaved(call, direct.run, args.rounds, args.batch)
            err = result.volume / reference - 1.0
            rows.append((name, d, t_lib, t_anc, ratio, len(rec.calls), err, sizes[0][0]))
            if not args.no_profile:
                prof = profile(call, max(5, int(0.3 / t_lib)))
                profiles.append((name, d, prof, compile_time(*sizes[0][0])))
    print(f"load average after:  {' '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print()
    print("SDP speed: library call vs direct Clarabel solve of the same conic data (medians, interleaved)")
    print(format_header())
    for name, d, t_lib, t_anc, ratio, _, err, _ in rows:
        verdict = "PASS" if ratio <= TARGET_RATIO else "MISS"
        print(
            format_row(
                f"SDP {name}, d={d}",
                fmt(t_lib).strip(),
                f"<= {TARGET_RATIO}x anchor",
                f"direct Clarabel {fmt(t_anc).strip()}",
                f"{ratio:.2f}x",
                f"vol err {err:.1e}",
                verdict,
            )
        )
    print(f"{sum(r[4] <= TARGET_RATIO for r in rows)} PASS, {sum(r[4] > TARGET_RATIO for r in rows)} MISS")
    print(
        "sizes (m, r, K) and solver calls per library call: "
        + "; ".join(f"{name} d={d}: {size}, {n_solves}" for name, d, *_, n_solves, _, size in rows)
    )
    if profiles:
        keys = ["data update", "solver setup", "solver solve", "solve other", "certificate", "guard"]
        keys += ["whitening", "rest", "total"]
        print()
        print("profile (perf_counter sections, mean us per library call; compile = one-off canonicalisation)")
        print(f"{'problem':<24} {'d':>2} " + " ".join(f"{k:>13}" for k in keys) + f" {'compile':>9}")
        for name, d, prof, t_compile in profiles:
            cells = " ".join(f"{prof.get(k, 0.0) * 1e6:13.0f}" for k in keys)
            print(f"{name:<24} {d:>2} {cells} {t_compile:8.2f}s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
