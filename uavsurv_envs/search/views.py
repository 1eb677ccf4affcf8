"""What the agents and a centralized critic see of the search world, functions of
``(tables, state, ...)`` (:mod:`~uavsurv_envs.search.state`): the RL observation of each UAV and
the global state (the channels are documented on the env's page, :mod:`uavsurv_envs.search_v0`).
The compiled twin of the observation is ``stage_kernels.observations``."""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs.search.compiled import CompiledStep, kernels
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.occupancy import prob_from_logodds
from uavsurv_envs.search.state import SearchState, SearchTables, losses_possible

CHANNELS = ("belief", "position", "teammates", "staleness", "ground_station")
"""The channels of a UAV's observation, in order: its own occupancy map P (Eq. 4.1, after this
step's merge), its position (one-hot), the teammates directly linked to it this step (1 at
their cells), the staleness ``(t - stamp) / max_cycles`` of each cell (1 if never updated) and
the ground-station cell (one-hot; zeros without a ground station)."""
N_CHANNELS = len(CHANNELS)
BELIEF, POSITION, TEAMMATES, STALENESS, GROUND_STATION_CELL = range(N_CHANNELS)

EXTRA_CHANNELS = ("battery", "blocked", "occluded")
"""Channels added after :data:`CHANNELS` only when their feature is on (so the thesis's set-ups
keep their five): ``battery`` (``flight_time``: the UAV's remaining battery as a fraction of a
full one, in [0, 1] (the core keeps the battery in ``[0, flight_time]``), the same value in
every cell), ``blocked`` (``region_mask`` or ``no_fly_cells``: 1 in
the cells that cannot be entered) and ``occluded`` (``occluded_cells``: 1 in occluded cells)."""


def channels(config: SearchConfig) -> tuple[str, ...]:
    """The observation channels of a config: :data:`CHANNELS` and the extra ones whose feature
    is on, in the order of :data:`EXTRA_CHANNELS`."""
    extra = (config.flight_time is not None, config.has_obstacles, bool(config.occluded_cells))
    return CHANNELS + tuple(name for name, on in zip(EXTRA_CHANNELS, extra, strict=True) if on)


def staleness(t: np.ndarray, stamps: np.ndarray, max_cycles: int) -> np.ndarray:
    """``(N, H, C)`` float32 normalised age of each cell's information in [0, 1]:
    ``(t - stamp) / max_cycles``, and 1 for never-updated cells (``t <= max_cycles``)."""
    age = (t[:, None, None] - stamps).astype(np.float32)
    age *= np.float32(1.0 / max_cycles)
    age[stamps == 0] = 1.0
    return age


_NO_CELLS = np.zeros((0, 0, 0))


def _select(slots: np.ndarray | list[int] | None, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    if slots is None:
        return arrays
    slots = np.asarray(slots, dtype=np.int64)
    return tuple(a[slots] for a in arrays)


def observations(
    tables: SearchTables,
    state: SearchState,
    slots: np.ndarray | list[int] | None = None,
    compiled: CompiledStep | None = None,
) -> np.ndarray:
    """``(N, A, K, L, W)`` float32 observations of all UAVs, or of the episodes in ``slots``:
    own map P, own position, linked teammates, staleness, ground-station cell, then the extra
    channels of :func:`channels` (``K = 5`` without them). A lost UAV's observation is zeros.
    With ``compiled`` (the core's compiled step), the same values from its kernels."""
    a, c = tables.n_uavs, tables.n_cells
    names = channels(tables.config)
    if compiled is not None and len(names) == N_CHANNELS:
        if slots is None:
            return _observations_compiled(tables, state, compiled)
        if 2 * len(slots) >= tables.n_envs:  # most of the batch: every episode is cheaper
            whole = _observations_compiled(tables, state, compiled)
            return whole[np.asarray(slots, dtype=np.int64)]
    lo, pos, links, t, stamps = _select(
        slots, state.logodds, state.pos, state.links, state.t, state.stamps
    )
    n = pos.shape[0]
    obs = np.zeros((n, a, len(names), c), dtype=np.float32)
    # float32 output: P = (1 + tanh(l / 2)) / 2 is exact to float32 precision and cheap.
    np.tanh(lo[:, :a] * 0.5, out=obs[:, :, BELIEF], casting="same_kind")
    obs[:, :, BELIEF] += 1.0
    obs[:, :, BELIEF] *= 0.5
    if compiled is not None:  # the same values in one compiled pass (stage_kernels.observations)
        kernels().observations(obs, pos, links, t, stamps, tables.gs_cell,
                               tables.inv_max_cycles, _NO_CELLS, False)  # fmt: skip
    else:
        obs[np.arange(n)[:, None], np.arange(a)[None, :], POSITION, pos] = 1.0
        b, i, j = np.nonzero(links[:, :a, :a])  # teammates (no diagonal)
        obs[b, i, TEAMMATES, pos[b, j]] = 1.0
        obs[:, :, STALENESS] = staleness(t, stamps[:, :a], tables.config.max_cycles)
        if tables.gs_cell >= 0:
            obs[:, :, GROUND_STATION_CELL, tables.gs_cell] = 1.0
    k = N_CHANNELS
    if state.battery is not None:
        (battery,) = _select(slots, state.battery)
        obs[:, :, k] = (battery / tables.config.flight_time).astype(np.float32)[:, :, None]
        k += 1
    if tables.has_obstacles:
        obs[:, :, k] = ~tables.enterable
        k += 1
    if tables.config.occluded_cells:
        obs[:, :, k] = tables.occluded
    if losses_possible(tables, state):
        (alive,) = _select(slots, state.alive)
        obs[~alive] = 0.0
    return obs.reshape(n, a, len(names), tables.rows, tables.cols)


def _observations_compiled(
    tables: SearchTables, state: SearchState, compiled: CompiledStep
) -> np.ndarray:
    """:func:`observations` of every episode without extra channels, the same values: the
    belief as below (numpy's ``tanh``), the other channels in one compiled pass."""
    n, a = tables.n_envs, tables.n_uavs
    obs = np.empty((n, a, N_CHANNELS, tables.n_cells), dtype=np.float32)  # the kernel fills all
    tanh = belief_tanh(compiled, state.logodds, a)
    kernels().observations(obs, state.pos, state.links, state.t, state.stamps, tables.gs_cell,
                           tables.inv_max_cycles, tanh, True)  # fmt: skip
    if losses_possible(tables, state):
        obs[~state.alive] = 0.0
    return obs.reshape(n, a, N_CHANNELS, tables.rows, tables.cols)


INCREMENTAL_TANH_MIN = 4096
"""From this many (episode, UAV, cell) values on, :func:`belief_tanh` recomputes ``tanh`` only
where the log-odds changed since the last call (below it the whole map is cheaper)."""


def belief_tanh(compiled: CompiledStep, logodds: np.ndarray, n_uavs: int) -> np.ndarray:
    """``np.tanh(logodds[:, :A] * 0.5)`` ``(N, A, C)`` float64, the belief channel's input.

    Large batches keep the last call's ``tanh`` in the core's compiled step and pass only the
    log-odds that the compiled step changed since (a step writes a few cells of each map; its
    lists, :func:`stage_kernels.gather_dirty`, mark the whole episode after a reset, a reference
    step or an overflow) through ``np.tanh``: the same ufunc on the same float64 inputs gives
    the same values element by element, so the result is the whole map's ``np.tanh`` (tests
    compare both). The kept ``tanh`` is not pickled or copied: a copy of the core starts over from
    the whole map. Small maps use the whole-map call, in a buffer kept between steps (two fresh
    allocations of the map's size per step cost more than the ``tanh`` itself).
    """
    n, a, c = logodds.shape[0], n_uavs, logodds.shape[2]
    fresh = not compiled.has_scratch("tanh")
    out = compiled.scratch("tanh", (n, a, c), np.float64)
    if n * a * c < INCREMENTAL_TANH_MIN or fresh:
        np.multiply(logodds[:, :a], 0.5, out=out)
        np.tanh(out, out=out)
        compiled.dirty_n[:] = 0  # out is the whole map's: nothing is stale
        return out
    dirty, dirty_n = compiled.dirty, compiled.dirty_n
    size = n * (a * c + dirty.shape[1])
    index = compiled.scratch("tanh_index", (size,), np.int64)
    values = compiled.scratch("tanh_values", (size,), np.float64)
    k = kernels().gather_dirty(logodds, a, dirty, dirty_n, index, values)
    changed = values[:k]
    np.tanh(changed, out=changed)
    out.reshape(-1)[index[:k]] = changed
    return out


def _belief_tanh(core: Any) -> np.ndarray:
    """:func:`belief_tanh` of a :class:`~uavsurv_envs.search.core.SearchCore` with a compiled
    step (its maps, its bookkeeping)."""
    return belief_tanh(core.compiled_step, core.logodds, core.n_uavs)


def state_channels(config: SearchConfig) -> int:
    """Channels of :func:`state`: ``A + 2H + 1`` (+A with ``flight_time``: each UAV's battery
    fraction, +1 with blocked cells, +1 with ``state_targets``)."""
    extra = config.n_uavs * (config.flight_time is not None) + int(config.has_obstacles)
    return config.n_uavs + 2 * config.n_holders + 1 + int(config.state_targets) + extra


def state(
    tables: SearchTables, state: SearchState, slots: np.ndarray | list[int] | None = None
) -> np.ndarray:
    """``(N, S, L, W)`` float32 global view: one position channel per UAV (zeros for a lost
    UAV), the occupancy map and the staleness of every holder, the ground-station cell, (with
    ``flight_time``) one channel per UAV holding its battery fraction, (with obstacles) the
    blocked cells and (with ``state_targets=True``, always last) the true target layout; with
    ``slots``, of those episodes only."""
    pos, lo, t, stamps, targets = _select(
        slots, state.pos, state.logodds, state.t, state.stamps, state.targets
    )
    n, a, h, c = pos.shape[0], tables.n_uavs, tables.n_holders, tables.n_cells
    out = np.zeros((n, state_channels(tables.config), c), dtype=np.float32)
    out[np.arange(n)[:, None], np.arange(a)[None, :], pos] = 1.0
    prob_from_logodds(lo, out=out[:, a : a + h])
    out[:, a + h : a + 2 * h] = staleness(t, stamps, tables.config.max_cycles)
    if tables.gs_cell >= 0:
        out[:, a + 2 * h, tables.gs_cell] = 1.0
    k = a + 2 * h + 1
    if state.battery is not None:
        (battery,) = _select(slots, state.battery)
        out[:, k : k + a] = (battery / tables.config.flight_time)[:, :, None]
        k += a
    if tables.has_obstacles:
        out[:, k] = ~tables.enterable
        k += 1
    if tables.config.state_targets:  # always the last channel (the coordinator drops it)
        out[:, k] = targets
    if losses_possible(tables, state):
        (alive,) = _select(slots, state.alive)
        out[:, :a] *= alive[:, :, None]
    return out.reshape(n, -1, tables.rows, tables.cols)
