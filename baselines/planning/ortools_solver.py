"""The OR-Tools TSP/MTSP solver (:mod:`baselines.planning`, ``solver="ortools"``, the optional
extra ``planning``): the routing model, min-max over the vehicles, optionally warm-started."""

from __future__ import annotations

from typing import Any

import numpy as np

from .cells import Cell, Metric, _augmented_matrix

ORTOOLS_SCALE = 1000
"""OR-Tools needs integer arc costs: distances are multiplied by this and rounded (a cell is
1000 units; rounding error at most 0.0005 cells per edge)."""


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
