"""A copy (``copy.deepcopy`` or ``pickle``) of an env mid-episode continues exactly like the
original, for both ParallelEnvs and both vector envs."""

import copy
import pickle

import numpy as np
import pytest

from tests.helpers import deep_equal as same
from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv

COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda env: pickle.loads(pickle.dumps(env))}

ENVS = [
    (search_v0, {"n_uavs": 3, "merge": "bu", "comm_range": 3, "packet_loss": 0.3}),
    (search_v0, {"n_uavs": 2, "merge": "sdm", "comm_topology": "both", "max_cycles": 80}),
    (search_v0, {"n_uavs": 3, "merge": "wiog", "comm_range": 2.5, "action_mask_in_obs": True}),
    (observation_v0, {"n_uavs": 2, "n_targets": 4, "max_cycles": 60}),
    (observation_v0, {"comm_range": 1500.0, "max_cycles": 80}),
]


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("module, kwargs", ENVS)
def test_parallel_env_copy_mid_episode_continues_identically(how, module, kwargs):
    env = module.parallel_env(**kwargs)
    n_actions = env.action_space(env.possible_agents[0]).n
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(12):
        env.step({a: int(rng.integers(n_actions)) for a in env.agents})
    clone = COPIES[how](env)
    assert clone.agents == env.agents and clone.agents
    assert np.array_equal(clone.state(), env.state())
    while env.agents:
        actions = {a: int(rng.integers(n_actions)) for a in env.agents}
        assert same(env.step(actions), clone.step(dict(actions)))
        assert np.array_equal(env.state(), clone.state())
    assert not clone.agents
    # the copy is independent: resetting it leaves the original alone
    clone.reset(seed=1)
    assert not env.agents and clone.agents


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize(
    "make",
    [
        lambda: SearchVectorEnv(8, seed=0, grid_shape=(5, 6), n_uavs=2, comm_range=2),
        lambda: ObservationVectorEnv(6, seed=0, n_uavs=2, n_targets=3, max_cycles=25),
        lambda: ObservationVectorEnv(4, seed=0, n_uavs=2, comm_range=1000.0, max_cycles=25),
    ],
)
def test_vector_env_copy_mid_run_continues_identically(how, make):
    venv = make()
    venv.reset()
    rng = np.random.default_rng(0)
    shape = (venv.n_envs, venv.n_uavs)
    for _ in range(15):
        venv.step(rng.integers(venv.n_actions, size=shape))
    clone = COPIES[how](venv)
    for _ in range(40):  # across auto-resets
        actions = rng.integers(venv.n_actions, size=shape)
        assert same(venv.step(actions), clone.step(actions.copy()))
    if isinstance(venv, ObservationVectorEnv):
        for k in range(venv.n_envs):
            assert same(venv.core.episode_stats(k), clone.core.episode_stats(k))
