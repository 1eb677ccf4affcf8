"""The batched vector envs against the ParallelEnvs, and the SB3 parameter-sharing view."""

from __future__ import annotations

import numpy as np
import pytest

from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv, make_vector_env, to_sb3

SEARCH_KW = {"grid_shape": (3, 4), "n_uavs": 2, "max_cycles": 40}
SEARCH_GS_KW = {
    "grid_shape": (4, 3),
    "n_uavs": 3,
    "n_targets": 2,
    "comm_range": 1.5,
    "comm_topology": "both",
    "start": "ground_station",
    "packet_loss": 0.2,
    "max_cycles": 30,
}
OBS_KW = {"depth": 3, "n_uavs": 2, "n_targets": 3, "max_cycles": 25}
OBS_LIMITED_KW = {
    "depth": 3,
    "n_uavs": 3,
    "n_targets": 2,
    "max_cycles": 20,
    "comm_range": 1500.0,
    "p_detect": 0.8,
    "false_alarm_rate": 0.1,
    "start": "random_leaves",
}


def _record(venv, actions: np.ndarray) -> dict[int, list[dict]]:
    """Run the vector env and split what it returned into episodes per slot."""
    obs, infos = venv.reset()
    episodes: dict[int, list[dict]] = {}
    current = {
        k: {"seed": int(infos["episode_seed"][k]), "obs": [obs[k].copy()], "rew": [], "act": []}
        for k in range(venv.n_envs)
    }
    for t in range(actions.shape[0]):
        obs, rewards, terminated, truncated, infos = venv.step(actions[t])
        done = {int(k): j for j, k in enumerate(infos.get("done_slots", []))}
        for k in range(venv.n_envs):
            ep = current[k]
            ep["act"].append(actions[t, k])
            ep["rew"].append(rewards[k])
            if k in done:
                j = done[k]
                ep["obs"].append(infos["final_observation"][j])
                ep["info"] = infos["final_info"][j]
                ep["return"] = infos["final_return"][j]
                ep["end"] = (bool(terminated[k]), bool(truncated[k]))
                episodes.setdefault(k, []).append(ep)
                current[k] = {
                    "seed": int(infos["episode_seed"][k]),
                    "obs": [obs[k].copy()],
                    "rew": [],
                    "act": [],
                }
            else:
                assert not terminated[k] and not truncated[k]
                ep["obs"].append(obs[k].copy())
    return episodes


def _replay(module, kwargs: dict, ep: dict) -> None:
    env = module.parallel_env(**kwargs)
    obs, _ = env.reset(seed=ep["seed"])
    agents = env.possible_agents
    assert np.array_equal(np.stack([obs[a] for a in agents]), ep["obs"][0])
    for t, act in enumerate(ep["act"]):
        obs, rewards, terms, truncs, _infos = env.step(
            {a: int(act[i]) for i, a in enumerate(agents)}
        )
        assert np.array_equal(np.stack([obs[a] for a in agents]), ep["obs"][t + 1])
        assert rewards[agents[0]] == ep["rew"][t]
    assert not env.agents, "the ParallelEnv episode must end where the batch's did"
    assert (terms[agents[0]], truncs[agents[0]]) == ep["end"]
    assert env.last_episode == ep["info"]
    assert np.isclose(sum(ep["rew"]), ep["return"])


@pytest.mark.parametrize(
    ("cls", "module", "kwargs", "n_actions"),
    [
        (SearchVectorEnv, search_v0, SEARCH_KW, 5),
        (SearchVectorEnv, search_v0, SEARCH_GS_KW, 5),
        (ObservationVectorEnv, observation_v0, OBS_KW, 14),
        (ObservationVectorEnv, observation_v0, OBS_LIMITED_KW, 14),
    ],
)
def test_same_trajectories_as_parallel_env(cls, module, kwargs, n_actions):
    n = 3
    venv = cls(n_envs=n, seed=11, **kwargs)
    rng = np.random.default_rng(5)
    actions = rng.integers(0, n_actions, size=(70, n, venv.n_uavs))
    episodes = _record(venv, actions)
    finished = [ep for eps in episodes.values() for ep in eps]
    assert len(finished) >= n, "every slot should finish at least one episode (auto-reset)"
    assert any(len(eps) >= 2 for eps in episodes.values())
    for ep in finished:
        _replay(module, kwargs, ep)


def test_seed_schedule():
    venv = SearchVectorEnv(n_envs=4, seed=100, **SEARCH_KW)
    _, infos = venv.reset()
    assert infos["episode_seed"].tolist() == [100, 101, 102, 103]
    rng = np.random.default_rng(0)
    seen: dict[int, list[int]] = {k: [100 + k] for k in range(4)}
    for _ in range(200):
        _, _, _, _, infos = venv.step(rng.integers(0, 5, size=(4, 2)))
        for k in infos.get("done_slots", []):
            seen[int(k)].append(int(infos["episode_seed"][k]))
    for k, seeds in seen.items():
        assert seeds == [100 + k + 4 * i for i in range(len(seeds))]
    # reset(seed) restarts the schedule; the same seed gives the same first observations
    obs_a, _ = venv.reset(seed=7)
    obs_b, _ = SearchVectorEnv(n_envs=4, seed=7, **SEARCH_KW).reset()
    assert np.array_equal(obs_a, obs_b)


def test_shapes_masks_and_errors():
    venv = make_vector_env("search", 5, 0, grid_shape=(3, 4), n_uavs=2)
    obs, infos = venv.reset()
    assert obs.shape == (5, 2, 5, 3, 4) and obs.dtype == np.float32
    assert infos["action_mask"].shape == (5, 2, 5)
    assert venv.state().shape[0] == 5
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((5, 3), dtype=int))
    with pytest.raises(ValueError, match=r"\[0, 4\]"):
        venv.step(np.full((5, 2), 5))
    with pytest.raises(ValueError, match="n_envs"):
        SearchVectorEnv(n_envs=0)
    with pytest.raises(RuntimeError, match="reset"):
        SearchVectorEnv(n_envs=1).step(np.zeros((1, 2), dtype=int))
    with pytest.raises(ValueError, match="env must be"):
        make_vector_env("nope")
    ovenv = make_vector_env("observation", 2, 0, **OBS_KW)
    obs, infos = ovenv.reset()
    assert obs.shape == (2, 2, ovenv.single_observation_space.shape[0])
    assert infos["action_mask"].shape == (2, 2, 14)


@pytest.mark.parametrize("agent_id", [False, True])
def test_sb3_view_rows_spaces_and_terminal_observation(agent_id):
    pytest.importorskip("stable_baselines3")
    venv = SearchVectorEnv(n_envs=3, seed=0, grid_shape=(3, 4), n_uavs=2, max_cycles=6)
    sb3 = to_sb3(venv, agent_id=agent_id)
    dim = 5 * 3 * 4 + (2 if agent_id else 0)
    assert sb3.num_envs == 6
    assert sb3.observation_space.shape == (dim,)
    assert sb3.action_space.n == 5
    obs = sb3.reset()
    assert obs.shape == (6, dim) and obs.dtype == np.float32
    assert sb3.observation_space.contains(obs[0])
    masks = np.stack(sb3.env_method("action_masks"))
    assert masks.shape == (6, 5) and masks.dtype == bool
    assert np.array_equal(masks, sb3.action_masks())
    assert sb3.get_attr("n_uavs") == [2] * 6
    if agent_id:
        assert np.array_equal(obs[:, -2:], np.tile(np.eye(2), (3, 1)))
    for _ in range(6):
        obs, rewards, dones, infos = sb3.step(np.zeros(6, dtype=np.int64))
        assert rewards.shape == (6,) and dones.shape == (6,)
        # team reward on every row of an episode
        assert np.array_equal(rewards[0::2], rewards[1::2])
    # max_cycles=6 with "stay": every episode truncates at step 6 (or terminates earlier)
    assert dones.all()
    for r, info in enumerate(infos):
        assert info["terminal_observation"].shape == (dim,)
        assert "episode_stats" in info
        assert ("episode" in info) == (r % 2 == 0)
    # terminal observations are the last observations before the reset, not the new episode's:
    # replay the same steps, the last one on the core directly (no auto-reset)
    stepped = SearchVectorEnv(n_envs=3, seed=0, grid_shape=(3, 4), n_uavs=2, max_cycles=6)
    stepped.reset()
    for _ in range(5):
        stepped.step(np.zeros((3, 2), dtype=np.int64))
    stepped.core.step(np.zeros((3, 2), dtype=np.int64))
    last = stepped.core.observations().reshape(6, -1)
    got = np.stack([info["terminal_observation"][: 5 * 12] for info in infos])
    assert np.array_equal(got, last)


def test_sb3_view_runs_with_ppo():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    venv = ObservationVectorEnv(n_envs=2, seed=0, **OBS_KW)
    model = PPO("MlpPolicy", to_sb3(venv, agent_id=True), n_steps=16, batch_size=32, seed=0)
    model.learn(64)
    assert model.num_timesteps >= 64
