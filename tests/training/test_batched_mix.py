"""The batched trainer on a mix of env configurations (training.batched_mix) and its size-free,
order-free inputs: the UAVs' episode tokens (agent_id: token) and the set critic."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")
pytest.importorskip("yaml")

CONFIGS = Path(__file__).resolve().parents[2] / "training" / "configs"
BASE = {
    "env": "search",
    "mode": "shared",
    "algo": "mappo",
    "critic": "set",
    "n_envs": 8,
    "env_kwargs": {"grid_shape": [5, 4], "n_uavs": 2, "max_cycles": 30},
    "obs_features": "ego",
    "ego_window": 5,
    "agent_id": "token",
    "eval_episodes": 4,
    "progress_bar": False,
    "tensorboard": False,
}
MIX = [{"grid_shape": [5, 4], "n_uavs": 2, "n_envs": 8},
       {"grid_shape": [6, 6], "n_uavs": 3, "comm_range": 2.0, "n_envs": 8}]  # fmt: skip
SETS = ["algo_kwargs.frames_per_batch=128", "algo_kwargs.minibatch_size=64",
        "algo_kwargs.num_epochs=1", "policy_kwargs.net_arch=[16, 16]"]  # fmt: skip


def _args(out: Path, sets: list[str] = tuple(SETS), **extra):
    from training.train import load_args

    values = {**BASE, "total_timesteps": 1024, "eval_freq": 0, "checkpoint_freq": 0, **extra}
    return load_args(None, list(sets), out=str(out), **values)


# --------------------------------------------------------------------------- episode tokens


def test_episode_tokens_are_their_own_stream_and_the_same_everywhere():
    from training.tokens import TOKEN_STREAM, EpisodeTokens, episode_tokens

    t = episode_tokens(7, 4)
    assert t.dtype == np.float32 and t.shape == (4,) and ((0 <= t) & (t < 1)).all()
    want = np.random.default_rng([7, TOKEN_STREAM]).random(4).astype(np.float32)
    assert np.array_equal(t, want)
    # never the env's bits: the env's generator of episode 7 draws other numbers
    assert not np.allclose(t, np.random.default_rng(7).random(4).astype(np.float32))
    assert not np.array_equal(episode_tokens(8, 4), t)
    cache = EpisodeTokens(2, 4)
    rows = cache(np.array([7, 8]))
    assert np.array_equal(rows, np.concatenate([t, episode_tokens(8, 4)]))
    cache.tokens[1] = -1.0  # a slot whose seed did not change is not redrawn
    assert np.array_equal(cache(np.array([9, 8]))[4:], np.full(4, -1.0, np.float32))
    assert np.array_equal(cache.tokens[0], episode_tokens(9, 4))


def test_ranked_tokens_are_the_same_tokens_in_the_uavs_order():
    """agent_id: ranked_token: the episode's tokens sorted (UAV 0 the lowest), in every path
    that draws them (the cache of the trainer and of the batched evaluation, the features)."""
    from training.features import ObsFeatures, check_agent_id
    from training.tokens import EpisodeTokens, episode_tokens

    plain, ranked = episode_tokens(7, 5), episode_tokens(7, 5, ranked=True)
    assert np.array_equal(ranked, np.sort(plain)) and not np.array_equal(ranked, plain)
    assert np.array_equal(EpisodeTokens(1, 5, ranked=True)(np.array([7])), ranked)
    assert check_agent_id("ranked_token") == "ranked_token"
    feats = ObsFeatures("search", (5, 4, 4), 12, "ego", "ranked_token", ego_window=3)
    assert feats.token_id and feats.ranked_tokens and feats.dim == 5 * 9 + 2 + 1
    assert not ObsFeatures("search", (5, 4, 4), 2, "ego", "token", ego_window=3).ranked_tokens


def test_token_features_append_the_token_and_no_index():
    from training.features import ObsFeatures

    obs = np.zeros((3, 5, 4, 4), np.float32)
    obs[:, 1, 0, 0] = 1.0  # every UAV at (0, 0)
    feats = ObsFeatures("search", (5, 4, 4), 12, "ego", "token", ego_window=3)  # A > 9: fine
    x = feats(obs, np.array([0.25, 0.5, 0.75], np.float32))
    assert feats.dim == 5 * 9 + 2 + 1 == x.shape[1]
    assert list(x[:, -1]) == [0.25, 0.5, 0.75]
    # identical maps: rows differ only in the token
    assert np.array_equal(x[0, :-1], x[2, :-1])


# --------------------------------------------------------------------------- the set critic


def _set_critic(widths=(8, 8), actor_dim=5):
    from training.batched_policy import build_networks

    net = {"pi": [8], "vf": list(widths), "activation": "tanh", "critic": "set"}
    dims = {"n_agents": 3, "n_actions": 5, "actor_dim": actor_dim, "critic_dim": 0}
    torch.manual_seed(0)
    return build_networks("mappo", dims, net)[1]


def test_the_set_critic_takes_any_team_and_any_order():
    critic = _set_critic()
    x = torch.randn(4, 3, 5)
    v = critic(x)
    assert v.shape == (4, 3, 1)
    perm = torch.tensor([2, 0, 1])
    assert torch.allclose(critic(x[:, perm]), v[:, perm], atol=1e-6)  # relabelled, same values
    assert critic(torch.randn(2, 7, 5)).shape == (2, 7, 1)  # a team of 7 with the same weights
    # a teammate changes the others' values (the pooled term), not only its own
    y = x.clone()
    y[:, 2] += 1.0
    assert not torch.allclose(critic(y)[:, 0], v[:, 0])


def test_the_set_critic_is_rho_of_the_own_and_the_mean_embedding():
    """V_i = head([tanh(W x_i + b), mean_j tanh(W x_j + b)]), computed by hand."""
    critic = _set_critic(widths=(4,), actor_dim=2)
    x = torch.tensor([[[1.0, 0.0], [0.0, 2.0]]])
    w, b = critic.embed[0].weight, critic.embed[0].bias
    e = torch.tanh(x @ w.T + b)
    mean = e.mean(dim=1, keepdim=True).expand_as(e)
    head = critic.head[0]
    want = torch.cat([e, mean], dim=-1) @ head.weight.T + head.bias
    assert torch.allclose(critic(x), want, atol=1e-6)


# --------------------------------------------------------------------------- the mix trainer


def test_a_mix_of_one_component_trains_as_the_plain_trainer():
    """The mix's update (per-component minibatches, weighted sum) reduces to the plain one."""
    from training.batched_mix import MixTrainer
    from training.batched_settings import _run_cfg
    from training.batched_trainer import Trainer

    args = _args(Path("/nonexistent"), mix=[{"grid_shape": [5, 4], "n_uavs": 2, "n_envs": 8}])
    cfg = _run_cfg(args)
    plain_cfg = {**cfg, "mix": []}
    runs = []
    for trainer in (MixTrainer(cfg), Trainer(plain_cfg)):
        for _ in range(2):
            trainer.rollout()
            trainer.update(trainer.batch(), 0.0)
        runs.append([p.detach().clone() for p in trainer.actor.parameters()])
        trainer.close()
    for p, q in zip(*runs, strict=True):
        assert torch.allclose(p, q, atol=1e-6)


def test_a_mix_trains_every_component_through_one_network(tmp_path):
    from training.batched_mix import MixTrainer
    from training.batched_settings import _run_cfg

    cfg = _run_cfg(_args(tmp_path / "x", mix=MIX))
    trainer = MixTrainer(cfg)
    assert [p.a for p in trainer.parts] == [2, 3] and trainer.steps == 128 // 16
    assert all(p.actor is trainer.actor and p.optimizer is trainer.first.optimizer
               for p in trainer.parts)  # fmt: skip
    # minibatch frames split by episodes (32 + 32), losses weighted by UAV rows (2 : 3)
    assert trainer.sizes == [32, 32]
    assert trainer.weights == pytest.approx([0.4, 0.6])
    before = [p.detach().clone() for p in trainer.actor.parameters()]
    trainer.rollout()
    assert trainer.agent_steps == 8 * (8 * 2 + 8 * 3) == trainer.rows_per_rollout
    losses = trainer.update(trainer.batch(), 0.0)
    assert all(math.isfinite(v) for v in losses.values())
    assert any(
        not torch.equal(p, q) for p, q in zip(before, trainer.actor.parameters(), strict=True)
    )
    trainer.close()


def test_a_mix_run_writes_its_model_and_plays_a_held_out_grid_and_team(tmp_path):
    import yaml

    from baselines.base import make_policy
    from baselines.evaluate import evaluate
    from training.train import main

    out = tmp_path / "mix"
    imitation = {"expert": "DDI", "episodes": 4, "epochs": 1, "batch_size": 64,
                 "loss_coef": 0.5, "fade_timesteps": 2048, "value_coef": 0.0}  # fmt: skip
    result = main(_args(out, mix=MIX, imitation=imitation, eval_freq=512))
    assert (out / "model.pt").exists() and result["timing"]["timesteps"] >= 1024
    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["critic"] == "set" and cfg["agent_id"] == "token"
    # the evaluation's episodes are every component's (4 each)
    assert result["final_eval"]["episodes"] == 8
    policy = make_policy(f"mappo:{out}")
    assert policy.required_env_kwargs == {}  # size-free: no grid or team is required
    with pytest.warns(Warning, match="off its training env"):
        summary = evaluate(f"mappo:{out}", {"grid_shape": (7, 7), "n_uavs": 4, "max_cycles": 30},
                           runs=2, seed=0, env="search")  # fmt: skip
    assert summary["runs"] == 2
    # shipped (training.ship): the networks as they are, with a check.json on the held-out grid
    from training.ship import ship

    held_out = {"grid_shape": [7, 7], "n_uavs": 4, "max_cycles": 30}
    check = ship(out, tmp_path / "models" / "mix", runs=2, model="model.pt", env_kwargs=held_out)
    dest = tmp_path / "models" / "mix"
    assert sorted(p.name for p in dest.iterdir()) == [
        "check.json", "config.yaml", "model.pt", "versions.json"]  # fmt: skip
    assert (dest / "model.pt").read_bytes() == (out / "model.pt").read_bytes()
    assert check["env_kwargs"]["grid_shape"] == [7, 7] and check["source"] == "mix/model.pt"
    with pytest.warns(Warning, match="off its training env"):
        greedy = evaluate(f"mappo:{dest / 'model.pt'}", {**held_out, "grid_shape": (7, 7)},
                          runs=2, seed=0, env="search")  # fmt: skip
    assert check["expected"]["greedy"] == {k: greedy[k] for k in ("mean_time", "error_rate")}
    from training.ship import read_check  # strict JSON on disk, the env's arguments read back

    text = (dest / "check.json").read_text()
    assert "Infinity" not in text and "NaN" not in text
    assert read_check(dest)["env_kwargs"] == {
        k: tuple(v) if isinstance(v, list) else v for k, v in check["env_kwargs"].items()
    }
    # without --model the run's model.pt is found; a stale model.zip in dest is replaced
    (dest / "model.zip").write_bytes(b"old")
    assert ship(out, dest, runs=1, env_kwargs=held_out)["source"] == "mix/model.pt"
    assert not (dest / "model.zip").exists() and (dest / "model.pt").exists()


@pytest.mark.parametrize("agent_id", ["token", "ranked_token"])
def test_the_policy_plays_the_tokens_the_vector_env_evaluation_plays(tmp_path, agent_id):
    """Greedy, on the training env: the ParallelEnv policy and the vector-env evaluation give
    the same episodes (the same tokens from the episode seeds)."""
    from baselines.evaluate import evaluate
    from training.batched_policy import evaluate_model, load_model, read_run
    from training.train import main

    out = tmp_path / "run"
    main(_args(out, total_timesteps=256, agent_id=agent_id))
    model, cfg = read_run(out)
    assert cfg["agent_id"] == agent_id
    rows = evaluate_model(load_model(model)[1], cfg, 4, seed=0, deterministic=True)
    pz = evaluate(f"mappo:{out}", {}, runs=4, seed=0, env="search", return_rows=True)
    assert [r["search_time"] for r in rows] == [r["search_time"] for r in pz["rows"]]


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ({"mix": MIX, "critic": "local"}, "critic: set"),
        ({"algo": "ippo"}, "ippo's critic"),
        ({"mix": MIX, "agent_id": True}, "size-free"),
    ],
)
def test_mix_settings_are_refused_before_training(tmp_path, extra, match):
    from training.train import check_args

    args = _args(tmp_path / "x", **extra)
    with pytest.raises(ValueError, match=match):
        check_args(args)
    assert not (tmp_path / "x").exists()


def test_the_sb3_path_refuses_the_batched_trainers_inputs(tmp_path):
    from training.train import check_args

    for extra, match in (({"critic": "set"}, "critic='set'"), ({"critic": "local"}, "token")):
        args = _args(tmp_path / "x", sets=[], algo="maskable_ppo", **extra)
        with pytest.raises(ValueError, match=match):
            check_args(args)


@pytest.mark.parametrize(
    "name", ["search_general.yaml", "search_general_ranked.yaml", "search_general_cell_rank.yaml"]
)
def test_the_general_config_is_valid_and_holds_the_settings_out(tmp_path, name):
    from training.train import check_args, load_args

    args = load_args(CONFIGS / name, [], out=str(tmp_path / "g"))
    check_args(args)
    if name == "search_general_ranked.yaml":  # the general config with its three changes
        general = load_args(CONFIGS / "search_general.yaml", [], out=str(tmp_path / "g"))
        assert (args.agent_id, general.agent_id) == ("ranked_token", "token")
        assert args.algo_kwargs == {**general.algo_kwargs, "final_temperature": 0.25}
        assert args.imitation == {**general.imitation, "fade_timesteps": 4_000_000}
        assert args.mix == general.mix and args.env_kwargs == general.env_kwargs
    held_out = [((12, 12), 5, math.inf, 0.0), ((16, 16), 8, math.inf, 0.0),
                ((10, 10), 4, 3.0, 0.0), ((20, 20), 10, math.inf, 0.0),
                ((12, 12), 5, math.inf, 0.3)]  # fmt: skip
    base = args.env_kwargs
    seen = set()
    for entry in args.mix:
        kw = {**base, **entry}
        seen.add((tuple(kw["grid_shape"]), kw["n_uavs"], float(kw["comm_range"]),
                  float(kw.get("packet_loss", 0.0))))  # fmt: skip
    assert not seen & set(held_out)
    grids = {g[0] for g, *_ in seen}
    teams = {a for _, a, *_ in seen}
    assert min(grids) == 8 and max(grids) == 16 and min(teams) == 2 and max(teams) <= 8


# --------------------------------------------------------------------------- held-out report


def test_iqm_and_the_probability_of_improvement_by_hand():
    from training.heldout import improvement_probability, iqm, stratified_interval

    assert iqm(np.arange(1, 9)) == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    scores = np.array([[1.2, 0.9], [1.0, 1.1]])
    # setting 1: one above 1, one tie (1/2) -> 0.75; setting 2: one above, one below -> 0.5
    assert improvement_probability(scores) == pytest.approx(0.625)
    low, high = stratified_interval(scores, iqm, reps=500)
    assert low <= iqm(scores) <= high
    # columns resampled on their own: constant columns leave no spread
    assert stratified_interval(np.array([[2.0, 3.0]] * 3), iqm, reps=50) == (2.5, 2.5)


def test_the_claims_three_conditions():
    from training.heldout import holds

    base = {"mean_time": 40.0, "error_rate": 0.10, "truncated_rate": 0.0}
    ok = {"mean_time": 40.0, "error_rate": 0.13, "truncated_rate": 0.01}
    assert all(holds(ok, base).values())  # each on its bound
    bad = {"mean_time": 40.5, "error_rate": 0.131, "truncated_rate": 0.011}
    assert not any(holds(bad, base).values())


def test_the_held_out_report_of_a_run(tmp_path, monkeypatch):
    from training import heldout
    from training.train import main

    out = tmp_path / "run"
    main(_args(out, mix=MIX, total_timesteps=256))
    small = {"grid_shape": [7, 7], "n_uavs": 4, "max_cycles": 30, "start": "ground_station"}
    monkeypatch.setattr(heldout, "HELD_OUT", {"7x7, A = 4": small})
    monkeypatch.setattr(heldout, "REQUIRED", ("7x7, A = 4",))
    result = heldout.heldout([str(out)], "DDI", n_runs=3, seed=5)
    rows = result["settings"]["7x7, A = 4"]["rows"]
    assert {r["mode"] for r in rows} == {"greedy", "sampled", "baseline"}
    base = next(r for r in rows if r["mode"] == "baseline")
    greedy = next(r for r in rows if r["mode"] == "greedy")
    assert result["aggregate"]["greedy"]["scores"] == [[base["mean_time"] / greedy["mean_time"]]]
    assert result["holds"][str(out)]["greedy"] == all(greedy["holds"].values())
    assert "IQM" in heldout.markdown(result)
    assert "mean of" not in heldout.markdown(result)  # one seed: no mean over seeds
    two = dict(result, run_folders=[str(out), str(out)])
    two["settings"] = {"7x7, A = 4": dict(result["settings"]["7x7, A = 4"], over_seeds={
        "greedy": {"mean_time": [40.0, 2.5], "error_rate": [0.2, 0.05],
                   "truncated_rate": [0.0, 0.0]}})}  # fmt: skip
    assert (
        "| 7x7, A = 4 | mean of 2 seeds | greedy | 40.0 ± 2.5 | 20.0 ± 5.0 % | 0.0 ± 0.0 % | |"
        in (heldout.markdown(two))
    )


def test_compare_and_held_out_results_are_strict_json_written_atomically(tmp_path):
    """The one-seed intervals are NaN: written as strings (as the evaluation's results), so
    any JSON reader takes the file; other objects by str; no temporary file left."""
    import json

    from training.compare import write_result

    path = tmp_path / "figures" / "r.json"
    write_result(path, {"ci": [1.5, math.nan], "inf": math.inf, "run": Path("runs/a")})
    text = path.read_text()

    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")

    assert json.loads(text, parse_constant=refuse) == {
        "ci": [1.5, "nan"], "inf": "inf", "run": "runs/a"}  # fmt: skip
    assert [p.name for p in path.parent.iterdir()] == ["r.json"]


def test_the_global_pool_by_hand():
    from training.features import ObsFeatures, pooled_means

    maps = np.arange(25, dtype=np.float32).reshape(1, 1, 5, 5)  # value 5 r + c
    out = pooled_means(maps, 2)[0, 0]
    # bands [0, 2) and [2, 5) both ways: means of 5 r + c over each block
    assert out.tolist() == [[3.0, 5.5], [15.5, 18.0]]  # 5 mean(r) + mean(c)
    assert pooled_means(np.ones((1, 1, 2, 2), np.float32), 3)[0, 0].tolist() == [
        [0.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0]]  # fmt: skip  # empty bands give 0
    obs = np.zeros((1, 5, 6, 6), np.float32)
    obs[0, 0] = 0.5  # belief
    obs[0, 3, :3, :3] = 1.0  # staleness in the top-left quarter
    obs[0, 1, 5, 5] = 1.0  # the UAV at (5, 5)
    feats = ObsFeatures("search", (5, 6, 6), 2, "ego", False, ego_window=3, global_pool=2)
    x = feats(obs, np.zeros(1))
    assert feats.dim == 5 * 9 + 2 + 3 * 4 == x.shape[1]
    assert x[0, -12:].tolist() == [0.5] * 4 + [1.0, 0.0, 0.0, 0.0] + [0.0] * 4
    with pytest.raises(ValueError, match="global_pool"):
        ObsFeatures("search", (5, 6, 6), 2, "flat", False, global_pool=2)


def test_a_run_takes_the_global_pool(tmp_path):
    from training.batched_settings import _run_cfg
    from training.policy import features_for
    from training.train import check_args

    args = check_args(_args(tmp_path / "x", global_pool=3))
    assert features_for(_run_cfg(args)).dim == 5 * 25 + 2 + 1 + 3 * 9
    with pytest.raises(ValueError, match="global_pool"):
        check_args(_args(tmp_path / "y", global_pool=17))


def test_the_batched_evaluation_feeds_the_episodes_tokens(tmp_path):
    from training.batched_settings import _run_cfg
    from training.policy import play_batched
    from training.tokens import episode_tokens

    cfg = _run_cfg(_args(tmp_path / "x"))
    seen = []

    def act(venv, x, infos):
        seen.append((x[:, -1].copy(), infos["episode_seed"].copy()))
        return np.zeros((venv.n_envs, venv.n_uavs), dtype=np.int64)

    play_batched(cfg, 3, seed=40, max_slots=3, act=act)
    tokens, seeds = seen[0]
    assert seeds.tolist() == [40, 41, 42]
    want = np.concatenate([episode_tokens(s, 2) for s in seeds])
    assert np.array_equal(tokens, want)


def test_a_mix_share_of_one_frame_is_refused(tmp_path):
    from training.batched_mix import MixTrainer
    from training.batched_settings import _run_cfg

    mix = [{"grid_shape": [5, 4], "n_uavs": 2, "n_envs": 15},
           {"grid_shape": [6, 6], "n_uavs": 3, "n_envs": 1}]  # fmt: skip
    cfg = _run_cfg(_args(tmp_path / "x", ["algo_kwargs.frames_per_batch=128",
                                          "algo_kwargs.minibatch_size=16"], mix=mix))  # fmt: skip
    with pytest.raises(ValueError, match="at least 2"):
        MixTrainer(cfg)


def test_tokens_take_teams_over_nine_and_refuse_the_marginal_features(tmp_path):
    from training.features import ObsFeatures
    from training.train import check_args

    check_args(_args(tmp_path / "x", env_kwargs={"grid_shape": [6, 6], "n_uavs": 10}))
    with pytest.raises(ValueError, match="token"):
        ObsFeatures("observation", (30,), 2, "marginal", "token", config=object())


# --------------------------------------------------------------------------- the temperature


def test_the_temperature_anneals_from_one_and_keeps_the_greedy_move(tmp_path):
    """algo_kwargs.final_temperature: logits / tau with tau linear from 1 to the final value
    over the run's progress (clipped to [0, 1]); the saved model keeps its last tau; the greedy
    move (the argmax) is the same at every tau."""
    from training.batched_policy import load_model
    from training.batched_settings import _run_cfg
    from training.batched_trainer import Trainer

    args = _args(tmp_path / "t", sets=[*SETS, "algo_kwargs.final_temperature=0.5"])
    trainer = Trainer(_run_cfg(args))
    x = torch.randn(6, trainer.a, trainer.dims["actor_dim"])
    with torch.no_grad():
        base = trainer.actor(x)
        for progress, tau in ((0.0, 1.0), (0.5, 0.75), (1.0, 0.5), (3.0, 0.5), (-1.0, 1.0)):
            assert trainer.anneal(progress) == pytest.approx(tau)
            assert torch.allclose(trainer.actor(x), base / tau)
            assert torch.equal(trainer.actor(x).argmax(-1), base.argmax(-1))
    trainer.anneal(0.8)
    trainer.save(tmp_path / "m.pt")
    blob, actor, _ = load_model(tmp_path / "m.pt")
    assert blob["net"]["temperature"] is True
    assert float(actor[-1].tau) == pytest.approx(0.6)
    with torch.no_grad():
        assert torch.allclose(actor(x), base / 0.6, atol=1e-6)
    trainer.close()
    plain = Trainer(_run_cfg(_args(tmp_path / "p")))
    assert "temperature" not in plain.net and plain.anneal(0.5) == 1.0  # no layer by default
    plain.close()


@pytest.mark.parametrize("value", [0, 0.0, 1.5, True, "x"])
def test_a_temperature_outside_zero_one_is_refused(tmp_path, value):
    from training.train import check_args

    with pytest.raises(ValueError, match=r"final_temperature.*\(0, 1\].*got"):
        check_args(_args(tmp_path / "r", sets=[*SETS, f"algo_kwargs.final_temperature={value}"]))


@pytest.mark.parametrize(("key", "value"), [("final_temperature", 0), ("gamma", 1.5),
                                            ("num_epochs", 0), ("anneal_lr", "yes"),
                                            ("loss_critic_type", "l3")])  # fmt: skip
def test_the_trainer_s_settings_refuse_what_the_schema_refuses_with_its_words(key, value):
    """ppo_settings (the trainer called directly) checks each key by the schema's own rule."""
    from training.batched_settings import PPO_RULES, ppo_settings
    from training.config_rules import ConfigError

    with pytest.raises(ConfigError) as schema_error:
        PPO_RULES[key][0](f"algo_kwargs.{key}", value)
    with pytest.raises(ValueError) as direct:
        ppo_settings({key: value}, 1)
    assert str(direct.value) == str(schema_error.value) and str(direct.value).startswith(
        f"algo_kwargs.{key} must be "
    )


def test_a_run_records_its_temperature_per_iteration(tmp_path):
    import csv

    from training.train import main

    out = tmp_path / "run"
    main(_args(out, sets=[*SETS, "algo_kwargs.final_temperature=0.25"], total_timesteps=1024))
    rows = list(csv.DictReader((out / "progress.csv").open()))
    taus = [float(r["temperature"]) for r in rows]
    assert taus[0] == pytest.approx(1.0) and all(a >= b for a, b in itertools.pairwise(taus))
    assert 0.25 <= taus[-1] < 1.0
