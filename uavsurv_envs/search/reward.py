"""Declarations, the end of the search and the team reward (Eq. 3.8, 3.9; section 5.4.1)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from uavsurv_envs._core.names import GROUND_STATION, agent_names

if TYPE_CHECKING:
    from uavsurv_envs.search.core import SearchCore


def declare(core: SearchCore) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Step 5: cells with ``P >= theta_plus`` are declared (Eq. 3.9) and the episode ends when
    a holder (``termination="any_holder"``, Eq. 3.8) or the team together has declared
    ``n_targets`` cells; updates ``team_declared``, ``terminated``, ``truncated`` in place.

    Returns:
        ``(rewards, terminated, truncated)``, each ``(N,)``: ``reward_correct`` per newly
        declared target cell, ``- penalty_false`` per newly declared empty cell,
        ``- penalty_time`` per step.
    """
    cfg = core.config
    declared = declared_by_all(core)  # (N, Ha, C)
    new = declared.any(axis=1) & ~core.team_declared
    n_true = (new & core.targets).sum(axis=1)
    n_false = new.sum(axis=1) - n_true
    core.team_declared |= new
    if cfg.n_targets == 0:
        finished = np.zeros(core.n_envs, dtype=bool)
    elif cfg.termination == "any_holder":
        finished = (declared.sum(axis=2) >= cfg.n_targets).any(axis=1)
    else:
        finished = core.team_declared.sum(axis=1) >= cfg.n_targets
    if core.losses_possible:  # every UAV lost: the search cannot go on (an absorbing state)
        finished = finished | ~core.alive.any(axis=1)
    rewards = cfg.reward_correct * n_true - cfg.penalty_false * n_false - cfg.penalty_time
    core.terminated = finished
    core.truncated = ~finished & (core.t >= cfg.max_cycles)
    return rewards.astype(np.float64), core.terminated.copy(), core.truncated.copy()


def declared_by_all(core: SearchCore) -> np.ndarray:
    """``(N, Ha, C)`` bool cells each active holder declares (a lost UAV declares nothing)."""
    declared = core.logodds[:, : core.n_active] >= core.theta_logodds
    if core.losses_possible:
        declared &= core.alive_holders()[:, : core.n_active, None]
    return declared


def declared_by(core: SearchCore, b: int) -> np.ndarray:
    """``(Ha, C)`` bool cells each active holder of episode ``b`` currently declares (a lost
    UAV declares nothing)."""
    declared = core.logodds[b, : core.n_active] >= core.theta_logodds
    if core.losses_possible:
        declared &= core.alive_holders()[b, : core.n_active, None]
    return declared


def episode_stats(core: SearchCore, b: int) -> dict[str, Any]:
    """Metrics of episode ``b`` (call when it has ended), as in section 5.4.1.

    ``declared_cells`` are those of the first holder that reached ``n_targets`` declared
    cells (``termination="any_holder"``), else the team's declared cells.
    """
    cfg = core.config
    declared_holder = None
    if core.terminated[b] and cfg.termination == "any_holder" and cfg.n_targets > 0:
        per_holder = declared_by(core, b)
        counts = per_holder.sum(axis=1)
        declared_holder = int(np.argmax(counts >= cfg.n_targets))
        chosen = per_holder[declared_holder]
    else:
        chosen = core.team_declared[b]
    cells = np.flatnonzero(chosen)
    target_mask = core.targets[b]
    targets = np.flatnonzero(target_mask)
    n_false = int(np.count_nonzero(chosen & ~target_mask))  # declared cells without a target
    n_missed = int(np.count_nonzero(target_mask & ~chosen))
    lost = core.lost_at[b]
    until = np.where(lost > 0, lost - 1, int(core.t[b]))  # a lost UAV's last reading
    true_counts = core.log.cell_counts(b, int(core.t[b]), core.n_cells, until)
    holder_names = [*agent_names(core.n_uavs), GROUND_STATION]

    def as_cells(flat: np.ndarray) -> list[tuple[int, int]]:
        return [tuple(int(x) for x in divmod(int(k), core.cols)) for k in flat]

    stats = {
        "search_time": int(core.t[b]),
        "terminated": bool(core.terminated[b]),
        "truncated": bool(core.truncated[b]),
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
    if core.losses_possible:
        stats["lost_uavs"] = {holder_names[i]: int(lost[i]) for i in np.flatnonzero(lost)}
        stats["all_lost"] = bool(not core.alive[b].any())
    return stats
