"""Many ParallelEnv episodes on one batched core, for scripted policies that act per episode.

:class:`SearchEpisodeBatch` holds ``n_envs`` :class:`~uavsurv_envs.search.env.CooperativeSearchEnv`
objects that share one :class:`~uavsurv_envs.search.core.SearchCore`: each is an ordinary
ParallelEnv for reading (``agents``, ``config``, ``belief``, ``timestamps``,
``observation_counts``, ``state`` ...) and for ``reset(seed=...)``, but all of them are stepped
together by :meth:`SearchEpisodeBatch.step`, in one numpy call. A policy written for the
ParallelEnv therefore runs unchanged on a slot, and every slot's episode is exactly the
ParallelEnv's episode with the same seed and actions (the core is the same; a test compares
them). This is what ``python -m baselines.evaluate`` uses to run many episodes of a setting at
once::

    batch = SearchEpisodeBatch(16, n_uavs=3)
    obs, infos = batch.reset(0, seed=7)               # slot 0 plays the episode of seed 7
    out = batch.step({0: {"uav_0": 1, "uav_1": 4, "uav_2": 0}})
    obs, rewards, terminations, truncations, infos = out[0]

:meth:`SearchEpisodeBatch.step_actions` steps the slots with an ``(N, A)`` action array and
builds none of the dicts (the same episodes, for callers that need no observations: the
evaluation replays the sweep's fixed moves this way).

Slots that are not given actions in a step (idle, or finished and not reset yet) are stepped
with the stay action and their state is meaningless until their next ``reset``; only the
episodes of the slots in ``actions`` advance in the sense of the API.

Unlike :class:`~uavsurv_envs.vector.SearchVectorEnv` (arrays in, arrays out, same-step
auto-reset, for learning), this keeps the ParallelEnv's dicts and leaves the choice of seeds and
the moment of reset to the caller.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsurv_envs._core.validation import check_action_array, check_int
from uavsurv_envs.search.actions import N_ACTIONS
from uavsurv_envs.search.core import SearchCore
from uavsurv_envs.search.env import CooperativeSearchEnv


class SearchEpisodeBatch:
    """``n_envs`` cooperative-search ParallelEnvs stepped together (module docstring).

    Args:
        n_envs: number of slots.
        **env_kwargs: the ParallelEnv's arguments (rendering is not supported here).

    Attributes:
        envs: the slots' ParallelEnvs, ``envs[k]`` bound to slot ``k``.
        core: the shared :class:`~uavsurv_envs.search.core.SearchCore`.
    """

    def __init__(self, n_envs: int, **env_kwargs: Any) -> None:
        n_envs = check_int("n_envs", n_envs, 1)
        if env_kwargs.get("render_mode") is not None:
            raise ValueError(
                "render_mode is not supported by SearchEpisodeBatch, "
                f"got {env_kwargs['render_mode']!r}"
            )
        self.n_envs = n_envs
        first = CooperativeSearchEnv(**env_kwargs)
        self.config = first.config
        self.possible_agents = list(first.possible_agents)
        self.core = SearchCore(self.config, self.n_envs)
        # Until a slot is reset it is stepped with some generator; its state is not used.
        self.core.reset(np.arange(self.n_envs), [np.random.default_rng(0)] * self.n_envs)
        self.envs: list[CooperativeSearchEnv] = []
        for k in range(self.n_envs):
            env = first if k == 0 else copy.copy(first)
            env.core, env._slot, env._batch = self.core, k, self
            env.agents, env._rng = [], None
            self.envs.append(env)
        self._stay = np.full((self.n_envs, self.config.n_uavs), first.stay_action, dtype=np.int64)

    def reset(self, slot: int, seed: int | None = None) -> tuple[dict, dict]:
        """Start a new episode in ``slot``: ``envs[slot].reset(seed=seed)``."""
        return self.envs[self._check_slot(slot)].reset(seed=seed)

    def step(
        self, actions: Mapping[int, Mapping[str, Any]]
    ) -> dict[int, tuple[dict, dict, dict, dict, dict]]:
        """Step every slot once; ``actions[k]`` is slot ``k``'s ParallelEnv action dict.

        Returns:
            For each slot in ``actions``, what ``envs[k].step(actions[k])`` of a ParallelEnv
            returns.

        Raises:
            ValueError: unknown slot, or an invalid action dict (as the ParallelEnv's ``step``).
            RuntimeError: a slot whose episode has ended (reset it first).
        """
        slots = sorted(self._check_slot(k) for k in actions)
        act = self._stay.copy()
        for k in slots:
            act[k] = self.envs[k]._action_array(actions[k])
        rewards, terminated, truncated = self.core.step(act)
        if not slots:
            return {}
        obs = self.core.observations(slots)
        return {
            k: self.envs[k]._finish_step(
                float(rewards[k]), bool(terminated[k]), bool(truncated[k]), obs[i]
            )
            for i, k in enumerate(slots)
        }

    def step_actions(self, actions: Any, slots: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Step every slot with an ``(N, A)`` action array and build none of the ParallelEnv's
        dicts, for callers that read what they need from the slots' envs (``agents``,
        ``last_episode``, ``belief`` ...): the same episodes as :meth:`step` with those actions.

        Args:
            actions: ``(n_envs, A)`` integers in ``[0, 5)``; the rows of slots not in ``slots``
                are ignored (those slots stay).
            slots: the slots whose episodes advance (each running: reset, not ended).

        Returns:
            ``(rewards, terminated, truncated)``, each ``(n_envs,)`` (meaningful for
            ``slots``). A slot whose episode ends has ``agents == []`` and its
            ``last_episode`` set, as after :meth:`step`.

        Raises:
            ValueError: bad ``actions`` or ``slots``, or a config in which a UAV may be lost
                (``uav_failure_prob``, ``flight_time``, scheduled failures: use :meth:`step`,
                which reports who is lost).
            RuntimeError: a slot whose episode has ended (reset it first).
        """
        given = np.asarray(slots)
        if given.dtype.kind in "iu" and given.ndim == 1 and given.size:
            if given.min() < 0 or given.max() >= self.n_envs:
                raise ValueError(
                    f"slots must be in [0, {self.n_envs - 1}], got {given.min()}..{given.max()}"
                )
            slots = np.unique(given).tolist()
        else:
            slots = sorted({self._check_slot(k) for k in given.reshape(-1).tolist()})
        acts = check_action_array(actions, (self.n_envs, self.config.n_uavs), N_ACTIONS, slots)
        if self.core.losses_possible:
            raise ValueError(
                "step_actions does not support UAV loss (uav_failure_prob, flight_time, "
                "scheduled failures); use step()"
            )
        for k in slots:
            if not self.envs[k].agents:
                raise RuntimeError(f"slot {k} has no running episode; reset it first")
        act = self._stay.copy()
        act[slots] = acts[slots]
        rewards, terminated, truncated = self.core.step(act)
        for k in slots:
            if terminated[k] or truncated[k]:
                env = self.envs[k]
                env.last_episode = self.core.episode_stats(k)
                env.agents = []
        return rewards, terminated, truncated

    def _check_slot(self, slot: Any) -> int:
        return check_int("slot", slot, 0, self.n_envs - 1)

    def close(self) -> None:
        """Nothing to release (kept for API symmetry)."""
