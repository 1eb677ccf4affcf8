"""What the search baselines share: the policy base class with the env, the generator, the
agents and their sensors, cell-list helpers, the obstacle-aware paths
(:class:`~baselines.grid_paths.GridPaths`), the bookkeeping of lost UAVs and the battery guard
(see :mod:`baselines.policies` for the conventions).

Battery guard (:class:`BatteryGuard`, env ``flight_time`` with a ground station)
    Every search policy (and ``random``) runs its UAVs through the guard. A UAV whose battery
    ``infos[a]["battery"]`` is at most its BFS distance to the ground station plus
    :data:`BATTERY_MARGIN` is taken over: it flies home along a shortest path
    (:meth:`GridPaths.next_step <baselines.grid_paths.GridPaths.next_step>`), stays parked
    (action 0 at the station, which recharges it) until the battery is full, and is then handed
    back to its policy, which continues from the ground station (the planners head for the
    waypoint they were approaching, the sweeps for their next sweep cell). A UAV at the station
    with a full battery is never taken over, nor a UAV that cannot reach the station.

    The margin is 1 step, the least that is always safe. A UAV that the guard leaves to its
    policy has ``battery > distance + 1``; its next move costs at most one unit and takes it at
    most one cell further, so afterwards ``battery > distance - 1``: at a cell away from the
    station (``distance >= 1``) the battery is still positive, so the UAV is not lost. If the
    guard takes it over then, ``battery`` and ``distance`` fall by one per step on the way home,
    so the battery stays positive at every cell before the station (where an empty battery is
    allowed). This holds for fractional batteries too (``recharge_steps`` > 1, a UAV leaving
    the station before it is full). A cell at BFS distance ``d`` from the station can be
    visited on one full battery iff ``2 * d - 1 < flight_time``; the other cells are left out of
    the planners' candidate cells and of the sweeps', DCS's and auction's goals
    (``SearchPolicy._mission_cells``), else a UAV would set off for them after every recharge.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uavsurv_envs.search.actions import STAY, Cell, action_towards

from ..grid_paths import GridPaths
from ..interface import Actions, Infos, Observations, Policy

GROUND_STATION = "ground_station"
BATTERY_MARGIN = 1
"""Safety margin of the battery guard, in steps (module docstring)."""
CANDIDATE_TOL = 1.0e-12
"""Tolerance of the candidate test ``theta_minus <= P`` (Alg. 4, 5): a cell whose probability is
mathematically on ``theta_minus`` is a candidate whatever the last bit of ``log``/``exp`` on this
CPU (with a sensor whose ``q = 1 - p``, one detection and one miss give ``P = 0.5`` exactly in
exact arithmetic but ``0.5 - 2e-16`` in float64)."""

__all__ = [
    "BATTERY_MARGIN",
    "CANDIDATE_TOL",
    "GROUND_STATION",
    "BatteryGuard",
    "SearchPolicy",
    "all_cells",
    "cells_of",
    "live_agents",
    "neighbour_names",
]

_FULL_TOL = 1e-9
_NEIGHBOUR_CACHE_SIZE = 4096  # link patterns memoised per policy (cleared when full)


def neighbour_names(value: Any, holders: Sequence[str]) -> tuple[str, ...]:
    """``infos[a]["neighbours"]`` as holder names in either info format: a 0/1 row per holder
    (``info_format="arrays"``, the default) or the names themselves (``"python"``); in holder
    order either way (``holders``: the env's ``config.holders``), ``()`` when absent."""
    if value is None:
        return ()
    if isinstance(value, np.ndarray):
        if len(holders) != len(value):
            raise ValueError(f"a 0/1 neighbours row of {len(value)} holders needs their "
                             f"{len(value)} names (the env's config.holders), got "
                             f"{list(holders)!r}")  # fmt: skip
        return tuple(holders[j] for j in np.flatnonzero(value))
    return tuple(value)


def all_cells(shape: tuple[int, int]) -> list[Cell]:
    """Every cell of a grid, row by row."""
    return [(r, c) for r in range(shape[0]) for c in range(shape[1])]


def cells_of(mask: np.ndarray) -> list[Cell]:
    """The cells where a ``(L, W)`` bool mask is True, row by row."""
    rows, cols = np.nonzero(mask)
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True)]


def live_agents(agents: Sequence[str], observations: Mapping[str, Any], env: Any) -> list[str]:
    """The ``agents`` that are in ``observations`` and, if the env lists them, in
    ``env.agents`` (a UAV lost in the last step still has an observation, but no action)."""
    current = getattr(env, "agents", None)
    if current is None or len(current) == len(observations):
        return [agent for agent in agents if agent in observations]
    current = set(current)
    return [agent for agent in agents if agent in observations and agent in current]


class BatteryGuard:
    """Sends UAVs home to recharge before their battery runs out (module docstring).

    Inactive (it never overrides) unless the env has ``flight_time`` and a ground station.

    Args:
        env: the env (already reset); only ``env.config`` and ``env.ground_station`` are read.
        paths: the env's :class:`~baselines.grid_paths.GridPaths` (built from ``env.config``
            if None).
        margin: safety margin in steps.
    """

    def __init__(self, env: Any, paths: GridPaths | None = None, margin: int = BATTERY_MARGIN):
        config = getattr(env, "config", None)
        flight_time = getattr(config, "flight_time", None)
        gs = getattr(env, "ground_station", None)
        self.active = flight_time is not None and gs is not None
        self.margin = margin
        self._mode: dict[str, str] = {}
        if not self.active:
            return
        self.full = float(flight_time)
        self.ground_station: Cell = (int(gs[0]), int(gs[1]))
        self._paths = paths if paths is not None else GridPaths.for_config(config)

    @property
    def busy(self) -> bool:
        """Whether some UAV is under the guard's control."""
        return bool(self._mode)

    def mode(self, agent: str) -> str | None:
        """``"return"`` (flying home), ``"charge"`` (parked) or None (the policy's)."""
        return self._mode.get(agent)

    def update(
        self, agents: Sequence[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> tuple[dict[str, int], list[str]]:
        """The guard's actions this step for the UAVs it controls among the live ``agents``,
        and the UAVs it takes over in this step. A UAV handed back this step is in neither."""
        if not self.active:
            return {}, []
        for agent in [a for a in self._mode if a not in agents]:
            del self._mode[agent]  # lost meanwhile
        actions: dict[str, int] = {}
        taken: list[str] = []
        gs = self.ground_station
        for agent in agents:
            info = infos[agent]
            battery = info.get("battery")
            if battery is None:
                continue
            battery = float(battery)
            cell = (int(info["cell"][0]), int(info["cell"][1]))
            mode = self._mode.get(agent)
            if mode is None:
                distance = self._paths.distance(cell, gs)
                if not np.isfinite(distance) or battery > distance + self.margin:
                    continue
                if cell == gs and battery >= self.full - _FULL_TOL:
                    continue
                mode = "return"
                taken.append(agent)
            if mode == "return" and cell == gs:
                mode = "charge"
            if mode == "charge" and battery >= self.full - _FULL_TOL:
                del self._mode[agent]  # full: back to the policy
                continue
            self._mode[agent] = mode
            if mode == "charge":
                actions[agent] = STAY
            else:
                nxt = self._paths.next_step(cell, gs)
                actions[agent] = STAY if nxt is None else action_towards(cell, nxt)
        return actions, taken


class SearchPolicy(Policy):
    """Common state of the search baselines: env, agents, generator, sensors, paths, losses,
    battery guard.

    Subclasses implement :meth:`_act` for the UAVs they control in a step; :meth:`act` adds
    the battery guard's actions and tells the subclass of lost UAVs (:meth:`_on_lost`) and of
    UAVs the guard takes over (:meth:`_on_guard`). With the missions' features off (no loss,
    no ``flight_time``) ``act`` is exactly ``_act`` for every live UAV.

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
        self._holders: list[str] = list(getattr(self._config, "holders", self._agents))
        self._neighbour_cache: dict[bytes, tuple[str, ...]] = {}
        self._shape: tuple[int, int] = (int(env.grid_shape[0]), int(env.grid_shape[1]))
        sensors = getattr(self._config, "sensors", None)
        if sensors is None:
            sensors = [(self._config.p, self._config.q)] * len(self._agents)
        self._sensors = [(float(p), float(q)) for p, q in sensors]
        self._paths = GridPaths.for_config(self._config)
        self._guard = BatteryGuard(env, self._paths)
        self._alive: set[str] = set(self._agents)
        self._reset()

    def _reset(self) -> None:
        """Per-algorithm initialisation (env, rng and agents are set)."""

    def act(self, observations: Observations, infos: Infos) -> Actions:
        """The action of every live UAV: the battery guard's for those it controls, the
        algorithm's (:meth:`_act`) for the others."""
        live = self._live(observations)
        if len(live) < len(self._alive):
            still = set(live)
            lost = [a for a in self._agents if a in self._alive and a not in still]
            self._alive.difference_update(lost)
            self._on_lost(lost, live, infos)
        overrides, taken = self._guard.update(live, infos)
        for agent in taken:
            self._on_guard(agent)
        if not overrides:
            return self._act(live, observations, infos)
        free = [a for a in live if a not in overrides]
        actions = self._act(free, observations, infos)
        actions.update(overrides)
        return actions

    def _act(self, agents: list[str], observations: Observations, infos: Infos) -> Actions:
        """The algorithm's actions for ``agents`` (live, not under the battery guard, in index
        order)."""
        raise NotImplementedError

    def fixed_moves(
        self, infos: Mapping[str, Mapping[str, Any]] | None, start: int, n: int
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """The moves of steps ``start .. start + n - 1`` of the episode (0 is its first step)
        when they are fixed in advance, whatever the UAVs observe: ``(actions, cells)``, each
        ``(A, n)`` int64 (row-major flat cells: where each UAV is before each of those moves),
        exactly the actions :meth:`act` returns at those steps as long as every UAV is in its
        cell of ``cells`` (a caller checks that). ``None`` when the moves depend on the
        episode (the default: most algorithms). ``infos`` are the reset's, needed at ``start =
        0`` (before the first :meth:`act`); calling this changes nothing :meth:`act` does."""
        return None

    def _on_lost(
        self, lost: list[str], live: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> None:
        """``lost`` UAVs left the episode since the last step (``live``: those remaining)."""

    def _on_guard(self, agent: str) -> None:
        """The battery guard takes ``agent`` over in this step (it flies home and recharges;
        the policy gets it back at the ground station)."""

    def _live(self, observations: Mapping[str, Any]) -> list[str]:
        """The UAVs to act for, in index order: in ``observations`` and in ``env.agents`` (in
        the step a UAV is lost the env still returns its observation, but it takes no more
        actions)."""
        if self._env is None:
            raise RuntimeError(f"{self.name}: call reset(env, seed) before act()")
        return live_agents(self._agents, observations, self._env)

    def _mission_cells(self, origin: Cell) -> np.ndarray:
        """``(L, W)`` bool: the cells worth sending a UAV in ``origin`` to: enterable, reachable
        from ``origin`` and, under the battery guard, visitable on one full battery from the
        ground station (module docstring). All True on an obstacle-free grid without
        ``flight_time``."""
        mask = self._paths.reachable_from(origin)
        if self._guard.active:
            from_gs = self._paths.distances_from(self._guard.ground_station)
            # Visitable on one full battery: the guard lets the UAV enter a cell at distance d
            # with battery full - d iff full - (d - 1) > (d - 1) + margin.
            mask = mask & (2.0 * from_gs + (self._guard.margin - 2) < self._guard.full)
        return mask

    @staticmethod
    def _cell(infos: Mapping[str, Mapping[str, Any]], agent: str) -> Cell:
        row, col = infos[agent]["cell"]
        return (int(row), int(col))

    def _neighbours(self, info: Mapping[str, Any]) -> tuple[str, ...]:
        """The holders linked to a UAV this step, by name (:func:`neighbour_names`); the names
        of a 0/1 row are memoised on its bytes (a team has few link patterns)."""
        value = info.get("neighbours")
        if not isinstance(value, np.ndarray):
            return neighbour_names(value, self._holders)
        cache = self._neighbour_cache
        key = value.tobytes()
        names = cache.get(key)
        if names is None:
            if len(cache) >= _NEIGHBOUR_CACHE_SIZE:
                cache.clear()
            names = cache[key] = neighbour_names(value, self._holders)
        return names
