"""Behaviour cloning of a scripted planner as a warm start for PPO (``imitation:`` in a config).

Demonstrations
    The expert (a :func:`baselines.base.make_policy` name: ``"DDI"`` for search,
    ``"quadtree-greedy-marginal"`` for observation) plays ``episodes`` ParallelEnv episodes on
    the run's training env with the seeds ``seed, seed + 1, ...`` (the seeds the vector env's
    slots start with); the expert draws from its own stream (``policy.reset(env, seed=s)``).
    Every live UAV's step gives one pair: the shared policy's input
    (:class:`training.features.ObsFeatures`, exactly as in training, with the global picture
    appended for ``critic: central``), the expert's move and the UAV's action mask. The value
    target is the discounted return from that step,
    ``G_t = sum_k gamma^k r_{t+k}`` of the env's team reward, minus the shaping potential
    ``Phi(s_t)`` when the run shapes its rewards: with potential-based shaping and ``Phi = 0``
    at the end, the shaped return telescopes to ``G_t - Phi(s_t)`` (:mod:`training.features`),
    so the critic starts consistent with the rewards PPO will see. An episode cut at
    ``max_cycles`` is treated as ended (the experts almost never reach it).

Pretraining (before ``model.learn``)
    ``epochs`` passes of Adam (``learning_rate``, ``batch_size``) on
    ``cross_entropy(actor logits, expert move) + value_coef * (V - target)^2``. For a masked
    algorithm (``maskable_ppo``) the logits of forbidden moves are excluded, as its sampling
    excludes them; for plain PPO they are not (it can pick them). ``class_weights: balanced``
    weights each move's pairs by the inverse of its share of the demonstrations (each move
    present weighs as much in total): for an expert that mostly stays (the marginal planner
    stays in 99 % of the UAV-steps), plain cross-entropy learns "stay" and misses the moves.

Imitation loss beside PPO's (``loss_coef > 0``)
    After every rollout, before PPO's update, ``steps_per_rollout`` minibatch steps of
    ``coef(t) * cross_entropy`` on the demonstrations with the policy's own optimizer, where
    ``coef(t) = loss_coef * max(0, 1 - t / fade_timesteps)`` fades linearly to 0 over the first
    ``fade_timesteps`` timesteps. This is an imitation term interleaved with PPO's epochs
    rather than added inside PPO's loss (SB3's ``train()`` stays untouched); with a shared Adam
    the two act as one summed objective at the rollout scale.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import schema

IMITATION_KEYS = {k.name: k.default for k in schema.IMITATION_KEYS}
"""Keys of a config's ``imitation:`` mapping and their defaults (``expert: None``: no cloning);
each key's bounds and doc: :data:`training.schema.IMITATION_KEYS`."""


def imitation_settings(values: Mapping[str, Any] | None) -> dict[str, Any]:
    """``values`` validated (:data:`training.schema.IMITATION_KEYS`) and completed with the
    defaults.

    Raises:
        ConfigError: unknown key or a value out of range (named, with what is allowed).
    """
    checked = schema.check_table(schema.IMITATION_KEYS, dict(values or {}), "imitation",
                                 "imitation keys")  # fmt: skip
    return schema.with_defaults(schema.IMITATION_KEYS, checked)


def make_expert(settings: Mapping[str, Any]) -> Any:
    """The expert policy of :func:`imitation_settings` ``settings``.

    Raises:
        ValueError: unknown policy name or invalid ``expert_kwargs``.
    """
    from ..baselines.base import make_policy

    return make_policy(settings["expert"], **dict(settings["expert_kwargs"]))


@dataclass
class Demonstrations:
    """Expert pairs: inputs ``x`` ``(M, D)``, moves ``actions`` ``(M,)``, ``masks`` ``(M, n)``
    (1 = available) and value targets ``returns`` ``(M,)``; ``episodes`` played."""

    x: np.ndarray
    actions: np.ndarray
    masks: np.ndarray
    returns: np.ndarray
    episodes: int

    def class_weights(self, n_actions: int) -> np.ndarray:
        """``(n_actions,)`` inverse-frequency weights of the moves present (0 for absent ones),
        normalised so that the pairs' mean weight is 1."""
        counts = np.bincount(self.actions, minlength=n_actions).astype(np.float64)
        present = counts > 0
        weights = np.zeros(n_actions)
        weights[present] = len(self.actions) / (present.sum() * counts[present])
        return weights


def collect(cfg: Mapping[str, Any], settings: Mapping[str, Any]) -> Demonstrations:
    """Play the expert on the run's training env (module docstring) and record its pairs.

    Args:
        cfg: the run's resolved arguments (``dataclasses.asdict(Args)``); shared mode only.
        settings: :func:`imitation_settings` output with an ``expert``.

    Raises:
        ValueError: coordinator mode, or the expert's settings conflict with the training env.
    """
    from .mix import component_cfg, components
    from .policy import _tuples, features_for
    from .shaping import search_potential
    from .tokens import episode_tokens

    if cfg["mode"] != "shared":
        raise ValueError("imitation is implemented for --mode shared only")
    parts = components(cfg)
    if len(parts) > 1:  # a mix (training.mix): the episodes split evenly over its components
        per = max(1, math.ceil(int(settings["episodes"]) / len(parts)))
        demos = [collect({**component_cfg(cfg, kwargs), "seed": int(cfg["seed"]) + offset},
                         {**settings, "episodes": per})
                 for kwargs, _, offset in parts]  # fmt: skip
        return Demonstrations(*(np.concatenate([getattr(d, f) for d in demos])
                                for f in ("x", "actions", "masks", "returns")),
                              sum(d.episodes for d in demos))  # fmt: skip
    features = features_for(cfg)
    expert = make_expert(settings)
    env_kwargs = {k: _tuples(v) for k, v in cfg["env_kwargs"].items()}
    if cfg["env"] == "search":
        from uavsurv_envs import search_v0 as module
    else:
        from uavsurv_envs import observation_v0 as module
    env = module.parallel_env(**expert.env_kwargs(env_kwargs))
    gamma = float(cfg["algo_kwargs"].get("gamma", 0.99))
    shaping = dict(cfg.get("shaping") or {})
    w_h, w_c = float(shaping.get("entropy", 0.0)), float(shaping.get("confirm", 0.0))
    theta_plus = float(getattr(getattr(env.unwrapped, "config", None), "theta_plus", 0.99))
    agents = list(env.possible_agents)
    index = np.arange(len(agents))
    xs, acts, masks, rets = [], [], [], []
    for episode in range(settings["episodes"]):
        seed = int(cfg["seed"]) + episode
        obs, infos = env.reset(seed=seed)
        expert.reset(env, seed=seed)
        if features.token_id:  # the episode's tokens, as the trainer and the policy draw them
            index = episode_tokens(seed, len(agents), features.ranked_tokens)
        rows: list[tuple[np.ndarray, int, np.ndarray, float, int]] = []
        rewards_t: list[float] = []
        while env.agents:
            raw = np.stack([_raw(obs[a]) if a in obs else np.zeros(features.obs_shape, np.float32)
                            for a in agents])  # fmt: skip
            x = features(raw, index)
            if cfg.get("critic", "local") == "central":  # the critic's part, as in training
                x = np.concatenate([x, np.repeat(_picture(env, cfg["env"], infos), len(agents), 0)],
                                   axis=1)  # fmt: skip
            phi = 0.0
            if cfg["env"] == "search" and (w_h or w_c):
                n_cells = features.raw_dim // features.obs_shape[0]
                prob = raw.reshape(1, len(agents), -1)[:, :, :n_cells]
                phi = float(search_potential(prob, w_h, w_c, theta_plus)[0])
            actions = expert.act(obs, infos)
            step = len(rewards_t)
            for i, agent in enumerate(agents):
                if agent in actions:
                    mask = np.asarray(infos[agent]["action_mask"], dtype=np.int8)
                    rows.append((x[i], int(actions[agent]), mask, phi, step))
            obs, rewards, _, _, infos = env.step(actions)
            rewards_t.append(float(np.mean(list(rewards.values()))) if rewards else 0.0)
        returns = np.zeros(len(rewards_t) + 1)
        for t in range(len(rewards_t) - 1, -1, -1):
            returns[t] = rewards_t[t] + gamma * returns[t + 1]
        for x_i, a_i, m_i, phi, step in rows:
            xs.append(x_i)
            acts.append(a_i)
            masks.append(m_i)
            rets.append(returns[step] - phi)
    env.close()
    return Demonstrations(
        np.asarray(xs, dtype=np.float32),
        np.asarray(acts, dtype=np.int64),
        np.asarray(masks, dtype=np.int8),
        np.asarray(rets, dtype=np.float32),
        int(settings["episodes"]),
    )


def _picture(env: Any, name: str, infos: Mapping[str, Any]) -> np.ndarray:
    """``(1, S)`` the central critic's input of a ParallelEnv (:mod:`training.mappo`): the
    coordinator's observation, whose layout the batched :func:`~training.mappo.critic_inputs`
    shares."""
    from uavsurv_envs.coordinator import observation_coordinator_obs, search_coordinator_obs

    if name == "search":
        picture = search_coordinator_obs(env.unwrapped)
    else:
        picture = observation_coordinator_obs(env.unwrapped, dict(infos))
    return np.asarray(picture, dtype=np.float32).reshape(1, -1)


def _raw(ob: Any) -> np.ndarray:
    return np.asarray(ob["observation"] if isinstance(ob, Mapping) else ob, dtype=np.float32)


def _batch_loss(policy: Any, demo: Demonstrations, idx: np.ndarray, masked: bool,
                value_coef: float, weights: Any = None) -> tuple[Any, Any]:  # fmt: skip
    """``(total loss, accuracy)`` of a minibatch: (weighted) cross-entropy (+ value MSE)."""
    import torch

    obs = torch.as_tensor(demo.x[idx], device=policy.device)
    target = torch.as_tensor(demo.actions[idx], device=policy.device)
    features = policy.extract_features(obs, policy.pi_features_extractor)
    logits = policy.action_net(policy.mlp_extractor.forward_actor(features))
    if masked:
        mask = torch.as_tensor(demo.masks[idx], device=policy.device) > 0
        logits = logits.masked_fill(~mask, -1e8)
    loss = torch.nn.functional.cross_entropy(logits, target, weight=weights)
    if value_coef > 0:
        vf = policy.extract_features(obs, policy.vf_features_extractor)
        values = policy.value_net(policy.mlp_extractor.forward_critic(vf)).flatten()
        returns = torch.as_tensor(demo.returns[idx], device=policy.device)
        loss = loss + value_coef * torch.nn.functional.mse_loss(values, returns)
    accuracy = (logits.argmax(dim=1) == target).float().mean()
    return loss, accuracy


def _weights(policy: Any, demo: Demonstrations, settings: Mapping[str, Any]) -> Any:
    """The cross-entropy's class weights (a tensor) or None (``class_weights: none``)."""
    if settings.get("class_weights", "none") != "balanced":
        return None
    import torch

    n_actions = int(policy.action_space.n)
    weights = demo.class_weights(n_actions)
    return torch.as_tensor(weights, dtype=torch.float32, device=policy.device)


def pretrain(model: Any, demo: Demonstrations, settings: Mapping[str, Any], masked: bool,
             seed: int = 0) -> dict[str, float]:  # fmt: skip
    """Behaviour cloning of ``demo`` into ``model``'s actor (and critic), module docstring.

    Returns:
        ``pairs``, ``episodes``, ``epochs``, ``seconds`` and the last epoch's mean ``loss``
        and greedy ``accuracy`` (share of pairs whose argmax is the expert's move).
    """
    import torch

    policy = model.policy
    policy.set_training_mode(True)
    optimizer = torch.optim.Adam(policy.parameters(), lr=float(settings["learning_rate"]))
    rng = np.random.default_rng(seed)
    n = len(demo.actions)
    size = min(int(settings["batch_size"]), n)
    weights = _weights(policy, demo, settings)
    start = time.perf_counter()
    loss_sum = acc_sum = math.nan
    for _ in range(int(settings["epochs"])):
        order = rng.permutation(n)
        loss_sum = acc_sum = 0.0
        batches = 0
        for lo in range(0, n - size + 1, size):
            loss, acc = _batch_loss(policy, demo, order[lo : lo + size], masked,
                                    float(settings["value_coef"]), weights)  # fmt: skip
            optimizer.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
            optimizer.step()
            loss_sum += float(loss.detach())
            acc_sum += float(acc.detach())
            batches += 1
        loss_sum /= max(batches, 1)
        acc_sum /= max(batches, 1)
    policy.set_training_mode(False)
    return {
        "pairs": float(n),
        "episodes": float(demo.episodes),
        "epochs": float(settings["epochs"]),
        "seconds": time.perf_counter() - start,
        "loss": loss_sum,
        "accuracy": acc_sum,
    }


def imitation_callback(demo: Demonstrations, settings: Mapping[str, Any], masked: bool,
                       seed: int = 0) -> Any:  # fmt: skip
    """The fading imitation loss beside PPO's (module docstring), as an SB3 callback."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    class ImitationLoss(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.rng = np.random.default_rng(seed)
            self.weights: Any = None

        def _on_training_start(self) -> None:
            self.weights = _weights(self.model.policy, demo, settings)

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            coef = float(settings["loss_coef"]) * max(
                0.0, 1.0 - self.num_timesteps / float(settings["fade_timesteps"])
            )
            self.logger.record("imitation/coef", coef)
            if coef <= 0:
                return
            policy = self.model.policy
            policy.set_training_mode(True)
            size = min(int(settings["batch_size"]), len(demo.actions))
            for _ in range(int(settings["steps_per_rollout"])):
                idx = self.rng.integers(0, len(demo.actions), size)
                loss, acc = _batch_loss(policy, demo, idx, masked, 0.0, self.weights)
                policy.optimizer.zero_grad()
                (coef * loss).backward()
                torch.nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
                policy.optimizer.step()
            policy.set_training_mode(False)
            self.logger.record("imitation/loss", float(loss.detach()))
            self.logger.record("imitation/accuracy", float(acc))

    return ImitationLoss()
