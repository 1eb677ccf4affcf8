"""The multi-scale observation world as data: :class:`MultiScaleState` (what changes in a step)
and :class:`MultiScaleTables` (what a config and a batch size fix), the two arguments of every
stage.

The stages are functions of ``(tables, state, ...)`` that read and update the state's arrays
(as Jumanji's ``types.py`` holds a State apart from the env's logic):

* start positions, UAV moves, target motion and sensing (steps 1-3 of section 6.2, Eq. 3.2,
  3.5-3.7, 3.12, 3.13): :mod:`~uavsurv_envs.multiscale.stages`;
* the team reward and the episode's sums (step 4, Eq. 6.4, 3.11, 3.14, 6.6):
  :mod:`~uavsurv_envs.multiscale.reward`;
* what the agents see (the RL observation and the global state):
  :mod:`~uavsurv_envs.multiscale.features`;
* all of them compiled in one call: :class:`~uavsurv_envs.multiscale.compiled.CompiledStep`.

:class:`~uavsurv_envs.multiscale.core.MultiScaleCore` holds one of each, draws the random
numbers and orchestrates the stages; its attributes (``core.uav_node``, ``core.team_z``, ...)
are the arrays of its state (``core.multiscale_state``; ``core.state()`` is the global state
vector of centralised critics).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from uavsurv_envs.multiscale.config import MultiScaleConfig
from uavsurv_envs.multiscale.quadtree import QuadTree
from uavsurv_envs.multiscale.views import TEAMMATE_FEATURES, observation_size, state_size


class MultiScaleTables:
    """The constants of ``n_envs`` episodes of one config.

    Attributes:
        config: the validated configuration; n_envs: N; n_uavs, n_targets: A, B.
        tree: the :class:`~uavsurv_envs.multiscale.quadtree.QuadTree` of ``depth`` levels.
        node_features: ``(K, 4)`` float32 own-node features (normalised depth, FOV centre
            x/width, y/height, resolution s).
        own_and_mask: ``(K, 4 + 14)`` float32, the node features and the node's action mask.
        mate_features: ``(K, 4)`` float32 a teammate's features (in range 1, depth, x, y).
        others: ``(A, A - 1)`` int64 every UAV's teammates in agent order.
        detection_errors: missed detections or false alarms are on.
        n_normal, n_uniform: standard-normal and uniform draws per step and slot.
        obs_dim, state_dim: lengths of one observation and of ``state()``.
        inv_size: ``(2,)`` ``1 / width``, ``1 / height``.
        arange_n, arange_a: ``(N,)``, ``(A,)``; mi ``(N, 1)``, bi ``(1, B)`` index arrays.
        slot_uav_eps, slot_target_eps: ``(N, A)``, ``(N, B)`` flat offsets of the (slot, UAV)
            and (slot, target) rows of the depth histograms.
    """

    def __init__(self, config: MultiScaleConfig, n_envs: int) -> None:
        self.config = config
        self.n_envs = n = int(n_envs)
        self.tree = tree = QuadTree(config.depth, config.region_size)
        self.n_uavs = a = config.n_uavs
        self.n_targets = b = config.n_targets
        eps = config.depth
        width, height = config.region_size
        dnorm = (tree.node_depth - 1) / max(eps - 1, 1)
        self.node_features = np.stack(
            [dnorm, tree.centre[:, 0] / width, tree.centre[:, 1] / height, tree.node_resolution],
            axis=1,
        ).astype(np.float32)  # (K, 4)
        self.others = np.array(
            [[j for j in range(a) if j != i] for i in range(a)], dtype=np.int64
        ).reshape(a, a - 1)  # (A, A-1)
        self.detection_errors = config.p_detect < 1.0 or config.false_alarm_rate > 0.0
        self.n_normal = 4 * b + 2 * a * b
        self.n_uniform = (a * b + 4 * a) if self.detection_errors else 0
        self.obs_dim = observation_size(config)
        self.state_dim = state_size(config)
        self.arange_n = np.arange(n)
        self.arange_a = np.arange(a)
        self.mi = self.arange_n[:, None]
        self.bi = np.arange(b)[None, :]
        self.slot_uav_eps = (self.arange_n[:, None] * a + np.arange(a)) * eps
        self.slot_target_eps = (self.arange_n[:, None] * b + np.arange(b)) * eps
        self.inv_size = np.array([1.0 / width, 1.0 / height])
        mate = np.ones((tree.n_nodes, TEAMMATE_FEATURES), dtype=np.float32)
        mate[:, 1:] = self.node_features[:, :3]
        self.mate_features = mate  # (K, 4): in range (1), depth, x, y
        self.own_and_mask = np.concatenate(
            [self.node_features, tree.masks.astype(np.float32)], axis=1
        )  # (K, 4 + 14)


def _team_pictures(team_z: np.ndarray, team_t: np.ndarray, a: int) -> tuple[np.ndarray, ...]:
    """Every one of ``a`` UAVs' pictures as a read-only view of the team's (unlimited
    communication): ``(N, A, B, 2)`` and ``(N, A, B)``."""
    n, b = team_t.shape
    return np.broadcast_to(team_z[:, None], (n, a, b, 2)), np.broadcast_to(
        team_t[:, None], (n, a, b)
    )


@dataclass(eq=False)
class MultiScaleState:
    """The arrays of ``n_envs`` episodes (leading axis N), each documented with its shape.

    Attributes:
        uav_node: ``(N, A)`` int64 flat node of each UAV (see :mod:`.quadtree`).
        targets: ``(N, B, 4)`` float64 true target states ``(x, ẋ, y, ẏ)``.
        t: ``(N,)`` int64 steps taken in the episode.
        seen: ``(N, A, B)`` bool, ``O_ij^t`` of the last observation (Eq. 3.5).
        observed: ``(N, B)`` bool, the team's ``∨_i O_ij^t`` (Eq. 3.6).
        best_resolution: ``(N, B)`` float64, ``ŝ_j^t`` (Eq. 3.13), 0 when unobserved.
        best_uav: ``(N, B)`` int64 index of each target's best observer.
        team_z, team_t: ``(N, B, 2)`` float64 and ``(N, B)`` int64, the ground station's last
            measurement of each target and its time (``-1`` and 0.0: never).
        uav_z, uav_t: ``(N, A, B, 2)`` and ``(N, A, B)``, each UAV's picture; broadcast views
            of the team's when communication is unlimited (``limited_comm`` False).
        in_range: ``(N, A, A)`` bool, UAV pairs within ``comm_range`` (diagonal True).
        upsilon, psi: ``(N,)`` float64 running Υ and Ψ (Eq. 3.11, 3.14).
        cost: ``(N,)`` int64 running C (Eq. 6.5, 6.6).
        obs_counts: ``(N, B, ε)`` int64, observations of each target at each depth (the depth
            of the best observer), as in Fig. 6.4.
        uav_depth: ``(N, A, ε)`` int64, steps each UAV spent at each depth.
        limited_comm: whether each UAV holds its own picture.

    ``uav_depth_flat`` and ``obs_counts_flat`` are flat views of the histograms (bound again
    after a copy, as the broadcast pictures are).
    """

    uav_node: np.ndarray
    targets: np.ndarray
    t: np.ndarray
    seen: np.ndarray
    observed: np.ndarray
    best_resolution: np.ndarray
    best_uav: np.ndarray
    team_z: np.ndarray
    team_t: np.ndarray
    in_range: np.ndarray
    upsilon: np.ndarray
    psi: np.ndarray
    cost: np.ndarray
    obs_counts: np.ndarray
    uav_depth: np.ndarray
    limited_comm: bool
    uav_z: np.ndarray = field(repr=False)
    uav_t: np.ndarray = field(repr=False)

    @classmethod
    def zeros(cls, config: MultiScaleConfig, n_envs: int) -> MultiScaleState:
        """The arrays of ``n_envs`` episodes before their first reset (no measurement held)."""
        n, a, b, eps = int(n_envs), config.n_uavs, config.n_targets, config.depth
        limited = config.limited_comm
        team_z = np.zeros((n, b, 2), dtype=np.float64)
        team_t = np.full((n, b), -1, dtype=np.int64)
        if limited:
            uav_z = np.zeros((n, a, b, 2), dtype=np.float64)
            uav_t = np.full((n, a, b), -1, dtype=np.int64)
        else:
            uav_z, uav_t = _team_pictures(team_z, team_t, a)
        return cls(
            uav_node=np.zeros((n, a), dtype=np.int64),
            targets=np.zeros((n, b, 4), dtype=np.float64),
            t=np.zeros(n, dtype=np.int64),
            seen=np.zeros((n, a, b), dtype=bool),
            observed=np.zeros((n, b), dtype=bool),
            best_resolution=np.zeros((n, b), dtype=np.float64),
            best_uav=np.zeros((n, b), dtype=np.int64),
            team_z=team_z,
            team_t=team_t,
            in_range=np.ones((n, a, a), dtype=bool),
            upsilon=np.zeros(n, dtype=np.float64),
            psi=np.zeros(n, dtype=np.float64),
            cost=np.zeros(n, dtype=np.int64),
            obs_counts=np.zeros((n, b, eps), dtype=np.int64),
            uav_depth=np.zeros((n, a, eps), dtype=np.int64),
            limited_comm=limited,
            uav_z=uav_z,
            uav_t=uav_t,
        )

    def __post_init__(self) -> None:
        self._bind_views()

    def _bind_views(self) -> None:
        """The arrays that are views of others: flat views of the histograms and, with
        unlimited communication, every UAV's picture as a view of the ground station's."""
        self.uav_depth_flat = self.uav_depth.reshape(-1)
        self.obs_counts_flat = self.obs_counts.reshape(-1)
        if not self.limited_comm:
            a = self.uav_node.shape[1]
            self.uav_z, self.uav_t = _team_pictures(self.team_z, self.team_t, a)

    def clear(self, s: np.ndarray) -> None:
        """Slots ``s`` back to the start of an episode: no step, no measurement, no sums."""
        self.t[s] = 0
        self.team_z[s] = 0.0
        self.team_t[s] = -1
        if self.limited_comm:
            self.uav_z[s] = 0.0
            self.uav_t[s] = -1
        self.upsilon[s] = 0.0
        self.psi[s] = 0.0
        self.cost[s] = 0
        self.obs_counts[s] = 0
        self.uav_depth[s] = 0

    def __getstate__(self) -> dict[str, Any]:
        """Everything but the views, which :meth:`__setstate__` binds again to the copied arrays
        (a plain copy would detach them: ``pickle`` and ``copy.deepcopy`` copy views as arrays)."""
        state = {f.name: getattr(self, f.name) for f in fields(self)}
        if not self.limited_comm:
            del state["uav_z"], state["uav_t"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind_views()
