"""Batched vector environments over the environments' numpy cores, and an SB3 ``VecEnv`` view.

``SearchVectorEnv`` and ``ObservationVectorEnv`` step ``n_envs`` independent episodes of
``uavsurv/search-v0`` / ``uavsurv/observation-v0`` in one numpy call (the same
:class:`~uavsurv_envs.search.core.SearchCore` /
:class:`~uavsurv_envs.multiscale.core.ObservationCore` the ParallelEnvs are a batch of one
of), with automatic reset of finished episodes::

    from uavsurv_envs.vector import SearchVectorEnv

    venv = SearchVectorEnv(n_envs=1024, seed=0, grid_shape=(8, 8), n_uavs=2)
    obs, infos = venv.reset()                         # obs: (N, A, 5, L, W) float32
    obs, rewards, terminated, truncated, infos = venv.step(actions)   # actions: (N, A) int

=====================  ======================================================================
Observations           ``(N, A, *obs_shape)`` float32: every UAV's ParallelEnv observation
                       (search: ``(5, L, W)``; observation: the flat vector; with
                       ``action_mask_in_obs=True`` the vector env still returns the flat
                       ``observation`` part -- the masks are in ``infos["action_mask"]``)
Actions                ``(N, A)`` integers in ``[0, n_actions)`` (5 or 14); an unavailable move
                       leaves the UAV in place, as in the ParallelEnv
Rewards                ``(N,)`` float64, the team reward (every UAV of an episode gets it)
terminated, truncated  ``(N,)`` bool, per episode (the agent set is fixed)
Lost UAVs              (search env, with ``uav_failure_prob``, ``flight_time`` or scheduled
                       failures) a lost UAV keeps its row: its observation is zeros, its
                       action mask allows only stay (0), and ``infos["alive"]`` ``(N, A)`` bool
                       says which UAVs fly; with ``flight_time``, ``infos["battery"]`` ``(N, A)``
                       holds the remaining steps of flight. The SB3 view passes both on in every
                       row's info (``alive``, ``battery``).
=====================  ======================================================================

Auto-reset (same step, as stable-baselines3 does it)
    When episode ``k`` ends in a step, slot ``k`` is reset at once and the returned observation
    is the first of its next episode. The step's ``infos`` (one dict of arrays) then hold, for
    the ``n_done`` finished slots in increasing order: ``done_slots`` ``(n_done,)`` int64,
    ``final_observation`` ``(n_done, A, *obs_shape)``, ``final_info`` (list of the env's
    ``infos[agent]["episode"]`` dicts), ``final_return`` (undiscounted team return) and
    ``final_length``. ``action_mask`` ``(N, A, n_actions)`` int8 and ``episode_seed`` ``(N,)``
    always describe the returned observation.

Seeds (deterministic, per slot)
    With base seed ``s`` (the ``seed`` argument or of :meth:`reset`), the ``i``-th episode
    (``i = 0, 1, ...``) of slot ``k`` is seeded with ``s + k + i * n_envs``: the batch plays the
    seeds ``s, s + 1, s + 2, ...`` in order, round-robin over the slots, and that episode is
    exactly the ParallelEnv's ``reset(seed=s + k + i * n_envs)`` given the same actions.
    ``seed=None`` draws ``s`` from fresh OS entropy. Two runs with base seeds closer than the
    number of episodes they play share episodes; keep evaluation seeds far from training seeds
    (the training scripts use ``10**9`` for evaluation).

Stable-baselines3 view: :class:`SharedPolicyVecEnv` (``to_sb3(venv)``)
    Parameter sharing: each (episode, UAV) pair is one row, ``num_envs = N * A``, row
    ``k * A + i`` is UAV ``i`` of episode ``k``. Observations are flattened to
    ``Box(0, 1, (D,), float32)`` (``D = 5 L W`` for the search env: the 8x8 maps are far below
    the 36x36 that SB3's ``NatureCNN`` accepts, so ``MlpPolicy`` it is); with
    ``agent_id=True`` an ``A``-dim one-hot of the UAV index is appended, which parameter
    sharing needs whenever UAVs can have identical observations (all start at the ground
    station or the root, and share maps). Actions ``Discrete(n_actions)``; rewards are the
    team reward on every row of the episode; at auto-reset each row's info has
    ``terminal_observation`` (that row's flattened last observation), ``TimeLimit.truncated``
    and ``episode_stats`` (the env's episode dict), and the row of UAV 0 alone has ``episode``
    ``{"r", "l", "t"}`` (so SB3's ``ep_rew_mean`` counts each episode once). Action masks:
    ``venv.action_masks()`` ``(N * A, n_actions)`` bool, ``env_method("action_masks")`` (one
    mask per row, the sb3-contrib ``MaskablePPO`` convention) and ``infos[row]["action_mask"]``.
    stable-baselines3 is imported only when the view is built, so this module needs numpy,
    gymnasium and pettingzoo only.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding

from uavsurv_envs._core.names import agent_names
from uavsurv_envs._core.params import MAX_ENVS
from uavsurv_envs._core.validation import MAX_SEED, check_action_array, check_int, check_seed
from uavsurv_envs.multiscale.config import ObservationConfig
from uavsurv_envs.multiscale.core import ObservationCore
from uavsurv_envs.multiscale.quadtree import N_MOVES
from uavsurv_envs.multiscale.views import observation_size
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.core import N_ACTIONS, SearchCore
from uavsurv_envs.search.views import channels

__all__ = [
    "ObservationVectorEnv",
    "SearchVectorEnv",
    "SharedPolicyVecEnv",  # noqa: F822  (built on first access, see __getattr__)
    "make_vector_env",
    "to_sb3",
]

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from uavsurv_envs.multiscale.env import ObservationArguments
    from uavsurv_envs.search.env import SearchArguments


def entropy_seed() -> int:
    """A seed from OS entropy, below 2**31 (what ``seed=None`` stands for)."""
    entropy = np.random.SeedSequence().entropy  # an int when drawn from the OS
    return int(cast(int, entropy) % (2**31))


def _base_seed(seed: int | None) -> int:
    seed = check_seed("seed", seed, MAX_SEED)
    if seed is None:
        return entropy_seed()
    return seed


class _BatchedVectorEnv:
    """Common auto-reset, seeding and bookkeeping over one batched core; subclasses name the
    env's config and core classes (the two cores share their method names and signatures)."""

    env_name: str = ""
    n_actions: int = 0
    config_class: Any = None
    core_class: Any = None

    draw_ahead: int = 1
    """Steps of noise each slot draws at once (the memory estimate counts them)."""

    def __init__(self, n_envs: int = 1, seed: int | None = None, **env_kwargs: Any) -> None:
        if env_kwargs.get("render_mode") is not None:
            raise ValueError(
                f"render_mode is not supported by the vector env, got {env_kwargs['render_mode']!r}"
            )
        n_envs = check_int("n_envs", n_envs, 1, MAX_ENVS)
        self.config = self.config_class.create(**env_kwargs)
        if self.draw_ahead > 1:  # refused before anything of n_envs' size is allocated
            self.config.check_memory(n_envs, draw_ahead=self.draw_ahead)
        else:
            self.config.check_memory(n_envs)
        self.n_envs = n_envs
        self.n_uavs = int(self.config.n_uavs)
        self.possible_agents = agent_names(self.n_uavs)
        self.render_mode: str | None = None
        shape = self._obs_shape(self.config)
        self.single_observation_space = spaces.Box(0.0, 1.0, shape, np.float32)
        self.single_action_space: spaces.Discrete = spaces.Discrete(self.n_actions)
        self.seed_base = _base_seed(seed)
        self.episode_index = np.zeros(self.n_envs, dtype=np.int64)  # episodes started per slot
        self.episode_seed = np.zeros(self.n_envs, dtype=np.int64)
        self.episode_return = np.zeros(self.n_envs, dtype=np.float64)
        self.episode_length = np.zeros(self.n_envs, dtype=np.int64)
        self._needs_reset = True
        self.core = self.core_class(self.config, self.n_envs)

    @staticmethod
    def _obs_shape(config: Any) -> tuple[int, ...]:
        raise NotImplementedError

    def action_masks(self) -> np.ndarray:
        """``(N, A, n_actions)`` int8, 1 where a move is available."""
        return self.core.action_masks()

    def state(self) -> np.ndarray:
        """``(N, ...)`` float32 global state of every episode (the ParallelEnv's ``state()``)."""
        return self.core.state()

    # -- API --------------------------------------------------------------------------------------
    def seeds_of(self, slots: np.ndarray) -> np.ndarray:
        """Seed of the next episode of each slot in ``slots`` (see the module docstring)."""
        return self.seed_base + slots + self.episode_index[slots] * self.n_envs

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Start the first episode of every slot.

        Args:
            seed: new base seed (``None`` keeps the current one and restarts its sequence).

        Returns:
            ``(observations (N, A, *obs_shape), infos)``; infos has ``action_mask`` and
            ``episode_seed``.
        """
        if seed is not None:
            self.seed_base = _base_seed(seed)
        slots = np.arange(self.n_envs)
        self.episode_index[:] = 0
        self._start(slots)
        self._needs_reset = False
        return self.core.observations(), self._infos()

    def _start(self, slots: np.ndarray) -> None:
        seeds = self.seeds_of(slots)
        self.core.reset(slots, [seeding.np_random(int(s))[0] for s in seeds])
        self.episode_seed[slots] = seeds
        self.episode_index[slots] += 1
        self.episode_return[slots] = 0.0
        self.episode_length[slots] = 0

    def _infos(self) -> dict[str, Any]:
        infos = {"action_mask": self.action_masks(), "episode_seed": self.episode_seed.copy()}
        core = self.core
        if getattr(core, "losses_possible", False):
            infos["alive"] = core.alive.copy()
        if getattr(core, "battery", None) is not None:
            infos["battery"] = core.battery.copy()
        return infos

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every episode; finished ones are reset with their next seed (module docstring).

        Args:
            actions: ``(N, A)`` integers in ``[0, n_actions)``.

        Raises:
            ValueError: wrong shape, dtype or range of ``actions``.
            RuntimeError: ``step`` before ``reset``.
        """
        if self._needs_reset:
            raise RuntimeError("call reset() before step()")
        acts = check_action_array(actions, (self.n_envs, self.n_uavs), self.n_actions)
        rewards, terminated, truncated = self.core.step(acts.astype(np.int64, copy=False))
        self.episode_return += rewards
        self.episode_length += 1
        done = terminated | truncated
        obs = self.core.observations()
        if not done.any():
            return obs, rewards, terminated, truncated, self._infos()
        slots = np.flatnonzero(done)
        final_obs = obs[slots].copy()
        final_info = [self.core.episode_stats(int(k)) for k in slots]
        final_return = self.episode_return[slots].copy()
        final_length = self.episode_length[slots].copy()
        self._start(slots)
        obs[slots] = self.core.observations(slots)  # only the restarted episodes changed
        infos = self._infos()
        infos.update(
            done_slots=slots,
            final_observation=final_obs,
            final_info=final_info,
            final_return=final_return,
            final_length=final_length,
        )
        return obs, rewards, terminated, truncated, infos

    def close(self) -> None:
        """Nothing to release (kept for API symmetry)."""


class SearchVectorEnv(_BatchedVectorEnv):
    """``n_envs`` cooperative-search episodes (``uavsurv/search-v0``) stepped together.

    Args:
        n_envs: number of episodes (slots) in the batch, 1 to 2**20; their arrays must fit the
            memory budget (:mod:`uavsurv_envs._core.params`), checked before allocating.
        seed: base seed (module docstring), ``None`` for OS entropy.
        **env_kwargs: the ParallelEnv's arguments (validated by :class:`SearchConfig`; rendering
            is not supported here).
    """

    env_name = "search"
    n_actions = N_ACTIONS
    config_class = SearchConfig
    core_class = SearchCore

    def __init__(
        self, n_envs: int = 1, seed: int | None = None, **env_kwargs: Unpack[SearchArguments]
    ) -> None:
        super().__init__(n_envs, seed, **env_kwargs)

    @staticmethod
    def _obs_shape(config: Any) -> tuple[int, ...]:
        return (len(channels(config)), *config.grid_shape)


class ObservationVectorEnv(_BatchedVectorEnv):
    """``n_envs`` multi-scale observation episodes (``uavsurv/observation-v0``) stepped together.

    Arguments as :class:`SearchVectorEnv`'s; ``**env_kwargs`` are the observation ParallelEnv's
    (validated by :class:`ObservationConfig`).
    """

    env_name = "observation"
    n_actions = N_MOVES
    config_class = ObservationConfig
    core_class = ObservationCore

    draw_ahead = 16

    def __init__(
        self, n_envs: int = 1, seed: int | None = None, **env_kwargs: Unpack[ObservationArguments]
    ) -> None:
        super().__init__(n_envs, seed, **env_kwargs)
        # Every episode gets a new generator at its reset, so each slot may draw its step noise
        # for several steps at once (the same numbers, fewer generator calls).
        self.core.draw_ahead(self.draw_ahead)

    @staticmethod
    def _obs_shape(config: Any) -> tuple[int, ...]:
        return (observation_size(config),)


VECTOR_ENVS: dict[str, type[SearchVectorEnv] | type[ObservationVectorEnv]] = {
    "search": SearchVectorEnv,
    "observation": ObservationVectorEnv,
}


def make_vector_env(
    env: str, n_envs: int = 1, seed: int | None = None, **env_kwargs: Any
) -> SearchVectorEnv | ObservationVectorEnv:
    """Build the vector env of ``env`` (``"search"`` or ``"observation"``)."""
    if env not in VECTOR_ENVS:
        raise ValueError(f"env must be one of {sorted(VECTOR_ENVS)}, got {env!r}")
    return VECTOR_ENVS[env](n_envs=n_envs, seed=seed, **env_kwargs)


# --------------------------------------------------------------------------- SB3 view


@functools.cache
def _shared_policy_vec_env_class() -> type:
    """Define the SB3 view on first use, so that importing this module needs no SB3."""
    from stable_baselines3.common.vec_env import VecEnv

    class SharedPolicyVecEnv(VecEnv):
        """Parameter-sharing SB3 ``VecEnv``: one row per (episode, UAV); see module docstring.

        Args:
            venv: a :class:`SearchVectorEnv` or :class:`ObservationVectorEnv`.
            agent_id: append a one-hot of the UAV index to every row's observation.
        """

        def __init__(self, venv: _BatchedVectorEnv, agent_id: bool = False) -> None:
            self.venv = venv
            self.agent_id = bool(agent_id)
            self.n_episodes, self.n_uavs = venv.n_envs, venv.n_uavs
            n_rows = self.n_episodes * self.n_uavs
            self._obs_dim = int(np.prod(venv.single_observation_space.shape))
            dim = self._obs_dim + (self.n_uavs if self.agent_id else 0)
            obs_space = spaces.Box(0.0, 1.0, (dim,), np.float32)
            self._actions: np.ndarray | None = None
            self._onehot = np.tile(np.eye(self.n_uavs, dtype=np.float32), (self.n_episodes, 1))
            self._t0 = time.perf_counter()
            super().__init__(n_rows, obs_space, spaces.Discrete(venv.n_actions))

        # -- helpers ----------------------------------------------------------------------------
        def _rows(self, obs: np.ndarray) -> np.ndarray:
            flat = obs.reshape(-1, self._obs_dim)
            if self.agent_id:
                onehot = self._onehot[: flat.shape[0]]
                return np.concatenate([flat, onehot], axis=1)
            return np.ascontiguousarray(flat, dtype=np.float32)

        def action_masks(self) -> np.ndarray:
            """``(N * A, n_actions)`` bool masks of the current rows."""
            return self.venv.action_masks().reshape(self.num_envs, -1).astype(bool)

        # -- VecEnv API -------------------------------------------------------------------------
        def reset(self) -> np.ndarray:
            seed = self._seeds[0]
            obs, _ = self.venv.reset(seed=seed)
            self._reset_seeds()
            self._reset_options()
            masks = self.action_masks()
            self.reset_infos = [{"action_mask": masks[r]} for r in range(self.num_envs)]
            return self._rows(obs)

        def step_async(self, actions: np.ndarray) -> None:
            """Take one action per row; floats are accepted only if they are whole numbers
            (``4.0``), anything else (``4.9``) is refused rather than truncated."""
            acts = np.asarray(actions)
            if acts.size != self.num_envs:
                raise ValueError(
                    f"actions must hold one action per row ({self.num_envs}), got shape "
                    f"{acts.shape}"
                )
            if acts.dtype.kind == "f":
                bad = ~np.isfinite(acts) | (acts != np.round(acts))
                if bad.any():
                    raise ValueError(
                        "actions must be integers in [0, "
                        f"{self.venv.n_actions - 1}], got {acts[bad].reshape(-1)[:5].tolist()}"
                    )
                acts = acts.astype(np.int64)
            elif acts.dtype.kind not in "iu":
                raise ValueError(f"actions must be integers, got dtype {acts.dtype}")
            self._actions = acts.reshape(self.n_episodes, self.n_uavs)

        def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict]]:
            assert self._actions is not None, "step_async must be called before step_wait"
            obs, rewards, terminated, truncated, infos = self.venv.step(
                self._actions.astype(np.int64, copy=False)
            )
            self._actions = None
            a = self.n_uavs
            rows_rew = np.repeat(rewards.astype(np.float32), a)
            rows_done = np.repeat(terminated | truncated, a)
            masks = infos["action_mask"].reshape(self.num_envs, -1).astype(bool)
            row_infos: list[dict[str, Any]] = [
                {"action_mask": masks[r]} for r in range(self.num_envs)
            ]
            for key in ("alive", "battery"):  # the loss features' per-UAV values
                if key in infos:
                    for r, value in enumerate(infos[key].reshape(-1).tolist()):
                        row_infos[r][key] = value
            if "done_slots" in infos:
                final = self._rows(infos["final_observation"])  # (n_done * A, D)
                now = time.perf_counter() - self._t0
                for j, k in enumerate(infos["done_slots"].tolist()):
                    time_limit = bool(truncated[k] and not terminated[k])
                    stats = infos["final_info"][j]
                    for i in range(a):
                        info = row_infos[k * a + i]
                        info["terminal_observation"] = final[j * a + i]
                        info["TimeLimit.truncated"] = time_limit
                        info["episode_stats"] = stats
                    row_infos[k * a]["episode"] = {
                        "r": float(infos["final_return"][j]),
                        "l": int(infos["final_length"][j]),
                        "t": round(now, 6),
                    }
            return self._rows(obs), rows_rew, rows_done, row_infos

        def close(self) -> None:
            self.venv.close()

        def _indices(self, indices: Any) -> list[int]:
            if indices is None:
                return list(range(self.num_envs))
            if isinstance(indices, (int, np.integer)):
                return [int(indices)]
            return [int(i) for i in indices]

        def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
            """The vector env's attribute, once per row (``action_masks``: per-row masks)."""
            idx = self._indices(indices)
            if attr_name == "action_masks":
                masks = self.action_masks()
                return [masks[i] for i in idx]
            value = getattr(self.venv, attr_name)
            return [value] * len(idx)

        def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
            """Set an attribute of the vector env (shared by every row)."""
            setattr(self.venv, attr_name, value)

        def env_method(
            self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any
        ) -> list[Any]:
            """Call a vector-env method once and return its result per row;
            ``action_masks`` returns each row's own mask."""
            idx = self._indices(indices)
            if method_name == "action_masks":
                masks = self.action_masks()
                return [masks[i] for i in idx]
            result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
            return [result] * len(idx)

        def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
            return [False] * len(self._indices(indices))

        def get_images(self) -> Sequence[np.ndarray | None]:
            return [None] * self.num_envs

    return SharedPolicyVecEnv


def to_sb3(venv: _BatchedVectorEnv, agent_id: bool = False) -> Any:
    """The parameter-sharing stable-baselines3 ``VecEnv`` view of ``venv`` (module docstring)."""
    return _shared_policy_vec_env_class()(venv, agent_id=agent_id)


def __getattr__(name: str) -> Any:
    if name == "SharedPolicyVecEnv":
        return _shared_policy_vec_env_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
