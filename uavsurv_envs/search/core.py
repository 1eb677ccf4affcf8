"""Batched core of the cooperative search: ``N`` independent episodes stepped in one numpy call.

The :class:`SearchCore` holds the whole world state in arrays with a leading batch axis
(shapes are written as ``(N, ...)``); the PettingZoo env is its batch-of-one view and the vector
environment (:mod:`uavsurv_envs.vector`) a batch of many. There is no Python loop over cells;
the only per-episode loop draws random numbers from each episode's own generator.

One step (thesis Fig. 4.1 and section 3.2.3), for every UAV at once:

1. move by its action (0 stay, 1 north/row-1, 2 south/row+1, 3 west/col-1, 4 east/col+1; a
   move off the grid leaves the UAV in place);
2. take one binary observation of the cell it is in (Eq. 3.4);
3. update its own map by Bayes' rule (Eq. 4.1, in log-odds) and stamp the cell with the step;
4. communicate: one synchronous hop over the range-limited graph (section 3.2.6) and merge
   (section 4.3) -- observation records always travel with the maps, so that every holder knows
   how many positive and negative observations of each cell it has heard of;
5. declare cells with ``P >= theta_plus`` (Eq. 3.9) and end the episode when a holder (or, with
   ``termination="team"``, the team together) has declared ``n_targets`` cells.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs.search import comms, merging, sensor_log
from uavsurv_envs.search.config import N_CHANNELS, SearchConfig
from uavsurv_envs.search.occupancy import (
    DECLARE_TOL,
    LOGODDS_CAP,
    log_likelihood_ratios,
    prob_from_logodds,
    threshold_logodds,
)

_CHUNK_ELEMENTS = 1 << 21
"""Work arrays of the limited-range merge are cut into pieces of about this many elements."""

# Action table: 0 stay, 1 north, 2 south, 3 west, 4 east.
D_ROW = np.array([0, -1, 1, 0, 0], dtype=np.int64)
D_COL = np.array([0, 0, 0, -1, 1], dtype=np.int64)
N_ACTIONS = 5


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
        log: every UAV's observation log (:class:`~uavsurv_envs.search.sensor_log.SensorLog`).
        known: ``(N, H, A)`` int64, the step up to which holder h knows origin o's observations.
        cnt_pos, cnt_neg: ``(N, H, K, C)`` int32 observations of each cell known to each holder,
            per sensor class (UAVs with equal ``(p, q)`` form a class; K = 1 for a homogeneous
            team).
        team_declared: ``(N, C)`` bool, cells declared by some holder so far.
        links: ``(N, H, H)`` bool direct links this step (no diagonal).
        adjacency: ``(N, H, H)`` bool who merged with whom this step (diagonal True).
        detection: ``(N, A)`` int8 last sensor outcome (-1 before the first step).
        t: ``(N,)`` int64 steps taken.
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
        self.comm_enabled = cfg.merge != "none"
        self.topology = comms.topology_mask(a, cfg.ground_station is not None, cfg.comm_topology)
        self.gs_cell = (
            -1
            if cfg.ground_station is None
            else cfg.ground_station[0] * self.cols + cfg.ground_station[1]
        )
        self.fixed_targets = (
            None
            if cfg.target_cells is None
            else np.array([r * self.cols + col for r, col in cfg.target_cells], dtype=np.int64)
        )
        if isinstance(cfg.start, str):
            self.fixed_start = None
        else:
            self.fixed_start = np.array(
                [r * self.cols + col for r, col in cfg.start], dtype=np.int64
            )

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
        self._obs_llr = np.zeros((n, a))  # log-likelihood ratio of this step's observations
        self.t = np.zeros(n, dtype=np.int64)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.rngs: list[np.random.Generator | None] = [None] * n

        self._bi = np.arange(n)[:, None]  # (N, 1)
        self._ai = np.arange(a)[None, :]  # (1, A)
        self._eye = np.broadcast_to(np.eye(h, dtype=bool), (n, h, h))
        # Holders that communicate at all, and the adjacency of a complete graph among them:
        # when the step's adjacency equals it, the merges take their O(H C) fast path.
        self.participants = np.zeros(h, dtype=bool)
        if self.comm_enabled:
            self.participants[:a] = cfg.comm_topology in ("uav", "both") or a == 1
            if cfg.ground_station_links:
                self.participants[a] = True
                if cfg.comm_topology == "ground_station" and a > 1:
                    self.participants[:a] = False  # UAVs never talk to each other directly
        self._full_adjacency = np.eye(h, dtype=bool) | np.outer(
            self.participants, self.participants
        )
        self._always_full = False
        # A range at least the grid's diagonal links every pair wherever they are (the ground
        # station is a cell of the grid too): such lossless links are the same every step.
        covers = comms.range_covers_grid(cfg.comm_range, cfg.zero_range, cfg.grid_shape)
        if self.comm_enabled and covers and cfg.packet_loss == 0.0:
            # Test completeness once.
            self._always_full = bool(
                (self._adjacency_from_links(self.topology[None]) == self._full_adjacency).all()
            )
        # With a complete graph every step, the participants' maps are identical after every
        # merge (for the rules that give every receiver the same value), hence before the next
        # one they differ only in the cells just observed: the merge then runs on those A
        # columns only ("dirty cells"), which is exact and O(H A) instead of O(H C).
        self._dirty_cells = self._always_full and (
            cfg.merge in ("bu", "sdm")
            or (
                cfg.merge in ("avg", "wiog")
                and cfg.avg_unvisited == "ignore"
                and cfg.merge_receivers == "all"
            )
        )
        self._part_idx = np.flatnonzero(self.participants)
        self._pair_i, self._pair_j = np.triu_indices(h, 1)
        self.column_merge = True
        """Merge only the columns where linked holders disagree (exact; ``False`` runs the
        dense ``O(N H^2 C)`` merge, kept as the reference the tests compare with)."""
        if self._always_full:
            self._const_links = np.broadcast_to(self.topology, (n, h, h)).copy()
            self._const_adj = np.broadcast_to(self._full_adjacency, (n, h, h)).copy()
        # Available moves of every cell: (C, 5) int8, and where each action leads: (C, 5).
        row, col = np.divmod(np.arange(c), self.cols)
        new_row, new_col = row[:, None] + D_ROW, col[:, None] + D_COL
        inside = (new_row >= 0) & (new_row < self.rows) & (new_col >= 0) & (new_col < self.cols)
        self._move_table = np.where(inside, new_row * self.cols + new_col, np.arange(c)[:, None])
        self._mask_table = np.stack(
            [np.ones(c, dtype=bool), row > 0, row < self.rows - 1, col > 0, col < self.cols - 1],
            axis=1,
        ).astype(np.int8)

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
        self.logodds[slots] = 0.0
        self.stamps[slots] = 0
        self.known[slots] = 0
        self.cnt_pos[slots] = 0
        self.cnt_neg[slots] = 0
        self.team_declared[slots] = False
        self.detection[slots] = -1
        self.t[slots] = 0
        self.terminated[slots] = False
        self.truncated[slots] = False
        links = self._compute_links(draw_losses=False)
        self.links[slots] = links[slots]
        self.adjacency[slots] = self._adjacency_from_links(links)[slots]

    # ------------------------------------------------------------------ step
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every episode by one step.

        Args:
            actions: ``(N, A)`` integer actions in ``[0, 5)`` (validated by the caller).

        Returns:
            ``(rewards, terminated, truncated)``, each of shape ``(N,)``.
        """
        cfg = self.config
        bi, ai = self._bi, self._ai
        # 1. move (a move off the grid stays: see the move table)
        self.pos = self._move_table[self.pos, actions]
        self.t += 1
        t = self.t[:, None]
        # 2. observe (Eq. 3.4): one uniform per UAV from each episode's generator
        u = np.empty((self.n_envs, self.n_uavs))
        for b, rng in enumerate(self.rngs):
            u[b] = rng.random(self.n_uavs)
        occupied = self.targets[bi, self.pos]  # (N, A)
        detect = u < np.where(occupied, self.p, self.q)
        self.detection = detect.astype(np.int8)
        # 3. own update (Eq. 4.1 in log-odds); (b, i) pairs are unique, so no index collisions
        pos = self.pos
        self._obs_llr = llr = np.where(detect, self.l_pos, self.l_neg)  # (N, A)
        if cfg.merge != "sdm":
            cell = self.logodds[bi, ai, pos] + llr
            self.logodds[bi, ai, pos] = np.minimum(np.maximum(cell, -LOGODDS_CAP), LOGODDS_CAP)
        self.stamps[bi, ai, pos] = t
        self.log.record(self.t, pos, detect)
        if not self._always_full:
            known = self.known.copy()
            known[bi, ai, ai] = t
        # 4. communicate and merge (section 4.3)
        if self._always_full:
            self.adjacency = adj = self._const_adj
            self.links = self._const_links
            self._learn_all(detect)
            if self._dirty_cells:
                self._merge_observed_cells(adj)
                return self._finish_step()
            full = self.participants
        else:
            self.links = self._compute_links(draw_losses=True)
            self.adjacency = adj = self._adjacency_from_links(self.links)
            full = self.participants if (adj == self._full_adjacency).all() else None
            if self.comm_enabled:
                known = sensor_log.newest_prefixes(known, adj)
            sensor_log.learn(
                self.log,
                self.known,
                known,
                self.origin_class,
                self.cnt_pos,
                self.cnt_neg,
                stamps=self.stamps if cfg.merge == "sdm" else None,
            )
            self.known = known
        if self.comm_enabled and cfg.merge != "sdm":
            if full is None and self.column_merge:
                self._merge_differing_columns(adj)
            else:
                fresh = np.zeros(self.logodds.shape)
                fresh[bi, ai, pos] = self._obs_llr
                self.logodds, self.stamps = self._merge(
                    self.logodds, self.stamps, adj, full, self.t, fresh
                )
        if cfg.merge == "sdm":  # stamps were raised by sensor_log.learn
            self.logodds = self._logodds_from_records()
        return self._finish_step()

    def _merge(
        self,
        logodds: np.ndarray,
        stamps: np.ndarray,
        adj: np.ndarray,
        full: np.ndarray | None,
        now: np.ndarray,
        fresh_llr: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The configured map merge (BU, AVG or WIOG) of ``(N', H, C')`` maps; ``now`` ``(N',)``
        and ``fresh_llr`` ``(N', H, C')`` describe this step's own observations."""
        cfg = self.config
        fresh = {"now": now, "fresh_llr": fresh_llr}
        if cfg.merge == "bu":
            return merging.merge_belief_update(logodds, stamps, adj, full, **fresh)
        kw = {**fresh, "receivers": cfg.merge_receivers}
        if cfg.merge == "avg":
            return merging.merge_average(logodds, stamps, adj, cfg.avg_unvisited, full, **kw)
        return merging.merge_wiog(
            logodds, stamps, adj, cfg.wiog_weight, cfg.avg_unvisited, full, **kw
        )

    def _fresh_columns(self, b: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """``(M, H, K)`` log-likelihood ratios of this step's own observations in the columns
        ``(b[m], cells[m, k])`` (0 for holders that did not observe that cell)."""
        a = self.n_uavs
        out = np.zeros((b.shape[0], self.n_holders, cells.shape[1]))
        observed = self.pos[b][:, :, None] == cells[:, None, :]  # (M, A, K)
        out[:, :a] = np.where(observed, self._obs_llr[b][:, :, None], 0.0)
        return out

    def _merge_differing_columns(self, adj: np.ndarray) -> None:
        """The general merge restricted to the (episode, holder, cell) triples that trigger, in
        place: holders with a linked neighbour whose time stamp differs from theirs, or that
        observed the cell in this step together with a linked neighbour.

        Every rule of section 4.3 acts on each cell independently, and a holder for which
        nothing triggers keeps its value (:mod:`~uavsurv_envs.search.merging`). Merging only
        these receivers is therefore exact, and its cost follows the number of cells on which
        linked UAVs disagree -- a handful per step once they have met -- times their numbers of
        neighbours, instead of ``N H^2 C``: each receiver's neighbourhood is a list of its links
        (:class:`~uavsurv_envs.search.merging.Groups`), so memory grows with the links too. The
        linked pairs are compared in chunks.
        """
        pair_linked = adj[:, self._pair_i, self._pair_j] | adj[:, self._pair_j, self._pair_i]
        pb, pk = np.nonzero(pair_linked)  # linked holder pairs (episode, pair)
        if pb.size == 0:
            return
        h, c = self.n_holders, self.n_cells
        hi, hj = self._pair_i[pk], self._pair_j[pk]
        lo, st = self.logodds, self.stamps
        chunk = max(1, _CHUNK_ELEMENTS // c)
        found = []
        for k in range(0, pb.size, chunk):
            b, i, j = pb[k : k + chunk], hi[k : k + chunk], hj[k : k + chunk]
            si, sj = st[b, i], st[b, j]  # (P', C)
            now = self.t[b][:, None]
            p_idx, cells = np.nonzero((si != sj) | ((si == now) & (sj == now)))
            base = b[p_idx] * h
            found += [(base + i[p_idx]) * c + cells, (base + j[p_idx]) * c + cells]
        receivers = np.unique(np.concatenate(found))
        if receivers.size == 0:
            return
        b_g, rest = np.divmod(receivers, h * c)
        h_g, c_g = np.divmod(rest, c)
        # Neighbour lists (the receiver included), in ascending holder index.
        degree = adj.sum(axis=2).reshape(-1)  # (N H,)
        row_start = np.concatenate([[0], np.cumsum(degree)])
        neighbours = np.nonzero(adj)[2]
        key = b_g * h + h_g
        lengths = degree[key]
        starts = np.cumsum(lengths) - lengths
        group = np.repeat(np.arange(receivers.size), lengths)
        offsets = np.arange(group.size) - starts[group]
        sender = neighbours[row_start[key][group] + offsets]
        b_e, c_e = b_g[group], c_g[group]
        fresh = np.zeros(group.size)
        uav = sender < self.n_uavs
        bu, su = b_e[uav], sender[uav]
        fresh[uav] = np.where(self.pos[bu, su] == c_e[uav], self._obs_llr[bu, su], 0.0)
        groups = merging.Groups(
            starts=starts,
            group=group,
            sender=sender,
            logodds=lo[b_e, sender, c_e],
            stamps=st[b_e, sender, c_e],
            fresh_llr=fresh,
            own_logodds=lo[b_g, h_g, c_g],
            own_stamps=st[b_g, h_g, c_g],
            now=self.t[b_g],
        )
        cfg = self.config
        new_lo, new_st = merging.merge_groups(
            cfg.merge,
            groups,
            weight=cfg.wiog_weight,
            unvisited=cfg.avg_unvisited,
            receivers=cfg.merge_receivers,
        )
        lo[b_g, h_g, c_g] = new_lo
        st[b_g, h_g, c_g] = new_st

    def _learn_all(self, detect: np.ndarray) -> None:
        """Complete graph: every participant hears every UAV's observation of this step (the
        record windows are all one event long)."""
        t = self.t[:, None, None]
        b = self._bi[:, :, None]  # (N, 1, 1)
        h = self._part_idx[None, :, None]  # (1, P, 1)
        k = self.origin_class[None, None, :]  # (1, 1, A)
        c = self.pos[:, None, :]  # (N, 1, A)
        d = np.broadcast_to(detect[:, None, :], (self.n_envs, h.shape[1], self.n_uavs))
        np.add.at(self.cnt_pos, (b, h, k, c), d)
        np.add.at(self.cnt_neg, (b, h, k, c), ~d)
        self.known[:, self._part_idx, :] = t
        if self.config.merge == "sdm":
            self.stamps[b, h, c] = t

    def _merge_observed_cells(self, adj: np.ndarray) -> None:
        """The merge restricted to the columns of the cells observed this step (exact under the
        complete-graph invariant, see ``_dirty_cells``); duplicate columns merge alike."""
        cfg = self.config
        b = self._bi[:, :, None]  # (N, 1, 1)
        h = np.arange(self.n_holders)[None, :, None]  # (1, H, 1)
        c = self.pos[:, None, :]  # (N, 1, A)
        lo, st = self.logodds[b, h, c], self.stamps[b, h, c]  # (N, H, A)
        if cfg.merge == "sdm":  # occupancy from the integer counts of these cells
            lo = self._sdm_logodds(self.cnt_pos[b, h, :, c], self.cnt_neg[b, h, :, c])
        else:
            fresh = self._fresh_columns(np.arange(self.n_envs), self.pos)
            lo, st = self._merge(lo, st, adj, self.participants, self.t, fresh)
        self.logodds[b, h, c] = lo
        self.stamps[b, h, c] = st

    def _finish_step(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cfg = self.config
        # 5. declarations (Eq. 3.9) and the end of the search (Eq. 3.8)
        declared = self.logodds[:, : self.n_active] >= self.theta_logodds  # (N, Ha, C)
        new = declared.any(axis=1) & ~self.team_declared
        n_true = (new & self.targets).sum(axis=1)
        n_false = new.sum(axis=1) - n_true
        self.team_declared |= new
        b_targets = cfg.n_targets
        if b_targets == 0:
            finished = np.zeros(self.n_envs, dtype=bool)
        elif cfg.termination == "any_holder":
            finished = (declared.sum(axis=2) >= b_targets).any(axis=1)
        else:
            finished = self.team_declared.sum(axis=1) >= b_targets
        rewards = cfg.reward_correct * n_true - cfg.penalty_false * n_false - cfg.penalty_time
        self.terminated = finished
        self.truncated = ~finished & (self.t >= cfg.max_cycles)
        return rewards.astype(np.float64), self.terminated.copy(), self.truncated.copy()

    # ------------------------------------------------------------------ comms
    def _compute_links(self, draw_losses: bool) -> np.ndarray:
        cfg = self.config
        if not self.comm_enabled:
            return np.zeros((self.n_envs, self.n_holders, self.n_holders), dtype=bool)
        if cfg.ground_station is not None:
            hpos = np.concatenate(
                [self.pos, np.full((self.n_envs, 1), self.gs_cell, dtype=np.int64)], axis=1
            )
        else:
            hpos = self.pos
        rows, cols = np.divmod(hpos, self.cols)
        links = comms.in_range(rows, cols, cfg.comm_range, cfg.zero_range == "same_cell")
        links &= self.topology
        if draw_losses and cfg.packet_loss > 0.0:
            links = comms.drop_links(links, cfg.packet_loss, self.rngs)
        return links

    def _adjacency_from_links(self, links: np.ndarray) -> np.ndarray:
        adj = links | self._eye
        if self.config.relay == "connected":
            adj = comms.connected_closure(adj)
        return adj

    def _logodds_from_records(self) -> np.ndarray:
        """Sensed data merging: P from all known observations, ``(N, H, C)``."""
        return self._sdm_logodds(np.moveaxis(self.cnt_pos, 2, -1), np.moveaxis(self.cnt_neg, 2, -1))

    def _sdm_logodds(self, pos: np.ndarray, neg: np.ndarray) -> np.ndarray:
        """Repeated Eq. 4.1 is a sum of log-likelihood ratios: ``sum_k n_pos[k] l_pos[k] +
        n_neg[k] l_neg[k]`` over sensor classes (last axis), accumulated in a fixed order so
        that equal counts give bit-identical maps whichever path computed them."""
        lo = np.zeros(pos.shape[:-1])
        for k in range(pos.shape[-1]):
            lo += pos[..., k] * self.class_l_pos[k]
            lo += neg[..., k] * self.class_l_neg[k]
        return np.minimum(np.maximum(lo, -LOGODDS_CAP), LOGODDS_CAP)

    # ------------------------------------------------------------------ views
    def action_masks(self, slot: int | None = None) -> np.ndarray:
        """``(N, A, 5)`` int8: which moves stay on the grid (stay is always available); with
        ``slot``, episode ``slot``'s ``(A, 5)`` only."""
        return self._mask_table[self.pos if slot is None else self.pos[slot]]

    def probabilities(self) -> np.ndarray:
        """``(N, H, C)`` float64 occupancy probabilities of all holders."""
        return prob_from_logodds(self.logodds)

    def staleness(self) -> np.ndarray:
        """``(N, H, C)`` float32 normalised age of each cell's information in [0, 1]:
        ``(t - stamp) / max_cycles``, and 1 for never-updated cells (``t <= max_cycles``)."""
        return self._staleness(self.t, self.stamps)

    def _staleness(self, t: np.ndarray, stamps: np.ndarray) -> np.ndarray:
        age = (t[:, None, None] - stamps).astype(np.float32)
        age *= np.float32(1.0 / self.config.max_cycles)
        age[stamps == 0] = 1.0
        return age

    def observations(self, slots: np.ndarray | None = None) -> np.ndarray:
        """``(N, A, 5, L, W)`` float32 observations of all UAVs (channels documented in the env),
        or only of the episodes in ``slots`` (``(len(slots), A, 5, L, W)``)."""
        a, c = self.n_uavs, self.n_cells
        if slots is None:
            lo, pos, links, t, stamps = self.logodds, self.pos, self.links, self.t, self.stamps
        else:
            slots = np.asarray(slots, dtype=np.int64)
            lo, pos, links = self.logodds[slots], self.pos[slots], self.links[slots]
            t, stamps = self.t[slots], self.stamps[slots]
        n = pos.shape[0]
        obs = np.zeros((n, a, N_CHANNELS, c), dtype=np.float32)
        # float32 output: P = (1 + tanh(l / 2)) / 2 is exact to float32 precision and cheap.
        np.tanh(lo[:, :a] * 0.5, out=obs[:, :, 0], casting="same_kind")
        obs[:, :, 0] += 1.0
        obs[:, :, 0] *= 0.5
        obs[np.arange(n)[:, None], self._ai, 1, pos] = 1.0
        b, i, j = np.nonzero(links[:, :a, :a])  # teammates (no diagonal)
        obs[b, i, 2, pos[b, j]] = 1.0
        obs[:, :, 3] = self._staleness(t, stamps[:, :a])
        if self.gs_cell >= 0:
            obs[:, :, 4, self.gs_cell] = 1.0
        return obs.reshape(n, a, N_CHANNELS, self.rows, self.cols)

    def state_channels(self) -> int:
        return self.n_uavs + 2 * self.n_holders + 1 + int(self.config.state_targets)

    def state(self, slots: np.ndarray | list[int] | None = None) -> np.ndarray:
        """``(N, S, L, W)`` float32 global view: one position channel per UAV, the occupancy map
        and the staleness of every holder, the ground-station cell, and (with
        ``state_targets=True``) the true target layout; with ``slots``, of those episodes only
        (``(len(slots), S, L, W)``)."""
        if slots is None:
            pos, lo, t, stamps, targets = self.pos, self.logodds, self.t, self.stamps, self.targets
        else:
            slots = np.asarray(slots, dtype=np.int64)
            pos, lo, t, stamps = (
                self.pos[slots],
                self.logodds[slots],
                self.t[slots],
                self.stamps[slots],
            )
            targets = self.targets[slots]
        n, a, h, c = pos.shape[0], self.n_uavs, self.n_holders, self.n_cells
        out = np.zeros((n, self.state_channels(), c), dtype=np.float32)
        out[np.arange(n)[:, None], self._ai, pos] = 1.0
        prob_from_logodds(lo, out=out[:, a : a + h])
        out[:, a + h : a + 2 * h] = self._staleness(t, stamps)
        if self.gs_cell >= 0:
            out[:, a + 2 * h, self.gs_cell] = 1.0
        if self.config.state_targets:
            out[:, a + 2 * h + 1] = targets
        return out.reshape(n, -1, self.rows, self.cols)

    def declared_by(self, b: int) -> np.ndarray:
        """``(Ha, C)`` bool cells each active holder of episode ``b`` currently declares."""
        return self.logodds[b, : self.n_active] >= self.theta_logodds

    def episode_stats(self, b: int) -> dict:
        """Metrics of episode ``b`` (call when it has ended), as in section 5.4.1.

        ``declared_cells`` are those of the first holder that reached ``n_targets`` declared
        cells (``termination="any_holder"``), else the team's declared cells.
        """
        cfg = self.config
        declared_holder = None
        if self.terminated[b] and cfg.termination == "any_holder" and cfg.n_targets > 0:
            per_holder = self.declared_by(b)
            counts = per_holder.sum(axis=1)
            declared_holder = int(np.argmax(counts >= cfg.n_targets))
            cells = np.flatnonzero(per_holder[declared_holder])
        else:
            cells = np.flatnonzero(self.team_declared[b])
        targets = np.flatnonzero(self.targets[b])
        false = np.setdiff1d(cells, targets)
        missed = np.setdiff1d(targets, cells)
        true_counts = self.log.cell_counts(b, int(self.t[b]), self.n_cells)
        holder_names = [f"uav_{i}" for i in range(self.n_uavs)] + ["ground_station"]
        return {
            "search_time": int(self.t[b]),
            "terminated": bool(self.terminated[b]),
            "truncated": bool(self.truncated[b]),
            "declared_by": None if declared_holder is None else holder_names[declared_holder],
            "declared_cells": [tuple(int(x) for x in divmod(int(k), self.cols)) for k in cells],
            "n_declared": int(cells.size),
            "false_declarations": int(false.size),
            "missed_targets": int(missed.size),
            "error": bool(false.size > 0),
            "fdr": float(false.size / cfg.n_targets) if cfg.n_targets > 0 else 0.0,
            "target_cells": [tuple(int(x) for x in divmod(int(k), self.cols)) for k in targets],
            "obs_std": float(true_counts.std()),
            "obs_mean": float(true_counts.mean()),
        }
