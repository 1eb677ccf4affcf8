"""Potential-based reward shaping of the shared search policy's training (the environments are
never changed; rewards reported by evaluation are always the env's own).

Reward shaping (search only; ``shaping: {entropy: w_H, confirm: w_C}``)
    Potential-based (Ng et al. 1999): ``r' = r + gamma * Phi(s') - Phi(s)``, with ``Phi = 0``
    once an episode has ended, so that the shaping terms of any episode sum, discounted, to
    ``-Phi(s_0)``, a constant: the optimal policies are unchanged, only the credit arrives
    earlier. ``Phi(s) = w_H * (1 - mean_c H(P_c)) + w_C * clip(max_c lo_c, 0, lo_+) / lo_+``,
    averaged over the UAVs' own maps: ``H`` the binary entropy in bits (information gathered:
    exploration), ``lo_c`` the log-odds of cell ``c`` and ``lo_+`` that of ``theta_plus``
    (progress of the most advanced cell towards a declaration: confirmation). Zero weights turn
    a term off.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def mean_entropy(prob: np.ndarray) -> np.ndarray:
    """Mean binary entropy (bits) over the trailing axis of probabilities ``(..., C)``."""
    p = np.clip(prob, 1e-12, 1.0 - 1e-12)
    h = -(p * np.log2(p) + (1.0 - p) * np.log2(1.0 - p))
    return h.mean(axis=-1)


def search_potential(
    prob: np.ndarray, entropy_weight: float, confirm_weight: float, theta_plus: float
) -> np.ndarray:
    """The shaping potential of the module docstring.

    Args:
        prob: ``(N, A, C)`` the UAVs' occupancy maps.
        entropy_weight, confirm_weight: ``w_H`` and ``w_C``.
        theta_plus: the declaration threshold.

    Returns:
        ``(N,)`` float64, one potential per episode.
    """
    phi = np.zeros(prob.shape[0])
    if entropy_weight:
        phi += entropy_weight * (1.0 - mean_entropy(prob).mean(axis=1))
    if confirm_weight:
        lo_plus = np.log(theta_plus / (1.0 - theta_plus))
        p = np.clip(prob.max(axis=2), 1e-12, 1.0 - 1e-12)
        lo = np.log(p / (1.0 - p))
        phi += confirm_weight * (np.clip(lo, 0.0, lo_plus) / lo_plus).mean(axis=1)
    return phi


def make_training_vec_env(
    sb3_env: Any,
    features: Any,
    shaping: dict[str, float] | None = None,
    gamma: float = 0.99,
    theta_plus: float = 0.99,
) -> Any:
    """Wrap a :class:`~uavsurv_envs.vector.SharedPolicyVecEnv` (built with ``agent_id=False``)
    with its :class:`~training.features.ObsFeatures` and, for the search env, the
    potential-based shaping."""
    shaping = dict(shaping or {})
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class FeatureShapingVecEnv(VecEnvWrapper):
        """Observation features and potential-based shaping over the shared-policy rows."""

        def __init__(self, venv: Any) -> None:
            from gymnasium import spaces

            space = spaces.Box(0.0, 1.0, (features.dim,), np.float32)  # every feature in [0, 1]
            super().__init__(venv, observation_space=space)
            self.n_uavs = venv.n_uavs
            self.agent_index = np.tile(np.arange(self.n_uavs), venv.n_episodes)
            self.w_h = float(shaping.get("entropy", 0.0))
            self.w_c = float(shaping.get("confirm", 0.0))
            self.w = self.w_h or self.w_c
            self.gamma = float(gamma)
            self._phi = np.zeros(venv.n_episodes)

        def _potential(self, raw: np.ndarray) -> np.ndarray:
            prob = raw.reshape(-1, self.n_uavs, features.raw_dim)[:, :, : features.raw_dim // 5]
            return search_potential(prob, self.w_h, self.w_c, theta_plus)

        def reset(self) -> np.ndarray:
            raw = self.venv.reset()
            if self.w:
                self._phi = self._potential(raw)
            return features(raw, self.agent_index)

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
            raw, rewards, dones, infos = self.venv.step_wait()
            if self.w:
                phi_next = self._potential(raw)
                done_ep = dones.reshape(-1, self.n_uavs)[:, 0]
                target = np.where(done_ep, 0.0, self.gamma * phi_next)
                shaping = np.repeat(target - self._phi, self.n_uavs).astype(np.float32)
                rewards = rewards + shaping
                self._phi = phi_next
            for r in np.flatnonzero(dones):
                info = infos[r]
                term = info["terminal_observation"]
                info["terminal_observation"] = features(term[None], self.agent_index[r : r + 1])[0]
            return features(raw, self.agent_index), rewards, dones, infos

        def action_masks(self) -> np.ndarray:
            return self.venv.action_masks()

    return FeatureShapingVecEnv(sb3_env)
