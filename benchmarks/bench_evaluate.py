"""Episode throughput of the evaluation: one ParallelEnv per episode against the batched slots.

For the sweep policy on the thesis's chapter 4 set-up (10 x 10, p = 0.9, q = 0.2, A = 5, target
at (5, 6)) with every merge strategy at r = 6, and for DDI and DCS on the chapter 5 set-up, it
runs the same episodes (seeds 0 ... N-1) twice in this process:

* ``single``: :func:`baselines.evaluate.run_episode` one episode after another (a fresh
  ParallelEnv each), and
* ``batched``: :func:`baselines.evaluate.run_search_batch` (``--slots`` episodes stepped together
  on one :class:`uavsurv_envs.search.SearchEpisodeBatch`, what ``python -m baselines.evaluate``
  does),

checks that both give the same rows, and prints CPU seconds, env steps per CPU second and the
speed-up. CPU time (``time.process_time``) is reported because the machine may be shared.

Run from the repository root::

    python -m benchmarks.bench_evaluate            # about 1 minute
    python -m benchmarks.bench_evaluate --runs 10  # seconds
"""

from __future__ import annotations

import time

from baselines import evaluate as ev
from baselines import reproduce as rp
from benchmarks import common


def cases() -> list[tuple[str, ev.Setting]]:
    out = []
    for strategy, merge in rp.STRATEGIES.items():
        comm = 0.0 if merge == "none" else 6.0
        kw = {**rp.CH4_ENV, "n_uavs": 5, "merge": merge, "comm_range": comm}
        out.append((f"sweep {strategy} A=5 r=6", ev.Setting("sweep", kw)))
    for algo in ("DDI", "DCS"):
        kw = {**rp.CH5_ENV, "n_uavs": 3}
        out.append((f"{algo} A=3", ev.Setting(algo, kw, dict(rp.CH5_POLICY.get(algo, {})))))
    return out


def main() -> None:
    parser = common.parser(__doc__)
    parser.add_argument("--runs", type=int, default=60, help="episodes per case (60)")
    parser.add_argument("--slots", type=int, default=ev.BATCH_SLOTS, help="batch slots")
    args = parser.parse_args()
    seeds = list(range(args.runs))
    print(f"{args.runs} episodes per case, {args.slots} slots; CPU seconds, env steps per CPU-s")
    print(f"{'case':<22} {'steps':>7} {'single s':>9} {'batched s':>10} "
          f"{'single st/s':>12} {'batched st/s':>13} {'speed-up':>9}")  # fmt: skip
    for name, setting in cases():
        start = time.process_time()
        single = [
            ev.run_episode(setting.algo, setting.env_kwargs, s, policy_kwargs=setting.policy_kwargs)
            for s in seeds
        ]
        t_single = time.process_time() - start
        start = time.process_time()
        batched = [row for row, _ in ev.run_search_batch(setting, seeds, slots=args.slots)]
        t_batched = time.process_time() - start
        if batched != single:
            raise SystemExit(f"{name}: batched rows differ from single-episode rows")
        steps = sum(row["search_time"] for row in single)
        print(
            f"{name:<22} {steps:>7} {t_single:>9.2f} {t_batched:>10.2f} "
            f"{steps / t_single:>12,.0f} {steps / t_batched:>13,.0f} "
            f"{t_single / t_batched:>8.1f}x"
        )


if __name__ == "__main__":
    main()
