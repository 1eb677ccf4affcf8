"""Tiny training runs (seconds): train, save, reload, evaluate; configuration errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("stable_baselines3")
pytest.importorskip("yaml")

from training.train import Args, check_args, load_args, main, parse_args

CONFIGS = Path(__file__).resolve().parents[2] / "training" / "configs"
# Small settings so that each run takes a few seconds.
TINY_ENV = {
    "search": {"max_cycles": 40},
    "observation": {"max_cycles": 40},
}


def _tiny(env: str, mode: str, algo: str, out: Path, **extra) -> Args:
    sets = [f"env_kwargs.max_cycles={TINY_ENV[env]['max_cycles']}"]
    if algo == "ppo":
        sets += ["algo_kwargs.n_steps=32", "algo_kwargs.batch_size=64", "algo_kwargs.n_epochs=1"]
    if algo == "dqn":
        sets += ["algo_kwargs.learning_starts=100", "algo_kwargs.buffer_size=5000"]
    return load_args(
        CONFIGS / f"{env}.yaml",
        sets,
        env=env,
        mode=mode,
        algo=algo,
        total_timesteps=2048,
        n_envs=4,
        out=str(out),
        eval_freq=1024,
        eval_episodes=3,
        checkpoint_freq=1024,
        progress_bar=False,
        **extra,
    )


@pytest.mark.parametrize("env", ["search", "observation"])
@pytest.mark.parametrize("mode", ["shared", "coordinator"])
def test_train_save_reload_evaluate(tmp_path, env, mode):
    from baselines.base import make_policy
    from baselines.evaluate import evaluate

    out = tmp_path / f"{env}_{mode}"
    result = main(_tiny(env, mode, "ppo", out))
    for name in ("model.zip", "best_model.zip", "config.yaml", "versions.json",
                 "evaluations.csv", "timing.json"):  # fmt: skip
        assert (out / name).exists(), name
    assert list((out / "checkpoints").glob("*.zip"))
    assert list((out / "tb").rglob("events.out.tfevents.*"))  # TensorBoard from the train extra
    timing = json.loads((out / "timing.json").read_text())
    assert timing == result["timing"]
    assert timing["timesteps"] >= 2048 and timing["num_envs"] > 0
    assert not timing["stopped_by_time_limit"]
    # the env's share is a part of the training time (a consistency check, not a speed test)
    assert timing["env_step_seconds"] <= timing["wall_seconds"] - timing["eval_seconds"]
    assert timing["run_wall_seconds"] >= timing["wall_seconds"]  # the whole run around it

    policy = make_policy(f"ppo:{out / 'model.zip'}")
    assert policy.env_name == env
    assert policy.env_kwargs()["max_cycles"] == 40  # the training values are the defaults
    shape = {"search": {"grid_shape", "n_uavs", "ground_station"},
             "observation": {"n_uavs", "n_targets"}}[env]  # fmt: skip
    if env == "search" and mode == "coordinator":
        shape.add("state_targets")
    assert set(policy.required_env_kwargs) == shape
    summary = evaluate(
        f"ppo:{out / 'model.zip'}", {"n_uavs": 2}, runs=2, seed=0, env=env, return_rows=True
    )
    assert summary["runs"] == 2
    # the batched evaluation plays the same episodes as the ParallelEnv (deterministic policy)
    from training.policy import evaluate_batched, read_run

    _, cfg = read_run(out)
    rows = evaluate_batched(policy.model, cfg, 2, 0)
    key = "search_time" if env == "search" else "g"
    batch_key = "search_time" if env == "search" else "g"
    assert [r[batch_key] for r in rows] == pytest.approx([r[key] for r in summary["rows"]])
    # listed with scripted policies, its team size and grid are the command line's defaults
    from baselines.evaluation import cli

    args = cli.build_parser().parse_args(["--env", env, "--algos", f"ppo:{out}", "random"])
    for setting in cli.build_settings(args):
        assert setting.env_kwargs["n_uavs"] == 2
        if env == "search":
            assert setting.env_kwargs["grid_shape"] == policy.required_env_kwargs["grid_shape"]
    # off the training env: other shapes fail, other settings run with a warning
    from baselines.base import EnvShiftWarning

    with pytest.raises(ValueError, match="n_uavs"):
        evaluate(f"ppo:{out}", {"n_uavs": 3}, runs=1, env=env)
    with pytest.warns(EnvShiftWarning, match=r"comm_range=2\.0 \(trained with inf\)"):
        shifted = evaluate(f"ppo:{out}", {"n_uavs": 2, "comm_range": 2.0}, runs=2, env=env)
    assert shifted["env_kwargs"]["comm_range"] == 2.0


@pytest.mark.parametrize(
    ("env", "algo"), [("search", "a2c"), ("search", "dqn"), ("observation", "a2c")]
)
def test_other_algorithms(tmp_path, env, algo):
    import torch

    out = tmp_path / f"{env}_{algo}"
    activation = "tanh" if algo == "dqn" else "relu"  # not the algorithm's default
    main(_tiny(env, "shared", algo, out, policy_kwargs={"activation_fn": activation}))
    from training.policy import load_policy

    policy = load_policy(out / "model.zip", algo=algo)
    assert policy.cfg["algo"] == algo
    # the config's name became the torch class SB3 needs
    expected = torch.nn.Tanh if algo == "dqn" else torch.nn.ReLU
    assert policy.model.policy.activation_fn is expected


def test_cli_parsing_and_precedence(tmp_path):
    args = parse_args([
        "--config", str(CONFIGS / "search.yaml"), "--mode", "coordinator", "--seed", "3",
        "--set", "env_kwargs.comm_range=inf", "--set", "algo_kwargs.gamma=0.995",
        "--set", "env_kwargs.grid_shape=[6, 7]", "--set", "n_envs=32",
    ])  # fmt: skip
    assert args.mode == "coordinator" and args.seed == 3
    assert args.env_kwargs["comm_range"] == np.inf
    assert args.env_kwargs["grid_shape"] == [6, 7]
    assert args.env_kwargs["n_uavs"] == 2  # from the file
    assert args.algo_kwargs["gamma"] == 0.995
    assert args.algo_kwargs["n_steps"] == 128  # algos.ppo section
    assert args.n_envs == 32  # --set wins over modes.coordinator (16)
    assert args.shaping["entropy"] == 0.0  # modes.coordinator section
    check_args(args)
    a2c = parse_args(["--config", str(CONFIGS / "search.yaml"), "--algo", "a2c"])
    assert "batch_size" not in a2c.algo_kwargs  # the a2c section, not ppo's
    check_args(a2c)


@pytest.mark.parametrize(
    ("kwargs", "sets", "match"),
    [
        ({"algo": "sac"}, [], r"algo must be one of \[.*\], got 'sac'"),
        ({"algo": "dqn", "mode": "coordinator"}, [], "DQN needs a Discrete"),
        ({}, ["env_kwargs.n_uav=3"], r"unknown env_kwargs \['n_uav'\]"),
        ({}, ["env_kwargs.p=0.3"], "detection probability"),
        ({}, ["algo_kwargs.n_step=8"], r"unknown algo_kwargs \['n_step'\]"),
        ({}, ["total_timestep=8"], "unknown configuration key 'total_timestep'"),
        ({}, ["foo.bar=1"], "dotted keys"),
        ({"env": "observation"}, ["obs_features=ego"], "search env only"),
        ({}, ["shaping.potential=1"], "unknown shaping keys"),
    ],
)
def test_bad_configuration_fails_before_training(tmp_path, kwargs, sets, match):
    out = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        args = load_args(None, sets, out=str(out), **kwargs)
        main(args)
    assert not out.exists(), "nothing may be written before the configuration is checked"


def test_bad_key_in_config_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("env: search\nlearning_rate: 0.1\n")
    with pytest.raises(ValueError, match="unknown configuration key 'learning_rate'"):
        load_args(bad)


def test_a_non_empty_out_is_refused_unless_overwrite(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "model.zip").write_text("an earlier run")
    args = _tiny("search", "shared", "ppo", out)
    with pytest.raises(ValueError, match=r"not empty.*--overwrite"):
        check_args(args)
    check_args(_tiny("search", "shared", "ppo", out, overwrite=True))
    assert parse_args(["--config", str(CONFIGS / "search.yaml"), "--overwrite"]).overwrite


def test_a_malformed_run_config_is_a_one_line_error(tmp_path, capsys):
    from baselines.base import make_policy
    from baselines.evaluate import main as evaluate_main

    (tmp_path / "model.zip").write_text("")
    (tmp_path / "config.yaml").write_text("env: search\nmode: [shared\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        make_policy(f"ppo:{tmp_path / 'model.zip'}")
    (tmp_path / "config.yaml").write_text("just a string\n")
    with pytest.raises(ValueError, match="not a training config"):
        make_policy(f"ppo:{tmp_path}")
    with pytest.raises(SystemExit) as info:
        evaluate_main(["--algos", f"ppo:{tmp_path}", "--out", str(tmp_path / "o"), "--runs", "1"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "not a training config" in err and "Traceback" not in err


def test_cli_exit_code_on_error(capsys):
    from training.train import cli

    assert cli(["--algo", "sac", "--out", "/nonexistent/never"]) == 2
    assert "argument --algo: 'sac' is not allowed" in capsys.readouterr().err
    assert cli(["--set", "algo=sac", "--out", "/nonexistent/never"]) == 2
    assert "algo must be one of" in capsys.readouterr().err


def test_ego_features_on_a_non_square_grid():
    from training.features import ObsFeatures

    feats = ObsFeatures("search", (5, 3, 4), 2, "ego", agent_id=True)
    assert feats.dim == 5 * 5 * 7 + 2 + 2
    raw = np.zeros((1, 5, 3, 4), dtype=np.float32)
    raw[0, 0] = np.arange(12).reshape(3, 4) / 12.0  # P
    raw[0, 1, 2, 1] = 1.0  # own cell (row 2, col 1)
    out = feats(raw, np.array([1]))
    window = out[0, : 5 * 5 * 7].reshape(5, 5, 7)
    # the own cell is the centre (2, 3) of the 5 x 7 window; grid cell (r, c) -> (r, c + 2)
    assert window[0, 2, 3] == pytest.approx(raw[0, 0, 2, 1])
    assert window[0, 0, 2] == pytest.approx(raw[0, 0, 0, 0])
    assert np.array_equal(window[4, :3, 2:6], np.ones((3, 4)))  # inside-the-grid channel
    assert window[4].sum() == 12
    assert out[0, -4:] == pytest.approx([1.0, 1 / 3, 0.0, 1.0])  # row/(L-1), col/(W-1), one-hot


def _ego_reference(feats, raw):
    """The ego window by a plain loop over UAVs and window cells (the reference of the
    vectorised ObsFeatures._ego)."""
    from training.features import POSITION

    m, (_, rows, cols) = raw.shape[0], feats.obs_shape
    wr, wc, hr, hc = feats._wr, feats._wc, feats._hr, feats._hc
    chans = feats._ego_channels
    out = np.zeros((m, len(chans), wr, wc), dtype=np.float32)
    own = np.zeros((m, 2), dtype=np.float32)
    for i in range(m):
        r, c = divmod(int(np.argmax(raw[i, POSITION])), cols)
        own[i] = r / max(rows - 1, 1), c / max(cols - 1, 1)
        for k, ch in enumerate(chans):
            for dr in range(wr):
                for dc in range(wc):
                    gr, gc = r + dr - hr, c + dc - hc
                    if 0 <= gr < rows and 0 <= gc < cols:
                        out[i, k, dr, dc] = 1.0 if ch == POSITION else raw[i, ch, gr, gc]
    return np.concatenate([out.reshape(m, -1), own], axis=1)


@settings(max_examples=30, deadline=None)
@given(rows=st.integers(1, 6), cols=st.integers(1, 6), extra=st.integers(0, 1),
       window=st.sampled_from([0, 1, 3, 5]), seed=st.integers(0, 1000))  # fmt: skip
def test_ego_features_equal_the_plain_loop(rows, cols, extra, window, seed):
    """Both ego windows, the compiled one (the default) and the numpy one (sliding-window
    view), are the plain loop's, value for value."""
    from training.features import POSITION, ObsFeatures

    shape = (5 + extra, rows, cols)
    feats = ObsFeatures("search", shape, 3, "ego", agent_id=False, ego_window=window)
    reference = ObsFeatures("search", shape, 3, "ego", False, ego_window=window,
                            ego_kernel="numpy")  # fmt: skip
    assert feats.ego_kernel == "numba"
    rng = np.random.default_rng(seed)
    raw = rng.random((7, *shape)).astype(np.float32)
    raw[:, POSITION] = 0.0
    cells = rng.integers(0, rows * cols, 7)
    raw[np.arange(7), POSITION, cells // cols, cells % cols] = 1.0
    out = feats(raw, np.zeros(7, dtype=np.int64))
    assert out.shape == (7, feats.dim) and out.dtype == np.float32
    assert np.array_equal(out, _ego_reference(feats, raw))
    assert np.array_equal(reference(raw, np.zeros(7, dtype=np.int64)), out)


def test_ego_kernel_is_checked():
    from training.features import ObsFeatures

    with pytest.raises(
        ValueError, match=r"ego_kernel must be one of \('numba', 'numpy'\), got 'c'"
    ):
        ObsFeatures("search", (5, 3, 3), 2, "ego", True, ego_kernel="c")


def test_shaping_is_potential_based():
    """Discounted shaping over an episode sums to -Phi(s_0) (here 0): any policy's return is
    unchanged, so shaping can only change how fast PPO learns, not what is optimal."""
    from training.policy import features_for
    from training.shaping import make_training_vec_env, search_potential
    from uavsurv_envs.vector import SearchVectorEnv, to_sb3

    kwargs = {"grid_shape": (3, 4), "n_uavs": 2, "max_cycles": 30}
    cfg = {"env": "search", "mode": "shared", "env_kwargs": kwargs, "obs_features": "flat",
           "agent_id": True}  # fmt: skip
    gamma = 0.9
    plain = to_sb3(SearchVectorEnv(2, 0, **kwargs))
    shaped = make_training_vec_env(
        to_sb3(SearchVectorEnv(2, 0, **kwargs)),
        features_for(cfg),
        {"entropy": 2.0, "confirm": 1.0},
        gamma,
    )
    plain.reset()
    shaped.reset()
    rng = np.random.default_rng(0)
    disc_diff, discount, ended = 0.0, 1.0, False
    for _ in range(30):
        actions = rng.integers(0, 5, size=4)
        _, r_plain, d_plain, _ = plain.step(actions)
        _, r_shaped, d_shaped, _ = shaped.step(actions)
        assert np.array_equal(d_plain, d_shaped)
        disc_diff += discount * (r_shaped[0] - r_plain[0])
        discount *= gamma
        if d_plain[0]:
            ended = True
            break
    assert ended
    assert disc_diff == pytest.approx(0.0, abs=1e-5)
    uniform = np.full((1, 2, 12), 0.5)
    assert search_potential(uniform, 2.0, 1.0, 0.99)[0] == pytest.approx(0.0)


def test_time_limit_stops_training_and_still_saves(tmp_path):
    out = tmp_path / "limited"
    args = _tiny("search", "shared", "ppo", out)
    args.total_timesteps = 10**7
    args.time_limit_minutes = 1e-6
    result = main(args)
    assert result["timing"]["stopped_by_time_limit"]
    assert result["timing"]["timesteps"] < 10**5
    assert (out / "model.zip").exists()


def test_env_shift_warning_compares_what_the_env_runs_with():
    """Arguments the user leaves out take the training values, so they never warn; only what
    differs from training does (the CLI used to warn start='random' for an env started at the
    ground station)."""
    import warnings

    from baselines.base import EnvShiftWarning
    from training.policy import TrainedPolicy

    env_kwargs = {"grid_shape": [8, 8], "n_uavs": 2, "start": "ground_station"}
    cfg = {"env": "search", "mode": "shared", "env_kwargs": env_kwargs}

    class Probe(TrainedPolicy):  # the env-argument logic without a model
        def reset(self, env, seed=None):
            pass

        def act(self, observations, infos):
            return {}

    policy = Probe(cfg)
    with warnings.catch_warnings():
        warnings.simplefilter("error", EnvShiftWarning)
        kwargs = policy.env_kwargs({"n_uavs": 2})
    assert kwargs["start"] == "ground_station" and kwargs["grid_shape"] == (8, 8)
    with pytest.warns(EnvShiftWarning, match=r"start='random' \(trained with 'ground_station'\)"):
        assert policy.env_kwargs({"start": "random"})["start"] == "random"


def test_learning_curves_of_two_trainers_against_wall_time(tmp_path, capsys):
    """training.plot --x wall_seconds --group: each group's seeds as one mean curve, interpolated
    on the first run's wall times up to the shortest run's end; bad groups are one error line."""
    from training.plot import main as plot_main
    from training.plot import seed_band

    curves = {"a0": [(0, 10.0), (5, 8.0), (10, 6.0)], "a1": [(0, 12.0), (10, 8.0)],
              "b0": [(0, 9.0), (2, 5.0), (4, 4.0)]}  # fmt: skip
    for name, rows in curves.items():
        (tmp_path / name).mkdir()
        lines = ["timesteps,search_time,wall_seconds"]
        lines += [f"{1000 * k},{v},{t}" for k, (t, v) in enumerate(rows)]
        (tmp_path / name / "evaluations.csv").write_text("\n".join(lines) + "\n")
    a = [str(tmp_path / "a0"), str(tmp_path / "a1")]
    x, mean, low, high = seed_band(a, "search_time", x="wall_seconds")
    assert x == [0.0, 5.0, 10.0] and mean == [11.0, 9.0, 7.0]
    assert low == [10.0, 8.0, 6.0] and high == [12.0, 10.0, 8.0]
    pytest.importorskip("matplotlib")
    out = tmp_path / "curve.png"
    code = plot_main(["--x", "wall_seconds", "--metric", "search_time", "--group",
                      f"A={','.join(a)}", "--group", f"B={tmp_path / 'b0'}", "--hline", "DDI=5",
                      "--out", str(out)])  # fmt: skip
    assert code == 0 and out.stat().st_size > 0
    with pytest.raises(SystemExit) as info:
        plot_main(["--group", "nolabel", "--out", str(out)])
    assert info.value.code == 2 and "LABEL=RUN" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        plot_main([a[0], "--group", f"A={a[1]}", "--out", str(out)])
    assert "not both" in capsys.readouterr().err
