"""RLlib (new API stack): the wrapper gives the masking module what it reads (channels last,
``observations`` + float ``action_mask``), one PPO iteration trains on each env, and the
checkpoint evaluates through ``rllib:PATH`` on the evaluation's seeds."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("ray.rllib")

from baselines import make_policy
from baselines.evaluate import evaluate
from training import rllib
from uavsurv_envs import observation_v0, search_v0

SMALL = {
    "search": {"grid_shape": [5, 6], "n_uavs": 2, "max_cycles": 30},
    "observation": {"n_uavs": 2, "n_targets": 2, "max_cycles": 30},
}


def test_the_wrapper_moves_channels_last_and_renames_for_the_masking_module():
    inner = search_v0.parallel_env(grid_shape=(5, 6), n_uavs=2)
    env = rllib.RLlibObservations(search_v0.parallel_env(grid_shape=(5, 6), n_uavs=2), "search")
    obs, _ = env.reset(seed=4)
    raw, raw_infos = inner.reset(seed=4)
    space = env.observation_space("uav_0")
    assert set(space) == {"observations", "action_mask"}
    assert space["observations"].shape == (5, 6, 5)  # L x W x channels
    for agent in env.agents:
        assert space.contains(obs[agent])
        x = obs[agent]["observations"]
        for c in range(5):  # channel c of the env is the last axis's c
            np.testing.assert_array_equal(x[..., c], raw[agent][c])
        mask = obs[agent]["action_mask"]
        assert mask.dtype == np.float32
        np.testing.assert_array_equal(mask, raw_infos[agent]["action_mask"].astype(np.float32))
    obs, *_ = env.step({a: 0 for a in env.agents})
    assert all(space.contains(o) for o in obs.values())


def test_the_wrapper_reads_dict_observations_too():
    env = rllib.RLlibObservations(observation_v0.parallel_env(action_mask_in_obs=True),
                                  "observation")  # fmt: skip
    obs, _ = env.reset(seed=0)
    space = env.observation_space("uav_0")["observations"]
    assert obs["uav_0"]["observations"].shape == space.shape


@pytest.fixture(scope="module", params=["search", "observation"])
def trained(request, tmp_path_factory):
    env = request.param
    out = tmp_path_factory.mktemp(f"rllib_{env}")
    args = rllib.parse_args([
        "--env", env, "--env-kwargs", json.dumps(SMALL[env]), "--iterations", "1",
        "--out", str(out), "--overwrite", "--num-env-runners", "0", "--train-batch-size", "120",
        "--minibatch-size", "60", "--num-epochs", "1", "--no-progress",
    ])  # fmt: skip
    result = rllib.train(args)
    return env, out, result


def test_one_iteration_trains_and_writes_the_run(trained):
    env, out, result = trained
    assert result["iterations"] == 1 and result["timesteps"] >= 120
    assert (out / "checkpoint").is_dir() and (out / "progress.csv").exists()
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["env"] == env and cfg["versions"]["ray"].startswith("2.")


def test_the_checkpoint_evaluates_on_the_evaluations_seeds(trained):
    env, out, _ = trained
    policy = make_policy(f"rllib:{out}")
    assert policy.env_name == env
    if env == "search":  # the model sees the five maps as the CNN's input channels
        import torch

        convs = [m for m in policy.module.modules() if isinstance(m, torch.nn.Conv2d)]
        assert convs and convs[0].in_channels == 5
    # the masking module masks what it samples from (the training's exploration path)
    import torch
    from ray.rllib.core.columns import Columns

    module = search_v0 if env == "search" else observation_v0
    corner = {"start": "ground_station"} if env == "search" else {}  # (0, 0): moves masked
    kwargs = rllib._tuple_kwargs({**SMALL[env], **corner})
    wrapped = rllib.RLlibObservations(module.parallel_env(**kwargs), env)
    obs, _ = wrapped.reset(seed=1)
    batch = {Columns.OBS: {k: torch.as_tensor(np.stack([o[k] for o in obs.values()]))
                           for k in ("observations", "action_mask")}}  # fmt: skip
    mask = batch[Columns.OBS]["action_mask"].clone()
    assert (mask == 0).any()
    logits = policy.module.forward_exploration(batch)[Columns.ACTION_DIST_INPUTS]
    assert (logits[mask == 0] < -1e30).all() and (logits[mask == 1] > -1e30).all()
    summary = evaluate(f"rllib:{out}", {}, runs=3, seed=0, env=env, return_rows=True)
    again = evaluate(f"rllib:{out}", {}, runs=3, seed=0, env=env, return_rows=True)
    assert summary["rows"] == again["rows"]  # deterministic per seed
    assert summary["env_kwargs"]["n_uavs"] == 2
    with pytest.raises(ValueError, match="n_uavs"):
        evaluate(f"rllib:{out}", {"n_uavs": 3}, runs=1, env=env)


def test_a_non_empty_out_is_refused(tmp_path):
    (tmp_path / "x").write_text("")
    args = rllib.parse_args(["--out", str(tmp_path)])
    with pytest.raises(ValueError, match="not empty"):
        rllib.check_args(args)
    assert rllib.main(["--out", str(tmp_path)]) == 2


def test_the_evaluation_command_compares_it_on_the_same_seeds(trained, tmp_path):
    from baselines.evaluation import cli

    env, out, _ = trained
    argv = ["--env", env, "--algos", f"rllib:{out}", "random", "--runs", "2", "--out",
            str(tmp_path), "--no-progress", "--no-plot"]  # fmt: skip
    assert cli.main(argv) == 0  # the team size comes from the checkpoint's training
    data = json.loads((tmp_path / "evaluate.json").read_text())
    assert [s["n_uavs"] for s in data["summaries"]] == [2, 2]
    assert [s["label"] for s in data["summaries"]] == [f"rllib:{out}", "random"]
