"""Throughput of the cooperative search ParallelEnv as a ratio to MPE2's ``simple_spread_v3``.

Both are stepped in the same run, in alternating bursts (the ratio is taken over the same
stretch of the machine's load), in a Python loop with dict actions drawn uniformly at random
in advance, and reset when an episode ends (resets included). The search env: 10x10, A = 5,
n_targets = 1, every merge rule with unlimited range and BU with a limited range (r = 2, r = 2
with packet loss 0.2), with the compiled step (``kernel="numba"``, the default) and the numpy
reference (``kernel="numpy"``). The peer: MPE2 1.1.1 ``simple_spread_v3`` (N = 3, discrete
actions, ``max_cycles=25``) -- ``pip install -e ".[bench]"``.

Also printed: the time of the first ``reset()`` + ``step()`` after import in a fresh
interpreter, with a cold numba cache (an empty ``NUMBA_CACHE_DIR``) and a warm one.

    python -m benchmarks.bench_search              # ~1 minute
    python -m benchmarks.bench_search --seconds 1  # quicker, noisier
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from benchmarks import common
from uavsurv_envs import search_v0

BASE = {"grid_shape": (10, 10), "n_uavs": 5, "n_targets": 1}
CASES = [(f"{m}, unlimited", {"merge": m, "comm_range": math.inf})
         for m in ("bu", "none", "avg", "wiog", "sdm")] + [
    ("bu, r = 2", {"merge": "bu", "comm_range": 2.0}),
    ("avg, r = 2", {"merge": "avg", "comm_range": 2.0}),
    ("bu, r = 2, loss 0.2", {"merge": "bu", "comm_range": 2.0, "packet_loss": 0.2}),
    ("bu, gs topology, r = 3", {"merge": "bu", "comm_range": 3.0, "comm_topology": "both"}),
]  # fmt: skip

FIRST_STEP = """
import time
t0 = time.perf_counter()
from uavsurv_envs import search_v0
env = search_v0.parallel_env(grid_shape=(10, 10), n_uavs=5, kernel="{kernel}")
env.reset(seed=0)
env.step({{a: 0 for a in env.agents}})
print(time.perf_counter() - t0)
"""


class Runner:
    """A ParallelEnv stepped under random actions, resets included, in bursts."""

    def __init__(self, env, n_actions: int) -> None:
        self.env = env
        env.reset(seed=0)
        self.agents = list(env.possible_agents)
        self.table = np.random.default_rng(0).integers(0, n_actions, (4096, len(self.agents)))
        self.table = self.table.tolist()
        self.k = 0
        self.run(0.0)  # compiled code loaded, caches warm

    def run(self, seconds: float) -> tuple[int, float]:
        """Steps for about ``seconds``: ``(steps, elapsed)``."""
        env, agents, table = self.env, self.agents, self.table
        steps, start = 0, time.perf_counter()
        while True:
            for _ in range(32):
                row = table[self.k % 4096]
                self.k += 1
                env.step({a: row[i] for i, a in enumerate(agents)})
                if not env.agents:
                    env.reset()
            steps += 32
            elapsed = time.perf_counter() - start
            if elapsed >= seconds:
                return steps, elapsed


def mpe2_env():
    try:
        from mpe2 import simple_spread_v3
    except ImportError:
        return None
    return simple_spread_v3.parallel_env(N=3, max_cycles=25)


def interleaved(a: Runner, b: Runner, seconds: float, rounds: int = 8) -> tuple[float, float]:
    """Steps/s of ``a`` and ``b`` measured in alternating bursts (the machine's load drifts
    alike for both)."""
    totals = np.zeros((2, 2))
    for _ in range(rounds):
        for k, runner in enumerate((a, b)):
            totals[k] += runner.run(seconds / rounds)
    return totals[0, 0] / totals[0, 1], totals[1, 0] / totals[1, 1]


def first_step(kernel: str, cache_dir: str) -> float:
    """Seconds from a fresh interpreter's import to the end of its first reset() + step()."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run([sys.executable, "-c", FIRST_STEP.format(kernel=kernel)], env=env,
                         capture_output=True, text=True, check=True)  # fmt: skip
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = common.parser(__doc__, seconds=3.0)
    parser.add_argument("--no-jit", action="store_true", help="skip the first-step timings")
    args = parser.parse_args()
    peer_env = mpe2_env()
    if peer_env is None:
        print("MPE2 not installed (pip install -e '.[bench]'): absolute figures only")
    peer = Runner(peer_env, 5) if peer_env is not None else None
    header = (f"{'search 10x10, A = 5':<26} {'kernel':<6} {'env steps/s':>12} "
              f"{'MPE2 steps/s':>13} {'x MPE2':>7}")  # fmt: skip
    print(header)
    print("-" * len(header))
    for label, kw in CASES:
        for kernel in ("numba", "numpy"):
            ours = Runner(search_v0.parallel_env(kernel=kernel, **BASE, **kw), 5)
            if peer is None:
                print(f"{label:<26} {kernel:<6} {ours.run(args.seconds)[0] / args.seconds:>12,.0f}")
                continue
            rate, peer_rate = interleaved(ours, peer, 2 * args.seconds)
            print(f"{label:<26} {kernel:<6} {rate:>12,.0f} {peer_rate:>13,.0f} "
                  f"{rate / peer_rate:>7.2f}")  # fmt: skip
    if not args.no_jit:
        with tempfile.TemporaryDirectory() as cache:
            cold = first_step("numba", cache)
            warm = first_step("numba", cache)
        ref = first_step("numpy", tempfile.gettempdir())
        print(f"first reset() + step() after import: numba cold cache {cold:.2f} s, "
              f"warm cache {warm:.2f} s; numpy reference {ref:.2f} s")  # fmt: skip


if __name__ == "__main__":
    main()
