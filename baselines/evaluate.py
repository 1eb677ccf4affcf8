"""Evaluate and compare policies on the uavsurv environments (the project's main command).

Run from the repository root::

    python -m baselines.evaluate                       # default comparison, < 1 min on 2 cores
    python -m baselines.evaluate --algos US CS DDI --n-uavs 2-5 --runs 1000 --jobs 2
    python -m baselines.evaluate --algos 'CCT[M=2]' 'DDI[theta_minus=0.1111]' DDI --reference DDI
    python -m baselines.evaluate --algos sweep --merge avg --comm-range 6 --start random
    python -m baselines.evaluate --env observation --algos quadtree-greedy,quadtree-random

or from Python::

    from baselines.evaluate import evaluate, evaluate_comparison
    summary = evaluate("DDI", {"n_uavs": 3}, runs=200, seed=0, jobs=2)
    summary["mean_time"], summary["time_ci95"], summary["error_rate"], summary["fdr"]
    result = evaluate_comparison(["random", "CS", "DDI"], {"grid_shape": (8, 8)}, runs=200,
                                 n_uavs=[2, 3])   # every row on one scenario, as the command
    result["summaries"], result["applied"], result["scenario"], result["varied"]

``plan_comparison(algos, env, env_kwargs, n_uavs=...)`` gives a comparison's rows without running
an episode (a :class:`Comparison`: ``settings``, ``env_kwargs``, ``applied``), and
``build_comparison(build_parser().parse_args([...]))`` those of a command line.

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

Environment settings (like for like)
    Every row of one comparison (algorithm x team size) runs on one scenario: the same
    environment arguments but the team sizes given with ``--n-uavs`` and each algorithm's own
    information sharing (``merge``, ``comm_topology``, ``relay``: US sweeps without merging, CCT
    and DCI go through the ground station, a learned policy keeps its training values; a value
    given on the command line is every row's). An argument takes, in this order of precedence:

    1. the value the command line gives (an option, ``--env-kwargs``, or the ``--scenario``
       preset's), for every row; an algorithm that cannot run with it is refused, never run on
       a setting that was not asked for (``--start random`` with DDI, ``--merge avg`` with US);
    2. a value an algorithm requires (``policy.required_env_kwargs``: DDI's
       ``start="ground_station"``, a learned policy's input shape), for every row; two
       algorithms that require different values are refused;
    3. a learned policy's training env (``policy.preferred_env_kwargs``: the run's
       ``env_kwargs``), for every row; a training value that conflicts with another algorithm's
       requirement or another policy's training value is refused, and the message names the
       argument to set to choose one value for every row (the policy then runs off its
       training env, with an ``EnvShiftWarning``);
    4. this command's defaults, ``start="ground_station"`` (the chapter-5 set-up) and
       ``n_uavs=3``, else the environment's.

    The values of steps 2 and 3 that change the scenario are printed under the scenario line,
    one line per algorithm or group of algorithms that brought them (``start='ground_station'
    for every row: required by DDI``), and saved under ``applied`` in ``<name>.json``. Every
    refusal is one line with exit status 2, before any episode runs, like unknown names, bad
    policy arguments and invalid environment values. ``--env-kwargs`` takes a JSON object of
    further environment arguments (``'{"target_cells": [[5, 6]], "wiog_weight": 0.7}'``). The
    same rule holds for :func:`evaluate_comparison`, :func:`plan_comparison` and
    :func:`evaluate` (one row), and for ``python -m training.compare``;
    :func:`evaluate_settings` runs settings as given (studies whose points differ on purpose).

Runs and determinism
    Episode ``i`` (``0 <= i < runs``) uses seed ``seed + i`` for ``env.reset`` and
    ``policy.reset``, for every algorithm and team size (common random numbers: the same target
    layouts for every algorithm). Episodes are spread over ``--jobs`` local processes in chunks;
    rows are collected and ordered by setting and run index, so every number is the same whatever
    ``--jobs`` is (except with ``solver=ortools``, whose search stops on wall-clock time).

Outputs (in ``--out``, default ``results/``, file stem ``--name``, default ``evaluate``)
    ``<name>.csv``: one row per episode (label, team size, run, seed and the env's episode
    metrics); ``<name>.json``: the summaries and the command's settings (``scenario``: the
    resolved arguments every row shares, ``varied``: those that differ, ``applied``; each
    summary row holds only its own arguments under ``own_scenario``, and
    ``row_scenario(result, summary)`` gives its full scenario); ``<name>.png``:
    mean search time T with 95% confidence intervals and the error rate e per algorithm against
    the team size (search env) or g, Υ, Ψ, C (observation env). The scenario line and the
    ``applied`` lines are printed above the table, which shows, per algorithm and team size A,
    T ± its 95% CI (Student t), e with its 95% Wilson score interval ``[low, high]`` (in the
    JSON ``error_ci95_low``, ``error_ci95_high``; ``error_ci95`` stays the Wald half-width),
    FDR, the percent gain over the reference algorithm ``((T_ref - T) / T_ref) * 100`` (Table
    4.2), the share of truncated episodes and the TSP/MTSP solver; its footer names the
    intervals (``means: 95 % Student-t; rates: 95 % Wilson score``). The figure's title names
    the ``--scenario`` preset and only the arguments that differ from it. ``--record K``: videos
    of the first K episodes of every row in ``<name>_videos/`` (``--record-format gif|mp4``,
    ``--record-stride N|auto``: every N-th frame and the last; ``auto`` thins only episodes of
    more than 300 frames, to at most 300; :mod:`baselines.evaluation.video`).

Metrics (search env, thesis section 5.4.1, from ``infos[agent]["episode"]``)
    T is the episode's ``search_time``, averaged over all runs (a truncated run counts with
    ``max_cycles``; ``truncated_rate`` says how often that happened). e is the share of runs
    with ``error`` (a declared cell is empty), FDR the mean of ``fdr`` (false declarations / B).
"""

from __future__ import annotations

from .evaluation.api import (
    Comparison,
    check_setting,
    evaluate,
    evaluate_comparison,
    evaluate_settings,
    plan_comparison,
)
from .evaluation.backends import run_episodes
from .evaluation.cli import (
    DEFAULT_OBSERVATION_ALGOS,
    DEFAULT_SEARCH_ALGOS,
    build_comparison,
    build_parser,
    build_settings,
    main,
)
from .evaluation.io import jsonable, row_scenario, write_csv, write_json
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
    "AlgoSpec", "Comparison", "Setting", "build_comparison", "build_parser", "build_settings",
    "check_setting", "evaluate", "evaluate_comparison", "evaluate_settings", "format_table",
    "jsonable", "main", "mean_ci", "observation_table", "parse_algo", "parse_algos",
    "percent_gain", "plan_comparison", "plot_comparison", "row_scenario", "run_episode",
    "run_episodes", "run_observation_episode", "run_search_batch", "search_table",
    "summarize_observation", "summarize_search", "t_quantile", "write_csv", "write_json",
]  # fmt: skip

if __name__ == "__main__":
    raise SystemExit(main())
