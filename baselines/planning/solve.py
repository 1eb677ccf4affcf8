"""The public TSP/MTSP functions (:mod:`baselines.planning`): :func:`solve_tsp` and
:func:`solve_mtsp` check their arguments, keep a depot that is one of the cells in place, and
call the solver asked for."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from uavsurv_envs.validation import check_bool, check_int

from .builtin import _memo_mtsp, _memo_tsp, _mtsp_builtin, _tsp_builtin
from .cells import Cell, Metric, _as_cell, _as_cells, _check_common
from .ortools_solver import _ortools_routes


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
