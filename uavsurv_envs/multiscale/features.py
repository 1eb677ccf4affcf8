"""What the agents see, the numpy reference: every UAV's flat observation, the global state
and the pictures they are made of (layout in :mod:`.views`).

The compiled twin of :func:`observations` is :func:`uavsurv_envs.multiscale.kernels.observations`.
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs.multiscale.quadtree import N_MOVES
from uavsurv_envs.multiscale.state import MultiScaleState, MultiScaleTables
from uavsurv_envs.multiscale.views import OWN_FEATURES, TARGET_FEATURES, TEAMMATE_FEATURES


def picture(
    tables: MultiScaleTables, state: MultiScaleState, z: np.ndarray, times: np.ndarray
) -> np.ndarray:
    """Features ``(..., B, 4)`` float32 of a picture: known, x/width, y/height, age/E.

    Relies on unknown entries of ``z`` being 0 (see :meth:`.MultiScaleState.clear`).
    """
    known = times >= 0
    out = np.empty((*times.shape, TARGET_FEATURES), dtype=np.float32)
    out[..., 0] = known
    xy = out[..., 1:3]
    np.multiply(z, tables.inv_size, out=xy)
    np.minimum(np.maximum(xy, 0.0, out=xy), 1.0, out=xy)
    t = state.t.reshape((-1,) + (1,) * (times.ndim - 1))
    age = np.minimum((t - times) * (1.0 / tables.config.max_cycles), 1.0)
    np.multiply(age, known, out=out[..., 3])
    return out


def picture_features(tables: MultiScaleTables, state: MultiScaleState) -> np.ndarray:
    """``(N, A, B, 4)`` float32 per UAV and target: known, x/width, y/height, age/E.

    Positions are the last measurement the UAV holds (clipped to the region); age is the
    number of steps since it, divided by ``max_cycles`` (at most 1). Unknown targets are
    all zeros. With unlimited communication every UAV holds the ground station's picture
    (a broadcast view is returned).
    """
    if tables.config.limited_comm:
        return picture(tables, state, state.uav_z, state.uav_t)
    team = picture(tables, state, state.team_z, state.team_t)
    return np.broadcast_to(team[:, None], (tables.n_envs, tables.n_uavs, *team.shape[1:]))


def observations(tables: MultiScaleTables, state: MultiScaleState) -> np.ndarray:
    """``(N, A, obs_dim)`` float32 in [0, 1]: own node and action mask, picture, teammates."""
    n, a, b = tables.n_envs, tables.n_uavs, tables.n_targets
    limited = tables.config.limited_comm
    out = np.empty((n, a, tables.obs_dim), dtype=np.float32)
    t0 = OWN_FEATURES + N_MOVES
    t1 = t0 + TARGET_FEATURES * b
    out[..., :t0] = tables.own_and_mask[state.uav_node]
    if limited:
        pic = picture(tables, state, state.uav_z, state.uav_t).reshape(n, a, TARGET_FEATURES * b)
    else:
        pic = picture(tables, state, state.team_z, state.team_t)
        pic = pic.reshape(n, 1, TARGET_FEATURES * b)
    out[..., t0:t1] = pic
    if a > 1:
        others = tables.others
        mates = tables.mate_features[state.uav_node[:, others]]  # (n, A, A-1, 4)
        if limited:
            in_range = state.in_range[:, tables.arange_a[:, None], others]
            mates = mates * in_range[..., None]
        out[..., t1:] = mates.reshape(n, a, TEAMMATE_FEATURES * (a - 1))
    return out


def global_state(tables: MultiScaleTables, state: MultiScaleState) -> np.ndarray:
    """``(N, state_dim)`` float32: ``t/E``, every UAV's own-node features, the true targets
    (x/width, y/height, ẋ/v, ẏ/v) and the ground station's picture."""
    n, b = tables.n_envs, tables.n_targets
    cfg = tables.config
    inv_v = 1.0 / cfg.target_speed if cfg.target_speed > 0 else 1.0
    out = np.empty((n, tables.state_dim), dtype=np.float32)
    out[:, 0] = state.t / cfg.max_cycles
    o1 = 1 + OWN_FEATURES * tables.n_uavs
    out[:, 1:o1] = tables.node_features[state.uav_node].reshape(n, -1)
    truth = out[:, o1 : o1 + 4 * b].reshape(n, b, 4)
    truth[..., :2] = state.targets[..., ::2] * tables.inv_size
    truth[..., 2:] = state.targets[..., 1::2] * inv_v
    out[:, o1 + 4 * b :] = picture(tables, state, state.team_z, state.team_t).reshape(n, 4 * b)
    return out
