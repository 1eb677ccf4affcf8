"""The reset and steps 0-3 of a search step as functions of ``(tables, state, ...)``, the numpy
reference: losses, the move and the battery, the reading (Eq. 3.4), the own update (Eq. 4.1)
and stamp.

Each updates the :class:`~uavsurv_envs.search.state.SearchState` in place. Their compiled twins
are the helpers of :mod:`~uavsurv_envs.search.stage_kernels` named in each docstring; step 4 is
:class:`~uavsurv_envs.search.communication.Communication`, step 5
:func:`~uavsurv_envs.search.reward.declare`.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs.search.occupancy import bayes_update_logodds
from uavsurv_envs.search.state import SearchState, SearchTables, everyone_alive


def reset(
    tables: SearchTables,
    state: SearchState,
    slots: np.ndarray,
    rngs: list[np.random.Generator],
    failures: list[dict[int, int]] | None = None,
) -> None:
    """New episodes in ``slots``: ``rngs[k]`` becomes the generator of ``slots[k]``, which draws
    its targets (``n_targets`` distinct cells, among the enterable ones, unless
    ``target_cells``) and then the UAVs' start cells (unless ``start`` fixes them);
    ``failures[k]`` maps UAV indices to the step each is lost at; maps, stamps, counts, logs'
    prefixes and the step count start at 0, batteries full. The links of the reset episodes
    are the communication stage's (``Communication.reset``)."""
    cfg, pool = tables.config, tables.target_pool
    for k, (b, rng) in enumerate(zip(slots, rngs, strict=True)):
        state.rngs[b] = rng
        state.targets[b] = False
        if tables.fixed_targets is not None:
            state.targets[b, tables.fixed_targets] = True
        elif cfg.n_targets > 0 and tables.has_obstacles:
            state.targets[b, rng.choice(pool, size=cfg.n_targets, replace=False)] = True
        elif cfg.n_targets > 0:
            state.targets[b, rng.choice(tables.n_cells, size=cfg.n_targets, replace=False)] = True
        if tables.fixed_start is not None:
            state.pos[b] = tables.fixed_start
        elif cfg.start == "ground_station":
            state.pos[b] = tables.gs_cell
        elif tables.has_obstacles:
            state.pos[b] = pool[rng.integers(0, pool.size, size=tables.n_uavs)]
        else:
            state.pos[b] = rng.integers(0, tables.n_cells, size=tables.n_uavs)
        state.scheduled[b] = dict(failures[k]) if failures else {}
    state.any_scheduled = any(state.scheduled)
    state.alive[slots] = True
    state.lost_at[slots] = 0
    if state.battery is not None:
        state.battery[slots] = float(cfg.flight_time)
    for name in ("logodds", "stamps", "known", "cnt_pos", "cnt_neg", "t"):
        getattr(state, name)[slots] = 0
    state.team_declared[slots] = False
    state.detection[slots] = -1
    state.terminated[slots] = False
    state.truncated[slots] = False


def lose(state: SearchState, lost: np.ndarray) -> None:
    """Mark the UAVs ``lost`` ``(N, A)`` as lost at this step."""
    lost &= state.alive
    if lost.any():
        state.alive &= ~lost
        state.lost_at[lost] = np.broadcast_to(state.t[:, None], lost.shape)[lost]


def losses(tables: SearchTables, state: SearchState) -> None:
    """Step 0: scheduled failures, then random ones (one uniform per UAV and step from each
    episode's generator, drawn only when ``uav_failure_prob > 0``)."""
    lost = np.zeros(state.alive.shape, dtype=bool)
    for b, plan in enumerate(state.scheduled):
        for i, step in plan.items():
            if step == state.t[b]:
                lost[b, i] = True
    prob = tables.config.uav_failure_prob
    if prob > 0.0:
        for b, rng in enumerate(state.rngs):
            lost[b] |= rng.random(tables.n_uavs) < prob
    lose(state, lost)


def move(tables: SearchTables, state: SearchState, actions: np.ndarray) -> None:
    """Step 1: every UAV moves by its action (a move off the grid or into a cell that cannot be
    entered stays; a lost UAV's action is 0), then the battery (:func:`fly`). Compiled twin (with
    :func:`sense` and :func:`own_update`): ``stage_kernels.move_sense_update``."""
    start = state.pos
    state.pos = tables.move_table[state.pos, actions]
    if state.battery is not None:
        fly(tables, state, start)


def fly(tables: SearchTables, state: SearchState, start: np.ndarray) -> None:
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
    cfg = tables.config
    full = float(cfg.flight_time)
    battery = state.battery
    assert battery is not None  # move calls fly only with flight_time
    at_station = state.pos == tables.gs_cell
    parked = (start == tables.gs_cell) & at_station & state.alive
    flying = state.alive & ~parked
    battery[parked] = np.minimum(full, battery[parked] + full / cfg.recharge_steps)
    battery[flying] = np.maximum(battery[flying] - 1.0, 0.0)
    lose(state, flying & (battery <= 0.0) & ~at_station)


def uniforms(tables: SearchTables, state: SearchState) -> np.ndarray:
    """``(N, A)`` the readings' uniforms: one ``rng.random(A)`` from each episode's generator."""
    u = np.empty((tables.n_envs, tables.n_uavs))
    for b, rng in enumerate(state.rngs):
        u[b] = rng.random(tables.n_uavs)
    return u


def sense(
    tables: SearchTables, state: SearchState, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 2: one binary reading of the cell each UAV is in (Eq. 3.4): a detection where
    ``u < p`` over a target and ``u < q`` over an empty cell (in an occluded cell with
    ``(occluded_p, occluded_q)``); sets ``detection`` (-1 for a lost UAV) and ``obs_llr`` (0 for
    a lost UAV). Compiled twin: ``stage_kernels.move_sense_update``.

    Returns:
        ``(detect, l_pos, l_neg)``: ``(N, A)`` bool readings and the ratios of the sensors that
        took them (``(A,)``, or ``(N, A)`` with occluded cells).
    """
    cfg, pos = tables.config, state.pos
    p, q, l_pos, l_neg = tables.p, tables.q, tables.l_pos, tables.l_neg
    if cfg.occluded_cells:  # the cell's sensor quality where it is occluded
        occ = tables.occluded[pos]
        p = np.where(occ, cfg.occluded_p, p)
        q = np.where(occ, cfg.occluded_q, q)
        l_pos = np.where(occ, tables.occ_l_pos, l_pos)
        l_neg = np.where(occ, tables.occ_l_neg, l_neg)
    detect = u < np.where(state.targets[tables.bi, pos], p, q)  # (N, A)
    state.detection = detect.astype(np.int8)
    state.obs_llr = np.where(detect, l_pos, l_neg)  # (N, A)
    if not everyone_alive(tables, state):
        alive = state.alive
        state.detection[~alive] = -1
        state.obs_llr[~alive] = 0.0
    return detect, l_pos, l_neg


def own_update(
    tables: SearchTables,
    state: SearchState,
    detect: np.ndarray,
    l_pos: np.ndarray,
    l_neg: np.ndarray,
    merges_values: bool,
) -> None:
    """Step 3: each UAV updates its own map by Bayes' rule (Eq. 4.1 in log-odds, saturated at
    the cap; not under SDM, ``merges_values=False``, whose maps are made from the counts),
    stamps the cell with the step and records the reading in its sensor log; a lost UAV keeps
    its map. Compiled twin: ``stage_kernels.move_sense_update``."""
    bi, ai, pos = tables.bi, tables.ai, state.pos
    everyone = everyone_alive(tables, state)
    alive = state.alive
    # (b, i) pairs are unique, so no index collisions
    if merges_values:
        updated = bayes_update_logodds(state.logodds[bi, ai, pos], detect, l_pos, l_neg)
        if not everyone:
            updated = np.where(alive, updated, state.logodds[bi, ai, pos])
        state.logodds[bi, ai, pos] = updated
    if everyone:
        state.stamps[bi, ai, pos] = state.t[:, None]
    else:
        state.stamps[bi, ai, pos] = np.where(alive, state.t[:, None], state.stamps[bi, ai, pos])
    state.log.record(state.t, pos, detect)
