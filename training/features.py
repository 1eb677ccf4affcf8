"""Training-side observation features and reward shaping (the environments are never changed).

Both are pure functions of what the ParallelEnv gives each UAV (its observation and its index),
so a trained model sees the same inputs in training (over the batched vector env) and in
evaluation (over the ParallelEnv, :mod:`training.policy`).

Observation features of the shared policy (``obs_features`` in the run config)
    * ``"flat"``: the UAV's observation flattened, then (``agent_id``) a one-hot of its index.
    * ``"ego"`` (search only): the UAV's maps re-centred on its own cell. For an ``L x W`` grid
      the window is ``(2L - 1) x (2W - 1)``, so the whole grid is always inside; the channels
      are the occupancy map P, the linked teammates, the staleness, the ground-station cell and
      an inside-the-grid indicator (0 beyond the border, where the other channels are 0 too).
      Then the own cell ``(row / (L - 1), col / (W - 1))`` and the one-hot index. An MLP learns
      "the cell under me looks occupied: stay" or "unvisited cells lie west" far more easily in
      this frame than from a one-hot position channel and an absolute map.

    Why the agent index: UAVs that start in the same cell (the ground station, the root) with
    merged maps have identical observations; a shared deterministic policy would move them as
    one forever.

Reward shaping (search only; ``shaping: {entropy: w_H, confirm: w_C}``)
    Potential-based (Ng et al. 1999): ``r' = r + gamma * Phi(s') - Phi(s)``, with ``Phi = 0``
    once an episode has ended, so that the shaping terms of any episode sum, discounted, to
    ``-Phi(s_0)``, a constant: the optimal policies are unchanged, only the credit arrives
    earlier. ``Phi(s) = w_H * (1 - mean_c H(P_c)) + w_C * clip(max_c lo_c, 0, lo_+) / lo_+``,
    averaged over the UAVs' own maps: ``H`` the binary entropy in bits (information gathered:
    exploration), ``lo_c`` the log-odds of cell ``c`` and ``lo_+`` that of ``theta_plus``
    (progress of the most advanced cell towards a declaration: confirmation). Zero weights turn
    a term off. Rewards reported by evaluation are always the env's own.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs.search.views import (
    BELIEF,
    GROUND_STATION_CELL,
    N_CHANNELS,
    POSITION,
    STALENESS,
    TEAMMATES,
)

FEATURES = ("flat", "ego")
# The ego window's channels: P, teammates, staleness, ground station, inside the grid (the
# position channel's slot, see ObsFeatures._ego).
EGO_CHANNELS = [BELIEF, TEAMMATES, STALENESS, GROUND_STATION_CELL, POSITION]


class ObsFeatures:
    """Map per-UAV observations to the shared policy's input vectors.

    Args:
        env: ``"search"`` or ``"observation"``.
        obs_shape: one UAV's observation shape (``(5, L, W)`` or ``(D,)``).
        n_uavs: A.
        kind: ``"flat"`` or ``"ego"``.
        agent_id: append the one-hot UAV index.
    """

    def __init__(
        self, env: str, obs_shape: tuple[int, ...], n_uavs: int, kind: str, agent_id: bool
    ) -> None:
        if kind not in FEATURES:
            raise ValueError(f"obs_features must be one of {FEATURES}, got {kind!r}")
        if kind == "ego" and env != "search":
            raise ValueError(f"obs_features='ego' is for the search env only, not {env!r}")
        self.env, self.kind, self.agent_id = env, kind, bool(agent_id)
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.n_uavs = int(n_uavs)
        self.raw_dim = int(np.prod(self.obs_shape))
        if kind == "ego":
            n_channels, rows, cols = self.obs_shape
            self._n_channels = n_channels  # 5, more with the env's extra channels
            self._ego_channels = EGO_CHANNELS + list(range(N_CHANNELS, n_channels))
            self._rows, self._cols = rows, cols
            self._wr, self._wc = 2 * rows - 1, 2 * cols - 1
            self._ar = np.arange(self._wr)[None, None, :, None]
            self._ac = np.arange(self._wc)[None, None, None, :]
            self._ch = np.arange(n_channels)[None, :, None, None]
            self.dim = n_channels * self._wr * self._wc + 2
        else:
            self.dim = self.raw_dim
        self.dim += self.n_uavs if self.agent_id else 0

    def __call__(self, raw: np.ndarray, agent_index: np.ndarray) -> np.ndarray:
        """Features of ``M`` UAV observations.

        Args:
            raw: ``(M, *obs_shape)`` or ``(M, raw_dim)`` observations.
            agent_index: ``(M,)`` index of the UAV each row belongs to.

        Returns:
            ``(M, dim)`` float32.
        """
        raw = np.asarray(raw, dtype=np.float32).reshape(-1, self.raw_dim)
        m = raw.shape[0]
        parts = [self._ego(raw) if self.kind == "ego" else raw]
        if self.agent_id:
            onehot = np.zeros((m, self.n_uavs), dtype=np.float32)
            onehot[np.arange(m), np.asarray(agent_index, dtype=np.int64)] = 1.0
            parts.append(onehot)
        return np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]

    def _ego(self, raw: np.ndarray) -> np.ndarray:
        m = raw.shape[0]
        rows, cols = self._rows, self._cols
        maps = raw.reshape(m, self._n_channels, rows, cols)
        pos = maps[:, POSITION].reshape(m, -1).argmax(axis=1)
        r, c = np.divmod(pos, cols)
        # Grid placed at offset (L-1, W-1) of a zero canvas; the position channel, no longer
        # needed in the UAV's own frame, becomes "inside the grid".
        canvas = np.zeros((m, self._n_channels, 3 * rows - 2, 3 * cols - 2), dtype=np.float32)
        inner = canvas[:, :, rows - 1 : 2 * rows - 1, cols - 1 : 2 * cols - 1]
        inner[:] = maps
        inner[:, POSITION] = 1.0
        idx_r = r[:, None, None, None] + self._ar
        idx_c = c[:, None, None, None] + self._ac
        window = canvas[np.arange(m)[:, None, None, None], self._ch, idx_r, idx_c]
        window = window[:, self._ego_channels]
        own = np.stack([r / max(rows - 1, 1), c / max(cols - 1, 1)], axis=1).astype(np.float32)
        return np.concatenate([window.reshape(m, -1), own], axis=1)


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
    features: ObsFeatures,
    shaping: dict[str, float] | None = None,
    gamma: float = 0.99,
    theta_plus: float = 0.99,
) -> Any:
    """Wrap a :class:`~uavsurv_envs.vector.SharedPolicyVecEnv` (built with ``agent_id=False``)
    with :class:`ObsFeatures` and, for the search env, the potential-based shaping."""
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
