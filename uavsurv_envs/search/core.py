"""Batched core of the cooperative search: ``N`` independent episodes stepped in one numpy call.

The :class:`SearchCore` holds the whole world state in arrays with a leading batch axis
(shapes are written as ``(N, ...)``); the PettingZoo env is its batch-of-one view and the vector
environment (:mod:`uavsurv_envs.vector`) a batch of many. There is no Python loop over cells;
the only per-episode loop draws random numbers from each episode's own generator.

One step (thesis Fig. 4.1 and section 3.2.3), for every UAV at once:

0. (chapter 7's missions, off by default) UAVs scheduled to fail at this step, or failing with
   ``uav_failure_prob``, are lost before they move (:meth:`SearchCore._losses`);
1. move by its action (:mod:`~uavsurv_envs.search.actions`; a move off the grid or into a cell
   that cannot be entered stays); with ``flight_time`` a step that starts and ends at the
   ground station is parked and recharges, any other step costs one unit of battery (never
   below 0), and a UAV whose battery is empty away from the station is lost here
   (:meth:`SearchCore._fly`);
2. take one binary reading of the cell it is in (Eq. 3.4; in an occluded cell with
   ``(occluded_p, occluded_q)``);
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
    LOGODDS_CAP,
    bayes_update_logodds,
    log_likelihood_ratios,
    prob_from_logodds,
    threshold_logodds,
)

N_ACTIONS = actions.N_ACTIONS
_KERNELS = None  # uavsurv_envs.search.kernels once a compiled core is built


def _pcg64_states(rngs: list) -> np.ndarray | bool:
    """``(N,)`` uint64 state addresses of the episodes' generators when every one is a
    ``Generator`` over numpy's ``PCG64`` (the compiled draw applies), else ``False``."""
    if not all(type(r) is np.random.Generator and type(r.bit_generator) is np.random.PCG64
               for r in rngs):  # fmt: skip
        return False
    return np.array([r.bit_generator.ctypes.state_address for r in rngs], dtype=np.uint64)


def compilable(config: SearchConfig) -> bool:
    """Whether the compiled step covers a config (:mod:`~uavsurv_envs.search.kernels`): not
    with ``uav_failure_prob``, ``flight_time``, ``occluded_cells`` or ``comm_delay``, which run
    the numpy reference."""
    return (
        config.uav_failure_prob == 0.0
        and config.flight_time is None
        and not config.occluded_cells
        and config.comm_delay == 0
    )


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
        detection: ``(N, A)`` int8 last sensor outcome (-1 before the first step, and for a
            lost UAV).
        obs_llr: ``(N, A)`` float64 log-likelihood ratio of each UAV's last reading (0 for a
            lost UAV).
        t: ``(N,)`` int64 steps taken.
        alive: ``(N, A)`` bool, the UAVs not lost (all True unless a loss feature is on).
        lost_at: ``(N, A)`` int64 step at which each UAV was lost (0 = not lost).
        battery: ``(N, A)`` float64 remaining steps of flight (``flight_time``), in
            ``[0, flight_time]``, or None.
        enterable: ``(C,)`` bool cells a UAV may enter; occluded: ``(C,)`` bool occluded cells.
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
        self.enterable = cfg.enterable_cells  # (C,)
        self.occluded = cfg.occluded_mask  # (C,)
        self.has_obstacles = cfg.has_obstacles
        self.target_pool = np.flatnonzero(self.enterable)  # where targets and random starts go
        obstacles = self.enterable if self.has_obstacles else None
        self.move_table = actions.move_table(cfg.grid_shape, obstacles)  # (C, 5)
        self.mask_table = actions.mask_table(cfg.grid_shape, obstacles)  # (C, 5)
        self.stay_mask = np.eye(N_ACTIONS, dtype=np.int8)[actions.STAY]  # a lost UAV's mask
        if cfg.occluded_cells:
            self.occ_l_pos, self.occ_l_neg = log_likelihood_ratios(
                np.array(cfg.occluded_p), np.array(cfg.occluded_q)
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
        self.obs_llr = np.zeros((n, a))
        self.t = np.zeros(n, dtype=np.int64)
        self.alive = np.ones((n, a), dtype=bool)
        self.lost_at = np.zeros((n, a), dtype=np.int64)
        self.battery = None if cfg.flight_time is None else np.zeros((n, a))
        self.scheduled = [dict() for _ in range(n)]  # per episode {uav index: step of loss}
        self._any_scheduled = False  # any(self.scheduled), kept by reset (the only writer)
        self.terminated = np.zeros(n, dtype=bool)
        self.truncated = np.zeros(n, dtype=bool)
        self.rngs: list[np.random.Generator | None] = [None] * n
        self._bi = np.arange(n)[:, None]  # (N, 1)
        self._ai = np.arange(a)[None, :]  # (1, A)
        self.comm = Communication(cfg, n)
        self._loss_features = cfg.uav_failure_prob > 0.0 or cfg.flight_time is not None
        self.obs_channels = len(views.channels(cfg))
        self.inv_max_cycles = np.float32(1.0 / cfg.max_cycles)  # views.staleness's factor
        self.compiled = cfg.kernel == "numba" and compilable(cfg)
        """The compiled step (:mod:`~uavsurv_envs.search.kernels`) is used; it is bypassed for a
        step in which a UAV may be lost (scheduled failures) or with ``comm.column_merge`` off."""
        if self.compiled:
            self._kernel_setup()

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["_rng_states"] = None  # addresses of this process's generators
        state.pop("_scratch_buffers", None)  # work space only (see _scratch)
        return state

    def _scratch(self, name: str, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
        """A work buffer of ``shape`` kept between steps (never returned to a caller: whatever
        it held is overwritten by its next user), so that a per-step temporary of the maps'
        size is not a fresh allocation each step."""
        buffers = self.__dict__.setdefault("_scratch_buffers", {})
        buf = buffers.get(name)
        if buf is None or buf.shape != shape or buf.dtype != dtype:
            buf = buffers[name] = np.empty(shape, dtype=dtype)
        return buf

    def flat(self, cell: tuple[int, int]) -> int:
        """Flat index ``row * W + col`` of a ``(row, col)`` cell."""
        return int(cell[0]) * self.cols + int(cell[1])

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        slots: np.ndarray | list[int],
        rngs: list[np.random.Generator],
        failures: list[dict[int, int]] | None = None,
    ) -> None:
        """Start new episodes in ``slots``; ``rngs[k]`` becomes the generator of ``slots[k]``;
        ``failures[k]`` (optional) maps UAV indices of ``slots[k]`` to the step at which each is
        lost (validated by the caller)."""
        cfg = self.config
        slots = np.asarray(slots, dtype=np.int64)
        pool = self.target_pool
        self._update_rng_states(slots, rngs)
        if self.compiled:
            self._w_valid[slots] = False
            self._dirty_n[slots] = self._dirty.shape[1] + 1  # a new map: recompute it all
        for k, (b, rng) in enumerate(zip(slots, rngs, strict=True)):
            self.rngs[b] = rng
            self.targets[b] = False
            if self.fixed_targets is not None:
                self.targets[b, self.fixed_targets] = True
            elif cfg.n_targets > 0 and self.has_obstacles:
                self.targets[b, rng.choice(pool, size=cfg.n_targets, replace=False)] = True
            elif cfg.n_targets > 0:
                self.targets[b, rng.choice(self.n_cells, size=cfg.n_targets, replace=False)] = True
            if self.fixed_start is not None:
                self.pos[b] = self.fixed_start
            elif cfg.start == "ground_station":
                self.pos[b] = self.gs_cell
            elif self.has_obstacles:
                self.pos[b] = pool[rng.integers(0, pool.size, size=self.n_uavs)]
            else:
                self.pos[b] = rng.integers(0, self.n_cells, size=self.n_uavs)
            self.scheduled[b] = dict(failures[k]) if failures else {}
        self._any_scheduled = any(self.scheduled)
        self.alive[slots] = True
        self.lost_at[slots] = 0
        if self.battery is not None:
            self.battery[slots] = float(cfg.flight_time)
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
        self.t += 1
        if self.compiled and self.comm.column_merge and not self.losses_possible:
            return self._step_compiled(actions)
        self._reference_stepped = True
        if self.compiled:
            self._w_valid[:] = False  # the next compiled step compares whole maps
            self._dirty_n[:] = self._dirty.shape[1] + 1  # and the belief is recomputed
        # 0. losses at the start of the step (only with a loss feature on)
        if self.losses_possible:
            self._losses()
            actions = np.where(self.alive, actions, actions.dtype.type(0))
        # 1. move (a lost UAV stays where it was lost)
        start = self.pos
        self.pos = pos = self.move_table[self.pos, actions]
        if self.battery is not None:
            self._fly(start)
        alive = self.alive
        everyone = self._everyone_alive()
        # 2. read the sensor (Eq. 3.4): one uniform per UAV from each episode's generator
        u = np.empty((self.n_envs, self.n_uavs))
        for b, rng in enumerate(self.rngs):
            u[b] = rng.random(self.n_uavs)
        p, q, l_pos, l_neg = self.p, self.q, self.l_pos, self.l_neg
        if self.config.occluded_cells:  # the cell's sensor quality where it is occluded
            occ = self.occluded[pos]
            p = np.where(occ, self.config.occluded_p, p)
            q = np.where(occ, self.config.occluded_q, q)
            l_pos = np.where(occ, self.occ_l_pos, l_pos)
            l_neg = np.where(occ, self.occ_l_neg, l_neg)
        detect = u < np.where(self.targets[bi, pos], p, q)  # (N, A)
        self.detection = detect.astype(np.int8)
        self.obs_llr = np.where(detect, l_pos, l_neg)  # (N, A)
        if not everyone:
            self.detection[~alive] = -1
            self.obs_llr[~alive] = 0.0
        # 3. own update (Eq. 4.1); (b, i) pairs are unique, so no index collisions
        if self.comm.rule is None or self.comm.rule.merges_values:
            updated = bayes_update_logodds(self.logodds[bi, ai, pos], detect, l_pos, l_neg)
            if not everyone:
                updated = np.where(alive, updated, self.logodds[bi, ai, pos])
            self.logodds[bi, ai, pos] = updated
        if everyone:
            self.stamps[bi, ai, pos] = self.t[:, None]
        else:
            self.stamps[bi, ai, pos] = np.where(alive, self.t[:, None], self.stamps[bi, ai, pos])
        self.log.record(self.t, pos, detect)
        # 4. communicate and merge (section 4.3)
        self.comm.run(self, detect)
        # 5. declarations (Eq. 3.9), the end of the search (Eq. 3.8), rewards
        return reward.declare(self)

    # ------------------------------------------------------------------ compiled step
    def _kernel_setup(self) -> None:
        """Constants of the compiled step (numpy computes every logarithm it needs)."""
        kernels = self._kernels
        cfg, comm = self.config, self.comm
        rule = comm.rule
        with np.errstate(divide="ignore"):
            weight = getattr(rule, "weight", 0.5)
            log_w, log_1w = float(np.log(weight)), float(np.log1p(-weight))
        # log(n) of the averages (merging._log_counts), n <= H members
        log_table = np.log(np.arange(1, self.n_holders + 2, dtype=np.float64))
        self._kconst = (
            self.move_table, self.p, self.q, self.l_pos, self.l_neg, self.origin_class,
            self.class_l_pos, self.class_l_neg, np.ascontiguousarray(comm.topology),
            log_table,
            np.array([cfg.comm_range, cfg.packet_loss, log_w, log_1w, LOGODDS_CAP,
                      self.theta_logodds, cfg.reward_correct, cfg.penalty_false,
                      cfg.penalty_time], dtype=np.float64),
            np.array([self.gs_cell, self.cols, cfg.zero_range == "same_cell",
                      cfg.relay == "connected", kernels.RULE_CODES[cfg.merge],
                      getattr(rule, "unvisited", "ignore") == "literal",
                      getattr(rule, "receivers", "all") == "all", self.n_active,
                      cfg.n_targets, cfg.termination == "team", cfg.max_cycles,
                      getattr(rule, "fuse_simultaneous", True)],
                     dtype=np.int64),
        )  # fmt: skip
        n, h, c = self.n_envs, self.n_holders, self.n_cells
        # cells written in the last compiled step (kernels.step), for the incremental pair scan
        self._w_cells = np.zeros((n, h, c + 1), dtype=np.int32)
        self._w_n = np.zeros((n, h), dtype=np.int64)
        self._w_valid = np.zeros(n, dtype=bool)
        self._prev_adj = np.zeros((n, h, h), dtype=bool)
        # (UAV, cell) log-odds changed since the belief's tanh was last computed
        # (kernels.gather_dirty); more than the capacity, or a reset or reference step, marks
        # the whole episode. Large teams merge many cells a step: up to 1/16 of the maps.
        capacity = max(8 * self.n_uavs + 64, self.n_uavs * c // 16)
        self._dirty = np.zeros((n, capacity), dtype=np.int64)
        self._dirty_n = np.full(n, self._dirty.shape[1] + 1, dtype=np.int64)
        self._no_drops = np.zeros((self.n_envs, 1, 1))
        self._rng_states: np.ndarray | bool | None = None  # see _pcg64_states
        self._draw_drops = comm.enabled and cfg.packet_loss > 0.0
        self._reference_stepped = True  # check the arrays before the first compiled step

    @property
    def _kernels(self):  # the module, imported (with numba) only when used; never pickled
        global _KERNELS
        if _KERNELS is None:
            from uavsurv_envs.search import kernels

            _KERNELS = kernels
        return _KERNELS

    def _update_rng_states(self, slots: np.ndarray, rngs: list) -> None:
        """The compiled draw's state addresses of the episodes ``slots`` now playing
        ``rngs`` (:func:`_pcg64_states`)."""
        states = getattr(self, "_rng_states", None)
        if not isinstance(states, np.ndarray):
            self._rng_states = None  # recomputed for every episode at the next step
            return
        new = _pcg64_states(rngs)
        if new is False:
            self._rng_states = False
        else:
            states[slots] = new

    def _step_compiled(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Steps 1-5 in one compiled pass (:func:`kernels.step`), with the reference's random
        draws: one ``rng.random(A)`` per episode, then ``rng.random((H, H))`` with packet
        loss."""
        n, a, h = self.n_envs, self.n_uavs, self.n_holders
        rngs = self.rngs
        drops = np.empty((n, h, h)) if self._draw_drops else self._no_drops
        if self._rng_states is None:
            self._rng_states = _pcg64_states(rngs)
        if n == 1 and not self._draw_drops:
            u = rngs[0].random(a).reshape(1, a)
        elif self._rng_states is not False:  # PCG64: drawn in compiled code, the same values
            u = np.empty((n, a))
            self._kernels.draw_uniforms(self._rng_states, u, drops if self._draw_drops else None)
        else:
            u = np.empty((n, a))
            for b, rng in enumerate(rngs):
                u[b] = rng.random(a)
            if self._draw_drops:
                for b, rng in enumerate(rngs):
                    drops[b] = rng.random((h, h))
        self.log.reserve(int(self.t[0] if n == 1 else self.t.max()))
        if self._reference_stepped:  # a reference step may have left shared or strided arrays
            comm = self.comm
            for name in ("links", "adjacency", "logodds", "stamps"):
                arr = getattr(self, name)
                shared = arr is getattr(comm, "_const_links", None) or arr is getattr(
                    comm, "_const_adj", None
                )
                if shared or not arr.flags.c_contiguous or not arr.flags.writeable:
                    setattr(self, name, np.array(arr, order="C"))
            self._reference_stepped = False
        if actions.dtype != np.int64 or not actions.flags.c_contiguous:
            actions = np.ascontiguousarray(actions, dtype=np.int64)
        rewards = np.empty(n)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        self._kernels.step(
            actions, u, drops, self.targets, self.pos, self.logodds, self.stamps,
            self.log.cell, self.log.det, self.known, self.cnt_pos, self.cnt_neg, self.links,
            self.adjacency, self.detection, self.obs_llr, self.t, self.team_declared,
            rewards, terminated, truncated, *self._kconst, self._w_cells, self._w_n,
            self._w_valid, self._prev_adj, self._dirty, self._dirty_n,
        )  # fmt: skip
        self.terminated, self.truncated = terminated, truncated
        return rewards, terminated.copy(), truncated.copy()

    # ------------------------------------------------------------------ losses
    @property
    def losses_possible(self) -> bool:
        """A UAV may be lost: ``uav_failure_prob``, ``flight_time`` or scheduled failures."""
        return self._loss_features or self._any_scheduled

    def _everyone_alive(self) -> bool:
        return not self.losses_possible or bool(self.alive.all())

    def alive_holders(self) -> np.ndarray:
        """``(N, H)`` bool: the UAVs not lost, and the ground station (never lost)."""
        if self.n_holders == self.n_uavs:
            return self.alive
        return np.concatenate([self.alive, np.ones((self.n_envs, 1), dtype=bool)], axis=1)

    def _lose(self, lost: np.ndarray) -> None:
        """Mark the UAVs ``lost`` ``(N, A)`` as lost at this step."""
        lost &= self.alive
        if lost.any():
            self.alive &= ~lost
            self.lost_at[lost] = np.broadcast_to(self.t[:, None], lost.shape)[lost]

    def _losses(self) -> None:
        """Step 0: scheduled failures, then random ones (one uniform per UAV and step from each
        episode's generator, drawn only when ``uav_failure_prob > 0``)."""
        lost = np.zeros(self.alive.shape, dtype=bool)
        for b, plan in enumerate(self.scheduled):
            for i, step in plan.items():
                if step == self.t[b]:
                    lost[b, i] = True
        prob = self.config.uav_failure_prob
        if prob > 0.0:
            for b, rng in enumerate(self.rngs):
                lost[b] |= rng.random(self.n_uavs) < prob
        self._lose(lost)

    def _fly(self, start: np.ndarray) -> None:
        """Battery of step 1 (``pos`` already moved from ``start``), in ``[0, flight_time]``.

        * *Parked*: a UAV that starts and ends the step at the ground station -- it stayed
          (action 0), or its move was blocked (off the grid, into a cell that cannot be
          entered), which leaves it in place like a stay -- recharges ``flight_time /
          recharge_steps``, up to full.
        * Any other step of a flying UAV costs one unit, the battery floored at 0 (a fractional
          remainder, from a fractional recharge, is spent whole).
        * A UAV whose battery is empty (0) after its move, away from the station, is lost; one
          that lands empty at the station is not, and may park there.

        So no battery leaves ``[0, flight_time]`` (the observation's and ``state()``'s
        fractions stay in their ``Box(0, 1)``), and a UAV can neither fly nor hover below
        empty: a blocked move at the station used to count as flight that never triggered
        the loss and drove the battery negative.
        """
        cfg = self.config
        full = float(cfg.flight_time)
        at_station = self.pos == self.gs_cell
        parked = (start == self.gs_cell) & at_station & self.alive
        flying = self.alive & ~parked
        self.battery[parked] = np.minimum(full, self.battery[parked] + full / cfg.recharge_steps)
        self.battery[flying] = np.maximum(self.battery[flying] - 1.0, 0.0)
        self._lose(flying & (self.battery <= 0.0) & ~at_station)

    # ------------------------------------------------------------------ views
    def action_masks(self, slot: int | None = None) -> np.ndarray:
        """``(N, A, 5)`` int8: which moves stay on the grid and enter enterable cells (stay is
        always available; a lost UAV may only stay); with ``slot``, episode ``slot``'s
        ``(A, 5)`` only."""
        masks = self.mask_table[self.pos if slot is None else self.pos[slot]]
        if self._everyone_alive():
            return masks
        alive = self.alive if slot is None else self.alive[slot]
        return np.where(alive[..., None], masks, self.stay_mask)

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
