"""TSP and MTSP over grid cells, the path-planning component of thesis section 5.2.1.

The planners of section 5.3 (CCT, CDI, DDI, DCI) visit a set of candidate cells ``S`` along the
shortest paths: one UAV solves a travelling salesman problem (TSP), a team a multiple travelling
salesmen problem (MTSP). The cost of an edge is the Euclidean distance between cell centres
(section 5.2.1); ``metric="manhattan"`` is offered too (the 4-neighbour walking distance).
``metric`` may also be a function ``metric(a, b)`` of an ``(n, 2)`` and a ``(k, 2)`` integer
array of cells returning their ``(n, k)`` distance matrix, for example
:meth:`baselines.grid_paths.GridPaths.matrix` (the walking distance around blocked cells). The
solvers assume a metric (zero on the diagonal, symmetric, triangle inequality) with finite
values: give them only cells that can reach each other.

Two solvers sit behind the same functions (``SOLVERS``):

``"builtin"`` (default, numpy only, deterministic)
    TSP: nearest neighbour, then 2-opt. Each 2-opt iteration evaluates the gain of every
    segment reversal ``(i, j)`` at once as an (N, N) numpy array, then applies the best move of
    every row greedily as long as the moves touch disjoint stretches of the path (their gains
    are then independent), at most :data:`TWO_OPT_MAX_ITER` iterations.
    MTSP: route first, cluster second: one TSP tour from the depot through all cells, split into
    ``n_vehicles`` contiguous segments so that the longest route (depot legs included) is as short
    as possible (bisection on the longest route with a greedy feasibility test; optimal for the
    given tour up to a relative ``1e-9``), then 2-opt of each route.
``"ortools"`` (optional extra ``planning``: ``pip install -e ".[planning]"``)
    Google OR-Tools' routing solver (``ortools.constraint_solver.pywrapcp``): first solution by
    ``PATH_CHEAPEST_ARC`` (or, with ``warm_start=True``, the builtin solver's), then guided local
    search until ``time_limit`` seconds have passed (it always uses the whole limit). Costs are
    integers: distances times :data:`ORTOOLS_SCALE`, rounded.
    MTSP: ``n_vehicles`` vehicles with start and end depots and a global span cost on the route
    length (``SetGlobalSpanCostCoefficient``), i.e. min-max, with the total length as a secondary
    objective. Free (open) ends are dummy nodes at zero cost from or to every cell. Because the
    search stops on wall-clock time, results can differ between runs on a loaded machine.

Routes and depots:

* Cells are ``(row, col)`` pairs of non-negative integers; the result is made of the same
  tuples, each cell exactly once.
* ``start`` / ``end`` / ``depot`` are positions, not part of the result. A depot that is itself
  one of ``cells`` is kept in the result, as the first cell visited (``start``, ``depot``) or the
  last one (``end``); for a metric cost that is never longer than any other place.
* :func:`solve_tsp`: ``start=None`` frees the start, ``end=None`` leaves the path open (no
  return), ``end == start`` asks for a closed tour.
* :func:`solve_mtsp`: every route starts at ``depot`` and, with ``return_to_depot``, ends there;
  ``depot=None`` makes every route a free open path (``return_to_depot`` is then irrelevant).

The ``seed`` argument is accepted for a stable interface; neither solver currently uses
randomness, so the builtin solver's result depends on the inputs only.

Speed. The builtin solver's 2-opt and nearest-neighbour loops are compiled
(numba, :func:`_two_opt`, :func:`_nearest_neighbour`), and since its result depends on the
inputs only, :func:`solve_tsp` and :func:`solve_mtsp` memoise it per input (the ordered cells,
the ends, the vehicles and a named metric; at most :data:`MEMO_SIZE` problems): the planners
solve the same initial MTSP in every episode of a setting. ``reference=True`` takes the plain
numpy path (:func:`_reference_two_opt`, :func:`_reference_nearest_neighbour`) without the memo:
the same routes bit for bit (``tests/baselines/test_fast_planners.py``).
"""

from __future__ import annotations

import functools
import numbers
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from uavsurv_envs._core.jit import njit
from uavsurv_envs.validation import check_bool, check_choice, check_float, check_int

__all__ = [
    "METRICS",
    "ORTOOLS_SCALE",
    "SOLVERS",
    "TWO_OPT_MAX_ITER",
    "clear_memo",
    "route_length",
    "solve_mtsp",
    "solve_tsp",
]

Cell = tuple[int, int]
Metric = str | Callable[[np.ndarray, np.ndarray], Any]
"""A metric name of :data:`METRICS` or a function of two ``(n, 2)``/``(k, 2)`` cell arrays
returning their ``(n, k)`` distances."""

SOLVERS = ("builtin", "ortools")
"""Names accepted by the ``solver`` argument."""

METRICS = ("euclidean", "manhattan")
"""Names accepted by the ``metric`` argument."""

ORTOOLS_SCALE = 1000
"""OR-Tools needs integer arc costs: distances are multiplied by this and rounded (a cell is
1000 units; rounding error at most 0.0005 cells per edge)."""

TWO_OPT_MAX_ITER = 1000
"""Cap on the builtin 2-opt iterations (each applies one or more improving moves)."""

MEMO_SIZE = 4096
"""Builtin solutions :func:`solve_tsp` and :func:`solve_mtsp` keep (each, least recently used
first out)."""

_GAIN_TOL = 1e-9  # a 2-opt move must shorten the path by more than this (cells)
_SPLIT_RTOL = 1e-9  # relative tolerance of the min-max split bisection


# --- validation and distances ----------------------------------------------------------------


def _as_cell(name: str, value: Any) -> Cell:
    if not isinstance(value, Sequence | np.ndarray) or isinstance(value, str) or len(value) != 2:
        raise ValueError(f"{name} must be a (row, col) pair of integers, got {value!r}")
    return (check_int(f"{name} row", value[0], 0), check_int(f"{name} col", value[1], 0))


def _plain_cells(cells: Any) -> bool:
    """Whether ``cells`` is a list or tuple of ``(row, col)`` tuples of non-negative Python
    ints: what :func:`_as_cell` accepts unchanged (checked without its messages, for speed)."""
    return isinstance(cells, list | tuple) and all(
        type(c) is tuple and len(c) == 2 and type(c[0]) is int and type(c[1]) is int
        and c[0] >= 0 and c[1] >= 0
        for c in cells
    )  # fmt: skip


def _as_cells(name: str, cells: Any, *, distinct: bool = True) -> list[Cell]:
    if _plain_cells(cells) and (not distinct or len(set(cells)) == len(cells)):
        return list(cells)
    if isinstance(cells, np.ndarray):
        if cells.size and (cells.ndim != 2 or cells.shape[1] != 2):
            raise ValueError(f"{name} must have shape (n, 2), got {cells.shape}")
        cells = cells.reshape(-1, 2)
    elif isinstance(cells, str) or not isinstance(cells, Sequence):
        raise ValueError(f"{name} must be a sequence of (row, col) cells, got {cells!r}")
    out = [_as_cell(f"{name}[{i}]", c) for i, c in enumerate(cells)]
    if distinct and len(set(out)) != len(out):
        seen: dict[Cell, int] = {}
        for i, c in enumerate(out):
            if c in seen:
                raise ValueError(
                    f"{name} must not contain the same cell twice, got {c} at indices "
                    f"{seen[c]} and {i}"
                )
            seen[c] = i
    return out


def _check_metric(metric: Any) -> None:
    if not callable(metric):
        check_choice("metric", metric, METRICS)


def _check_common(solver: Any, metric: Any, time_limit: Any, seed: Any) -> None:
    check_choice("solver", solver, SOLVERS)
    _check_metric(metric)
    check_float("time_limit", time_limit, 0.0, low_open=True)
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        raise ValueError(f"seed must be an integer, got {seed!r}")


def _pairwise(a: np.ndarray, b: np.ndarray, metric: Metric) -> np.ndarray:
    """Distances between the rows of ``a`` (n, 2) and ``b`` (k, 2): an (n, k) float64 array."""
    if callable(metric):
        out = np.array(metric(a.astype(np.int64), b.astype(np.int64)), dtype=np.float64)
        if out.shape != (len(a), len(b)):
            raise ValueError(
                f"metric returned an array of shape {out.shape}, expected {(len(a), len(b))}"
            )
        return out
    diff = np.abs(a[:, None, :].astype(np.float64) - b[None, :, :].astype(np.float64))
    if metric == "manhattan":
        return diff.sum(axis=-1)
    return np.hypot(diff[..., 0], diff[..., 1])


def _augmented_matrix(
    xy: np.ndarray, start: Cell | None, end: Cell | None, metric: Metric
) -> np.ndarray:
    """(n + 2, n + 2) distances over the cells plus two end nodes ``F = n`` and ``B = n + 1``.

    ``F`` is the start position (or, if ``start`` is None, a free end at distance 0 from every
    cell), ``B`` the end position (or a free end). A path is then ``F, cells..., B``.
    """
    n = len(xy)
    pts = np.vstack([xy, [start or (0, 0)], [end or (0, 0)]]).astype(np.float64)
    dist = _pairwise(pts, pts, metric)
    if start is None:
        dist[n, :] = dist[:, n] = 0.0
    if end is None:
        dist[n + 1, :] = dist[:, n + 1] = 0.0
    return dist


def route_length(
    route: Sequence[Sequence[int]],
    start: Sequence[int] | None = None,
    end: Sequence[int] | None = None,
    metric: Metric = "euclidean",
) -> float:
    """Length of the polyline ``start -> route... -> end`` (``None`` ends are left out).

    Args:
        route: cells in visiting order (repetitions allowed).
        start: position before the first cell, e.g. the depot, or None.
        end: position after the last cell, e.g. the depot for a closed tour, or None.
        metric: ``"euclidean"`` (thesis section 5.2.1), ``"manhattan"`` or a distance
            function (module docstring).

    Returns:
        The length in cells; 0.0 for a polyline of fewer than two points.
    """
    _check_metric(metric)
    points = _as_cells("route", route, distinct=False)
    if start is not None:
        points.insert(0, _as_cell("start", start))
    if end is not None:
        points.append(_as_cell("end", end))
    if len(points) < 2:
        return 0.0
    if callable(metric):
        xy = np.asarray(points, dtype=np.int64)
        return float(sum(_pairwise(xy[k : k + 1], xy[k + 1 : k + 2], metric)[0, 0]
                         for k in range(len(xy) - 1)))  # fmt: skip
    xy = np.asarray(points, dtype=np.float64)
    diff = np.abs(np.diff(xy, axis=0))
    legs = diff.sum(axis=1) if metric == "manhattan" else np.hypot(diff[:, 0], diff[:, 1])
    return float(legs.sum())


# --- builtin solver --------------------------------------------------------------------------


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


# --- OR-Tools solver -------------------------------------------------------------------------


def _import_ortools() -> tuple[Any, Any]:
    try:
        from ortools.constraint_solver import pywrapcp, routing_enums_pb2
    except ImportError as err:
        raise ImportError(
            'solver="ortools" needs OR-Tools, the optional extra "planning": run '
            'pip install -e ".[planning]" in the repository root (or pip install "ortools>=9.8"); '
            'solver="builtin" needs nothing extra'
        ) from err
    return pywrapcp, routing_enums_pb2


def _ortools_routes(
    xy: np.ndarray,
    n_vehicles: int,
    start: Cell | None,
    end: Cell | None,
    metric: Metric,
    time_limit: float,
    initial: list[np.ndarray] | None = None,
) -> list[np.ndarray]:
    """Routes (cell indices) of ``n_vehicles`` from node F to node B, min-max if more than one.

    ``initial`` routes, if given, replace the first-solution heuristic (warm start).
    """
    pywrapcp, enums = _import_ortools()
    n = len(xy)
    cost = np.rint(_augmented_matrix(xy, start, end, metric) * ORTOOLS_SCALE).astype(np.int64)
    manager = pywrapcp.RoutingIndexManager(
        n + 2, n_vehicles, [n] * n_vehicles, [n + 1] * n_vehicles
    )
    routing = pywrapcp.RoutingModel(manager)
    transit = routing.RegisterTransitMatrix(cost.tolist())
    routing.SetArcCostEvaluatorOfAllVehicles(transit)
    if n_vehicles > 1:
        horizon = int(cost.max()) * (n + 1) + 1  # no route can be longer
        routing.AddDimension(transit, 0, horizon, True, "length")
        # Objective: 100 x (longest route) + total length, i.e. min-max first.
        routing.GetDimensionOrDie("length").SetGlobalSpanCostCoefficient(100)
    params = pywrapcp.DefaultRoutingSearchParameters()
    params.first_solution_strategy = enums.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = enums.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(max(1, round(time_limit * 1000)))
    if initial is None:
        solution = routing.SolveWithParameters(params)
    else:
        routing.CloseModelWithParameters(params)
        start_from = routing.ReadAssignmentFromRoutes([r.tolist() for r in initial], True)
        solution = routing.SolveFromAssignmentWithParameters(start_from, params)
        if solution is None:  # the search cannot lose the initial solution; keep it to be safe
            return initial
    if solution is None:
        raise RuntimeError(
            f"OR-Tools found no solution for {n} cells within time_limit={time_limit} s; "
            "raise time_limit or use solver='builtin'"
        )
    routes = []
    for v in range(n_vehicles):
        nodes, index = [], solution.Value(routing.NextVar(routing.Start(v)))
        while not routing.IsEnd(index):
            nodes.append(manager.IndexToNode(index))
            index = solution.Value(routing.NextVar(index))
        routes.append(np.asarray(nodes, dtype=np.int64))
    return routes


# --- public API ------------------------------------------------------------------------------


def solve_tsp(
    cells: Sequence[Sequence[int]],
    start: Sequence[int] | None = None,
    end: Sequence[int] | None = None,
    *,
    solver: str = "builtin",
    metric: Metric = "euclidean",
    time_limit: float = 1.0,
    seed: int = 0,
    warm_start: bool = False,
    reference: bool = False,
) -> list[Cell]:
    """Order in which one UAV visits ``cells`` along a short path (TSP, thesis section 5.2.1).

    Args:
        cells: distinct ``(row, col)`` cells to visit (the candidate set ``S``).
        start: position the path starts from (not part of the result unless it is in ``cells``,
            then it is visited first), or None for a free start.
        end: position the path ends at (likewise; visited last if in ``cells``), None for an open
            path; ``end == start`` gives a closed tour.
        solver: ``"builtin"`` (nearest neighbour + 2-opt) or ``"ortools"``.
        metric: edge cost, ``"euclidean"`` (thesis), ``"manhattan"`` or a distance function
            such as :meth:`GridPaths.matrix <baselines.grid_paths.GridPaths.matrix>` (the
            walking distance around blocked cells; module docstring).
        time_limit: seconds of search for ``"ortools"`` (unused by ``"builtin"``).
        seed: accepted for a stable interface; no solver uses randomness at present.
        warm_start: ``"ortools"`` only: start the search from the builtin solver's path instead
            of ``PATH_CHEAPEST_ARC`` (the result is then never longer than the builtin one, up to
            the integer rounding of :data:`ORTOOLS_SCALE`).
        reference: ``"builtin"`` only: the plain numpy solver, without the memo (module
            docstring; the same path).

    Returns:
        Every cell of ``cells`` exactly once, in visiting order.

    Raises:
        ValueError: on an unknown solver or metric, a malformed or repeated cell, or a
            non-positive ``time_limit``.
        ImportError: if ``solver="ortools"`` and OR-Tools (extra ``planning``) is missing.
    """
    _check_common(solver, metric, time_limit, seed)
    check_bool("warm_start", warm_start)
    check_bool("reference", reference)
    cells = _as_cells("cells", cells)
    start = None if start is None else _as_cell("start", start)
    end = None if end is None else _as_cell("end", end)
    cell_set = set(cells)
    first = start if start in cell_set else None
    last = end if end in cell_set and end != first else None
    rest = [c for c in cells if c != first and c != last]
    if len(rest) <= 1:
        order = np.arange(len(rest))
    elif solver == "builtin" and not reference and not callable(metric):
        order = _memo_tsp(tuple(rest), start, end, metric)
    elif solver == "builtin":
        order = _tsp_builtin(np.asarray(rest), start, end, metric, reference)
    else:
        xy = np.asarray(rest)
        initial = [_tsp_builtin(xy, start, end, metric)] if warm_start else None
        order = _ortools_routes(xy, 1, start, end, metric, time_limit, initial)[0]
    middle = [rest[i] for i in order]
    return [c for c in (first,) if c is not None] + middle + [c for c in (last,) if c is not None]


def solve_mtsp(
    cells: Sequence[Sequence[int]],
    n_vehicles: int,
    depot: Sequence[int] | None = None,
    *,
    return_to_depot: bool = True,
    solver: str = "builtin",
    metric: Metric = "euclidean",
    time_limit: float = 1.0,
    seed: int = 0,
    warm_start: bool = False,
    reference: bool = False,
) -> list[list[Cell]]:
    """Split ``cells`` among ``n_vehicles`` UAVs minimising the longest route (MTSP, min-max).

    A route's length includes the legs from the depot and, with ``return_to_depot``, back to it
    (CCT, Alg. 1, starts and ends every iteration at the ground station). The builtin solver
    cuts one TSP tour into contiguous routes (see the module docstring); OR-Tools solves the
    min-max problem directly.

    Args:
        cells: distinct ``(row, col)`` cells to visit.
        n_vehicles: number of UAVs ``A``, >= 1.
        depot: ground station cell every route starts from (not part of the result unless it is
            in ``cells``, then it opens the first non-empty route), or None for free open paths.
        return_to_depot: whether each route ends at the depot (ignored without a depot).
        solver: ``"builtin"`` or ``"ortools"``.
        metric: ``"euclidean"`` (thesis), ``"manhattan"`` or a distance function (as for
            :func:`solve_tsp`).
        time_limit: seconds of search for ``"ortools"`` (unused by ``"builtin"``).
        seed: accepted for a stable interface; no solver uses randomness at present.
        warm_start: ``"ortools"`` only: start the search from the builtin solver's routes instead
            of ``PATH_CHEAPEST_ARC``. Recommended for more than about 100 cells: from
            ``PATH_CHEAPEST_ARC`` (which puts every cell on one vehicle) guided local search needs
            far more than a few seconds to balance the routes (see ``benchmarks/bench_planning``).
        reference: ``"builtin"`` only: the plain numpy solver, without the memo (module
            docstring; the same routes).

    Returns:
        ``n_vehicles`` lists of cells in visiting order, together holding every cell exactly
        once; some are empty when there are fewer cells than vehicles (or when leaving a UAV at
        the depot does not lengthen the longest route).

    Raises:
        ValueError: on an unknown solver or metric, ``n_vehicles < 1``, a malformed or repeated
            cell, or a non-positive ``time_limit``.
        ImportError: if ``solver="ortools"`` and OR-Tools (extra ``planning``) is missing.
    """
    _check_common(solver, metric, time_limit, seed)
    n_vehicles = check_int("n_vehicles", n_vehicles, 1)
    check_bool("return_to_depot", return_to_depot)
    check_bool("warm_start", warm_start)
    check_bool("reference", reference)
    cells = _as_cells("cells", cells)
    depot = None if depot is None else _as_cell("depot", depot)
    at_depot = depot if depot in set(cells) else None
    rest = [c for c in cells if c != at_depot]
    back = depot if return_to_depot else None
    if not rest:
        routes: list[np.ndarray] = [np.arange(0)] * n_vehicles
    elif solver == "builtin" and not reference and not callable(metric):
        routes = _memo_mtsp(tuple(rest), n_vehicles, depot, return_to_depot, metric)
    elif solver == "builtin":
        xy = np.asarray(rest)
        routes = _mtsp_builtin(xy, n_vehicles, depot, return_to_depot, metric, reference)
    else:
        xy = np.asarray(rest)
        initial = (
            _mtsp_builtin(xy, n_vehicles, depot, return_to_depot, metric) if warm_start else None
        )
        routes = _ortools_routes(xy, n_vehicles, depot, back, metric, time_limit, initial)
    out = [[rest[i] for i in route] for route in routes]
    if at_depot is not None:
        target = next((r for r in out if r), out[0])
        target.insert(0, at_depot)
    return out
