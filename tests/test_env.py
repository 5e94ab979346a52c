"""The learning environments (pursuit.env): the PettingZoo and Gymnasium APIs, seeds as simulate, bounds.

Claims are checked against independent computations: the APIs by the
libraries' own checkers, the trajectories against :func:`pursuit.simulate`
(itself tested in test_simulation.py), clipping by the distances actually
moved, the filter's guarantee by the ellipsoid inequality written out.
"""

from __future__ import annotations

import importlib
import subprocess
import sys
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")
pytest.importorskip("pettingzoo")

from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

from pursuit import PursuitConfig, ScenarioSpec, make_evader, random_scenarios, simulate
from pursuit.env import EVADER_ENV_ID, EvaderEnv, PursuitParallelEnv
from pursuit.simulation import EpisodeStepper

#: check_env warns that unbounded boxes are "probably too low/high": positions are unbounded in R^d.
INF_BOUNDS = ".*Box observation space (minimum|maximum) value is -?infinity"


def _strict(fn, *args, **kw):
    """``fn(*args, **kw)`` with every warning an error (but the documented unbounded-box one)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.filterwarnings("ignore", message=INF_BOUNDS)
        return fn(*args, **kw)


def _in_estimate(state, d):
    """``(e - mu)^T Sigma^-1 (e - mu)`` from a parallel env's state vector, written out."""
    e, mu = state[:d], state[d : 2 * d]
    S = np.zeros((d, d))
    S[np.triu_indices(d)] = state[2 * d : 2 * d + d * (d + 1) // 2]
    S = S + np.triu(S, 1).T
    r = e - mu
    return float(r @ np.linalg.solve(S, r))


# --------------------------------------------------------------------------- the APIs
def test_parallel_api_test_passes():
    env = PursuitParallelEnv(max_steps=12)
    _strict(parallel_api_test, env, num_cycles=30)


def test_parallel_seed_test_passes():
    _strict(parallel_seed_test, lambda: PursuitParallelEnv(max_steps=6), num_cycles=10)


def test_parallel_api_test_passes_in_3d_with_area_max_evader():
    spec = ScenarioSpec(dim=3, n_pursuers=5)
    env = PursuitParallelEnv(spec, evader="area_max", max_steps=4)
    _strict(parallel_api_test, env, num_cycles=8)


def test_gymnasium_check_env_passes():
    import gymnasium

    _strict(check_env, gymnasium.make(EVADER_ENV_ID, max_steps=10).unwrapped)
    _strict(check_env, EvaderEnv(max_steps=5), skip_render_check=True)


# --------------------------------------------------------------------------- seeds = simulate
@pytest.mark.parametrize("evader", ["random_walk", "largest_gap"])
@pytest.mark.parametrize("seed", [0, 3])
def test_policy_actions_reproduce_simulate(seed, evader):
    cfg = PursuitConfig(max_steps=25)
    env = PursuitParallelEnv(config=cfg, evader=evader)
    env.reset(seed=seed)
    states, rewards = [env.state()], []
    while env.agents:
        _, rew, term, trunc, info = env.step(env.policy_actions())
        states.append(env.state())
        rewards.append(rew["pursuer_0"])
    r = simulate(random_scenarios(1, seed)[0], evader, cfg, rng=seed)
    tri = np.triu_indices(2)
    want = [
        np.concatenate([e, c, S[tri], P.ravel()])
        for e, c, S, P in zip(r.evader, r.center, r.shape, r.pursuers)
    ]
    assert len(states) == len(want)
    for got, exp in zip(states, want):
        assert np.array_equal(got, exp)  # bit for bit
    assert term["pursuer_0"] == r.captured and trunc["pursuer_0"] == (not r.captured)
    assert info["pursuer_0"]["time"] == (r.capture_time if r.captured else cfg.max_steps * cfg.dt)
    assert sum(rewards) == pytest.approx(-info["pursuer_0"]["time"], abs=1e-12)


def test_recorded_episode_equals_simulate():
    cfg = PursuitConfig(max_steps=15)
    env = PursuitParallelEnv(config=cfg, evader="area_max", record=True)
    env.reset(seed=5)
    while env.agents:
        env.step(env.policy_actions())
    got, want = env.result(), simulate(random_scenarios(1, 5)[0], "area_max", cfg, rng=5)
    for key in ("t", "evader", "pursuers", "center", "shape", "min_distance", "max_eig", "inside"):
        assert np.array_equal(getattr(got, key), getattr(want, key)), key
    assert np.allclose(got.area, want.area, rtol=1e-12, equal_nan=True)
    assert np.allclose(got.area_increase, want.area_increase, rtol=1e-9, atol=1e-15, equal_nan=True)
    assert got.captured == want.captured and got.capture_time == want.capture_time


@pytest.mark.parametrize("strategy", ["largest_gap", "stationary"])
def test_evader_env_with_library_evader_reproduces_simulate(strategy):
    cfg = PursuitConfig(max_steps=20)
    env = EvaderEnv(config=cfg)
    obs, _ = env.reset(seed=2)
    lay, evader, unused = env.observation_layout, make_evader(strategy), np.random.default_rng(99)
    traj, total, terminated, truncated = [obs[lay["evader"]]], 0.0, False, False
    while not (terminated or truncated):
        e, P = obs[lay["evader"]], obs[lay["pursuers"]].reshape(-1, 2)
        obs, reward, terminated, truncated, _ = env.step(evader(e, P, unused))
        traj.append(obs[lay["evader"]])
        total += reward
    r = simulate(random_scenarios(1, 2)[0], strategy, cfg, rng=2)
    assert np.array_equal(np.array(traj), r.evader)
    assert np.array_equal(obs[lay["pursuers"]].reshape(-1, 2), r.pursuers[-1])
    assert terminated == r.captured and total == len(r.t) - 1 - int(r.captured)  # +1 per survived step


def test_substeps_hold_the_action_and_rewards_sum_to_minus_the_time():
    cfg = PursuitConfig(max_steps=40, substeps=3, pursuer_speed=1.5)
    env = PursuitParallelEnv(config=cfg, evader="stationary", record=True)
    env.reset(seed=6)
    total = 0.0
    while env.agents:
        _, rew, term, _, info = env.step(env.policy_actions())
        total += rew["pursuer_3"]
    r = env.result()
    assert term["pursuer_3"] and r.captured  # faster pursuers catch a stationary evader
    assert total == pytest.approx(-r.capture_time, abs=1e-12) and info["pursuer_3"]["time"] == r.capture_time
    dist = np.min(np.linalg.norm(r.pursuers[-1] - r.evader[-1], axis=1))
    assert dist <= cfg.capture_radius < np.min(np.linalg.norm(r.pursuers[-2] - r.evader[-2], axis=1))
    assert r.area_increase.shape == (len(r.t) - 1,)


def test_stepper_is_simulate():
    sc = random_scenarios(1, 8)[0]
    cfg = PursuitConfig(max_steps=10, substeps=2)
    ep = EpisodeStepper(sc, "random_walk", cfg, rng=8)
    while not ep.done:
        ep.step()
    a, b = ep.result(), simulate(sc, "random_walk", cfg, rng=8)
    for key in ("t", "evader", "pursuers", "shape", "area", "area_increase"):
        assert np.array_equal(getattr(a, key), getattr(b, key), equal_nan=True), key


def test_same_seed_same_episode_and_reset_draws_seeds():
    env = PursuitParallelEnv(max_steps=5)
    acts = {a: np.array([0.3, -0.2]) for a in env.possible_agents}
    runs = []
    for _ in range(2):
        env.reset(seed=11)
        runs.append([env.step(acts)[0]["pursuer_1"] for _ in range(3)])
        _, info = env.reset()  # the next seed, drawn from the seeded generator
        runs[-1].append(info["pursuer_0"]["seed"])
    assert all(np.array_equal(x, y) for x, y in zip(*runs))
    assert runs[0][-1] != 11


# --------------------------------------------------------------------------- bounds and errors
def test_actions_are_clipped_to_the_speed_ball():
    cfg = PursuitConfig(max_steps=5, pursuer_speed=2.0, dt=0.5)
    env = PursuitParallelEnv(config=cfg, evader="stationary")
    obs, _ = env.reset(seed=1)
    lay = env.observation_layout
    before = obs["pursuer_0"][lay["pursuers"]].reshape(-1, 2)
    asked = {
        "pursuer_0": [100.0, 0.0],
        "pursuer_1": [2.0, 2.0],
        "pursuer_2": [0.3, 0.4],
        "pursuer_3": [0.0, 0.0],
    }
    obs, *_ = env.step(asked)
    moved = np.linalg.norm(obs["pursuer_0"][lay["pursuers"]].reshape(-1, 2) - before, axis=1)
    assert moved == pytest.approx([1.0, 1.0, 0.25, 0.0], rel=1e-12)  # speed * dt at most; inside: as asked
    box = env.action_space("pursuer_0")
    assert np.all(box.low == -2.0) and np.all(box.high == 2.0)


def test_evader_actions_are_clipped():
    env = EvaderEnv(config=PursuitConfig(evader_speed=0.5, max_steps=3))
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    e0 = obs[lay["evader"]]
    obs, *_ = env.step(np.array([-7.0, 7.0]))
    assert np.linalg.norm(obs[lay["evader"]] - e0) == pytest.approx(0.5, rel=1e-12)


def test_bad_actions_raise():
    env = PursuitParallelEnv(max_steps=3)
    env.reset(seed=0)
    good = {a: np.zeros(2) for a in env.agents}
    with pytest.raises(ValueError, match="missing"):
        env.step({"pursuer_0": np.zeros(2)})
    with pytest.raises(ValueError, match="unknown"):
        env.step({**good, "pursuer_9": np.zeros(2)})
    with pytest.raises(ValueError, match="finite"):
        env.step({**good, "pursuer_2": np.array([np.nan, 0.0])})
    with pytest.raises(ValueError, match="shape"):
        env.step({**good, "pursuer_2": np.zeros(3)})
    for _ in range(3):
        env.step(good)
    assert env.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        env.step(good)
    evader = EvaderEnv(max_steps=2)
    with pytest.raises(RuntimeError, match="reset"):
        evader.step(np.zeros(2))
    evader.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        evader.step(np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        evader.step([np.inf, 0.0])


def test_bad_construction_and_scenarios_raise():
    with pytest.raises(ValueError, match="unknown evader"):
        PursuitParallelEnv(evader="teleport")
    env = PursuitParallelEnv()
    three_d = random_scenarios(1, 0, ScenarioSpec(dim=3, n_pursuers=6))[0]
    with pytest.raises(ValueError, match="4 pursuers in 2-D"):
        env.reset(options={"scenario": three_d})
    with pytest.raises(TypeError, match="Scenario"):
        env.reset(options={"scenario": "sc"})
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    sc = random_scenarios(1, 0)[0]
    ep = EpisodeStepper(sc, None, PursuitConfig(evader_speed=1.0))
    with pytest.raises(ValueError, match="evader_velocity"):
        ep.step()
    with pytest.raises(ValueError, match=r"\|v\| <="):
        ep.step(evader_velocity=[1.5, 0.0])


def test_observation_layout_matches_the_scenario():
    sc = random_scenarios(1, 4)[0]
    env = PursuitParallelEnv(scenario=sc)
    obs, _ = env.reset(seed=0)
    lay = env.observation_layout
    for i, agent in enumerate(env.possible_agents):
        o = obs[agent]
        assert np.array_equal(o[lay["own"]], sc.pursuers[i])
        assert np.array_equal(o[lay["pursuers"]], sc.pursuers.ravel())
        assert np.array_equal(o[lay["center"]], sc.estimate.center)
        S = np.zeros((2, 2))
        S[np.triu_indices(2)] = o[lay["shape"]]
        assert np.array_equal(S + np.triu(S, 1).T, sc.estimate.shape)
    state = env.state()
    assert state in env.state_space and np.array_equal(state[:2], sc.evader)
    ev = EvaderEnv(scenario=sc)
    o, _ = ev.reset(seed=0)
    assert np.array_equal(o[ev.observation_layout["evader"]], sc.evader)
    assert np.array_equal(o[ev.observation_layout["pursuers"]], sc.pursuers.ravel())


# --------------------------------------------------------------------------- random policies
def _random_episodes(n, max_steps):
    env = PursuitParallelEnv(max_steps=max_steps, evader="random_walk")
    for a in env.possible_agents:
        env.action_space(a).seed(7)
    lengths, cfg = [], env.config
    for k in range(n):
        env.reset(seed=k)
        steps = 0
        while env.agents:
            before = env.state()
            actions = {a: env.action_space(a).sample() for a in env.agents}
            _, rew, term, trunc, _ = env.step(actions)
            state, steps = env.state(), steps + 1
            P0, P1 = before[7:].reshape(-1, 2), state[7:].reshape(-1, 2)
            assert np.all(np.linalg.norm(P1 - P0, axis=1) <= cfg.pursuer_speed * cfg.dt * (1 + 1e-12))
            assert _in_estimate(state, 2) <= 1 + 1e-9  # the filter never loses the evader
            dist = float(np.min(np.linalg.norm(P1 - state[:2], axis=1)))
            assert term["pursuer_0"] == (dist <= cfg.capture_radius)
            assert trunc["pursuer_0"] == (not term["pursuer_0"] and steps == max_steps)
            assert rew["pursuer_0"] == pytest.approx(-cfg.dt)
        lengths.append(steps)
    assert 1 <= min(lengths) and max(lengths) <= max_steps


def test_five_random_policy_episodes():
    _random_episodes(5, 4)


@pytest.mark.slow
def test_hundred_random_policy_episodes():
    _random_episodes(100, 8)


def test_evader_env_rewards_and_termination():
    env = EvaderEnv(config=PursuitConfig(evader_speed=0.2), max_steps=30)
    obs, _ = env.reset(seed=1)
    lay, total, done, R = env.observation_layout, 0.0, False, env.config.capture_radius
    while not done:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        P, e = obs[lay["pursuers"]].reshape(-1, 2), obs[lay["evader"]]
        assert terminated == (float(np.min(np.linalg.norm(P - e, axis=1))) <= R)
        assert reward == (0.0 if terminated else 1.0)
        total, done = total + reward, terminated or truncated
    assert total == env.stepper.steps - int(terminated)
    assert info["time"] == pytest.approx(env.stepper.steps * env.config.dt)


# --------------------------------------------------------------------------- the optional extra
def test_import_pursuit_does_not_import_rl_libraries():
    code = "import sys, pursuit; print('gymnasium' in sys.modules, 'pettingzoo' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_missing_extra_gives_a_clear_import_error(monkeypatch):
    for name in [m for m in sys.modules if m == "pursuit.env" or m.startswith("pursuit.env.")]:
        monkeypatch.delitem(sys.modules, name)  # restored afterwards
    monkeypatch.setitem(sys.modules, "pettingzoo", None)  # as if not installed
    with pytest.raises(ImportError, match=r"pettingzoo.*pip install setmem-pursuit\[rl\]"):
        importlib.import_module("pursuit.env")
