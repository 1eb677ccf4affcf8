"""Single-agent centralized coordinators: one Gymnasium agent moves every UAV at once.

==================================  ==========================================================
Ids                                 ``uavsurv/SearchCoordinator-v0``,
                                    ``uavsurv/ObservationCoordinator-v0`` (the old
                                    ``uavsurv_envs/...`` ids are aliases)
Creation                            ``gymnasium.make(id, **env_kwargs)`` (the kwargs are the
                                    ParallelEnv's, passed through unchanged)
Actions                             ``MultiDiscrete([n_actions] * A)``: entry ``i`` is the move
                                    of ``uav_i`` (5 search moves, 14 quad-tree moves)
Reward                              the team reward of the ParallelEnv step
terminated / truncated              the ParallelEnv's (all agents end together)
==================================  ==========================================================

Both wrap the PettingZoo ``ParallelEnv`` (:class:`~uavsurv_envs.search.env.CooperativeSearchEnv`,
:class:`~uavsurv_envs.multiscale.env.MultiScaleObservationEnv`); there is no copy of the dynamics,
so a coordinator episode is the ParallelEnv episode of the same seed and moves. The wrapped env
is ``env.unwrapped.parallel_env``.

Observations: the global picture at the ground station
    * Search: ``Box(0, 1, (A + 2H + 1, L, W), float32)``, the ParallelEnv's ``state()`` without
      the true-target channel (even with ``state_targets=True``): one position channel per UAV,
      the occupancy map and the staleness of every holder (UAVs, then the ground station if
      any), the ground-station cell. A centralized coordinator is assumed to receive every
      UAV's map.
    * Observation: ``Box(0, 1, (1 + 18 A + 4 B,), float32)``: ``t / E``; per UAV its node
      features (normalised depth, FOV centre x, y, resolution) and its 14-move action mask;
      the ground station's picture of every target (known, last measured x, y, age), as in the
      ParallelEnv's ``state()`` but without the true target states.

Invalid moves
    As in the ParallelEnv, a move that is not available (off the grid, beyond the tree) leaves
    that UAV in place; it is not an error. Masks: ``info["action_mask"]``, a tuple of ``A``
    int8 arrays ``(n_actions,)`` (each UAV's ParallelEnv mask; the form
    ``env.action_space.sample(mask=info["action_mask"])`` takes), and :meth:`action_masks`,
    the flat ``(A * n_actions,)`` bool concatenation that sb3-contrib's ``MaskablePPO``
    expects for ``MultiDiscrete``.

Infos
    ``action_mask``, ``agent_infos`` (the ParallelEnv's per-agent infos) and, on the last step,
    ``episode_stats`` (the ParallelEnv's ``infos[agent]["episode"]``; not ``episode``, which
    Gymnasium's and SB3's monitors write).

Batched: ``gymnasium.make_vec(id, num_envs=N, **env_kwargs)``
    The registered ``vector_entry_point`` (the default ``vectorization_mode`` of ``make_vec``
    for these ids): :class:`SearchCoordinatorVectorEnv` / :class:`ObservationCoordinatorVectorEnv`,
    a ``gymnasium.vector.VectorEnv`` stepping the ``N`` episodes in one call of the batched
    core, with ``AutoresetMode.SAME_STEP`` (``final_obs`` / ``final_info`` in the infos) and
    seeds ``s + k`` for slot ``k`` as ``SyncVectorEnv`` (documentation:
    :class:`_CoordinatorVectorEnv`). ``vectorization_mode="sync"`` still builds a
    ``SyncVectorEnv`` of single coordinators.

Version history
    v0: initial release; ``vector_entry_point`` added in 0.3.1 (``make_vec`` built a
    ``SyncVectorEnv`` before).
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from uavsurv_envs._core import validation
from uavsurv_envs.multiscale.core import OWN_FEATURES, TARGET_FEATURES
from uavsurv_envs.multiscale.env import MultiScaleObservationEnv
from uavsurv_envs.multiscale.quadtree import N_MOVES
from uavsurv_envs.search.env import CooperativeSearchEnv
from uavsurv_envs.search.views import state_channels

__all__ = [
    "ObservationCoordinatorEnv",
    "ObservationCoordinatorVectorEnv",
    "SearchCoordinatorEnv",
    "SearchCoordinatorVectorEnv",
    "observation_coordinator_batch",
    "observation_coordinator_obs",
    "search_coordinator_batch",
    "search_coordinator_obs",
]


def search_coordinator_batch(state: np.ndarray, state_targets: bool) -> np.ndarray:
    """The search coordinator's observations of ``N`` episodes from their ``(N, S, L, W)``
    states: the state without the true-target channel (the one definition of the layout)."""
    if state_targets:
        state = state[:, :-1]
    return np.ascontiguousarray(state, dtype=np.float32)


def observation_coordinator_batch(
    state: np.ndarray, masks: np.ndarray, n_uavs: int, n_targets: int
) -> np.ndarray:
    """The observation coordinator's observations of ``N`` episodes from their ``(N, D)`` states
    and ``(N, A, 14)`` action masks: ``t / E``, per UAV its node features and mask, the ground
    station's picture (the one definition of the layout)."""
    n = state.shape[0]
    own = state[:, 1 : 1 + OWN_FEATURES * n_uavs].reshape(n, n_uavs, OWN_FEATURES)
    per_uav = np.concatenate([own, masks.astype(np.float32)], axis=2).reshape(n, -1)
    picture = state[:, state.shape[1] - TARGET_FEATURES * n_targets :]
    return np.concatenate([state[:, :1], per_uav, picture], axis=1).astype(np.float32)


def search_coordinator_obs(env: CooperativeSearchEnv) -> np.ndarray:
    """The search coordinator's observation of a (reset) search ParallelEnv.

    Returns:
        ``(A + 2H + 1, L, W)`` float32: ``env.state()`` without the true-target channel.
    """
    return search_coordinator_batch(env.state()[None], env.config.state_targets)[0]


def observation_coordinator_obs(
    env: MultiScaleObservationEnv, infos: dict[str, dict[str, Any]]
) -> np.ndarray:
    """The observation coordinator's observation of an observation ParallelEnv.

    Args:
        env: the ParallelEnv (after ``reset``/``step``).
        infos: the infos it returned last (for the action masks).

    Returns:
        ``(1 + 18 A + 4 B,)`` float32 (layout in the module docstring).
    """
    cfg = env.config
    masks = np.stack([infos[agent]["action_mask"] for agent in env.possible_agents])
    return observation_coordinator_batch(env.state()[None], masks[None], cfg.n_uavs, cfg.n_targets)[
        0
    ]


class _Coordinator(gymnasium.Env):
    """A single agent choosing the moves of all UAVs of a wrapped ParallelEnv."""

    metadata: dict[str, Any] = {  # noqa: RUF012  (declared so by gymnasium's Env)
        "render_modes": ["human", "rgb_array"],
        "render_fps": 5,
    }
    parallel_env: Any

    def __init__(self, parallel_env: Any, n_actions: int) -> None:
        self.parallel_env = parallel_env
        self.render_mode = parallel_env.render_mode
        self.agents = list(parallel_env.possible_agents)
        self.n_uavs = len(self.agents)
        self.n_actions = n_actions
        self.action_space = spaces.MultiDiscrete(np.full(self.n_uavs, n_actions, dtype=np.int64))
        self._masks = np.ones((self.n_uavs, n_actions), dtype=np.int8)

    def _observe(self, infos: dict[str, dict[str, Any]]) -> np.ndarray:
        raise NotImplementedError

    def _info(self, infos: dict[str, dict[str, Any]], done: bool = False) -> dict[str, Any]:
        # A lost UAV (search env) has no info any more: it may only stay (action 0).
        stay = np.eye(self.n_actions, dtype=np.int8)[0]
        self._masks = np.stack(
            [np.asarray(infos[a]["action_mask"]) if a in infos else stay for a in self.agents]
        )
        # One int8 mask per UAV, as MultiDiscrete.sample(mask=...) takes them.
        masks = tuple(row.astype(np.int8) for row in self._masks)
        info: dict[str, Any] = {"action_mask": masks, "agent_infos": infos}
        episode = next((i["episode"] for i in infos.values() if "episode" in i), None)
        if episode is None and done:  # info_format="arrays" (the default): not in the infos
            episode = self.parallel_env.last_episode
        if episode is not None:
            info["episode_stats"] = episode
        return info

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset the ParallelEnv with ``seed`` (its generator continues when ``seed`` is None)."""
        super().reset(seed=seed)
        _, infos = self.parallel_env.reset(seed=seed, options=options)
        return self._observe(infos), self._info(infos)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Move every UAV by its entry of ``action`` (``MultiDiscrete``).

        Raises:
            ValueError: ``action`` does not have one integer in ``[0, n_actions)`` per UAV.
        """
        act = np.asarray(action)
        if act.shape != (self.n_uavs,) or act.dtype.kind not in "iu":
            raise ValueError(
                f"action must be {self.n_uavs} integers in [0, {self.n_actions - 1}], "
                f"got {action!r}"
            )
        live = set(self.parallel_env.agents)  # a lost UAV's entry is ignored
        _, rewards, _, truncs, infos = self.parallel_env.step(
            {agent: int(act[i]) for i, agent in enumerate(self.agents) if agent in live}
        )
        obs = self._observe(infos)
        done = not self.parallel_env.agents
        truncated = done and any(truncs.values())
        reward = float(next(iter(rewards.values()))) if rewards else 0.0  # the team reward
        return obs, reward, done and not truncated, truncated, self._info(infos, done)

    def action_masks(self) -> np.ndarray:
        """``(A * n_actions,)`` bool: the UAVs' masks concatenated (``MaskablePPO`` layout)."""
        return self._masks.reshape(-1).astype(bool)

    def state(self) -> np.ndarray:
        """The wrapped ParallelEnv's ``state()``."""
        return self.parallel_env.state()

    def render(self) -> np.ndarray | None:  # type: ignore[override]  # gymnasium's: a TypeVar
        """The ParallelEnv's frame."""
        return self.parallel_env.render()

    def close(self) -> None:
        self.parallel_env.close()


class SearchCoordinatorEnv(_Coordinator):
    """Centralized coordinator of ``uavsurv/search-v0`` (documentation: module docstring).

    Args:
        **env_kwargs: arguments of :class:`~uavsurv_envs.search.env.CooperativeSearchEnv`.
    """

    def __init__(self, **env_kwargs: Any) -> None:
        env = CooperativeSearchEnv(**env_kwargs)
        super().__init__(env, env.action_space(env.possible_agents[0]).n)
        rows, cols = env.config.grid_shape
        self.observation_space = spaces.Box(
            0.0, 1.0, (self.channels(env.config), rows, cols), np.float32
        )

    @staticmethod
    def channels(config: Any) -> int:
        """Channels of the observation: the state's without the true-target one."""
        return state_channels(config) - int(config.state_targets)

    def _observe(self, infos: dict[str, dict[str, Any]]) -> np.ndarray:
        return search_coordinator_obs(self.parallel_env)


class ObservationCoordinatorEnv(_Coordinator):
    """Centralized coordinator of ``uavsurv/observation-v0`` (documentation: module docstring).

    Args:
        **env_kwargs: arguments of :class:`~uavsurv_envs.multiscale.env.MultiScaleObservationEnv`.
    """

    def __init__(self, **env_kwargs: Any) -> None:
        env = MultiScaleObservationEnv(**env_kwargs)
        super().__init__(env, env.action_space(env.possible_agents[0]).n)
        self.observation_space = spaces.Box(0.0, 1.0, (self.size(env.config),), np.float32)

    @staticmethod
    def size(config: Any) -> int:
        """Length of the observation (layout in the module docstring)."""
        return 1 + (OWN_FEATURES + N_MOVES) * config.n_uavs + TARGET_FEATURES * config.n_targets

    def _observe(self, infos: dict[str, dict[str, Any]]) -> np.ndarray:
        return observation_coordinator_obs(self.parallel_env, infos)


# --------------------------------------------------------------------------- vector coordinators


class _CoordinatorVectorEnv(gymnasium.vector.VectorEnv):
    """``num_envs`` coordinator episodes stepped together on the batched core (the vector env of
    :mod:`uavsurv_envs.vector`); what ``gymnasium.make_vec(id, num_envs)`` builds.

    Spaces: ``single_observation_space`` / ``single_action_space`` are the coordinator's
    (``Box``, ``MultiDiscrete([n_actions] * A)``); ``observation_space`` / ``action_space``
    their batches (``(N, *obs_shape)`` float32, ``(N, A)`` int64). Rewards ``(N,)`` float64,
    terminated / truncated ``(N,)`` bool.

    Auto-reset: ``metadata["autoreset_mode"]`` is ``AutoresetMode.SAME_STEP``. When episode
    ``k`` ends in a step, it is reset in that step: the returned observation is the first of
    its next episode; ``infos["final_obs"]`` (an object array of ``N``, None where no episode
    ended; ``infos["_final_obs"]`` marks where one did) holds the last observation, and
    ``infos["final_info"]`` (with ``infos["_final_info"]``) holds ``episode_stats`` (the
    ParallelEnv's episode dict, an object array), ``final_return`` and ``final_length``.
    Every step's infos have ``action_mask`` ``(N, A, n_actions)`` int8 and ``episode_seed``
    ``(N,)`` of the returned observation (and ``alive``, ``battery`` with those missions).

    Seeds: ``reset(seed=s)`` seeds the episodes ``s + k + i * N`` (the ``i``-th episode of slot
    ``k``; its first is ``s + k``, the seed ``SyncVectorEnv`` gives sub-env ``k``), each
    exactly the single coordinator's ``reset(seed=s + k + i * N)`` given the same actions.
    ``reset()`` without a seed starts every slot's next episode of that sequence (the first
    one draws ``s`` from OS entropy). A list of seeds and ``options`` are not supported.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012  (declared so by gymnasium's VectorEnv)
        "autoreset_mode": gymnasium.vector.AutoresetMode.SAME_STEP,
        "render_modes": [],
    }
    env_name = ""
    single_env_class: Any = None

    def __init__(self, num_envs: int = 1, **env_kwargs: Any) -> None:
        from uavsurv_envs.vector import make_vector_env

        self.batch = make_vector_env(self.env_name, n_envs=num_envs, **env_kwargs)
        self.num_envs = self.batch.n_envs
        self.n_uavs = self.batch.n_uavs
        self.n_actions = self.batch.n_actions
        self.render_mode = None
        self.single_observation_space = self._single_observation_space(self.batch.config)
        self.single_action_space = spaces.MultiDiscrete(
            np.full(self.n_uavs, self.n_actions, dtype=np.int64)
        )
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, self.num_envs
        )
        self.action_space = gymnasium.vector.utils.batch_space(
            self.single_action_space, self.num_envs
        )
        self._started = False

    @staticmethod
    def _single_observation_space(config: Any) -> spaces.Box:
        raise NotImplementedError

    def _observe(self) -> np.ndarray:
        raise NotImplementedError

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode in every slot (seeds: class docstring)."""
        if options:
            raise ValueError(f"options are not supported by the vector coordinator, got {options}")
        if seed is not None and not isinstance(seed, (int, np.integer)):
            raise ValueError(
                "seed must be an int or None (slot k plays the seeds s + k + i * num_envs), got "
                f"{type(seed).__name__}"
            )
        b = self.batch
        if seed is not None:
            b.reset(seed=int(seed))  # episode i = 0 of every slot, from the new base seed
        else:
            b._start(np.arange(self.num_envs))  # the next episode of every slot
            b._needs_reset = False
        self._started = True
        return self._observe(), b._infos()

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every episode with its row of ``actions`` ``(N, A)``; finished episodes are reset
        in the same step (class docstring)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        b = self.batch
        acts = validation.check_action_array(actions, (self.num_envs, self.n_uavs), self.n_actions)
        rewards, terminated, truncated = b.core.step(acts.astype(np.int64, copy=False))
        b.episode_return += rewards
        b.episode_length += 1
        done = terminated | truncated
        obs = self._observe()
        if not done.any():
            return obs, rewards, terminated, truncated, b._infos()
        slots = np.flatnonzero(done)
        final_obs = np.full(self.num_envs, None, dtype=object)
        stats = np.full(self.num_envs, None, dtype=object)
        for k in slots.tolist():
            final_obs[k] = obs[k].copy()
            stats[k] = b.core.episode_stats(k)
        final_info = {
            "episode_stats": stats,
            "_episode_stats": done.copy(),
            "final_return": np.where(done, b.episode_return, 0.0),
            "_final_return": done.copy(),
            "final_length": np.where(done, b.episode_length, 0),
            "_final_length": done.copy(),
        }
        b._start(slots)
        obs = self._observe()
        infos = b._infos()
        infos.update(final_obs=final_obs, _final_obs=done.copy(), final_info=final_info,
                     _final_info=done.copy())  # fmt: skip
        return obs, rewards, terminated, truncated, infos

    def action_masks(self) -> np.ndarray:
        """``(N, A * n_actions)`` bool: each episode's UAV masks concatenated (the single
        coordinator's ``action_masks()`` per row)."""
        return self.batch.action_masks().reshape(self.num_envs, -1).astype(bool)

    def close_extras(self, **kwargs: Any) -> None:
        self.batch.close()


class SearchCoordinatorVectorEnv(_CoordinatorVectorEnv):
    """``num_envs`` :class:`SearchCoordinatorEnv` episodes on the batched search core
    (``gymnasium.make_vec("uavsurv/SearchCoordinator-v0", num_envs)``; documentation:
    :class:`_CoordinatorVectorEnv`).

    Args:
        num_envs: number of episodes stepped together.
        **env_kwargs: arguments of the search ParallelEnv (rendering is not supported).
    """

    env_name = "search"

    @staticmethod
    def _single_observation_space(config: Any) -> spaces.Box:
        core_channels = SearchCoordinatorEnv.channels(config)
        return spaces.Box(0.0, 1.0, (core_channels, *config.grid_shape), np.float32)

    def _observe(self) -> np.ndarray:
        return search_coordinator_batch(self.batch.state(), self.batch.config.state_targets)


class ObservationCoordinatorVectorEnv(_CoordinatorVectorEnv):
    """``num_envs`` :class:`ObservationCoordinatorEnv` episodes on the batched observation core
    (``gymnasium.make_vec("uavsurv/ObservationCoordinator-v0", num_envs)``); arguments as
    :class:`SearchCoordinatorVectorEnv`'s, ``**env_kwargs`` those of the observation env."""

    env_name = "observation"

    @staticmethod
    def _single_observation_space(config: Any) -> spaces.Box:
        return spaces.Box(0.0, 1.0, (ObservationCoordinatorEnv.size(config),), np.float32)

    def _observe(self) -> np.ndarray:
        cfg = self.batch.config
        return observation_coordinator_batch(
            self.batch.state(), self.batch.action_masks(), cfg.n_uavs, cfg.n_targets
        )
