"""Throughput of the multi-scale observation env (``uavsurv/observation-v0``), against its peers.

Prints, all measured in the same run (random actions, resets included):

* the ParallelEnv's env steps/s for ε = 5, A = 3, B = 8 with the compiled kernel (the default)
  and the numpy reference, as a RATIO to MPE2 ``simple_spread_v3`` (N = 3) (the goal:
  >= 4x); rounds alternate between the envs and the median ratio is given;
* the observation vector env's agent-steps/s at 1,024 episodes with auto-reset, as a ratio to
  VMAS ``simple_spread`` (N = 3, 1,024 envs, torch CPU) when vmas is installed (goal 3: >= 1x);
* the first ``reset()`` + ``step()`` after import with a cold and a warm numba cache (fresh
  interpreters, a new ``NUMBA_CACHE_DIR``);
* the ParallelEnv and the batched core on the larger set-ups (ε = 7 and 8, A = 10, B = 100).

The peers come from the ``bench`` extra (mpe2==1.1.1, vmas==1.5.2). Run from the repository
root::

    python -m benchmarks.bench_observation            # about two minutes
    python -m benchmarks.bench_observation --quick    # about half a minute
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from gymnasium.utils import seeding

from benchmarks import common
from uavsurv_envs import observation_v0
from uavsurv_envs.multiscale import ObservationConfig, ObservationCore
from uavsurv_envs.vector import ObservationVectorEnv

THESIS = {"depth": 5, "n_uavs": 3, "n_targets": 8}
LARGE = (
    {"depth": 7, "n_uavs": 10, "n_targets": 100},
    {"depth": 8, "n_uavs": 10, "n_targets": 100},
)
MPE2_VERSION, VMAS_VERSION = "1.1.1", "1.5.2"


def parallel_rate(env, n_actions: int, seconds: float) -> float:
    """Env steps/s of a PettingZoo ParallelEnv with uniformly random actions (precomputed
    dicts, the same for every env measured) and resets when the episode ends."""
    env.reset(seed=0)
    agents = env.possible_agents
    rng = np.random.default_rng(0)
    actions = [
        dict(zip(agents, row.tolist(), strict=True))
        for row in rng.integers(0, n_actions, size=(4096, len(agents)))
    ]
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for act in actions[(steps % 4096) : (steps % 4096) + 256]:
            env.step(act)
            if not env.agents:
                env.reset()
        steps += 256
    return steps / (time.perf_counter() - start)


def mpe2_env(max_cycles: int):
    """MPE2 ``simple_spread_v3`` with N = 3, or None when mpe2 is not installed."""
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    return simple_spread_v3.parallel_env(N=3, max_cycles=max_cycles)


def vector_rate(n_envs: int, max_cycles: int, seconds: float, **kwargs) -> float:
    """Agent-steps/s of the observation vector env (auto-reset, observations and masks)."""
    venv = ObservationVectorEnv(n_envs=n_envs, seed=0, max_cycles=max_cycles, **kwargs)
    venv.reset()
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 14, size=(16, n_envs, venv.n_uavs))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        venv.step(actions[steps % 16])
        steps += 1
    return steps * n_envs * venv.n_uavs / (time.perf_counter() - start)


def vmas_rate(n_envs: int, max_steps: int, seconds: float, threads: int) -> float | None:
    """Agent-steps/s of VMAS ``simple_spread`` (N = 3, discrete actions, torch CPU with
    ``threads`` intra-op threads), reset when its episodes end; None without vmas."""
    try:
        import torch
        import vmas
    except ImportError:
        return None
    torch.set_num_threads(threads)
    env = vmas.make_env(
        "simple_spread", num_envs=n_envs, device="cpu", continuous_actions=False,
        max_steps=max_steps, n_agents=3, seed=0,
    )  # fmt: skip
    env.reset()
    gen = torch.Generator().manual_seed(0)
    actions = [[torch.randint(0, 5, (n_envs,), generator=gen) for _ in range(3)] for _ in range(16)]
    steps, start = 0, time.perf_counter()
    with torch.no_grad():
        while time.perf_counter() - start < seconds:
            _obs, _rews, dones, _info = env.step(actions[steps % 16])
            if bool(dones.any()):
                env.reset()
            steps += 1
    return steps * n_envs * 3 / (time.perf_counter() - start)


def core_rate(kwargs: dict, n_envs: int, seconds: float) -> float:
    """Env steps/s (summed over the batch) of the batched core, observations included."""
    core = ObservationCore(ObservationConfig.create(max_cycles=10**9, **kwargs), n_envs)
    core.reset(np.arange(n_envs), [seeding.np_random(i)[0] for i in range(n_envs)])
    actions = np.random.default_rng(0).integers(0, 14, size=(8, n_envs, kwargs["n_uavs"]))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        core.step(actions[steps % 8])
        core.observations()
        steps += 1
    return steps * n_envs / (time.perf_counter() - start)


FIRST_STEP = """
import json, time
t0, c0 = time.perf_counter(), time.process_time()
from uavsurv_envs import observation_v0
t1, c1 = time.perf_counter(), time.process_time()
env = observation_v0.parallel_env()
env.reset(seed=0)
env.step({a: 4 for a in env.agents})
t2, c2 = time.perf_counter(), time.process_time()
times = {"import": t1 - t0, "first": t2 - t1, "import_cpu": c1 - c0, "first_cpu": c2 - c1}
print(json.dumps(times))
"""


def first_step_times() -> dict[str, dict[str, float]]:
    """Import time and first reset()+step() in fresh interpreters, cold and warm cache (wall
    and CPU time: on shared cores the wall time also counts the other processes' share)."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold", "warm"):
            run = subprocess.run(
                [sys.executable, "-c", FIRST_STEP], env=env, capture_output=True, text=True,
                check=True,
            )  # fmt: skip
            out[label] = json.loads(run.stdout.strip().splitlines()[-1])
    return out


def report(title: str, rates: dict[str, list[float]], peer: str, fmt: str) -> None:
    """Print the median rate of each row and, when the peer ran, the median ratio to it."""
    print(title)
    base = rates.pop(peer)
    if base:
        print(f"  {peer:44s} {statistics.median(base):{fmt}}")
    for label, values in rates.items():
        line = f"  {label:44s} {statistics.median(values):{fmt}}"
        if base:
            ratios = [x / y for x, y in zip(values, base, strict=True)]
            rounds = ", ".join(f"{r:.2f}" for r in ratios)
            line += f"   {statistics.median(ratios):5.2f}x (rounds: {rounds})"
        print(line)
    if not base:
        print(f"  ({peer} is not installed: pip install -e .[bench] for the ratio)")


def main() -> None:
    parser = common.parser(__doc__, quick="short runs")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds per ratio")
    parser.add_argument("--max-cycles", type=int, default=100, help="episode length of all envs")
    parser.add_argument("--n-envs", type=int, default=1024, help="episodes of the vector envs")
    parser.add_argument(
        "--torch-threads", type=int, default=1,
        help="VMAS's torch threads (1: its best on 2 shared cores; 2 thrash under load)",
    )  # fmt: skip
    args = parser.parse_args()
    sec = 0.5 if args.quick else 2.0
    e, n = args.max_cycles, args.n_envs
    print(f"episodes of {e} steps; {args.rounds} alternating rounds of {sec} s per env")

    # Goal 2: the ParallelEnv against MPE2 simple_spread_v3 (N = 3).
    mpe = f"MPE2 {MPE2_VERSION} simple_spread_v3 N=3"
    peer = mpe2_env(e)
    rows: dict[str, list[float]] = {mpe: [], "kernel=numba": [], "kernel=numpy": []}
    for _ in range(args.rounds):
        if peer is not None:
            rows[mpe].append(parallel_rate(peer, 5, sec))
        for kernel in ("numba", "numpy"):
            env = observation_v0.parallel_env(kernel=kernel, max_cycles=e, **THESIS)
            rows[f"kernel={kernel}"].append(parallel_rate(env, 14, sec))
    report("\nParallelEnv eps=5 A=3 B=8, env steps/s", rows, mpe, ">12,.0f")

    # Goal 3: the observation vector env against VMAS simple_spread (N = 3).
    vmas = f"VMAS {VMAS_VERSION} simple_spread N=3, {args.torch_threads} torch thread(s)"
    vec: dict[str, list[float]] = {vmas: [], "kernel=numba": [], "kernel=numpy": []}
    for _ in range(args.rounds):
        rate = vmas_rate(n, e, sec, args.torch_threads)
        if rate is not None:
            vec[vmas].append(rate)
        for kernel in ("numba", "numpy"):
            vec[f"kernel={kernel}"].append(vector_rate(n, e, sec, kernel=kernel, **THESIS))
    title = f"\nObservationVectorEnv eps=5 A=3 B=8, {n:,} episodes, auto-reset, agent-steps/s"
    report(title, vec, vmas, ">12,.0f")

    # JIT cost for a user: fresh interpreters, cold then warm numba cache.
    print("\nFirst reset()+step() after import (fresh interpreter, default config)")
    for label, t in first_step_times().items():
        print(
            f"  {label} numba cache: import {t['import']:.2f} s (CPU {t['import_cpu']:.2f} s), "
            f"then first reset()+step() {t['first']:.2f} s (CPU {t['first_cpu']:.2f} s)"
        )

    print("\nLarger set-ups (kernel=numba), env steps/s")
    for kwargs in LARGE:
        label = "eps={depth} A={n_uavs} B={n_targets}".format(**kwargs)
        env = observation_v0.parallel_env(max_cycles=e, **kwargs)
        par = parallel_rate(env, 14, sec)
        core = core_rate(kwargs, 256, sec)
        print(f"  {label:20s} ParallelEnv {par:10,.0f}   core n_envs=256 {core:10,.0f}")


if __name__ == "__main__":
    main()
