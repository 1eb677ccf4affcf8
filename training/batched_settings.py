"""The settings of a MAPPO / IPPO run (:mod:`training.batched_ppo`): the ``algo_kwargs`` and their
defaults (:data:`PPO_KEYS`, BenchMARL's names), :func:`ppo_settings` that completes and checks
them, :func:`check_args` that validates a run's arguments before anything is built, and
:func:`_run_cfg`, the resolved arguments a run writes to ``config.yaml``.

Frames count episode-steps (BenchMARL, TorchRL); ``total_timesteps``, the progress log and
``timing.json`` count agent-steps (frames x A), as the SB3 path.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import Any

from .batched_policy import BATCHED_ALGOS, net_settings
from .config_rules import boolean, choice, integer, real
from .features import TOKEN_IDS, check_cell_rank

PPO_KEYS: dict[str, Any] = {
    "lr": 3e-4,  # Adam's learning rate
    "gamma": 0.99,
    "lmbda": 0.95,  # GAE's lambda
    "clip_epsilon": 0.2,
    "entropy_coef": 0.01,
    "critic_coef": 0.5,
    "loss_critic_type": "l2",  # or smooth_l1 (TorchRL's default)
    "num_epochs": 4,
    "minibatch_size": 2048,  # frames (episode-steps, every UAV of each)
    "frames_per_batch": 16384,  # frames per iteration: n_envs x steps per rollout
    "share_param_critic": True,
    "normalize_advantage": True,  # per minibatch, as SB3
    "clip_grad_norm": True,
    "clip_grad_val": 0.5,
    "anneal_lr": False,  # linearly to 0 over total_timesteps
    "final_temperature": 1.0,  # of the policy's logits at the run's end (1: none; Trainer.anneal)
}
"""``algo_kwargs`` of ``mappo`` / ``ippo`` and their defaults (BenchMARL's names)."""


PPO_RULES = {
    "lr": (real(0.0, low_open=True), "Adam's learning rate"),
    "gamma": (real(0.0, 1.0), "discount factor"),
    "lmbda": (real(0.0, 1.0), "GAE lambda"),
    "clip_epsilon": (real(0.0, low_open=True), "PPO clipping of the policy ratio"),
    "entropy_coef": (real(0.0), "entropy bonus weight"),
    "critic_coef": (real(0.0), "value loss weight"),
    "loss_critic_type": (choice(["l2", "smooth_l1", "l1"]), "value loss"),
    "num_epochs": (integer(1), "passes over each batch"),
    "minibatch_size": (integer(1), "frames (episode-steps, every UAV of each) per minibatch"),
    "frames_per_batch": (integer(1), "frames per iteration, a multiple of n_envs"),
    "share_param_critic": (boolean(), "one critic for every UAV"),
    "normalize_advantage": (boolean(), "normalise the advantages per minibatch"),
    "clip_grad_norm": (boolean(), "clip the gradient norm"),
    "clip_grad_val": (real(0.0, low_open=True), "the gradient norm's bound"),
    "anneal_lr": (boolean(), "learning rate linearly to 0 over total_timesteps"),
    "final_temperature": (
        real(0.0, 1.0, low_open=True),
        "the policy's temperature at the run's end, from 1 linearly (over the time limit when "
        "it comes first: then wall-clock dependent)",
    ),
}
"""Each key of :data:`PPO_KEYS`: its rule (the schema's, :mod:`training.batched_schema`) and
one line of doc."""


def ppo_settings(algo_kwargs: Mapping[str, Any], n_envs: int) -> dict[str, Any]:
    """``algo_kwargs`` completed with :data:`PPO_KEYS`, validated against ``n_envs``.

    Raises:
        ValueError: unknown key or a value out of range (named, with what is allowed).
    """
    bad = sorted(set(algo_kwargs) - set(PPO_KEYS))
    if bad:
        raise ValueError(f"unknown algo_kwargs {bad} for mappo/ippo; allowed: {sorted(PPO_KEYS)}")
    out = {**PPO_KEYS, **dict(algo_kwargs)}
    for key, (rule, _) in PPO_RULES.items():
        out[key] = rule(f"algo_kwargs.{key}", out[key])
    if out["frames_per_batch"] % n_envs:
        raise ValueError(
            f"algo_kwargs.frames_per_batch ({out['frames_per_batch']}) must be a multiple of "
            f"n_envs ({n_envs}): every episode slot plays frames_per_batch / n_envs steps"
        )
    if out["minibatch_size"] > out["frames_per_batch"]:
        raise ValueError(f"algo_kwargs.minibatch_size ({out['minibatch_size']}) must be <= "
                         f"frames_per_batch ({out['frames_per_batch']})")  # fmt: skip
    return out


def check_args(args: Any, check_common: Callable[[Any], Any]) -> Any:
    """Validate a mappo/ippo run's :class:`training.train.Args` before anything is built.

    The SB3 path's checks (env, its arguments, features, shaping, imitation, output folder;
    ``check_common``, which :func:`training.train.check_args` passes) run unchanged with the
    algorithm set aside; then this trainer's own.

    Returns:
        ``args``.

    Raises:
        ValueError: with a message naming the bad value and what is allowed.
    """
    from .schema import ConfigError

    algo = str(args.algo).lower()
    if algo not in BATCHED_ALGOS:
        raise ValueError(f"algo must be one of {list(BATCHED_ALGOS)}, got {args.algo!r}")
    if args.mode != "shared":
        raise ValueError(f"{algo} trains the shared policy: --mode shared, not {args.mode!r}")
    if args.init_model is not None:
        raise ValueError(f"init_model is not implemented for {algo}")
    if algo == "ippo" and args.critic in ("central", "set"):
        raise ValueError(f"ippo's critic is the UAV's own input; a {args.critic} critic is "
                         "algo: mappo")  # fmt: skip
    if args.mix and algo == "mappo" and args.critic != "set":
        raise ValueError("mappo on a mix needs critic: set (the central critic's global "
                         "picture has one grid's size; the set critic takes any grid and "
                         "team)")  # fmt: skip
    check_cell_rank(args.cell_rank, args.env, args.agent_id)
    n_envs = sum(int(e["n_envs"]) for e in args.mix) if args.mix else args.n_envs
    ppo = ppo_settings(args.algo_kwargs, n_envs)
    if args.device != "cpu":
        from .batched_policy import resolve_device

        resolve_device(args.device)  # refused now, before anything is written, if absent
    # The SB3 path's buffer estimate with this trainer's rollout length (frames_per_batch /
    # n_envs steps of n_envs x A rows; the MAPPO picture comes on top), not PPO's n_steps 2048.
    steps = {"n_steps": ppo["frames_per_batch"] // n_envs}
    try:
        # the episode tokens are this trainer's; the SB3 checks see inputs without an index
        # (both size-free; the scalar index would cap the team at 9)
        agent_id = False if args.agent_id in TOKEN_IDS else args.agent_id
        check_common(dataclasses.replace(args, algo="ppo", algo_kwargs=steps, policy_kwargs={},
                                         critic="local", agent_id=agent_id,
                                         cell_rank=False))  # fmt: skip
    except ConfigError as exc:
        if "rollout buffer" not in str(exc):
            raise
        text = str(exc).replace(
            f"n_steps {steps['n_steps']:,} x",
            f"frames_per_batch / n_envs = {steps['n_steps']:,} steps x",
        )
        raise ConfigError(
            exc.key,
            text.replace(
                "lower n_steps, n_envs or buffer_size", "lower frames_per_batch or n_envs"
            ),
        ) from None
    net_settings(args.policy_kwargs)
    return args


def _run_cfg(args: Any) -> dict[str, Any]:
    """The run's resolved arguments as written to ``config.yaml`` (``critic`` follows the
    algorithm: central for mappo, local for ippo, unless ``set`` is asked for)."""
    cfg = dataclasses.asdict(args)
    cfg["algo"] = str(args.algo).lower()
    if args.critic != "set":
        cfg["critic"] = "central" if cfg["algo"] == "mappo" else "local"
    return cfg
