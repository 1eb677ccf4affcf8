"""The observation episode adapter: one episode of a policy on ``observation_v0.parallel_env``
(:func:`run_observation_episode`), and the episodes of a setting whose policy reads only the
infos' nodes stepped together on one batched core (:func:`run_observation_batch`).

Every row depends on its setting and seed only: env and policy are reset with the episode's
seed (the policy draws from its own stream, :func:`baselines.base.policy_rng`).
"""

from __future__ import annotations

import collections
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uavsurv_envs._core.names import agent_names
from uavsurv_envs.validation import check_int

from ..base import Policy
from .settings import BATCH_SLOTS, RECORDS, Setting, build_policy

__all__ = ["batchable_observation", "run_observation_batch", "run_observation_episode"]


def run_observation_episode(
    policy: Policy,
    env_kwargs: Mapping[str, Any],
    seed: int,
    record_rewards: bool = False,
    record_episode: bool = False,
    record_paths: bool = False,
) -> dict[str, Any]:
    """Run one episode of ``policy`` on ``observation_v0.parallel_env``.

    The env is built with ``policy.env_kwargs(env_kwargs)`` (or, without a render mode, the
    env of an earlier episode with the same arguments is reused: ``reset(seed)`` starts it
    afresh, as the vector env's auto-reset does); env and policy are reset with ``seed`` (the
    policy derives its own, independent stream from it).

    Args:
        policy: an observation-env policy (:func:`baselines.make_policy`).
        env_kwargs: arguments of the env.
        seed: episode seed.
        record_rewards: also return ``g_t``, the list of per-step team rewards (Fig. 6.8).
        record_episode: also return ``episode``, the env's full final ``infos[...]["episode"]``
            (per-target counts for Fig. 6.4).
        record_paths: also return ``paths``: per step, every UAV's node ``depth`` (E, A) and
            FOV ``centre`` (E, A, 2) and the targets' true positions ``targets`` (E, B, 2),
            decoded from ``state()`` (layout in :mod:`uavsurv_envs.multiscale.views`)
            (Fig. 6.5).

    Returns:
        A flat row: ``seed``, ``g``, ``upsilon`` = Υ/(B·E), ``psi`` = Ψ/(B·E), ``cost`` = C
        (Eq. 6.6), ``cost_per_uav_step``, ``obs_depth_1 .. obs_depth_ε`` (target observations
        by the best observer's depth), ``uav_depth_1 .. uav_depth_ε`` (UAV-steps per depth),
        ``steps``, and ``g_t`` / ``episode`` when asked.
    """
    env = _observation_env(policy.env_kwargs(env_kwargs))
    obs, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    record = _ObservationRecord(env.tree, env.config, record_paths)
    while env.agents:
        obs, rew, _terms, _truncs, infos = env.step(policy.act(obs, infos))
        record.step(next(iter(rew.values())), env.uav_nodes, env.state)
    episode = env.last_episode  # the episode's statistics, in either info format
    env.close()
    return record.row(seed, episode, record_rewards, record_episode)


class _ObservationRecord:
    """What an observation episode records step by step, and its row."""

    def __init__(self, tree: Any, config: Any, paths: bool) -> None:
        self.tree, self.config = tree, config
        self.rewards: list[float] = []
        self.paths: dict[str, list] | None = (
            {"depth": [], "centre": [], "targets": []} if paths else None
        )
        a, b = config.n_uavs, config.n_targets
        self._truth = slice(1 + 4 * a, 1 + 4 * a + 4 * b)

    def step(self, reward: float, uav_nodes: Any, state: Any) -> None:
        """Record ``g_t``; with paths, read ``uav_nodes()`` and ``state()`` after the step."""
        self.rewards.append(reward)
        if self.paths is not None:
            tree, cfg = self.tree, self.config
            nodes = uav_nodes()
            self.paths["depth"].append(tree.node_depth[nodes].tolist())
            self.paths["centre"].append(tree.centre[nodes].tolist())
            xy = state()[self._truth].reshape(cfg.n_targets, 4)[:, :2] * cfg.region_size
            self.paths["targets"].append(xy.tolist())

    def row(
        self, seed: int, episode: Mapping[str, Any], rewards: bool, full_episode: bool
    ) -> dict[str, Any]:
        """The row of :func:`run_observation_episode` from the final ``episode`` statistics."""
        row: dict[str, Any] = {
            "seed": seed,
            "g": episode["g"],
            "upsilon": episode["upsilon"],
            "psi": episode["psi"],
            "cost": episode["cost"],
            "cost_per_uav_step": episode["cost_per_uav_step"],
            "steps": episode["length"],
        }
        for d, count in enumerate(episode["observations_per_depth"], start=1):
            row[f"obs_depth_{d}"] = count
        for d, count in enumerate(episode["uav_steps_per_depth"], start=1):
            row[f"uav_depth_{d}"] = count
        if rewards:
            row["g_t"] = self.rewards
        if full_episode:
            row["episode"] = episode
        if self.paths is not None:
            row["paths"] = self.paths
        return row


def run_observation_batch(
    setting: Setting, seeds: Sequence[int], slots: int = BATCH_SLOTS
) -> list[tuple[dict[str, Any], float]]:
    """Run the observation episodes of ``setting`` with ``seeds``, ``slots`` at a time on one
    :class:`~uavsurv_envs.multiscale.ObservationCore`.

    For policies whose decisions read only ``infos[agent]["node"]`` and the env's documented
    accessors (``reads_node_infos_only``: the Algorithm 6 baselines); each episode is the one
    :func:`~.runner.run_episode` gives for its seed (the core's slot gets the generator the
    ParallelEnv makes in ``reset(seed)``; the policy is built and seeded the same way): the batch
    only saves the ParallelEnv's per-step work (its dicts, one core step per episode). Every
    episode of a setting lasts ``max_cycles`` steps, so the slots end together.

    Returns:
        ``(row, cpu_seconds)`` per seed, in order; the batch's CPU time shared out equally.

    Raises:
        ValueError: the policy is not one of those, or the setting is not an observation one.
    """
    from gymnasium.utils import seeding

    from uavsurv_envs.multiscale import ObservationConfig, ObservationCore

    if setting.env != "observation" or not batchable_observation(setting):
        raise ValueError(
            f"run_observation_batch needs an observation setting of a policy that reads only "
            f"the infos' nodes, without render_mode; got {setting.algo!r} on {setting.env!r}"
        )
    check_int("slots", slots, 1)
    unknown = sorted(set(setting.record) - set(RECORDS))
    if unknown:
        raise ValueError(f"record must be a subset of {RECORDS}, got {unknown}")
    out: list[tuple[dict[str, Any], float]] = []
    config = None
    for first in range(0, len(seeds), slots):
        start = time.process_time()
        group = list(seeds[first : first + slots])
        policies = [build_policy(setting.algo, setting.policy_kwargs) for _ in group]
        if config is None:
            config = ObservationConfig.create(**policies[0].env_kwargs(setting.env_kwargs))
        core = ObservationCore(config, n_envs=len(group))
        core.reset(range(len(group)), [seeding.np_random(seed)[0] for seed in group])
        views = [_ObservationSlot(core, k) for k in range(len(group))]
        records = [_ObservationRecord(core.tree, config, "paths" in setting.record) for _ in group]
        for policy, view, seed in zip(policies, views, group, strict=True):
            policy.reset(view, seed=seed)
        agents = views[0].possible_agents
        no_obs = dict.fromkeys(agents)  # these policies read only the observations' keys
        nodes = views[0].node_tuples
        actions = np.empty((len(group), len(agents)), dtype=np.int64)
        for _ in range(config.max_cycles):
            for k, (policy, flat) in enumerate(zip(policies, core.uav_node.tolist(), strict=True)):
                infos = {agent: {"node": nodes[n]} for agent, n in zip(agents, flat, strict=True)}
                act = policy.act(no_obs, infos)
                actions[k] = [act[agent] for agent in agents]
            rewards = core.step(actions)[0].tolist()
            for reward, record, view in zip(rewards, records, views, strict=True):
                record.step(reward, view.uav_nodes, view.state)
        cpu = (time.process_time() - start) / len(group)
        for k, (record, seed) in enumerate(zip(records, group, strict=True)):
            row = record.row(
                seed,
                core.episode_stats(k),
                "rewards" in setting.record,
                "episode" in setting.record,
            )
            out.append((row, cpu))
    return out


def batchable_observation(setting: Setting) -> bool:
    """Whether :func:`run_observation_batch` can run ``setting``'s episodes."""
    if ":" in setting.algo or setting.env_kwargs.get("render_mode") is not None:
        return False
    policy = build_policy(setting.algo, setting.policy_kwargs)
    return bool(getattr(policy, "reads_node_infos_only", False))


class _ObservationSlot:
    """One slot of a batched core as the ``reads_node_infos_only`` policies see an env: the
    documented accessors of :class:`~uavsurv_envs.multiscale.MultiScaleObservationEnv` that
    they read, computed as the env computes them."""

    def __init__(self, core: Any, slot: int) -> None:
        from uavsurv_envs.multiscale import Measurements

        self._measurements = Measurements
        self.core, self.slot = core, slot
        self.config, self.tree = core.config, core.tree
        self.possible_agents = agent_names(self.config.n_uavs)
        self.node_tuples = self.tree.node_tuples  # as the infos

    def measurements(self, agent: str | None = None) -> Any:
        """As :meth:`MultiScaleObservationEnv.measurements`."""
        core, s = self.core, self.slot
        if agent is None:
            z, times = core.team_z[s], core.team_t[s]
        elif agent in self.possible_agents:
            i = self.possible_agents.index(agent)
            z, times = core.uav_z[s, i], core.uav_t[s, i]
        else:
            raise ValueError(f"agent must be one of {self.possible_agents}, got {agent!r}")
        positions = np.where((times >= 0)[:, None], z, np.nan)
        return self._measurements(positions, times.copy(), int(core.t[s]))

    def uav_nodes(self) -> np.ndarray:
        """As :meth:`MultiScaleObservationEnv.uav_nodes`."""
        return self.core.uav_node[self.slot].copy()

    def state(self) -> np.ndarray:
        """As :meth:`MultiScaleObservationEnv.state`."""
        return self.core.state([self.slot])[0]


_OBSERVATION_ENVS: collections.OrderedDict[str, Any] = collections.OrderedDict()
_OBSERVATION_ENVS_KEPT = 8


def _observation_env(env_kwargs: Mapping[str, Any]) -> Any:
    """An ``observation_v0.parallel_env(**env_kwargs)``, reused between the episodes of a
    process (building one, its spaces included, costs about as much as 100 steps)."""
    from uavsurv_envs import observation_v0

    plain = all(_is_plain(v) for v in env_kwargs.values())  # repr is then a faithful key
    if env_kwargs.get("render_mode") is not None or not plain:
        return observation_v0.parallel_env(**env_kwargs)
    key = repr(sorted(env_kwargs.items()))
    env = _OBSERVATION_ENVS.pop(key, None)
    if env is None:
        env = observation_v0.parallel_env(**env_kwargs)
    _OBSERVATION_ENVS[key] = env  # the most recently used last
    while len(_OBSERVATION_ENVS) > _OBSERVATION_ENVS_KEPT:
        _OBSERVATION_ENVS.popitem(last=False)
    return env


def _is_plain(value: Any) -> bool:
    """Whether ``value`` is built of Python scalars, strings, tuples and lists only."""
    if isinstance(value, tuple | list):
        return all(_is_plain(v) for v in value)
    return value is None or type(value) in (bool, int, float, str)
