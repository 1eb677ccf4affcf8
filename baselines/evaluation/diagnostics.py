"""Diagnostics of a search episode beyond its row: the declaration check before the merge
(:class:`PreMerge`, the ``premerge`` option of :func:`~.runner.run_episode`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsurv_envs.search.occupancy import bayes_update

__all__ = ["PreMerge"]


class PreMerge:
    """The declaration check on every UAV's own map between its Bayes update and the merge."""

    def __init__(self, env: Any) -> None:
        config = env.config
        if config.n_targets != 1:
            raise ValueError(f"premerge needs n_targets=1, got {config.n_targets}")
        self.env = env
        self.agents = list(env.possible_agents)
        self.sensors = dict(zip(self.agents, config.sensors, strict=True))
        self.theta = float(config.theta_plus)
        self.time: int | None = None
        self.cells: list[tuple[int, int]] = []
        self._beliefs: dict[str, np.ndarray] = {}

    def before(self) -> None:
        if self.time is None:
            self._beliefs = {a: self.env.belief(a) for a in self.env.agents}

    def after(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        if self.time is not None:
            return
        for agent, belief in self._beliefs.items():
            cell = tuple(infos[agent]["cell"])
            p, q = self.sensors[agent]
            post = bayes_update(float(belief[cell]), bool(infos[agent]["detection"]), p, q)
            if post >= self.theta:
                self.cells.append((int(cell[0]), int(cell[1])))
        if self.cells:
            self.time = int(infos[self.agents[0]]["step"])

    def result(self, episode: Mapping[str, Any]) -> dict[str, Any]:
        targets = {tuple(c) for c in episode["target_cells"]}
        pre_error = any(c not in targets for c in self.cells)
        if self.time is None or self.time > episode["search_time"]:
            return {"premerge_time": episode["search_time"], "premerge_error": episode["error"]}
        if self.time == episode["search_time"]:  # both checks fire in the same step
            pre_error = pre_error or bool(episode["error"])
        return {"premerge_time": self.time, "premerge_error": pre_error}
