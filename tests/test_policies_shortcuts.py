"""The loop's shortcuts (issue 11): a cell proven unbounded is not built, an answer asked twice is reused.

Independent judges: a dense scan of 20,000 directions for the unboundedness
of ``V_E`` (a direction ``n`` with every pursuer behind the estimate's
supporting line, ``max_i n^T (q_i - mu) <= sqrt(n^T Sigma n)``, is an
unbounded normal ray; none means bounded), and the cell itself
(:attr:`pursuit.SafeReachableSet.bounded`); ``numpy.linalg.norm`` for the
sensing's row norms; the loop without the shortcuts (patched out) for the
records, array by array and bit for bit.
"""

import numpy as np
import pytest

from pursuit import SafeReachableSet
from pursuit.arena_cells import proves_unbounded, pursuers_inside
from pursuit.estimates import Plan, recorded_plan
from pursuit.evaders import AreaMaximizingEvader, largest_gap_direction
from pursuit.policies import CONTAINS_TOL
from pursuit.scenarios import Scenario, random_scenarios
from pursuit.sensing import _row_norms
from pursuit.simulation import PursuitConfig, simulate
from setmem import Ellipsoid

#: directions of the dense-scan judge
SCAN_N = 20_000


def scan_margin(E, Q):
    """``max_n [sqrt(n^T Sigma n) - max_i n^T (q_i - mu)]`` over a dense scan (> 0: unbounded)."""
    th = np.linspace(0.0, 2 * np.pi, SCAN_N, endpoint=False)
    U = np.column_stack([np.cos(th), np.sin(th)])
    reach = np.sqrt(np.maximum(np.einsum("ki,ij,kj->k", U, E.shape, U), 0.0))
    return float((reach - (U @ (Q - E.center).T).max(axis=1)).max())


def random_configuration(rng):
    """An estimate and 1-7 pursuers outside it, from surrounded to escaped, thin estimates included."""
    mu = rng.uniform(-50, 50, 2)
    a, b = rng.uniform(0.1, 8.0), rng.choice([rng.uniform(0.1, 8.0), 1e-6])
    th = rng.uniform(0, np.pi)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    E = Ellipsoid(mu, R @ np.diag([a * a, b * b]) @ R.T)
    n = int(rng.integers(1, 8))
    spread = rng.uniform(0.2, 2 * np.pi)  # the pursuers' bearings: within a cone of this angle
    ang = rng.uniform(0, 2 * np.pi) + rng.uniform(0, spread, n)
    Q = mu + (a + rng.uniform(1.0, 30.0, n))[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    return E, Q[~E.contains(Q, tol=CONTAINS_TOL)]


@pytest.mark.parametrize("cases", [200, pytest.param(2000, marks=pytest.mark.slow)])
def test_proves_unbounded_is_sound_against_a_dense_scan_and_the_cell(cases):
    rng = np.random.default_rng(11)
    proven = unbounded = 0
    for _ in range(cases):
        E, Q = random_configuration(rng)
        if not len(Q):
            continue
        margin, S = scan_margin(E, Q), SafeReachableSet(E, Q)
        unbounded += not S.bounded
        if proves_unbounded(E, Q):
            proven += 1
            assert margin > 0 and not S.bounded
    assert proven >= 0.9 * unbounded > cases / 12  # and it finds nearly all of them


def test_proves_unbounded_for_a_point_is_the_ordinary_voronoi_cell():
    rng = np.random.default_rng(12)
    seen = 0
    for _ in range(400):
        e = rng.uniform(-20, 20, 2)
        P = e + rng.uniform(2, 30, (4, 1)) * np.column_stack(
            [np.cos(a := rng.uniform(0, rng.uniform(1, 2 * np.pi), 4)), np.sin(a)]
        )
        if proves_unbounded(None, P, point=e):
            seen += 1
            assert not SafeReachableSet(Ellipsoid.point(e), P).bounded
    assert seen > 50


def test_escaped_configuration_is_proven_and_the_area_max_evader_runs_the_gap():
    E = Ellipsoid.ball([0.0, 0.0], 2.0)
    Q = np.array([[-10.0, 1.0], [-12.0, -3.0], [-9.0, 4.0]])  # all behind the evader
    assert proves_unbounded(E, Q)
    e = np.zeros(2)
    v = AreaMaximizingEvader(1.0)(e, Q, np.random.default_rng(0))
    assert np.array_equal(v, 1.0 * largest_gap_direction(e, Q))


@pytest.mark.parametrize(
    "Q",
    [
        np.array([[10.0, 0.0], [-10.0, 0.0], [0.0, 10.0], [0.0, -10.0]]),  # surrounded
        np.array([[-10.0, 1.0], [-10.0, 1.0]]),  # coincident: the cell's own error must stay
        np.array([[-10.0, np.nan]]),
        np.array([[-1e70, 0.0]]),
        np.zeros((0, 2)),
    ],
)
def test_proves_unbounded_refuses_what_it_cannot_prove(Q):
    assert not proves_unbounded(Ellipsoid.ball([0.0, 0.0], 1.0), Q)


def test_proves_unbounded_refuses_3d():
    assert not proves_unbounded(Ellipsoid.ball([0.0, 0.0, 0.0], 1.0), np.array([[-5.0, 0.0, 0.0]]))


def test_a_plan_proven_unbounded_builds_the_same_cell_when_asked():
    E = Ellipsoid.ball([0.0, 0.0], 2.0)
    P = np.array([[-10.0, 1.0], [-12.0, -3.0], [-9.0, 4.0], [0.5, 0.0]])  # the last one inside
    plan = recorded_plan(np.zeros((4, 2)), E, P, None, False)
    assert not plan.bounded and plan.measure == np.inf and "proven unbounded" in repr(plan)
    assert plan.inside.tolist() == [False, False, False, True]
    S = plan.cell
    assert isinstance(S, SafeReachableSet) and not S.bounded
    assert np.array_equal(S.pursuers, P[:3]) and plan.cell is S  # built once
    bounded = Plan(np.zeros((1, 2)), None, np.ones(1, dtype=bool), False)
    assert not bounded.bounded and bounded.measure == np.inf and bounded.cell is None


def test_pursuers_inside_reuses_only_the_same_question():
    E = Ellipsoid.ball([0.0, 0.0], 2.0)
    P = np.array([[1.0, 0.0], [5.0, 0.0]])
    tol = CONTAINS_TOL
    a = pursuers_inside(E, P, tol)
    b = pursuers_inside(E, P.copy(), tol)
    assert a.tolist() == b.tolist() == [True, False] and a is not b
    b[:] = False  # the answers are fresh arrays: a caller's change does not leak
    assert pursuers_inside(E, P, tol).tolist() == [True, False]
    assert pursuers_inside(E, P + 4.0, tol).tolist() == E.contains(P + 4.0, tol=tol).tolist()
    F = Ellipsoid.ball([0.0, 0.0], 2.0)  # an equal estimate, another object: asked again
    assert pursuers_inside(F, P, tol).tolist() == [True, False]
    edge = np.array([[2.0 * (1 + 1e-11), 0.0]])  # inside with tol 1e-9, outside with 0: tol is in the key
    assert pursuers_inside(E, edge, tol).tolist() == [True]
    assert pursuers_inside(E, edge, 0.0).tolist() == [False]


def test_row_norms_are_numpy_norms_bit_for_bit():
    rng = np.random.default_rng(3)
    for shape in [(1, 2), (4, 2), (7, 3), (50, 2)]:
        D = rng.standard_normal(shape) * 10.0 ** rng.uniform(-5, 5, shape)
        assert _row_norms(D).tobytes() == np.linalg.norm(D, axis=1).tobytes()


def _arrays(r):
    return {k: getattr(r, k) for k in r.ARRAYS}


@pytest.mark.parametrize("policy", ["pure_pursuit", "point_voronoi", "area_min"])
@pytest.mark.parametrize("evader", ["area_max", "largest_gap"])
def test_records_are_those_of_the_loop_without_shortcuts(monkeypatch, policy, evader):
    """Bit for bit: every recorded array, with the certificate patched out (every cell built)."""
    import pursuit.estimates as est
    import pursuit.evaders as ev

    # an evader that escapes: the pursuers start on one side (pure pursuit then times out)
    sc = Scenario(
        np.array([0.0, 0.0]),
        np.array([[-20.0, 3.0], [-22.0, -4.0], [-18.0, 8.0], [-25.0, 0.0]]),
        Ellipsoid.ball([0.0, 0.0], 2.0),
    )
    cfg = PursuitConfig(policy=policy, max_steps=40)
    proven = []

    def counted(*a, **k):
        proven.append(proves_unbounded(*a, **k))
        return proven[-1]

    monkeypatch.setattr(est, "proves_unbounded", counted)
    fast = [simulate(s, evader, cfg, rng=5) for s in (sc, random_scenarios(1, rng=4)[0])]
    monkeypatch.setattr(est, "proves_unbounded", lambda *a, **k: False)
    monkeypatch.setattr(ev, "proves_unbounded", lambda *a, **k: False)
    slow = [simulate(s, evader, cfg, rng=5) for s in (sc, random_scenarios(1, rng=4)[0])]
    for a, b in zip(fast, slow, strict=True):
        assert (a.captured, a.capture_time, a.meta) == (b.captured, b.capture_time, b.meta)
        for k, x in _arrays(a).items():
            y = getattr(b, k)
            assert x.dtype == y.dtype and x.shape == y.shape and x.tobytes() == y.tobytes(), k
    if policy != "area_min":  # its own decisions build their cells: the record needs none
        assert sum(proven) > 20  # the shortcut was taken
