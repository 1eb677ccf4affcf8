"""The search world as data: :class:`SearchState` (what changes in a step) and
:class:`SearchTables` (what a config and a batch size fix), the two arguments of every stage.

The stages are functions of ``(tables, state, ...)`` that read and update the state's arrays
(as Jumanji's ``types.py`` holds a State apart from the env's logic):

* move, sense and Bayes (steps 1-3, Eq. 3.4, Eq. 4.1): :mod:`~uavsurv_envs.search.stages`;
* links and merge (step 4, section 3.2.6, section 4.3):
  :class:`~uavsurv_envs.search.communication.Communication`;
* declare and reward (step 5, Eq. 3.8, 3.9): :mod:`~uavsurv_envs.search.reward`;
* what the agents see: :mod:`~uavsurv_envs.search.views`.

:class:`~uavsurv_envs.search.core.SearchCore` holds one of each, orchestrates the stages and
gives its attributes (``core.pos``, ``core.gs_cell``, ...) as views of them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from uavsurv_envs.search import actions, sensor_log
from uavsurv_envs.search.config import SearchConfig
from uavsurv_envs.search.occupancy import DECLARE_TOL, log_likelihood_ratios, threshold_logodds


class SearchTables:
    """The constants of ``n_envs`` episodes of one config: sizes, sensor constants, move tables.

    Attributes:
        config: the validated configuration; n_envs: N.
        n_uavs, n_holders, rows, cols, n_cells: A, H (the UAVs, then the ground station), L, W, C.
        p, q: ``(A,)`` each UAV's detection and false-alarm probabilities (Eq. 3.4).
        l_pos, l_neg: ``(A,)`` their log-likelihood ratios (Eq. 4.1).
        origin_class: ``(A,)`` each UAV's sensor class (UAVs with equal ``(p, q)``);
            class_l_pos, class_l_neg: ``(K,)`` the classes' ratios.
        theta_logodds: the declaration threshold ``theta_plus`` in log-odds (Eq. 3.9).
        n_active: the holders that can declare (the UAVs, and the ground station when it
            merges maps).
        gs_cell: the ground station's flat cell (-1: none).
        fixed_targets, fixed_start: flat cells of ``target_cells`` / a list ``start`` (or None).
        enterable, occluded: ``(C,)`` bool cells a UAV may enter, occluded cells.
        target_pool: the enterable cells (where targets and random starts go).
        move_table, mask_table: ``(C, 5)`` the cell an action leads to, the available actions.
        stay_mask: ``(5,)`` int8 a lost UAV's mask.
        occ_l_pos, occ_l_neg: the occluded sensor's ratios (with ``occluded_cells``).
        loss_features: ``uav_failure_prob`` or ``flight_time`` is on.
        inv_max_cycles: float32 ``1 / max_cycles`` (the staleness factor).
        bi, ai: ``(N, 1)`` and ``(1, A)`` index arrays of the (episode, UAV) pairs.
    """

    def __init__(self, config: SearchConfig, n_envs: int) -> None:
        cfg = self.config = config
        self.n_envs = n = int(n_envs)
        self.n_uavs = a = cfg.n_uavs
        self.n_holders = cfg.n_holders
        self.rows, self.cols = cfg.grid_shape
        self.n_cells = cfg.n_cells
        sensors = np.array(cfg.sensors, dtype=np.float64)  # (A, 2)
        self.p = sensors[:, 0]
        self.q = sensors[:, 1]
        self.l_pos, self.l_neg = log_likelihood_ratios(self.p, self.q)  # (A,)
        classes, self.origin_class = np.unique(sensors, axis=0, return_inverse=True)
        self.origin_class = self.origin_class.reshape(-1).astype(np.int64)  # (A,)
        self.class_l_pos, self.class_l_neg = log_likelihood_ratios(classes[:, 0], classes[:, 1])
        self.n_classes = len(classes)
        self.theta_logodds = threshold_logodds(cfg.theta_plus) - DECLARE_TOL
        # Holders that can declare: the UAVs, and the ground station when it merges maps.
        self.n_active = a + int(cfg.ground_station_links)
        self.gs_cell = -1 if cfg.ground_station is None else self.flat(cfg.ground_station)
        self.fixed_targets = (
            None if cfg.target_cells is None else np.array([self.flat(x) for x in cfg.target_cells])
        )
        self.fixed_start = (
            None if isinstance(cfg.start, str) else np.array([self.flat(x) for x in cfg.start])
        )
        self.enterable = cfg.enterable_cells  # (C,)
        self.occluded = cfg.occluded_mask  # (C,)
        self.has_obstacles = cfg.has_obstacles
        self.target_pool = np.flatnonzero(self.enterable)  # where targets and random starts go
        obstacles = self.enterable if self.has_obstacles else None
        self.move_table = actions.move_table(cfg.grid_shape, obstacles)  # (C, 5)
        self.mask_table = actions.mask_table(cfg.grid_shape, obstacles)  # (C, 5)
        self.stay_mask = np.eye(actions.N_ACTIONS, dtype=np.int8)[actions.STAY]  # a lost UAV's
        if cfg.occluded_cells:
            self.occ_l_pos, self.occ_l_neg = log_likelihood_ratios(
                np.array(cfg.occluded_p), np.array(cfg.occluded_q)
            )
        self.loss_features = cfg.uav_failure_prob > 0.0 or cfg.flight_time is not None
        self.inv_max_cycles = np.float32(1.0 / cfg.max_cycles)  # views.staleness's factor
        self.bi = np.arange(n)[:, None]  # (N, 1)
        self.ai = np.arange(a)[None, :]  # (1, A)

    def flat(self, cell: tuple[int, int]) -> int:
        """Flat index ``row * W + col`` of a ``(row, col)`` cell."""
        return int(cell[0]) * self.cols + int(cell[1])


@dataclass(eq=False)
class InFlight:
    """The messages on the delayed links (``comm_delay = d > 0``): what each holder sent in each
    of the last ``d`` steps, a ring of ``d`` slots (communication's module docstring).

    Attributes:
        logodds, stamps: ``(d, N, H, C)`` the maps sent.
        known: ``(d, N, H, A)`` the sensor-log prefixes sent.
        links: ``(d, N, H, H)`` the links they were sent over.
        t: ``(d, N)`` int64 the step each slot was sent in (-1: nothing sent).
        next: the slot the next step sends into (the one whose messages arrive then).
    """

    logodds: np.ndarray
    stamps: np.ndarray
    known: np.ndarray
    links: np.ndarray
    t: np.ndarray
    next: int = 0

    @classmethod
    def zeros(cls, tables: SearchTables) -> InFlight:
        """An empty ring for ``tables.config.comm_delay`` steps."""
        d, n = tables.config.comm_delay, tables.n_envs
        h, c, a = tables.n_holders, tables.n_cells, tables.n_uavs
        return cls(
            logodds=np.zeros((d, n, h, c)),
            stamps=np.zeros((d, n, h, c), dtype=np.int64),
            known=np.zeros((d, n, h, a), dtype=np.int64),
            links=np.zeros((d, n, h, h), dtype=bool),
            t=np.full((d, n), -1, dtype=np.int64),
        )


@dataclass(eq=False)
class SearchState:
    """What changes in a step, for ``N`` episodes (all arrays with the batch axis first).

    Attributes:
        pos: ``(N, A)`` flat cell index ``row * W + col`` of each UAV.
        targets: ``(N, C)`` bool, the true target layout.
        logodds: ``(N, H, C)`` float64 search maps of the holders (UAVs, then ground station).
        stamps: ``(N, H, C)`` int64 time stamps (0 = never updated).
        log: every UAV's sensor log (:class:`~uavsurv_envs.search.sensor_log.SensorLog`).
        known: ``(N, H, A)`` int64, the step up to which holder h knows origin o's readings.
        cnt_pos, cnt_neg: ``(N, H, K, C)`` int32 readings of each cell known to each holder,
            per sensor class (UAVs with equal ``(p, q)`` form a class; K = 1 for a homogeneous
            team).
        team_declared: ``(N, C)`` bool, cells declared by some holder so far.
        links: ``(N, H, H)`` bool direct links this step (no diagonal).
        adjacency: ``(N, H, H)`` bool who merged with whom this step (diagonal True).
        detection: ``(N, A)`` int8 last sensor outcome (-1 before the first step, and for a
            lost UAV).
        obs_llr: ``(N, A)`` float64 log-likelihood ratio of each UAV's last reading (0 for a
            lost UAV).
        t: ``(N,)`` int64 steps taken.
        alive: ``(N, A)`` bool, the UAVs not lost (all True unless a loss feature is on).
        lost_at: ``(N, A)`` int64 step at which each UAV was lost (0 = not lost).
        battery: ``(N, A)`` float64 remaining steps of flight (``flight_time``), in
            ``[0, flight_time]``, or None.
        terminated, truncated: ``(N,)`` bool, how each episode's last step ended.
        rngs: each episode's generator.
        scheduled: per episode ``{uav index: step of loss}``; any_scheduled: any of them.
        in_flight: the messages on the delayed links (:class:`InFlight`, with ``comm_delay``),
            or None.
    """

    pos: np.ndarray
    targets: np.ndarray
    logodds: np.ndarray
    stamps: np.ndarray
    log: sensor_log.SensorLog
    known: np.ndarray
    cnt_pos: np.ndarray
    cnt_neg: np.ndarray
    team_declared: np.ndarray
    links: np.ndarray
    adjacency: np.ndarray
    detection: np.ndarray
    obs_llr: np.ndarray
    t: np.ndarray
    alive: np.ndarray
    lost_at: np.ndarray
    battery: np.ndarray | None
    terminated: np.ndarray
    truncated: np.ndarray
    rngs: list
    scheduled: list
    any_scheduled: bool = False
    in_flight: InFlight | None = None

    @classmethod
    def zeros(cls, tables: SearchTables) -> SearchState:
        """The arrays of ``tables.n_envs`` episodes before their first reset."""
        n, a, h, c = tables.n_envs, tables.n_uavs, tables.n_holders, tables.n_cells
        k, cfg = tables.n_classes, tables.config
        return cls(
            pos=np.zeros((n, a), dtype=np.int64),
            targets=np.zeros((n, c), dtype=bool),
            logodds=np.zeros((n, h, c), dtype=np.float64),
            stamps=np.zeros((n, h, c), dtype=np.int64),
            log=sensor_log.SensorLog(n, a, min(cfg.max_cycles, 1024)),
            known=np.zeros((n, h, a), dtype=np.int64),
            cnt_pos=np.zeros((n, h, k, c), dtype=np.int32),
            cnt_neg=np.zeros((n, h, k, c), dtype=np.int32),
            team_declared=np.zeros((n, c), dtype=bool),
            links=np.zeros((n, h, h), dtype=bool),
            adjacency=np.broadcast_to(np.eye(h, dtype=bool), (n, h, h)).copy(),
            detection=np.full((n, a), -1, dtype=np.int8),
            obs_llr=np.zeros((n, a)),
            t=np.zeros(n, dtype=np.int64),
            alive=np.ones((n, a), dtype=bool),
            lost_at=np.zeros((n, a), dtype=np.int64),
            battery=None if cfg.flight_time is None else np.zeros((n, a)),
            terminated=np.zeros(n, dtype=bool),
            truncated=np.zeros(n, dtype=bool),
            rngs=[None] * n,
            scheduled=[dict() for _ in range(n)],
            in_flight=InFlight.zeros(tables) if cfg.comm_delay > 0 else None,
        )

    def alive_holders(self) -> np.ndarray:
        """``(N, H)`` bool: the UAVs not lost, and the ground station (never lost)."""
        n, a = self.alive.shape
        if self.logodds.shape[1] == a:
            return self.alive
        return np.concatenate([self.alive, np.ones((n, 1), dtype=bool)], axis=1)


STATE_FIELDS = tuple(f.name for f in fields(SearchState))
"""The names of :class:`SearchState`'s fields (``SearchCore`` gives each as an attribute)."""


def losses_possible(tables: SearchTables, state: SearchState) -> bool:
    """A UAV may be lost: ``uav_failure_prob``, ``flight_time`` or scheduled failures."""
    return tables.loss_features or state.any_scheduled


def everyone_alive(tables: SearchTables, state: SearchState) -> bool:
    """No UAV of the batch is lost (cheap when no loss is possible)."""
    return not losses_possible(tables, state) or bool(state.alive.all())
