"""Batched core of the cooperative search: ``N`` independent episodes stepped in one numpy call.

The :class:`SearchCore` holds the whole world state in arrays with a leading batch axis
(shapes are written as ``(N, ...)``); the PettingZoo env is its batch-of-one view and the vector
environment (:mod:`uavsurv_envs.vector`) a batch of many. There is no Python loop over cells;
the only per-episode loop draws random numbers from each episode's own generator.

One step (thesis Fig. 4.1 and section 3.2.3), for every UAV at once:

1. move by its action (:mod:`~uavsurv_envs.search.actions`; a move off the grid stays);
2. take one binary reading of the cell it is in (Eq. 3.4);
3. update its own map by Bayes' rule (Eq. 4.1 in log-odds,
   :mod:`~uavsurv_envs.search.occupancy`) and stamp the cell with the step;
4. communicate: one synchronous hop over the range-limited graph (section 3.2.6) and merge
   (section 4.3) -- :mod:`~uavsurv_envs.search.communication`;
5. declare cells with ``P >= theta_plus`` (Eq. 3.9) and end the episode when a holder (or, with
   ``termination="team"``, the team together) has declared ``n_targets`` cells --
   :mod:`~uavsurv_envs.search.reward`.

What the agents see is built by :mod:`~uavsurv_envs.search.views`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs.search import actions, reward, sensor_log, views
from uavsurv_envs.search.communication import Communication
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.occupancy import (
    DECLARE_TOL,
    bayes_update_logodds,
    log_likelihood_ratios,
    prob_from_logodds,
    threshold_logodds,
)

N_ACTIONS = actions.N_ACTIONS


class SearchCore:
    """World state and dynamics of ``n_envs`` cooperative-search episodes.

    Args:
        config: the validated configuration.
        n_envs: number of episodes in the batch.

    Attributes (all with the batch axis first):
        pos: ``(N, A)`` flat cell index ``row * W + col`` of each UAV.
        targets: ``(N, C)`` bool, the true target layout.
        logodds: ``(N, H, C)`` float64 search maps of the holders (UAVs, then ground station).
        stamps: ``(N, H, C)`` int64 time stamps (0 = never updated).
        log: every UAV's sensor log (:class:`~uavsurv_envs.search.sensor_log.SensorLog`).
        known: ``(N, H, A)`` int64, the step up to which holder h knows origin o's readings.
        cnt_pos, cnt_neg: ``(N, H, K, C)`` int32 readings of each cell known to each holder,
            per sensor class (UAVs with equal ``(p, q)`` form a class; K = 1 for a homogeneous
            team).
        team_declared: ``(N, C)`` bool, cells declared by some holder so far.
        links: ``(N, H, H)`` bool direct links this step (no diagonal).
        adjacency: ``(N, H, H)`` bool who merged with whom this step (diagonal True).
        detection: ``(N, A)`` int8 last sensor outcome (-1 before the first step).
        obs_llr: ``(N, A)`` float64 log-likelihood ratio of each UAV's last reading.
        t: ``(N,)`` int64 steps taken.
        comm: the :class:`~uavsurv_envs.search.communication.Communication` stage.
    """

    def __init__(self, config: SearchConfig, n_envs: int = 1) -> None:
        self.config = cfg = config
        self.n_envs = n = int(n_envs)
        self.n_uavs = a = cfg.n_uavs
        self.n_holders = h = cfg.n_holders
        self.rows, self.cols = cfg.grid_shape
        self.n_cells = c = cfg.n_cells
        sensors = np.array(cfg.sensors, dtype=np.float64)  # (A, 2)
        self.p = sensors[:, 0]
        self.q = sensors[:, 1]
        self.l_pos, self.l_neg = log_likelihood_ratios(self.p, self.q)  # (A,)
        classes, self.origin_class = np.unique(sensors, axis=0, return_inverse=True)
        self.origin_class = self.origin_class.reshape(-1).astype(np.int64)  # (A,)
        self.class_l_pos, self.class_l_neg = log_likelihood_ratios(classes[:, 0], classes[:, 1])
        k = len(classes)
        self.theta_logodds = threshold_logodds(cfg.theta_plus) - DECLARE_TOL
        # Holders that can declare: the UAVs, and the ground station when it merges maps.
        self.n_active = a + int(cfg.ground_station_links)
        self.gs_cell = -1 if cfg.ground_station is None else self.flat(cfg.ground_station)
        self.fixed_targets = (
            None if cfg.target_cells is None else np.array([self.flat(x) for x in cfg.target_cells])
        )
        self.fixed_start = (
            None if isinstance(cfg.start, str) else np.array([self.flat(x) for x in cfg.start])
        )
        self.move_table = actions.move_table(cfg.grid_shape)  # (C, 5)
        self.mask_table = actions.mask_table(cfg.grid_shape)  # (C, 5)

        self.pos = np.zeros((n, a), dtype=np.int64)
        self.targets = np.zeros((n, c), dtype=bool)
        self.logodds = np.zeros((n, h, c), dtype=np.float64)
        self.stamps = np.zeros((n, h, c), dtype=np.int64)
        self.log = sensor_log.SensorLog(n, a, min(cfg.max_cycles, 1024))
        self.known = np.zeros((n, h, a), dtype=np.int64)
        self.cnt_pos = np.zeros((n, h, k, c), dtype=np.int32)
        self.cnt_neg = np.zeros((n, h, k, c), dtype=np.int32)
        self.team_declared = np.zeros((n, c), dtype=bool)
        self.links = np.zeros((n, h, h), dtype=bool)
        self.adjacency = np.broadcast_to(np.eye(h, dtype=bool), (n, h, h)).copy()
        self.detection = np.full((n, a), -1, dtype=np.int8)
        self.obs_llr = np.zeros((n, a))
        self.t = np.zeros(n, dtype=np.int64)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._bi = np.arange(n)[:, None]  # (N, 1)
        self._ai = np.arange(a)[None, :]  # (1, A)
        self.comm = Communication(cfg, n)

    def flat(self, cell: tuple[int, int]) -> int:
        """Flat index ``row * W + col`` of a ``(row, col)`` cell."""
        return int(cell[0]) * self.cols + int(cell[1])

    # ------------------------------------------------------------------ reset
    def reset(self, slots: np.ndarray | list[int], rngs: list[np.random.Generator]) -> None:
        """Start new episodes in ``slots``; ``rngs[k]`` becomes the generator of ``slots[k]``."""
        cfg = self.config
        slots = np.asarray(slots, dtype=np.int64)
        for b, rng in zip(slots, rngs, strict=True):
            self.rngs[b] = rng
            self.targets[b] = False
            if self.fixed_targets is not None:
                self.targets[b, self.fixed_targets] = True
            elif cfg.n_targets > 0:
                self.targets[b, rng.choice(self.n_cells, size=cfg.n_targets, replace=False)] = True
            if self.fixed_start is not None:
                self.pos[b] = self.fixed_start
            elif cfg.start == "ground_station":
                self.pos[b] = self.gs_cell
            else:
                self.pos[b] = rng.integers(0, self.n_cells, size=self.n_uavs)
        for name in ("logodds", "stamps", "known", "cnt_pos", "cnt_neg", "t"):
            getattr(self, name)[slots] = 0
        self.team_declared[slots] = False
        self.detection[slots] = -1
        self.terminated[slots] = False
        self.truncated[slots] = False
        self.comm.reset(self, slots)

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every episode by one step (module docstring).

        Args:
            actions: ``(N, A)`` integer actions in ``[0, 5)`` (validated by the caller).

        Returns:
            ``(rewards, terminated, truncated)``, each of shape ``(N,)``.
        """
        bi, ai = self._bi, self._ai
        # 1. move
        self.pos = pos = self.move_table[self.pos, actions]
        self.t += 1
        # 2. read the sensor (Eq. 3.4): one uniform per UAV from each episode's generator
        u = np.empty((self.n_envs, self.n_uavs))
        for b, rng in enumerate(self.rngs):
            u[b] = rng.random(self.n_uavs)
        detect = u < np.where(self.targets[bi, pos], self.p, self.q)  # (N, A)
        self.detection = detect.astype(np.int8)
        # 3. own update (Eq. 4.1); (b, i) pairs are unique, so no index collisions
        self.obs_llr = np.where(detect, self.l_pos, self.l_neg)  # (N, A)
        if self.comm.rule is None or self.comm.rule.merges_values:
            self.logodds[bi, ai, pos] = bayes_update_logodds(
                self.logodds[bi, ai, pos], detect, self.l_pos, self.l_neg
            )
        self.stamps[bi, ai, pos] = self.t[:, None]
        self.log.record(self.t, pos, detect)
        # 4. communicate and merge (section 4.3)
        self.comm.run(self, detect)
        # 5. declarations (Eq. 3.9), the end of the search (Eq. 3.8), rewards
        return reward.declare(self)

    # ------------------------------------------------------------------ views
    def action_masks(self, slot: int | None = None) -> np.ndarray:
        """``(N, A, 5)`` int8: which moves stay on the grid (stay is always available); with
        ``slot``, episode ``slot``'s ``(A, 5)`` only."""
        return self.mask_table[self.pos if slot is None else self.pos[slot]]

    def probabilities(self) -> np.ndarray:
        """``(N, H, C)`` float64 occupancy probabilities of all holders."""
        return prob_from_logodds(self.logodds)

    def staleness(self) -> np.ndarray:
        """``(N, H, C)`` float32 normalised age of each cell's information (views.staleness)."""
        return views.staleness(self.t, self.stamps, self.config.max_cycles)

    def observations(self, slots: np.ndarray | list[int] | None = None) -> np.ndarray:
        """``(N, A, 5, L, W)`` float32 observations of every UAV (:func:`views.observations`)."""
        return views.observations(self, slots)

    def state_channels(self) -> int:
        return views.state_channels(self.config)

    def state(self, slots: np.ndarray | list[int] | None = None) -> np.ndarray:
        """``(N, S, L, W)`` float32 global view (:func:`views.state`)."""
        return views.state(self, slots)

    def declared_by(self, b: int) -> np.ndarray:
        """``(Ha, C)`` bool cells each active holder of episode ``b`` currently declares."""
        return reward.declared_by(self, b)

    def episode_stats(self, b: int) -> dict[str, Any]:
        """Metrics of episode ``b`` (:func:`reward.episode_stats`)."""
        return reward.episode_stats(self, b)
