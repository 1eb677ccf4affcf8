"""Issue 14's training paths (seconds each): MaskablePPO, behaviour cloning of DDI with the
fading imitation loss, the centralized critic; each trains, saves, reloads and evaluates
through ``baselines.evaluate``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("sb3_contrib")

from training.train import load_args, main

CONFIGS = Path(__file__).resolve().parents[2] / "training" / "configs"


def _tiny(out: Path, sets: list[str], config: str = "search_goal1.yaml", **extra):
    sets = [
        "env_kwargs.max_cycles=40",
        "algo_kwargs.n_steps=32",
        "algo_kwargs.batch_size=64",
        "algo_kwargs.n_epochs=1",
        *sets,
    ]
    values = dict(total_timesteps=1024, n_envs=4, out=str(out), eval_freq=512,
                  eval_episodes=3, checkpoint_freq=0, progress_bar=False, tensorboard=False,
                  time_limit_minutes=0)  # fmt: skip
    values.update(extra)
    return load_args(CONFIGS / config, sets, **values)


def _no_imitation() -> list[str]:
    return ["imitation.expert=null"]


def test_maskable_ppo_trains_reloads_and_never_picks_a_masked_move(tmp_path):
    from baselines.base import make_policy
    from baselines.evaluate import evaluate
    from uavsurv_envs import search_v0

    out = tmp_path / "mppo"
    main(_tiny(out, _no_imitation()))
    summary = evaluate(f"maskable_ppo:{out / 'model.zip'}", {}, runs=2, seed=0)
    assert summary["runs"] == 2
    for deterministic in (True, False):
        policy = make_policy(f"maskable_ppo:{out}", deterministic=deterministic)
        assert policy.masked
        env = search_v0.parallel_env(**policy.env_kwargs())
        obs, infos = env.reset(seed=3)
        policy.reset(env, seed=3)
        while env.agents:
            actions = policy.act(obs, infos)
            for agent, action in actions.items():
                assert infos[agent]["action_mask"][action] == 1
            obs, _, _, _, infos = env.step(actions)
    with pytest.raises(ValueError, match="trained with 'maskable_ppo'"):
        make_policy(f"ppo:{out}")


def test_behaviour_cloning_warm_start_and_fading_loss(tmp_path):
    from baselines.evaluate import evaluate
    from training.imitation import collect, imitation_settings, pretrain
    from training.policy import algo_class

    out = tmp_path / "bc"
    sets = ["imitation.episodes=4", "imitation.epochs=2", "imitation.loss_coef=1.0",
            "imitation.fade_timesteps=600", "imitation.batch_size=64"]  # fmt: skip
    args = _tiny(out, sets)
    main(args)
    stats = json.loads((out / "imitation.json").read_text())
    assert stats["expert"] == "DDI" and stats["episodes"] == 4 and stats["pairs"] > 0
    assert 0.0 <= stats["accuracy"] <= 1.0
    assert evaluate(f"maskable_ppo:{out}", {}, runs=1)["runs"] == 1
    # the demonstrations: DDI's moves are allowed by the masks; more epochs fit them better
    import dataclasses

    cfg = dataclasses.asdict(args)
    settings = imitation_settings({**args.imitation, "episodes": 3})
    demo = collect(cfg, settings)
    assert demo.x.shape[0] == demo.actions.shape[0] == demo.masks.shape[0]
    assert demo.masks[np.arange(len(demo.actions)), demo.actions].all()
    model = algo_class("maskable_ppo").load(out / "model.zip", device="cpu")
    before = pretrain(model, demo, {**settings, "epochs": 1, "value_coef": 0.0}, masked=True)
    after = pretrain(model, demo, {**settings, "epochs": 30, "value_coef": 0.0}, masked=True)
    assert after["loss"] < before["loss"]


def test_demonstration_value_targets_are_the_discounted_returns():
    """Without shaping, the target of an episode's first pair is its discounted env return."""
    import dataclasses

    from training.imitation import collect, imitation_settings

    args = load_args(CONFIGS / "search_goal1.yaml", ["shaping.entropy=0", "shaping.confirm=0"])
    cfg = dataclasses.asdict(args)
    demo = collect(cfg, imitation_settings({"expert": "DDI", "episodes": 1}))
    from baselines.evaluation.runner import run_episode

    row = run_episode("DDI", cfg["env_kwargs"] | {"grid_shape": (8, 8)}, seed=cfg["seed"])
    steps = int(row["search_time"])
    gamma = cfg["algo_kwargs"]["gamma"]
    # rewards: -0.01 per step and +1 / -1 at the declaration, the last step
    final = 1.0 if not row["error"] else -1.0
    expected = sum(-0.01 * gamma**t for t in range(steps)) + final * gamma ** (steps - 1)
    assert demo.returns[0] == pytest.approx(expected, abs=0.02)


def test_central_critic_sees_state_and_actors_only_their_observation(tmp_path):
    import torch

    from baselines.evaluate import evaluate
    from training.mappo import critic_inputs
    from training.policy import actor_logits, features_for, load_policy

    out = tmp_path / "central"
    args = _tiny(out, [*_no_imitation(), "critic=central"])
    main(args)
    policy = load_policy(out, "maskable_ppo")
    net = policy.model.policy
    actor_dim = features_for(policy.cfg).dim
    assert net.actor_dim == actor_dim
    # the rows of training: own features, then the global picture from state()
    import dataclasses

    from training.train import make_train_env
    from uavsurv_envs.vector import make_vector_env

    env = make_train_env(dataclasses.replace(args, n_envs=2))
    rows = env.reset()
    base = make_vector_env("search", 2, args.seed, **args.env_kwargs)
    base.reset()
    assert np.array_equal(rows[:, actor_dim:], critic_inputs(base, "search"))
    x = torch.as_tensor(rows)
    mixed = x.clone()
    mixed[:, actor_dim:] = torch.rand_like(mixed[:, actor_dim:])
    with torch.no_grad():
        v, v_mixed = net.predict_values(x), net.predict_values(mixed)
        own = x.clone()
        own[:, :actor_dim] = torch.rand_like(own[:, :actor_dim])
        v_own = net.predict_values(own)
    assert not torch.allclose(v, v_mixed)  # the critic reads the state part ...
    assert torch.allclose(v, v_own)  # ... and only it
    logits = actor_logits(net, rows)
    assert np.array_equal(logits, actor_logits(net, mixed.numpy()))  # the actor ignores it
    assert np.allclose(logits, actor_logits(net, rows[:, :actor_dim]))  # and runs without it
    assert evaluate(f"maskable_ppo:{out}", {}, runs=2)["runs"] == 2


@pytest.mark.parametrize(
    ("sets", "extra", "match"),
    [
        (["imitation.expert=NOPE"], {}, "unknown policy 'NOPE'"),
        (["imitation.epoch=3"], {}, r"unknown imitation keys \['epoch'\]"),
        (["imitation.episodes=0"], {}, "imitation.episodes must be an integer >= 1"),
        ([], {"mode": "coordinator"}, "shared only"),
        (["critic=global"], {}, "critic must be one of"),
        (
            ["imitation.expert=null", "critic=central", "shaping.entropy=0", "shaping.confirm=0"],
            {"mode": "coordinator"},
            "critic='central' needs --mode shared",
        ),
    ],
)
def test_bad_issue14_configuration_fails_before_training(tmp_path, sets, extra, match):
    out = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        main(_tiny(out, sets, **extra))
    assert not out.exists()


def test_seed_band_of_learning_curves(tmp_path):
    from training.plot import plot_mean, seed_band

    for k, values in enumerate(([3.0, 2.0, 1.0], [5.0, 4.0, 3.0, 2.0])):
        run = tmp_path / f"s{k}"
        run.mkdir()
        lines = ["timesteps,search_time"] + [f"{i * 10},{v}" for i, v in enumerate(values)]
        (run / "evaluations.csv").write_text("\n".join(lines) + "\n")
    runs = [str(tmp_path / "s0"), str(tmp_path / "s1")]
    steps, mean, low, high = seed_band(runs, "search_time")
    assert steps == [0.0, 10.0, 20.0]  # up to the shortest run's end
    assert mean == [4.0, 3.0, 2.0] and low == [3.0, 2.0, 1.0] and high == [5.0, 4.0, 3.0]
    pytest.importorskip("matplotlib")
    plot_mean(runs, "search_time", str(tmp_path / "curve.png"), "test", {"DDI": 2.5})
    assert (tmp_path / "curve.png").stat().st_size > 0


def test_seed_confidence_interval_is_student_t():
    from training.compare import t_ci95

    mean, half = t_ci95([1.0, 2.0, 3.0])
    assert mean == 2.0 and half == pytest.approx(4.303 * 1.0 / np.sqrt(3))
    assert np.isnan(t_ci95([5.0])[1])


def test_balanced_class_weights():
    from training.imitation import Demonstrations, imitation_settings

    demo = Demonstrations(np.zeros((4, 1), np.float32), np.array([4, 4, 4, 1]),
                          np.ones((4, 5), np.int8), np.zeros(4, np.float32), 1)  # fmt: skip
    weights = demo.class_weights(5)
    assert weights.tolist() == pytest.approx([0, 2.0, 0, 0, 4 / 6])
    assert weights[demo.actions].mean() == pytest.approx(1.0)
    with pytest.raises(ValueError, match="class_weights must be 'none' or 'balanced'"):
        imitation_settings({"class_weights": "inverse"})


def test_cloning_into_a_central_critic(tmp_path):
    """Demonstrations carry the critic's part too: the ParallelEnv's picture is the batched one."""
    from training.imitation import _picture
    from training.mappo import critic_inputs
    from uavsurv_envs import search_v0
    from uavsurv_envs.vector import make_vector_env

    out = tmp_path / "bc_central"
    sets = ["critic=central", "imitation.episodes=2", "imitation.epochs=1"]
    main(_tiny(out, sets))
    assert json.loads((out / "imitation.json").read_text())["pairs"] > 0
    kwargs = {"grid_shape": (8, 8), "n_uavs": 2, "start": "ground_station"}
    env = search_v0.parallel_env(**kwargs)
    _, infos = env.reset(seed=5)
    venv = make_vector_env("search", 1, 5, **kwargs)
    venv.reset()
    assert np.array_equal(np.repeat(_picture(env, "search", infos), 2, 0),
                          critic_inputs(venv, "search"))  # fmt: skip


def test_compare_runs_baselines_with_their_own_communication(tmp_path):
    """CCT goes through the ground station (its requirement) while the runs and DDI link the UAVs;
    the row says what differed; the other settings and the episodes are the runs'."""
    from training.compare import compare

    out = tmp_path / "g2"
    main(_tiny(out, _no_imitation(), config="search_goal2.yaml", total_timesteps=256))
    result = compare([str(out)], ["DDI", "CCT"], n_runs=2)
    rows = {r["run"]: r for r in result["rows"]}
    assert rows["DDI"]["own_env_kwargs"] == {}
    assert rows["CCT"]["own_env_kwargs"] == {"comm_topology": "ground_station"}
    assert {r["mode"] for r in result["rows"]} == {"greedy", "sampled", "baseline"}
