"""Every policy draws from its own random stream, derived from the episode seed."""

import numpy as np
import pytest
from gymnasium.utils import seeding

from baselines import make_policy, policy_rng
from baselines.base import Policy
from uavsurv_envs import search_v0


def test_policy_stream_is_not_the_env_stream():
    for seed in range(200):
        policy_bits = Policy.make_rng(seed).integers(0, 2**63, size=4)
        search_env_bits = seeding.np_random(seed)[0].integers(0, 2**63, size=4)
        observation_env_bits = np.random.default_rng(seed).integers(0, 2**63, size=4)
        assert not np.array_equal(policy_bits, search_env_bits)
        assert not np.array_equal(policy_bits, observation_env_bits)
        # ... yet reproducible from the seed alone
        assert np.array_equal(policy_bits, policy_rng(seed).integers(0, 2**63, size=4))


def test_policy_rng_accepts_numpy_seeds_and_rejects_bad_ones():
    assert np.array_equal(policy_rng(np.int64(3)).random(3), policy_rng(3).random(3))
    for bad in (-1, 1.5, "3", True):
        with pytest.raises(ValueError, match="seed"):
            policy_rng(bad)


def first_axis_agreement(make_rng) -> float:
    """Share of 400 seeds where US's UAV 0 starts vertically iff the target is in rows 0-4."""
    agree = 0
    for seed in range(400):
        policy = make_policy("US")
        policy.make_rng = make_rng
        env = search_v0.parallel_env(**policy.env_kwargs({"n_uavs": 2, "start": "ground_station"}))
        obs, infos = env.reset(seed=seed)
        policy.reset(env, seed=seed)
        vertical = policy.act(obs, infos)["uav_0"] in (1, 2)
        target_row = int(np.flatnonzero(env.core.targets[0])[0]) // 10
        agree += vertical == (target_row < 5)
    return agree / 400


def test_sweep_choices_are_independent_of_the_target_layout():
    # The original failure: with the env's own stream the first sweep axis was decided
    # entirely by the target's row (agreement 0 or 1); with the policy stream it is a coin flip.
    assert first_axis_agreement(lambda seed: seeding.np_random(seed)[0]) in (0.0, 1.0)
    assert 0.4 < first_axis_agreement(Policy.make_rng) < 0.6
