"""DCS: distributed decision making with cooperative search by expected entropy reduction
(refs [132, 92] of the thesis; the rules are documented in :mod:`baselines.policies`)."""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs.search.actions import D_COL, D_ROW, Cell
from uavsurv_envs.search.occupancy import bayes_posterior
from uavsurv_envs.validation import check_float, check_int

from ..base import register_policy
from .common import SearchPolicy

__all__ = ["DCSPolicy", "entropy_reduction_table", "expected_entropy_reduction"]


def _entropy(prob: np.ndarray) -> np.ndarray:
    """Binary Shannon entropy in nats of probabilities in [0, 1], 0 at 0 and 1."""
    other = 1.0 - prob
    return -(prob * np.log(np.maximum(prob, 1e-300)) + other * np.log(np.maximum(other, 1e-300)))


@functools.lru_cache(maxsize=64)
def _outcome_terms(k_max: int, p: float, q: float) -> tuple[np.ndarray, ...]:
    """Per ``(k, j)`` pair, ``j <= k <= k_max``: binomial coefficient, ``P(seq | target)``,
    ``P(seq | empty)`` of one sequence with ``j`` positives in ``k``, and the pair's ``k``."""
    ks, js = zip(*[(k, j) for k in range(k_max + 1) for j in range(k + 1)], strict=True)
    k_arr, j_arr = np.array(ks), np.array(js)
    comb = np.array([math.comb(k, j) for k, j in zip(ks, js, strict=True)], dtype=np.float64)
    like_t = np.power(p, j_arr) * np.power(1.0 - p, k_arr - j_arr)
    like_e = np.power(q, j_arr) * np.power(1.0 - q, k_arr - j_arr)
    return comb, like_t, like_e, k_arr


def entropy_reduction_table(prob: Any, k_max: int, p: float, q: float) -> np.ndarray:
    """Expected entropy reduction ``g_k(P)`` for ``k = 0 .. k_max`` observations (DCS).

    ``g_k(P) = H(P) - sum_j P(j positives in k) H(P | j positives in k)``, Bayes' rule (Eq. 4.1)
    applied ``k`` times: the mutual information between ``k`` observations of a cell by a sensor
    ``(p, q)`` and its occupancy, in nats.

    Args:
        prob: occupancy probabilities, shape ``(n,)`` (or any shape, flattened).
        k_max: largest number of observations, >= 0.
        p: detection probability.
        q: false-alarm probability.

    Returns:
        ``(k_max + 1, n)`` float64 array, row ``k`` is ``g_k``; row 0 is 0.
    """
    prob = np.asarray(prob, dtype=np.float64).ravel()
    comb, like_t, like_e, k_arr = _outcome_terms(int(k_max), p, q)
    post, evidence = bayes_posterior(prob[None, :], like_t[:, None], like_e[:, None])  # (pairs, n)
    terms = comb[:, None] * evidence * _entropy(post)
    starts = np.searchsorted(k_arr, np.arange(int(k_max) + 1))
    expected = np.add.reduceat(terms, starts, axis=0)  # (k_max + 1, n)
    return np.maximum(_entropy(prob)[None, :] - expected, 0.0)


def expected_entropy_reduction(prob: Any, k: Any, p: float, q: float) -> np.ndarray:
    """``g_k(P)`` elementwise for arrays ``prob`` and ``k`` (see :func:`entropy_reduction_table`).

    Returns:
        float64 array of the broadcast shape of ``prob`` and ``k``, >= 0.
    """
    prob, k = np.broadcast_arrays(np.asarray(prob, dtype=np.float64), np.asarray(k, dtype=int))
    table = entropy_reduction_table(prob.ravel(), int(k.max(initial=0)), p, q)
    return table[k.ravel(), np.arange(prob.size)].reshape(prob.shape)


@register_policy("DCS")
class DCSPolicy(SearchPolicy):
    """Distributed cooperative search, receding-horizon entropy reduction (refs [132, 92]).

    See the module docstring for the exact scoring.

    Args:
        horizon: look-ahead in steps, 1 to 5 (``5**horizon`` sequences per UAV and step).
        discount: per-step discount of the expected information, in (0, 1].
    """

    name = "DCS"
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {"merge": "bu", "comm_topology": "uav"}

    def __init__(self, horizon: int = 3, discount: float = 0.9) -> None:
        super().__init__()
        self.horizon = check_int("horizon", horizon, 1, 5)
        self.discount = check_float("discount", discount, 0.0, 1.0, low_open=True)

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
        self._intentions: dict[str, list[int]] = {agent: [] for agent in self._agents}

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

    def _on_guard(self, agent: str) -> None:
        self._intentions[agent] = []  # flying home: its look-ahead is void

    def _act(
        self,
        agents: list[str],
        observations: Mapping[str, Any],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, int]:
        """Every UAV's first move of its best look-ahead sequence, in index order."""
        actions = {}
        fresh: set[str] = set()
        self._tables.clear()
        for agent in agents:
            cell = self._cell(infos, agent)
            neighbours = tuple(infos[agent].get("neighbours") or ())
            teammates = self._teammate_visits(agent, neighbours, fresh)
            mask = infos[agent].get("action_mask") if self._obstacles else None
            action, intention = self._decide(agent, cell, teammates, mask)
            self._intentions[agent] = intention
            fresh.add(agent)
            actions[agent] = action
        return actions
