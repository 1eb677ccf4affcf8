"""Where the training package's pieces live: the old import paths (``training.schema``,
``training.batched_ppo``) give the very objects of the modules that now hold them, and the
parts every trained policy shares (:class:`training.policy.TrainedPolicy`'s reset and act,
:func:`training.policy.record_finished`) behave as each policy's own copy did."""

from __future__ import annotations

import importlib

import numpy as np
import pytest

from training import algorithms, config_rules, run_checks, run_keys, schema
from training.policy import TrainedPolicy, record_finished

HOMES = (config_rules, algorithms, run_keys, run_checks)


def test_every_schema_name_is_its_home_module_s_object():
    homes = {}
    for name in schema.__all__:
        value = getattr(schema, name)
        owners = [m for m in HOMES if name in vars(m) and vars(m)[name] is value]
        if name != "command_name":
            assert owners, f"training.schema.{name} is not the object of any home module"
        homes[name] = owners
    # the first holder in dependency order is the module that defines it
    assert homes["check_run"][0] is run_checks
    assert homes["ConfigError"][0] is config_rules
    assert homes["RUN_KEYS"][0] is run_keys
    assert homes["ALGORITHMS"][0] is algorithms
    # the registry is one dict: an algorithm registered through either path is in both
    assert schema.ALGORITHMS is algorithms.ALGORITHMS is run_checks.ALGORITHMS


def test_batched_ppo_keeps_its_names():
    batched_ppo = importlib.import_module("training.batched_ppo")
    settings = importlib.import_module("training.batched_settings")
    trainer = importlib.import_module("training.batched_trainer")
    assert batched_ppo.PPO_KEYS is settings.PPO_KEYS
    assert batched_ppo.check_args is settings.check_args
    assert batched_ppo._run_cfg is settings._run_cfg
    assert batched_ppo.ppo_settings is settings.ppo_settings
    assert batched_ppo.Trainer is trainer.Trainer


def test_the_shaping_keeps_its_old_home_in_features():
    features = importlib.import_module("training.features")
    shaping = importlib.import_module("training.shaping")
    for name in ("make_training_vec_env", "mean_entropy", "search_potential"):
        assert getattr(features, name) is getattr(shaping, name), name


class _Env:
    def __init__(self):
        self.possible_agents = ["uav_0", "uav_1", "uav_2"]
        self.config = None


class _Probe(TrainedPolicy):
    """The shared reset/act of a trained policy, with moves that record what they were given."""

    def __init__(self):
        super().__init__({"env": "search", "mode": "shared", "env_kwargs": {}})
        self.calls = []

    def _moves(self, live, observations, infos):
        self.calls.append(list(live))
        return {a: 4 for a in live}


def test_a_trained_policy_acts_for_the_live_uavs_only_and_only_after_reset():
    policy = _Probe()
    policy.required_env_kwargs = {}
    with pytest.raises(RuntimeError, match=r"call reset\(env, seed\) before act\(\)"):
        policy.act({"uav_0": 0}, {})
    policy.reset(_Env(), seed=3)
    assert policy._agents == ["uav_0", "uav_1", "uav_2"]
    # the policy's own stream of the episode seed (baselines.interface.policy_rng)
    assert policy._rng.random() == np.random.default_rng([3, 0x0B5E]).random()
    assert policy.act({}, {}) == {}  # no live UAV: no moves asked for
    assert policy.calls == []
    assert policy.act({"uav_2": 0, "uav_0": 0}, {}) == {"uav_0": 4, "uav_2": 4}
    assert policy.calls == [["uav_0", "uav_2"]]  # in the env's agent order


def test_record_finished_keeps_the_asked_seeds_by_seed():
    results = {}
    infos = {
        "done_slots": np.array([2, 0]),
        "final_return": np.array([1.5, -2.0]),
        "final_length": np.array([7, 9]),
        "final_info": [{"g": 0.25}, {"g": 0.5}],
    }
    seeds = np.array([12, 11, 10])  # slot 0 plays seed 12, slot 2 seed 10
    record_finished(results, infos, seeds, seed=10, n_episodes=2)  # seeds 10 and 11 only
    assert results == {10: {"seed": 10, "return": 1.5, "length": 7, "g": 0.25}}
    record_finished(results, {"episode_seed": seeds}, seeds, seed=10, n_episodes=2)
    assert list(results) == [10]  # a step that ends no episode adds none
