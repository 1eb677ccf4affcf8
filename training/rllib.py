"""Multi-agent PPO of RLlib (new API stack) on the uavsurv ParallelEnvs, one shared policy.

The command ``uavsurv-rllib`` (also ``python -m uavsurv.training.rllib``; from a checkout
without an installation ``python -m training.rllib``), with the ``rllib`` extra (install torch
first, see the README)::

    uavsurv-rllib --env search --iterations 50 --out runs/rllib_search
    uavsurv-rllib --env observation --iterations 50 --out runs/rllib_observation \\
        --env-kwargs '{"n_uavs": 3, "max_cycles": 200}' --num-env-runners 2
    uavsurv-rllib --env search --ray-address auto ...   # on a running Ray cluster
    uavsurv-evaluate --algos random CS rllib:runs/rllib_search    # the same seeds

How the ParallelEnv reaches RLlib, correct by construction:

* **Masks.** The policy is the project's action-masking PPO module
  (:class:`training.rllib_masking.MaskedPPOTorchRLModule`: RLlib's default PPO torch module,
  masked logits, the value function on the observation alone). It wants every observation as
  ``Dict(observations=..., action_mask=...)`` with a float mask; our envs give the observation
  alone (or ``{"observation", "action_mask"}`` with ``action_mask_in_obs``).
  :class:`RLlibObservations`, a PettingZoo wrapper, builds exactly that dict from the
  observation and ``infos[agent]["action_mask"]``, and the wrapped env goes through RLlib's own
  ``ParallelPettingZooEnv``. Run folders written with RLlib's example masking module
  (``ray.rllib.examples``, before) load as well (:func:`training.rllib_masking.load_module`).
* **Channels.** RLlib's default encoder reads a 3-D ``Box`` as height x width x channels (a CNN
  over the last axis as channels); the search env's observation is ``(5, L, W)`` channels first
  (:data:`uavsurv_envs.search.views.CHANNELS`). The wrapper moves the channel axis last, so the
  CNN convolves over the grid and sees the five maps as channels; its filters
  (:data:`SEARCH_MODEL`: 3 x 3, stride 1) suit any grid size. The observation env's observation
  is a flat vector (an MLP).

One policy (``"shared"``) acts for every UAV (parameter sharing; each UAV's observation is its
own, ego-centric view). A run folder holds ``checkpoint/`` (``Algorithm.save_to_path``),
``config.json`` (env, env arguments, settings, versions) and ``progress.csv`` (one row per
iteration). :func:`load_policy` (``rllib:PATH`` in :func:`baselines.make_policy`) loads the
checkpoint's RLModule as a policy of the baselines' interface; like the SB3 policies it needs
only the env arguments that fix its input shape (:data:`training.policy.SHAPE_KEYS`).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo.utils.wrappers import BaseParallelWrapper

from .policy import TrainedPolicy

try:
    from ..baselines._alias import command_name
except ImportError:  # a checkout's top-level ``training`` without an installation
    from baselines._alias import command_name

PROG = command_name("training.rllib", "uavsurv-rllib")
"""The command's name where uavsurv is installed (also ``python -m uavsurv.training.rllib``;
``python -m training.rllib`` in a bare checkout)."""

__all__ = [
    "OBSERVATION_MODEL",
    "SEARCH_MODEL",
    "RLlibObservations",
    "RLlibPolicy",
    "build_config",
    "load_policy",
    "main",
    "make_rllib_env",
    "train",
]

ENV_NAME = "uavsurv_rllib"
POLICY_ID = "shared"
SEARCH_MODEL = {"conv_filters": [[16, 3, 1], [32, 3, 1]], "head_fcnet_hiddens": [128]}
"""The RLModule's model of the search env: a CNN over the grid (channels last), then a head."""
OBSERVATION_MODEL = {"fcnet_hiddens": [128, 128]}
"""The RLModule's model of the observation env: an MLP over the flat observation."""


def rllib_observation(env_name: str, observation: Any, mask: Any) -> dict[str, np.ndarray]:
    """One agent's observation as the masking module reads it (see the module docstring)."""
    if isinstance(observation, Mapping):
        observation = observation["observation"]
    x = np.asarray(observation, dtype=np.float32)
    if env_name == "search":
        x = np.moveaxis(x, 0, -1)  # (C, L, W) -> (L, W, C): channels last
    return {"observations": np.ascontiguousarray(x), "action_mask": np.asarray(mask, np.float32)}


class RLlibObservations(BaseParallelWrapper):
    """A uavsurv ParallelEnv whose observations are ``{"observations", "action_mask"}`` (float
    mask; the search env's maps channels last), the form of the action-masking module."""

    def __init__(self, env: Any, env_name: str) -> None:
        super().__init__(env)
        from gymnasium import spaces

        self.env_name = env_name
        self._spaces = {}
        for agent in env.possible_agents:
            inner = env.observation_space(agent)
            if isinstance(inner, spaces.Dict):
                inner = inner["observation"]
            shape = inner.shape if env_name != "search" else (*inner.shape[1:], inner.shape[0])
            n = int(env.action_space(agent).n)
            self._spaces[agent] = spaces.Dict({
                "observations": spaces.Box(float(np.min(inner.low)), float(np.max(inner.high)),
                                           shape, np.float32),
                "action_mask": spaces.Box(0.0, 1.0, (n,), np.float32),
            })  # fmt: skip

    def observation_space(self, agent: str) -> Any:
        return self._spaces[agent]

    def _convert(self, obs: Mapping[str, Any], infos: Mapping[str, Any]) -> dict[str, Any]:
        return {a: rllib_observation(self.env_name, o, infos[a]["action_mask"])
                for a, o in obs.items()}  # fmt: skip

    def reset(self, seed: int | None = None, options: dict | None = None) -> Any:
        obs, infos = self.env.reset(seed=seed, options=options)
        return self._convert(obs, infos), infos

    def step(self, actions: Mapping[str, Any]) -> Any:
        obs, rewards, terms, truncs, infos = self.env.step(actions)
        return self._convert(obs, infos), rewards, terms, truncs, infos


def make_rllib_env(config: Mapping[str, Any]) -> Any:
    """RLlib's env creator: ``ParallelPettingZooEnv(RLlibObservations(env))`` for
    ``config = {"env": "search" | "observation", "env_kwargs": {...}}``."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from uavsurv_envs import observation_v0, search_v0

    module = search_v0 if config["env"] == "search" else observation_v0
    kwargs = _tuple_kwargs(config.get("env_kwargs") or {})
    return ParallelPettingZooEnv(RLlibObservations(module.parallel_env(**kwargs), config["env"]))


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _tuple_kwargs(kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Env arguments from JSON (lists) with cells and shapes as tuples."""
    return {k: _tuples(v) for k, v in dict(kwargs).items()}


def build_config(args: argparse.Namespace) -> Any:
    """The ``PPOConfig`` of a run: one shared policy, the action-masking RLModule
    (:class:`~training.rllib_masking.MaskedPPOTorchRLModule`), the env's model
    (:data:`SEARCH_MODEL` / :data:`OBSERVATION_MODEL`)."""
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec
    from ray.tune.registry import register_env

    from .rllib_masking import MaskedPPOTorchRLModule

    register_env(ENV_NAME, make_rllib_env)
    model = SEARCH_MODEL if args.env == "search" else OBSERVATION_MODEL
    spec = RLModuleSpec(module_class=MaskedPPOTorchRLModule,
                        model_config=DefaultModelConfig(**model))  # fmt: skip
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config={"env": args.env, "env_kwargs": args.env_kwargs})
        .framework("torch")
        .env_runners(num_env_runners=args.num_env_runners, num_envs_per_env_runner=1)
        .learners(num_learners=0)
        .training(
            train_batch_size_per_learner=args.train_batch_size,
            minibatch_size=args.minibatch_size,
            num_epochs=args.num_epochs,
            lr=args.lr,
            gamma=args.gamma,
        )
        .multi_agent(policies={POLICY_ID}, policy_mapping_fn=_shared)
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={POLICY_ID: spec}))
        .debugging(seed=args.seed)
    )


def _shared(agent_id: Any, episode: Any = None, **kwargs: Any) -> str:
    return POLICY_ID


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for name in ("uavsurv", "ray", "torch", "gymnasium", "pettingzoo", "numpy"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def check_args(args: argparse.Namespace) -> None:
    """Everything checkable before Ray starts (one-line ``ValueError``s)."""
    if args.env not in ("search", "observation"):
        raise ValueError(f"--env must be search or observation, got {args.env!r}")
    for name in ("iterations", "train_batch_size", "minibatch_size", "num_epochs"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.num_env_runners < 0 or args.checkpoint_every < 0:
        raise ValueError("--num-env-runners and --checkpoint-every must be >= 0")
    if args.minibatch_size > args.train_batch_size:
        raise ValueError("--minibatch-size must not exceed --train-batch-size")
    out = Path(args.out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not args.overwrite:
        raise ValueError(f"--out {args.out!r} is not empty; choose another or pass --overwrite")
    kwargs = _tuple_kwargs(args.env_kwargs)
    if kwargs.get("render_mode") is not None:
        raise ValueError("render_mode must be None for training")
    from uavsurv_envs import observation_v0, search_v0

    module = search_v0 if args.env == "search" else observation_v0
    try:
        module.parallel_env(**kwargs).close()
    except TypeError as exc:
        raise ValueError(str(exc)) from None


def train(args: argparse.Namespace) -> dict[str, Any]:
    """Train (``args`` as :func:`parse_args` gives them) and write the run folder.

    Returns:
        ``out``, ``checkpoint``, ``iterations``, ``timesteps``, ``wall_seconds`` and the last
        iteration's ``episode_return_mean``.
    """
    check_args(args)
    from ..baselines.evaluation.backends import init_ray
    from ..baselines.evaluation.io import atomic_write

    ray = init_ray(max(1, args.num_env_runners + 1), args.ray_address)  # before --out is made
    from .rllib_masking import quiet_rlmodule_config_deprecation  # imports Ray: after init_ray

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows: list[dict[str, Any]] = []
    try:
        with quiet_rlmodule_config_deprecation():
            algo = build_config(args).build_algo()
        start = time.perf_counter()
        for iteration in range(1, args.iterations + 1):
            result = algo.train()
            runners = result.get("env_runners", {})
            rows.append({
                "iteration": iteration,
                "timesteps": int(result.get("num_env_steps_sampled_lifetime", 0)),
                "episode_return_mean": float(runners.get("episode_return_mean", np.nan)),
                "episode_len_mean": float(runners.get("episode_len_mean", np.nan)),
                "wall_seconds": time.perf_counter() - start,
            })  # fmt: skip
            if args.progress:
                row = rows[-1]
                text = (f"iteration {iteration}: return {row['episode_return_mean']:.3f}, "
                        f"{row['timesteps']} steps, {row['wall_seconds']:.0f} s")  # fmt: skip
                print(text, file=sys.stderr)
            if args.checkpoint_every and iteration % args.checkpoint_every == 0:
                algo.save_to_path(str((out / "checkpoint").resolve()))
        checkpoint = algo.save_to_path(str((out / "checkpoint").resolve()))
        algo.stop()
    finally:
        ray.shutdown()
    with atomic_write(out / "progress.csv", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    config = {
        "env": args.env,
        "mode": "shared",
        "algo": "rllib-ppo",
        "env_kwargs": args.env_kwargs,
        "model": SEARCH_MODEL if args.env == "search" else OBSERVATION_MODEL,
        "settings": {k: getattr(args, k) for k in ("iterations", "seed", "train_batch_size",
                     "minibatch_size", "num_epochs", "lr", "gamma", "num_env_runners")},
        "versions": _versions(),
    }  # fmt: skip
    with atomic_write(out / "config.json") as handle:
        json.dump(config, handle, indent=2, default=str)
    return {
        "out": str(out),
        "checkpoint": str(checkpoint),
        "iterations": args.iterations,
        "timesteps": rows[-1]["timesteps"],
        "wall_seconds": rows[-1]["wall_seconds"],
        "episode_return_mean": rows[-1]["episode_return_mean"],
    }


# -- the trained module as a policy of the baselines ---------------------------------------------


class RLlibPolicy(TrainedPolicy):
    """A checkpoint's shared RLModule acting for every UAV (masked logits, argmax by default;
    ``deterministic=False`` samples with the policy's own generator, Gumbel-max)."""

    def __init__(self, module: Any, cfg: Mapping[str, Any], deterministic: bool = True) -> None:
        super().__init__(cfg)
        self.module = module
        self.deterministic = bool(deterministic)

    def _moves(
        self, live: list[str], observations: Mapping[str, Any],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, int]:  # fmt: skip
        import torch
        from ray.rllib.core.columns import Columns

        items = [rllib_observation(self.env_name, observations[a], infos[a]["action_mask"])
                 for a in live]  # fmt: skip
        batch = {Columns.OBS: {key: torch.as_tensor(np.stack([i[key] for i in items]))
                               for key in ("observations", "action_mask")}}  # fmt: skip
        with torch.no_grad():
            out = self.module.forward_inference(batch)
        logits = out[Columns.ACTION_DIST_INPUTS].cpu().numpy().astype(np.float64)
        if not self.deterministic:
            logits = logits + self._rng.gumbel(size=logits.shape)
        masks = np.stack([i["action_mask"] for i in items]) > 0
        actions = np.where(masks, logits, -np.inf).argmax(axis=1)
        return {a: int(k) for a, k in zip(live, actions, strict=True)}


def _run_folder(path: str | Path) -> Path:
    path = Path(path)
    for folder in (path, path.parent):
        if (folder / "config.json").exists() and (folder / "checkpoint").is_dir():
            return folder
    raise FileNotFoundError(f"no RLlib run at {path} (config.json and checkpoint/ of "
                            f"{PROG})")  # fmt: skip


def load_policy(
    path: str | Path, algo: str = "rllib", deterministic: bool = True, **kwargs: Any
) -> RLlibPolicy:
    """Load the run folder ``path`` (or its ``checkpoint/``) of :func:`train` as a policy.

    The checkpoint's module is built as :class:`~training.rllib_masking.MaskedPPOTorchRLModule`,
    also in run folders written with RLlib's example masking module (the same networks:
    :func:`~training.rllib_masking.load_module`).

    Raises:
        FileNotFoundError: no run at ``path``.
        ValueError: unknown keyword arguments, an unreadable ``config.json``, or a checkpoint
            of another kind of RLModule.
        ImportError: Ray's RLlib is not installed (the ``rllib`` extra).
    """
    if kwargs:
        raise ValueError(f"unknown arguments for an RLlib policy: {sorted(kwargs)}")
    folder = _run_folder(path)
    try:
        cfg = json.loads((folder / "config.json").read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{folder / 'config.json'} is not valid JSON: {exc}") from None
    try:
        from .rllib_masking import load_module, quiet_rlmodule_config_deprecation
    except ImportError:
        raise ImportError(
            "rllib: policies need Ray's RLlib: pip install 'uavsurv[rllib]'"
        ) from None
    import torch

    torch.set_num_threads(1)
    parts = ("learner_group", "learner", "rl_module", POLICY_ID)
    with quiet_rlmodule_config_deprecation():
        module = load_module(folder.joinpath("checkpoint", *parts))
    module.eval()
    policy = RLlibPolicy(module, cfg, deterministic=deterministic)
    policy.name = f"{algo}:{path}"  # type: ignore[misc]  # per instance
    return policy


# -- command line ---------------------------------------------------------------------------------


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Multi-agent PPO (RLlib, new API stack, one shared policy with action "
        "masking) on a uavsurv ParallelEnv.",
    )
    add = parser.add_argument
    add("--env", choices=("search", "observation"), default="search")
    add("--env-kwargs", type=json.loads, default={}, help="JSON object of env arguments")
    add("--iterations", type=int, default=50, help="training iterations (50)")
    add("--out", default=None, help="run folder (default runs/rllib_<env>)")
    add("--overwrite", action="store_true", help="train into a non-empty --out")
    add("--seed", type=int, default=0)
    add("--ray-address", default=None, help="join a Ray cluster ('auto' or host:port)")
    add("--num-env-runners", type=int, default=1, help="sampling workers (1; 0: the driver)")
    add("--train-batch-size", type=int, default=4000, help="env steps per iteration (4000)")
    add("--minibatch-size", type=int, default=500)
    add("--num-epochs", type=int, default=5)
    add("--lr", type=float, default=3e-4)
    add("--gamma", type=float, default=0.99)
    add("--checkpoint-every", type=int, default=10, help="iterations between checkpoints")
    add("--progress", action=argparse.BooleanOptionalAction, default=True)
    args = parser.parse_args(argv)
    if not isinstance(args.env_kwargs, dict):
        parser.error("--env-kwargs must be a JSON object")
    if args.out is None:
        args.out = f"runs/rllib_{args.env}"
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``uavsurv-rllib`` / ``python -m uavsurv.training.rllib``.

    Returns:
        0 after training; 2 for invalid arguments or RLlib not installed; 1 when the Ray cluster
        at ``--ray-address`` cannot be joined (one line, within about half a minute: see
        :func:`baselines.evaluation.backends.init_ray`).
    """
    from ..baselines.evaluation.backends import RayUnavailable

    args = parse_args(argv)
    try:
        check_args(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not _rllib_installed():
        print("error: RLlib is not installed: pip install 'uavsurv[rllib]'", file=sys.stderr)
        return 2
    try:
        result = train(args)
    except RayUnavailable as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(json.dumps(result, indent=2))
    return 0


def _rllib_installed() -> bool:
    """Whether ``ray.rllib`` is there, without importing Ray: Ray reads some of its settings
    when first imported, and :func:`~baselines.evaluation.backends.init_ray` sets them."""
    import importlib.util

    spec = importlib.util.find_spec("ray")
    locations = (spec.submodule_search_locations or []) if spec is not None else []
    return any((Path(location) / "rllib" / "__init__.py").is_file() for location in locations)


if __name__ == "__main__":
    # ``python -m training.rllib`` runs this file as ``__main__``, outside its package, where
    # ``..baselines`` cannot be resolved: run the package's module instead.
    import importlib

    raise SystemExit(importlib.import_module(__spec__.name).main())
