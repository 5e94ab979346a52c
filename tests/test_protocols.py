"""The pluggable parts (pursuit.protocols): objects wherever a name is accepted, and clear errors.

User-defined parts live in tests/_custom_parts.py (importable by workers); the
batch-level checks on process pools and Dask are in test_batch.py.
"""

import functools

import numpy as np
import pytest
from _custom_parts import CentroidPolicy, DriftEvader, NotAPolicy, TraceFilter

from pursuit import (
    AreaMinimizingPolicy,
    FusedFilter,
    PointVoronoiPolicy,
    PursuitConfig,
    Sensing,
    random_scenarios,
    simulate,
)
from pursuit.protocols import Evader, Filter, Policy, SensingModel
from setmem import SetMembershipFilter

SCENARIO = random_scenarios(1, rng=31)[0]
SHORT = dict(max_steps=6)


def assert_same_episode(a, b):
    for k in a.ARRAYS:
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)
    assert a.captured == b.captured and a.capture_time == b.capture_time


def test_custom_parts_satisfy_the_protocols():
    assert isinstance(DriftEvader(), Evader)
    assert isinstance(CentroidPolicy(), Policy)
    assert isinstance(TraceFilter(SCENARIO.estimate), Filter)
    assert isinstance(Sensing(), SensingModel)
    assert not isinstance(NotAPolicy(), Policy)


def test_objects_equal_their_names_in_the_config():
    """A policy object, a filter factory and a sensing object give the episode of the equivalent names."""
    by_name = simulate(SCENARIO, "random_walk", PursuitConfig(filter="trace", **SHORT), rng=3)
    objects = PursuitConfig(
        policy=AreaMinimizingPolicy(1.0, fallback=PointVoronoiPolicy(1.0, on_unbounded="pure_pursuit")),
        filter=functools.partial(SetMembershipFilter, method="trace"),
        sensing=Sensing(),
        **SHORT,
    )
    by_object = simulate(SCENARIO, "random_walk", objects, rng=3)
    assert_same_episode(by_name, by_object)
    assert by_object.meta["policy"] == "area_min" and by_object.meta["filter"] == "SetMembershipFilter"
    # the user's own filter class, stepped through predict/update, equals the built-in trace filter
    assert_same_episode(
        by_name, simulate(SCENARIO, "random_walk", PursuitConfig(filter=TraceFilter, **SHORT), rng=3)
    )
    # the fused shortcut is the FusedFilter factory
    fused = simulate(SCENARIO, "random_walk", PursuitConfig(filter="fused", **SHORT), rng=3)
    assert_same_episode(
        fused, simulate(SCENARIO, "random_walk", PursuitConfig(filter=FusedFilter, **SHORT), rng=3)
    )
    assert fused.meta["filter"] == "fused"


def test_generator_and_seed_are_the_same_rng():
    cfg = PursuitConfig(**SHORT)
    a = simulate(SCENARIO, "random_walk", cfg, rng=5)
    b = simulate(SCENARIO, "random_walk", cfg, rng=np.random.default_rng(5))
    assert_same_episode(a, b)


def test_stateful_objects_do_not_leak_between_episodes():
    """simulate works on copies: reusing one straight_line evader object replays the same episode."""
    from pursuit.evaders import StraightLineEvader

    ev = StraightLineEvader(1.0)
    cfg = PursuitConfig(**SHORT)
    first = simulate(SCENARIO, ev, cfg, rng=0)
    assert ev.heading is None  # the caller's object is untouched
    other = random_scenarios(2, rng=31)[1]
    simulate(other, ev, cfg, rng=0)
    assert_same_episode(first, simulate(SCENARIO, ev, cfg, rng=0))
    assert_same_episode(first, simulate(SCENARIO, "straight_line", cfg, rng=0))


@pytest.mark.parametrize(
    "kw, error, match",
    [
        (dict(policy=NotAPolicy()), TypeError, "policy must be a name in .* or a policy"),
        (dict(policy=3), TypeError, "policy must be a name"),
        (dict(policy="greedy"), ValueError, "policy must be one of"),
        (dict(fallback="area_min"), ValueError, "fallback must be one of"),
        (dict(fallback=object()), TypeError, "fallback must be a name"),
        (dict(filter=42), TypeError, "filter must be a name in .* or a factory"),
        (dict(filter="kalman"), ValueError, "filter must be one of"),
        (dict(sensing="shared"), TypeError, "sensing must have a method measure"),
    ],
)
def test_bad_parts_are_named(kw, error, match):
    with pytest.raises(error, match=match):
        PursuitConfig(**kw)


def test_bad_objects_at_run_time_are_named():
    cfg = PursuitConfig(**SHORT)
    with pytest.raises(TypeError, match="an evader must be a strategy name or a callable"):
        simulate(SCENARIO, 7, cfg)
    with pytest.raises(ValueError, match="unknown evader strategy 'teleport'"):
        simulate(SCENARIO, "teleport", cfg)
    with pytest.raises(ValueError, match="exceeds the configuration's evader_speed"):
        simulate(SCENARIO, DriftEvader(2.0), cfg)
    with pytest.raises(ValueError, match="expected a finite velocity of shape"):
        simulate(SCENARIO, lambda e, p, rng: np.zeros(3), cfg)
    with pytest.raises(ValueError, match="expected finite velocities of shape"):
        simulate(SCENARIO, "stationary", PursuitConfig(policy=lambda E, P: P[:1], **SHORT))
    with pytest.raises(TypeError, match="lacks predict, update"):
        simulate(SCENARIO, "stationary", PursuitConfig(filter=lambda prior: object(), **SHORT))
