"""DCS: distributed decision making with cooperative search by expected entropy reduction
(refs [132, 92] of the thesis; the rules are documented in :mod:`baselines.policies`).

The policy and its three paths (the numpy reference, the compiled decision per UAV, one
compiled call per step); the information measure is in :mod:`.entropy_tables`, the compiled
kernels in :mod:`.dcs_kernels` (both re-exported here)."""

from __future__ import annotations

import functools
import itertools
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs._core.pcg64 import NEXT_UINT32 as _PCG64_NEXT_UINT32
from uavsurv_envs._core.pcg64 import state_address
from uavsurv_envs.search.actions import D_COL, D_ROW, Cell
from uavsurv_envs.validation import check_float, check_int

from ..interface import Actions, Infos, Observations, register_policy
from .common import SearchPolicy
from .dcs_kernels import _dcs_best, _dcs_step
from .entropy_tables import (
    _EMPTY,
    EntropyTableCache,
    entropy_reduction_table,
    expected_entropy_reduction,
)

__all__ = [
    "DCSPolicy",
    "EntropyTableCache",
    "entropy_reduction_table",
    "expected_entropy_reduction",
]


_FUSED_MAX_ENTRIES = 1 << 23
"""Largest grid-wide sequence table (cells x sequences x columns, int32) the one-call step of
:meth:`DCSPolicy._fused_act` builds; beyond it, a call per UAV."""


_ENTROPY_TABLES = EntropyTableCache()
"""The fast DCS path's memo, shared by the policies of a process (its columns are a function
of the log-odds, ``k_max`` and the sensor only)."""


@functools.lru_cache(maxsize=32)
def _shared_sequences(key: tuple[Any, ...]) -> dict[Cell, tuple[np.ndarray, ...]]:
    """The fast DCS path's cache of :meth:`DCSPolicy._paths_from` per grid set-up ``key``
    (shape, horizon, discount, enterable and in-range cells), shared by the policies of a
    process: a policy is made afresh for every episode."""
    return {}


@register_policy("DCS")
class DCSPolicy(SearchPolicy):
    """Distributed cooperative search, receding-horizon entropy reduction (refs [132, 92]).

    See the module docstring for the exact scoring.

    Args:
        horizon: look-ahead in steps, 1 to 5 (``5**horizon`` sequences per UAV and step).
        discount: per-step discount of the expected information, in (0, 1].
        reference: decide with the plain numpy implementation
            (:meth:`_reference_decide`) instead of the compiled one (:func:`_dcs_best` with the
            memoised :class:`EntropyTableCache`). Both take the same decisions bit for bit, with
            the same draws from the policy's generator; the compiled one is about 10x faster.
    """

    name = "DCS"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "bu", "comm_topology": "uav"}

    def __init__(self, horizon: int = 3, discount: float = 0.9, reference: bool = False) -> None:
        super().__init__()
        self.horizon = check_int("horizon", horizon, 1, 5)
        self.discount = check_float("discount", discount, 0.0, 1.0, low_open=True)
        if not isinstance(reference, bool | np.bool_):
            raise ValueError(f"reference must be True or False, got {reference!r}")
        self.reference = bool(reference)

    def _reset(self) -> None:
        h = self.horizon
        sequences = np.array(list(itertools.product(range(5), repeat=h)), dtype=np.int64)
        deltas = np.stack([D_ROW, D_COL], axis=1)  # (5, 2)
        self._first_action = sequences[:, 0]  # (N,)
        self._offsets = np.cumsum(deltas[sequences], axis=1)  # (N, h, 2)
        same = np.all(self._offsets[:, :, None, :] == self._offsets[:, None, :, :], axis=-1)
        self._visits = same.sum(axis=2)  # (N, h) times the path is in its step-j cell
        first = ~np.any(np.tril(same, k=-1), axis=2)  # (N, h) step j is a first visit
        self._first_weights = first * self.discount ** np.arange(h)  # (N, h)
        n_rows, n_cols = self._shape
        self._all_flat = np.arange(n_rows * n_cols)
        self._rows, self._cols = np.divmod(self._all_flat, n_cols)
        self._tables: dict[tuple[Any, ...], np.ndarray] = {}
        self._tail = self.discount**h
        self._best = np.empty(len(sequences), dtype=np.int64)
        self._no_mask = np.zeros(0, dtype=bool)
        self._index_buffer = np.empty(n_rows * n_cols, dtype=np.int64)
        self._no_cells = np.zeros(0, dtype=np.int64)
        # Rows of g_k a decision reads: k <= h visits by the UAV + h by each teammate (the
        # memo keeps them all, so its columns serve every step; rows do not depend on k_max).
        self._k_max = h * len(self._agents)
        self._memo_keys = {  # the memo's key of each UAV: (k_max, p, q)
            agent: (self._k_max, *self._sensors[self._index[agent]]) for agent in self._agents
        }
        # Missions (off by default): blocked cells, occluded cells' sensor, battery range.
        self._obstacles = not self._paths.obstacle_free
        self._enterable = self._paths.enterable.reshape(-1)
        self._occluded: np.ndarray | None = None
        if getattr(self._config, "occluded_cells", ()):
            self._occluded = np.asarray(self._config.occluded_mask, dtype=bool).reshape(-1)
            self._occ_sensor = (float(self._config.occluded_p), float(self._config.occluded_q))
        self._range: np.ndarray | None = None
        if self._guard.active:
            self._range = self._mission_cells(self._guard.ground_station).reshape(-1)
        self._sequences: dict[Cell, tuple[np.ndarray, ...]] = {}
        if not self.reference:  # the sequences of earlier episodes on the same grid
            key = (
                self._shape,
                h,
                self.discount,
                self._enterable.tobytes() if self._obstacles else None,
                None if self._range is None else self._range.tobytes(),
            )
            self._sequences = _shared_sequences(key)
            self._packed = _shared_sequences((*key, "packed"))
            self._pow_step = self.discount ** np.arange(h)  # the reference's weights
            self._pow_dist = self.discount ** np.arange(n_rows + n_cols).astype(np.float64)
            self._monotone = bool(np.all(np.diff(self._pow_dist) <= 0.0))
        self._intentions: dict[str, list[int]] = {agent: [] for agent in self._agents}
        self._intents = np.zeros((len(self._agents), h), dtype=np.int64)  # the fast path's
        self._intent_len = np.zeros(len(self._agents), dtype=np.int64)
        # One compiled call per step (_fused_act) on an open grid with one sensor, when the
        # grid-wide table of sequences is small enough; else a call per UAV (_fast_act).
        self._grid_table: tuple[np.ndarray, ...] | None = None
        self._fused_buffers: tuple[np.ndarray, ...] | None = None  # _fused_act's arrays
        self._fused = (
            not self.reference
            and not self._obstacles
            and self._range is None
            and self._occluded is None
            and len(set(self._memo_keys.values())) == 1
            and n_rows * n_cols * len(sequences) * (3 * h + 2) <= _FUSED_MAX_ENTRIES
        )

    def _paths_from(self, cell: Cell) -> tuple[np.ndarray, ...]:
        """On-grid sequences from ``cell``: flat cells (N', h), visits, weights, first action,
        and the distinct end cells with each path's index into them and their discount rows."""
        if cell not in self._sequences:
            pos = self._offsets + np.array(cell)  # (N, h, 2)
            valid = np.all((pos >= 0) & (pos < np.array(self._shape)), axis=(1, 2))
            if self._obstacles:  # every cell of the sequence must be enterable
                inside = pos[valid]
                ok = self._enterable[inside[..., 0] * self._shape[1] + inside[..., 1]].all(axis=1)
                valid[np.flatnonzero(valid)[~ok]] = False
            flat = pos[valid, :, 0] * self._shape[1] + pos[valid, :, 1]  # (N', h)
            ends, end_index = np.unique(flat[:, -1], return_inverse=True)
            if self._obstacles:  # walking distances; unreachable cells attract nothing
                end_cells = np.stack([self._rows[ends], self._cols[ends]], axis=1)
                far = self._paths.matrix(end_cells, np.stack([self._rows, self._cols], axis=1))
                finite = np.isfinite(far)
                decay = np.where(finite, self.discount ** np.where(finite, far, 0.0), 0.0)
            else:
                dist = np.abs(self._rows[ends, None] - self._rows[None, :]) + np.abs(
                    self._cols[ends, None] - self._cols[None, :]
                )
                decay = self.discount ** dist.astype(np.float64)  # (E, L*W)
            if self._range is not None:  # cells beyond a full battery's round trip
                decay = np.where(self._range[None, :], decay, 0.0)
            self._sequences[cell] = (
                flat,
                self._visits[valid],
                self._first_weights[valid],
                self._first_action[valid],
                end_index,
                decay,
            )
        return self._sequences[cell]

    def _teammate_visits(
        self, agent: str, neighbours: Sequence[str], fresh: set[str]
    ) -> np.ndarray:
        """(L*W,) number of visits that neighbours intend per cell."""
        counts = np.zeros(self._shape[0] * self._shape[1], dtype=np.int64)
        for other in neighbours:
            if other == agent or other not in self._intentions:
                continue
            cells = self._intentions[other]
            if other not in fresh:
                cells = cells[1:]  # last step's intention; its first cell has been entered
            if cells:
                np.add.at(counts, cells, 1)
        return counts

    def _table(self, belief: np.ndarray, k_max: int, p: float, q: float) -> np.ndarray:
        """``g_k`` of every cell for a UAV with sensor ``(p, q)``: in occluded cells with the
        occluded sensor ``(occluded_p, occluded_q)``, whose readings tell less."""
        table = entropy_reduction_table(belief, k_max, p, q)
        if self._occluded is not None and self._occluded.any():
            occ_p, occ_q = self._occ_sensor
            table[:, self._occluded] = entropy_reduction_table(
                belief[self._occluded], k_max, occ_p, occ_q
            )
        return table

    def _decide(
        self, agent: str, cell: Cell, teammates: np.ndarray, mask: Any = None
    ) -> tuple[int, list[int]]:
        """The UAV's first move and intention (module docstring of :mod:`baselines.policies`);
        ``teammates``: the number of visits per cell its neighbours intend."""
        if self.reference:
            return self._reference_decide(agent, cell, teammates, mask)
        intended = np.repeat(np.arange(teammates.size), teammates)
        intents = np.zeros((1, max(1, intended.size)), dtype=np.int64)
        intents[0, : intended.size] = intended
        counted = np.array([[0, intended.size]], dtype=np.int64)
        action, choice = self._fast_decide(agent, cell, intents, counted, mask)
        return action, self._packed[cell][0][choice, : self.horizon].tolist()

    def _packed_from(self, cell: Cell) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`_paths_from` packed for :func:`_dcs_best`: ``(paths, ends, decay)`` (decay
        empty on an open grid, where the kernel computes it)."""
        flat, visits, weights, first_action, end_index, decay = self._paths_from(cell)
        paths = np.concatenate(
            [flat, visits, weights != 0.0, first_action[:, None], end_index[:, None]], axis=1
        ).astype(np.int32)  # small: the kernel reads it with cold caches after env steps
        ends = np.unique(flat[:, -1])
        if not self._obstacles and self._range is None:
            decay = np.zeros((0, 0))
        packed = self._packed[cell] = (paths, ends, decay)
        return packed

    def _fast_decide(
        self, agent: str, cell: Cell, intents: np.ndarray, counted: np.ndarray, mask: Any
    ) -> tuple[int, int]:
        """:meth:`_reference_decide`, compiled (:func:`_dcs_best`): the same decision bit for
        bit, the same draw from the generator (none when one sequence is best:
        ``integers(1)`` draws nothing). ``intents`` and ``counted``: the teammates' intentions
        (see :func:`_dcs_best`). Returns the action and the index of the sequence in the
        cell's packed sequences."""
        key = self._memo_keys[agent]
        paths, ends, decay = self._packed.get(cell) or self._packed_from(cell)
        logodds = self._env.logodds(agent).ravel()
        allowed = self._no_mask
        if self._obstacles and mask is not None:
            allowed = np.asarray(mask, dtype=bool)
        best = self._best
        args = (paths, ends, decay, self._pow_step, self._pow_dist, self._shape[1])
        args += (self._monotone, self._tail)
        count = -1
        known = _ENTROPY_TABLES.known_for(key)
        if self._occluded is None and known is not None:  # the kernel looks the memo up
            values, columns = known
            if values.size:
                index = self._index_buffer
                count = _dcs_best(
                    columns, values, logodds, index, intents, counted, *args, allowed, best
                )
        if count < 0:  # new values in the map, or occluded cells: the memo learns them first
            columns, index = _ENTROPY_TABLES.lookup(logodds, *key)
            if self._occluded is not None and self._occluded.any():
                occ_columns, occ_index = _ENTROPY_TABLES.lookup(
                    logodds[self._occluded], key[0], *self._occ_sensor
                )
                index[self._occluded] = occ_index + columns.shape[1]
                columns = np.concatenate([columns, occ_columns], axis=1)
            count = _dcs_best(
                columns, _EMPTY, logodds, index, intents, counted, *args, allowed, best
            )
        choice = int(best[self._rng.integers(count) if count > 1 else 0])
        return int(paths[choice, 3 * self.horizon]), choice

    def _reference_decide(
        self, agent: str, cell: Cell, teammates: np.ndarray, mask: Any = None
    ) -> tuple[int, list[int]]:
        """The plain numpy decision (the reference of the compiled :func:`_dcs_best`).

        Scores every on-grid sequence by its expected entropy reduction (module docstring of
        :mod:`baselines.policies`, DCS) and draws one of the best uniformly."""
        p, q = self._sensors[self._index[agent]]
        flat, visits, weights, first_action, end_index, decay = self._paths_from(cell)
        belief = self._env.belief(agent).ravel()
        k_max = self.horizon + int(teammates.max())
        key = (belief.tobytes(), k_max, p, q)  # teammates with the same map share the table
        table = self._tables.get(key)
        if table is None:
            table = self._tables[key] = self._table(belief, k_max, p, q)
        # Look-ahead: marginal information of each visited cell given the teammates' visits.
        m = teammates[flat]
        gain = table[visits + m, flat] - table[m, flat]  # (N', h)
        score = np.sum(gain * weights, axis=1)  # (N',)
        # Beyond the horizon: the best discounted cell off the path, from the path's end.
        cells = self._all_flat
        value = table[teammates + 1, cells] - table[teammates, cells]  # (L*W,)
        attraction = decay * value[None, :]  # (E, L*W)
        k = min(self.horizon + 1, attraction.shape[1])
        top = np.argpartition(-attraction, k - 1, axis=1)[:, :k]  # (E, k)
        top_values = np.take_along_axis(attraction, top, axis=1)[end_index]  # (N', k)
        on_path = np.any(top[end_index][:, :, None] == flat[:, None, :], axis=2)
        beyond = np.max(np.where(on_path, -np.inf, top_values), axis=1)
        score += self.discount**self.horizon * np.where(np.isfinite(beyond), beyond, 0.0)
        if self._obstacles and mask is not None:  # the env's action mask (first move)
            score = np.where(np.asarray(mask, dtype=bool)[first_action], score, -np.inf)
        best = np.flatnonzero(score >= score.max() - 1e-12)
        choice = int(best[self._rng.integers(best.size)])
        return int(first_action[choice]), [int(c) for c in flat[choice]]

    def _on_lost(
        self, lost: list[str], live: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> None:
        for agent in lost:  # a lost UAV intends nothing any more
            self._intentions[agent] = []
            self._intent_len[self._index[agent]] = 0

    def _on_guard(self, agent: str) -> None:
        self._intentions[agent] = []  # flying home: its look-ahead is void
        self._intent_len[self._index[agent]] = 0

    def _act(self, agents: list[str], observations: Observations, infos: Infos) -> Actions:
        """Every UAV's first move of its best look-ahead sequence, in index order."""
        if self._fused:
            return self._fused_act(agents, infos)
        if not self.reference:
            return self._fast_act(agents, infos)
        actions = {}
        fresh: set[str] = set()
        self._tables.clear()
        for agent in agents:
            cell = self._cell(infos, agent)
            neighbours = self._neighbours(infos[agent])
            teammates = self._teammate_visits(agent, neighbours, fresh)
            mask = infos[agent].get("action_mask") if self._obstacles else None
            action, intention = self._decide(agent, cell, teammates, mask)
            self._intentions[agent] = intention
            fresh.add(agent)
            actions[agent] = action
        return actions

    def _fast_act(
        self, agents: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """:meth:`_act` with the compiled decision (:meth:`_fast_decide`): the same loop, with
        the intentions in an (A, h) array: ``counted[j]`` is the part of UAV ``j``'s intention
        that the deciding UAV counts (all of it if ``j`` decided in this step, without its
        first cell, which ``j`` has entered, if not; none if ``j`` is no neighbour)."""
        actions = {}
        fresh: set[str] = set()
        intents, lengths, h = self._intents, self._intent_len, self.horizon
        index, packed = self._index, self._packed
        for agent in agents:
            info = infos[agent]
            row, col = info["cell"]
            counted = np.zeros((len(self._agents), 2), dtype=np.int64)
            for other in self._neighbours(info):
                if other != agent and other in index:
                    j = index[other]
                    counted[j, 0] = 0 if other in fresh else 1
                    counted[j, 1] = lengths[j]
            mask = info.get("action_mask") if self._obstacles else None
            cell = (int(row), int(col))
            action, choice = self._fast_decide(agent, cell, intents, counted, mask)
            i = index[agent]
            intents[i] = packed[cell][0][choice, :h]
            lengths[i] = h
            fresh.add(agent)
            actions[agent] = action
        return actions

    def _sequence_table(self) -> tuple[np.ndarray, ...]:
        """Every cell's packed sequences and ends in one array each, with each cell's start
        (:func:`_dcs_step`); shared by the policies of a grid set-up, built on first use."""
        if self._grid_table is None:
            shared = self._packed.get("grid")
            if shared is None:
                n_rows, n_cols = self._shape
                packed = [
                    self._packed.get((r, c)) or self._packed_from((r, c))
                    for r in range(n_rows)
                    for c in range(n_cols)
                ]
                sizes = np.array([len(paths) for paths, _, _ in packed])
                n_ends = np.array([len(ends) for _, ends, _ in packed])
                shared = self._packed["grid"] = (
                    np.ascontiguousarray(np.concatenate([paths for paths, _, _ in packed])),
                    np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64),
                    np.concatenate([ends for _, ends, _ in packed]).astype(np.int64),
                    np.concatenate([[0], np.cumsum(n_ends)]).astype(np.int64),
                )
            self._grid_table = shared
        return self._grid_table

    def _fused_act(
        self, agents: list[str], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """:meth:`_fast_act` in one compiled call per step (:func:`_dcs_step`), returning to
        Python only where a decision needs it: the memo learns a map's new values, or the
        policy's generator breaks a tie (the same draws, in the same order). The same
        decisions as :meth:`_fast_act` and the reference (tests)."""
        n = len(agents)
        index, n_cols = self._index, self._shape[1]
        buffers = self._fused_buffers
        if buffers is None:
            a, c = len(self._agents), self._shape[0] * n_cols
            buffers = self._fused_buffers = (
                np.empty(a, dtype=np.int64), np.empty(a, dtype=np.int64), np.empty((a, c)),
                np.zeros((a, a), dtype=bool), np.zeros(a, dtype=bool),
                np.empty(a, dtype=np.int64), np.zeros(1, dtype=np.int64),
            )  # fmt: skip
        rows, cells, logodds, neighbours, fresh, actions, status = buffers
        neighbours[:] = False
        fresh[:] = False
        if n < len(self._agents):  # UAVs lost or flying home: the first n rows
            rows, cells, logodds = rows[:n], cells[:n], logodds[:n]
            neighbours, actions = neighbours[:n], actions[:n]
        for k, agent in enumerate(agents):
            info = infos[agent]
            row, col = info["cell"]
            rows[k] = index[agent]
            cells[k] = int(row) * n_cols + int(col)
            logodds[k] = self._env.logodds(agent).ravel()
            for other in self._neighbours(info):
                if other != agent and other in index:
                    neighbours[k, index[other]] = True
        paths, path_start, ends, end_start = self._sequence_table()
        key = self._memo_keys[agents[0]] if agents else None
        best, tail = self._best, self._tail
        state = state_address(self._rng)  # this step's: never kept
        k, choice, learnt = 0, -1, -1
        while k < n:
            known = _ENTROPY_TABLES.known_for(key)
            if known is None or not known[0].size:
                _ENTROPY_TABLES.lookup(logodds[k], *key)  # an empty memo learns this map
                learnt = k
                continue
            values, columns = known
            k = _dcs_step(
                columns, values, logodds, self._index_buffer, rows, cells, neighbours,
                self._intents, self._intent_len, fresh, paths, path_start, ends, end_start,
                self._pow_step, self._pow_dist, n_cols, self._monotone, tail, best, k, choice,
                actions, status, _PCG64_NEXT_UINT32, state,
            )  # fmt: skip
            count = int(status[0])
            choice = -1
            if k == n:
                break
            if count < 0:  # new values in this map: the memo learns them, then it decides
                if learnt == k:  # finite log-odds are always found once learnt
                    raise RuntimeError(f"DCS memo cannot hold the map of {agents[k]!r}")
                _ENTROPY_TABLES.lookup(logodds[k], *key)
                learnt = k
            else:  # a tie (as _fast_decide: integers(count) draws; best[0] if count is 0)
                choice = int(best[self._rng.integers(count) if count > 1 else 0])
        return dict(zip(agents, actions.tolist(), strict=True))
