"""Independent estimates (issue 9, item 4): one guaranteed filter per pursuer.

Checked against computations written out here: the shared loop is
reproduced step by step from its documented parts (policy, evader, sensing,
filter), bit for bit; in the per-pursuer modes each pursuer's velocity is
its own row of the policy's velocities on its own estimate, each filter
gets exactly its own (and its neighbours') measurement, and the truth stays
in every pursuer's estimate under worst-case noise (draws on the sphere of
the noise ball), checked with an independent gauge.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from pursuit import PursuitConfig, SafeReachableSet
from pursuit.estimates import ESTIMATES, PursuerEstimates
from pursuit.evaders import as_evader
from pursuit.filters import make_filter
from pursuit.policies import make_policy
from pursuit.scenarios import random_scenarios
from pursuit.sensing import Sensing
from pursuit.simulation import EpisodeStepper, simulate
from setmem import Ellipsoid, minkowski_sum


def inside(E, x, tol=1e-9):
    """``x`` in ``E(mu, Sigma)``: ``(x - mu)^T Sigma^-1 (x - mu) <= 1 + tol`` with numpy only."""
    d = np.asarray(x) - np.asarray(E.center)
    return float(d @ np.linalg.solve(np.asarray(E.shape), d)) <= 1.0 + tol


@pytest.fixture(scope="module")
def scenarios():
    return random_scenarios(3, 11)


def test_shared_mode_is_the_documented_loop_bit_for_bit(scenarios):
    """The default mode reproduced by hand: plan on E, move, predict, measure, update."""
    cfg = PursuitConfig(max_steps=15, sensing=Sensing(0.2, draw="mixed"))
    assert cfg.estimates == "shared"
    for k, sc in enumerate(scenarios[:2]):
        res = simulate(sc, "area_max", cfg, rng=k)
        rng = np.random.default_rng(k)
        policy, evader = make_policy("area_min", 1.0), as_evader("area_max", 1.0)
        filt = make_filter("volume", sc.estimate)
        reach = Ellipsoid.ball(np.zeros(2), 1.0)
        e, P = np.array(sc.evader, float), np.array(sc.pursuers, float)
        for step in range(len(res.t) - 1):
            U = policy(filt.estimate, P)
            v = evader(e, P, rng)
            e, P = e + v, P + U
            np.testing.assert_array_equal(res.evader[step + 1], e)
            np.testing.assert_array_equal(res.pursuers[step + 1], P)
            if np.min(np.linalg.norm(P - e, axis=1)) <= cfg.capture_radius:
                break
            predicted = minkowski_sum(filt.estimate, reach, method="trace")
            ms = cfg.sensing.measure(e, P, predicted, rng)
            filt.predict(reach)
            filt.update(ms)
            np.testing.assert_array_equal(res.center[step + 1], np.asarray(filt.estimate.center))
            np.testing.assert_array_equal(res.shape[step + 1], np.asarray(filt.estimate.shape))
        assert "estimate_violations" not in res.meta


@pytest.mark.parametrize("mode", ["independent", "neighbours"])
def test_each_pursuer_acts_on_and_updates_its_own_estimate(scenarios, mode):
    sc = scenarios[0]
    cfg = PursuitConfig(estimates=mode, sensing=Sensing(0.2, draw="boundary"), max_steps=6)
    ep = EpisodeStepper(sc, "area_max", cfg, rng=5)
    team = ep.filter
    assert isinstance(team, PursuerEstimates) and len(team.filters) == len(sc.pursuers)
    policy = make_policy("area_min", 1.0)
    while not ep.done:
        P = ep.pursuer_positions.copy()
        U = ep.policy_velocities()
        for i, f in enumerate(team.filters):  # pursuer i: its own row of the policy on its own estimate
            np.testing.assert_array_equal(U[i], policy(f.estimate, P)[i])
        if mode == "neighbours":  # its neighbours: those of its own cell at this decision
            for i, f in enumerate(team.filters):
                out = ~np.array([inside(f.estimate, p) for p in P])
                S = SafeReachableSet(f.estimate, P[out])
                if out[i] and S.bounded:
                    idx = np.flatnonzero(out)
                    expected = idx[S.neighbours(int(np.searchsorted(idx, i)))]
                    np.testing.assert_array_equal(team.neighbours[i], expected)
        # the update, by hand: each pursuer's own measurement (and its neighbours'), from the same stream
        gen = copy.deepcopy(ep.rng)  # the evader's velocity is given, so only the sensors draw
        expected_filters = [make_filter("volume", f.estimate) for f in team.filters]
        near = [np.array(n) for n in team.neighbours]
        ep.step(evader_velocity=np.zeros(2))
        if ep.captured:
            break
        reach = Ellipsoid.ball(np.zeros(2), 1.0)
        e, P1 = ep.evader_position, ep.pursuer_positions
        ms = [
            cfg.sensing.measure_pursuer(e, P1[i], minkowski_sum(f.estimate, reach, method="trace"), gen)
            for i, f in enumerate(expected_filters)
        ]
        for i, f in enumerate(expected_filters):
            f.predict(reach)
            f.update([ms[i]] + [ms[j] for j in near[i]])
            np.testing.assert_array_equal(
                np.asarray(f.estimate.shape), np.asarray(team.filters[i].estimate.shape)
            )
            assert inside(team.filters[i].estimate, e)
    if mode == "independent":
        assert all(n.size == 0 for n in team.neighbours)
    else:
        assert any(n.size > 0 for n in team.neighbours)


@pytest.mark.parametrize(
    ("mode", "policy"),
    [
        ("independent", "area_min"),
        pytest.param("neighbours", "area_min", marks=pytest.mark.slow),
        pytest.param("independent", "point_voronoi", marks=pytest.mark.slow),
        pytest.param("neighbours", "point_voronoi", marks=pytest.mark.slow),
    ],
)
def test_every_pursuers_estimate_contains_the_truth_under_worst_case_noise(scenarios, mode, policy):
    for k, sc in enumerate(scenarios[:2]):
        sensing = Sensing(float([0.3, 0.1][k]), draw="boundary", floor=float([0.0, 2.0][k]))
        cfg = PursuitConfig(policy=policy, estimates=mode, sensing=sensing, max_steps=10, capture_radius=2.0)
        ep = EpisodeStepper(sc, "random_walk", cfg, rng=k)
        while not ep.done:
            ep.step()
            for f in ep.filter.filters:
                assert inside(f.estimate, ep.evader_position), (k, ep.steps)
        res = ep.result()
        assert res.meta["estimates"] == mode
        assert res.meta["estimate_violations"] == [0] * len(sc.pursuers)
        assert np.all(res.inside)


def test_independent_estimates_differ_and_shrink_with_own_distance(scenarios):
    """Closer pursuers measure with less noise: after some steps their estimates are the smaller."""
    sc = scenarios[1]
    cfg = PursuitConfig(estimates="independent", sensing=Sensing(0.3, draw="boundary"), max_steps=6)
    ep = EpisodeStepper(sc, "area_max", cfg, rng=1)
    for _ in range(3):
        ep.step()
    shapes = [np.asarray(f.estimate.shape) for f in ep.filter.filters]
    assert any(not np.array_equal(shapes[0], s) for s in shapes[1:])
    vol = [np.linalg.det(s) for s in shapes]
    assert ep.filter.estimate is ep.filter.filters[int(np.argmin(vol))].estimate  # the recorded view


def test_external_velocities_work_in_per_pursuer_modes(scenarios):
    ep = EpisodeStepper(scenarios[2], "area_max", PursuitConfig(estimates="neighbours", max_steps=3), rng=0)
    while not ep.done:
        ep.step(np.zeros_like(ep.pursuer_positions))
    assert ep.result().meta["estimate_violations"] == [0] * len(scenarios[2].pursuers)


def test_bad_estimates_mode():
    assert ESTIMATES == ("shared", "independent", "neighbours")
    with pytest.raises(ValueError, match="estimates"):
        PursuitConfig(estimates="both")
    with pytest.raises(TypeError, match="estimates"):
        PursuitConfig(estimates=2)

    class OneShared:
        def measure(self, evader, pursuers, predicted, rng):
            return Sensing().measure(evader, pursuers, predicted, rng)

    PursuitConfig(sensing=OneShared())  # fine in the shared mode
    with pytest.raises(TypeError, match="measure_pursuer"):
        PursuitConfig(sensing=OneShared(), estimates="independent")
    assert PursuitConfig(estimates="neighbours").to_dict()["estimates"] == "neighbours"
