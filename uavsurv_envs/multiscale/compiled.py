"""The compiled path's bookkeeping: :class:`CompiledStep` holds the constant tables and
parameter vectors of :mod:`.kernels` and calls :func:`.kernels.run` on a
:class:`~uavsurv_envs.multiscale.state.MultiScaleState`, once per reset's sensing, step or
observation (``kernel="numba"``; bit-identical to the stages of the numpy reference).
"""

from __future__ import annotations

import numpy as np

from uavsurv_envs.multiscale import kernels
from uavsurv_envs.multiscale.reward import reward_and_psi
from uavsurv_envs.multiscale.state import MultiScaleState, MultiScaleTables


class CompiledStep:
    """Constant tables and parameters of the compiled path (:mod:`.kernels`) of one
    :class:`~uavsurv_envs.multiscale.state.MultiScaleTables`."""

    def __init__(self, tables: MultiScaleTables) -> None:
        cfg, tree = tables.config, tables.tree
        self.tables = tables
        self.ntab = np.ascontiguousarray(
            np.concatenate(
                [tree.neighbours, tree.node_depth[:, None], tree.node_row[:, None],
                 tree.node_col[:, None]], axis=1,
            ), dtype=np.int64,
        )  # fmt: skip
        self.ftab = np.ascontiguousarray(
            np.concatenate([tree.node_resolution[:, None], tree.fov, tree.centre], axis=1)
        )
        fp = np.zeros(kernels.N_FPARAMS)
        size = np.asarray(cfg.region_size, dtype=np.float64)
        fp[kernels.FP_LEAF_X], fp[kernels.FP_LEAF_Y] = tree._leaf_scale
        fp[kernels.FP_WIDTH], fp[kernels.FP_HEIGHT] = size
        fp[kernels.FP_SQRT_Q] = np.sqrt(cfg.process_noise)
        fp[kernels.FP_SQRT_U] = np.sqrt(cfg.obs_noise)
        fp[kernels.FP_P_DETECT] = cfg.p_detect
        fp[kernels.FP_FALSE_ALARM] = cfg.false_alarm_rate
        fp[kernels.FP_RANGE] = cfg.comm_range
        fp[kernels.FP_ALPHA], fp[kernels.FP_BETA] = cfg.alpha, 1.0 - cfg.alpha
        fp[kernels.FP_INV_W], fp[kernels.FP_INV_H] = tables.inv_size
        fp[kernels.FP_INV_E] = 1.0 / cfg.max_cycles
        ip = np.zeros(kernels.N_IPARAMS, dtype=np.int64)
        ip[kernels.IP_DEPTH] = cfg.depth
        ip[kernels.IP_LEAF_SIDE] = tree.n_leaf_side
        ip[kernels.IP_NOISE] = cfg.process_noise > 0.0
        ip[kernels.IP_DETECT] = tables.detection_errors
        ip[kernels.IP_FALSE_ALARM] = cfg.false_alarm_rate > 0.0
        ip[kernels.IP_LIMITED] = cfg.limited_comm
        self.fp, self.ip = fp, ip
        self.rewards = np.zeros(tables.n_envs, dtype=np.float64)
        # Placeholders of the arguments a mode of kernels.run does not use.
        self.no_slots = np.zeros(0, dtype=np.int64)
        self.no_actions = np.zeros((1, 1), dtype=np.int64)
        self.no_obs = np.zeros((0, 0, 0), dtype=np.float32)
        self.no_pictures = (np.zeros((1, 1, 1, 2)), np.zeros((1, 1, 1), dtype=np.int64))
        self.mate32 = np.ascontiguousarray(tables.mate_features)
        self.own32 = np.ascontiguousarray(tables.own_and_mask)

    def run(self, mode: int, state: MultiScaleState, slots, actions, normal, n_off: int,
            uniform, obs) -> None:  # fmt: skip
        """One call of :func:`.kernels.run` on ``state`` and these tables."""
        if state.limited_comm:
            uav_z, uav_t = state.uav_z, state.uav_t
        else:  # placeholders: the kernels read team_z/team_t instead
            uav_z, uav_t = self.no_pictures
        kernels.run(
            mode, slots, actions, state.t, state.uav_node, state.targets, normal, n_off, uniform,
            self.ntab, self.ftab, self.fp, self.ip, state.seen, state.observed,
            state.best_resolution, state.best_uav, state.team_z, state.team_t, uav_z, uav_t,
            state.in_range, state.upsilon, state.psi, state.cost, state.obs_counts,
            state.uav_depth, self.rewards, self.own32, self.mate32, obs,
        )  # fmt: skip

    def sense(self, state: MultiScaleState, s: np.ndarray, normal, uniform) -> None:
        """A reset's sensing of slots ``s`` (:func:`.stages.sense`); ``normal``
        ``(len(s), 2 A B)``, ``uniform`` ``(len(s), n_uniform)``."""
        self.run(kernels.SENSE, state, s, self.no_actions, normal, 0, uniform, self.no_obs)

    def advance(
        self, state: MultiScaleState, actions: np.ndarray, normal, uniform, obs=None
    ) -> np.ndarray:
        """A step of every slot after its draws (with ``obs`` also the observations, in the
        same call): the stages and :func:`.reward.score`; returns the ``(N,)`` rewards."""
        mode = kernels.ADVANCE if obs is None else kernels.ADVANCE | kernels.OBSERVE
        self.run(
            mode, state, self.no_slots, np.ascontiguousarray(actions, dtype=np.int64), normal,
            4 * self.tables.n_targets, uniform, self.no_obs if obs is None else obs,
        )  # fmt: skip
        if self.tables.n_targets <= 128:
            return self.rewards.copy()
        return reward_and_psi(self.tables, state)  # numpy's recursive pairwise sums

    def observations(self, state: MultiScaleState, normal, uniform) -> np.ndarray:
        """``(N, A, obs_dim)`` float32 (:func:`.features.observations`)."""
        t = self.tables
        out = np.empty((t.n_envs, t.n_uavs, t.obs_dim), dtype=np.float32)
        self.run(kernels.OBSERVE, state, self.no_slots, self.no_actions, normal, 0, uniform, out)
        return out
