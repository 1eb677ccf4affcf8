"""DCS: distributed decision making with cooperative search by expected entropy reduction
(refs [132, 92] of the thesis; the rules are documented in :mod:`baselines.policies`)."""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs._core.pcg64 import NEXT_UINT32 as _PCG64_NEXT_UINT32
from uavsurv_envs._core.pcg64 import integers as _integers
from uavsurv_envs._core.pcg64 import state_address
from uavsurv_envs.search.actions import D_COL, D_ROW, Cell
from uavsurv_envs.search.occupancy import bayes_posterior, prob_from_logodds
from uavsurv_envs.validation import check_float, check_int

from ..interface import register_policy
from .common import SearchPolicy

__all__ = [
    "DCSPolicy",
    "EntropyTableCache",
    "entropy_reduction_table",
    "expected_entropy_reduction",
]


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


_EMPTY = np.zeros(0)


class EntropyTableCache:
    """:func:`entropy_reduction_table` memoised by log-odds value (the fast DCS path).

    ``g_k(P)`` is a function of each cell's own ``P`` (and ``k``, ``p``, ``q``), and a map holds
    few distinct values (sums of a few sensors' log-likelihood ratios), so each value's column
    is computed once and looked up afterwards. The memo is keyed by the log-odds ``l`` of the
    env's maps (``env.logodds``, no conversion per step); a column is that of
    ``P = prob_from_logodds(l)``, the probability ``env.belief`` returns. The columns equal
    those that :func:`entropy_reduction_table` computes for a whole map, bit for bit: its
    arithmetic (and :func:`~uavsurv_envs.search.occupancy.prob_from_logodds`') is elementwise
    per cell and the reduction runs over the outcomes of one ``k`` at a time, so a column
    depends neither on the other cells in the call nor on ``k_max`` beyond its own rows
    (``tests/baselines/test_fast_planners.py`` checks both).
    """

    max_values = 1 << 16
    """Columns kept per ``(k_max, p, q)`` before the memo starts afresh (a bound on memory)."""

    def __init__(self) -> None:
        self._known: dict[tuple[int, float, float], tuple[np.ndarray, np.ndarray]] = {}

    def lookup(
        self, logodds: np.ndarray, k_max: int, p: float, q: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(columns, index)`` with ``columns[:, index] ==
        entropy_reduction_table(prob_from_logodds(logodds), k_max, p, q)`` bit for bit
        (``columns`` is ``(k_max + 1, K)``, ``index`` int64 of ``logodds``' size)."""
        key = (int(k_max), float(p), float(q))
        values, columns = self.known(k_max, p, q)
        index = np.searchsorted(values, logodds)
        hit = values[np.minimum(index, values.size - 1)] == logodds if values.size else index < 0
        if not hit.all():
            if values.size > self.max_values:
                self._known.clear()
                return self.lookup(logodds, k_max, p, q)
            new = np.unique(logodds[~hit])
            table = entropy_reduction_table(prob_from_logodds(new), k_max, p, q)
            values = np.concatenate([values, new])
            order = np.argsort(values, kind="stable")
            columns = np.concatenate([columns, table], axis=1)[:, order]
            values, columns = values[order], np.ascontiguousarray(columns)
            self._known[key] = (values, columns)
            index = np.searchsorted(values, logodds)
        return columns, index

    def known(self, k_max: int, p: float, q: float) -> tuple[np.ndarray, np.ndarray]:
        """``(values, columns)`` memoised for ``(k_max, p, q)``: the sorted log-odds and their
        ``(k_max + 1, K)`` columns (K = 0 if none yet)."""
        empty = (_EMPTY, np.zeros((int(k_max) + 1, 0)))
        return self._known.get((int(k_max), float(p), float(q)), empty)

    def known_for(self, key: tuple[int, float, float]) -> tuple[np.ndarray, np.ndarray] | None:
        """:meth:`known` for the key ``(k_max, p, q)`` (ints and floats), None if none yet."""
        return self._known.get(key)

    def clear(self) -> None:
        """Forget every memoised column."""
        self._known.clear()


@njit
def _insert(top_value: np.ndarray, top_cell: np.ndarray, a: float, c: int) -> None:
    """Put ``a`` (of cell ``c``) into the decreasing ``top_value`` if it beats the last."""
    k = top_value.size
    if a <= top_value[k - 1]:
        return
    j = k - 1
    while j > 0 and a > top_value[j - 1]:
        top_value[j] = top_value[j - 1]
        top_cell[j] = top_cell[j - 1]
        j -= 1
    top_value[j] = a
    top_cell[j] = c


@njit(inline="always")
def _immediate(
    paths: np.ndarray, i: int, teammates: np.ndarray, columns: np.ndarray, index: np.ndarray,
    pow_step: np.ndarray,
) -> float:  # fmt: skip
    """Sequence ``i``'s discounted marginal information within the horizon (the reference's
    ``sum(gain * weights)``, in its order)."""
    h = pow_step.size
    total = 0.0
    for j in range(h):
        f = paths[i, j]
        m = teammates[f]
        gain = columns[paths[i, h + j] + m, index[f]] - columns[m, index[f]]
        term = gain * (pow_step[j] if paths[i, 2 * h + j] else 0.0)
        total = term if j == 0 else total + term
    return total


@njit(inline="always")
def _on_path(paths: np.ndarray, i: int, h: int, c: int) -> bool:
    """Whether flat cell ``c`` is one of sequence ``i``'s ``h`` cells."""
    for j in range(h):
        if paths[i, j] == c:
            return True
    return False


@njit(inline="always")
def _beyond(
    paths: np.ndarray, i: int, h: int, top_value: np.ndarray, top_cell: np.ndarray, e: int
) -> float:
    """The first of end ``e``'s best attractions (decreasing) off sequence ``i``'s path, 0 if
    every one is on it (the reference's ``-inf`` replaced by 0)."""
    for t in range(top_value.shape[1]):
        if not _on_path(paths, i, h, top_cell[e, t]):
            return top_value[e, t]
    return 0.0


@njit(inline="always")
def _best_of(score: np.ndarray, high: float, best: np.ndarray) -> int:
    """The sequences within 1e-12 of the best score into ``best``; their number."""
    limit = high - 1e-12
    count = 0
    for i in range(score.size):
        if score[i] >= limit:
            best[count] = i
            count += 1
    return count


_MAX_CANDIDATES = 24
"""Above this many candidate cells, :func:`_dcs_best_open` scans the grid per end instead."""


@njit
def _open_end_top(
    end: int, tv: np.ndarray, tc: np.ndarray, value: np.ndarray, row_max: np.ndarray,
    top: float, pow_dist: np.ndarray, n_cols: int, seen: np.ndarray, stamp: int,
) -> None:  # fmt: skip
    """The ``tv.size`` largest attractions ``pow_dist[d] * value[c]`` from flat cell ``end``
    on an open grid (``pow_dist`` non-increasing), in decreasing order, into ``tv``/``tc``,
    which may hold a warm start (cells marked ``seen == stamp``, not considered again): rows by
    distance from the end's row, in a row the columns by distance, pruned by the bounds
    ``pow_dist[dr] * top`` and ``pow_dist[dr + dc] * row_max[row]`` (exact: a bound not above
    the k-th best excludes every farther cell)."""
    k = tv.size
    n_rows = value.size // n_cols
    end_row, end_col = end // n_cols, end % n_cols
    for dr in range(n_rows):
        if pow_dist[dr] * top <= tv[k - 1]:
            break
        for side in range(2 if dr else 1):
            row = end_row + dr if side else end_row - dr
            if row < 0 or row >= n_rows:
                continue
            base = row * n_cols
            bound = row_max[row]
            for dc in range(n_cols):
                if pow_dist[dr + dc] * bound <= tv[k - 1]:
                    break
                for col_side in range(2 if dc else 1):
                    col = end_col + dc if col_side else end_col - dc
                    if 0 <= col < n_cols and seen[base + col] != stamp:
                        a = pow_dist[dr + dc] * value[base + col]
                        if a > tv[k - 1]:
                            _insert(tv, tc, a, base + col)


@njit
def _dcs_best_open(
    paths: np.ndarray, ends: np.ndarray, value: np.ndarray, teammates: np.ndarray,
    columns: np.ndarray, index: np.ndarray, pow_step: np.ndarray, pow_dist: np.ndarray,
    n_cols: int, tail: float, best: np.ndarray,
) -> int:  # fmt: skip
    """:func:`_dcs_best`'s scores and best sequences on an open grid with a non-increasing
    ``pow_dist``, the same values (tests compare them with the reference decision for
    decision): each end's single most attractive cell first, found among a few candidate
    cells (below) or by the pruned scan (:func:`_open_end_top`); a sequence whose end's best
    cell is off its path has that attraction beyond the horizon (the maximum off the path),
    exactly. Only for the others is the end's ``h + 1`` best computed, and only if the sequence
    can still be among the best: its score is at most its immediate gain plus ``tail`` times
    that attraction (rounding is monotone), so one below the best exact score minus the tie
    tolerance is not (its exact score would be lower still). Ties between cells of equal
    attraction may list another cell than the scan would, never another value off the path."""
    n_paths = paths.shape[0]
    h = pow_step.size
    n_cells = value.size
    n_ends = ends.size
    n_rows = n_cells // n_cols
    k = min(h + 1, n_cells)
    row_max = np.zeros(n_rows)
    top = 0.0
    for c in range(n_cells):
        if value[c] > row_max[c // n_cols]:
            row_max[c // n_cols] = value[c]
        if value[c] > top:
            top = value[c]
    seen = np.zeros(n_cells, dtype=np.int64)
    one_value = np.empty((n_ends, 1))
    one_cell = np.zeros((n_ends, 1), dtype=np.int64)
    # Candidates for every end's best cell, from the UAV's cell u (paths[0] stays there): with
    # c* u's best cell and R the largest distance from u to an end, every end's best is at
    # least pow_dist[d(u, c*) + R] * value[c*] (> 0), and a cell c attracts an end at most
    # pow_dist[max(0, d(u, c) - R)] * value[c]; cells whose bound is below are never best.
    u = paths[0, 0]
    u_row, u_col = u // n_cols, u % n_cols
    reach = 0
    for e in range(n_ends):
        reach = max(reach, abs(ends[e] // n_cols - u_row) + abs(ends[e] % n_cols - u_col))
    u_value = np.full(1, -np.inf)
    u_cell = np.zeros(1, dtype=np.int64)
    _open_end_top(u, u_value, u_cell, value, row_max, top, pow_dist, n_cols, seen, -1)
    c_star = u_cell[0]
    d_star = abs(c_star // n_cols - u_row) + abs(c_star % n_cols - u_col) + reach
    candidates = np.empty(n_cells, dtype=np.int64)
    n_cand = _MAX_CANDIDATES + 1  # none: scan per end
    if value[c_star] > 0.0 and d_star < pow_dist.size:
        floor = pow_dist[d_star] * value[c_star]
        n_cand = 0
        for c in range(n_cells):
            if value[c] <= 0.0:
                continue
            d = abs(c // n_cols - u_row) + abs(c % n_cols - u_col) - reach
            if pow_dist[max(d, 0)] * value[c] >= floor:
                candidates[n_cand] = c
                n_cand += 1
                if n_cand > _MAX_CANDIDATES:
                    break
    for e in range(n_ends):
        tv, tc = one_value[e], one_cell[e]
        tv[0] = -np.inf
        end_row, end_col = ends[e] // n_cols, ends[e] % n_cols
        if n_cand <= _MAX_CANDIDATES:
            for t in range(n_cand):
                c = candidates[t]
                d = abs(c // n_cols - end_row) + abs(c % n_cols - end_col)
                a = pow_dist[d] * value[c]
                if a > tv[0]:
                    tv[0], tc[0] = a, c
            continue
        stamp = e + 1
        if e > 0:  # warm start: the last end's best cell (ends are neighbours)
            c = one_cell[e - 1, 0]
            seen[c] = stamp
            d = abs(c // n_cols - end_row) + abs(c % n_cols - end_col)
            _insert(tv, tc, pow_dist[d] * value[c], c)
        _open_end_top(ends[e], tv, tc, value, row_max, top, pow_dist, n_cols, seen, stamp)
    immediate = np.empty(n_paths)
    score = np.empty(n_paths)
    pending = np.zeros(n_paths, dtype=np.bool_)
    high = -np.inf
    for i in range(n_paths):
        total = _immediate(paths, i, teammates, columns, index, pow_step)
        immediate[i] = total
        e = paths[i, 3 * h + 1]
        if _on_path(paths, i, h, one_cell[e, 0]):
            pending[i] = True
            score[i] = -np.inf
            continue
        total = total + tail * one_value[e, 0]
        score[i] = total
        if total > high:
            high = total
    top_value = np.empty((n_ends, k))
    top_cell = np.zeros((n_ends, k), dtype=np.int64)
    done = np.zeros(n_ends, dtype=np.bool_)
    stamp = n_ends + 1
    for i in range(n_paths):
        if not pending[i]:
            continue
        e = paths[i, 3 * h + 1]
        if immediate[i] + tail * one_value[e, 0] < high - 1e-12:
            continue  # cannot be among the best
        if not done[e]:
            done[e] = True
            tv, tc = top_value[e], top_cell[e]
            for t in range(k):
                tv[t] = -np.inf
            stamp += 1
            c = one_cell[e, 0]
            seen[c] = stamp
            tv[0], tc[0] = one_value[e, 0], c  # its best cell, known
            _open_end_top(ends[e], tv, tc, value, row_max, top, pow_dist, n_cols, seen, stamp)
        total = immediate[i] + tail * _beyond(paths, i, h, top_value, top_cell, e)
        score[i] = total
        if total > high:
            high = total
    return _best_of(score, high, best)


@njit
def _dcs_best(
    columns: np.ndarray,
    values: np.ndarray,
    logodds: np.ndarray,
    index: np.ndarray,
    intents: np.ndarray,
    counted: np.ndarray,
    paths: np.ndarray,
    ends: np.ndarray,
    decay: np.ndarray,
    pow_step: np.ndarray,
    pow_dist: np.ndarray,
    n_cols: int,
    monotone: bool,
    tail: float,
    allowed: np.ndarray,
    best: np.ndarray,
) -> int:
    """The DCS look-ahead score of every sequence (see :meth:`DCSPolicy._reference_decide`, the
    same arithmetic in the same order) and the indices of the best ones (within 1e-12) written
    into ``best``; returns their number.

    ``table[k, c]`` is ``columns[k, index[c]]``; if ``values`` (the memo's sorted log-odds, the
    order of ``columns``) is not empty, ``index`` is filled here with the position of each
    cell's ``logodds`` in ``values``, and -1 is returned if one is missing. The reference's
    ``teammates`` counts the cells ``intents[j, counted[j, 0]:counted[j, 1]]`` of every UAV
    ``j`` (its intention, (A, h), and the part of it to count). ``paths`` (N', 3h + 2): per
    sequence its ``h`` flat cells, their visit counts, their first-visit flags, its first
    action and the index of its end cell in ``ends``. The reference's weights are
    ``pow_step[j]`` at first visits, else 0. ``decay`` (E, cells) is the reference's, or empty
    on an open grid, where it is ``pow_dist[d]`` of the Manhattan distance ``d`` (the
    reference's values: the same numpy power). An empty ``allowed`` allows every first move.

    Beyond the horizon the reference takes the best of the ``horizon + 1`` most attractive
    cells (from the path's end) that are not on the path. That is the maximum attraction over
    all cells off the path: the ``horizon + 1`` best cells include one off the path (the path
    has ``horizon`` cells), and a cell off the path outside them is no better than any of
    them. Here the maximum is taken from each end's ``horizon + 1`` best values directly; on an
    open grid by :func:`_dcs_best_open`.
    """
    n_paths = paths.shape[0]
    h = pow_step.size
    n_cells = index.size
    if values.size:  # binary search (np.searchsorted's first i with values[i] >= x)
        for c in range(n_cells):
            x, lo, hi = logodds[c], 0, values.size
            while lo < hi:
                mid = (lo + hi) // 2
                if values[mid] < x:
                    lo = mid + 1
                else:
                    hi = mid
            if lo == values.size or values[lo] != x:
                return -1
            index[c] = lo
    teammates = np.zeros(n_cells, dtype=np.int64)
    for other in range(intents.shape[0]):
        for t in range(counted[other, 0], counted[other, 1]):
            teammates[intents[other, t]] += 1
    value = np.empty(n_cells)
    for c in range(n_cells):
        m = teammates[c]
        value[c] = columns[m + 1, index[c]] - columns[m, index[c]]
    if decay.shape[0] == 0 and monotone and allowed.size == 0:
        return _dcs_best_open(
            paths, ends, value, teammates, columns, index, pow_step, pow_dist, n_cols, tail, best
        )
    # Walking distances (decay, obstacle grids), a move mask, or a pow_dist that is not
    # non-increasing (a discount in (0, 1] always gives one that is): every cell for every end.
    n_ends = ends.size
    k = min(h + 1, n_cells)
    top_value = np.full((n_ends, k), -np.inf)  # attractions are finite
    top_cell = np.zeros((n_ends, k), dtype=np.int64)
    for e in range(n_ends):
        end_row, end_col = ends[e] // n_cols, ends[e] % n_cols
        for c in range(n_cells):
            if decay.shape[0]:
                a = decay[e, c] * value[c]
            else:
                a = pow_dist[abs(c // n_cols - end_row) + abs(c % n_cols - end_col)] * value[c]
            _insert(top_value[e], top_cell[e], a, c)
    score = np.empty(n_paths)
    high = -np.inf
    for i in range(n_paths):
        total = _immediate(paths, i, teammates, columns, index, pow_step)
        e = paths[i, 3 * h + 1]
        total = total + tail * _beyond(paths, i, h, top_value, top_cell, e)
        if allowed.size and not allowed[paths[i, 3 * h]]:
            total = -np.inf
        score[i] = total
        if total > high:
            high = total
    return _best_of(score, high, best)


@njit
def _dcs_step(
    columns: np.ndarray,
    values: np.ndarray,
    logodds: np.ndarray,
    index: np.ndarray,
    rows: np.ndarray,
    cells: np.ndarray,
    neighbours: np.ndarray,
    intents: np.ndarray,
    lengths: np.ndarray,
    fresh: np.ndarray,
    all_paths: np.ndarray,
    path_start: np.ndarray,
    all_ends: np.ndarray,
    end_start: np.ndarray,
    pow_step: np.ndarray,
    pow_dist: np.ndarray,
    n_cols: int,
    monotone: bool,
    tail: float,
    best: np.ndarray,
    start: int,
    choice: int,
    actions: np.ndarray,
    status: np.ndarray,
    next_uint32: Any,
    state: int,
) -> int:
    """The decisions of a step's UAVs ``start, start + 1, ...`` in one call (the loop of
    :meth:`DCSPolicy._fast_act`, open grid, one sensor): for the ``k``-th, UAV ``rows[k]`` in
    flat cell ``cells[k]`` with map ``logodds[k]`` and linked teammates ``neighbours[k]``
    ``(A,)``, :func:`_dcs_best` on its cell's sequences (``all_paths[path_start[cell]:
    path_start[cell + 1]]``, ends likewise) with the teammates' intentions counted as
    ``_fast_act`` counts them (whole if ``fresh``, else without the entered first cell); a
    best sequence is applied (``actions[k]``, its intention into ``intents``, ``lengths``,
    ``fresh``); among several, the draw ``integers(count)`` of the policy's PCG64 generator at
    ``state`` (:func:`_integers`) picks one, as :meth:`DCSPolicy._fast_decide` does (``state``
    0: the generator is not a PCG64 one, the caller draws). It stops at a UAV whose decision
    needs Python, returning its position ``k`` with ``status[0]`` the count (``-1``: values
    missing from the memo; ``> 1`` without ``state``: a draw); the caller then calls again
    from ``k`` with ``choice`` (the chosen sequence, or ``-1`` to decide afresh). Returns
    ``cells.size`` with ``status[0] = 1`` when every UAV has decided."""
    n = cells.size
    h = pow_step.size
    a = intents.shape[0]
    counted = np.zeros((a, 2), dtype=np.int64)
    no_decay = np.zeros((0, 0))
    allowed = np.zeros(0, dtype=np.bool_)
    for k in range(start, n):
        i = rows[k]
        cell = cells[k]
        paths = all_paths[path_start[cell] : path_start[cell + 1]]
        if k == start and choice >= 0:
            c = choice
        else:
            for j in range(a):
                if neighbours[k, j]:
                    counted[j, 0] = 0 if fresh[j] else 1
                    counted[j, 1] = lengths[j]
                else:
                    counted[j, 0] = 0
                    counted[j, 1] = 0
            ends = all_ends[end_start[cell] : end_start[cell + 1]]
            count = _dcs_best(
                columns, values, logodds[k], index, intents, counted, paths, ends, no_decay,
                pow_step, pow_dist, n_cols, monotone, tail, allowed, best,
            )  # fmt: skip
            if count < 0 or (count > 1 and state == 0):
                status[0] = count
                return k
            c = best[_integers(next_uint32, state, count)] if count > 1 else best[0]
        actions[k] = paths[c, 3 * h]
        for t in range(h):
            intents[i, t] = paths[c, t]
        lengths[i] = h
        fresh[i] = True
    status[0] = 1
    return n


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

    def _act(
        self,
        agents: list[str],
        observations: Mapping[str, Any],
        infos: Mapping[str, Mapping[str, Any]],
    ) -> dict[str, int]:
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
