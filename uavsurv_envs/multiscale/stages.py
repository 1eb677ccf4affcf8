"""Steps 1-3 of a multi-scale observation step as functions of ``(tables, state, ...)``, the
numpy reference: where episodes start, the UAVs' moves, the targets' motion (Eq. 3.2) and the
sensing (Eq. 3.5-3.7, 3.12, 3.13, 6.2).

Each updates the :class:`~uavsurv_envs.multiscale.state.MultiScaleState` in place, with random
numbers drawn by the caller (:class:`~uavsurv_envs.multiscale.draws.StepDraws`). Their compiled
twins have the same names in :mod:`uavsurv_envs.multiscale.kernels` (:func:`~.kernels.move_uavs`,
:func:`~.kernels.move_targets`, :func:`~.kernels.sense`), which
:func:`~.kernels.advance` composes; step 4 is :func:`uavsurv_envs.multiscale.reward.score`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs.multiscale import targets as tgt
from uavsurv_envs.multiscale.state import MultiScaleState, MultiScaleTables


def start(tables: MultiScaleTables, state: MultiScaleState, s: np.ndarray, uniform) -> None:
    """New episodes in slots ``s``: targets at uniform positions and headings (Eq. 3.1), the
    UAVs at their start nodes (``config.start``), nothing measured or summed yet.

    Args:
        uniform: ``(len(s), 3 B [+ 2 A])`` uniforms: the targets' x, y and heading fractions,
            then (``start="random_leaves"``) each UAV's leaf column and row fractions.
    """
    cfg, tree = tables.config, tables.tree
    a, b = tables.n_uavs, tables.n_targets
    state.targets[s] = tgt.initial_states(
        uniform[:, : 3 * b].reshape(-1, b, 3), cfg.region_size, cfg.target_speed
    )
    if cfg.start == "root":
        state.uav_node[s] = 0
    elif cfg.start == "random_leaves":
        cells = (uniform[:, 3 * b :].reshape(-1, a, 2) * tree.n_leaf_side).astype(np.int64)
        state.uav_node[s] = tree.index(cfg.depth, cells[..., 0], cells[..., 1])
    else:
        state.uav_node[s] = [tree.index(*node) for node in cfg.start]
    state.clear(s)


def move_uavs(tables: MultiScaleTables, state: MultiScaleState, actions: np.ndarray) -> None:
    """Step 1: each UAV moves to the node its action names (``(N, A)`` moves of
    :mod:`.quadtree`); an unavailable move keeps it in place."""
    new = tables.tree.neighbours[state.uav_node, actions]
    state.uav_node = np.where(new >= 0, new, state.uav_node)


def move_targets(tables: MultiScaleTables, state: MultiScaleState, normal: np.ndarray) -> None:
    """Step 2: the targets move at constant velocity with process noise and reflect at the
    border (Eq. 3.2, :func:`.targets.propagate`); ``normal`` ``(N, B, 4)`` standard normals."""
    cfg = tables.config
    state.targets = tgt.propagate(state.targets, normal, cfg.region_size, cfg.process_noise)


def sense(
    tables: MultiScaleTables,
    state: MultiScaleState,
    s: Any,
    normal: np.ndarray,
    uniform: np.ndarray,
) -> None:
    """Step 3: observe and measure the targets in slots ``s`` (Eq. 3.5-3.7, 3.12, 3.13).

    ``s`` is ``slice(None)`` (every slot, in a step) or an index array (in a reset);
    ``normal`` ``(m, A, B, 2)`` the measurement noise of each UAV and target, ``uniform``
    ``(m, A B + 4 A)`` the missed detections and false alarms (empty without detection errors).
    """
    cfg, tree = tables.config, tables.tree
    a, b = tables.n_uavs, tables.n_targets
    node = state.uav_node[s]  # (m, A)
    states = state.targets[s]  # (m, B, 4)
    m = node.shape[0]
    t = state.t[s]  # (m,)

    cells = tree.leaf_cells_xy(states[..., ::2])  # (m, B, 2) column, row
    col, row = cells[..., 0], cells[..., 1]
    shift = (cfg.depth - tree.node_depth[node])[..., None]  # (m, A, 1)
    seen = ((row[:, None, :] >> shift) == tree.node_row[node][..., None]) & (
        (col[:, None, :] >> shift) == tree.node_col[node][..., None]
    )  # (m, A, B)
    if tables.detection_errors:
        seen &= uniform[:, : a * b].reshape(m, a, b) < cfg.p_detect
    res = np.where(seen, tree.node_resolution[node][..., None], 0.0)  # (m, A, B)
    observed = np.logical_or.reduce(seen, axis=1)  # (m, B)
    best_uav = res.argmax(axis=1)  # (m, B), lowest UAV index on ties
    best = np.maximum.reduce(res, axis=1)
    z = tgt.measure(states[:, None], normal, cfg.obs_noise)  # (m, A, B, 2)
    mi = tables.mi if m == tables.n_envs else np.arange(m)[:, None]
    bi = tables.bi
    z_best = z[mi, best_uav, bi]  # (m, B, 2)

    team_z = state.team_z[s]  # a view in a step, a copy in a reset
    team_t = state.team_t[s]
    np.copyto(team_z, z_best, where=observed[..., None])
    np.copyto(team_t, t[:, None], where=observed)
    if cfg.limited_comm:
        uav_z, uav_t = state.uav_z[s], state.uav_t[s]
        centre = tree.centre[node]  # (m, A, 2)
        dist = np.linalg.norm(centre[:, :, None] - centre[:, None], axis=-1)
        in_range = dist <= cfg.comm_range  # (m, A, A)
        res_recv = np.where(in_range[..., None], res[:, None], 0.0)  # (m, A_recv, A_src, B)
        src = res_recv.argmax(axis=2)  # (m, A_recv, B)
        got = np.maximum.reduce(res_recv, axis=2) > 0.0
        z_recv = z[mi[..., None], src, bi[None]]  # (m, A_recv, B, 2)
        np.copyto(uav_z, z_recv, where=got[..., None])
        np.copyto(uav_t, t[:, None, None], where=got)
        state.in_range[s] = in_range
    if cfg.false_alarm_rate > 0.0:
        fa = uniform[:, a * b :].reshape(m, a, 4)
        occurs = fa[..., 0] < cfg.false_alarm_rate  # (m, A)
        ident = np.minimum((fa[..., 1] * b).astype(np.int64), b - 1)
        fov = tree.fov[node]  # (m, A, 4)
        pos = fov[..., :2] + fa[..., 2:] * (fov[..., 2:] - fov[..., :2])  # (m, A, 2)
        rows_m = np.arange(m)
        for src_uav in range(a):
            occ, j = occurs[:, src_uav], ident[:, src_uav]  # (m,)
            # A true measurement of the same target in the same step takes precedence.
            r = np.nonzero(occ & ~observed[rows_m, j])[0]
            team_z[r, j[r]] = pos[r, src_uav]
            team_t[r, j[r]] = t[r]
            if cfg.limited_comm:
                ok = occ[:, None] & in_range[:, :, src_uav] & ~got[rows_m, :, j]
                r, recv = np.nonzero(ok)
                uav_z[r, recv, j[r]] = pos[r, src_uav]
                uav_t[r, recv, j[r]] = t[r]
    if not isinstance(s, slice):
        state.team_z[s] = team_z
        state.team_t[s] = team_t
        if cfg.limited_comm:
            state.uav_z[s] = uav_z
            state.uav_t[s] = uav_t
    state.seen[s] = seen
    state.observed[s] = observed
    state.best_resolution[s] = best
    state.best_uav[s] = best_uav
