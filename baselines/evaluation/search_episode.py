"""The search episode adapter: one episode of a policy on a search ParallelEnv, standalone or
a slot of a :class:`~uavsurv_envs.search.SearchEpisodeBatch`, and its row."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from ..base import Policy
from .diagnostics import PreMerge
from .settings import SEARCH_ROW_KEYS

__all__ = ["SearchEpisode"]


def _cells_text(cells: Iterable[Sequence[int]]) -> str:
    return ";".join(f"{int(r)},{int(c)}" for r, c in cells)


class SearchEpisode:
    """One search episode of a policy on a ParallelEnv (standalone or a batch slot): resets
    both with ``seed``, then alternates :meth:`act` and :meth:`observe` until :attr:`done`."""

    def __init__(self, policy: Policy, env: Any, seed: int, trace: bool, premerge: bool) -> None:
        self.policy, self.env, self.seed = policy, env, seed
        self.obs, self.infos = env.reset(seed=seed)
        policy.reset(env, seed=seed)
        self.counts = np.zeros(env.grid_shape, dtype=np.int64) if trace else None
        self.stds: list[float] = []
        self.check = PreMerge(env) if premerge else None
        self.done = False

    def act(self) -> dict[str, int]:
        if self.check is not None:
            self.check.before()
        return self.policy.act(self.obs, self.infos)

    def observe(self, step: tuple[dict, dict, dict, dict, dict]) -> None:
        self.obs, _rewards, _terms, _truncs, self.infos = step
        if self.check is not None:
            self.check.after(self.infos)
        if self.counts is not None:
            for info in self.infos.values():
                self.counts[tuple(info["cell"])] += 1  # each UAV observes its cell once a step
            self.stds.append(float(self.counts.std()))
        self.done = not self.env.agents

    def row(self) -> dict[str, Any]:
        episode = self.env.last_episode  # the "episode" info of the last step
        row: dict[str, Any] = {"seed": self.seed}
        for key in SEARCH_ROW_KEYS[2:]:
            value = episode[key]
            row[key] = _cells_text(value) if key in ("declared_cells", "target_cells") else value
        if "all_lost" in episode:  # a loss feature is on (docs/beyond.md)
            row["n_lost"] = len(episode["lost_uavs"])
            row["all_lost"] = episode["all_lost"]
            row["max_cycles"] = self.env.config.max_cycles
        if self.counts is not None:
            row["obs_std_trace"] = self.stds
        if self.check is not None:
            row.update(self.check.result(episode))
        return row
