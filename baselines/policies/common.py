"""What the search baselines share: the policy base class with the env, the generator, the
agents and their sensors, and cell-list helpers (see :mod:`baselines.policies` for the
conventions)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsurv_envs.search.actions import Cell

from ..base import Policy

GROUND_STATION = "ground_station"

__all__ = ["GROUND_STATION", "SearchPolicy", "all_cells", "cells_of"]


def all_cells(shape: tuple[int, int]) -> list[Cell]:
    """Every cell of a grid, row by row."""
    return [(r, c) for r in range(shape[0]) for c in range(shape[1])]


def cells_of(mask: np.ndarray) -> list[Cell]:
    """The cells where a ``(L, W)`` bool mask is True, row by row."""
    rows, cols = np.nonzero(mask)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]


class SearchPolicy(Policy):
    """Common state of the search baselines: env, agents, generator, sensors.

    Attributes:
        solver: the TSP/MTSP solver of a planner, ``None`` for policies that do not plan.
    """

    solver: str | None = None

    def __init__(self) -> None:
        self._env: Any = None
        self._rng: np.random.Generator | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start an episode on ``env`` (already reset); ``seed`` seeds the policy's generator.

        Raises:
            ValueError: if the env lacks a setting the algorithm needs (``required_env_kwargs``)
                or a parameter does not fit the env (e.g. ``theta_minus >= theta_plus``).
        """
        self.check_env(env)
        self._env = env
        self._rng = self.make_rng(seed)
        self._config = env.config
        self._agents: list[str] = list(env.possible_agents)
        self._index = {agent: i for i, agent in enumerate(self._agents)}
        self._shape: tuple[int, int] = (int(env.grid_shape[0]), int(env.grid_shape[1]))
        sensors = getattr(self._config, "sensors", None)
        if sensors is None:
            sensors = [(self._config.p, self._config.q)] * len(self._agents)
        self._sensors = [(float(p), float(q)) for p, q in sensors]
        self._reset()

    def _reset(self) -> None:
        """Per-algorithm initialisation (env, rng and agents are set)."""

    def _live(self, observations: Mapping[str, Any]) -> list[str]:
        if self._env is None:
            raise RuntimeError(f"{self.name}: call reset(env, seed) before act()")
        return [agent for agent in self._agents if agent in observations]

    @staticmethod
    def _cell(infos: Mapping[str, Mapping[str, Any]], agent: str) -> Cell:
        row, col = infos[agent]["cell"]
        return (int(row), int(col))
