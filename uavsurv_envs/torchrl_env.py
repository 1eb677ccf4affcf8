"""TorchRL view of the batched vector envs: ``n_envs`` episodes as one ``EnvBase`` of batch size
``[n_envs]``.

``SearchTorchRLEnv`` and ``ObservationTorchRLEnv`` wrap :class:`~uavsurv_envs.vector.
SearchVectorEnv` / :class:`~uavsurv_envs.vector.ObservationVectorEnv` (one numpy call steps
every episode; nothing is stepped in Python per episode or per UAV)::

    from uavsurv_envs.torchrl_env import SearchTorchRLEnv
    from torchrl.envs.utils import check_env_specs

    env = SearchTorchRLEnv(n_envs=512, seed=0, grid_shape=(8, 8), n_uavs=2)
    check_env_specs(env)
    td = env.reset()
    td["agents", "action"] = policy(td)                # (N, A) int64
    td, td_next = env.step_and_maybe_reset(td)

This module imports torch, tensordict and torchrl (the ``torchrl`` extra); nothing else in
:mod:`uavsurv_envs` imports it, so the core install needs no torch.

======================================  ==========================================================
``("agents", "observation")``           ``(N, A, *obs_shape)`` float32 in [0, 1], every UAV's
                                        ParallelEnv observation (search ``(K, L, W)``,
                                        observation the flat vector)
``("agents", "action_mask")``           ``(N, A, n_actions)`` bool, the moves the env accepts
``("agents", "action")``                ``(N, A)`` int64, ``Categorical(n_actions)``; a move
                                        outside the mask leaves the UAV in place (as in the
                                        ParallelEnv; sample with ``MaskedCategorical``)
``("agents", "reward")``                ``(N, A, 1)`` float32, the team reward on every UAV
``("agents", "done" | "terminated" |    ``(N, A, 1)`` bool, the episode's flags on every UAV
"truncated")``                          (the agent set is fixed; a lost UAV keeps its row)
``"done"``, ``"terminated"``,           ``(N, 1)`` bool, per episode
``"truncated"``
``"state"``                             ``(N, *state_shape)`` float32, the ParallelEnv's
                                        ``state()`` (for a central critic)
``"episode_seed"``                      ``(N,)`` int64, the seed of the episode the row belongs to
======================================  ==========================================================

Auto-reset (what TorchRL's collectors and ``step_and_maybe_reset`` expect)
    The vector env restarts a finished episode in the same step. This view returns, in the
    step's ``"next"``, the episode's *final* observation (the vector env's
    ``final_observation``) and its flags, and keeps the first observation of the slot's next
    episode until TorchRL asks for it with a partial ``"_reset"`` (``maybe_reset``): ``_reset``
    then hands those rows over without stepping anything. ``"next"`` of a step that ends an
    episode holds, for that episode, the ``"state"`` and ``"action_mask"`` of the step before
    (the vector env does not keep them past its reset; no action is ever taken from them).
    A reset of every slot (``reset()``, and a collector's first) starts new episodes of every
    slot. Restarting a *running* episode of some slots only is not supported (the vector env
    restarts finished episodes or all of them): bound episodes with the env's ``max_cycles``.

Seeds (deterministic)
    The vector env's rule (:mod:`uavsurv_envs.vector`): with base seed ``s``, the ``i``-th
    episode of slot ``k`` has the seed ``s + k + i * n_envs``, and is exactly the ParallelEnv's
    ``reset(seed=s + k + i * n_envs)`` episode given the same actions. ``set_seed(s)`` sets the
    base seed of the next full reset (which then restarts that sequence); a full reset without
    a new seed continues with seeds no slot has played yet (the next round of the sequence),
    so two resets never replay the same episodes.

numpy to torch
    Observations, masks, states and seeds are the vector env's fresh arrays, wrapped with
    ``torch.from_numpy`` (no copy; masks are viewed as bool); rewards are cast to float32 and
    per-agent entries are expanded views of the per-episode ones. Actions are read back with
    ``Tensor.numpy()`` (no copy on CPU).

Version history
    * v0: first version.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Binary, Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from uavsurv_envs.vector import ObservationVectorEnv, SearchVectorEnv, entropy_seed

if TYPE_CHECKING:
    from typing_extensions import Unpack

    from uavsurv_envs.multiscale.env import ObservationArguments
    from uavsurv_envs.search.env import SearchArguments

__all__ = ["ObservationTorchRLEnv", "SearchTorchRLEnv", "VectorTorchRLEnv", "make_torchrl_env"]

GROUP = "agents"
"""The agent group's key (every UAV is in it; one shared group, as VMAS's default)."""


def _as_bool(mask: np.ndarray) -> torch.Tensor:
    """``(..., n)`` int8 0/1 masks as a bool tensor without a copy."""
    return torch.from_numpy(np.ascontiguousarray(mask).view(np.bool_))


class VectorTorchRLEnv(EnvBase):
    """A TorchRL ``EnvBase`` over a batched vector env (module docstring).

    Args:
        venv: a :class:`~uavsurv_envs.vector.SearchVectorEnv` or
            :class:`~uavsurv_envs.vector.ObservationVectorEnv`; this env owns it from now on.
        device: torch device of the outputs (the vector env computes on the CPU).
    """

    def __init__(self, venv: SearchVectorEnv | ObservationVectorEnv, device: Any = "cpu") -> None:
        if not isinstance(venv, (SearchVectorEnv, ObservationVectorEnv)):
            raise TypeError(f"venv must be a SearchVectorEnv or ObservationVectorEnv, got {venv!r}")
        super().__init__(device=device, batch_size=torch.Size([venv.n_envs]))
        self.vector_env = venv
        self.n_envs, self.n_agents, self.n_actions = venv.n_envs, venv.n_uavs, venv.n_actions
        self.agent_names = list(venv.possible_agents)
        self.obs_shape = tuple(venv.single_observation_space.shape)
        self.state_shape = tuple(venv.state().shape[1:])  # (the shape is fixed at construction)
        self._make_specs()
        self._next_seed: int | None = None  # base seed of the next full reset (set_seed)
        self._started = False
        # the vector env's latest returned (post-auto-reset) arrays: what _reset hands over
        # (empty until the first reset, which every step follows)
        self._obs: np.ndarray = np.empty(0)
        self._mask: np.ndarray = np.empty(0)
        self._state: np.ndarray = np.empty(0)
        self._seed: np.ndarray = np.empty(0)
        self._pending = np.zeros(self.n_envs, dtype=bool)  # restarted, not yet handed over
        self.last_finished: list[dict[str, Any]] = []
        """The episodes the last step ended: ``seed``, ``return`` (the env's undiscounted team
        return), ``length`` and the env's episode statistics (``search_time``, ``error`` ... or
        ``g`` ...), in slot order."""
        self.step_seconds = 0.0
        """Wall time spent in the vector env's ``step`` and ``state`` (a running sum)."""

    # -- specs ------------------------------------------------------------------------------------
    def _make_specs(self) -> None:
        n, a = self.n_envs, self.n_agents
        agents = (n, a)
        self.observation_spec = Composite(
            {
                GROUP: Composite(
                    {
                        "observation": Bounded(0.0, 1.0, (*agents, *self.obs_shape),
                                               dtype=torch.float32, device=self.device),
                        "action_mask": Binary(self.n_actions, (*agents, self.n_actions),
                                              dtype=torch.bool, device=self.device),
                    },
                    shape=agents,
                ),
                "state": Unbounded((n, *self.state_shape), dtype=torch.float32,
                                   device=self.device),
                "episode_seed": Unbounded((n,), dtype=torch.int64, device=self.device),
            },
            shape=(n,),
        )  # fmt: skip
        self.action_spec = Composite(
            {GROUP: Composite({"action": Categorical(self.n_actions, agents, dtype=torch.int64,
                                                     device=self.device)}, shape=agents)},
            shape=(n,),
        )  # fmt: skip
        self.reward_spec = Composite(
            {GROUP: Composite({"reward": Unbounded((*agents, 1), dtype=torch.float32,
                                                   device=self.device)}, shape=agents)},
            shape=(n,),
        )  # fmt: skip
        flags = ("done", "terminated", "truncated")
        self.done_spec = Composite(
            {
                **{k: Categorical(2, (n, 1), dtype=torch.bool, device=self.device) for k in flags},
                GROUP: Composite(
                    {k: Categorical(2, (*agents, 1), dtype=torch.bool, device=self.device)
                     for k in flags},
                    shape=agents,
                ),
            },
            shape=(n,),
        )  # fmt: skip

    # -- seeding ----------------------------------------------------------------------------------
    def _set_seed(self, seed: int | None) -> None:
        """Base seed of the next full reset (``None``: fresh OS entropy, as the vector env)."""
        if seed is None:
            seed = entropy_seed()
        self._next_seed = int(seed)

    # -- reset and step ---------------------------------------------------------------------------
    def _out(self, obs: np.ndarray, mask: np.ndarray, state: np.ndarray, seed: np.ndarray,
             reward: np.ndarray | None = None, terminated: np.ndarray | None = None,
             truncated: np.ndarray | None = None) -> TensorDict:  # fmt: skip
        n, a = self.n_envs, self.n_agents
        if terminated is None:
            terminated = truncated = np.zeros(n, dtype=bool)
        term = torch.from_numpy(terminated).view(n, 1)
        trunc = torch.from_numpy(truncated).view(n, 1)
        done = term | trunc
        group = {
            "observation": torch.from_numpy(obs),
            "action_mask": _as_bool(mask),
            "done": done.unsqueeze(1).expand(n, a, 1),
            "terminated": term.unsqueeze(1).expand(n, a, 1),
            "truncated": trunc.unsqueeze(1).expand(n, a, 1),
        }
        if reward is not None:
            rew = torch.from_numpy(reward.astype(np.float32, copy=False)).view(n, 1, 1)
            group["reward"] = rew.expand(n, a, 1)
        out = TensorDict(
            {
                GROUP: TensorDict(group, batch_size=(n, a)),
                "state": torch.from_numpy(state),
                "episode_seed": torch.from_numpy(seed),
                "done": done,
                "terminated": term,
                "truncated": trunc,
            },
            batch_size=(n,),
        )
        return out if self.device == torch.device("cpu") else out.to(self.device)

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs: Any) -> TensorDictBase:
        slots = self._reset_slots(tensordict)
        fresh = self._started and self._next_seed is None
        if fresh and self._pending[slots].all():
            # the vector env restarted these episodes in the last step: hand their rows over
            self._pending[slots] = False
        elif len(slots) == self.n_envs:
            self._full_reset()
        else:
            raise RuntimeError(
                "resetting running episodes of some slots only is not supported (the vector "
                "env restarts finished episodes or all of them); bound the episodes with the "
                "env's max_cycles instead of the collector's max_frames_per_traj"
            )
        return self._out(self._obs, self._mask, self._state, self._seed)

    def _reset_slots(self, tensordict: TensorDictBase | None) -> np.ndarray:
        """Slots of a partial ``"_reset"`` (root ``(N, 1)`` or the group's ``(N, A, 1)``); every
        slot without one."""
        reset = group = None
        if tensordict is not None:
            reset = tensordict.get("_reset", None)
            group = tensordict.get((GROUP, "_reset"), None)
        if reset is None and group is None:
            return np.arange(self.n_envs)
        flags = torch.zeros(self.n_envs, dtype=torch.bool)
        if reset is not None:
            flags |= reset.reshape(self.n_envs, -1).any(-1).cpu()
        if group is not None:
            flags |= group.reshape(self.n_envs, -1).any(-1).cpu()
        return np.flatnonzero(flags.numpy())

    def _full_reset(self) -> None:
        venv = self.vector_env
        if self._next_seed is not None:
            seed = self._next_seed
            self._next_seed = None
        elif self._started:  # the next round of the seed sequence: episodes no slot played
            seed = venv.seed_base + venv.n_envs * int(venv.episode_index.max())
        else:
            seed = None  # the vector env's own base seed
        obs, infos = venv.reset(seed=seed)
        self._obs, self._mask = obs, infos["action_mask"]
        self._state, self._seed = venv.state(), infos["episode_seed"]
        self._pending[:] = False
        self._started = True

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = tensordict.get((GROUP, "action"))
        acts = actions.detach().cpu().numpy().reshape(self.n_envs, self.n_agents)
        start = time.perf_counter()
        obs, rewards, terminated, truncated, infos = self.vector_env.step(acts)
        mask, state, seed = infos["action_mask"], self.vector_env.state(), infos["episode_seed"]
        self.step_seconds += time.perf_counter() - start
        self.last_finished = []
        next_obs, next_mask, next_state, next_seed = obs, mask, state, seed
        if "done_slots" in infos:
            slots = infos["done_slots"]
            next_obs, next_mask, next_state = obs.copy(), mask.copy(), state.copy()
            next_seed = seed.copy()
            next_obs[slots] = infos["final_observation"]
            next_mask[slots] = self._mask[slots]
            next_state[slots] = self._state[slots]
            next_seed[slots] = self._seed[slots]
            self._pending[slots] = True
            self.last_finished = [
                {
                    "seed": int(self._seed[k]),
                    "return": float(infos["final_return"][j]),
                    "length": int(infos["final_length"][j]),
                    **infos["final_info"][j],
                }
                for j, k in enumerate(slots.tolist())
            ]
        self._obs, self._mask, self._state, self._seed = obs, mask, state, seed
        return self._out(next_obs, next_mask, next_state, next_seed, rewards, terminated,
                         truncated)  # fmt: skip

    def _step_and_maybe_reset(
        self, tensordict: TensorDictBase
    ) -> tuple[TensorDictBase, TensorDictBase]:
        """``step``, ``step_mdp`` and the partial reset of the finished episodes, as EnvBase's,
        with the reset rows written by one ``update`` instead of a masked merge of every entry:
        the vector env's latest arrays are the next root data of *every* slot (an episode that
        goes on has the same rows in ``"next"`` and in them), so the env's entries are the same
        (entries it does not write, such as the last action, keep their rows where EnvBase's
        merge pads the reset ones with 0)."""
        tensordict = self.step(tensordict)
        tensordict_ = self._step_mdp(tensordict)
        if self._pending.any():
            self._pending[:] = False
            tensordict_.update(self._out(self._obs, self._mask, self._state, self._seed))
        return tensordict, tensordict_

    def close(self, *, raise_if_closed: bool = True) -> None:
        self.vector_env.close()
        super().close(raise_if_closed=raise_if_closed)


class SearchTorchRLEnv(VectorTorchRLEnv):
    """``n_envs`` episodes of ``uavsurv/search-v0`` as one TorchRL env (module docstring).

    Args:
        n_envs: episodes (the batch size).
        seed: base seed (:mod:`uavsurv_envs.vector`), ``None`` for OS entropy.
        device: torch device of the outputs.
        **env_kwargs: the ParallelEnv's arguments.
    """

    def __init__(self, n_envs: int = 1, seed: int | None = None, device: Any = "cpu",
                 **env_kwargs: Unpack[SearchArguments]) -> None:  # fmt: skip
        super().__init__(SearchVectorEnv(n_envs=n_envs, seed=seed, **env_kwargs), device=device)


class ObservationTorchRLEnv(VectorTorchRLEnv):
    """``n_envs`` episodes of ``uavsurv/observation-v0`` as one TorchRL env (module docstring);
    arguments as :class:`SearchTorchRLEnv`'s (``**env_kwargs``: the observation env's)."""

    def __init__(self, n_envs: int = 1, seed: int | None = None, device: Any = "cpu",
                 **env_kwargs: Unpack[ObservationArguments]) -> None:  # fmt: skip
        venv = ObservationVectorEnv(n_envs=n_envs, seed=seed, **env_kwargs)
        super().__init__(venv, device=device)


def make_torchrl_env(env: str, n_envs: int = 1, seed: int | None = None, device: Any = "cpu",
                     **env_kwargs: Any) -> VectorTorchRLEnv:  # fmt: skip
    """The TorchRL env of ``env`` (``"search"`` or ``"observation"``)."""
    classes = {"search": SearchTorchRLEnv, "observation": ObservationTorchRLEnv}
    if env not in classes:
        raise ValueError(f"env must be one of {sorted(classes)}, got {env!r}")
    return classes[env](n_envs=n_envs, seed=seed, device=device, **env_kwargs)
