"""The project's action-masking PPO RLModule (``training.rllib_masking``): its action
distribution never gives a masked action any probability, its value function ignores the mask,
a fresh training and loading logs no deprecation, and run folders written with RLlib's example
masking module load into it with the same outputs. Needs RLlib (the ``rllib`` extra)."""

from __future__ import annotations

import json
import logging
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ray.rllib")

import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

from training import rllib
from training.rllib_masking import (
    RLMODULE_CONFIG_DEPRECATION,
    MaskedPPOTorchRLModule,
    load_module,
    quiet_rlmodule_config_deprecation,
)

ROOT = Path(__file__).resolve().parents[2]
N_ACTIONS = 9
EXAMPLE_MODULE = "ray.rllib.examples.rl_modules.classes.action_masking_rlm"
# (observation shape, model): the search env's maps channels last on a non-square grid (a CNN),
# the observation env's flat vector (an MLP)
MODELS = {
    "cnn": ((5, 6, 5), rllib.SEARCH_MODEL),
    "mlp": ((30,), rllib.OBSERVATION_MODEL),
}


def _module(kind: str) -> MaskedPPOTorchRLModule:
    shape, model = MODELS[kind]
    space = gym.spaces.Dict({
        "observations": gym.spaces.Box(0.0, 1.0, shape, np.float32),
        "action_mask": gym.spaces.Box(0.0, 1.0, (N_ACTIONS,), np.float32),
    })  # fmt: skip
    torch.manual_seed(0)
    return MaskedPPOTorchRLModule(observation_space=space,
                                  action_space=gym.spaces.Discrete(N_ACTIONS),
                                  model_config=DefaultModelConfig(**model))  # fmt: skip


def _batch(kind: str) -> dict:
    """Six observations with hand-made masks: one action, two, all, and random ones."""
    generator = torch.Generator().manual_seed(1)
    x = torch.rand((6, *MODELS[kind][0]), generator=generator)  # (batch, *obs shape)
    mask = (torch.rand((6, N_ACTIONS), generator=generator) > 0.5).float()  # (batch, n_actions)
    mask[0] = 0.0
    mask[0, 4] = 1.0  # only action 4
    mask[1] = 0.0
    mask[1, [0, 8]] = 1.0  # the first and the last
    mask[2] = 1.0  # everything allowed
    mask[3:, 2] = 1.0  # at least one allowed in every row
    return {Columns.OBS: {"observations": x, "action_mask": mask}}


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_no_forward_pass_gives_a_masked_action_probability(kind):
    module = _module(kind)
    batch = _batch(kind)
    mask = batch[Columns.OBS]["action_mask"]
    allowed = mask > 0
    unmasked = {Columns.OBS: {**batch[Columns.OBS], "action_mask": torch.ones_like(mask)}}
    plain = module.forward_inference(unmasked)[Columns.ACTION_DIST_INPUTS]
    for forward, dist_cls in (
        (module.forward_inference, module.get_inference_action_dist_cls()),
        (module.forward_exploration, module.get_exploration_action_dist_cls()),
        (module.forward_train, module.get_train_action_dist_cls()),
    ):
        logits = forward(batch)[Columns.ACTION_DIST_INPUTS]
        assert logits.shape == (6, N_ACTIONS)
        assert (logits[~allowed] == torch.finfo(logits.dtype).min).all()
        torch.testing.assert_close(logits[allowed], plain[allowed])  # allowed ones untouched
        dist = dist_cls.from_logits(logits)
        every = torch.arange(N_ACTIONS)[:, None].expand(N_ACTIONS, 6)  # (action, batch)
        probs = torch.stack([dist.logp(a).exp() for a in every], dim=1)  # (batch, action)
        assert (probs[~allowed] == 0).all()
        torch.testing.assert_close(probs.sum(-1), torch.ones(6))
        assert torch.equal(probs[0], torch.eye(N_ACTIONS)[4])  # one allowed action: certain
        torch.manual_seed(2)
        samples = torch.stack([dist.sample() for _ in range(500)])  # (500, batch)
        assert allowed.gather(1, samples.T).all()
        assert torch.isfinite(dist.logp(samples[0])).all()
        assert torch.isfinite(dist.entropy()).all()
        greedy = logits.argmax(-1)
        assert allowed.gather(1, greedy[:, None]).all()


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_the_loss_of_a_masked_batch_has_finite_gradients(kind):
    module = _module(kind)
    batch = _batch(kind)
    out = module.forward_train(batch)
    dist = module.get_train_action_dist_cls().from_logits(out[Columns.ACTION_DIST_INPUTS])
    actions = out[Columns.ACTION_DIST_INPUTS].argmax(-1)
    values = module.compute_values(batch, embeddings=out[Columns.EMBEDDINGS])
    loss = -(dist.logp(actions).mean() + 0.01 * dist.entropy().mean()) + values.pow(2).mean()
    loss.backward()
    grads = [p.grad for p in module.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)


@pytest.mark.parametrize("kind", sorted(MODELS))
def test_the_value_function_reads_the_observation_without_the_mask(kind):
    module = _module(kind)
    batch = _batch(kind)
    obs = batch[Columns.OBS]
    other = {Columns.OBS: {**obs, "action_mask": 1.0 - obs["action_mask"]}}
    values = module.compute_values(batch)
    assert values.shape == (6,)
    assert torch.equal(values, module.compute_values(other))
    # the values of forward_train's embeddings (PPO's loss) are the same
    embeddings = module.forward_train(batch)[Columns.EMBEDDINGS]
    torch.testing.assert_close(module.compute_values(batch, embeddings=embeddings), values)


def test_the_input_batch_is_left_as_it_was():
    module = _module("mlp")
    batch = _batch("mlp")
    obs, x, mask = batch[Columns.OBS], *batch[Columns.OBS].values()
    module.compute_values(batch)  # GAE's call, before forward_train on the same batch
    module.forward_train(batch)
    module.forward_exploration(batch)
    assert list(batch) == [Columns.OBS] and batch[Columns.OBS] is obs
    assert list(obs) == ["observations", "action_mask"]
    assert obs["observations"] is x and obs["action_mask"] is mask


def test_a_space_or_batch_without_the_mask_is_refused():
    box = gym.spaces.Box(0.0, 1.0, (30,), np.float32)
    with pytest.raises(ValueError, match="'observations' and 'action_mask'"):
        MaskedPPOTorchRLModule(observation_space=box, action_space=gym.spaces.Discrete(3),
                               model_config=DefaultModelConfig())  # fmt: skip
    module = _module("mlp")
    with pytest.raises(ValueError, match="got Tensor"):
        module.forward_inference({Columns.OBS: torch.rand(2, 30)})
    with pytest.raises(ValueError, match=r"with keys \['observations'\]"):
        module.forward_inference({Columns.OBS: {"observations": torch.rand(2, 30)}})


def test_only_rllibs_rlmodule_config_deprecation_is_quieted():
    logger = logging.getLogger("ray._common.deprecation")
    other = "DeprecationWarning: `something_else` has been deprecated."
    records: list[str] = []
    handler = logging.Handler()
    handler.emit = lambda record: records.append(record.getMessage())  # type: ignore[method-assign]
    logger.addHandler(handler)
    try:
        with quiet_rlmodule_config_deprecation():
            logger.warning("DeprecationWarning: " + RLMODULE_CONFIG_DEPRECATION + ". Use ...")
            logger.warning(other)
        logger.warning("DeprecationWarning: " + RLMODULE_CONFIG_DEPRECATION)
    finally:
        logger.removeHandler(handler)
    assert records == [other, "DeprecationWarning: " + RLMODULE_CONFIG_DEPRECATION]
    assert not logger.filters


# -- fresh processes: deprecation logs are once per process, the example's import too ------------

TRAIN_AND_LOAD = r"""
import json, logging, sys, warnings
from pathlib import Path

records = []
handler = logging.Handler(logging.DEBUG)
handler.emit = lambda record: records.append([record.name, record.getMessage()])
logging.getLogger("ray").addHandler(handler)
with warnings.catch_warnings(record=True) as caught:
    warnings.simplefilter("always")
    from training import rllib

    out = Path(sys.argv[1])
    args = rllib.parse_args([
        "--env", "observation", "--env-kwargs", json.dumps({"n_uavs": 2, "n_targets": 2,
        "max_cycles": 30}), "--iterations", "1", "--out", str(out), "--overwrite",
        "--num-env-runners", "0", "--train-batch-size", "120", "--minibatch-size", "60",
        "--num-epochs", "1", "--no-progress",
    ])
    rllib.train(args)
    policy = rllib.load_policy(out)
print(json.dumps({
    "module": type(policy.module).__name__,
    "logged": [r for r in records if "deprecat" in (r[0] + r[1]).lower()],
    "warned": [[w.filename, str(w.message)] for w in caught
               if issubclass(w.category, DeprecationWarning)],
    "imported": sorted(m for m in sys.modules if m.startswith("ray.rllib.examples")
                       or m.endswith("ppo_torch_rl_module") and ".default_" not in m),
}))
"""


def _python(code: str, *args: str) -> dict:
    """Run ``code`` in a new interpreter at the repository's root; its last line of JSON."""
    proc = subprocess.run([sys.executable, "-c", code, *args], cwd=ROOT, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_training_and_loading_log_no_deprecation(tmp_path):
    """One tiny iteration on a local Ray (loopback only, shut down by ``train``) and a load."""
    result = _python(TRAIN_AND_LOAD, str(tmp_path / "run"))
    assert result["module"] == "MaskedPPOTorchRLModule"
    assert result["logged"] == []
    ours = [w for w in result["warned"] if "ray" in Path(w[0]).parts or "training" in w[0]]
    assert ours == []
    assert result["imported"] == []


WRITE_LEGACY = r"""
import json, sys
from pathlib import Path

import numpy as np
import torch
from ray.rllib.core.columns import Columns
from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
from ray.rllib.examples.rl_modules.classes.action_masking_rlm import ActionMaskingTorchRLModule

from training import rllib
from uavsurv_envs import observation_v0, search_v0

root = Path(sys.argv[1])
kwargs = {"search": {"grid_shape": [5, 6], "n_uavs": 2},
          "observation": {"n_uavs": 2, "n_targets": 2}}
for env, module in (("search", search_v0), ("observation", observation_v0)):
    wrapped = rllib.RLlibObservations(module.parallel_env(**rllib._tuple_kwargs(kwargs[env])),
                                      env)
    space = wrapped.observation_space("uav_0")
    model = rllib.SEARCH_MODEL if env == "search" else rllib.OBSERVATION_MODEL
    torch.manual_seed(3)
    old = ActionMaskingTorchRLModule(observation_space=space,
                                     action_space=wrapped.action_space("uav_0"),
                                     model_config=DefaultModelConfig(**model))
    folder = root / env
    parts = ("checkpoint", "learner_group", "learner", "rl_module", rllib.POLICY_ID)
    old.save_to_path(str(folder.joinpath(*parts).resolve()))
    (folder / "config.json").write_text(json.dumps({"env": env, "mode": "shared",
        "algo": "rllib-ppo", "env_kwargs": kwargs[env], "model": model}))
    obs, _ = wrapped.reset(seed=1)
    x = np.stack([o["observations"] for o in obs.values()])
    mask = np.stack([o["action_mask"] for o in obs.values()])
    mask[:, 1] = 0.0  # a masked action in every row
    batch = lambda: {Columns.OBS: {"observations": torch.as_tensor(x),
                                   "action_mask": torch.as_tensor(mask)}}
    with torch.no_grad():
        logits = old.forward_inference(batch())[Columns.ACTION_DIST_INPUTS].numpy()
        values = old.compute_values(batch()).numpy()
    np.savez(folder / "outputs.npz", x=x, mask=mask, logits=logits, values=values)
print(json.dumps({"module": type(old).__module__}))
"""


@pytest.mark.parametrize("env", ["search", "observation"])
def test_a_run_of_rllibs_example_module_loads_with_the_same_outputs(env, legacy_runs):
    folder = legacy_runs / env
    policy = rllib.load_policy(folder)
    assert type(policy.module) is MaskedPPOTorchRLModule
    assert EXAMPLE_MODULE not in sys.modules  # read without importing the example
    saved = np.load(folder / "outputs.npz")
    batch = {Columns.OBS: {"observations": torch.as_tensor(saved["x"]),
                           "action_mask": torch.as_tensor(saved["mask"])}}  # fmt: skip
    with torch.no_grad():
        logits = policy.module.forward_inference(batch)[Columns.ACTION_DIST_INPUTS].numpy()
        values = policy.module.compute_values(batch).numpy()
    allowed = saved["mask"] > 0
    assert (~allowed).any()
    np.testing.assert_allclose(logits[allowed], saved["logits"][allowed], rtol=1e-6, atol=1e-6)
    assert (logits[~allowed] < -1e38).all() and (saved["logits"][~allowed] < -1e38).all()
    np.testing.assert_allclose(values, saved["values"], rtol=1e-6, atol=1e-6)
    # and it acts as a baseline-style policy, never a masked action
    from uavsurv_envs import observation_v0, search_v0

    module = search_v0 if env == "search" else observation_v0
    kwargs = policy.env_kwargs({})
    raw = module.parallel_env(**kwargs)
    obs, infos = raw.reset(seed=5)
    policy.reset(raw, seed=5)
    actions = policy.act(obs, infos)
    assert all(infos[a]["action_mask"][k] for a, k in actions.items())


@pytest.fixture(scope="module")
def legacy_runs(tmp_path_factory):
    """Run folders whose checkpoints RLlib's example masking module wrote (in another
    process, so that this one never imports the example)."""
    root = tmp_path_factory.mktemp("legacy_rllib_runs")
    assert _python(WRITE_LEGACY, str(root))["module"] == EXAMPLE_MODULE
    return root


def test_a_checkpoint_of_another_module_kind_says_what_to_do(tmp_path):
    from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import (
        DefaultPPOTorchRLModule,
    )

    plain = DefaultPPOTorchRLModule(observation_space=gym.spaces.Box(0.0, 1.0, (4,), np.float32),
                                    action_space=gym.spaces.Discrete(3),
                                    model_config=DefaultModelConfig())  # fmt: skip
    plain.save_to_path(str(tmp_path / "plain"))
    with pytest.raises(ValueError, match=r"not the action-masking PPO module.*retrain"):
        load_module(tmp_path / "plain")
    with pytest.raises(FileNotFoundError, match="no RLModule checkpoint"):
        load_module(tmp_path / "nothing")
