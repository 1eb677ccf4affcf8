"""Large teams and areas: env steps/s and peak memory of the search env's batched core.

Each figure is measured in a fresh interpreter (``SearchCore`` with one episode, random
actions, ``n_targets=0`` so the episode never ends, ``max_cycles`` past the run): steps/s of
``core.step`` alone, of ``core.step`` + ``core.observations()`` (what an agent sees), for the
goals also of the ParallelEnv's ``step`` (the observation and info dicts too; column env/s),
and the peak resident memory of that process during the core run (``resource.getrusage``,
``ru_maxrss``) beside the same interpreter's after import and set-up, so the difference is
what the run itself needed. Printed:

* the goals: 100x100, A = 20, r = 10 (BU); 100x100, A = 100, r = 10, BU;
* the cost curve over A = 5, 10, 20, 50, 100, 200 (100x100, r = 10, BU);
* the cost curve over grid sizes 10^2, 20^2, 50^2, 100^2, 200^2 (A = 20, r = 10, BU).

    python -m benchmarks.bench_scale              # a few minutes
    python -m benchmarks.bench_scale --seconds 1  # quicker
    python -m benchmarks.bench_scale --kernel numpy
"""

from __future__ import annotations

import json
import subprocess
import sys

from benchmarks import common

CHILD = """
import json, resource, sys, time
import numpy as np
from gymnasium.utils import seeding
from uavsurv_envs.search import SearchConfig, SearchCore
kw, seconds, with_env = json.loads(sys.argv[1]), float(sys.argv[2]), sys.argv[3] == "1"
cfg = SearchConfig.create(n_targets=0, max_cycles=10**9, **kw)
core = SearchCore(cfg, 1)
core.reset([0], [seeding.np_random(0)[0]])
actions = np.random.default_rng(0).integers(0, 5, size=(64, 1, cfg.n_uavs))
core.step(actions[0]); core.observations()  # compiled code loaded
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
rates = []
for with_obs in (False, True):
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        core.step(actions[steps % 64])
        if with_obs:
            core.observations()
        steps += 1
    rates.append(steps / (time.perf_counter() - start))
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
env = None
if with_env:  # the ParallelEnv: observation and info dicts too (measured after the peak)
    from uavsurv_envs import search_v0
    env = search_v0.parallel_env(n_targets=0, max_cycles=10**9, **kw)
    env.reset(seed=0)
    names = env.possible_agents
    acts = [dict(zip(names, row.tolist())) for row in actions[:, 0]]
    env.step(acts[0])
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        env.step(acts[steps % 64])
        steps += 1
    rates.append(steps / (time.perf_counter() - start))
print(json.dumps({"step": rates[0], "rate": rates[1], "env": rates[-1] if env else None,
                  "peak_mib": peak / 1024, "base_mib": base / 1024}))
"""


def measure(kw: dict, seconds: float, with_env: bool = False) -> dict:
    args = [sys.executable, "-c", CHILD, json.dumps(kw), str(seconds), str(int(with_env))]
    out = subprocess.run(args, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def row(label: str, kw: dict, seconds: float, goal: str = "", with_env: bool = False) -> None:
    m = measure(kw, seconds, with_env)
    env = f"{m['env']:>9,.0f}" if m["env"] is not None else f"{'':>9}"
    print(f"{label:<30} {m['step']:>9,.0f} {m['rate']:>9,.0f} {env} {m['peak_mib']:>9.0f} "
          f"{m['peak_mib'] - m['base_mib']:>8.0f}  {goal}")  # fmt: skip


def main() -> None:
    parser = common.parser(__doc__, seconds=3.0)
    parser.add_argument("--kernel", choices=("numba", "numpy"), default="numba")
    args = parser.parse_args()
    base = {"merge": "bu", "comm_range": 10.0, "kernel": args.kernel}
    print(f"{'setting (' + args.kernel + ')':<30} {'step/s':>9} {'+obs/s':>9} {'env/s':>9} "
          f"{'peak MiB':>9} {'run MiB':>8}  goal")  # fmt: skip
    row("100x100, A = 20, r = 10", {**base, "grid_shape": (100, 100), "n_uavs": 20},
        args.seconds, ">= 2,000 steps/s", with_env=True)  # fmt: skip
    row("100x100, A = 100, r = 10, BU", {**base, "grid_shape": (100, 100), "n_uavs": 100},
        args.seconds, ">= 100 steps/s, peak < 1 GiB", with_env=True)  # fmt: skip
    print("cost over A (100x100, r = 10, BU)")
    for a in (5, 10, 20, 50, 100, 200):
        row(f"  A = {a}", {**base, "grid_shape": (100, 100), "n_uavs": a}, args.seconds)
    print("cost over the grid (A = 20, r = 10, BU)")
    for side in (10, 20, 50, 100, 200):
        row(f"  {side}x{side}", {**base, "grid_shape": (side, side), "n_uavs": 20}, args.seconds)


if __name__ == "__main__":
    main()
