"""Scale-out of the evaluation: episodes/s with 1 and 2 workers on the local backend and on Ray,
and an estimate of ``reproduce all`` on a larger cluster from the measured per-episode costs.

    python -m benchmarks.bench_scaleout                 # measure here (the ray extra)
    python -m benchmarks.bench_scaleout --cores 64      # and estimate for 64 cores

The workload is a fixed mix of the reproduction's settings (chapter 4 sweeps with WIOG at
r = 6, chapter 5 planners, chapter 6 Algorithm 6), the same for every backend; every backend
gives the same rows (checked here). The estimate adds, per experiment of the reproduction, its
episodes' CPU time (``cpu_time_episodes_run_now`` in ``docs/figures/<name>.json``) divided by
``cores`` times the parallel efficiency measured here at 2 workers, the driver's serial share
per experiment (measured here: wall time minus CPU time over workers), and the mean cost of its
most expensive episode (a lower bound of an experiment's critical path).
"""

from __future__ import annotations

import glob
import json
import os
import time

from baselines.evaluation.backends import init_ray, run_episodes
from baselines.evaluation.runner import Setting
from benchmarks import common

WORKLOAD = [
    Setting("sweep", {"n_uavs": 4, "merge": "wiog", "comm_range": 6.0,
                      "target_cells": [(5, 6)]}, {}, "search"),
    Setting("DDI", {"n_uavs": 3, "start": "ground_station"}, {}, "search"),
    Setting("CCT", {"n_uavs": 3, "start": "ground_station"}, {}, "search"),
    Setting("quadtree-greedy", {"n_uavs": 3, "n_targets": 8}, {}, "observation"),
]  # fmt: skip


def measure(backend: str, jobs: int, runs: int) -> tuple[float, list]:
    start = time.perf_counter()
    rows = run_episodes(WORKLOAD, runs, seed=0, jobs=jobs, backend=backend)
    return time.perf_counter() - start, rows


def cpu_seconds(runs: int) -> float:
    """The workload's CPU time in one process (the sum a cluster shares out)."""
    start = time.process_time()
    run_episodes(WORKLOAD, runs, seed=0, jobs=1)
    return time.process_time() - start


def estimate(cores: int, efficiency: float, driver_share: float, folder: str) -> None:
    total_cpu = total = 0.0
    print(f"\nestimate of `reproduce all` on {cores} cores (efficiency {efficiency:.2f}, driver "
          f"{driver_share:.1f} s per experiment):")  # fmt: skip
    for path in sorted(glob.glob(os.path.join(folder, "*.json"))):
        data = json.load(open(path))
        if "summaries" not in data or "cpu_time_episodes_run_now" not in data:
            continue
        cpu = float(data["cpu_time_episodes_run_now"])
        longest = max((s.get("cpu_ms_per_episode", 0.0) for s in data["summaries"]), default=0.0)
        wall = cpu / (cores * efficiency) + driver_share + longest / 1000.0
        total_cpu += cpu
        total += wall
        print(f"  {data['name']:<20} {cpu:8.1f} CPU-s -> {wall:6.1f} s")
    print(f"  total: {total_cpu:.0f} CPU-s of episodes; about {total / 60:.1f} min on {cores} "
          f"cores (plus starting Ray once)")  # fmt: skip


def main() -> None:
    parser = common.parser(__doc__)
    parser.add_argument("--runs", type=int, default=60, help="episodes per setting (60)")
    parser.add_argument("--cores", type=int, default=64, help="cores of the estimate (64)")
    parser.add_argument("--figures", default="docs/figures", help="the reproduction's JSONs")
    args = parser.parse_args()
    episodes = args.runs * len(WORKLOAD)
    cpu = cpu_seconds(args.runs)
    print(f"workload: {len(WORKLOAD)} settings x {args.runs} runs = {episodes} episodes, "
          f"{cpu:.1f} CPU-s in one process ({episodes / cpu:.1f} episodes per CPU-s)")  # fmt: skip
    reference = None
    results = {}
    for backend in ("local", "ray"):
        for jobs in (1, 2):
            if backend == "ray":
                ray = init_ray(jobs, None)  # started outside the timing, as on a cluster
                measure("ray", jobs, max(2, args.runs // 10))  # warm the workers up
            wall, rows = measure(backend, jobs, args.runs)
            if backend == "ray":
                ray.shutdown()
            reference = reference or rows
            assert rows == reference, f"{backend} with {jobs} workers gave other rows"
            results[backend, jobs] = wall
            print(f"  {backend:<5} {jobs} worker(s): {wall:6.1f} s, {episodes / wall:6.1f} "
                  f"episodes/s, speed-up {results[backend, 1] / wall:.2f}")  # fmt: skip
    efficiency = results["ray", 1] / results["ray", 2] / 2
    driver_share = max(0.0, results["ray", 2] - cpu / 2)
    estimate(args.cores, efficiency, driver_share, args.figures)


if __name__ == "__main__":
    main()
