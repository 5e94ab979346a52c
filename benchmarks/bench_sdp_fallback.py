"""How often the S-procedure SDPs fall back to the closed form, on hard and generic inputs.

Run ``python benchmarks/bench_sdp_fallback.py`` (options: ``--cases N`` per
family, operation and dimension, ``--seed S``, ``--dims 2 3 5``,
``--ops fused two_step intersection``).  For every operation, family and
dimension it prints the number of cases, how many fell back (a
:class:`setmem.SolverFallbackWarning` was raised, caught with
``warnings.catch_warnings(record=True)``), the median wall time of the SDP
call, and the mean volume ratio SDP / closed form (``method="volume"``) over
the cases that did not fall back.  Then, per operation, one line for the
hard families together in the row convention of ``benchmarks/run_all.py``
(``| row | median | target | anchor | ratio | error | verdict |``): the
median SDP time, against the closed form's on the same cases, the fallback
count and the mean volume ratio; the fused step's line has the hardening
issue's target (``<= 1 %`` falling back) and a ``PASS``/``MISS`` verdict.

Operations: ``fused`` is ``predict_update(E, W, measurements, A, method="sdp")``
with 1-3 measurements; ``two_step`` is ``update(predict(E, W, A), measurements)``
with both steps by SDP; ``intersection`` is ``intersection(E1, E2[, E3])``.

Families (fixed before any result was looked at):

- ``thin``: a thin prior (one or more axis ratios 10^-3 .. 10^-6) and a small,
  possibly thin disturbance, so the predicted set stays thin; for
  ``intersection`` one of the sets is thin.
- ``exact``: near-exact sensors, i.e. noise strips 10^-5 .. 10^-9 as wide as
  the predicted set; for ``intersection`` a near-flat slab (axis ratio
  10^-5 .. 10^-7: thinner shapes are flat to the package's rank tolerance).
- ``tangent``: nearly tangent sets: a measurement strip (or a second
  ellipsoid) that overlaps the predicted set (the first ellipsoid) only in a
  cap of relative depth 10^-3 .. 10^-8, so the exact intersection is tiny
  compared with the sets.
- ``generic``: moderate shapes and noise.

The first three are the hard families.  Every case is built from a seeded
``np.random.Generator`` (``[seed, family, d, case]``), its factors on a dyadic
grid (``Q = L L^T`` exact), and comes with the lifted description of its exact
set (unit-ball coordinates and constraints, see ``tests/_helpers.py``), which
``tests/test_sdp_fallback.py`` samples to check containment.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from setmem import (
    Ellipsoid,
    Measurement,
    SolverFallbackWarning,
    intersection,
    predict,
    predict_update,
    update,
)

FAMILIES = ("thin", "exact", "tangent", "generic")
HARD = ("thin", "exact", "tangent")
OPS = ("fused", "two_step", "intersection")
DIMS = (2, 3, 5)
GRID = 2.0**-24
#: The hardening issue's target: fused steps falling back on the hard families, at most.
FUSED_TARGET = 0.01


@dataclass
class Case:
    """Inputs of one case and the lifted description of its exact set.

    ``z = (u_1, ..., u_k)`` stacks unit-ball coordinates (``blocks``), the exact
    set is ``{o + M z | |u_i| <= 1, |H z + h| <= 1 for (H, h) in extra}``, and
    ``z_star`` is one feasible ``z``.
    """

    op: str
    family: str
    d: int
    inputs: dict[str, Any]
    blocks: list[int]
    o: np.ndarray
    M: np.ndarray
    extra: list[tuple[np.ndarray, np.ndarray]] = field(default_factory=list)
    z_star: np.ndarray | None = None


# ----------------------------------------------------------------------------
# random building blocks (dyadic, so that Q = L L^T is exact)
def _dyadic(a: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(a, dtype=float) / GRID) * GRID


def _rotation(d: int, rng: np.random.Generator) -> np.ndarray:
    Qm, R = np.linalg.qr(rng.standard_normal((d, d)))
    return Qm * np.sign(np.diag(R))


def _factor(axes: np.ndarray, rng: np.random.Generator, log2_scale: int = 0) -> np.ndarray:
    """``L = R diag(a)``: ``R`` a rotation on the dyadic grid, ``a ~ axes / max`` powers of two.

    The columns are dyadic, so points ``c + L u`` are exact; for thin shapes
    ``Q = L L^T`` is rounded (the package allows for that, see ``setmem.constraints``).
    """
    axes = np.asarray(axes, dtype=float)
    powers = np.round(np.log2(axes / axes.max()))
    return _dyadic(_rotation(len(axes), rng)) * 2.0 ** (powers + log2_scale)


def _generic_axes(d: int, rng: np.random.Generator) -> np.ndarray:
    return 10 ** rng.uniform(-1.0, 0.0, d)


def _thin_axes(d: int, rng: np.random.Generator, lo: float = -6.0, hi: float = -3.0) -> np.ndarray:
    a = 10 ** rng.uniform(-0.5, 0.0, d)
    n_thin = 1 if d == 2 else int(rng.integers(1, d))
    a[:n_thin] = 10 ** rng.uniform(lo, hi, n_thin)
    return a


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _in_ball(d: int, rng: np.random.Generator, radius: float = 0.9) -> np.ndarray:
    g = _unit(rng.standard_normal(d))
    return g * radius * rng.random() ** (1.0 / d)


def _ell(c: np.ndarray, L: np.ndarray) -> Ellipsoid:
    return Ellipsoid(c, L @ L.T)


# ----------------------------------------------------------------------------
# filter steps: prior E, disturbance W, dynamics A, 1-3 measurements
def _prior_and_disturbance(
    family: str, d: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    cE = _dyadic(rng.standard_normal(d))
    cW = np.zeros(d)
    A = _dyadic(np.eye(d) + 0.2 * rng.standard_normal((d, d)))
    if family == "thin":
        LE = _factor(_thin_axes(d, rng), rng, int(rng.integers(-2, 3)))
        w_axes = _thin_axes(d, rng) if rng.random() < 0.5 else _generic_axes(d, rng)
        LW = _factor(w_axes, rng) * 2.0 ** int(rng.integers(-22, -8))
        A = _dyadic(np.eye(d) + 0.01 * rng.standard_normal((d, d)))  # keeps the prediction thin
    else:
        LE = _factor(_generic_axes(d, rng), rng, int(rng.integers(-2, 3)))
        scale = int(rng.integers(-5, -1)) + int(np.round(np.log2(np.abs(LE).max())))
        LW = _factor(_generic_axes(d, rng), rng, scale)
    return cE, LE, cW, LW, A


def _strip(d: int, rng: np.random.Generator) -> np.ndarray:
    """A measurement matrix with 1 .. d-1 rows (1 row in 2-D)."""
    k = 1 if d == 2 else int(rng.integers(1, d))
    return _dyadic(rng.standard_normal((k, d)) / np.sqrt(d))


def _step_case(family: str, d: int, rng: np.random.Generator) -> Case:
    cE, LE, cW, LW, A = _prior_and_disturbance(family, d, rng)
    o = A @ cE + cW
    M = np.hstack([A @ LE, LW])
    n_meas = int(rng.integers(1, 4))
    u = _in_ball(d, rng)
    w = _in_ball(d, rng)
    if family == "tangent":  # a support point of the prediction: on its boundary
        n = _unit(rng.standard_normal(d))
        u, w = _unit((A @ LE).T @ n), _unit(LW.T @ n)
    z_star = np.concatenate([u, w])
    x_star = o + M @ z_star
    extent = float(np.linalg.norm(M, 2))
    meas, extra = [], []
    for j in range(n_meas):
        C = _strip(d, rng)
        k = C.shape[0]
        if family == "exact":
            axes = np.power(10.0, rng.uniform(-0.5, 0.0, k))
            Ln = _factor(axes, rng) * extent * 10 ** rng.uniform(-9.0, -5.0)
        else:
            Ln = _factor(_generic_axes(k, rng), rng) * extent * 10 ** rng.uniform(-1.5, 0.0)
        Ln = Ln if np.linalg.matrix_rank(Ln) == k else np.eye(k) * extent * 1e-3
        v = Ln @ _in_ball(k, rng)
        if family == "tangent" and j == 0:  # the strip covers only a cap of depth delta
            C, k = n[None, :], 1
            r = extent * 10 ** rng.uniform(-1.0, 0.0)
            Ln = np.array([[r]])
            width = float(np.linalg.norm(M.T @ n))
            delta = width * 10 ** rng.uniform(-8.0, -3.0)
            v = np.array([r - delta])  # strip = [n.x* - delta, n.x* - delta + 2 r]
        y = C @ x_star + v
        meas.append(Measurement(y, _ell(np.zeros(k), Ln), C))
        Linv = np.linalg.inv(Ln)
        extra.append((-Linv @ C @ M, Linv @ (y - C @ o)))
    inputs = {"E": _ell(cE, LE), "W": _ell(cW, LW), "A": A, "meas": meas}
    return Case("step", family, d, inputs, [d, d], o, M, extra, z_star)


# ----------------------------------------------------------------------------
# intersections of 2-3 ellipsoids through a common point
def _intersection_case(family: str, d: int, rng: np.random.Generator) -> Case:
    n_sets = 2 + int(rng.integers(0, 2))
    x_star = _dyadic(rng.standard_normal(d))
    factors = []
    for k in range(n_sets):
        if family == "thin" and k == 1:
            axes = _thin_axes(d, rng)
        elif family == "exact" and k == 1:  # a near-flat slab
            axes = 10 ** rng.uniform(-0.5, 0.0, d)
            axes[0] = 10 ** rng.uniform(-7.0, -5.0)  # above the rank tolerance: thin, not flat
        else:
            axes = _generic_axes(d, rng)
        factors.append(_factor(axes, rng, int(rng.integers(-1, 2))))
    centers = [_dyadic(x_star - L @ _in_ball(d, rng)) for L in factors]
    if family == "tangent":  # E1 touches x* from inside at its boundary, E2 barely reaches it
        n = _unit(rng.standard_normal(d))
        L1, L2 = factors[0], factors[1]
        centers[0] = x_star - L1 @ _unit(L1.T @ n)
        depth = 10 ** rng.uniform(-8.0, -3.0)
        centers[1] = x_star + (1.0 - depth) * (L2 @ _unit(L2.T @ n))
    sets = [_ell(c, L) for c, L in zip(centers, factors)]
    L1, c1 = factors[0], centers[0]
    extra = []
    for c, L in zip(centers[1:], factors[1:]):
        Linv = np.linalg.inv(L)
        extra.append((Linv @ L1, Linv @ (c1 - c)))
    z_star = np.linalg.solve(L1, x_star - c1)
    return Case("intersection", family, d, {"sets": sets}, [d], c1, L1, extra, z_star)


def make_case(op: str, family: str, d: int, index: int, seed: int = 0) -> Case:
    """Case ``index`` of a family: the same inputs for ``fused`` and ``two_step``."""
    rng = np.random.default_rng([seed, FAMILIES.index(family), d, index, op == "intersection"])
    if op == "intersection":
        return _intersection_case(family, d, rng)
    return _step_case(family, d, rng)


# ----------------------------------------------------------------------------
# running one case
def run(op: str, case: Case, method: str = "sdp", problems: Any = None) -> Ellipsoid:
    """The operation's answer with ``method`` (``problems`` as in the operations)."""
    p = case.inputs
    if op == "intersection":
        return intersection(*p["sets"], method=method, problems=problems)
    if op == "fused":
        return predict_update(p["E"], p["W"], p["meas"], p["A"], method=method, problems=problems)
    pred = predict(p["E"], p["W"], p["A"], method=method, problems=problems)
    return update(pred, p["meas"], method=method, problems=problems)


def run_counted(op: str, case: Case) -> tuple[Ellipsoid | None, int, float]:
    """``(answer or None if empty, fallback warnings, seconds)`` of the SDP route."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SolverFallbackWarning)
        t0 = time.perf_counter()
        try:
            out: Ellipsoid | None = run(op, case)
        except Exception as exc:  # an empty intersection is an answer, not a fallback
            if type(exc).__name__ != "EmptyIntersectionError":
                raise
            out = None
        dt = time.perf_counter() - t0
    n = sum(issubclass(w.category, SolverFallbackWarning) for w in caught)
    return out, n, dt


def closed_volume(op: str, case: Case) -> tuple[float, float]:
    """``(volume, seconds)`` of the closed form (``method="volume"``); NaN volume if it raises."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        try:
            volume = run(op, case, "volume").volume
        except Exception:
            volume = float("nan")
        return volume, time.perf_counter() - t0


@dataclass
class Tally:
    """Cases, fallbacks, SDP and closed-form times and volume ratios of one or more rows."""

    n: int = 0
    fallbacks: int = 0
    times: list[float] = field(default_factory=list)
    closed_times: list[float] = field(default_factory=list)
    ratios: list[float] = field(default_factory=list)

    def add(self, other: Tally) -> None:
        self.n, self.fallbacks = self.n + other.n, self.fallbacks + other.fallbacks
        self.times += other.times
        self.closed_times += other.closed_times
        self.ratios += other.ratios

    @property
    def rate(self) -> float:
        return self.fallbacks / self.n if self.n else float("nan")

    @property
    def mean_ratio(self) -> float:
        return float(np.mean(self.ratios)) if self.ratios else float("nan")


def tally(op: str, family: str, d: int, n_cases: int, seed: int) -> Tally:
    """The :class:`Tally` of one row."""
    out_t = Tally(n=n_cases)
    for i in range(n_cases):
        case = make_case(op, family, d, i, seed)
        out, nf, dt = run_counted(op, case)
        out_t.times.append(dt)
        out_t.fallbacks += nf > 0
        cv, t_closed = closed_volume(op, case)
        out_t.closed_times.append(t_closed)
        if nf == 0 and out is not None and cv > 0:
            out_t.ratios.append(out.volume / cv)
    return out_t


def table_row(op: str, family: str, d: int, n_cases: int, seed: int) -> tuple[int, int, float, float]:
    """``(cases, fallbacks, median seconds, mean volume ratio)`` of one row."""
    t = tally(op, family, d, n_cases, seed)
    return t.n, t.fallbacks, statistics.median(t.times), t.mean_ratio


def hard_line(op: str, t: Tally, dims: list[int]) -> str:
    """The hard families' line of ``op`` in the row convention of ``run_all.py``.

    The target (fused only: the hardening issue's ``<= 1 %`` of hard steps
    falling back) and the verdict; the anchor is the closed form's median
    time on the same cases.
    """
    from run_all import format_row

    med, closed = statistics.median(t.times), statistics.median(t.closed_times)
    cells = (
        f"{op} SDP, hard families, d={','.join(map(str, dims))}",
        f"{med * 1e3:.2f} ms",
        f"<= {FUSED_TARGET:.0%} fall back" if op == "fused" else "-",
        f"closed form {closed * 1e3:.2f} ms",
        f"{med / closed:.1f}x",
        f"{t.fallbacks}/{t.n} fell back ({t.rate:.1%}); vol SDP/CF {t.mean_ratio:.3f}",
    )
    if op != "fused":
        return "| " + " | ".join(cells) + " | - |"
    return format_row(*cells, "PASS" if t.rate <= FUSED_TARGET else "MISS")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=100, help="cases per operation, family and dimension")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dims", type=int, nargs="+", default=list(DIMS))
    parser.add_argument("--ops", nargs="+", default=list(OPS), choices=OPS)
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    args = parser.parse_args(argv)
    t_start = time.perf_counter()
    print(f"SDP fallbacks ({args.cases} cases per row, seed {args.seed})")
    head = f"{'operation':<13} {'family':<8} {'d':>2} {'cases':>6} {'fallbacks':>14}"
    print(f"{head} {'median':>10} {'vol SDP/CF':>11}")
    hard_lines = []
    for op in args.ops:
        hard = Tally()
        for family in args.families:
            for d in args.dims:
                t = tally(op, family, d, args.cases, args.seed)
                if family in HARD:
                    hard.add(t)
                print(
                    f"{op:<13} {family:<8} {d:>2} {t.n:>6} {t.fallbacks:>6} ({100 * t.rate:5.1f}%) "
                    f"{statistics.median(t.times) * 1e3:>7.2f} ms {t.mean_ratio:>11.4f}",
                    flush=True,
                )
        if hard.n:
            print(f"{op:<13} {'HARD':<8} {'':>2} {hard.n:>6} {hard.fallbacks:>6} ({100 * hard.rate:5.1f}%)")
            hard_lines.append(hard_line(op, hard, args.dims))
    if hard_lines:
        from run_all import format_header

        print("\nhard families (median over their cases; anchor: the closed form on the same cases)")
        print(format_header())
        print("\n".join(hard_lines))
    print(f"total {time.perf_counter() - t_start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
