"""The belief channel as evidence (``belief: evidence``, training/features.py): the log-odds over
θ+'s, clipped to [-1, 1], by hand; the probability channel unchanged by default; refused where
it cannot work; a run records it and plays the same episodes on the ParallelEnv."""

from __future__ import annotations

import numpy as np
import pytest

from tests.training.test_batched_mix import _args
from tests.training.test_blind import _obs


def test_evidence_by_hand():
    """p = 0.9, q = 0.2, θ+ = 0.99 (log-odds log 99 = 4.595): the prior 0.5 is 0; one positive
    reading (log 4.5 = 1.504) is 0.327; three (4.512, one reading short of θ+) 0.982; θ+ itself
    1; beyond it, and P = 1, stay 1; one negative reading (log 0.125 = -2.079) is -0.452; P = 0
    is -1."""
    from training.features import evidence

    theta = np.log(99.0)
    lo = np.array([0.0, np.log(4.5), 3 * np.log(4.5), theta, 2 * theta, np.log(0.125)])
    prob = (1.0 / (1.0 + np.exp(-lo))).astype(np.float32)
    got = evidence(np.append(prob, [1.0, 0.0]), theta)
    want = [0.0, 0.32732, 0.98196, 1.0, 1.0, -0.45253, 1.0, -1.0]
    np.testing.assert_allclose(got, want, atol=2e-5)
    assert got.dtype == np.float32


@pytest.mark.parametrize("kind", ["ego", "flat"])
def test_only_the_belief_channel_changes(kind):
    """With ``belief: evidence`` the input differs from the default's in the belief channel
    only (the default: the env's P, as before), and the caller's array is untouched."""
    from training.features import ObsFeatures

    venv, obs = _obs()
    shape = venv.single_observation_space.shape
    kwargs = {"ego_window": 5} if kind == "ego" else {}
    plain = ObsFeatures("search", shape, 3, kind, "scalar", config=venv.config, **kwargs)
    mine = ObsFeatures("search", shape, 3, kind, "scalar", config=venv.config,
                       belief="evidence", **kwargs)  # fmt: skip
    index = np.tile(np.arange(3), venv.n_envs)
    before = obs.copy()
    x, y = plain(obs, index), mine(obs, index)
    assert np.array_equal(obs, before) and x.shape == y.shape
    other = obs.copy()
    other[:, 0] = 0.5  # the belief channel at the prior: evidence 0 everywhere
    assert not np.array_equal(mine(other, index), y)
    seen = obs.copy()
    theta = np.log(venv.config.theta_plus / (1 - venv.config.theta_plus))
    seen[:, 0] = np.clip(np.log(obs[:, 0] / (1 - obs[:, 0])) / theta, -1, 1)
    np.testing.assert_allclose(plain(seen, index), y, atol=1e-6)  # nothing else changed


def test_evidence_is_refused_where_it_cannot_work():
    from training.features import ObsFeatures, check_belief

    assert check_belief("evidence") == "evidence"
    with pytest.raises(ValueError, match=r"belief must be one of \['probability', 'evidence'\]"):
        check_belief("logodds")
    with pytest.raises(ValueError, match="belief='evidence' is for the search env's map"):
        ObsFeatures("observation", (12,), 2, "flat", True, belief="evidence")
    with pytest.raises(ValueError, match=r"belief='evidence' needs the env's config"):
        ObsFeatures("search", (5, 4, 4), 2, "flat", True, belief="evidence")


def test_an_evidence_run_plays_the_same_episodes_on_the_parallel_env(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("torchrl")
    from tests.training.test_cell_rank import held_out_episodes
    from training.batched_policy import read_run
    from training.policy import features_for
    from training.train import main

    out = tmp_path / "run"
    main(_args(out, total_timesteps=256, belief="evidence"))
    cfg = read_run(out)[1]
    assert cfg["belief"] == "evidence" and features_for(cfg).belief == "evidence"
    rows, pz = held_out_episodes(out)
    assert [r["search_time"] for r in rows] == [r["search_time"] for r in pz]
