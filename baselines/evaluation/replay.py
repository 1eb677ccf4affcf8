"""The sweep-only fast path of the batch scheduler: episodes whose moves are fixed in advance,
replayed on the batched core without observation or info dicts (:func:`replay_fixed_moves`)."""

from __future__ import annotations

import collections
from typing import Any

import numpy as np

from .search_episode import SearchEpisode

__all__ = ["REPLAY_WINDOW", "replay_fixed_moves"]

REPLAY_WINDOW = 128
"""Steps of fixed moves asked of a policy at a time (:func:`replay_fixed_moves`)."""


def replay_fixed_moves(
    batch: Any,
    queue: collections.deque,
    running: dict[int, tuple[int, SearchEpisode]],
    rows: list[dict[str, Any] | None],
    start_next: Any,
) -> None:
    """Run the episodes of ``queue`` whose policy's moves are fixed in advance
    (:meth:`~baselines.policies.common.SearchPolicy.fixed_moves`: the sweep on an open grid)
    with :meth:`~uavsurv_envs.search.SearchEpisodeBatch.step_actions`, which builds no
    observation or info dicts: the policy is asked for its moves ``REPLAY_WINDOW`` steps at a
    time and every UAV is checked to be in the cell the moves say, every step. The same
    episodes and rows as acting step by step (tests compare them with
    :func:`~.runner.run_episode`).

    Returns at once, leaving the queue and ``running`` as they were, if the first episode's
    policy has no fixed moves (the caller then acts step by step).
    """
    n, a, h = batch.n_envs, batch.config.n_uavs, REPLAY_WINDOW
    moves = np.zeros((n, a, h), dtype=np.int64)
    cells = np.zeros((n, a, h), dtype=np.int64)
    base = np.zeros(n, dtype=np.int64)  # the episode step of moves[:, :, 0]

    def window(slot: int, start: int) -> bool:
        episode = running[slot][1]
        fixed_moves = getattr(episode.policy, "fixed_moves", None)  # SearchPolicy's
        if fixed_moves is None:
            return False
        fixed = fixed_moves(episode.infos if start == 0 else None, start, h)
        if fixed is None:
            return False
        moves[slot], cells[slot] = fixed
        base[slot] = start
        return True

    start_next(0)
    if 0 not in running:
        return
    if not window(0, 0):  # step by step instead: give its seed back, reset by the caller
        index, episode = running.pop(0)
        queue.appendleft((index, episode.seed))
        return
    for slot in range(1, batch.n_envs):
        start_next(slot)
        if slot in running and not window(slot, 0):
            raise RuntimeError(f"{running[slot][1].policy.name}: fixed moves in one episode only")
    core = batch.core
    lanes = np.arange(a)[None, :]
    while running:
        slots = np.array(sorted(running), dtype=np.int64)
        k = core.t[slots] - base[slots]
        for slot in slots[k >= h].tolist():
            if not window(slot, int(core.t[slot])):
                raise RuntimeError("a policy's fixed moves ended mid-episode")
        k = core.t[slots] - base[slots]
        if not np.array_equal(core.pos[slots], cells[slots[:, None], lanes, k[:, None]]):
            raise RuntimeError("a UAV is not in the cell of its fixed moves")
        act = np.zeros((n, a), dtype=np.int64)
        act[slots] = moves[slots[:, None], lanes, k[:, None]]
        batch.step_actions(act, slots)
        for slot in slots.tolist():
            index, episode = running[slot]
            if not episode.env.agents:
                episode.done = True
                rows[index] = episode.row()
                del running[slot]
                start_next(slot)
                if slot in running and not window(slot, 0):
                    raise RuntimeError(f"{episode.policy.name}: fixed moves in one episode only")
