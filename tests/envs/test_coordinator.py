"""The single-agent coordinator envs: registration, both checkers, equivalence with the
ParallelEnv, masks."""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uavsurv_envs  # noqa: F401  (registers the ids)
from uavsurv_envs import observation_v0, search_v0

SEARCH_ID = "uavsurv/SearchCoordinator-v0"
OBS_ID = "uavsurv/ObservationCoordinator-v0"

CASES = [
    (SEARCH_ID, {"grid_shape": (3, 5), "n_uavs": 3, "max_cycles": 30}),
    (SEARCH_ID, {"grid_shape": (4, 3), "n_uavs": 2, "comm_topology": "both",
                 "state_targets": True}),
    (OBS_ID, {"depth": 3, "n_uavs": 2, "n_targets": 3, "max_cycles": 20}),
    (OBS_ID, {"depth": 3, "n_uavs": 3, "n_targets": 2, "max_cycles": 15, "comm_range": 900.0,
              "action_mask_in_obs": True}),
]  # fmt: skip


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_gymnasium_checker(env_id, kwargs):
    env = gymnasium.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_sb3_checker(env_id, kwargs):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gymnasium.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # image-shaped float observations: advice only
        sb3_checker.check_env(env.unwrapped, warn=True)


def test_kwargs_pass_through_and_spaces():
    env = gymnasium.make(SEARCH_ID, grid_shape=(4, 6), n_uavs=3)
    inner = env.unwrapped.parallel_env
    assert inner.config.grid_shape == (4, 6) and inner.config.n_uavs == 3
    # state channels: A positions + 2H maps/staleness + ground station (H = A + 1)
    assert env.observation_space.shape == (3 + 2 * 4 + 1, 4, 6)
    assert np.array_equal(env.action_space.nvec, [5, 5, 5])
    env = gymnasium.make(OBS_ID, depth=3, n_uavs=2, n_targets=4)
    assert env.observation_space.shape == (1 + 18 * 2 + 4 * 4,)
    assert np.array_equal(env.action_space.nvec, [14, 14])
    with pytest.raises(ValueError, match="n_uavs"):
        gymnasium.make(SEARCH_ID, n_uavs=0)


@pytest.mark.parametrize(
    ("env_id", "module", "kwargs", "n_actions"),
    [
        (SEARCH_ID, search_v0, {"grid_shape": (3, 4), "n_uavs": 2}, 5),
        (OBS_ID, observation_v0, {"depth": 3, "n_uavs": 2, "n_targets": 3, "max_cycles": 30}, 14),
    ],
)
def test_same_episode_as_parallel_env(env_id, module, kwargs, n_actions):
    env = gymnasium.make(env_id, **kwargs).unwrapped
    par = module.parallel_env(**kwargs)
    rng = np.random.default_rng(3)
    for seed in (0, 1):
        env.reset(seed=seed)
        par.reset(seed=seed)
        assert np.array_equal(env.state(), par.state())
        for _ in range(200):
            action = rng.integers(0, n_actions, size=2)
            obs, reward, term, trunc, info = env.step(action)
            _, prew, pterm, ptrunc, _pinfos = par.step(
                {a: int(action[i]) for i, a in enumerate(par.possible_agents)}
            )
            assert env.observation_space.contains(obs)
            assert reward == prew["uav_0"] and term == pterm["uav_0"] and trunc == ptrunc["uav_0"]
            assert np.array_equal(env.state(), par.state())
            if term or trunc:
                assert info["episode_stats"] == par.last_episode
                break


def test_masks_and_invalid_moves():
    env = gymnasium.make(SEARCH_ID, grid_shape=(3, 4), n_uavs=2, start=[(0, 0), (2, 3)]).unwrapped
    _, info = env.reset(seed=0)
    assert len(info["action_mask"]) == 2 and all(m.shape == (5,) for m in info["action_mask"])
    # the documented mask is what the space's own sample takes
    for _ in range(50):
        a = env.action_space.sample(mask=info["action_mask"])
        assert all(info["action_mask"][i][a[i]] for i in range(2))
    flat = env.action_masks()
    assert flat.shape == (10,) and flat.dtype == bool
    assert not flat[1] and not flat[3]  # uav_0 at (0, 0): no north, no west
    assert not flat[5 + 2] and not flat[5 + 4]  # uav_1 at (2, 3): no south, no east
    # an unavailable move leaves the UAV in place
    _, _, _, _, info = env.step(np.array([1, 4]))
    assert tuple(info["agent_infos"]["uav_0"]["cell"]) == (0, 0)
    assert tuple(info["agent_infos"]["uav_1"]["cell"]) == (2, 3)
    with pytest.raises(ValueError, match="integers"):
        env.step(np.array([0, 0, 0]))


def test_no_target_truth_in_search_observation():
    env = gymnasium.make(SEARCH_ID, grid_shape=(3, 4), n_uavs=2, state_targets=True).unwrapped
    obs, _ = env.reset(seed=0)
    assert obs.shape[0] == env.state().shape[0] - 1
    assert np.array_equal(obs, env.state()[:-1])


def test_the_old_ids_are_aliases():
    for name in ("SearchCoordinator-v0", "ObservationCoordinator-v0"):
        new = gymnasium.spec(f"uavsurv/{name}")
        old = gymnasium.spec(f"uavsurv_envs/{name}")
        assert new.entry_point == old.entry_point


@pytest.mark.parametrize(("env_id", "kwargs"), CASES)
def test_make_vec_builds_the_batched_vector_env_with_same_step_autoreset(env_id, kwargs):
    """``make_vec(..., vectorization_mode="vector_entry_point")``: a Gymnasium ``VectorEnv``
    with batched spaces, same-step autoreset as declared, and slot ``k``'s episodes those of
    the single coordinator with seeds ``s + k + i * N``."""
    n, seed, slot = 4, 11, 2
    venv = gymnasium.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                              **kwargs)  # fmt: skip
    assert isinstance(venv, gymnasium.vector.VectorEnv)
    assert venv.metadata["autoreset_mode"] is gymnasium.vector.AutoresetMode.SAME_STEP
    single = gymnasium.make(env_id, **kwargs)
    assert venv.single_observation_space == single.observation_space
    assert venv.single_action_space == single.action_space
    assert venv.observation_space == gymnasium.vector.utils.batch_space(single.observation_space, n)
    assert venv.action_space == gymnasium.vector.utils.batch_space(single.action_space, n)
    # the default vectorization mode of these ids is the vector entry point
    assert type(gymnasium.make_vec(env_id, num_envs=2, **kwargs).unwrapped) is type(venv)

    obs, infos = venv.reset(seed=seed)
    assert obs in venv.observation_space and obs.dtype == np.float32
    assert infos["action_mask"].shape == (n, venv.n_uavs, venv.n_actions)
    s_obs, _ = single.reset(seed=seed + slot)
    np.testing.assert_array_equal(obs[slot], s_obs)
    venv.action_space.seed(0)
    episodes, ends = 1, 0
    while ends < 2:
        actions = venv.action_space.sample()
        obs, rewards, terminated, truncated, infos = venv.step(actions)
        assert obs in venv.observation_space
        assert rewards.shape == terminated.shape == truncated.shape == (n,)
        assert rewards.dtype == np.float64 and terminated.dtype == truncated.dtype == np.bool_
        s_obs, s_rew, s_term, s_trunc, s_info = single.step(actions[slot])
        assert (rewards[slot], terminated[slot], truncated[slot]) == (s_rew, s_term, s_trunc)
        done = terminated | truncated
        if done.any():  # the last observation in final_obs, the next episode's first in obs
            np.testing.assert_array_equal(infos["_final_obs"], done)
            assert all((infos["final_obs"][k] is None) == (not done[k]) for k in range(n))
            assert infos["final_info"]["episode_stats"][done].tolist() != [None] * done.sum()
        if done[slot]:
            np.testing.assert_array_equal(infos["final_obs"][slot], s_obs)
            assert infos["final_info"]["episode_stats"][slot] == s_info["episode_stats"]
            s_obs, _ = single.reset(seed=seed + slot + episodes * n)
            assert infos["episode_seed"][slot] == seed + slot + episodes * n
            episodes, ends = episodes + 1, ends + 1
        np.testing.assert_array_equal(obs[slot], s_obs)
    venv.close()


def test_vector_coordinator_refuses_seed_lists_and_options():
    venv = gymnasium.make_vec(SEARCH_ID, num_envs=2, grid_shape=(3, 3))
    with pytest.raises(ValueError, match="seed must be an int or None"):
        venv.reset(seed=[0, 1])
    with pytest.raises(ValueError, match="options"):
        venv.reset(seed=0, options={"failures": {"uav_0": 3}})
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(venv.action_space.sample())
