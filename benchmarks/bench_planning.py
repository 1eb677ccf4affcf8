"""Per-decision time of the planners, compiled against their references, and wall time and
quality of the TSP / MTSP solvers of ``baselines.planning``.

Decisions. Each planner (DCS, CCT, CDI, DDI, DCI) plays ``--episodes`` episodes of
Fig. 5.6's set-up (10 x 10, A = 4, r = 14, B = 1, all UAVs at the ground station) twice, as the
default policy (compiled kernels, memoised plans) and with ``reference=True`` (the plain numpy
implementation), episode by episode in turn so that both see the same machine load. The time
is the policy's CPU time (``reset`` with its initial plan, plus every ``act``) per UAV
decision; the ratio is reference / default, in the same run. Both must take the same
decisions: the episodes' search times are compared and a difference is reported. The default
policies memoise across episodes (as in an evaluation, where a fresh policy plays every
episode), so the first episode of each, which also loads the compiled code, is left out.

For 100, 400 and 1,600 distinct random cells of a 50 x 50 grid (fixed seed) it times

* ``solve_tsp(cells, (0, 0), (0, 0))``: a closed tour from the ground station at (0, 0), and
* ``solve_mtsp(cells, 3, (0, 0))``: three UAVs, routes from and back to (0, 0), min-max,

with the builtin solver (median of ``--repeats`` runs, each without the memo of the earlier
ones: ``baselines.planning.clear_memo``), OR-Tools as specified (first solution
``PATH_CHEAPEST_ARC``, guided local search for ``--time-limit`` seconds) and OR-Tools warm-started
from the builtin solution (``warm_start=True``). OR-Tools always uses its whole time limit, so it
is run once per case. The length column is the tour length (TSP) or the longest route (MTSP), in
cells, so quality can be compared; "no solution" means OR-Tools found none within the limit.

Run from the repository root::

    python -m benchmarks.bench_planning            # about 2 minutes
    python -m benchmarks.bench_planning --quick    # 5 episodes; 100 and 400 cells, 0.5 s limit
    python -m benchmarks.bench_planning --decisions-only --episodes 40
"""

from __future__ import annotations

import importlib.util
import statistics
import time
from collections.abc import Callable

import numpy as np

from baselines import make_policy
from baselines.planning import clear_memo, route_length, solve_mtsp, solve_tsp
from benchmarks import common
from uavsurv_envs import search_v0

DEPOT = (0, 0)
PLANNERS = ("DCS", "CCT", "CDI", "DDI", "DCI")
FIG5_6 = {"grid_shape": (10, 10), "n_uavs": 4, "comm_range": 14.0, "start": "ground_station"}


def policy_episode(name: str, seed: int, reference: bool) -> tuple[float, int, int]:
    """One episode of ``name`` on Fig. 5.6's set-up: (policy CPU seconds, UAV decisions,
    search time)."""
    kwargs = {"reference": True} if reference else {}
    policy = make_policy(name, **kwargs)
    env = search_v0.parallel_env(**policy.env_kwargs(FIG5_6))
    obs, infos = env.reset(seed=seed)
    t0 = time.process_time()
    policy.reset(env, seed=seed)
    cpu = time.process_time() - t0
    decisions = 0
    while env.agents:
        t0 = time.process_time()
        actions = policy.act(obs, infos)
        cpu += time.process_time() - t0
        decisions += len(actions)
        obs, _, _, _, infos = env.step(actions)
    return cpu, decisions, int(env.last_episode["search_time"])


def bench_decisions(episodes: int, seed: int) -> None:
    """The decision table (module docstring)."""
    print(
        f"Fig. 5.6 set-up (10x10, A=4, r=14), {episodes} episodes per planner and variant, "
        "interleaved; policy CPU time per UAV decision"
    )
    print(f"{'planner':<8} {'default [us]':>12} {'reference [us]':>15} {'ratio':>7}  decisions")
    for name in PLANNERS:
        policy_episode(name, seed, False)  # loads the compiled code; warms the memo
        totals = {False: [0.0, 0], True: [0.0, 0]}
        same = True
        for k in range(1, episodes + 1):
            times = {}
            for reference in (False, True):
                cpu, n, search_time = policy_episode(name, seed + k, reference)
                totals[reference][0] += cpu
                totals[reference][1] += n
                times[reference] = search_time
            same &= times[False] == times[True]
        fast = 1e6 * totals[False][0] / totals[False][1]
        ref = 1e6 * totals[True][0] / totals[True][1]
        verdict = "identical" if same else "DIFFERENT SEARCH TIMES"
        print(f"{name:<8} {fast:>12.1f} {ref:>15.1f} {ref / fast:>6.1f}x  {verdict}", flush=True)


def random_cells(n: int, side: int, seed: int) -> list[tuple[int, int]]:
    rng = np.random.default_rng(seed)
    flat = rng.choice(side * side, size=n, replace=False)
    return [(int(i // side), int(i % side)) for i in flat]


def timed(fn: Callable[[], object], repeats: int) -> tuple[float, object]:
    times, result = [], None
    for _ in range(repeats):
        clear_memo()  # time the solver, not the memo of an earlier run
        t0 = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main(argv: list[str] | None = None) -> None:
    parser = common.parser(__doc__, quick="100 and 400 cells, 0.5 s limit", seed=True)
    parser.add_argument("--time-limit", type=float, default=2.0, help="OR-Tools seconds")
    parser.add_argument("--repeats", type=int, default=3, help="builtin repeats (median)")
    parser.add_argument("--side", type=int, default=50, help="grid side length")
    parser.add_argument("--episodes", type=int, default=None, help="episodes per planner (20)")
    parser.add_argument("--decisions-only", action="store_true", help="skip the solver table")
    args = parser.parse_args(argv)
    if args.episodes is not None and args.episodes < 1:
        parser.error(f"--episodes must be >= 1, got {args.episodes}")
    bench_decisions(args.episodes or (5 if args.quick else 20), args.seed)
    if args.decisions_only:
        return
    print()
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
