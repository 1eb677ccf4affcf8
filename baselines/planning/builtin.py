"""The builtin TSP/MTSP solver (:mod:`baselines.planning`, ``solver="builtin"``): nearest
neighbour and 2-opt (compiled, with their numpy references), the min-max split of one tour
into routes, and the memo of solutions."""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from uavsurv_envs._core.jit import njit

from .cells import Cell, Metric, _augmented_matrix

TWO_OPT_MAX_ITER = 1000
"""Cap on the builtin 2-opt iterations (each applies one or more improving moves)."""

MEMO_SIZE = 4096
"""Builtin solutions :func:`solve_tsp` and :func:`solve_mtsp` keep (each, least recently used
first out)."""

_GAIN_TOL = 1e-9  # a 2-opt move must shorten the path by more than this (cells)
_SPLIT_RTOL = 1e-9  # relative tolerance of the min-max split bisection


def _nearest_neighbour(dist: np.ndarray, n: int, free_start: bool) -> np.ndarray:
    """:func:`_reference_nearest_neighbour`, compiled: the same order."""
    if free_start:  # begin at an extreme cell: the largest total distance to the others
        first = int(np.argmax(dist[:n, :n].sum(axis=1)))
    else:
        first = int(np.argmin(dist[n, :n]))
    return _nearest_neighbour_kernel(np.ascontiguousarray(dist), n, first)


@njit
def _nearest_neighbour_kernel(dist: np.ndarray, n: int, first: int) -> np.ndarray:
    order = np.empty(n, dtype=np.int64)
    visited = np.zeros(n, dtype=np.bool_)
    cur = first
    for k in range(n):
        order[k] = cur
        visited[cur] = True
        if k + 1 < n:  # argmin of the unvisited (the first of equal ones, as np.argmin)
            best, nxt = np.inf, 0
            for j in range(n):
                if not visited[j] and dist[cur, j] < best:
                    best, nxt = dist[cur, j], j
            cur = nxt
    return order


def _two_opt(dist: np.ndarray, path: np.ndarray, max_iter: int = TWO_OPT_MAX_ITER) -> np.ndarray:
    """:func:`_reference_two_opt`, compiled: the same moves in the same order, the same gains
    (the same float operations in the same order), so the same path."""
    return _two_opt_kernel(np.ascontiguousarray(dist), path.astype(np.int64), max_iter, _GAIN_TOL)


@njit
def _two_opt_kernel(dist: np.ndarray, path: np.ndarray, max_iter: int, tol: float) -> np.ndarray:
    # Plain loops only (no numpy sorting or slicing helpers): they would cost seconds of
    # compilation on first use.
    path = path.copy()
    n_edges = len(path) - 1
    if n_edges < 3:
        return path
    cost = np.empty(n_edges)
    k2 = np.zeros(n_edges, dtype=np.int64)
    best = np.empty(n_edges)
    used = np.zeros(n_edges, dtype=np.bool_)
    rows = np.empty(n_edges, dtype=np.int64)
    for _ in range(max_iter):
        for e in range(n_edges):
            cost[e] = dist[path[e], path[e + 1]]
        n_rows = 0
        for i in range(n_edges):  # row i: argmin over j >= i + 2 of the gain (first of equals)
            a, b = path[i], path[i + 1]
            low, arg = np.inf, 0
            for j in range(i + 2, n_edges):
                gain = dist[a, path[j]] + dist[b, path[j + 1]]
                gain = gain - cost[i]
                gain = gain - cost[j]
                if gain < low:
                    low, arg = gain, j
            k2[i] = arg
            best[i] = low
            if low < -tol:  # insertion sort by gain, stable (as the reference's argsort)
                r = n_rows
                while r > 0 and best[rows[r - 1]] > low:
                    rows[r] = rows[r - 1]
                    r -= 1
                rows[r] = i
                n_rows += 1
        if n_rows == 0:
            break
        for e in range(n_edges):
            used[e] = False
        for r in range(n_rows):
            k1 = rows[r]
            j = k2[k1]
            free = True
            for e in range(k1, j + 1):
                if used[e]:
                    free = False
                    break
            if not free:
                continue
            lo, hi = k1 + 1, j  # reverse path[k1 + 1 : j + 1]
            while lo < hi:
                path[lo], path[hi] = path[hi], path[lo]
                lo += 1
                hi -= 1
            for e in range(k1, j + 1):
                used[e] = True
    return path


def _reference_nearest_neighbour(dist: np.ndarray, n: int, free_start: bool) -> np.ndarray:
    """Greedy path from node ``n`` (F) through cells ``0..n-1``; returns the cell order (n,)
    (numpy; the reference of :func:`_nearest_neighbour`)."""
    if free_start:  # begin at an extreme cell: the largest total distance to the others
        first = int(np.argmax(dist[:n, :n].sum(axis=1)))
    else:
        first = int(np.argmin(dist[n, :n]))
    order = np.empty(n, dtype=np.int64)
    visited = np.zeros(n, dtype=bool)
    cur = first
    for k in range(n):
        order[k] = cur
        visited[cur] = True
        if k + 1 < n:
            row = np.where(visited, np.inf, dist[cur, :n])
            cur = int(np.argmin(row))
    return order


def _reference_two_opt(
    dist: np.ndarray, path: np.ndarray, max_iter: int = TWO_OPT_MAX_ITER
) -> np.ndarray:
    """2-opt on ``path`` (N,) whose first and last nodes are fixed; returns the improved path
    (numpy; the reference of :func:`_two_opt`).

    Edge ``k`` joins ``path[k]`` and ``path[k + 1]``. Reversing ``path[k1 + 1 : k2 + 1]`` replaces
    edges ``k1`` and ``k2`` by ``(path[k1], path[k2])`` and ``(path[k1 + 1], path[k2 + 1])``.
    """
    path = path.copy()
    n_edges = len(path) - 1
    if n_edges < 3:
        return path
    k = np.arange(n_edges)
    invalid = k[None, :] < k[:, None] + 2  # (E, E): need k2 >= k1 + 2
    for _ in range(max_iter):
        a, b = path[:-1], path[1:]
        cost = dist[a, b]  # (E,)
        gain = np.take(np.take(dist, a, axis=0), a, axis=1)  # (E, E)
        gain += np.take(np.take(dist, b, axis=0), b, axis=1)
        gain -= cost[:, None]
        gain -= cost[None, :]
        gain[invalid] = np.inf
        k2 = np.argmin(gain, axis=1)
        best = gain[k, k2]
        rows = np.flatnonzero(best < -_GAIN_TOL)
        if rows.size == 0:
            break
        rows = rows[np.argsort(best[rows], kind="stable")]
        used = np.zeros(n_edges, dtype=bool)
        for k1 in rows:
            j = int(k2[k1])
            if used[k1 : j + 1].any():
                continue
            path[k1 + 1 : j + 1] = path[k1 + 1 : j + 1][::-1]
            used[k1 : j + 1] = True
    return path


def _tsp_builtin(
    xy: np.ndarray, start: Cell | None, end: Cell | None, metric: Metric, reference: bool = False
) -> np.ndarray:
    """Order (n,) of the cells ``xy`` (n, 2) by nearest neighbour plus 2-opt (compiled, or
    numpy if ``reference``)."""
    n = len(xy)
    if start is None and end is not None:  # grow the path from the fixed end instead
        return _tsp_builtin(xy, end, None, metric, reference)[::-1]
    dist = _augmented_matrix(xy, start, end, metric)
    nearest = _reference_nearest_neighbour if reference else _nearest_neighbour
    order = nearest(dist, n, free_start=start is None)
    two_opt = _reference_two_opt if reference else _two_opt
    path = two_opt(dist, np.concatenate([[n], order, [n + 1]]))
    return path[1:-1]


def _split_min_max(
    dist: np.ndarray,
    tour: np.ndarray,
    n_vehicles: int,
    depot_out: np.ndarray,
    depot_back: np.ndarray,
) -> list[np.ndarray]:
    """Optimal split of ``tour`` into at most ``n_vehicles`` contiguous routes, min-max length.

    The route of ``tour[i..j]`` costs ``depot_out[i] + path(i..j) + depot_back[j]``. By the
    triangle inequality that cost grows with ``j`` and shrinks with ``i``, so a greedy left-to-
    right filling decides whether a bound ``L`` is feasible, and bisection finds the least ``L``.
    """
    n = len(tour)
    legs = dist[tour[:-1], tour[1:]]
    prefix = np.concatenate([[0.0], np.cumsum(legs)])  # path length from tour[0] to tour[j]
    reach = np.maximum.accumulate(prefix + depot_back)  # nondecreasing (rounding aside)

    def greedy(bound: float) -> list[tuple[int, int]] | None:
        segments, i = [], 0
        slack = 1e-12 * (1.0 + bound)  # absorbs rounding in ``bound - depot_out + prefix``
        while i < n and len(segments) < n_vehicles:
            limit = bound - depot_out[i] + prefix[i] + slack
            j = int(np.searchsorted(reach, limit, side="right")) - 1
            if j < i:
                return None
            segments.append((i, j))
            i = j + 1
        return segments if i == n else None

    lo = float(np.max(depot_out + depot_back))  # every cell needs a route of its own at least
    hi = float(depot_out[0] + reach[-1])  # one route for all (>= its cost, so feasible)
    best = greedy(lo)
    if best is None:
        best = greedy(hi)
        while hi - lo > _SPLIT_RTOL * max(hi, 1.0):
            mid = 0.5 * (lo + hi)
            segments = greedy(mid)
            if segments is None:
                lo = mid
            else:
                hi, best = mid, segments
    assert best is not None  # greedy(hi) puts everything on one route
    routes = [tour[i : j + 1] for i, j in best]
    return routes + [tour[:0]] * (n_vehicles - len(routes))


def _mtsp_builtin(
    xy: np.ndarray,
    n_vehicles: int,
    depot: Cell | None,
    return_to_depot: bool,
    metric: Metric,
    reference: bool = False,
) -> list[np.ndarray]:
    n = len(xy)
    back = depot if return_to_depot else None
    tour = _tsp_builtin(xy, depot, back, metric, reference)
    dist = _augmented_matrix(xy, depot, back, metric)
    routes = _split_min_max(dist, tour, n_vehicles, dist[n, tour], dist[tour, n + 1])
    two_opt = _reference_two_opt if reference else _two_opt
    out = []
    for route in routes:
        if len(route) >= 2:
            route = two_opt(dist, np.concatenate([[n], route, [n + 1]]))[1:-1]
        out.append(route)
    return out


def clear_memo() -> None:
    """Forget the memoised builtin solutions (module docstring), e.g. to time the solver."""
    _memo_tsp.cache_clear()
    _memo_mtsp.cache_clear()


@functools.lru_cache(maxsize=MEMO_SIZE)
def _memo_tsp(rest: tuple[Cell, ...], start: Cell | None, end: Cell | None, metric: str) -> Any:
    return tuple(int(i) for i in _tsp_builtin(np.asarray(rest), start, end, metric))


@functools.lru_cache(maxsize=MEMO_SIZE)
def _memo_mtsp(
    rest: tuple[Cell, ...], n_vehicles: int, depot: Cell | None, back: bool, metric: str
) -> Any:
    routes = _mtsp_builtin(np.asarray(rest), n_vehicles, depot, back, metric)
    return tuple(tuple(int(i) for i in route) for route in routes)
