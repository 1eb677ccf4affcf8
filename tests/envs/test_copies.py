"""A copy (``copy.deepcopy`` or ``pickle``) of an env mid-episode continues exactly like the
original, for both ParallelEnvs and both vector envs (issue #9)."""

import copy
import pickle

import numpy as np
import pytest

from tests.helpers import deep_equal as same
from uavsurv_envs import observation_v0, search_v0
from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv

COPIES = {"deepcopy": copy.deepcopy, "pickle": lambda env: pickle.loads(pickle.dumps(env))}

SEARCH = [
    {"n_uavs": 3, "merge": "bu", "comm_range": 3, "packet_loss": 0.3},
    {"n_uavs": 2, "merge": "sdm", "comm_topology": "both", "max_cycles": 80},
    {"n_uavs": 3, "merge": "wiog", "comm_range": 2.5, "action_mask_in_obs": True},
]
OBSERVATION = [{"n_uavs": 2, "n_targets": 4, "max_cycles": 60}, {"comm_range": 1500.0}]


def continue_both(original, clone, n_actions, rng):
    steps = 0
    while original.agents:
        actions = {a: int(rng.integers(n_actions)) for a in original.agents}
        out_a, out_b = original.step(actions), clone.step(dict(actions))
        assert same(out_a, out_b)
        assert np.array_equal(original.state(), clone.state())
        steps += 1
    assert not clone.agents
    return steps


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("kwargs", SEARCH)
def test_search_env_copy_mid_episode_continues_identically(how, kwargs):
    env = search_v0.parallel_env(**kwargs)
    env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(12):
        env.step({a: int(rng.integers(5)) for a in env.agents})
    clone = COPIES[how](env)
    assert clone.t == env.t == 12 and clone.agents == env.agents
    assert continue_both(env, clone, 5, rng) > 0
    # the copy is independent: resetting it leaves the original alone
    clone.reset(seed=1)
    assert not env.agents and clone.agents


@pytest.mark.parametrize("how", COPIES)
@pytest.mark.parametrize("kwargs", OBSERVATION)
def test_observation_env_copy_mid_episode_continues_identically(how, kwargs):
    env = observation_v0.parallel_env(**kwargs)
    env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(10):
        env.step({a: int(rng.integers(14)) for a in env.agents})
    clone = COPIES[how](env)
    assert same(clone.measurements(), env.measurements())
    original_rng, clone_rng = np.random.default_rng(2), np.random.default_rng(2)
    while env.agents:
        actions = {a: int(original_rng.integers(14)) for a in env.agents}
        out_a = env.step(actions)
        out_b = clone.step({a: int(clone_rng.integers(14)) for a in clone.agents})
        assert same(out_a, out_b)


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
