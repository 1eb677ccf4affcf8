"""Observation and state spaces of the multi-scale observation environment, and their layout.

Observation of one UAV, a flat ``float32`` vector in [0, 1] of length
``4 + 14 + 4 B + 4 (A - 1)`` (built by :func:`.features.observations` and its compiled twin,
:meth:`MultiScaleCore.observations` calls one of them):

==========================  ==========================================================
slice                       content
==========================  ==========================================================
``[0:4]``                   own node: ``(d - 1) / (ε - 1)`` (0 when ε = 1), FOV centre
                            ``x / width``, ``y / height``, resolution ``s`` (Eq. 6.2)
``[4:18]``                  action mask of the 14 moves (1 available)
``[18:18 + 4B]``            per target ``j`` (in id order): known, last measured
                            ``x / width``, ``y / height`` (clipped), age of that
                            measurement ``(t - t_j) / E`` (0 = measured now); zeros
                            if the UAV holds no measurement of ``j``
``[18 + 4B:]``              per teammate (in agent order, self skipped): within
                            ``comm_range``, its node's ``(d - 1)/(ε - 1)``, ``x``, ``y``;
                            zeros when out of range
==========================  ==========================================================

Global state (``state()``), ``float32`` of length ``1 + 4 A + 8 B``: ``t / E``; per UAV the
four own-node features; per target the true ``x / width``, ``y / height``, ``ẋ / v``,
``ẏ / v`` (``v`` = ``target_speed``, unbounded because of process noise); per target the
ground station's picture (known, x, y, age) as in the observation.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces

from uavsurv_envs.multiscale.config import MultiScaleConfig
from uavsurv_envs.multiscale.quadtree import N_MOVES

OWN_FEATURES = 4  # normalised depth, x, y of the FOV centre, resolution s
TARGET_FEATURES = 4  # known, x, y, age
TEAMMATE_FEATURES = 4  # in range, normalised depth, x, y


def observation_size(config: MultiScaleConfig) -> int:
    """Length of one UAV's flat observation vector."""
    return (
        OWN_FEATURES
        + N_MOVES
        + TARGET_FEATURES * config.n_targets
        + TEAMMATE_FEATURES * (config.n_uavs - 1)
    )


def observation_slices(config: MultiScaleConfig) -> dict[str, slice]:
    """Named slices of the flat observation: own, action_mask, targets, teammates."""
    t0 = OWN_FEATURES + N_MOVES
    t1 = t0 + TARGET_FEATURES * config.n_targets
    return {
        "own": slice(0, OWN_FEATURES),
        "action_mask": slice(OWN_FEATURES, t0),
        "targets": slice(t0, t1),
        "teammates": slice(t1, observation_size(config)),
    }


def observation_space(config: MultiScaleConfig) -> spaces.Space:
    """``Box(0, 1, (obs_size,), float32)``, or a Dict with ``observation`` and ``action_mask``
    (``Box(0, 1, (14,), int8)``) when ``config.action_mask_in_obs``."""
    box = spaces.Box(0.0, 1.0, (observation_size(config),), np.float32)
    if not config.action_mask_in_obs:
        return box
    return spaces.Dict({"observation": box, "action_mask": spaces.Box(0, 1, (N_MOVES,), np.int8)})


def state_size(config: MultiScaleConfig) -> int:
    """Length of ``state()``: ``1 + 4 A + 8 B``."""
    return 1 + OWN_FEATURES * config.n_uavs + (4 + TARGET_FEATURES) * config.n_targets


def state_space(config: MultiScaleConfig) -> spaces.Box:
    """Bounds of ``state()``: [0, 1] except the true target velocities (unbounded)."""
    a, b = config.n_uavs, config.n_targets
    size = state_size(config)
    low = np.zeros(size, dtype=np.float32)
    high = np.ones(size, dtype=np.float32)
    truth = 1 + OWN_FEATURES * a
    velocity = truth + np.arange(b)[:, None] * 4 + np.array([2, 3])
    low[velocity.ravel()] = -np.inf
    high[velocity.ravel()] = np.inf
    return spaces.Box(low, high, (size,), np.float32)
