"""Batched numpy core of the multi-scale observation environment (no PettingZoo here).

:class:`ObservationCore` steps ``n_envs`` independent episodes at once; every state array has a
leading batch axis. Each episode (slot) owns one ``np.random.Generator``, made in :meth:`reset`
from its seed and used for everything random in that episode, in a fixed order per step, so
that slot ``i`` of a batch and a batch of one (the ParallelEnv) with the same seed and actions
follow identical trajectories.

One step, for every slot (section 6.2, Fig. 6.2):

1. each UAV moves to the node given by its action (an unavailable move keeps it in place);
2. targets move (Eq. 3.2) and reflect at the border;
3. UAVs observe the targets inside their FOV (Eq. 3.5, optionally with missed detections),
   the team's resolution of each target is the best observer's (Eq. 3.12, 3.13, 6.2), and each
   observation yields a noisy measurement (Eq. 3.7) that updates the pictures;
4. the team reward ``g_t`` (Eq. 6.4 with OR/max) and the episode sums Υ, Ψ, C (Eq. 3.11, 3.14,
   6.6) are updated.

The draws per step and slot are, in this order: one standard-normal block of ``4 B`` (process
noise) + ``2 A B`` (measurement noise per UAV and target) values, then, if detection errors are
on, one uniform block of ``A B`` (missed detections) + ``4 A`` (false alarms) values.

``config.kernel`` selects the implementation of the step, the sensing and the observations:
``"numba"`` (compiled, :mod:`.kernels`) or ``"numpy"`` (the reference, this module); both draw
the same numbers and give bit-identical episodes.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from uavsurv_envs.multiscale import kernels
from uavsurv_envs.multiscale import targets as tgt
from uavsurv_envs.multiscale.config import ObservationConfig
from uavsurv_envs.multiscale.quadtree import N_MOVES, QuadTree
from uavsurv_envs.validation import check_action_array, check_int

OWN_FEATURES = 4  # normalised depth, x, y of the FOV centre, resolution s
TARGET_FEATURES = 4  # known, x, y, age
TEAMMATE_FEATURES = 4  # in range, normalised depth, x, y


class ObservationCore:
    """``n_envs`` episodes of the multi-scale observation problem, stepped together.

    State arrays (read them, do not write them):
        uav_node: ``(n_envs, A)`` int64 flat node of each UAV (see :mod:`.quadtree`).
        targets: ``(n_envs, B, 4)`` float64 true target states ``(x, ẋ, y, ẏ)``.
        t: ``(n_envs,)`` int64 steps taken in the episode.
        seen: ``(n_envs, A, B)`` bool, ``O_ij^t`` of the last observation (Eq. 3.5).
        observed: ``(n_envs, B)`` bool, the team's ``∨_i O_ij^t`` (Eq. 3.6).
        best_resolution: ``(n_envs, B)`` float64, ``ŝ_j^t`` (Eq. 3.13), 0 when unobserved.
        team_z, team_t: ``(n_envs, B, 2)`` float64 and ``(n_envs, B)`` int64, the ground
            station's last measurement of each target and its time (``-1`` and 0.0: never).
        uav_z, uav_t: ``(n_envs, A, B, 2)`` and ``(n_envs, A, B)``, each UAV's picture; the same
            arrays as the team's (broadcast views) when communication is unlimited.
        in_range: ``(n_envs, A, A)`` bool, UAV pairs within ``comm_range`` (diagonal True).
        upsilon, psi: ``(n_envs,)`` float64 running Υ and Ψ (Eq. 3.11, 3.14).
        cost: ``(n_envs,)`` int64 running C (Eq. 6.5, 6.6).
        obs_counts: ``(n_envs, B, ε)`` int64, observations of each target at each depth (the
            depth of the best observer), as in Fig. 6.4.
    """

    def __init__(self, config: ObservationConfig, n_envs: int = 1) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs must be an integer >= 1, got {n_envs!r}")
        self.config = config
        self.n_envs = n = int(n_envs)
        self.tree = tree = QuadTree(config.depth, config.region_size)
        self.n_uavs = a = config.n_uavs
        self.n_targets = b = config.n_targets
        eps = config.depth
        width, height = config.region_size

        # Constant tables.
        dnorm = (tree.node_depth - 1) / max(eps - 1, 1)
        self._node_features = np.stack(
            [dnorm, tree.centre[:, 0] / width, tree.centre[:, 1] / height, tree.node_resolution],
            axis=1,
        ).astype(np.float32)  # (K, 4)
        self._others = np.array(
            [[j for j in range(a) if j != i] for i in range(a)], dtype=np.int64
        ).reshape(a, a - 1)  # (A, A-1)
        self._detection_errors = config.p_detect < 1.0 or config.false_alarm_rate > 0.0
        self._n_normal = 4 * b + 2 * a * b
        self._n_uniform = (a * b + 4 * a) if self._detection_errors else 0
        self.obs_dim = OWN_FEATURES + N_MOVES + TARGET_FEATURES * b + TEAMMATE_FEATURES * (a - 1)
        self.state_dim = 1 + OWN_FEATURES * a + 4 * b + TARGET_FEATURES * b
        self._arange_n = np.arange(n)
        self._arange_a = np.arange(a)
        self._mi = self._arange_n[:, None]
        self._bi = np.arange(b)[None, :]
        self._slot_uav_eps = (self._arange_n[:, None] * a + np.arange(a)) * eps
        self._slot_target_eps = (self._arange_n[:, None] * b + np.arange(b)) * eps
        self._inv_size = np.array([1.0 / width, 1.0 / height])
        mate = np.ones((tree.n_nodes, TEAMMATE_FEATURES), dtype=np.float32)
        mate[:, 1:] = self._node_features[:, :3]
        self._mate_features = mate  # (K, 4): in range (1), depth, x, y
        self._own_and_mask = np.concatenate(
            [self._node_features, tree.masks.astype(np.float32)], axis=1
        )  # (K, 4 + 14)

        # State.
        self.rngs: list[np.random.Generator | None] = [None] * n
        self.uav_node = np.zeros((n, a), dtype=np.int64)
        self.targets = np.zeros((n, b, 4), dtype=np.float64)
        self.t = np.zeros(n, dtype=np.int64)
        self.seen = np.zeros((n, a, b), dtype=bool)
        self.observed = np.zeros((n, b), dtype=bool)
        self.best_resolution = np.zeros((n, b), dtype=np.float64)
        self.team_z = np.zeros((n, b, 2), dtype=np.float64)
        self.team_t = np.full((n, b), -1, dtype=np.int64)
        if config.limited_comm:
            self.uav_z = np.zeros((n, a, b, 2), dtype=np.float64)
            self.uav_t = np.full((n, a, b), -1, dtype=np.int64)
        self.in_range = np.ones((n, a, a), dtype=bool)
        self.upsilon = np.zeros(n, dtype=np.float64)
        self.psi = np.zeros(n, dtype=np.float64)
        self.cost = np.zeros(n, dtype=np.int64)
        self.obs_counts = np.zeros((n, b, eps), dtype=np.int64)
        self._uav_depth = np.zeros((n, a, eps), dtype=np.int64)
        self._best_uav = np.zeros((n, b), dtype=np.int64)  # index of each target's best observer
        self._normal = np.zeros((n, self._n_normal), dtype=np.float64)
        self._uniform = np.zeros((n, self._n_uniform), dtype=np.float64)
        self._bind_views()
        self._compiled = config.kernel == "numba"
        if self._compiled:
            self._kernel_tables()

    def _kernel_tables(self) -> None:
        """Constant tables and parameters of the compiled path (:mod:`.kernels`)."""
        cfg, tree = self.config, self.tree
        self._ntab = np.ascontiguousarray(
            np.concatenate(
                [tree.neighbours, tree.node_depth[:, None], tree.node_row[:, None],
                 tree.node_col[:, None]], axis=1,
            ), dtype=np.int64,
        )  # fmt: skip
        self._ftab = np.ascontiguousarray(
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
        fp[kernels.FP_INV_W], fp[kernels.FP_INV_H] = self._inv_size
        fp[kernels.FP_INV_E] = 1.0 / cfg.max_cycles
        ip = np.zeros(kernels.N_IPARAMS, dtype=np.int64)
        ip[kernels.IP_DEPTH] = cfg.depth
        ip[kernels.IP_LEAF_SIDE] = tree.n_leaf_side
        ip[kernels.IP_NOISE] = cfg.process_noise > 0.0
        ip[kernels.IP_DETECT] = self._detection_errors
        ip[kernels.IP_FALSE_ALARM] = cfg.false_alarm_rate > 0.0
        ip[kernels.IP_LIMITED] = cfg.limited_comm
        self._fp, self._ip = fp, ip
        self._rewards = np.zeros(self.n_envs, dtype=np.float64)
        # Placeholders of the arguments a mode of kernels.run does not use.
        self._no_slots = np.zeros(0, dtype=np.int64)
        self._no_actions = np.zeros((1, 1), dtype=np.int64)
        self._no_obs = np.zeros((0, 0, 0), dtype=np.float32)
        self._mate32 = np.ascontiguousarray(self._mate_features)
        self._own32 = np.ascontiguousarray(self._own_and_mask)
        if cfg.limited_comm:
            self._k_pictures = (self.uav_z, self.uav_t)
        else:  # placeholders: the kernels read team_z/team_t instead
            self._k_pictures = (np.zeros((1, 1, 1, 2)), np.zeros((1, 1, 1), dtype=np.int64))

    def _bind_views(self) -> None:
        """The arrays that are views of others: flat views of the histograms and, with
        unlimited communication, every UAV's picture as a view of the ground station's."""
        self._uav_depth_flat = self._uav_depth.reshape(-1)
        self._obs_counts_flat = self.obs_counts.reshape(-1)
        self._normal_rows = list(self._normal)  # each slot's draws (a loop over rows is costly)
        self._uniform_rows = list(self._uniform)
        if getattr(self, "_ahead", 1) > 1:
            self._ahead_rows = list(self._ahead_buf.reshape(self.n_envs, -1))
        if not self.config.limited_comm:
            n, a, b = self.n_envs, self.n_uavs, self.n_targets
            self.uav_z = np.broadcast_to(self.team_z[:, None], (n, a, b, 2))
            self.uav_t = np.broadcast_to(self.team_t[:, None], (n, a, b))

    def __getstate__(self) -> dict[str, Any]:
        """Everything but the views, which :meth:`__setstate__` binds again to the copied arrays
        (a plain copy would detach them: ``pickle`` and ``copy.deepcopy`` copy views as arrays)."""
        state = self.__dict__.copy()
        views = ["_uav_depth_flat", "_obs_counts_flat", "_normal_rows", "_uniform_rows"]
        if getattr(self, "_ahead", 1) > 1:
            views.append("_ahead_rows")
        if not self.config.limited_comm:
            views += ["uav_z", "uav_t"]
        for name in views:
            del state[name]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()

    def draw_ahead(self, steps: int) -> None:
        """Let each slot draw the step noise of ``steps`` steps in one generator call.

        The same numbers in the same order as one call per step (``standard_normal`` of ``n``
        values is ``n`` single draws), so episodes are unchanged; only each slot's generator runs
        up to ``steps - 1`` steps ahead of the episode. Use it only when every episode's
        generator is discarded at its end (the vector env does: each reset seeds a new one),
        never when a generator goes on to the next episode (the ParallelEnv's
        ``reset(seed=None)``). Without effect when detection errors are on (their uniforms
        interleave with the normals each step).
        """
        steps = check_int("steps", steps, 1)
        if self._n_uniform:
            steps = 1
        self._ahead = steps
        if steps > 1:
            self._ahead_buf = np.zeros((self.n_envs, steps, self._n_normal))
            self._ahead_pos = np.full(self.n_envs, steps, dtype=np.int64)  # all empty
            self._bind_views()

    # -- episode control ------------------------------------------------------------------------

    def reset(self, slots: Sequence[int] | np.ndarray, rngs: Sequence[np.random.Generator]) -> None:
        """Start new episodes in ``slots``; ``rngs[k]`` becomes the generator of ``slots[k]``
        (as :meth:`uavsurv_envs.search.core.SearchCore.reset`)."""
        slots_arr = np.asarray(slots, dtype=np.int64).reshape(-1)
        if slots_arr.size and (slots_arr.min() < 0 or slots_arr.max() >= self.n_envs):
            raise ValueError(f"slots must be indices in [0, {self.n_envs - 1}], got {slots!r}")
        cfg, tree = self.config, self.tree
        a, b = self.n_uavs, self.n_targets
        n_reset_uniform = 3 * b + (2 * a if cfg.start == "random_leaves" else 0)
        uni_init = np.empty((len(slots_arr), n_reset_uniform))
        normal = np.empty((len(slots_arr), 2 * a * b))
        uni_sense = np.empty((len(slots_arr), self._n_uniform))
        if getattr(self, "_ahead", 1) > 1:
            self._ahead_pos[slots_arr] = self._ahead  # a new generator: nothing drawn ahead
        for i, (slot, rng) in enumerate(zip(slots_arr, rngs, strict=True)):
            self.rngs[slot] = rng
            rng.random(out=uni_init[i])
            rng.standard_normal(out=normal[i])
            if self._n_uniform:
                rng.random(out=uni_sense[i])

        s = slots_arr
        self.targets[s] = tgt.initial_states(
            uni_init[:, : 3 * b].reshape(-1, b, 3), cfg.region_size, cfg.target_speed
        )
        if cfg.start == "root":
            self.uav_node[s] = 0
        elif cfg.start == "random_leaves":
            cells = (uni_init[:, 3 * b :].reshape(-1, a, 2) * tree.n_leaf_side).astype(np.int64)
            self.uav_node[s] = tree.index(cfg.depth, cells[..., 0], cells[..., 1])
        else:
            self.uav_node[s] = [tree.index(*node) for node in cfg.start]
        self.t[s] = 0
        self.team_z[s] = 0.0
        self.team_t[s] = -1
        if cfg.limited_comm:
            self.uav_z[s] = 0.0
            self.uav_t[s] = -1
        self.upsilon[s] = 0.0
        self.psi[s] = 0.0
        self.cost[s] = 0
        self.obs_counts[s] = 0
        self._uav_depth[s] = 0
        if self._compiled:
            self._run(kernels.SENSE, s, self._no_actions, normal, 0, uni_sense, self._no_obs)
        else:
            self._sense(s, normal.reshape(-1, a, b, 2), uni_sense)

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance every slot by one step.

        Slots whose episode has ended (``t >= max_cycles``) keep running and accumulating; the
        caller resets them.

        Args:
            actions: ``(n_envs, A)`` integer moves in ``[0, 14)`` (see :mod:`.quadtree`).

        Returns:
            ``(rewards, terminated, truncated)``, each ``(n_envs,)``: the team reward ``g_t``
            (float64), always-False termination and truncation at ``max_cycles``.

        Raises:
            ValueError: wrong shape or a move outside ``[0, 14)``.
        """
        actions = check_action_array(actions, (self.n_envs, self.n_uavs), N_MOVES)
        if None in self.rngs:
            raise RuntimeError("reset() must be called before step()")
        return self._advance(actions)

    def _advance(
        self, actions: np.ndarray, obs: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`step` without argument checks (for callers that validated the actions); with
        ``obs`` (``(n_envs, A, obs_dim)`` float32) also writes :meth:`observations` into it."""
        cfg, tree = self.config, self.tree
        n, a, b = self.n_envs, self.n_uavs, self.n_targets
        if getattr(self, "_ahead", 1) > 1:
            pos, rows = self._ahead_pos, self._ahead_rows
            empty = np.flatnonzero(pos >= self._ahead)
            for k in empty.tolist():
                self.rngs[k].standard_normal(out=rows[k])
            pos[empty] = 0
            self._normal[...] = self._ahead_buf[self._arange_n, pos]
            pos += 1
        elif self._n_uniform:
            rows = zip(self.rngs, self._normal_rows, self._uniform_rows, strict=True)
            for rng, normal, uniform in rows:
                rng.standard_normal(out=normal)
                rng.random(out=uniform)
        else:
            for rng, normal in zip(self.rngs, self._normal_rows, strict=True):
                rng.standard_normal(out=normal)
        if self._compiled:
            return self._advance_compiled(actions, obs)

        new = tree.neighbours[self.uav_node, actions]
        self.uav_node = np.where(new >= 0, new, self.uav_node)
        self.targets = tgt.propagate(
            self.targets,
            self._normal[:, : 4 * b].reshape(n, b, 4),
            cfg.region_size,
            cfg.process_noise,
        )
        self.t += 1
        self._sense(slice(None), self._normal[:, 4 * b :].reshape(n, a, b, 2), self._uniform)

        observed, best = self.observed, self.best_resolution
        alpha = cfg.alpha
        rewards = np.add.reduce(alpha * observed + (1.0 - alpha) * best, axis=1) / b
        self.upsilon += np.add.reduce(observed, axis=1)
        self.psi += np.add.reduce(best, axis=1)
        eps = cfg.depth
        uav_depth = tree.node_depth[self.uav_node]  # (n, A)
        self.cost += eps * a - np.add.reduce(uav_depth, axis=1)
        # Histograms through flat (slot, UAV or target, depth) indices, unique within a step.
        self._uav_depth_flat[self._slot_uav_eps + uav_depth - 1] += 1
        best_depth = uav_depth[self._mi, self._best_uav]  # (n, B)
        self._obs_counts_flat[(self._slot_target_eps + best_depth - 1)[observed]] += 1
        truncated = self.t >= cfg.max_cycles
        if obs is not None:
            obs[...] = self.observations()
        return rewards, np.zeros(n, dtype=bool), truncated

    def _run(self, mode: int, slots, actions, normal, n_off: int, uniform, obs) -> None:
        """One call of :func:`.kernels.run` on this core's state and tables."""
        uav_z, uav_t = self._k_pictures
        kernels.run(
            mode, slots, actions, self.t, self.uav_node, self.targets, normal, n_off, uniform,
            self._ntab, self._ftab, self._fp, self._ip, self.seen, self.observed,
            self.best_resolution, self._best_uav, self.team_z, self.team_t, uav_z, uav_t,
            self.in_range, self.upsilon, self.psi, self.cost, self.obs_counts, self._uav_depth,
            self._rewards, self._own32, self._mate32, obs,
        )  # fmt: skip

    def _advance_compiled(
        self, actions: np.ndarray, obs: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The step after the draws (and with ``obs`` the observations) in one kernel call."""
        mode = kernels.ADVANCE if obs is None else kernels.ADVANCE | kernels.OBSERVE
        self._run(
            mode, self._no_slots, np.ascontiguousarray(actions, dtype=np.int64), self._normal,
            4 * self.n_targets, self._uniform, self._no_obs if obs is None else obs,
        )  # fmt: skip
        n, b = self.n_envs, self.n_targets
        if b <= 128:
            rewards = self._rewards.copy()
        else:  # numpy's recursive pairwise sums, as in the reference
            observed, best, alpha = self.observed, self.best_resolution, self.config.alpha
            rewards = np.add.reduce(alpha * observed + (1.0 - alpha) * best, axis=1) / b
            self.psi += np.add.reduce(best, axis=1)
        return rewards, np.zeros(n, dtype=bool), self.t >= self.config.max_cycles

    # -- sensing --------------------------------------------------------------------------------

    def _sense(self, s: Any, normal: np.ndarray, uniform: np.ndarray) -> None:
        """Observe and measure the targets in slots ``s`` (Eq. 3.5-3.7, 3.12, 3.13).

        ``s`` is ``slice(None)`` (every slot, in a step) or an index array (in a reset).
        """
        cfg, tree = self.config, self.tree
        a, b = self.n_uavs, self.n_targets
        node = self.uav_node[s]  # (m, A)
        states = self.targets[s]  # (m, B, 4)
        m = node.shape[0]
        t = self.t[s]  # (m,)

        cells = tree.leaf_cells_xy(states[..., ::2])  # (m, B, 2) column, row
        col, row = cells[..., 0], cells[..., 1]
        shift = (cfg.depth - tree.node_depth[node])[..., None]  # (m, A, 1)
        seen = ((row[:, None, :] >> shift) == tree.node_row[node][..., None]) & (
            (col[:, None, :] >> shift) == tree.node_col[node][..., None]
        )  # (m, A, B)
        if self._detection_errors:
            seen &= uniform[:, : a * b].reshape(m, a, b) < cfg.p_detect
        res = np.where(seen, tree.node_resolution[node][..., None], 0.0)  # (m, A, B)
        observed = np.logical_or.reduce(seen, axis=1)  # (m, B)
        best_uav = res.argmax(axis=1)  # (m, B), lowest UAV index on ties
        best = np.maximum.reduce(res, axis=1)
        z = tgt.measure(states[:, None], normal, cfg.obs_noise)  # (m, A, B, 2)
        mi = self._mi if m == self.n_envs else np.arange(m)[:, None]
        bi = self._bi
        z_best = z[mi, best_uav, bi]  # (m, B, 2)

        team_z = self.team_z[s]  # a view in a step, a copy in a reset
        team_t = self.team_t[s]
        np.copyto(team_z, z_best, where=observed[..., None])
        np.copyto(team_t, t[:, None], where=observed)
        if cfg.limited_comm:
            uav_z, uav_t = self.uav_z[s], self.uav_t[s]
            centre = tree.centre[node]  # (m, A, 2)
            dist = np.linalg.norm(centre[:, :, None] - centre[:, None], axis=-1)
            in_range = dist <= cfg.comm_range  # (m, A, A)
            res_recv = np.where(in_range[..., None], res[:, None], 0.0)  # (m, A_recv, A_src, B)
            src = res_recv.argmax(axis=2)  # (m, A_recv, B)
            got = np.maximum.reduce(res_recv, axis=2) > 0.0
            z_recv = z[mi[..., None], src, bi[None]]  # (m, A_recv, B, 2)
            np.copyto(uav_z, z_recv, where=got[..., None])
            np.copyto(uav_t, t[:, None, None], where=got)
            self.in_range[s] = in_range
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
            self.team_z[s] = team_z
            self.team_t[s] = team_t
            if cfg.limited_comm:
                self.uav_z[s] = uav_z
                self.uav_t[s] = uav_t
        self.seen[s] = seen
        self.observed[s] = observed
        self.best_resolution[s] = best
        self._best_uav[s] = best_uav

    # -- views ----------------------------------------------------------------------------------

    def action_masks(self, slot: int | None = None) -> np.ndarray:
        """``(n_envs, A, 14)`` int8, 1 where a move is available (:attr:`QuadTree.masks`);
        with ``slot``, episode ``slot``'s ``(A, 14)`` only."""
        return self.tree.masks[self.uav_node if slot is None else self.uav_node[slot]]

    def _picture(self, z: np.ndarray, times: np.ndarray) -> np.ndarray:
        """Features ``(..., B, 4)`` float32 of a picture: known, x/width, y/height, age/E.

        Relies on unknown entries of ``z`` being 0 (see :meth:`reset`).
        """
        known = times >= 0
        out = np.empty((*times.shape, TARGET_FEATURES), dtype=np.float32)
        out[..., 0] = known
        xy = out[..., 1:3]
        np.multiply(z, self._inv_size, out=xy)
        np.minimum(np.maximum(xy, 0.0, out=xy), 1.0, out=xy)
        t = self.t.reshape((-1,) + (1,) * (times.ndim - 1))
        age = np.minimum((t - times) * (1.0 / self.config.max_cycles), 1.0)
        np.multiply(age, known, out=out[..., 3])
        return out

    def picture_features(self) -> np.ndarray:
        """``(n_envs, A, B, 4)`` float32 per UAV and target: known, x/width, y/height, age/E.

        Positions are the last measurement the UAV holds (clipped to the region); age is the
        number of steps since it, divided by ``max_cycles`` (at most 1). Unknown targets are
        all zeros. With unlimited communication every UAV holds the ground station's picture
        (a broadcast view is returned).
        """
        if self.config.limited_comm:
            return self._picture(self.uav_z, self.uav_t)
        team = self._picture(self.team_z, self.team_t)
        return np.broadcast_to(team[:, None], (self.n_envs, self.n_uavs, *team.shape[1:]))

    def observations(self, slots: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """``(n_envs, A, obs_dim)`` float32 in [0, 1] (layout in :mod:`.views`); with
        ``slots``, of those episodes only."""
        if slots is not None:
            return self.observations()[np.asarray(slots, dtype=np.int64)]
        n, a, b = self.n_envs, self.n_uavs, self.n_targets
        out = np.empty((n, a, self.obs_dim), dtype=np.float32)
        if self._compiled:
            self._run(
                kernels.OBSERVE, self._no_slots, self._no_actions, self._normal, 0,
                self._uniform, out,
            )  # fmt: skip
            return out
        t0 = OWN_FEATURES + N_MOVES
        t1 = t0 + TARGET_FEATURES * b
        out[..., :t0] = self._own_and_mask[self.uav_node]
        if self.config.limited_comm:
            pic = self._picture(self.uav_z, self.uav_t).reshape(n, a, TARGET_FEATURES * b)
        else:
            pic = self._picture(self.team_z, self.team_t).reshape(n, 1, TARGET_FEATURES * b)
        out[..., t0:t1] = pic
        if a > 1:
            mates = self._mate_features[self.uav_node[:, self._others]]  # (n, A, A-1, 4)
            if self.config.limited_comm:
                in_range = self.in_range[:, self._arange_a[:, None], self._others]
                mates = mates * in_range[..., None]
            out[..., t1:] = mates.reshape(n, a, TEAMMATE_FEATURES * (a - 1))
        return out

    def state(self, slots: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """``(n_envs, state_dim)`` float32 global state (layout in :mod:`.views`); with
        ``slots``, of those episodes only."""
        if slots is not None:
            return self.state()[np.asarray(slots, dtype=np.int64)]
        n, b = self.n_envs, self.n_targets
        cfg = self.config
        inv_v = 1.0 / cfg.target_speed if cfg.target_speed > 0 else 1.0
        out = np.empty((n, self.state_dim), dtype=np.float32)
        out[:, 0] = self.t / cfg.max_cycles
        o1 = 1 + OWN_FEATURES * self.n_uavs
        out[:, 1:o1] = self._node_features[self.uav_node].reshape(n, -1)
        truth = out[:, o1 : o1 + 4 * b].reshape(n, b, 4)
        truth[..., :2] = self.targets[..., ::2] * self._inv_size
        truth[..., 2:] = self.targets[..., 1::2] * inv_v
        out[:, o1 + 4 * b :] = self._picture(self.team_z, self.team_t).reshape(n, 4 * b)
        return out

    @property
    def uav_depth_counts(self) -> np.ndarray:
        """``(n_envs, ε)`` int64, UAV-steps spent at each depth in the episode."""
        return self._uav_depth.sum(axis=1)

    def episode_stats(self, slot: int = 0) -> dict[str, Any]:
        """The episode's objective and statistics so far, for slot ``slot``.

        Keys: ``g`` (Eq. 3.15), ``upsilon`` = Υ/(B·E'), ``psi`` = Ψ/(B·E'), ``cost`` = C (Eq. 6.6),
        ``upsilon_sum`` Υ, ``psi_sum`` Ψ, ``cost_per_uav_step`` C/(A·E'), ``length`` E' (steps
        taken), ``observations_per_depth`` (ε ints), ``observations_per_target_depth`` (B x ε
        ints), ``uav_steps_per_depth`` (ε ints). E' = ``t`` (= E at the episode's end).
        """
        cfg = self.config
        steps = int(self.t[slot])
        denom = max(steps, 1) * self.n_targets
        ups, psi = float(self.upsilon[slot]), float(self.psi[slot])
        counts = self.obs_counts[slot]
        return {
            "g": (cfg.alpha * ups + (1.0 - cfg.alpha) * psi) / denom,
            "upsilon": ups / denom,
            "psi": psi / denom,
            "cost": int(self.cost[slot]),
            "upsilon_sum": ups,
            "psi_sum": psi,
            "cost_per_uav_step": float(self.cost[slot]) / (max(steps, 1) * self.n_uavs),
            "length": steps,
            "observations_per_depth": tuple(counts.sum(axis=0).tolist()),
            "observations_per_target_depth": tuple(map(tuple, counts.tolist())),
            "uav_steps_per_depth": tuple(self._uav_depth[slot].sum(axis=0).tolist()),
        }
