"""Episodes: the batch scheduler of a worker (:func:`run_chunk`), which steps the episodes of a
scripted search setting together on one :class:`~uavsurv_envs.search.SearchEpisodeBatch`
(:func:`run_search_batch`), and :func:`run_episode`, one episode on either env.

The adapters per env live beside it: :mod:`~.search_episode` (and its diagnostics,
:mod:`~.diagnostics`), :mod:`~.observation_episodes`; the sweep-only fast path is
:mod:`~.replay`; what a setting is, :mod:`~.settings`. Their names stay importable from here.

Every row depends on its setting and seed only: env and policy are reset with the episode's
seed (the policy draws from its own stream, :func:`baselines.base.policy_rng`).
"""

from __future__ import annotations

import collections
import time
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

from uavsurv_envs.validation import check_int

from ..base import EnvShiftWarning
from .observation_episodes import (
    _OBSERVATION_ENVS,  # noqa: F401 (the per-process env cache, cleared by tests and benchmarks)
    batchable_observation,
    run_observation_batch,
    run_observation_episode,
)
from .replay import REPLAY_WINDOW, replay_fixed_moves  # noqa: F401 (read and patched in replay)
from .search_episode import SearchEpisode
from .settings import BATCH_SLOTS, ENVS, RECORDS, SEARCH_ROW_KEYS, Setting, build_policy

__all__ = [
    "BATCH_SLOTS",
    "ENVS",
    "SEARCH_ROW_KEYS",
    "Setting",
    "build_policy",
    "run_chunk",
    "run_episode",
    "run_observation_batch",
    "run_observation_episode",
    "run_search_batch",
]

_SearchEpisode = SearchEpisode  # the names of before (benchmarks time its act through them)
_batchable_observation = batchable_observation

CHUNK_EPISODES = 100
"""At most this many episodes form one unit of work of a worker process."""


def run_episode(
    algo: str,
    env_kwargs: Mapping[str, Any],
    seed: int,
    *,
    env: str = "search",
    policy_kwargs: Mapping[str, Any] | None = None,
    trace: bool = False,
    premerge: bool = False,
    record: Sequence[str] = (),
) -> dict[str, Any]:
    """Run one episode of ``algo`` and return its row.

    The environment is built with ``policy.env_kwargs(env_kwargs)``; env and policy are reset
    with ``seed``.

    Args:
        algo: policy name (:func:`~baselines.make_policy`).
        env_kwargs: environment arguments.
        seed: the episode's seed.
        env: ``"search"`` or ``"observation"`` (delegates to
            :func:`run_observation_episode`).
        policy_kwargs: the policy's keyword arguments.
        trace: search env: add ``obs_std_trace``, the standard deviation over cells of the total
            number of observations (all UAVs) after each step, read from ``infos[a]["cell"]``.
        premerge: search env with B = 1: add ``premerge_time`` and ``premerge_error``, the
            search time and error had the declaration threshold also been checked on each UAV's
            own map right after its own Bayes update, before the merge (the env checks after
            the merge). Computed from ``env.belief`` before the step and ``infos[a]
            ["detection"]``; exact for policies whose moves do not depend on the maps (the
            sweeps), whose run is the same in both readings up to that time.
        record: observation env: ``"rewards"``, ``"episode"``, ``"paths"`` to add (see
            :func:`run_observation_episode`).

    Returns:
        Search env: the keys of :data:`SEARCH_ROW_KEYS` but ``run`` (cells as ``"r,c;r,c"``).
        Observation env: the row of ``run_observation_episode``.
    """
    policy = build_policy(algo, policy_kwargs or {})
    if env == "observation":
        unknown = sorted(set(record) - set(RECORDS))
        if unknown:
            raise ValueError(f"record must be a subset of {RECORDS}, got {unknown}")
        flags = {f"record_{name}": name in record for name in RECORDS}
        return run_observation_episode(policy, env_kwargs, seed, **flags)
    if env != "search":
        raise ValueError(f"env must be one of {ENVS}, got {env!r}")
    from uavsurv_envs import search_v0

    search_env = search_v0.parallel_env(**policy.env_kwargs(env_kwargs))
    episode = SearchEpisode(policy, search_env, seed, trace, premerge)
    while not episode.done:
        episode.observe(search_env.step(episode.act()))
    search_env.close()
    return episode.row()


def run_search_batch(
    setting: Setting, seeds: Sequence[int], slots: int = BATCH_SLOTS
) -> list[tuple[dict[str, Any], float]]:
    """Run the search episodes of ``setting`` with ``seeds`` on one
    :class:`~uavsurv_envs.search.SearchEpisodeBatch` of ``slots`` episodes.

    Each episode is the one :func:`run_episode` gives for its seed (same env, same policy
    construction and seeding; a slot is a ParallelEnv): the batch only saves the per-step
    overhead. A slot whose episode ends takes the next seed at once.

    Returns:
        ``(row, cpu_seconds)`` per seed, in order; the batch's CPU time is shared out in
        proportion to the episodes' numbers of steps.
    """
    from uavsurv_envs.search import SearchEpisodeBatch

    if not seeds:
        return []
    check_int("slots", slots, 1)
    start = time.process_time()
    env_kwargs = build_policy(setting.algo, setting.policy_kwargs).env_kwargs(setting.env_kwargs)
    batch = SearchEpisodeBatch(min(slots, len(seeds)), **env_kwargs)
    queue = collections.deque(enumerate(seeds))
    running: dict[int, tuple[int, SearchEpisode]] = {}
    rows: list[dict[str, Any] | None] = [None] * len(seeds)

    def start_next(slot: int) -> None:
        if queue:
            index, seed = queue.popleft()
            policy = build_policy(setting.algo, setting.policy_kwargs)  # fresh, as run_episode
            episode = SearchEpisode(policy, batch.envs[slot], seed, setting.trace, setting.premerge)
            running[slot] = (index, episode)

    if not (setting.trace or setting.premerge or batch.core.losses_possible):
        replay_fixed_moves(batch, queue, running, rows, start_next)
    for slot in range(batch.n_envs):
        start_next(slot)
    while running:
        out = batch.step({slot: episode.act() for slot, (_, episode) in running.items()})
        for slot, step in out.items():
            index, episode = running[slot]
            episode.observe(step)
            if episode.done:
                rows[index] = episode.row()
                del running[slot]
                start_next(slot)
    cpu = time.process_time() - start
    steps = [max(1, int(row["search_time"])) for row in rows]
    return [(row, cpu * n / sum(steps)) for row, n in zip(rows, steps, strict=True)]


Task = tuple[int, int, Setting, int]
"""A unit of work: (setting index, run, setting, seed)."""


def run_chunk(chunk: Sequence[Task]) -> list[tuple[int, int, dict[str, Any], float]]:
    """Run the chunk's episodes; each with its row and the CPU seconds it took.

    Consecutive search episodes of one scripted setting run together on a
    :class:`~uavsurv_envs.search.SearchEpisodeBatch` (:func:`run_search_batch`); learned
    policies and the observation env run one episode at a time. Either way an episode's row
    depends on its setting and seed only.
    """
    with warnings.catch_warnings():  # said once, by check_setting, not by every chunk
        warnings.simplefilter("ignore", EnvShiftWarning)
        return _run_chunk(chunk)


def _run_chunk(chunk: Sequence[Task]) -> list[tuple[int, int, dict[str, Any], float]]:
    out = []
    k = 0
    while k < len(chunk):
        index, _, setting, _ = chunk[k]
        end = k
        while end < len(chunk) and chunk[end][0] == index:
            end += 1
        group, k = chunk[k:end], end
        if setting.env == "search" and ":" not in setting.algo and len(group) > 1:
            results = run_search_batch(setting, [seed for *_, seed in group])
        elif setting.env == "observation" and len(group) > 1 and batchable_observation(setting):
            results = run_observation_batch(setting, [seed for *_, seed in group])
        else:
            results = []
            for *_, seed in group:
                start = time.process_time()
                row = run_episode(
                    setting.algo,
                    setting.env_kwargs,
                    seed,
                    env=setting.env,
                    policy_kwargs=setting.policy_kwargs,
                    trace=setting.trace,
                    premerge=setting.premerge,
                    record=setting.record,
                )
                results.append((row, time.process_time() - start))
        for (_, run, _, _), (row, cpu) in zip(group, results, strict=True):
            out.append((index, run, {**setting.tags, "run": run, **row}, cpu))
    return out
