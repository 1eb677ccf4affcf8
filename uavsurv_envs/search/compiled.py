"""The bookkeeping of the compiled step (``kernel="numba"``): one :class:`CompiledStep` per
:class:`~uavsurv_envs.search.core.SearchCore` whose config the kernels cover.

It holds the kernels' constants, the cells written in the last compiled step (the incremental
pair scan of :func:`~uavsurv_envs.search.kernels.step`), the lists of changed log-odds (the
belief's incremental ``tanh``, :func:`uavsurv_envs.search.views.belief_tanh`), the generators'
state addresses (the compiled PCG64 draw) and the work buffers kept between steps. numba is
imported only when a kernel is first called.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs._core.pcg64 import state_address
from uavsurv_envs.search.communication import Communication
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.merging import MERGE_CODES
from uavsurv_envs.search.occupancy import LOGODDS_CAP
from uavsurv_envs.search.state import SearchState, SearchTables

_KERNELS = None  # uavsurv_envs.search.kernels once a compiled step is run


def kernels():
    """:mod:`uavsurv_envs.search.kernels`, imported (with numba) only when used; never pickled."""
    global _KERNELS
    if _KERNELS is None:
        from uavsurv_envs.search import kernels as module

        _KERNELS = module
    return _KERNELS


def pcg64_states(rngs: list) -> np.ndarray | bool:
    """``(N,)`` uint64 state addresses of the episodes' generators when every one is a
    ``Generator`` over numpy's ``PCG64`` (the compiled draw applies), else ``False``."""
    addresses = np.array([state_address(r) for r in rngs], dtype=np.uint64)
    return False if (addresses == 0).any() else addresses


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


class CompiledStep:
    """The compiled path of one core: its constants, its memory of the last step, its buffers.

    Attributes:
        w_cells, w_n, w_valid, prev_adj: the cells each holder wrote in the last compiled step,
            whether they describe the episode's last step, that step's neighbour sets.
        dirty, dirty_n: ``(N, capacity)`` flat ``(UAV, cell)`` indices whose log-odds changed
            since the belief's ``tanh`` was last computed; ``dirty_n[b] > capacity`` marks the
            whole episode (after a reset, a reference step or an overflow).
        reference_stepped: a reference step ran since the last compiled one (its arrays may be
            shared or strided).
    """

    def __init__(self, tables: SearchTables, comm: Communication) -> None:
        cfg = tables.config
        rule = comm.rule
        with np.errstate(divide="ignore"):
            weight = getattr(rule, "weight", 0.5)
            log_w, log_1w = float(np.log(weight)), float(np.log1p(-weight))
        # log(n) of the averages (merge_dense.log_counts), n <= H members
        log_table = np.log(np.arange(1, tables.n_holders + 2, dtype=np.float64))
        self.kconst = (
            tables.move_table, tables.p, tables.q, tables.l_pos, tables.l_neg,
            tables.origin_class, tables.class_l_pos, tables.class_l_neg,
            np.ascontiguousarray(comm.topology), log_table,
            np.array([cfg.comm_range, cfg.packet_loss, log_w, log_1w, LOGODDS_CAP,
                      tables.theta_logodds, cfg.reward_correct, cfg.penalty_false,
                      cfg.penalty_time], dtype=np.float64),
            np.array([tables.gs_cell, tables.cols, cfg.zero_range == "same_cell",
                      cfg.relay == "connected", MERGE_CODES[cfg.merge],
                      getattr(rule, "unvisited", "ignore") == "literal",
                      getattr(rule, "receivers", "all") == "all", tables.n_active,
                      cfg.n_targets, cfg.termination == "team", cfg.max_cycles,
                      getattr(rule, "fuse_simultaneous", True)],
                     dtype=np.int64),
        )  # fmt: skip
        n, h, c = tables.n_envs, tables.n_holders, tables.n_cells
        a = tables.n_uavs
        # cells written in the last compiled step (kernels.step), for the incremental pair scan
        self.w_cells = np.zeros((n, h, c + 1), dtype=np.int32)
        self.w_n = np.zeros((n, h), dtype=np.int64)
        self.w_valid = np.zeros(n, dtype=bool)
        self.prev_adj = np.zeros((n, h, h), dtype=bool)
        # (UAV, cell) log-odds changed since the belief's tanh was last computed
        # (kernels.gather_dirty); more than the capacity, or a reset or reference step, marks
        # the whole episode. Large teams merge many cells a step: up to 1/16 of the maps.
        capacity = max(8 * a + 64, a * c // 16)
        self.dirty = np.zeros((n, capacity), dtype=np.int64)
        self.dirty_n = np.full(n, self.dirty.shape[1] + 1, dtype=np.int64)
        self.no_drops = np.zeros((n, 1, 1))
        self.rng_states: np.ndarray | bool | None = None  # see pcg64_states
        self.draw_drops = comm.enabled and cfg.packet_loss > 0.0
        self.reference_stepped = True  # check the arrays before the first compiled step
        self._buffers: dict[str, np.ndarray] = {}

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        state["rng_states"] = None  # addresses of this process's generators
        state["_buffers"] = {}  # work space only (see scratch)
        return state

    # -- what the core tells it ------------------------------------------------------------------

    def forget(self, slots: np.ndarray | slice) -> None:
        """Episodes ``slots`` start over or took a reference step: the next compiled step
        compares whole maps, and their belief is recomputed."""
        self.w_valid[slots] = False
        self.dirty_n[slots] = self.dirty.shape[1] + 1

    def update_rng_states(self, slots: np.ndarray, rngs: list) -> None:
        """The compiled draw's state addresses of the episodes ``slots`` now playing ``rngs``
        (:func:`pcg64_states`)."""
        states = self.rng_states
        if not isinstance(states, np.ndarray):
            self.rng_states = None  # recomputed for every episode at the next step
            return
        new = pcg64_states(rngs)
        if new is False:
            self.rng_states = False
        else:
            states[slots] = new

    def scratch(self, name: str, shape: tuple[int, ...], dtype: Any) -> np.ndarray:
        """A work buffer of ``shape`` kept between steps (never returned to a caller: whatever
        it held is overwritten by its next user), so that a per-step temporary of the maps'
        size is not a fresh allocation each step."""
        buf = self._buffers.get(name)
        if buf is None or buf.shape != shape or buf.dtype != dtype:
            buf = self._buffers[name] = np.empty(shape, dtype=dtype)
        return buf

    def has_scratch(self, name: str) -> bool:
        """A buffer ``name`` is kept (it is not after a copy or pickle)."""
        return name in self._buffers

    # -- the step --------------------------------------------------------------------------------

    def _uniforms(self, state: SearchState, a: int, h: int) -> tuple[np.ndarray, np.ndarray]:
        """The step's random draws, the reference's: one ``rng.random(A)`` per episode, then
        ``rng.random((H, H))`` with packet loss."""
        rngs = state.rngs
        n = len(rngs)
        drops = np.empty((n, h, h)) if self.draw_drops else self.no_drops
        if self.rng_states is None:
            self.rng_states = pcg64_states(rngs)
        if n == 1 and not self.draw_drops:
            u = rngs[0].random(a).reshape(1, a)
        elif self.rng_states is not False:  # PCG64: drawn in compiled code, the same values
            u = np.empty((n, a))
            kernels().draw_uniforms(self.rng_states, u, drops if self.draw_drops else None)
        else:
            u = np.empty((n, a))
            for b, rng in enumerate(rngs):
                u[b] = rng.random(a)
            if self.draw_drops:
                for b, rng in enumerate(rngs):
                    drops[b] = rng.random((h, h))
        return u, drops

    def step(
        self, tables: SearchTables, state: SearchState, comm: Communication, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Steps 1-5 in one compiled pass (:func:`kernels.step`), with the reference's random
        draws (:meth:`_uniforms`); ``state.t`` is already this step."""
        n = tables.n_envs
        u, drops = self._uniforms(state, tables.n_uavs, tables.n_holders)
        state.log.reserve(int(state.t[0] if n == 1 else state.t.max()))
        if self.reference_stepped:  # a reference step may have left shared or strided arrays
            for name in ("links", "adjacency", "logodds", "stamps"):
                arr = getattr(state, name)
                if comm.shares(arr) or not arr.flags.c_contiguous or not arr.flags.writeable:
                    setattr(state, name, np.array(arr, order="C"))
            self.reference_stepped = False
        if actions.dtype != np.int64 or not actions.flags.c_contiguous:
            actions = np.ascontiguousarray(actions, dtype=np.int64)
        rewards = np.empty(n)
        terminated = np.empty(n, dtype=bool)
        truncated = np.empty(n, dtype=bool)
        s = state
        kernels().step(
            actions, u, drops, s.targets, s.pos, s.logodds, s.stamps, s.log.cell, s.log.det,
            s.known, s.cnt_pos, s.cnt_neg, s.links, s.adjacency, s.detection, s.obs_llr, s.t,
            s.team_declared, rewards, terminated, truncated, *self.kconst, self.w_cells,
            self.w_n, self.w_valid, self.prev_adj, self.dirty, self.dirty_n,
        )  # fmt: skip
        state.terminated, state.truncated = terminated, truncated
        return rewards, terminated.copy(), truncated.copy()
