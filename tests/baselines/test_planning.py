"""Tests of baselines.planning: TSP / MTSP over grid cells (thesis section 5.2.1)."""

from __future__ import annotations

import itertools
import math
import sys

import numpy as np
import pytest

from baselines.planning import SOLVERS, route_length, solve_mtsp, solve_tsp

ORTOOLS_TIME = 0.1  # seconds per OR-Tools call in these tests (it always uses the whole limit)


def random_cells(n: int, shape: tuple[int, int] = (9, 13), seed: int = 0) -> list[tuple[int, int]]:
    """``n`` distinct cells of a non-square grid, in random order."""
    rng = np.random.default_rng(seed)
    flat = rng.choice(shape[0] * shape[1], size=n, replace=False)
    return [(int(i // shape[1]), int(i % shape[1])) for i in flat]


def nearest_neighbour(cells, start):
    """Reference nearest-neighbour path from ``start`` (ties: first in ``cells``)."""
    left, route, cur = list(cells), [], start
    while left:
        nxt = min(left, key=lambda c: math.dist(c, cur))
        left.remove(nxt)
        route.append(nxt)
        cur = nxt
    return route


def brute_force_tsp(cells, start, end):
    return min(route_length(list(p), start, end) for p in itertools.permutations(cells))


def max_length(routes, depot, back=True):
    return max(route_length(r, depot, depot if back else None) for r in routes)


# --- route_length ---------------------------------------------------------------------------


def test_route_length_by_hand():
    assert route_length([(0, 0), (3, 4)]) == 5.0  # 3-4-5 triangle
    assert route_length([(0, 0), (3, 4)], metric="manhattan") == 7.0
    # (0,0) -> (0,2) -> (3,6) -> (0,0): 2 + 5 + sqrt(9 + 36) = 7 + 6.708204
    assert route_length([(0, 2), (3, 6)], (0, 0), (0, 0)) == pytest.approx(7 + math.sqrt(45))
    assert route_length([]) == 0.0
    assert route_length([(2, 2)]) == 0.0
    assert route_length([], (0, 0), (3, 4)) == 5.0


# --- TSP ------------------------------------------------------------------------------------

ENDS = [
    (None, None),  # free open path
    ((0, 0), None),  # open path from a depot
    (None, (8, 12)),  # open path to a fixed end
    ((0, 0), (0, 0)),  # closed tour
    ((0, 0), (8, 12)),  # path between two depots
]


@pytest.mark.parametrize("n", [0, 1, 2, 3, 4, 17, 60])
@pytest.mark.parametrize(("start", "end"), ENDS)
def test_tsp_visits_every_cell_once(n, start, end):
    cells = random_cells(n, seed=n)
    route = solve_tsp(cells, start, end)
    assert len(route) == n
    assert sorted(route) == sorted(cells)
    assert all(isinstance(c, tuple) and all(type(v) is int for v in c) for c in route)


def test_tsp_depots_in_cells_are_first_and_last():
    cells = [*random_cells(20, seed=3), (0, 0), (8, 12)]
    cells = list(dict.fromkeys(cells))
    route = solve_tsp(cells, (0, 0), (8, 12))
    assert route[0] == (0, 0)
    assert route[-1] == (8, 12)
    closed = solve_tsp(cells, (0, 0), (0, 0))
    assert closed[0] == (0, 0)
    assert sorted(closed) == sorted(cells)


def test_tsp_square_corners():
    square = [(5, 5), (0, 0), (5, 0), (0, 5)]
    tour = solve_tsp(square, (0, 0), (0, 0))
    assert route_length(tour, (0, 0), (0, 0)) == pytest.approx(20.0)  # the perimeter
    # Depot outside the cells: (0,0) -> (1,1) -> (1,4) -> (4,4) -> (4,1) -> (0,0)
    # = sqrt(2) + 9 + sqrt(17) = 14.537 (or the same tour reversed)
    inner = [(4, 4), (1, 1), (4, 1), (1, 4)]
    tour = solve_tsp(inner, (0, 0), (0, 0))
    assert route_length(tour, (0, 0), (0, 0)) == pytest.approx(9 + math.sqrt(2) + math.sqrt(17))
    # Free open path over the corners: three sides.
    assert route_length(solve_tsp(square)) == pytest.approx(15.0)


@pytest.mark.parametrize("metric", ["euclidean", "manhattan"])
def test_tsp_rectangle_lattice_closed_tour(metric):
    # A 3 x 4 block of cells has a Hamiltonian cycle of 12 unit steps, the optimum. NN + 2-opt
    # is a heuristic: on this lattice it may end in a serpentine that returns along a row,
    # 14 (manhattan) or 12.83 (euclidean), both 2-opt local optima (manhattan ties make that
    # the usual outcome). OR-Tools, tested below, finds 12.
    block = [(r, c) for r in range(3) for c in range(4)]
    lengths = []
    for seed in range(6):
        cells = [block[i] for i in np.random.default_rng(seed).permutation(len(block))]
        tour = solve_tsp(cells, (0, 0), (0, 0), metric=metric)
        lengths.append(route_length(tour, (0, 0), (0, 0), metric=metric))
    assert min(lengths) >= 12.0 - 1e-9
    assert max(lengths) <= 14.0 + 1e-9
    if metric == "euclidean":
        assert min(lengths) == pytest.approx(12.0)


def test_tsp_line_free_ends():
    cells = [(2, c) for c in np.random.default_rng(2).permutation(10).tolist()]
    assert route_length(solve_tsp(cells)) == pytest.approx(9.0)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("end", [None, (0, 0)])
def test_two_opt_no_longer_than_nearest_neighbour(seed, end):
    cells = random_cells(40, seed=seed)
    cells = [c for c in cells if c != (0, 0)]
    nn = route_length(nearest_neighbour(cells, (0, 0)), (0, 0), end)
    opt = route_length(solve_tsp(cells, (0, 0), end), (0, 0), end)
    assert opt <= nn + 1e-9


def test_tsp_near_brute_force_on_tiny_instances():
    # NN + 2-opt is a heuristic: check it is optimal on most tiny instances and never far off.
    ratios = []
    for seed in range(12):
        cells = [c for c in random_cells(6, seed=100 + seed) if c != (0, 0)][:6]
        best = brute_force_tsp(cells, (0, 0), (0, 0))
        got = route_length(solve_tsp(cells, (0, 0), (0, 0)), (0, 0), (0, 0))
        assert got >= best - 1e-9
        ratios.append(got / best)
    assert max(ratios) < 1.15
    assert np.mean(np.isclose(ratios, 1.0)) >= 0.75


def test_tsp_deterministic_and_accepts_arrays():
    cells = random_cells(80, seed=7)
    first = solve_tsp(cells, (0, 0))
    assert solve_tsp(cells, (0, 0)) == first
    assert solve_tsp(np.asarray(cells), np.array([0, 0]), seed=5) == first


# --- MTSP -----------------------------------------------------------------------------------


@pytest.mark.parametrize("n_vehicles", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("n", [0, 1, 3, 12, 41])
@pytest.mark.parametrize(
    ("depot", "back"), [((0, 0), True), ((0, 0), False), ((4, 6), True), (None, True)]
)
def test_mtsp_partitions_cells(n_vehicles, n, depot, back):
    cells = random_cells(n, seed=n + 10)
    routes = solve_mtsp(cells, n_vehicles, depot, return_to_depot=back)
    assert len(routes) == n_vehicles
    flat = [c for r in routes for c in r]
    assert len(flat) == n
    assert sorted(flat) == sorted(cells)
    assert sum(1 for r in routes if r) <= max(n, 1)


def test_mtsp_depot_in_cells_opens_a_route():
    cells = [(0, 0), *random_cells(15, seed=4)]
    cells = list(dict.fromkeys(cells))
    routes = solve_mtsp(cells, 3, (0, 0))
    assert next(r for r in routes if r)[0] == (0, 0)


def test_mtsp_fewer_cells_than_vehicles():
    routes = solve_mtsp([(3, 1), (0, 7)], 4, (0, 0))
    assert sorted(len(r) for r in routes) == [0, 0, 1, 1]  # each cell on its own UAV
    assert solve_mtsp([], 3, (0, 0)) == [[], [], []]


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("back", [True, False])
def test_mtsp_split_optimal_for_its_tour_and_beats_equal_counts(seed, back):
    depot, n_vehicles = (0, 0), 3
    cells = [c for c in random_cells(11, seed=20 + seed) if c != depot]
    end = depot if back else None
    tour = solve_tsp(cells, depot, end)
    routes = solve_mtsp(cells, n_vehicles, depot, return_to_depot=back)
    got = max_length(routes, depot, back)
    # Every split of the same tour into at most 3 contiguous routes (cut points i <= j).
    best_split = min(
        max_length([tour[:i], tour[i:j], tour[j:]], depot, back)
        for i in range(len(tour) + 1)
        for j in range(i, len(tour) + 1)
    )
    naive = max_length([[tour[k] for k in chunk] for chunk in _chunks(len(tour), 3)], depot, back)
    assert got <= best_split + 1e-9
    assert got <= naive + 1e-9


def _chunks(n: int, k: int) -> list[np.ndarray]:
    return np.array_split(np.arange(n), k)


def test_mtsp_one_vehicle_is_tsp():
    cells = random_cells(30, seed=9)
    (route,) = solve_mtsp(cells, 1, (0, 0))
    tour = solve_tsp(cells, (0, 0), (0, 0))
    assert route_length(route, (0, 0), (0, 0)) <= route_length(tour, (0, 0), (0, 0)) + 1e-9


def test_mtsp_square_corners_two_uavs():
    # Depot (0,0) at a corner of a 5 x 5 square, three other corners, two UAVs: one UAV must
    # visit two corners, 5 + 5 sqrt(2) + 5 = 17.07 for any pair (the far corner alone: 14.14).
    square = [(0, 5), (5, 5), (5, 0)]
    routes = solve_mtsp(square, 2, (0, 0))
    assert max_length(routes, (0, 0)) == pytest.approx(10 + 5 * math.sqrt(2))


def test_mtsp_deterministic():
    cells = random_cells(50, seed=11)
    assert solve_mtsp(cells, 3, (0, 0)) == solve_mtsp(cells, 3, (0, 0))


# --- validation -----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"solver": "lkh"}, "solver"),
        ({"metric": "chebyshev"}, "metric"),
        ({"time_limit": 0.0}, "time_limit"),
        ({"seed": "x"}, "seed"),
        ({"warm_start": 1}, "warm_start"),
    ],
)
def test_invalid_options(kwargs, name):
    with pytest.raises(ValueError, match=name):
        solve_tsp([(0, 1), (2, 3)], **kwargs)
    with pytest.raises(ValueError, match=name):
        solve_mtsp([(0, 1), (2, 3)], 2, (0, 0), **kwargs)


@pytest.mark.parametrize(
    ("cells", "match"),
    [
        ([(0, 1), (2, 3), (0, 1)], r"cells must not contain the same cell twice.*\(0, 1\)"),
        ([(0, 1), (2,)], r"cells\[1\]"),
        ([(0, 1), (-1, 2)], r"cells\[1\] row"),
        ([(0, 1), (1.5, 2)], r"cells\[1\] row"),
        ([(0, 1), "ab"], r"cells\[1\]"),
        ("ab", "cells"),
        (np.zeros((3, 3), dtype=int), "cells"),
    ],
)
def test_invalid_cells(cells, match):
    with pytest.raises(ValueError, match=match):
        solve_tsp(cells)
    with pytest.raises(ValueError, match=match):
        solve_mtsp(cells, 2)


def test_invalid_mtsp_arguments():
    with pytest.raises(ValueError, match="n_vehicles"):
        solve_mtsp([(0, 1)], 0)
    with pytest.raises(ValueError, match="return_to_depot"):
        solve_mtsp([(0, 1)], 1, (0, 0), return_to_depot="yes")
    with pytest.raises(ValueError, match="depot"):
        solve_mtsp([(0, 1)], 1, (0, 0, 0))
    with pytest.raises(ValueError, match="start"):
        solve_tsp([(0, 1)], start=(1, -1))
    with pytest.raises(ValueError, match="metric"):
        route_length([(0, 1)], metric="l3")


def test_solvers_constant():
    assert SOLVERS == ("builtin", "ortools")


def test_missing_ortools_message(monkeypatch):
    monkeypatch.setitem(sys.modules, "ortools.constraint_solver", None)
    with pytest.raises(ImportError, match="planning"):
        solve_tsp([(0, 1), (2, 3), (4, 4)], solver="ortools")


# --- OR-Tools -------------------------------------------------------------------------------


@pytest.fixture
def ortools():
    return pytest.importorskip("ortools.constraint_solver.pywrapcp")


@pytest.mark.parametrize(("start", "end"), ENDS)
def test_ortools_tsp_optimal_on_tiny_instances(ortools, start, end):
    cells = [c for c in random_cells(6, seed=40) if c not in (start, end)][:5]
    route = solve_tsp(cells, start, end, solver="ortools", time_limit=ORTOOLS_TIME)
    assert sorted(route) == sorted(cells)
    best = brute_force_tsp(cells, start, end)
    # Integer costs (x1000, rounded) may cost at most 0.0005 per edge.
    assert route_length(route, start, end) <= best + 6 * 0.0005 + 1e-9


def test_ortools_rectangle_lattice(ortools):
    block = [(r, c) for r in range(3) for c in range(4)]
    tour = solve_tsp(block, (0, 0), (0, 0), solver="ortools", metric="manhattan", time_limit=0.2)
    assert route_length(tour, (0, 0), (0, 0), metric="manhattan") == pytest.approx(12.0)


def test_ortools_square_and_partition(ortools):
    square = [(5, 5), (0, 0), (5, 0), (0, 5)]
    tour = solve_tsp(square, (0, 0), (0, 0), solver="ortools", time_limit=ORTOOLS_TIME)
    assert tour[0] == (0, 0)
    assert route_length(tour, (0, 0), (0, 0)) == pytest.approx(20.0)
    cells = random_cells(25, seed=41)
    for n_vehicles in (1, 3, 30):
        routes = solve_mtsp(cells, n_vehicles, (0, 0), solver="ortools", time_limit=ORTOOLS_TIME)
        assert len(routes) == n_vehicles
        assert sorted(c for r in routes for c in r) == sorted(cells)


def test_ortools_mtsp_min_max_small(ortools):
    routes = solve_mtsp([(0, 5), (5, 5), (5, 0)], 2, (0, 0), solver="ortools", time_limit=0.2)
    assert max_length(routes, (0, 0)) == pytest.approx(10 + 5 * math.sqrt(2), abs=1e-2)
    open_routes = solve_mtsp(
        [(0, 4), (0, 8)], 2, (0, 0), return_to_depot=False, solver="ortools", time_limit=0.2
    )
    # Open routes: one UAV flies 0 -> 4 -> 8 (8) or each takes one (max 8): the optimum is 8.
    assert max_length(open_routes, (0, 0), back=False) == pytest.approx(8.0, abs=1e-2)


def test_ortools_warm_start_no_worse_than_builtin(ortools):
    cells = random_cells(40, seed=42)
    depot = (0, 0)
    builtin = max_length(solve_mtsp(cells, 3, depot), depot)
    warm = solve_mtsp(cells, 3, depot, solver="ortools", time_limit=0.3, warm_start=True)
    assert sorted(c for r in warm for c in r) == sorted(cells)
    assert max_length(warm, depot) <= builtin + 40 * 0.0005 + 1e-9
    tsp_builtin = route_length(solve_tsp(cells, depot, depot), depot, depot)
    tsp_warm = solve_tsp(cells, depot, depot, solver="ortools", time_limit=0.3, warm_start=True)
    assert route_length(tsp_warm, depot, depot) <= tsp_builtin + 41 * 0.0005 + 1e-9
