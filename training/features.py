"""Training-side observation features and reward shaping (the environments are never changed).

Both are pure functions of what the ParallelEnv gives each UAV (its observation and its index),
so a trained model sees the same inputs in training (over the batched vector env) and in
evaluation (over the ParallelEnv, :mod:`training.policy`).

Observation features of the shared policy (``obs_features`` in the run config)
    * ``"flat"``: the UAV's observation flattened, then (``agent_id``) a one-hot of its index.
    * ``"ego"`` (search only): the UAV's maps re-centred on its own cell. For an ``L x W`` grid
      the window is ``(2L - 1) x (2W - 1)``, so the whole grid is always inside; the channels
      are the occupancy map P, the linked teammates, the staleness, the ground-station cell and
      an inside-the-grid indicator (0 beyond the border, where the other channels are 0 too).
      Then the own cell ``(row / (L - 1), col / (W - 1))`` and the one-hot index. An MLP learns
      "the cell under me looks occupied: stay" or "unvisited cells lie west" far more easily in
      this frame than from a one-hot position channel and an absolute map.

    * ``"marginal"`` (observation only): ``"flat"``, then what the marginal-gain planner
      (``quadtree-greedy-marginal``) computes, worked out from the UAV's own observation only
      (:class:`MarginalFeatures`): for each of the 14 moves, whether it is available, its
      node's resolution ``s`` (Eq. 6.2), the share of the known targets whose last measured
      position lies in its FOV, its marginal score with the teammates of lower index placed
      first (the planner's sequential loop) and its score alone, and the one-hot of the move
      the planner's loop gives this UAV. Goal 3 of docs/training.md: cloning from the flat
      observation learned "stay" and not the 1 % of moves that make the planner's g.

    Size-free inputs (goal 4 of docs/training.md: one policy for several grids and team sizes)
    ``ego_window = k`` (odd) fixes the ego window to ``k x k`` cells around the UAV whatever the
    grid (cells farther than ``(k - 1) / 2`` are not seen; ``k >= 2 max(L, W) - 1`` shows the
    whole grid, as the default window does), and ``agent_id = "scalar"`` replaces the one-hot
    (whose length is A) by one input ``i / MAX_SCALAR_ID``, ``agent_id = "token"`` by the UAV's
    episode token (:func:`training.tokens.episode_tokens`: i.i.d. in [0, 1), so no input
    depends on the UAVs' order either: the batched trainer's permutation-invariant inputs).
    ``agent_id = "ranked_token"`` (an option beside it): the same tokens sorted, so that their
    order is the UAVs' index order, the order in which an expert such as DDI hands out its
    routes; the cloned policy can tie "a low token" to "the first route", where i.i.d. tokens
    give it nothing to tie to. A UAV still sees only its own token, but a ranked token carries
    its rank and, in distribution, the team's size (UAV ``i``'s is the ``i``-th smallest of A
    uniforms, mean ``(i + 1) / (A + 1)``): an order, which ``"token"`` has not. With both (or
    ``agent_id`` off), the input's length depends on neither the grid nor A (only on the env's
    channels), so a model runs on grids and teams it was not trained on. ``cell_rank: true``
    (with a token ``agent_id``) appends the UAV's rank by token among the linked teammates in
    its cell, and their number (:func:`training.tokens.cell_ranks`).

    A coarse picture of the whole grid (``global_pool = k``, ``ego`` only): the means of the
    belief P, the staleness and the teammates channels over a ``k x k`` partition of the grid
    (row bands ``[floor(i L / k), floor((i + 1) L / k))``, columns alike; a band of a grid
    smaller than ``k`` is empty and gives 0), appended after the window: where unexplored or
    stale cells lie beyond the window, whatever the grid's size (``3 k^2`` inputs).

    Why the agent index: UAVs that start in the same cell (the ground station, the root) with
    merged maps have identical observations; a shared deterministic policy would move them as
    one forever.

    The belief channel (``belief``, search): ``"probability"`` (default) is the env's P;
    ``"evidence"`` (an option) is the log-odds over θ+'s, ``l / log(θ+ / (1 - θ+))`` clipped to
    [-1, 1] (from P, Eq. 4.1's log-odds form): 1 at the declaration threshold, and the cells one
    positive reading short of it (p = 0.9, q = 0.2, θ+ = 0.99: 0.98 against 0.65 for one reading
    fewer) stand apart, where their P differ by 0.04 (0.989 against 0.953).

Reward shaping: :mod:`training.shaping`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs.search.views import (
    BELIEF,
    CHANNELS,
    GROUND_STATION_CELL,
    N_CHANNELS,
    POSITION,
    STALENESS,
    TEAMMATES,
)

from .shaping import make_training_vec_env, mean_entropy, search_potential  # noqa: F401 (old home)
from .tokens import CELL_RANKS, cell_ranks

FEATURES = ("flat", "ego", "marginal")
BELIEFS = ("probability", "evidence")
"""``belief``: the env's P, or the log-odds over θ+'s (module docstring)."""
# The ego window's channels: P, teammates, staleness, ground station, inside the grid (the
# position channel's slot, see ObsFeatures._ego).
EGO_CHANNELS = [BELIEF, TEAMMATES, STALENESS, GROUND_STATION_CELL, POSITION]
EGO_KERNELS = ("numba", "numpy")
AGENT_IDS = (True, False, "onehot", "scalar", "token", "ranked_token")
TOKEN_IDS = ("token", "ranked_token")  # the agent_id values that feed the episode tokens
MAX_SCALAR_ID = 8
"""``agent_id: scalar`` encodes UAV ``i`` as ``i / 8``, in [0, 1] for teams of up to 9."""


def check_cell_rank(cell_rank: Any, env: str, agent_id: Any) -> bool:
    """``cell_rank`` as a bool; ValueError unless the env is the search env and ``agent_id`` a
    token one (the rank is by episode token, among the cell-mates of the search maps)."""
    if cell_rank and (env != "search" or agent_id not in TOKEN_IDS):
        raise ValueError("cell_rank needs env 'search' and agent_id 'token' or 'ranked_token', "
                         f"got env {env!r}, agent_id {agent_id!r}")  # fmt: skip
    return bool(cell_rank)


def check_blind(blind: Any, env: str = "search") -> tuple[str, ...]:
    """``blind`` as a tuple of the search env's channel names (not ``"position"``: the ego frame
    and the cell rank are built on it); ValueError otherwise."""
    names = (blind,) if isinstance(blind, str) else blind
    allowed = [c for c in CHANNELS if c != "position"]
    if not isinstance(names, list | tuple) or any(n not in allowed for n in names):
        why = "not position: the ego frame and the cell rank are built on it"
        raise ValueError(f"blind must be a list of channels out of {allowed} ({why}), "
                         f"got {blind!r}")  # fmt: skip
    if names and env != "search":
        raise ValueError(f"blind is for the search env's channels, not env {env!r}")
    return tuple(dict.fromkeys(names))


def check_belief(belief: Any, env: str = "search") -> str:
    """``belief`` as given, one of :data:`BELIEFS`; ``"evidence"`` for the search env only."""
    if belief not in BELIEFS:
        raise ValueError(f"belief must be one of {list(BELIEFS)}, got {belief!r}")
    if belief == "evidence" and env != "search":
        raise ValueError(f"belief='evidence' is for the search env's map, not {env!r}")
    return str(belief)


def evidence(prob: np.ndarray, theta_logodds: float) -> np.ndarray:
    """``log(P / (1 - P)) / theta_logodds`` clipped to [-1, 1], float32 (P = 0 gives -1, P = 1
    gives 1): the ``belief="evidence"`` channel (module docstring)."""
    p = np.asarray(prob, dtype=np.float64)
    with np.errstate(divide="ignore"):
        logodds = np.log(p) - np.log1p(-p)
    return np.clip(logodds / theta_logodds, -1.0, 1.0).astype(np.float32)


def check_agent_id(agent_id: Any) -> bool | str:
    """``True`` / ``"onehot"`` (the one-hot index), ``"scalar"``, ``"token"``,
    ``"ranked_token"`` or ``False``; else ValueError."""
    if isinstance(agent_id, bool | np.bool_):
        return bool(agent_id)
    if agent_id in ("onehot", "scalar", *TOKEN_IDS):
        return str(agent_id)
    raise ValueError(f"agent_id must be one of {list(AGENT_IDS)}, got {agent_id!r}")


POOL_CHANNELS = [BELIEF, STALENESS, TEAMMATES]
"""The channels of ``global_pool``'s coarse picture, in order."""


def check_global_pool(global_pool: Any) -> int:
    """0 (off) or a partition side ``k`` in 1..16; else ValueError."""
    if isinstance(global_pool, bool) or not isinstance(global_pool, int | np.integer):
        raise ValueError(f"global_pool must be an integer in 0..16, got {global_pool!r}")
    if not 0 <= global_pool <= 16:
        raise ValueError(f"global_pool must be an integer in 0..16, got {global_pool!r}")
    return int(global_pool)


def pooled_means(maps: np.ndarray, k: int) -> np.ndarray:
    """``(M, C, k, k)`` means of ``maps`` ``(M, C, L, W)`` over the ``k x k`` partition of the
    grid (module docstring; an empty band gives 0)."""
    m, c, rows, cols = maps.shape
    r_edges = (np.arange(k + 1) * rows) // k
    c_edges = (np.arange(k + 1) * cols) // k
    out = np.zeros((m, c, k, k), dtype=np.float32)
    for i in range(k):
        r0, r1 = r_edges[i], r_edges[i + 1]
        if r1 == r0:
            continue
        band = maps[:, :, r0:r1, :]
        for j in range(k):
            c0, c1 = c_edges[j], c_edges[j + 1]
            if c1 > c0:
                out[:, :, i, j] = band[:, :, :, c0:c1].mean(axis=(2, 3))
    return out


def check_ego_window(ego_window: Any) -> int:
    """0 (the whole-grid window) or an odd window side >= 1; else ValueError."""
    if isinstance(ego_window, bool) or not isinstance(ego_window, int | np.integer):
        raise ValueError(f"ego_window must be 0 or an odd integer >= 1, got {ego_window!r}")
    if ego_window < 0 or (ego_window and ego_window % 2 == 0):
        raise ValueError(f"ego_window must be 0 or an odd integer >= 1, got {ego_window!r}")
    return int(ego_window)


def size_free(cfg: Any) -> bool:
    """Whether a run's inputs have the same length on every grid and team (module docstring):
    ``ego`` features with a fixed ``ego_window`` and a scalar (or no) agent index."""
    agent_id = check_agent_id(cfg.get("agent_id", True))
    return (
        cfg.get("env") == "search"
        and cfg.get("obs_features") == "ego"
        and check_ego_window(cfg.get("ego_window", 0)) > 0
        and agent_id in (False, "scalar", *TOKEN_IDS)
    )


class ObsFeatures:
    """Map per-UAV observations to the shared policy's input vectors.

    Args:
        env: ``"search"`` or ``"observation"``.
        obs_shape: one UAV's observation shape (``(5, L, W)`` or ``(D,)``).
        n_uavs: A.
        kind: ``"flat"``, ``"ego"`` or ``"marginal"``.
        agent_id: append the one-hot UAV index (``True`` / ``"onehot"``), ``"scalar"`` its
            index over :data:`MAX_SCALAR_ID`, or ``False`` nothing.
        config: the env's config (``"marginal"`` only).
        ego_window: ``"ego"``: 0 for the ``(2L - 1) x (2W - 1)`` window, or an odd side.
        ego_kernel: ``"numba"`` (default, compiled) or ``"numpy"`` (the reference) for the ego
            window; the same values either way.
        global_pool: ``"ego"``: 0, or the side ``k`` of the coarse picture of the whole grid
            appended after the window (module docstring).
        cell_rank: search, token ``agent_id`` only: append each UAV's rank by token among the
            linked teammates in its cell (:func:`training.tokens.cell_ranks`; the rows of a
            call are whole teams, in index order, with their tokens as ``agent_index``).
        blind: search: channels (names of ``uavsurv_envs.search.views.CHANNELS``) read as all
            ones, whatever the env gives (a policy trained without them; for the staleness:
            every cell as if never updated, as at the start of an episode).
        belief: search: ``"probability"`` (the env's P) or ``"evidence"`` (the log-odds over
            the θ+ of ``config``, clipped to [-1, 1]; module docstring). A run's features are
            built with its training env's config, so a model keeps its training θ+ here when it
            is evaluated with another.
    """

    def __init__(
        self,
        env: str,
        obs_shape: tuple[int, ...],
        n_uavs: int,
        kind: str,
        agent_id: bool | str,
        config: Any = None,
        ego_window: int = 0,
        ego_kernel: str = "numba",
        global_pool: int = 0,
        cell_rank: bool = False,
        blind: Any = (),
        belief: str = "probability",
    ) -> None:
        if kind not in FEATURES:
            raise ValueError(f"obs_features must be one of {FEATURES}, got {kind!r}")
        if kind == "ego" and env != "search":
            raise ValueError(f"obs_features='ego' is for the search env only, not {env!r}")
        if kind == "marginal" and env != "observation":
            raise ValueError(
                f"obs_features='marginal' is for the observation env only, not {env!r}"
            )
        if kind == "marginal" and config is None:
            raise ValueError("obs_features='marginal' needs the env's config (config=...)")
        agent_id = check_agent_id(agent_id)
        ego_window = check_ego_window(ego_window)
        if ego_window and kind != "ego":
            raise ValueError(f"ego_window is for obs_features='ego', not {kind!r}")
        self.global_pool = check_global_pool(global_pool)
        if self.global_pool and kind != "ego":
            raise ValueError(f"global_pool is for obs_features='ego', not {kind!r}")
        if ego_kernel not in EGO_KERNELS:
            raise ValueError(f"ego_kernel must be one of {EGO_KERNELS}, got {ego_kernel!r}")
        self.env, self.kind = env, kind
        self.ego_kernel = ego_kernel
        self.agent_id = agent_id is not False
        self.scalar_id = agent_id == "scalar"
        self.token_id = agent_id in TOKEN_IDS
        self.ranked_tokens = agent_id == "ranked_token"
        self.cell_rank = check_cell_rank(cell_rank, env, agent_id)
        self.blind = check_blind(blind, env)
        self._blind = [CHANNELS.index(c) for c in self.blind]
        self.belief = check_belief(belief, env)
        self._theta_logodds = 0.0
        if self.belief == "evidence":
            if config is None:
                raise ValueError("belief='evidence' needs the env's config (config=...)")
            theta = float(config.theta_plus)
            self._theta_logodds = float(np.log(theta / (1.0 - theta)))
        if self.token_id and kind == "marginal":
            raise ValueError(f"agent_id={agent_id!r} is for obs_features 'flat' or 'ego': the "
                             "marginal features need the UAV's index")  # fmt: skip
        if self.scalar_id and n_uavs > MAX_SCALAR_ID + 1:
            raise ValueError(
                f"agent_id='scalar' encodes at most {MAX_SCALAR_ID + 1} UAVs, got n_uavs={n_uavs}"
            )
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.n_uavs = int(n_uavs)
        self.raw_dim = int(np.prod(self.obs_shape))
        if kind == "ego":
            n_channels, rows, cols = self.obs_shape
            self._n_channels = n_channels  # 5, more with the env's extra channels
            self._ego_channels = EGO_CHANNELS + list(range(N_CHANNELS, n_channels))
            self._rows, self._cols = rows, cols
            self._wr = ego_window or 2 * rows - 1
            self._wc = ego_window or 2 * cols - 1
            self._hr, self._hc = (self._wr - 1) // 2, (self._wc - 1) // 2
            self._chans_array = np.asarray(self._ego_channels, dtype=np.int64)
            self.dim = n_channels * self._wr * self._wc + 2
            self.dim += len(POOL_CHANNELS) * self.global_pool**2
        elif kind == "marginal":
            self._marginal = MarginalFeatures(config)
            self.dim = self.raw_dim + self._marginal.dim
        else:
            self.dim = self.raw_dim
        if self.agent_id:
            self.dim += 1 if (self.scalar_id or self.token_id) else self.n_uavs
        self.dim += CELL_RANKS + 1 if self.cell_rank else 0

    def __call__(self, raw: np.ndarray, agent_index: np.ndarray) -> np.ndarray:
        """Features of ``M`` UAV observations.

        Args:
            raw: ``(M, *obs_shape)`` or ``(M, raw_dim)`` observations.
            agent_index: ``(M,)`` index of the UAV each row belongs to (``agent_id: token``:
                its episode token, :func:`training.tokens.episode_tokens`).

        Returns:
            ``(M, dim)`` float32.
        """
        raw = np.asarray(raw, dtype=np.float32).reshape(-1, self.raw_dim)
        m = raw.shape[0]
        if self._theta_logodds or self._blind:
            raw = raw.copy()  # never the caller's array
            maps = raw.reshape(m, self.obs_shape[0], -1)
            if self._theta_logodds:
                maps[:, BELIEF] = evidence(maps[:, BELIEF], self._theta_logodds)
            if self._blind:
                maps[:, self._blind] = 1.0
        parts = [self._ego(raw) if self.kind == "ego" else raw]
        if self.global_pool:
            maps = raw.reshape(m, self._n_channels, self._rows, self._cols)[:, POOL_CHANNELS]
            parts.append(pooled_means(maps, self.global_pool).reshape(m, -1))
        if self.kind == "marginal":
            parts.append(self._marginal(raw, np.asarray(agent_index, dtype=np.int64)))
        if self.token_id:
            parts.append(np.asarray(agent_index, dtype=np.float32).reshape(m, 1))
            if self.cell_rank:
                if m % self.n_uavs:
                    raise ValueError(f"cell_rank needs whole teams of n_uavs={self.n_uavs} rows, "
                                     f"got {m} rows of observations")  # fmt: skip
                maps = raw.reshape(m // self.n_uavs, self.n_uavs, self.obs_shape[0], -1)
                parts.append(cell_ranks(maps, agent_index))
        elif self.scalar_id:
            index = np.asarray(agent_index, dtype=np.float32).reshape(m, 1)
            parts.append(index / np.float32(MAX_SCALAR_ID))
        elif self.agent_id:
            onehot = np.zeros((m, self.n_uavs), dtype=np.float32)
            onehot[np.arange(m), np.asarray(agent_index, dtype=np.int64)] = 1.0
            parts.append(onehot)
        return np.concatenate(parts, axis=1) if len(parts) > 1 else parts[0]

    def _ego(self, raw: np.ndarray) -> np.ndarray:
        """The ego window (module docstring): compiled (:func:`_ego_compiled`) unless
        ``ego_kernel="numpy"``; both give the same array, element for element (a copy of the
        map's values and the same two divisions)."""
        if self.ego_kernel == "numpy":
            return self._ego_numpy(raw)
        m = raw.shape[0]
        maps = raw.reshape(m, self._n_channels, self._rows, self._cols)
        out = np.empty((m, len(self._ego_channels) * self._wr * self._wc + 2), dtype=np.float32)
        _ego_compiled(maps, self._chans_array, POSITION, self._hr, self._hc, out)
        return out

    def _ego_numpy(self, raw: np.ndarray) -> np.ndarray:
        """The reference ego window in numpy (one advanced index into a padded canvas)."""
        m = raw.shape[0]
        rows, cols = self._rows, self._cols
        maps = raw.reshape(m, self._n_channels, rows, cols)
        pos = maps[:, POSITION].reshape(m, -1).argmax(axis=1)
        r, c = np.divmod(pos, cols)
        # The window's channels of the grid placed at offset (h_r, h_c) of a zero canvas (h =
        # half the window, L - 1 for the whole-grid window); the position channel, no longer
        # needed in the UAV's own frame, becomes "inside the grid". Each UAV's window is the
        # canvas's (w_r, w_c) block at its cell: one advanced index into the sliding-window view
        # copies whole rows of the blocks (5x faster than gathering every element by index).
        hr, hc = self._hr, self._hc
        chans = self._ego_channels
        canvas = np.zeros((m, len(chans), rows + 2 * hr, cols + 2 * hc), dtype=np.float32)
        inner = canvas[:, :, hr : hr + rows, hc : hc + cols]
        inner[:] = maps[:, chans]
        inner[:, chans.index(POSITION)] = 1.0
        blocks = np.lib.stride_tricks.sliding_window_view(canvas, (self._wr, self._wc), (2, 3))
        out = np.empty((m, len(chans) * self._wr * self._wc + 2), dtype=np.float32)
        out[:, :-2] = blocks[np.arange(m), :, r, c].reshape(m, -1)
        out[:, -2] = r / max(rows - 1, 1)
        out[:, -1] = c / max(cols - 1, 1)
        return out


@njit(nogil=True, fastmath=False)
def _ego_compiled(maps, chans, position, hr, hc, out):  # pragma: no cover - compiled
    """:meth:`ObsFeatures._ego_numpy` in one pass: ``out[m]`` is, channel by channel, the
    ``(2 hr + 1) x (2 hc + 1)`` block of the grid centred on UAV ``m``'s cell (the first
    maximum of its position channel), 0 beyond the border, the position channel replaced by
    1 inside the grid; then ``row / (L - 1)`` and ``col / (W - 1)``."""
    m_count, _, rows, cols = maps.shape
    wr, wc = 2 * hr + 1, 2 * hc + 1
    n_ch = chans.shape[0]
    for m in range(m_count):
        best, r, c = maps[m, position, 0, 0], 0, 0
        for y in range(rows):  # nested loops: no integer division per cell
            for x in range(cols):
                if maps[m, position, y, x] > best:
                    best, r, c = maps[m, position, y, x], y, x
        # the window's columns inside the grid: [j0, j1); rows outside it are all zeros.
        # Plain loops (numba slices cost a view each): zero the row, then copy its inside.
        j0, j1 = max(0, hc - c), min(wc, cols - c + hc)
        o = 0
        for ch in range(n_ch):
            src = chans[ch]
            for i in range(wr):
                for j in range(wc):
                    out[m, o + j] = 0.0
                y = r + i - hr
                if 0 <= y < rows:
                    if src == position:
                        for j in range(j0, j1):
                            out[m, o + j] = 1.0
                    else:
                        for j in range(j0, j1):
                            out[m, o + j] = maps[m, src, y, c + j - hc]
                o += wc
        out[m, o] = r / max(rows - 1, 1)
        out[m, o + 1] = c / max(cols - 1, 1)


class MarginalFeatures:
    """The marginal-gain planner's per-move quantities from one UAV's observation.

    ``quadtree-greedy-marginal`` assigns the UAVs in index order, UAV ``U_i`` to the move whose
    node ``k`` maximises ``Σ_{j in F_k} α·[T_j not covered by U_1..U_{i-1}] + (1 − α)·max(0,
    s_k − ŝ_j)`` (module docstring of :mod:`baselines.policies.quadtree`). Each UAV's
    observation holds its node, the teammates' nodes (when in ``comm_range``) and the last
    measured position of every target it knows, so the UAV can run that loop itself: the
    teammates of lower index are assigned first (those out of range are skipped), then its
    own 14 candidates are scored. Differences from the planner, by construction: only known
    targets count (the planner draws random positions for the others), positions are the
    observation's float32 ones, and teammates out of range are unknown. Scores are divided by
    ``B`` (each target adds at most ``α + (1 − α) = 1``), so every feature is in [0, 1].

    Output per row, ``(M, 14 * 5 + 14)``: for each move (in action order) ``[available, s,
    known targets in its FOV / B, marginal score / B, score without teammates / B]``, then the
    one-hot of the loop's move for this UAV (first maximum over the available moves, as the
    planner breaks ties).
    """

    N_PER_MOVE = 5

    def __init__(self, config: Any) -> None:
        from uavsurv_envs.multiscale.core import OWN_FEATURES, TARGET_FEATURES, TEAMMATE_FEATURES
        from uavsurv_envs.multiscale.quadtree import N_MOVES, QuadTree

        self.depth = int(config.depth)
        self.n_uavs = int(config.n_uavs)
        self.n_targets = int(config.n_targets)
        self.alpha = float(config.alpha)
        self.tree = QuadTree(self.depth, (1.0, 1.0))  # positions arrive divided by the region
        self.n_moves = N_MOVES
        self._mask = slice(OWN_FEATURES, OWN_FEATURES + N_MOVES)
        t0 = OWN_FEATURES + N_MOVES
        self._targets = slice(t0, t0 + TARGET_FEATURES * self.n_targets)
        self._mates = t0 + TARGET_FEATURES * self.n_targets
        self._mate_features = TEAMMATE_FEATURES
        self.dim = N_MOVES * self.N_PER_MOVE + N_MOVES

    def _node(self, depth_feature: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Flat node of ``(d - 1)/(ε - 1)`` and the FOV centre ``(x, y)`` (normalised)."""
        d = np.rint(depth_feature * max(self.depth - 1, 0)).astype(np.int64) + 1
        d = np.clip(d, 1, self.depth)
        side = 2 ** (d - 1)
        col = np.clip((x * side).astype(np.int64), 0, side - 1)
        row = np.clip((y * side).astype(np.int64), 0, side - 1)
        return self.tree.offsets[d] + row * side + col

    def _scores(
        self,
        cand: np.ndarray,
        tnode: np.ndarray,
        known: np.ndarray,
        covered: np.ndarray,
        best: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Marginal scores ``(M, 14)`` (-inf where unavailable), the members ``(M, 14, B)`` and
        the candidates' resolutions ``(M, 14)``."""
        tree = self.tree
        ok = cand >= 0
        safe = np.where(ok, cand, 0)
        col = tree.node_depth[safe] - 1  # (M, 14)
        m, b = tnode.shape[0], tnode.shape[1]
        at_depth = tnode[np.arange(m)[:, None, None], np.arange(b)[None, None, :], col[:, :, None]]
        member = (at_depth == safe[:, :, None]) & known[:, None, :]  # (M, 14, B)
        s = tree.node_resolution[safe]
        per_target = self.alpha * ~covered[:, None, :] + (1.0 - self.alpha) * np.maximum(
            s[:, :, None] - best[:, None, :], 0.0
        )
        score = np.where(ok, (member * per_target).sum(axis=2), -np.inf)
        return score, member, s

    def __call__(self, raw: np.ndarray, agent_index: np.ndarray) -> np.ndarray:
        """Features of ``(M, raw_dim)`` observations of UAVs ``agent_index`` ``(M,)``."""
        tree, m, b = self.tree, raw.shape[0], self.n_targets
        rows = np.arange(m)
        targets = raw[:, self._targets].reshape(m, b, 4).astype(np.float64)
        known = targets[:, :, 0] > 0.5
        tnode = tree.nodes_of_points(targets[:, :, 1], targets[:, :, 2])  # (M, B, ε)
        covered = np.zeros((m, b), dtype=bool)
        best = np.zeros((m, b))
        # Teammates of lower index first, in index order (slot k holds UAV k when k < i).
        for k in range(self.n_uavs - 1):
            f = self._mates + k * self._mate_features
            mate = raw[:, f : f + 4].astype(np.float64)
            active = (agent_index > k) & (mate[:, 0] > 0.5)
            if not active.any():
                continue
            node = self._node(mate[:, 1], mate[:, 2], mate[:, 3])
            score, member, s = self._scores(tree.neighbours[node], tnode, known, covered, best)
            move = score.argmax(axis=1)
            chosen = member[rows, move] & active[:, None]
            covered |= chosen
            best = np.maximum(best, np.where(chosen, s[rows, move][:, None], 0.0))
        own = raw[:, :4].astype(np.float64)
        cand = tree.neighbours[self._node(own[:, 0], own[:, 1], own[:, 2])]
        score, member, s = self._scores(cand, tnode, known, covered, best)
        ok = cand >= 0
        move = score.argmax(axis=1)
        n_in = member.sum(axis=2)
        alone = n_in * (self.alpha + (1.0 - self.alpha) * s)  # the score with nobody before
        per_move = np.stack(
            [
                ok,
                np.where(ok, s, 0.0),
                n_in / b,
                np.where(ok, score, 0.0) / b,
                np.where(ok, alone, 0.0) / b,
            ],
            axis=2,
        )
        onehot = np.zeros((m, self.n_moves))
        onehot[rows, move] = 1.0
        return np.concatenate([per_move.reshape(m, -1), onehot], axis=1).astype(np.float32)


def coordinator_batch_obs(venv: Any, env: str) -> np.ndarray:
    """Coordinator observations of every episode of a vector env, ``(N, *obs_shape)``
    (:func:`uavsurv_envs.coordinator.search_coordinator_batch` /
    :func:`~uavsurv_envs.coordinator.observation_coordinator_batch`)."""
    from uavsurv_envs import coordinator

    if env == "search":
        return coordinator.search_coordinator_batch(venv.state(), venv.config.state_targets)
    return coordinator.observation_coordinator_batch(
        venv.state(), venv.action_masks(), venv.n_uavs, venv.config.n_targets
    )


def critic_inputs(venv: Any, env: str) -> np.ndarray:
    """``(N * A, S)`` the global picture of every episode, repeated for each of its UAV rows."""
    picture = coordinator_batch_obs(venv, env).reshape(venv.n_envs, -1)
    return np.repeat(picture, venv.n_uavs, axis=0)
