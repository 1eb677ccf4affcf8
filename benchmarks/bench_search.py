"""Throughput of the cooperative search env: env steps/s and agent-steps/s with random actions.

Measures the PettingZoo ParallelEnv (a batch of one, with dict observations and infos) and the
batched core (``SearchCore`` with many episodes stepped in one numpy call) for each merge
strategy, on 10x10/A=5 and 100x100/A=20 with unlimited range.

    python benchmarks/bench_search.py            # full table
    python benchmarks/bench_search.py --quick    # fewer steps
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from gymnasium.utils import seeding

from uavsurv_envs import search_v0
from uavsurv_envs.search import SearchConfig, SearchCore

MERGES = ("none", "bu", "avg", "wiog", "sdm")


def bench_parallel(kwargs: dict, seconds: float) -> float:
    env = search_v0.parallel_env(**kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    agents = env.possible_agents
    actions = rng.integers(0, 5, size=(4096, len(agents)))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for k in range(64):
            env.step({a: int(actions[(steps + k) % 4096, i]) for i, a in enumerate(agents)})
            if not env.agents:
                env.reset()
        steps += 64
    return steps / (time.perf_counter() - start)


def bench_core(kwargs: dict, n_envs: int, seconds: float) -> float:
    cfg = SearchConfig.create(**kwargs)
    core = SearchCore(cfg, n_envs)
    core.reset(np.arange(n_envs), [seeding.np_random(i)[0] for i in range(n_envs)])
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 5, size=(8, n_envs, cfg.n_uavs))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        core.step(actions[steps % 8])
        core.observations()
        steps += 1
    return steps * n_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter measurements")
    parser.add_argument("--batch", type=int, default=256, help="episodes in the batched core")
    args = parser.parse_args()
    seconds = 0.5 if args.quick else 2.0
    scenarios = [((10, 10), 5), ((100, 100), 20)]
    print(
        f"{'grid':>8} {'A':>3} {'merge':>5} | {'ParallelEnv':>22} | "
        f"{'core x' + str(args.batch):>22}"
    )
    print(
        f"{'':>8} {'':>3} {'':>5} | {'env st/s':>10} {'agent st/s':>11} | "
        f"{'env st/s':>10} {'agent st/s':>11}"
    )
    for grid, a in scenarios:
        batch = args.batch if grid[0] <= 20 else max(1, args.batch // 64)
        for merge in MERGES:
            kw = dict(
                grid_shape=grid,
                n_uavs=a,
                merge=merge,
                comm_range=math.inf,
                n_targets=0,
                max_cycles=10**9,
            )
            par = bench_parallel(kw, seconds)
            core = bench_core(kw, batch, seconds)
            print(
                f"{grid[0]}x{grid[1]:<4} {a:>3} {merge:>5} | {par:>10.0f} {par * a:>11.0f} | "
                f"{core:>10.0f} {core * a:>11.0f}   (core batch {batch})"
            )


if __name__ == "__main__":
    main()
