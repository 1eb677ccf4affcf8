"""DCS's compiled decisions (numba): the look-ahead score of every move sequence and the best
ones (:func:`_dcs_best`, on an open grid :func:`_dcs_best_open`), and a step's decisions of
several UAVs in one call (:func:`_dcs_step`, tie-breaks drawn from the policy's PCG64 generator
through :mod:`uavsurv_envs._core.pcg64`). :meth:`DCSPolicy._reference_decide
<baselines.policies.entropy.DCSPolicy._reference_decide>` is the numpy reference; they take
the same decisions bit for bit (``tests/baselines/test_fast_planners.py``)."""

from __future__ import annotations

from typing import Any

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs._core.pcg64 import integers as _integers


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
