"""The batched TorchRL env (uavsurv_envs.torchrl_env) and the MAPPO / IPPO trainer on it
(training.batched_ppo): specs, episode parity with the ParallelEnv, auto-reset, seeding, a
tiny training run, its run folder and loading it as a policy."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

torch = pytest.importorskip("torch")
pytest.importorskip("torchrl")
pytest.importorskip("yaml")

from torchrl.envs import EnvBase  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

from uavsurv_envs import observation_v0, search_v0  # noqa: E402
from uavsurv_envs.torchrl_env import GROUP, ObservationTorchRLEnv, SearchTorchRLEnv  # noqa: E402

ENVS = {
    # 5x4 (non-square) search: short episodes, some terminated (declarations), some truncated
    "search": (SearchTorchRLEnv, search_v0,
               {"grid_shape": (5, 4), "n_uavs": 2, "comm_range": 2.0, "max_cycles": 15}),
    "observation": (ObservationTorchRLEnv, observation_v0,
                    {"n_uavs": 2, "n_targets": 3, "depth": 3, "max_cycles": 12}),
}  # fmt: skip
CONFIGS = Path(__file__).resolve().parents[2] / "training" / "configs"


def _env(name: str, n_envs: int = 3, seed: int = 0):
    cls, _, kwargs = ENVS[name]
    return cls(n_envs=n_envs, seed=seed, **kwargs)


def _actions(td, rng: np.random.Generator, masked: bool) -> torch.Tensor:
    """Random actions ``(N, A)``: uniform over each UAV's available moves, or over all moves
    (forbidden ones leave the UAV in place)."""
    masks = td.get((GROUP, "action_mask")).numpy()
    if not masked:
        return torch.from_numpy(rng.integers(0, masks.shape[-1], masks.shape[:-1]))
    scores = np.where(masks, rng.random(masks.shape), -1.0)
    return torch.from_numpy(scores.argmax(-1))


@pytest.mark.parametrize("name", sorted(ENVS))
def test_specs_pass_check_env_specs(name):
    env = _env(name, n_envs=4)
    check_env_specs(env, seed=0)
    assert env.batch_size == torch.Size([4])
    assert env.full_action_spec[GROUP, "action"].shape == (4, 2)
    assert set(env.done_keys) == {"done", "terminated", "truncated", (GROUP, "done"),
                                  (GROUP, "terminated"), (GROUP, "truncated")}  # fmt: skip


def _record(env, steps: int, rng: np.random.Generator, masked: bool) -> list[dict]:
    td = env.reset()
    rows = []
    for _ in range(steps):
        action = _actions(td, rng, masked)
        td.set((GROUP, "action"), action)
        row = {"obs": td[GROUP, "observation"].numpy().copy(),
               "mask": td[GROUP, "action_mask"].numpy().copy(),
               "state": td["state"].numpy().copy(), "seed": td["episode_seed"].numpy().copy(),
               "action": action.numpy().copy()}  # fmt: skip
        stepped, td = env.step_and_maybe_reset(td)
        nxt = stepped["next"]
        row.update(next_obs=nxt[GROUP, "observation"].numpy().copy(),
                   reward=nxt[GROUP, "reward"].numpy()[..., 0].copy(),
                   terminated=nxt[GROUP, "terminated"].numpy()[..., 0].copy(),
                   truncated=nxt[GROUP, "truncated"].numpy()[..., 0].copy(),
                   done=nxt["done"].numpy()[:, 0].copy())  # fmt: skip
        assert not td["done"].any() and not td[GROUP, "done"].any()  # the next root: running
        rows.append(row)
    return rows


@pytest.mark.parametrize("masked", [True, False], ids=["masked", "any-move"])
@pytest.mark.parametrize("name", sorted(ENVS))
def test_episodes_equal_the_parallel_env(name, masked):
    """Every recorded step of every slot equals the ParallelEnv's episode of the same seed
    under the same actions: observations, masks, state, rewards, flags, final observations."""
    _, module, kwargs = ENVS[name]
    env = _env(name, n_envs=3, seed=5)
    rows = _record(env, 40, np.random.default_rng(1), masked)
    agents = [f"uav_{i}" for i in range(2)]
    pz = module.parallel_env(**kwargs)
    checked = {"episodes": 0, "terminated": 0, "truncated": 0}
    for k in range(3):
        t = 0
        while t < len(rows):
            seed = int(rows[t]["seed"][k])
            obs, infos = pz.reset(seed=seed)
            while True:
                row = rows[t]
                assert int(row["seed"][k]) == seed
                np.testing.assert_array_equal(row["obs"][k], np.stack([obs[a] for a in agents]))
                masks = np.stack([infos[a]["action_mask"] for a in agents]).astype(bool)
                np.testing.assert_array_equal(row["mask"][k], masks)
                np.testing.assert_array_equal(row["state"][k], pz.state())
                obs, rewards, terms, truncs, infos = pz.step(
                    {a: int(row["action"][k, i]) for i, a in enumerate(agents)}
                )
                np.testing.assert_array_equal(row["next_obs"][k],
                                              np.stack([obs[a] for a in agents]))  # fmt: skip
                np.testing.assert_allclose(row["reward"][k], [rewards[a] for a in agents],
                                           rtol=1e-6, atol=1e-7)  # fmt: skip
                assert row["terminated"][k].tolist() == [terms[a] for a in agents]
                assert row["truncated"][k].tolist() == [truncs[a] for a in agents]
                t += 1
                if row["done"][k]:
                    assert not pz.agents
                    checked["episodes"] += 1
                    checked["terminated"] += bool(row["terminated"][k, 0])
                    checked["truncated"] += bool(row["truncated"][k, 0])
                    break
                assert pz.agents
                if t == len(rows):
                    break
    assert checked["episodes"] >= 6
    if name == "observation":
        assert checked["truncated"] == checked["episodes"]  # the quad-tree env never terminates


@pytest.mark.parametrize("name", sorted(ENVS))
def test_masked_sampling_never_picks_a_forbidden_move(name):
    from torchrl.modules import MaskedCategorical

    env = _env(name, n_envs=16, seed=3)
    td = env.reset()
    torch.manual_seed(0)
    forbidden_seen = False
    for _ in range(150):
        mask = td[GROUP, "action_mask"]
        forbidden_seen |= bool((~mask).any())
        assert bool(mask.any(-1).all())  # some move is always available
        if name == "search":
            assert bool(mask[..., 0].all())  # stay is
        logits = torch.randn(*mask.shape)
        action = MaskedCategorical(logits=logits, mask=mask).sample()
        assert bool(mask.gather(-1, action.unsqueeze(-1)).all())
        td.set((GROUP, "action"), action)
        _, td = env.step_and_maybe_reset(td)
    assert forbidden_seen  # the masks did forbid moves (the grid's border, the quad-tree's root)


@pytest.mark.parametrize("name", sorted(ENVS))
def test_auto_reset_hands_over_the_next_episode(name):
    """A finished slot's next root is the first observation of its next seed (ParallelEnv's
    reset), and the fast step_and_maybe_reset equals EnvBase's masked merge entry by entry."""
    _, module, kwargs = ENVS[name]
    fast, plain = _env(name, n_envs=3, seed=11), _env(name, n_envs=3, seed=11)
    td_fast, td_plain = fast.reset(), plain.reset()
    rng = np.random.default_rng(2)
    pz = module.parallel_env(**kwargs)
    resets = 0
    for _ in range(30):
        action = _actions(td_fast, rng, True)
        td_fast.set((GROUP, "action"), action)
        td_plain.set((GROUP, "action"), action.clone())
        seeds = td_fast["episode_seed"].numpy().copy()
        stepped, td_fast = fast.step_and_maybe_reset(td_fast)
        _, td_plain = EnvBase._step_and_maybe_reset(plain, td_plain)
        assert set(td_fast.keys(True, True)) == set(td_plain.keys(True, True))
        for key in td_fast.keys(True, True):
            if key != (GROUP, "action"):  # (EnvBase pads the last action of reset rows with 0)
                assert torch.equal(td_fast[key], td_plain[key]), key
        for k in np.flatnonzero(stepped["next", "done"].numpy()[:, 0]):
            resets += 1
            new_seed = int(td_fast["episode_seed"][k])
            assert new_seed == seeds[k] + 3  # the slot's next seed: s + k + i * n_envs
            obs, _ = pz.reset(seed=new_seed)
            first = np.stack([obs[a] for a in pz.possible_agents])
            np.testing.assert_array_equal(td_fast[GROUP, "observation"][k].numpy(), first)
            np.testing.assert_array_equal(td_fast["state"][k].numpy(), pz.state())
    assert resets >= 3


def test_seeds_full_resets_and_partial_resets():
    env = _env("search", n_envs=2, seed=7)
    assert env.reset()["episode_seed"].tolist() == [7, 8]
    # a second full reset continues the sequence (no episode replayed) ...
    assert env.reset()["episode_seed"].tolist() == [9, 10]
    # ... set_seed restarts it from the new base
    env.set_seed(100)
    assert env.reset()["episode_seed"].tolist() == [100, 101]
    td = env.reset()
    td.set("_reset", torch.tensor([[True], [False]]))
    with pytest.raises(RuntimeError, match="running episodes of some slots"):
        env.reset(td)


def test_rollout_is_the_same_for_the_same_seed():
    a, b = _env("search", n_envs=4, seed=3), _env("search", n_envs=4, seed=3)
    torch.manual_seed(0)
    ra = a.rollout(25, break_when_any_done=False)
    torch.manual_seed(0)
    rb = b.rollout(25, break_when_any_done=False)
    for key in ra.keys(True, True):
        assert torch.equal(ra[key], rb[key]), key


# --------------------------------------------------------------------------- the trainer

TINY = {
    "env": "search",
    "mode": "shared",
    "n_envs": 32,
    "env_kwargs": {"grid_shape": [5, 4], "n_uavs": 2, "max_cycles": 40},
    "obs_features": "flat",
    "eval_episodes": 8,
    "progress_bar": False,
}
TINY_SETS = ["algo_kwargs.frames_per_batch=512", "algo_kwargs.minibatch_size=256",
             "algo_kwargs.num_epochs=2", "policy_kwargs.net_arch=[32, 32]"]  # fmt: skip


def _tiny_args(out: Path, algo: str, sets: list[str] = (), **extra):
    from training.train import load_args

    values = {**TINY, "total_timesteps": 4096, "eval_freq": 2048, "checkpoint_freq": 2048,
              **extra}  # fmt: skip
    return load_args(None, [*TINY_SETS, *sets], algo=algo, out=str(out), **values)


@pytest.mark.parametrize("algo", ["mappo", "ippo"])
def test_tiny_run_writes_the_run_folder_and_loads_as_a_policy(tmp_path, algo):
    from baselines.base import make_policy
    from baselines.evaluate import evaluate
    from training.train import main

    out = tmp_path / algo
    result = main(_tiny_args(out, algo, shaping={"entropy": 1.0, "confirm": 0.5}))
    for name in ("config.yaml", "versions.json", "model.pt", "best_model.pt", "evaluations.csv",
                 "progress.csv", "timing.json"):  # fmt: skip
        assert (out / name).exists(), name
    assert list((out / "checkpoints").glob("model_*_steps.pt"))
    assert list((out / "tb").rglob("events.out.tfevents.*"))
    pytest.importorskip("matplotlib")
    assert (out / "learning_curve.png").exists()
    timing = json.loads((out / "timing.json").read_text())
    assert timing == result["timing"] and timing["timesteps"] >= 4096
    assert timing["env_step_seconds"] <= timing["wall_seconds"] - timing["eval_seconds"]
    assert timing["run_wall_seconds"] >= timing["wall_seconds"]  # the whole run around it
    progress = (out / "progress.csv").read_text().splitlines()
    assert progress[0].startswith("iteration,timesteps,agent_steps_per_s")
    assert len(progress) == 1 + timing["iterations"]
    import yaml

    cfg = yaml.safe_load((out / "config.yaml").read_text())
    assert cfg["algo"] == algo and cfg["critic"] == ("central" if algo == "mappo" else "local")
    versions = json.loads((out / "versions.json").read_text())
    assert {"torch", "torchrl", "tensordict", "uavsurv"} <= set(versions)

    policy = make_policy(f"{algo}:{out}")
    assert set(policy.required_env_kwargs) == {"grid_shape", "n_uavs", "ground_station"}
    summary = evaluate(f"{algo}:{out}", {"n_uavs": 2}, runs=2, seed=0, env="search")
    assert summary["runs"] == 2
    with pytest.raises(ValueError, match="trained with"):
        make_policy(f"{'ippo' if algo == 'mappo' else 'mappo'}:{out}")
    from training.compare import compare

    compared = compare([str(out)], ["random"], 2, seed=0)  # the run's model.pt by default
    assert compared["model"] == "model.pt"
    assert {row["mode"] for row in compared["rows"] if row["run"] == str(out)} == {
        "greedy", "sampled"}  # fmt: skip


def test_the_batched_evaluation_plays_the_parallel_env_episodes(tmp_path):
    """The trainer's vector-env evaluation and the policy on the ParallelEnv agree (greedy)."""
    from baselines.evaluate import evaluate
    from training.batched_policy import evaluate_model, load_model, read_run
    from training.train import main

    out = tmp_path / "run"
    main(_tiny_args(out, "mappo", total_timesteps=1024, eval_freq=0, checkpoint_freq=0))
    model, cfg = read_run(out)
    _, actor, _ = load_model(model)
    rows = evaluate_model(actor, cfg, 4, seed=0, deterministic=True)
    pz = evaluate(f"mappo:{out}", {"n_uavs": 2}, runs=4, seed=0, env="search", return_rows=True)
    assert [r["seed"] for r in rows] == [0, 1, 2, 3]
    assert [r["search_time"] for r in rows] == [r["search_time"] for r in pz["rows"]]


def test_same_seed_same_run(tmp_path):
    from training.batched_policy import load_model
    from training.train import main

    runs = []
    for name in ("a", "b"):
        main(_tiny_args(tmp_path / name, "mappo", total_timesteps=2048, eval_freq=0,
                        checkpoint_freq=0, tensorboard=False))  # fmt: skip
        runs.append(load_model(tmp_path / name / "model.pt")[1])
    for p, q in zip(runs[0].parameters(), runs[1].parameters(), strict=True):
        assert torch.equal(p, q)  # the same code on the same machine, twice


def test_behaviour_cloning_warm_start(tmp_path):
    from training.train import main

    out = tmp_path / "bc"
    imitation = {"expert": "DDI", "episodes": 4, "epochs": 2, "batch_size": 64,
                 "loss_coef": 0.5, "fade_timesteps": 2048}  # fmt: skip
    main(_tiny_args(out, "mappo", total_timesteps=1024, eval_freq=0, checkpoint_freq=0,
                    imitation=imitation))  # fmt: skip
    stats = json.loads((out / "imitation.json").read_text())
    assert stats["expert"] == "DDI" and stats["pairs"] > 0 and 0 <= stats["accuracy"] <= 1
    progress = (out / "progress.csv").read_text().splitlines()
    header = progress[0].split(",")
    assert float(progress[1].split(",")[header.index("imitation_coef")]) > 0


@pytest.mark.parametrize(
    ("sets", "extra", "match"),
    [
        (["algo_kwargs.n_steps=8"], {}, "unknown algo_kwargs"),
        (["algo_kwargs.frames_per_batch=500"], {}, "multiple of n_envs"),
        (["algo_kwargs.minibatch_size=4096"], {}, "minibatch_size"),
        (["algo_kwargs.gamma=1.5"], {}, "gamma"),
        (["policy_kwargs.net_arch=[0]"], {}, "net_arch"),
        ([], {"critic": "central", "algo": "ippo"}, "ippo's critic"),
        ([], {"mode": "coordinator"}, "mode shared"),
        ([], {"obs_features": "marginal"}, "marginal"),
    ],
)
def test_invalid_settings_are_refused_before_training(tmp_path, sets, extra, match):
    from training.train import check_args

    algo = extra.pop("algo", "mappo")
    args = _tiny_args(tmp_path / "x", algo, sets, **extra)
    with pytest.raises(ValueError, match=match):
        check_args(args)
    assert not (tmp_path / "x").exists()


def test_search_fast_config_is_valid(tmp_path):
    from training.train import check_args, load_args

    for algo in ("mappo", "ippo"):
        args = load_args(CONFIGS / "search_fast.yaml", [], algo=algo, out=str(tmp_path / algo))
        check_args(args)
        assert args.env_kwargs["grid_shape"] == [8, 8] and args.env_kwargs["n_uavs"] == 2


def test_a_device_this_machine_lacks_is_refused_before_anything_is_written(tmp_path):
    """device: the learner's torch device; one torch cannot use is refused by check_args."""
    from training.batched_policy import resolve_device
    from training.train import check_args

    assert resolve_device("cpu") == torch.device("cpu")
    assert resolve_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    args = _tiny_args(tmp_path / "x", "mappo", [], device=f"cuda:{count}")
    with pytest.raises(ValueError, match=f"device 'cuda:{count}'.*{count} CUDA device"):
        check_args(args)
    assert not (tmp_path / "x").exists()


def test_the_buffer_estimate_is_the_batched_rollout(tmp_path):
    """The memory check counts frames_per_batch / n_envs steps (not PPO's n_steps 2,048): a
    large batch of short rollouts is accepted; one beyond the machine is refused naming
    frames_per_batch."""
    from training.schema import ConfigError
    from training.train import check_args, load_args

    big = load_args(CONFIGS / "search_fast.yaml", ["algo_kwargs.frames_per_batch=524288"],
                    n_envs=16384, out=str(tmp_path / "big"))  # fmt: skip
    check_args(big)  # 32 steps x 32,768 rows: about 1.4 GB
    huge = load_args(CONFIGS / "search_fast.yaml", ["algo_kwargs.frames_per_batch=1073741824"],
                     n_envs=65536, out=str(tmp_path / "huge"))  # fmt: skip
    with pytest.raises(ConfigError, match="frames_per_batch / n_envs = 16,384 steps"):
        check_args(huge)
    assert not (tmp_path / "big").exists() and not (tmp_path / "huge").exists()


@pytest.mark.slow
def test_a_short_run_beats_random(tmp_path):
    """Behaviour cloning of DDI, then ~15 s of MAPPO on the 5x4 grid: the sampled policy's
    mean search time on 200 held-out episodes is clearly below the random policy's."""
    from training.batched_policy import evaluate_summary, load_model
    from training.batched_ppo import _run_cfg
    from training.train import main

    out = tmp_path / "run"
    sets = ["algo_kwargs.frames_per_batch=4096", "algo_kwargs.minibatch_size=1024",
            "policy_kwargs.net_arch=[64, 64]", "env_kwargs.max_cycles=80",
            "env_kwargs.start=ground_station", "env_kwargs.merge=bu"]  # DDI's env  # fmt: skip
    imitation = {"expert": "DDI", "episodes": 300, "epochs": 10, "batch_size": 256,
                 "loss_coef": 0.5, "fade_timesteps": 200_000}  # fmt: skip
    args = _tiny_args(out, "mappo", sets, n_envs=128, total_timesteps=400_000, eval_freq=0,
                      checkpoint_freq=0, time_limit_minutes=0.2, imitation=imitation,
                      shaping={"entropy": 1.0, "confirm": 0.5})  # fmt: skip
    main(args)
    cfg = _run_cfg(args)
    _, actor, _ = load_model(out / "model.pt")
    trained = evaluate_summary(actor, cfg, 200, 10**9, deterministic=False)
    untrained = torch.nn.Linear(actor[0].in_features, 5)
    torch.nn.init.zeros_(untrained.weight)
    torch.nn.init.zeros_(untrained.bias)  # uniform over the available moves
    random = evaluate_summary(untrained, cfg, 200, 10**9, deterministic=False)
    assert trained["search_time"] < 0.8 * random["search_time"], (trained, random)


def test_the_training_benchmark_runs_and_ends_with_its_line(capsys):
    """benchmarks.bench_training for a fraction of a second each, few episodes: it trains both,
    prints the phases and the learner bound, and its last line has the documented form (no
    timing is asserted)."""
    import re

    from benchmarks import bench_training

    bench_training.main(["--seconds", "0.5", "--n-envs", "16", "--threads", "1",
                         "--bound-seconds", "0.2"])  # fmt: skip
    lines = capsys.readouterr().out.strip().splitlines()
    assert any(line.startswith("learner bound") for line in lines)
    assert any(line.startswith("batched:") for line in lines)
    assert re.fullmatch(r"agent-steps/s batched \d+ sb3 \d+ ratio \d+\.\d\d", lines[-1]), lines[-1]
