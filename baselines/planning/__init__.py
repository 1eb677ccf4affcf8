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

Modules: :mod:`.cells` (checks, distances, :func:`route_length`), :mod:`.builtin` (the builtin
solver and its memo), :mod:`.ortools_solver` (OR-Tools), :mod:`.solve` (:func:`solve_tsp`,
:func:`solve_mtsp`); every name is importable from :mod:`baselines.planning`.
"""

from __future__ import annotations

from .builtin import MEMO_SIZE, TWO_OPT_MAX_ITER, clear_memo
from .cells import METRICS, SOLVERS, Cell, Metric, route_length
from .ortools_solver import ORTOOLS_SCALE
from .solve import solve_mtsp, solve_tsp

__all__ = [
    "MEMO_SIZE",
    "METRICS",
    "ORTOOLS_SCALE",
    "SOLVERS",
    "TWO_OPT_MAX_ITER",
    "Cell",
    "Metric",
    "clear_memo",
    "route_length",
    "solve_mtsp",
    "solve_tsp",
]
