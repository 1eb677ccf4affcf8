"""Throughput of the multi-scale observation env (``uavsurv/observation-v0``).

Prints env steps/s and agent-steps/s for the ParallelEnv (a batch of one, uniformly random
actions over the 14 moves, unavailable ones keep the UAV in place) and for the batched core
(``ObservationCore`` with ``--n-envs`` episodes stepped at once), for ε = 5, A = 3, B = 8 and
ε = 7, A = 10, B = 100 (plus ε = 8, the 21,845-node tree).

Run from the repository root::

    python benchmarks/bench_observation.py            # about a minute
    python benchmarks/bench_observation.py --quick    # a few seconds
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from uavsurv_envs import observation_v0
from uavsurv_envs.multiscale import ObservationConfig, ObservationCore

SETTINGS = (
    {"depth": 5, "n_uavs": 3, "n_targets": 8},
    {"depth": 7, "n_uavs": 10, "n_targets": 100},
    {"depth": 8, "n_uavs": 10, "n_targets": 100},
)


def bench_parallel(kwargs: dict, steps: int) -> float:
    """Env steps per second of the ParallelEnv (resets excluded from the timing)."""
    env = observation_v0.parallel_env(max_cycles=steps, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = [
        dict(zip(env.possible_agents, row.tolist(), strict=True))
        for row in rng.integers(0, 14, size=(steps, len(env.possible_agents)))
    ]
    start = time.perf_counter()
    for act in actions:
        env.step(act)
    return steps / (time.perf_counter() - start)


def bench_core(kwargs: dict, steps: int, n_envs: int) -> float:
    """Env steps per second (summed over the batch) of the core, observations included."""
    core = ObservationCore(ObservationConfig.create(max_cycles=steps, **kwargs), n_envs)
    core.reset(np.arange(n_envs), [np.random.default_rng(i) for i in range(n_envs)])
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 14, size=(steps, n_envs, kwargs["n_uavs"]))
    start = time.perf_counter()
    for act in actions:
        core.step(act)
        core.observations()
    return steps * n_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="short runs")
    parser.add_argument("--n-envs", type=int, default=256, help="batch size of the core")
    args = parser.parse_args()
    scale = 0.1 if args.quick else 1.0
    print(f"{'setting':32s} {'mode':22s} {'env steps/s':>12s} {'agent-steps/s':>14s}")
    for kwargs in SETTINGS:
        label = "eps={depth} A={n_uavs} B={n_targets}".format(**kwargs)
        big = kwargs["n_targets"] > 10
        par = bench_parallel(kwargs, int((4000 if big else 20000) * scale))
        core = bench_core(kwargs, int((40 if big else 200) * scale) or 1, args.n_envs)
        a = kwargs["n_uavs"]
        print(f"{label:32s} {'ParallelEnv':22s} {par:12,.0f} {par * a:14,.0f}")
        print(f"{label:32s} {f'core n_envs={args.n_envs}':22s} {core:12,.0f} {core * a:14,.0f}")


if __name__ == "__main__":
    main()
