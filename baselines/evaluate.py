"""Evaluate and compare policies on the uavsurv environments (the project's main command).

Run from the repository root::

    python -m baselines.evaluate                       # default comparison, < 1 min on 2 cores
    python -m baselines.evaluate --algos US CS DDI --n-uavs 2-5 --runs 1000 --jobs 2
    python -m baselines.evaluate --algos 'CCT[M=2]' 'DDI[theta_minus=0.1111]' DDI --reference DDI
    python -m baselines.evaluate --algos sweep --merge avg --comm-range 6 --start random
    python -m baselines.evaluate --env observation --algos quadtree-greedy,quadtree-random

or from Python::

    from .evaluate import evaluate
    summary = evaluate("DDI", {"n_uavs": 3}, runs=200, seed=0, jobs=2)
    summary["mean_time"], summary["time_ci95"], summary["error_rate"], summary["fdr"]

Algorithms (``--algos``)
    Names accepted by :func:`baselines.make_policy` (``random``, ``sweep``, ``US``, ``CS``,
    ``CCT``, ``CDI``, ``DDI``, ``DCI``, ``DCS``, the observation env's ``quadtree-*`` and
    ``static-root``, and learned models ``ppo:PATH``), each optionally followed by keyword
    arguments of the policy in brackets: ``CCT[M=2]``, ``DDI[theta_minus=0.1111,solver=ortools]``.
    Values are read as Python literals where possible (``2``, ``0.1111``, ``True``, ``None``,
    ``inf``), else as strings. Several items may be given, separated by spaces or commas (commas
    inside brackets separate keyword arguments); the same algorithm may appear with different
    arguments. Quote bracketed items in the shell. The item as written is the algorithm's label
    in the table, the CSV and the plot. ``--theta-minus`` and ``--solver`` apply to every listed
    algorithm that takes that argument; a value in brackets takes precedence.

Environment settings
    Only the options given on the command line are passed to the environment, the rest keep the
    environment's defaults, with one exception: the search env's ``start`` defaults to
    ``"ground_station"`` here (the chapter-5 set-up, which the planners CCT/CDI/DDI/DCI need).
    Each algorithm then adds the settings it requires (``policy.env_kwargs``, e.g.
    ``merge="none"`` for US). An option given explicitly that contradicts a requirement (e.g.
    ``--merge avg`` with ``US``) is an error, reported before any episode runs, like unknown
    names, bad policy arguments and invalid environment values. ``--env-kwargs`` takes a JSON
    object of further environment arguments (``'{"target_cells": [[5, 6]], "wiog_weight": 0.7}'``).

Runs and determinism
    Episode ``i`` (``0 <= i < runs``) uses seed ``seed + i`` for ``env.reset`` and
    ``policy.reset``, for every algorithm and team size (common random numbers: the same target
    layouts for every algorithm). Episodes are spread over ``--jobs`` local processes in chunks;
    rows are collected and ordered by setting and run index, so every number is the same whatever
    ``--jobs`` is (except with ``solver=ortools``, whose search stops on wall-clock time).

Outputs (in ``--out``, default ``results/``, file stem ``--name``, default ``evaluate``)
    ``<name>.csv``: one row per episode (label, team size, run, seed and the env's episode
    metrics); ``<name>.json``: the summaries and the command's settings; ``<name>.png``: mean
    search time T with 95% confidence intervals and the error rate e per algorithm against the
    team size (search env) or g, Υ, Ψ, C (observation env). The table printed shows, per
    algorithm and team size A, T ± its 95% CI (Student t), e, FDR, the percent gain over the
    reference algorithm ``((T_ref - T) / T_ref) * 100`` (Table 4.2), the share of truncated
    episodes and the TSP/MTSP solver.

Metrics (search env, thesis section 5.4.1, from ``infos[agent]["episode"]``)
    T is the episode's ``search_time``, averaged over all runs (a truncated run counts with
    ``max_cycles``; ``truncated_rate`` says how often that happened). e is the share of runs
    with ``error`` (a declared cell is empty), FDR the mean of ``fdr`` (false declarations / B).
"""

from __future__ import annotations

from .evaluation.api import check_setting, evaluate, evaluate_settings
from .evaluation.backends import run_episodes
from .evaluation.cli import (
    DEFAULT_OBSERVATION_ALGOS,
    DEFAULT_SEARCH_ALGOS,
    build_parser,
    build_settings,
    main,
)
from .evaluation.io import jsonable, write_csv, write_json
from .evaluation.plots import plot_comparison
from .evaluation.runner import (
    BATCH_SLOTS,
    ENVS,
    SEARCH_ROW_KEYS,
    Setting,
    run_episode,
    run_observation_episode,
    run_search_batch,
)
from .evaluation.specs import AlgoSpec, parse_algo, parse_algos
from .evaluation.stats import (
    mean_ci,
    percent_gain,
    summarize_observation,
    summarize_search,
    t_quantile,
)
from .evaluation.tables import format_table, observation_table, search_table

__all__ = [
    "BATCH_SLOTS", "DEFAULT_OBSERVATION_ALGOS", "DEFAULT_SEARCH_ALGOS", "ENVS", "SEARCH_ROW_KEYS",
    "AlgoSpec", "Setting", "build_parser", "build_settings", "check_setting", "evaluate",
    "evaluate_settings", "format_table", "jsonable", "main", "mean_ci", "observation_table",
    "parse_algo", "parse_algos", "percent_gain", "plot_comparison", "run_episode", "run_episodes",
    "run_observation_episode", "run_search_batch", "search_table", "summarize_observation",
    "summarize_search", "t_quantile", "write_csv", "write_json",
]  # fmt: skip

if __name__ == "__main__":
    raise SystemExit(main())
