"""Step 4 of a multi-scale observation step, the numpy reference: the team reward ``g_t`` and
the episode's running sums (Eq. 6.4 with OR/max, Eq. 3.11, 3.14, 3.15, 6.5, 6.6), and the
episode's objective and statistics read from them.

The compiled twin of :func:`score` is :func:`uavsurv_envs.multiscale.kernels.score` (its sums
over targets are numpy's pairwise ones, :func:`uavsurv_envs.multiscale.kernels._pairwise_sum`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs.multiscale.state import MultiScaleState, MultiScaleTables


def reward_and_psi(tables: MultiScaleTables, state: MultiScaleState) -> np.ndarray:
    """The team reward ``g_t = (1/B) Σ_j (α O_j + (1 - α) ŝ_j)`` of every slot (``(N,)``
    float64, Eq. 6.4 with the OR and max of Eq. 3.6, 3.13), after adding the step's
    ``Σ_j ŝ_j`` to Ψ (Eq. 3.14); numpy's pairwise sums over the targets (the compiled step
    calls it above 128 targets, where numpy's sums are recursive)."""
    observed, best, alpha = state.observed, state.best_resolution, tables.config.alpha
    rewards = np.add.reduce(alpha * observed + (1.0 - alpha) * best, axis=1) / tables.n_targets
    state.psi += np.add.reduce(best, axis=1)
    return rewards


def score(tables: MultiScaleTables, state: MultiScaleState) -> np.ndarray:
    """Step 4: the team reward of every slot (:func:`reward_and_psi`), after adding the step
    to Υ, Ψ (Eq. 3.11, 3.14), C (Eq. 6.5, 6.6) and the depth histograms (Fig. 6.4)."""
    cfg, tree = tables.config, tables.tree
    rewards = reward_and_psi(tables, state)
    state.upsilon += np.add.reduce(state.observed, axis=1)
    uav_depth = tree.node_depth[state.uav_node]  # (n, A)
    state.cost += cfg.depth * tables.n_uavs - np.add.reduce(uav_depth, axis=1)
    # Histograms through flat (slot, UAV or target, depth) indices, unique within a step.
    state.uav_depth_flat[tables.slot_uav_eps + uav_depth - 1] += 1
    best_depth = uav_depth[tables.mi, state.best_uav]  # (n, B)
    state.obs_counts_flat[(tables.slot_target_eps + best_depth - 1)[state.observed]] += 1
    return rewards


def episode_stats(tables: MultiScaleTables, state: MultiScaleState, slot: int) -> dict[str, Any]:
    """The episode's objective and statistics so far, for slot ``slot``.

    Keys: ``g`` (Eq. 3.15), ``upsilon`` = Υ/(B·E'), ``psi`` = Ψ/(B·E'), ``cost`` = C (Eq. 6.6),
    ``upsilon_sum`` Υ, ``psi_sum`` Ψ, ``cost_per_uav_step`` C/(A·E'), ``length`` E' (steps
    taken), ``observations_per_depth`` (ε ints), ``observations_per_target_depth`` (B x ε
    ints), ``uav_steps_per_depth`` (ε ints). E' = ``t`` (= E at the episode's end).
    """
    cfg = tables.config
    steps = int(state.t[slot])
    denom = max(steps, 1) * tables.n_targets
    ups, psi = float(state.upsilon[slot]), float(state.psi[slot])
    counts = state.obs_counts[slot]
    return {
        "g": (cfg.alpha * ups + (1.0 - cfg.alpha) * psi) / denom,
        "upsilon": ups / denom,
        "psi": psi / denom,
        "cost": int(state.cost[slot]),
        "upsilon_sum": ups,
        "psi_sum": psi,
        "cost_per_uav_step": float(state.cost[slot]) / (max(steps, 1) * tables.n_uavs),
        "length": steps,
        "observations_per_depth": tuple(counts.sum(axis=0).tolist()),
        "observations_per_target_depth": tuple(map(tuple, counts.tolist())),
        "uav_steps_per_depth": tuple(state.uav_depth[slot].sum(axis=0).tolist()),
    }
