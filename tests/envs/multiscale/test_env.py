"""The multi-scale observation env: PettingZoo harness, determinism, objective, validation."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pettingzoo
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

import uavsurv_envs  # noqa: F401  (registers the ids)
from tests.helpers import deep_equal as same
from tests.helpers import play, random_actions
from uavsurv_envs import observation_v0
from uavsurv_envs.multiscale import ObservationConfig, ObservationCore
from uavsurv_envs.multiscale.quadtree import MOVE_STAY
from uavsurv_envs.multiscale.views import observation_slices

COMBOS = [
    {},
    {"action_mask_in_obs": True},
    {"n_uavs": 4, "n_targets": 5, "comm_range": 600.0, "p_detect": 0.7, "false_alarm_rate": 0.3},
    {"depth": 1, "n_uavs": 1, "n_targets": 1},
    {"depth": 3, "region_size": (300.0, 200.0), "start": "random_leaves", "obs_noise": 0.0},
    {"depth": 4, "start": [(4, 0, 0), (2, 1, 1)], "n_uavs": 2, "alpha": 1.0, "comm_range": 0.0},
]


@pytest.mark.parametrize("kwargs", COMBOS)
def test_pettingzoo_harness(kwargs):
    kwargs = {"max_cycles": 40, **kwargs}
    parallel_api_test(observation_v0.parallel_env(**kwargs), num_cycles=60)
    parallel_seed_test(lambda: observation_v0.parallel_env(**kwargs), num_cycles=60)
    with warnings.catch_warnings():
        # The Dict observation of action_mask_in_obs=True is flagged as unusual by api_test.
        warnings.simplefilter("ignore", UserWarning)
        api_test(observation_v0.env(**kwargs), num_cycles=60)


def test_registered_ids():
    env = pettingzoo.make("parallel", "uavsurv/observation-v0", depth=3)
    assert env.config.depth == 3
    aec = pettingzoo.make("aec", "uavsurv/observation-v0", depth=3)
    aec.reset(seed=0)
    assert aec.agents == ["uav_0", "uav_1", "uav_2"]


@pytest.mark.parametrize("kwargs", [COMBOS[0], COMBOS[2], COMBOS[4]])
def test_whole_episode_determinism(kwargs):
    kwargs = {"max_cycles": 80, **kwargs}
    t1 = play(observation_v0.parallel_env(**kwargs), 7, 1)
    t2 = play(observation_v0.parallel_env(**kwargs), 7, 1)
    assert same(t1, t2)
    env = observation_v0.parallel_env(**kwargs)
    play(env, 3, 2)
    assert same(play(env, 7, 1), t1)  # reset(seed) fully reseeds a used env
    t3 = play(observation_v0.parallel_env(**kwargs), 8, 1)
    assert not same(t1, t3)


@pytest.mark.parametrize("kwargs", [COMBOS[0], COMBOS[2]])
def test_batched_core_matches_parallel_env(kwargs):
    kwargs = {"max_cycles": 30, **kwargs}
    seeds = [11, 12, 13]
    cfg = ObservationConfig.create(**kwargs)
    core = ObservationCore(cfg, n_envs=len(seeds))
    core.reset(range(len(seeds)), [np.random.default_rng(s) for s in seeds])
    envs = [observation_v0.parallel_env(**kwargs) for _ in seeds]
    for env, s in zip(envs, seeds, strict=True):
        env.reset(seed=s)
    rng = np.random.default_rng(0)
    for _ in range(cfg.max_cycles):
        actions = rng.integers(0, 14, size=(len(seeds), cfg.n_uavs))
        rewards, _, truncated = core.step(actions)
        for i, env in enumerate(envs):
            obs, rew, _, trunc, _ = env.step(
                dict(zip(env.possible_agents, actions[i].tolist(), strict=True))
            )
            assert rew["uav_0"] == rewards[i]
            assert trunc["uav_0"] == truncated[i]
            assert np.array_equal(obs["uav_1"], core.observations()[i, 1])
            assert np.array_equal(env.state(), core.state()[i])
    # Resetting one slot leaves the others untouched and matches a fresh env.
    before = core.targets[[0, 2]].copy()
    core.reset([1], [np.random.default_rng(99)])
    assert np.array_equal(core.targets[[0, 2]], before)
    env = observation_v0.parallel_env(**kwargs)
    env.reset(seed=99)
    assert np.array_equal(env.state(), core.state([1])[0])


@pytest.mark.parametrize(("depth", "alpha"), [(5, 1.0), (5, 0.5), (3, 0.2), (1, 0.0), (7, 0.9)])
def test_staying_at_root_scores_closed_form(depth, alpha):
    env = observation_v0.parallel_env(depth=depth, alpha=alpha, max_cycles=50, n_targets=6,
                                      region_size=(500.0, 300.0))  # fmt: skip
    env.reset(seed=0)
    total = 0.0
    while env.agents:
        _, rew, _, _, _infos = env.step(dict.fromkeys(env.agents, MOVE_STAY))
        total += rew["uav_0"]
    g = env.last_episode["g"]
    if alpha == 1.0:
        assert g == 1.0
    assert g == pytest.approx(alpha + (1 - alpha) / 2 ** (depth - 1), rel=1e-12)
    assert total / 50 == pytest.approx(g, rel=1e-12)


def test_summed_rewards_equal_g_and_episode_info():
    env = observation_v0.parallel_env(
        max_cycles=200, alpha=0.3, n_targets=10, start="random_leaves"
    )
    rng = np.random.default_rng(5)
    _, infos = env.reset(seed=4)
    total, steps = 0.0, 0
    cost = 0
    while env.agents:
        _, rew, terms, truncs, infos = env.step(random_actions(env, rng, infos))
        total += rew["uav_2"]
        steps += 1
        cost += sum(5 - infos[a]["node"][0] for a in env.possible_agents)
        assert not any(terms.values())
        assert all(truncs.values()) == (steps == 200)
    ep = env.last_episode
    assert steps == ep["length"] == 200
    assert total / 200 == pytest.approx(ep["g"], rel=1e-12)
    assert ep["g"] == pytest.approx(0.3 * ep["upsilon"] + 0.7 * ep["psi"], rel=1e-12)
    assert ep["cost"] == cost
    assert sum(ep["observations_per_depth"]) == ep["upsilon_sum"]
    assert sum(ep["uav_steps_per_depth"]) == 3 * 200
    assert np.array(ep["observations_per_target_depth"]).shape == (10, 5)
    assert 0.0 <= ep["g"] <= 1.0
    assert not any("episode" in infos[a] for a in env.possible_agents)  # default: arrays


def test_observations_in_spaces_and_layout():
    kwargs = {"n_uavs": 3, "n_targets": 4, "comm_range": 1000.0, "max_cycles": 30, "p_detect": 0.9}
    env = observation_v0.parallel_env(**kwargs)
    obs, infos = env.reset(seed=1)
    sl = observation_slices(env.config)
    rng = np.random.default_rng(0)
    while env.agents:
        for a in env.agents:
            assert env.observation_space(a).contains(obs[a])
            assert np.array_equal(obs[a][sl["action_mask"]], infos[a]["action_mask"])
            d, _, _ = infos[a]["node"]
            assert obs[a][0] == pytest.approx((d - 1) / 4)
        assert env.state_space.contains(env.state())
        obs, _, _, _, infos = env.step(random_actions(env, rng, infos))
    assert env.observation_space("uav_0").shape == (4 + 14 + 16 + 8,)


def test_root_start_measures_everything_without_noise():
    env = observation_v0.parallel_env(obs_noise=0.0, n_targets=5)
    env.reset(seed=3)
    m = env.measurements()
    assert (m.times == 0).all() and m.t == 0
    np.testing.assert_array_equal(m.positions, env.core.targets[0][:, ::2])  # true positions
    np.testing.assert_allclose(
        m.positions, env.state()[13:33].reshape(5, 4)[:, :2] * 4096.0, rtol=1e-6
    )


def test_limited_comm_pictures_hold_only_in_range_measurements():
    kwargs = {"depth": 4, "n_uavs": 2, "start": [(4, 0, 0), (4, 7, 7)], "comm_range": 0.0}
    env = observation_v0.parallel_env(**kwargs, n_targets=30, max_cycles=50)
    env.reset(seed=2)
    core = env.core  # test-only look at the true state
    for _ in range(50):
        env.step({"uav_0": MOVE_STAY, "uav_1": MOVE_STAY})
        for i, agent in enumerate(env.possible_agents):
            m = env.measurements(agent)
            now = m.times == m.t
            assert np.array_equal(now, core.seen[0, i])
            assert np.isnan(m.positions[m.times < 0]).all()
        team = env.measurements()
        assert np.array_equal(team.times == team.t, core.observed[0])
    obs, _ = env.reset(seed=2)
    assert (obs["uav_0"][-4:] == 0).all()  # the teammate is out of range: its block is zeros


def test_no_detection_means_nothing_observed():
    env = observation_v0.parallel_env(p_detect=0.0, max_cycles=20)
    env.reset(seed=0)
    while env.agents:
        _, _, _, _, _infos = env.step(dict.fromkeys(env.agents, MOVE_STAY))
    assert env.last_episode["g"] == 0.0
    assert (env.measurements().times < 0).all()


def test_unavailable_move_stays_and_bad_actions_raise():
    env = observation_v0.parallel_env(depth=3)
    _, infos = env.reset(seed=0)
    assert tuple(infos["uav_0"]["node"]) == (1, 0, 0)
    _, _, _, _, infos = env.step({"uav_0": 13, "uav_1": 5, "uav_2": 2})  # parent/E at root
    assert [tuple(infos[a]["node"]) for a in env.agents] == [(1, 0, 0), (1, 0, 0), (2, 1, 1)]
    for bad in (14, -1, 2.5, "3", None):
        with pytest.raises(ValueError):
            env.step({"uav_0": bad, "uav_1": 4, "uav_2": 4})
    with pytest.raises(ValueError, match="no action"):
        env.step({"uav_0": 4, "uav_1": 4})
    with pytest.raises(ValueError, match="unknown"):
        env.step({"uav_0": 4, "uav_1": 4, "uav_2": 4, "uav_9": 4})
    aec = observation_v0.env(depth=3)
    aec.reset(seed=0)
    aec.step(20)  # parallel_to_aec collects the actions of a cycle and steps at its end
    aec.step(4)
    with pytest.raises(ValueError, match="uav_0"):
        aec.step(4)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"depth": 0}, "depth"),
        ({"depth": 11}, "depth"),
        ({"obs_noise": -1.0}, "obs_noise"),
        ({"process_noise": -0.1}, "process_noise"),
        ({"alpha": 1.5}, "alpha"),
        ({"alpha": -0.1}, "alpha"),
        ({"n_uavs": 0}, "n_uavs"),
        ({"n_targets": 0}, "n_targets"),
        ({"max_cycles": 0}, "max_cycles"),
        ({"region_size": (100.0, 0.0)}, "region_size"),
        ({"region_size": 100.0}, "region_size"),
        ({"start": "leaves"}, "start"),
        ({"start": [(1, 0, 0)]}, "start"),
        ({"start": [(1, 0, 0), (2, 2, 0), (1, 0, 0)]}, "start"),
        ({"start": [(1, 0, 0), (6, 0, 0), (1, 0, 0)]}, "start"),
        ({"p_detect": 1.2}, "p_detect"),
        ({"false_alarm_rate": -0.5}, "false_alarm_rate"),
        ({"comm_range": -1.0}, "comm_range"),
        ({"target_speed": -5.0}, "target_speed"),
        ({"action_mask_in_obs": 1}, "action_mask_in_obs"),
        ({"render_mode": "ansi"}, "render_mode"),
    ],
)
def test_invalid_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        observation_v0.parallel_env(**kwargs)


def test_rgb_array_and_human_render():
    env = observation_v0.parallel_env(
        render_mode="rgb_array", region_size=(400.0, 200.0), max_cycles=5
    )
    env.reset(seed=0)
    env.step(dict.fromkeys(env.agents, 0))
    frame = env.render()
    assert frame.shape == (*env._renderer.shape, 3) and frame.dtype == np.uint8
    assert env._renderer.map_shape == (256, 512)
    assert (frame != 255).any()
    with pytest.warns(UserWarning, match="render_mode"):
        assert observation_v0.parallel_env().render() is None
    human = observation_v0.parallel_env(render_mode="human", max_cycles=2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        human.reset(seed=0)
        human.step(dict.fromkeys(human.agents, 4))
    human.close()


def test_comm_range_inf_by_default():
    assert math.isinf(observation_v0.parallel_env().config.comm_range)
