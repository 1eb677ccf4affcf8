"""Wall time and quality of the TSP / MTSP solvers of ``baselines.planning``.

For 100, 400 and 1,600 distinct random cells of a 50 x 50 grid (fixed seed) it times

* ``solve_tsp(cells, (0, 0), (0, 0))``: a closed tour from the ground station at (0, 0), and
* ``solve_mtsp(cells, 3, (0, 0))``: three UAVs, routes from and back to (0, 0), min-max,

with the builtin solver (median of ``--repeats`` runs), OR-Tools as specified (first solution
``PATH_CHEAPEST_ARC``, guided local search for ``--time-limit`` seconds) and OR-Tools warm-started
from the builtin solution (``warm_start=True``). OR-Tools always uses its whole time limit, so it
is run once per case. The length column is the tour length (TSP) or the longest route (MTSP), in
cells, so quality can be compared; "no solution" means OR-Tools found none within the limit.

Run from the repository root::

    python -m benchmarks.bench_planning            # about 1 minute
    python -m benchmarks.bench_planning --quick    # 100 and 400 cells, 0.5 s limit, seconds
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import time
from collections.abc import Callable

import numpy as np

from baselines.planning import route_length, solve_mtsp, solve_tsp

DEPOT = (0, 0)


def random_cells(n: int, side: int, seed: int) -> list[tuple[int, int]]:
    rng = np.random.default_rng(seed)
    flat = rng.choice(side * side, size=n, replace=False)
    return [(int(i // side), int(i % side)) for i in flat]


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="100 and 400 cells, 0.5 s limit")
    parser.add_argument("--time-limit", type=float, default=2.0, help="OR-Tools seconds")
    parser.add_argument("--repeats", type=int, default=3, help="builtin repeats (median)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--side", type=int, default=50, help="grid side length")
    args = parser.parse_args(argv)
    sizes = (100, 400) if args.quick else (100, 400, 1600)
    time_limit = 0.5 if args.quick else args.time_limit
    repeats = 1 if args.quick else args.repeats
    variants: list[tuple[str, dict]] = [("builtin", {"solver": "builtin"})]
    if importlib.util.find_spec("ortools") is not None:
        ortools = {"solver": "ortools", "time_limit": time_limit}
        variants += [("ortools", ortools), ("ortools+warm", {**ortools, "warm_start": True})]
    else:
        print("OR-Tools not installed (extra 'planning'): builtin solver only")

    print(
        f"grid {args.side}x{args.side}, seed {args.seed}, depot {DEPOT}, MTSP with 3 UAVs; "
        f"builtin: median of {repeats}; OR-Tools: 1 run, time_limit {time_limit} s"
    )
    print(f"{'problem':<6} {'cells':>6}  {'solver':<13} {'time [s]':>9} {'length':>9}")
    for n in sizes:
        cells = random_cells(n, args.side, args.seed)
        for name, kwargs in variants:
            reps = repeats if name == "builtin" else 1
            t, tour = timed(lambda kw=kwargs, c=cells: solve_tsp(c, DEPOT, DEPOT, **kw), reps)
            length = route_length(tour, DEPOT, DEPOT)
            print(f"{'TSP':<6} {n:>6}  {name:<13} {t:>9.3f} {length:>9.1f}", flush=True)
        for name, kwargs in variants:
            reps = repeats if name == "builtin" else 1
            try:
                t, routes = timed(lambda kw=kwargs, c=cells: solve_mtsp(c, 3, DEPOT, **kw), reps)
            except RuntimeError:
                print(f"{'MTSP':<6} {n:>6}  {name:<13} {'-':>9} {'no solution':>11}", flush=True)
                continue
            longest = max(route_length(r, DEPOT, DEPOT) for r in routes)
            print(f"{'MTSP':<6} {n:>6}  {name:<13} {t:>9.3f} {longest:>9.1f}", flush=True)


if __name__ == "__main__":
    main()
