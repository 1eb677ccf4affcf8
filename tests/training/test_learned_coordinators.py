"""The learned coordinators' training paths (seconds each): MaskablePPO, behaviour cloning of DDI
with the fading imitation loss, the centralized critic; each trains, saves, reloads and evaluates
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
    # exact: one net, the same shapes and actor inputs in one process (the same torch kernels
    # on the same bytes), not a value recorded elsewhere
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
def test_bad_learned_coordinator_configuration_fails_before_training(tmp_path, sets, extra, match):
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


def _observation_config(**kwargs):
    from uavsurv_envs.multiscale.config import ObservationConfig

    return ObservationConfig.create(**kwargs)


def test_marginal_features_hand_computed():
    """Depth 2 (root + 4 leaves, s = 1/2 and 1), A = 2, B = 2, α = 0.5; both UAVs at the root,
    T0 in the NW leaf, T1 in the SE leaf (computed by hand from the planner's rule)."""
    from training.features import MarginalFeatures, ObsFeatures
    from uavsurv_envs.multiscale.views import observation_size

    cfg = _observation_config(depth=2, n_uavs=2, n_targets=2, alpha=0.5, start="root")
    feats = MarginalFeatures(cfg)
    raw = np.zeros((2, observation_size(cfg)), dtype=np.float32)
    raw[:, 0:4] = [0.0, 0.5, 0.5, 0.5]  # own node: the root (depth feature 0), s = 1/2
    raw[:, 18:26] = [1.0, 0.1, 0.1, 0.0, 1.0, 0.9, 0.9, 0.0]  # T0 NW, T1 SE, both known now
    raw[:, 26:30] = [1.0, 0.0, 0.5, 0.5]  # the teammate, in range, at the root
    out = feats(raw, np.array([0, 1]))
    per_move = out[:, : 14 * 5].reshape(2, 14, 5)
    greedy = out[:, 14 * 5 :]
    # UAV 0 (nobody before it): NW / SE leaf 0.5 + 0.5 * 1 = 1 each, stay 2 * (0.5 + 0.25) = 1.5
    np.testing.assert_allclose(per_move[0, :5, 3], np.array([1.0, 0, 1.0, 0, 1.5]) / 2)
    np.testing.assert_allclose(per_move[0, :, 3], per_move[0, :, 4])  # score = score alone
    assert greedy[0].argmax() == 4 and greedy[0].sum() == 1
    # UAV 1 after UAV 0 stayed at the root: NW / SE add 0.5 * (1 - 0.5) = 0.25, stay adds 0
    np.testing.assert_allclose(per_move[1, :5, 3], np.array([0.25, 0, 0.25, 0, 0.0]) / 2)
    np.testing.assert_allclose(per_move[1, :5, 4], np.array([1.0, 0, 1.0, 0, 1.5]) / 2)
    assert greedy[1].argmax() == 0  # first maximum: NW before SE
    np.testing.assert_array_equal(per_move[:, :5, 0], 1)  # children and stay available
    np.testing.assert_array_equal(per_move[:, 5:, 0], 0)  # the root has no neighbours, parent
    np.testing.assert_allclose(per_move[0, :5, 1], [1, 1, 1, 1, 0.5])  # resolutions
    np.testing.assert_allclose(per_move[0, :5, 2], np.array([1, 0, 1, 0, 2]) / 2)  # targets in FOV
    # the teammate out of range: UAV 1 scores as if alone
    raw[1, 26] = 0.0
    alone = feats(raw, np.array([0, 1]))
    np.testing.assert_allclose(alone[1, : 14 * 5], out[0, : 14 * 5])
    # the wrapper: flat observation, these features, the index
    obs_feats = ObsFeatures("observation", raw.shape[1:], 2, "marginal", True, config=cfg)
    both = obs_feats(raw, np.array([0, 1]))
    assert both.shape == (2, obs_feats.dim) == (2, raw.shape[1] + feats.dim + 2)
    assert both.min() >= 0.0 and both.max() <= 1.0
    with pytest.raises(ValueError, match="observation env only"):
        ObsFeatures("search", (5, 3, 3), 2, "marginal", True, config=cfg)
    with pytest.raises(ValueError, match="needs the env's config"):
        ObsFeatures("observation", raw.shape[1:], 2, "marginal", True)


def test_marginal_features_reproduce_the_planner_move_for_move():
    """Every UAV's loop on its own observation gives the move quadtree-greedy-marginal gives it
    (full communication, every target known after the first step), over whole episodes."""
    from baselines.base import make_policy
    from training.features import MarginalFeatures
    from uavsurv_envs import observation_v0

    for kwargs, seed in [({"depth": 4, "n_uavs": 2, "n_targets": 6}, 0),
                         ({"depth": 3, "n_uavs": 3, "n_targets": 4, "alpha": 0.2}, 5)]:  # fmt: skip
        env = observation_v0.parallel_env(max_cycles=150, **kwargs)
        obs, infos = env.reset(seed=seed)
        planner = make_policy("quadtree-greedy-marginal")
        planner.reset(env, seed=seed + 1)
        feats = MarginalFeatures(env.config)
        agents = env.possible_agents
        steps = 0
        while env.agents:
            actions = planner.act(obs, infos)
            raw = np.stack([obs[a] for a in agents])
            ours = feats(raw, np.arange(len(agents)))[:, -14:].argmax(axis=1)
            if all(raw[:, 18::4][:, : env.config.n_targets].min(axis=1) > 0):  # all known
                assert ours.tolist() == [actions[a] for a in agents]
                steps += 1
            obs, _, _, _, infos = env.step(actions)
        assert steps > 100


def test_marginal_features_train_and_evaluate(tmp_path):
    from baselines.evaluate import evaluate

    out = tmp_path / "g3m"
    sets = ["env_kwargs.max_cycles=40", "algo_kwargs.n_steps=32", "algo_kwargs.batch_size=64",
            "algo_kwargs.n_epochs=1", "imitation.episodes=2", "imitation.epochs=2",
            "imitation.fade_timesteps=600"]  # fmt: skip
    values = dict(total_timesteps=1024, n_envs=4, out=str(out), eval_freq=512, eval_episodes=2,
                  checkpoint_freq=0, progress_bar=False, tensorboard=False,
                  time_limit_minutes=0)  # fmt: skip
    main(load_args(CONFIGS / "observation_goal3_marginal.yaml", sets, **values))
    stats = json.loads((out / "imitation.json").read_text())
    assert stats["expert"] == "quadtree-greedy-marginal" and stats["accuracy"] > 0.5
    kwargs = {"depth": 4, "n_uavs": 2, "n_targets": 6, "max_cycles": 40}
    summary = evaluate(f"maskable_ppo:{out}", kwargs, runs=2, seed=0, env="observation")
    assert summary["runs"] == 2 and 0.0 < summary["g"] <= 1.0


# -- goal 4: size-free inputs and training on a mix ----------------------------------------------


def test_fixed_ego_window_and_scalar_index():
    from training.features import ObsFeatures

    feats = ObsFeatures("search", (5, 3, 4), 3, "ego", agent_id="scalar", ego_window=3)
    assert feats.dim == 5 * 3 * 3 + 2 + 1
    raw = np.zeros((1, 5, 3, 4), dtype=np.float32)
    raw[0, 0] = np.arange(12).reshape(3, 4) / 12.0  # P
    raw[0, 1, 0, 3] = 1.0  # own cell: row 0, col 3 (the north-east corner)
    out = feats(raw, np.array([2]))
    window = out[0, :45].reshape(5, 3, 3)
    # centre = own cell; north and east of it lie outside the grid (all channels 0 there)
    assert window[0, 1, 1] == pytest.approx(raw[0, 0, 0, 3])
    assert window[0, 2, 0] == pytest.approx(raw[0, 0, 1, 2])  # south-west neighbour
    np.testing.assert_array_equal(window[4], [[0, 0, 0], [1, 1, 0], [1, 1, 0]])  # inside
    assert out[0, -3:] == pytest.approx([0.0, 1.0, 2 / 8])  # row/(L-1), col/(W-1), i / 8
    # a window of 2L - 1 (here wider: the larger side) is the default whole-grid window
    default = ObsFeatures("search", (5, 3, 3), 2, "ego", agent_id=True)
    fixed = ObsFeatures("search", (5, 3, 3), 2, "ego", agent_id=True, ego_window=5)
    raw3 = np.random.default_rng(0).random((4, 5, 3, 3)).astype(np.float32)
    raw3[:, 1] = 0.0
    raw3[np.arange(4), 1, [0, 1, 2, 2], [0, 2, 1, 2]] = 1.0
    np.testing.assert_array_equal(default(raw3, np.arange(4) % 2), fixed(raw3, np.arange(4) % 2))
    # one length on every grid and team
    dims = {ObsFeatures("search", (5, n, n), a, "ego", "scalar", ego_window=9).dim
            for n, a in [(3, 2), (5, 4), (8, 6)]}  # fmt: skip
    assert dims == {5 * 81 + 3}


def test_size_free_feature_errors_before_training(tmp_path):
    out = tmp_path / "never"
    sets = ["imitation.expert=null", "agent_id=scalar", "env_kwargs.n_uavs=10"]
    with pytest.raises(ValueError, match="agent_id='scalar' encodes at most 9 UAVs"):
        main(_tiny(out, sets))
    with pytest.raises(ValueError, match="ego_window is for obs_features='ego'"):
        main(_tiny(out, ["imitation.expert=null", "obs_features=flat", "ego_window=3"]))
    assert not out.exists()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"agent_id": "index"}, "agent_id must be one of"),
        ({"ego_window": 4}, "ego_window must be 0 or an odd integer"),
        ({"ego_window": -1}, "ego_window must be 0 or an odd integer"),
        ({"ego_window": 3, "kind": "flat"}, "ego_window is for obs_features='ego'"),
        ({"agent_id": "scalar", "n_uavs": 10}, "at most 9 UAVs"),
    ],
)
def test_size_free_feature_errors(kwargs, match):
    from training.features import ObsFeatures

    args = {"kind": "ego", "agent_id": True, "n_uavs": 2, **kwargs}
    with pytest.raises(ValueError, match=match):
        ObsFeatures("search", (5, 4, 4), args.pop("n_uavs"), args.pop("kind"), **args)


def test_concat_vec_env_is_its_parts_row_for_row():
    from training.mix import make_concat_vec_env
    from uavsurv_envs.vector import SearchVectorEnv, to_sb3

    def parts():
        return [
            to_sb3(SearchVectorEnv(2, 0, grid_shape=(4, 4), n_uavs=2, max_cycles=12)),
            to_sb3(SearchVectorEnv(3, 7, grid_shape=(4, 4), n_uavs=3, max_cycles=9)),
        ]

    apart, joint = parts(), make_concat_vec_env(parts())
    assert joint.num_envs == 4 + 9
    obs = joint.reset()
    np.testing.assert_array_equal(obs, np.concatenate([p.reset() for p in apart]))
    rng = np.random.default_rng(1)
    for _ in range(15):  # past both max_cycles: auto-resets inside
        masks = joint.action_masks()
        np.testing.assert_array_equal(masks, np.concatenate([p.action_masks() for p in apart]))
        np.testing.assert_array_equal(np.stack(joint.env_method("action_masks")), masks)
        acts = np.array([rng.choice(np.flatnonzero(m)) for m in masks])
        joint.step_async(acts)
        o, r, d, infos = joint.step_wait()
        outs = []
        for p, lo, hi in ((apart[0], 0, 4), (apart[1], 4, 13)):
            p.step_async(acts[lo:hi])
            outs.append(p.step_wait())
        np.testing.assert_array_equal(o, np.concatenate([x[0] for x in outs]))
        np.testing.assert_array_equal(r, np.concatenate([x[1] for x in outs]))
        np.testing.assert_array_equal(d, np.concatenate([x[2] for x in outs]))
        assert len(infos) == 13
    assert joint.get_attr("n_uavs", [0, 5]) == [2, 3]


def _mix_sets() -> list[str]:
    return ["env_kwargs.max_cycles=30", "algo_kwargs.n_steps=16", "algo_kwargs.batch_size=64",
            "algo_kwargs.n_epochs=1", "imitation.episodes=4", "imitation.epochs=1",
            "imitation.fade_timesteps=600", "ego_window=11",
            "mix=[{grid_shape: [5, 5], n_uavs: 2, n_envs: 2}, "
            "{grid_shape: [6, 6], n_uavs: 3, n_envs: 2}]"]  # fmt: skip


def test_mix_trains_and_runs_on_a_held_out_grid_and_team(tmp_path):
    from baselines.base import EnvShiftWarning, make_policy
    from baselines.evaluate import evaluate
    from training.imitation import collect, imitation_settings
    from training.policy import shape_keys

    out = tmp_path / "g4"
    args = _tiny(out, _mix_sets(), config="search_goal4.yaml", eval_episodes=2)
    result = main(args)
    assert result["timing"]["num_envs"] == 2 * 2 + 2 * 3
    assert result["final_eval"]["episodes"] == 4  # 2 per component
    import dataclasses

    cfg = dataclasses.asdict(args)
    demo = collect(cfg, imitation_settings({**args.imitation, "episodes": 2}))
    assert demo.episodes == 2 and demo.x.shape[1] == 5 * 11 * 11 + 3
    assert shape_keys(cfg) == ()
    held_out = {"grid_shape": (7, 7), "n_uavs": 4, "max_cycles": 20, "packet_loss": 0.3}
    with pytest.warns(EnvShiftWarning, match="grid_shape"):
        summary = evaluate(f"maskable_ppo:{out}", held_out, runs=2, seed=0)
    assert summary["runs"] == 2
    policy = make_policy(f"maskable_ppo:{out}")
    from uavsurv_envs import search_v0

    env = search_v0.parallel_env(grid_shape=(7, 7), n_uavs=4, max_cycles=5, flight_time=50)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="channels"):
        policy.reset(env, seed=0)


@pytest.mark.parametrize(
    ("sets", "extra", "match"),
    [
        (["ego_window=0"], {}, "mix needs size-free inputs"),
        (["agent_id=true"], {}, "mix needs size-free inputs"),
        (["critic=central"], {}, "mix needs critic='local'"),
        (["mix=[{grid_shape: [5, 5], n_envs: 0}]"], {}, r"mix\[0\].n_envs must be"),
        (["mix=[{grid: [5, 5], n_envs: 2}]"], {}, r"unknown env_kwargs \['grid'\] in mix\[0\]"),
        (["mix=[{grid_shape: [5, 5], n_uavs: 0, n_envs: 2}]"], {}, r"mix\[0\]: n_uavs"),
        (["mix=[3]"], {}, "mix must be a list of mappings"),
        (["mix=[{grid_shape: [5, 5], n_uavs: 10, n_envs: 2}]"], {}, r"mix\[0\]: agent_id='scalar'"),
    ],
)
def test_bad_mix_fails_before_training(tmp_path, sets, extra, match):
    out = tmp_path / "never"
    with pytest.raises(ValueError, match=match):
        main(_tiny(out, _mix_sets() + sets, config="search_goal4.yaml", **extra))
    assert not out.exists()


def test_compare_off_the_training_env(tmp_path, capsys):
    from training.compare import compare
    from training.compare import main as compare_main

    out = tmp_path / "g4"
    main(_tiny(out, _mix_sets(), config="search_goal4.yaml", total_timesteps=160))
    override = {"grid_shape": [7, 7], "n_uavs": 4, "max_cycles": 20}
    result = compare([str(out)], ["DDI"], n_runs=2, env_kwargs=override)
    assert result["env_kwargs"]["grid_shape"] == (7, 7) and result["env_kwargs"]["n_uavs"] == 4
    assert result["env_kwargs_override"] == override and len(result["training_mix"]) == 2
    assert compare_main([str(out), "--runs", "1", "--env-kwargs", "{grid"]) == 2
    assert "--env-kwargs is not JSON" in capsys.readouterr().out


def test_goal3_headroom_bound_hand_computed():
    """benchmarks/goal3_headroom.py: Eq. 6.4 at given nodes and its best placement (depth 2,
    α = 0.5, one target in the NW leaf, one in the SE leaf)."""
    from benchmarks.goal3_headroom import best_value, step_values
    from uavsurv_envs.multiscale.quadtree import QuadTree

    tree = QuadTree(2, (1.0, 1.0))
    xy = np.array([[0.1, 0.1], [0.9, 0.9]])
    root, nw, se = 0, tree.index(2, 0, 0), tree.index(2, 1, 1)
    assert step_values(tree, 0.5, xy, np.array([root])) == pytest.approx(0.5 + 0.5 * 0.5)
    assert step_values(tree, 0.5, xy, np.array([nw])) == pytest.approx(0.25 + 0.25)
    assert step_values(tree, 0.5, xy, np.array([nw, se])) == pytest.approx(1.0)
    assert best_value(tree, 0.5, xy, 1) == pytest.approx(0.75)  # the root
    assert best_value(tree, 0.5, xy, 2) == pytest.approx(1.0)  # both leaves
    assert best_value(tree, 1.0, xy, 1) == pytest.approx(1.0)  # alpha = 1: coverage only


def test_init_model_continues_from_saved_weights(tmp_path):
    import torch

    from training.policy import algo_class

    first = tmp_path / "first"
    main(_tiny(first, _no_imitation()))
    second = tmp_path / "second"
    args = _tiny(second, _no_imitation(), total_timesteps=64, init_model=str(first / "model.zip"))
    args.algo_kwargs["learning_rate"] = 0.0  # no update: the weights must be the first run's
    main(args)
    cls = algo_class("maskable_ppo")
    a = cls.load(first / "model.zip", device="cpu").policy.state_dict()
    b = cls.load(second / "model.zip", device="cpu").policy.state_dict()
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match=r"init_model .* is not a file"):
        main(_tiny(tmp_path / "never", _no_imitation(), init_model=str(tmp_path / "none.zip")))
    other = _tiny(tmp_path / "other", [*_no_imitation(), "env_kwargs.grid_shape=[5, 5]"],
                  init_model=str(first / "model.zip"))  # fmt: skip
    with pytest.raises(ValueError, match="has observation_space"):
        main(other)
