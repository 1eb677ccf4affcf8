"""Estimate of ``make reproduce`` (``baselines.reproduce all --jobs 2``) from reduced runs.

Runs every experiment of ``all`` (or those named) in one process with ``--jobs 1`` at
``--runs`` runs per setting for chapters 4-5 and ``--runs-ch6`` for chapter 6, in the order of
``all`` (so that settings shared between experiments are reused as in the real run), and
prints per experiment the CPU time of its episodes run now (as the reproduction reports it),
the scripted policies' share of it (``act`` only, timed with ``time.process_time``, whose
calls add about 1 us per step), and that CPU time scaled to the default N (1000, 100). The
total divided by the two workers is the ideal wall time; process start-up, the figures and
numba's first compilation (cached afterwards) come on top. Under other load the CPU times are
inflated too: the figure is an upper bound for an idle machine only if the load was similar.

    python -m benchmarks.estimate_reproduce                 # about 5 minutes
    python -m benchmarks.estimate_reproduce fig5_6 --runs 50
"""

from __future__ import annotations

import time
from typing import Any

from baselines.evaluation import runner
from baselines.reproduce import GROUPS, run_experiment
from benchmarks import common

POLICY_CPU = [0.0]


def _timed_act(act: Any) -> Any:
    """``_SearchEpisode.act`` adding its CPU time to :data:`POLICY_CPU`."""

    def wrapper(self: Any) -> Any:
        t0 = time.process_time()
        actions = act(self)
        POLICY_CPU[0] += time.process_time() - t0
        return actions

    return wrapper


def main(argv: list[str] | None = None) -> None:
    parser = common.parser(__doc__)
    parser.add_argument("experiments", nargs="*", help="default: every experiment of 'all'")
    parser.add_argument("--runs", type=int, default=20, help="runs per setting, chapters 4-5")
    parser.add_argument("--runs-ch6", type=int, default=5, help="runs per setting, chapter 6")
    parser.add_argument("--out", default="/tmp/estimate_reproduce", help="output folder")
    args = parser.parse_args(argv)
    if args.runs < 1 or args.runs_ch6 < 1:
        parser.error("--runs and --runs-ch6 must be >= 1")
    names = args.experiments or GROUPS["all"]
    unknown = [n for n in names if n not in GROUPS["all"]]
    if unknown:
        parser.error(f"unknown experiments {unknown}; choose from {GROUPS['all']}")
    runner._SearchEpisode.act = _timed_act(runner._SearchEpisode.act)
    total = 0.0
    print(f"{'experiment':<20} {'runs':>5} {'CPU now [s]':>12} {'policies [s]':>13} "
          f"{'at default N [CPU-s]':>21}")  # fmt: skip
    for name in names:
        ch6 = name in GROUPS["ch6"]
        runs, full = (args.runs_ch6, 100) if ch6 else (args.runs, 1000)
        POLICY_CPU[0] = 0.0
        result = run_experiment(name, runs=runs, jobs=1, out_dir=args.out, progress=False)
        now = float(result.get("cpu_time_episodes_run_now", result["cpu_time_episodes"]))
        scaled = now * full / runs
        total += scaled
        print(
            f"{name:<20} {runs:>5} {now:>12.2f} {POLICY_CPU[0]:>13.2f} {scaled:>21.1f}", flush=True
        )
    print(
        f"total {total:.0f} CPU-s at the default N; with 2 workers {total / 2:.0f} s "
        f"= {total / 120:.1f} min of wall time (ideal)"
    )


if __name__ == "__main__":
    main()
