"""A centralized critic with decentralized actors (MAPPO-style, ``critic: central``).

Training rows (shared mode) carry two parts: the UAV's own input (:class:`training.features.
ObsFeatures`, the first ``actor_dim`` columns) and its episode's global picture, the
coordinator's observation derived from the env's ``state()``
(:func:`training.features.coordinator_batch_obs`: search, ``state()`` without the true-target
channel; observation, ``t/E``, every UAV's node features and masks and the ground station's
target picture), flattened. The policy (:class:`CentralCriticPolicy` for PPO/A2C,
:class:`MaskableCentralCriticPolicy` for ``maskable_ppo``) splits them: the actor's MLP reads
only the first ``actor_dim`` columns, the critic's MLP only the rest. So execution stays
decentralized: a trained actor needs the UAV's own observation only (the evaluation adapter
passes just that, :class:`training.policy.LearnedPolicy`), while the value used for PPO's
advantages sees the whole team (centralized training, Yu et al. 2022, MAPPO).

At an episode's end the vector env has already reset, so the global picture of the terminal
state is not available; the critic's part of ``terminal_observation`` (used by SB3 only to
bootstrap at a time limit) is the picture of the step before, one step stale.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .features import critic_inputs

CRITICS = ("local", "central", "set")
"""``local``: SB3's own critic on the actor's input; ``central``: this module's; ``set``: the
batched trainer's critic on the team's inputs as a set (algo mappo,
:func:`training.batched_policy.build_networks`)."""


def _split_extractor_class() -> type:
    import torch
    from torch import nn

    class SplitMlpExtractor(nn.Module):
        """SB3's ``MlpExtractor`` contract (``forward_actor``/``forward_critic``,
        ``latent_dim_pi``/``latent_dim_vf``) with the actor on ``features[:, :actor_dim]`` and
        the critic on ``features[:, actor_dim:]``."""

        def __init__(self, actor_dim: int, feature_dim: int, net_arch: Any,
                     activation_fn: type, device: Any) -> None:  # fmt: skip
            super().__init__()
            if isinstance(net_arch, dict):
                pi_arch, vf_arch = list(net_arch.get("pi", [])), list(net_arch.get("vf", []))
            else:
                pi_arch = vf_arch = list(net_arch or [])
            self.actor_dim = int(actor_dim)

            def mlp(n_in: int, arch: list[int]) -> tuple[nn.Module, int]:
                layers: list[nn.Module] = []
                for width in arch:
                    layers += [nn.Linear(n_in, width), activation_fn()]
                    n_in = width
                return nn.Sequential(*layers).to(device), n_in

            self.policy_net, self.latent_dim_pi = mlp(self.actor_dim, pi_arch)
            self.value_net, self.latent_dim_vf = mlp(feature_dim - self.actor_dim, vf_arch)

        def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            return self.forward_actor(features), self.forward_critic(features)

        def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
            return self.policy_net(features[:, : self.actor_dim])

        def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
            return self.value_net(features[:, self.actor_dim :])

    return SplitMlpExtractor


def _central_policy(base: type) -> type:
    class Central(base):  # type: ignore[misc, valid-type]
        """``base`` with :class:`SplitMlpExtractor` (module docstring); ``actor_dim`` is the
        width of the actor's part of the input."""

        def __init__(self, *args: Any, actor_dim: int, **kwargs: Any) -> None:
            self.actor_dim = int(actor_dim)
            super().__init__(*args, **kwargs)

        def _build_mlp_extractor(self) -> None:
            cls = _split_extractor_class()
            self.mlp_extractor = cls(self.actor_dim, self.features_dim, self.net_arch,
                                     self.activation_fn, self.device)  # fmt: skip

        def _get_constructor_parameters(self) -> dict[str, Any]:
            return {**super()._get_constructor_parameters(), "actor_dim": self.actor_dim}

    return Central


def __getattr__(name: str) -> Any:
    # The policy classes are built on first use (SB3/sb3-contrib are imported only then) and
    # cached as module attributes, so that a saved model finds them by name.
    if name == "CentralCriticPolicy":
        from stable_baselines3.common.policies import ActorCriticPolicy as base
    elif name == "MaskableCentralCriticPolicy":
        from sb3_contrib.common.maskable.policies import MaskableActorCriticPolicy as base
    else:
        raise AttributeError(name)
    cls = _central_policy(base)
    cls.__name__ = cls.__qualname__ = name
    cls.__module__ = __name__
    globals()[name] = cls
    return cls


def policy_class(algo: str) -> type:
    """The central-critic policy class for ``algo`` (``ppo``/``a2c`` or ``maskable_ppo``)."""
    from . import mappo

    if algo.lower() == "maskable_ppo":
        return mappo.MaskableCentralCriticPolicy
    return mappo.CentralCriticPolicy


def central_critic_vec_env(sb3_env: Any, venv: Any, env: str) -> Any:
    """Append :func:`critic_inputs` of the batched env ``venv`` to every row of ``sb3_env``
    (the feature/shaping wrapper over ``to_sb3(venv)``)."""
    from gymnasium import spaces
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class CentralCriticVecEnv(VecEnvWrapper):
        def __init__(self, inner: Any) -> None:
            self.extra = critic_inputs(venv, env).shape[1] if venv.n_envs else 0
            inner_dim = inner.observation_space.shape[0]
            low = np.concatenate([np.zeros(inner_dim), np.full(self.extra, -np.inf)])
            high = np.concatenate([np.ones(inner_dim), np.full(self.extra, np.inf)])
            space = spaces.Box(low.astype(np.float32), high.astype(np.float32), dtype=np.float32)
            super().__init__(inner, observation_space=space)
            self._last = None

        def reset(self) -> np.ndarray:
            obs = self.venv.reset()
            self._last = critic_inputs(venv, env)
            return np.concatenate([obs, self._last], axis=1)

        def step_wait(self) -> Any:
            obs, rewards, dones, infos = self.venv.step_wait()
            for r in np.flatnonzero(dones):
                term = infos[r]["terminal_observation"]
                infos[r]["terminal_observation"] = np.concatenate([term, self._last[r]])
            self._last = critic_inputs(venv, env)
            return np.concatenate([obs, self._last], axis=1), rewards, dones, infos

        def action_masks(self) -> np.ndarray:
            return self.venv.action_masks()

    return CentralCriticVecEnv(sb3_env)
