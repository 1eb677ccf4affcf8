"""Reproduction of the thesis's experiments of chapters 4, 5 and 6 (the command).

Run from the repository root::

    python -m baselines.reproduce table4_2 --jobs 2            # N = 1000 runs per setting
    python -m baselines.reproduce fig5_6 --runs 200 --jobs 2 --out /tmp/figures
    python -m baselines.reproduce ch4                          # all of chapter 4
    python -m baselines.reproduce all                          # everything, in sequence
    python -m baselines.reproduce all beyond --seed 0 100000 --out docs/figures   # make reproduce
    python -m baselines.reproduce all --backend ray --ray-address auto   # on a Ray cluster

Each experiment runs ``--runs`` episodes per setting (default 1000 for chapters 4-5, 100 for
chapter 6, 200 beyond the thesis); episode ``i`` of every setting uses seed ``seed + i`` (common
random numbers across settings, results independent of ``--jobs``). ``--seed`` takes several
first seeds: every experiment then runs on each seed set in turn; the sets must be disjoint
(refused otherwise). The docs check every result on two sets, seeds 0 ... N - 1 and
:data:`SECOND_SEED` = 100000 ... 100000 + N - 1. An experiment prints its table and its wall
time and writes into ``--out`` (default :data:`DEFAULT_OUT`, ``results/reproduction`` under the
current folder; the committed figures only when asked, ``--out docs/figures``, as ``make
reproduce`` does), each file atomically, under the stem ``<name>`` for seed 0 and
``<name>_seed<seed>`` for any other (two seed sets never overwrite each other): ``.png`` (the
figure), ``.csv`` (one row per setting: its parameters and T, its 95% CI, e, FDR, ...),
``.json`` (the summaries, the set-up, the wall time) and ``.md`` (the table in Markdown); with
``--save-runs`` also ``_runs.csv.gz``, every episode's row. Within one process
and seed set, settings shared by several experiments (e.g. Table 4.2's r = 14 and Fig. 4.7's
r = ∞, identical on a 10 x 10 grid) are run once.

Set-ups (the thesis's, section by section; our readings are marked *)

Chapter 4 (section 4.4): 10 x 10 cells, one stationary target at (6, 7) 1-based = (5, 6)
0-based, UAVs start at random cells, sweep mobility (the ``sweep`` policy: the lawnmower with
the random initial leg of section 5.4.1*), p = 0.9, q = 0.2, θ+ = 0.99, w = 0.7 (WIOG).
Strategies: UC = ``merge="none"``, BU = ``"bu"``, AVG = ``"avg"``, WIOG = ``"wiog"``, SDS =
``"sdm"``; AVG and WIOG with Eq. 4.4 as printed (``avg_unvisited="literal"``, the env's
default). UC does not communicate, so it is run once per team size and shown for every r.

* ``fig4_5`` / ``fig4_6``: T and e against q = 0.05 ... 0.45* (step 0.05), A = 2 / 5, r = ∞.
* ``fig4_7``: T and e against A = 1 ... 5, q = 0.2, r = ∞ (with one UAV every strategy is UC,
  so A = 1 is run once).
* ``fig4_8`` / ``fig4_9``: T and e against r = 0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 14*, A = 2 / 5.
* ``table4_2``: percent gain over UC, ((T_UC - T) / T_UC) * 100, r = 2, 6, 14, A = 2 ... 5.
* ``table4_2_outdated``: Table 4.2's AVG and WIOG under both readings of who merges
  (``merge_receivers="all"``, the default, and ``"outdated"``, section 4.3.1).
* ``table4_2_unvisited``: Table 4.2's AVG and WIOG under both readings of unvisited cells
  (``avg_unvisited="literal"``, Eq. 4.4 as printed and the default, and ``"ignore"``).
* ``fig4_9_unvisited``: Fig. 4.9's AVG and WIOG (A = 5) under the same two readings.
* ``table4_2_premerge`` (a diagnostic of ours): AVG and WIOG at r = 14 when the threshold is
  also checked on each UAV's own map right after its Bayes update, before the merge.

Chapter 5 (section 5.4.1): 10 x 10 cells, targets uniformly random, all UAVs and the ground
station start at (1, 1) 1-based = (0, 0), r = 14 (unlimited on 10 x 10), B = 1, M = 1,
θ− = 0.5, p = 0.9, q = 0.2, θ+ = 0.99, built-in TSP/MTSP solver, unless the figure varies them.
US, CS and DCS also start at the ground station.

* ``fig5_4``: T and e against A = 2 ... 5 for CCT with M = 1, 2, 3 and CDI, DDI with
  θ− = 0.5, 0.1111.
* ``fig5_5``: T against r = 0, 1, 2, 3, 4, 6, 8, 10, 12, 14* for CCT, CDI, DDI, DCI, A = 2.
* ``fig5_6``: T and e against A = 2 ... 5 for US, CS, DCS, CCT, CDI, DDI.
* ``fig5_6_simultaneous``: Fig. 5.6's CS, DCS, CCT, CDI, DDI under both readings of
  simultaneous observations (``merge_simultaneous="fuse"``, the default, and
  ``"lowest_index"``: Eq. 4.3's tie to the lowest index, nothing fused).
* ``fig5_7``: the standard deviation over cells of the number of observations per cell (all
  UAVs) over E = 140 steps, A = 3, B = 0, for CCT, CDI, DDI, DCS: the mean over the runs* (the
  thesis shows a single run; run 0 is drawn too).
* ``fig5_8``: T and e against the grid, 4 x 4 ... 20 x 20 (step 2), A = 3, for CCT, CDI, DDI,
  with unlimited communication* (the caption's r = 14 is unlimited only up to 10 x 10; the
  section assumes full communication).
* ``fig5_9``: T, e and FDR for CCT, CDI, DDI against A = 2 ... 5 with B = 3, and against
  B = 1 ... 5* with A = 3.
* ``fig5_10``: T, e and FDR of DDI against r = 0, 1, 2, 3, 4, 6, 8, 10, 14*, B = 3, for
  A = 2 ... 5* (the caption gives no A).

Chapter 6 (section 6.3): 4096 m x 4096 m, E = 1000, ε = 5, A = 3, B = 8, α = 0.5, Algorithm 6
(``quadtree-greedy``), 100 runs per setting.

* ``fig6_4``: observations of each target by depth, α = 0.9 and 0.1.
* ``fig6_5``: the paths of one run (α = 0.5 and 0.1*) and which UAVs reach the leaves early.
* ``fig6_6``: g against A/B for α = 0.1, 0.5, 0.9 (A = 1, 3, 5, 10; B = 10, 20, 40, 100*).
* ``fig6_7``: g against ε = 1 ... 7 for α = 0.1, 0.5, 0.9, 1.
* ``fig6_8``: g_t over time, start at the root or at random leaves.
* ``fig6_9``: g and C against the measurement noise u = 0 ... 1e5.

Beyond the thesis (group ``beyond``, docs/beyond.md, :mod:`baselines.reproduction.beyond`):
``beyond_failures``, ``beyond_flight_time``, ``beyond_no_fly``, ``beyond_delay`` (the latter
with BU and with SDM merging).

Each experiment is described as data in :mod:`baselines.reproduction` (``ch4``, ``ch5``,
``ch6``, ``beyond``): its settings, its sweep and its figure. From Python, an experiment's sweep
and the chapter's env arguments can be overridden for a quick look::

    from .reproduce import run_experiment
    run_experiment("table4_2", runs=50, sweep={"team": (2, 3)}, out_dir="/tmp/figures")
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from collections.abc import Sequence
from typing import Any

from .reproduction import beyond, ch4, ch5, ch6
from .reproduction.ch4 import CH4_ENV, STRATEGIES, THESIS_TABLE4_2, plot_table4_2
from .reproduction.ch5 import CH5_ENV, CH5_POLICY
from .reproduction.ch6 import CH6_ENV
from .reproduction.common import DEFAULT_OUT, Experiment, clear_cache

__all__ = [
    "CH4_ENV",
    "CH5_ENV",
    "CH5_POLICY",
    "CH6_ENV",
    "DEFAULT_OUT",
    "EXPERIMENTS",
    "GROUPS",
    "SECOND_SEED",
    "STRATEGIES",
    "THESIS_TABLE4_2",
    "Experiment",
    "clear_cache",
    "main",
    "overlapping_seed_sets",
    "plot_table4_2",
    "run_experiment",
]

#: The first seed of the second, disjoint seed set on which every result of the docs is
#: checked (``--seed 0 100000``; outputs ``<name>_seed100000.*``).
SECOND_SEED = 100_000


CH4, CH5, CH6 = ch4.EXPERIMENTS, ch5.EXPERIMENTS, ch6.EXPERIMENTS
#: Every experiment by name.
BEYOND = beyond.EXPERIMENTS
EXPERIMENTS: dict[str, Experiment] = {**CH4, **CH5, **CH6, **BEYOND}
#: ``all`` is the thesis's (chapters 4-6); ``beyond`` the missions beyond it (docs/beyond.md).
GROUPS = {"ch4": list(CH4), "ch5": list(CH5), "ch6": list(CH6), "all": [*CH4, *CH5, *CH6],
          "beyond": list(BEYOND)}  # fmt: skip


def run_experiment(name: str, runs: int | None = None, **kwargs: Any) -> dict[str, Any]:
    """Run the experiment ``name`` (see :data:`EXPERIMENTS`); ``runs=None`` is its default
    (1000 for chapters 4-5, 100 for chapter 6). Other arguments: ``jobs``, ``seed``,
    ``out_dir``, ``progress``, ``save_runs``, ``sweep`` (overrides of the swept values) and
    ``env`` (overrides of the chapter's env arguments), see :class:`Experiment`.

    Raises:
        ValueError: unknown name or sweep key.
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; available: {sorted(EXPERIMENTS)}")
    return EXPERIMENTS[name](runs, **kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m baselines.reproduce`` (see the module docstring)."""
    choices = sorted(EXPERIMENTS) + sorted(GROUPS)
    parser = argparse.ArgumentParser(
        prog="python -m baselines.reproduce",
        description="Regenerate the thesis's tables and figures (data, PNG, Markdown table).",
        epilog="Experiments: " + "; ".join(f"{n}: {e.description}" for n, e in EXPERIMENTS.items()),
    )
    parser.add_argument("experiments", nargs="+", metavar="EXPERIMENT", help=", ".join(choices))
    parser.add_argument("--runs", type=int, default=None, help="runs per setting (1000 / 100)")
    parser.add_argument(
        "--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (2)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        nargs="+",
        default=[0],
        help="seed of the first run (0); several: every experiment on each seed set in turn "
        f"(the two sets of the docs: --seed 0 {SECOND_SEED})",
    )
    parser.add_argument(
        "--out",
        default=DEFAULT_OUT,
        help=f"output folder, relative to the current folder (default {DEFAULT_OUT}); the "
        "committed figures only when asked: --out docs/figures (make reproduce)",
    )
    parser.add_argument("--save-runs", action="store_true", help="also <name>_runs.csv.gz")
    parser.add_argument(
        "--backend", choices=("local", "ray"), default="local", help="local processes or Ray tasks"
    )
    parser.add_argument(
        "--ray-address", default=None, help="join a Ray cluster ('auto' or host:port)"
    )
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    args = parser.parse_args(argv)
    names: list[str] = []
    for item in args.experiments:
        if item not in EXPERIMENTS and item not in GROUPS:
            parser.error(f"unknown experiment {item!r}; choose from {', '.join(choices)}")
        names.extend(n for n in GROUPS.get(item, [item]) if n not in names)
    if (args.runs is not None and args.runs < 1) or args.jobs < 1:
        parser.error("--runs and --jobs must be >= 1")
    overlap = overlapping_seed_sets(args.seed, [args.runs or EXPERIMENTS[n].default_runs
                                                for n in names])  # fmt: skip
    if overlap:
        parser.error(overlap)
    if args.ray_address is not None and args.backend != "ray":
        parser.error("--ray-address needs --backend ray")
    ray = _start_ray(parser, args) if args.backend == "ray" else None
    total = time.perf_counter()
    try:
        for seed in args.seed:
            start = time.perf_counter()
            for name in names:
                run_experiment(
                    name,
                    args.runs,
                    jobs=args.jobs,
                    seed=seed,
                    out_dir=args.out,
                    progress=args.progress and sys.stderr.isatty(),
                    save_runs=args.save_runs,
                    backend=args.backend,
                    ray_address=args.ray_address,
                )
            clear_cache()  # settings are shared within a seed set only
            if len(args.seed) > 1:
                print(f"\nseed set {seed}: wall time {time.perf_counter() - start:.1f} s")
    finally:
        if ray is not None:
            ray.shutdown()
    if len(names) * len(args.seed) > 1:
        print(
            f"\n{len(names)} experiments on {len(args.seed)} seed set(s), total wall time "
            f"{time.perf_counter() - total:.1f} s"
        )
    return 0


def overlapping_seed_sets(seeds: Sequence[int], runs: Sequence[int]) -> str | None:
    """Why the seed sets ``[seed, seed + max(runs))`` of ``seeds`` are not disjoint (a message),
    or ``None`` when they are: a second set must not repeat an episode of the first."""
    most = max(runs, default=1)
    spans = sorted((seed, seed + most) for seed in seeds)
    for (a, end_a), (b, _) in itertools.pairwise(spans):
        if b < end_a:
            return (
                f"--seed {a} and {b} overlap: with {most} runs per setting the set of {a} "
                f"covers seeds {a} ... {end_a - 1}"
            )
    return None


def _start_ray(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Any:
    """One Ray session for all the experiments (a local Ray of ``--jobs`` CPUs, or the
    cluster at ``--ray-address``), so that Ray is not started again for each."""
    from .evaluation.backends import RayUnavailable, init_ray

    try:
        return init_ray(args.jobs, args.ray_address)
    except ValueError as exc:
        parser.error(str(exc))
    except RayUnavailable as exc:  # an unreachable cluster: one line, as the evaluation's
        print(f"{parser.prog}: error: {exc}", file=sys.stderr)
        raise SystemExit(1) from None


if __name__ == "__main__":
    raise SystemExit(main())
