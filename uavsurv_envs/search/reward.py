"""Step 5 of a search step, a function of ``(tables, state)``: declarations, the end of the search
and the team reward (Eq. 3.8, 3.9; section 5.4.1), and the episode's metrics. Compiled twin:
``stage_kernels.declare``."""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs._core.names import GROUND_STATION, agent_names
from uavsurv_envs.search.state import SearchState, SearchTables, losses_possible


def declare(tables: SearchTables, state: SearchState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 5: cells with ``P >= theta_plus`` are declared (Eq. 3.9) and the episode ends when
    a holder (``termination="any_holder"``, Eq. 3.8) or the team together has declared
    ``n_targets`` cells; updates ``team_declared``, ``terminated``, ``truncated`` in place.

    Returns:
        ``(rewards, terminated, truncated)``, each ``(N,)``: ``reward_correct`` per newly
        declared target cell, ``- penalty_false`` per newly declared empty cell,
        ``- penalty_time`` per step.
    """
    cfg = tables.config
    declared = declared_by_all(tables, state)  # (N, Ha, C)
    new = declared.any(axis=1) & ~state.team_declared
    n_true = (new & state.targets).sum(axis=1)
    n_false = new.sum(axis=1) - n_true
    state.team_declared |= new
    if cfg.n_targets == 0:
        finished = np.zeros(tables.n_envs, dtype=bool)
    elif cfg.termination == "any_holder":
        finished = (declared.sum(axis=2) >= cfg.n_targets).any(axis=1)
    else:
        finished = state.team_declared.sum(axis=1) >= cfg.n_targets
    if losses_possible(tables, state):
        # every UAV lost: the search cannot go on (an absorbing state)
        finished = finished | ~state.alive.any(axis=1)
    rewards = cfg.reward_correct * n_true - cfg.penalty_false * n_false - cfg.penalty_time
    state.terminated = finished
    state.truncated = ~finished & (state.t >= cfg.max_cycles)
    return rewards.astype(np.float64), state.terminated.copy(), state.truncated.copy()


def declared_by_all(tables: SearchTables, state: SearchState) -> np.ndarray:
    """``(N, Ha, C)`` bool cells each active holder declares (a lost UAV declares nothing)."""
    declared = state.logodds[:, : tables.n_active] >= tables.theta_logodds
    if losses_possible(tables, state):
        declared &= state.alive_holders()[:, : tables.n_active, None]
    return declared


def declared_by(tables: SearchTables, state: SearchState, b: int) -> np.ndarray:
    """``(Ha, C)`` bool cells each active holder of episode ``b`` currently declares (a lost
    UAV declares nothing)."""
    declared = state.logodds[b, : tables.n_active] >= tables.theta_logodds
    if losses_possible(tables, state):
        declared &= state.alive_holders()[b, : tables.n_active, None]
    return declared


def episode_stats(tables: SearchTables, state: SearchState, b: int) -> dict[str, Any]:
    """Metrics of episode ``b`` (call when it has ended), as in section 5.4.1.

    ``declared_cells`` are those of the first holder that reached ``n_targets`` declared
    cells (``termination="any_holder"``), else the team's declared cells.
    """
    cfg = tables.config
    declared_holder = None
    if state.terminated[b] and cfg.termination == "any_holder" and cfg.n_targets > 0:
        per_holder = declared_by(tables, state, b)
        counts = per_holder.sum(axis=1)
        declared_holder = int(np.argmax(counts >= cfg.n_targets))
        chosen = per_holder[declared_holder]
    else:
        chosen = state.team_declared[b]
    cells = np.flatnonzero(chosen)
    target_mask = state.targets[b]
    targets = np.flatnonzero(target_mask)
    n_false = int(np.count_nonzero(chosen & ~target_mask))  # declared cells without a target
    n_missed = int(np.count_nonzero(target_mask & ~chosen))
    lost = state.lost_at[b]
    until = np.where(lost > 0, lost - 1, int(state.t[b]))  # a lost UAV's last reading
    true_counts = state.log.cell_counts(b, int(state.t[b]), tables.n_cells, until)
    holder_names = [*agent_names(tables.n_uavs), GROUND_STATION]

    def as_cells(flat: np.ndarray) -> list[tuple[int, int]]:
        return [(int(k) // tables.cols, int(k) % tables.cols) for k in flat]

    stats: dict[str, Any] = {
        "search_time": int(state.t[b]),
        "terminated": bool(state.terminated[b]),
        "truncated": bool(state.truncated[b]),
        "declared_by": None if declared_holder is None else holder_names[declared_holder],
        "declared_cells": as_cells(cells),
        "n_declared": int(cells.size),
        "false_declarations": n_false,
        "missed_targets": n_missed,
        "error": n_false > 0,
        "fdr": float(n_false / cfg.n_targets) if cfg.n_targets > 0 else 0.0,
        "target_cells": as_cells(targets),
        "obs_std": float(true_counts.std()),
        "obs_mean": float(true_counts.mean()),
    }
    if losses_possible(tables, state):
        stats["lost_uavs"] = {holder_names[i]: int(lost[i]) for i in np.flatnonzero(lost)}
        stats["all_lost"] = bool(not state.alive[b].any())
    return stats
