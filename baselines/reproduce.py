"""Reproduction of the thesis's experiments of chapters 4 and 5 (and 6, delegated).

Run from the repository root::

    python -m baselines.reproduce table4_2 --jobs 2            # N = 1000 runs per setting
    python -m baselines.reproduce fig5_6 --runs 200 --jobs 2 --out /tmp/figures
    python -m baselines.reproduce ch4                          # all of chapter 4
    python -m baselines.reproduce all                          # everything, in sequence

Each experiment runs ``--runs`` episodes per setting (default 1000 for chapters 4-5, 100 for
chapter 6); episode ``i`` of every setting uses seed ``seed + i`` (common random numbers across
settings, results independent of ``--jobs``). It prints its table and its wall time and writes
into ``--out`` (default ``docs/figures``): ``<name>.png`` (the figure), ``<name>.csv`` (one row
per setting: its parameters and T, its 95% CI, e, FDR, ...), ``<name>.json`` (the summaries, the
set-up, the wall time) and ``<name>.md`` (the table in Markdown); with ``--save-runs`` also
``<name>_runs.csv.gz``, every episode's row. Within one process, settings shared by several
experiments (e.g. Table 4.2's r = 14 and Fig. 4.7's r = ∞, identical on a 10 x 10 grid) are run
once.

Set-ups (the thesis's, section by section; our readings are marked *)

Chapter 4 (section 4.4): 10 x 10 cells, one stationary target at (6, 7) 1-based = (5, 6)
0-based, UAVs start at random cells, sweep mobility (the ``sweep`` policy: the lawnmower with
the random initial leg of section 5.4.1*), p = 0.9, q = 0.2, θ+ = 0.99, w = 0.7 (WIOG).
Strategies: UC = ``merge="none"``, BU = ``"bu"``, AVG = ``"avg"``, WIOG = ``"wiog"``, SDS =
``"sdm"``. UC does not communicate, so it is run once per team size and shown for every r.

* ``fig4_5`` / ``fig4_6``: T and e against q = 0.05 ... 0.45* (step 0.05), A = 2 / 5, r = ∞.
* ``fig4_7``: T and e against A = 1 ... 5, q = 0.2, r = ∞ (with one UAV every strategy is UC,
  so A = 1 is run once).
* ``fig4_8`` / ``fig4_9``: T and e against r = 0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 14*, A = 2 / 5.
* ``table4_2``: percent gain over UC, ((T_UC - T) / T_UC) * 100, r = 2, 6, 14, A = 2 ... 5.
* ``table4_2_outdated``: Table 4.2's AVG and WIOG under both readings of who merges
  (``merge_receivers="all"``, the default, and ``"outdated"``, section 4.3.1).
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

Chapter 6: ``fig6_4``, ``fig6_5``, ``fig6_6``, ``fig6_7``, ``fig6_8``, ``fig6_9`` call
:mod:`baselines.reproduce_ch6` (same ``runs``, ``jobs``, ``seed``, ``out``) and write its data to
``<name>.json``.
"""

from __future__ import annotations

import argparse
import csv
import gzip
import json
import math
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from baselines.evaluate import (
    Setting,
    evaluate_settings,
    format_table,
    jsonable,
    percent_gain,
    write_csv,
    write_json,
)
from baselines.evaluation.plots import pyplot
from uavsurv_envs.search import comms

__all__ = [
    "CH4_ENV",
    "CH5_ENV",
    "EXPERIMENTS",
    "STRATEGIES",
    "THESIS_TABLE4_2",
    "fig4_5",
    "fig4_6",
    "fig4_7",
    "fig4_8",
    "fig4_9",
    "fig5_4",
    "fig5_5",
    "fig5_6",
    "fig5_7",
    "fig5_8",
    "fig5_9",
    "fig5_10",
    "main",
    "plot_table4_2",
    "run_experiment",
    "table4_2",
    "table4_2_outdated",
    "table4_2_premerge",
]

INF = math.inf

#: Section 4.4: the env arguments of every chapter-4 experiment (team size, q, r, merge vary).
CH4_ENV: dict[str, Any] = {
    "grid_shape": (10, 10),
    "n_targets": 1,
    "target_cells": [(5, 6)],
    "start": "random",
    "p": 0.9,
    "q": 0.2,
    "theta_plus": 0.99,
    "wiog_weight": 0.7,
    "comm_range": INF,
}

#: Section 5.4.1: the env arguments of every chapter-5 experiment.
CH5_ENV: dict[str, Any] = {
    "grid_shape": (10, 10),
    "n_targets": 1,
    "start": "ground_station",
    "ground_station": (0, 0),
    "p": 0.9,
    "q": 0.2,
    "theta_plus": 0.99,
    "comm_range": 14.0,
}

#: The thesis's strategy names (Table 4.2) and the env's merge strategies.
STRATEGIES: dict[str, str] = {"UC": "none", "BU": "bu", "AVG": "avg", "WIOG": "wiog", "SDS": "sdm"}

#: Table 4.2 of the thesis: percent gain over UC, ``[r][A] = (BU, AVG, WIOG, SDS)``.
THESIS_TABLE4_2: dict[int, dict[int, tuple[float, float, float, float]]] = {
    2: {2: (15.6, -7.2, 14.7, 36.7), 3: (20.4, -2.1, 16.2, 48.0),
        4: (39.6, 5.80, 28.7, 67.6), 5: (41.6, 8.00, 29.7, 70.9)},
    6: {2: (30.9, 22.9, 32.6, 37.0), 3: (50.6, 14.5, 36.8, 52.3),
        4: (64.0, 23.9, 51.3, 68.6), 5: (70.0, 40.0, 61.1, 69.5)},
    14: {2: (39.8, 27.4, 32.1, 39.9), 3: (54.5, 23.1, 33.1, 52.0),
         4: (63.5, 25.6, 43.8, 64.8), 5: (69.4, 37.0, 57.8, 69.8)},
}  # fmt: skip

CH4_Q = tuple(round(0.05 * k, 2) for k in range(1, 10))
CH4_R = (0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 14)
CH5_R = (0, 1, 2, 3, 4, 6, 8, 10, 12, 14)
FIG5_10_R = (0, 1, 2, 3, 4, 6, 8, 10, 14)
TEAM = (2, 3, 4, 5)
GRID_SIZES = tuple(range(4, 21, 2))
TARGETS = (1, 2, 3, 4, 5)
FIG5_7_STEPS = 140
CH5_POLICY: dict[str, dict[str, Any]] = {
    "CCT": {"M": 1},
    "CDI": {"theta_minus": 0.5},
    "DDI": {"theta_minus": 0.5},
    "DCI": {"theta_minus": 0.5},
}

Point = tuple[dict[str, Any], Setting]  # (tags, setting)


# -- running, with a per-process cache of shared settings -------------------------------------

_CACHE: dict[str, tuple[dict[str, Any], list[dict[str, Any]]]] = {}


def _cache_key(setting: Setting, runs: int, seed: int) -> str:
    """Settings that give identical episodes share a key: a range at least the grid's
    diagonal is unlimited communication."""
    env_kwargs = dict(setting.env_kwargs)
    shape = env_kwargs.get("grid_shape", (10, 10))
    r, zero_range = env_kwargs.get("comm_range", INF), env_kwargs.get("zero_range", "none")
    if comms.range_covers_grid(r, zero_range, shape):
        env_kwargs["comm_range"] = INF
    data = [setting.algo, env_kwargs, dict(setting.policy_kwargs), setting.env]
    data += [setting.trace, setting.premerge]
    return json.dumps(jsonable([data, runs, seed]), sort_keys=True)


def _run(
    points: Sequence[Point], runs: int, seed: int, jobs: int, progress: bool, desc: str
) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """Summaries and rows (tagged) of every point, running only the settings not cached."""
    keys = [_cache_key(s, runs, seed) for _, s in points]
    todo: dict[str, Setting] = {}
    for key, (_, setting) in zip(keys, points, strict=True):
        if key not in _CACHE:
            todo.setdefault(key, replace(setting, tags={}))
    if todo:
        summaries, rows = evaluate_settings(
            list(todo.values()), runs, seed, jobs, progress=progress, desc=desc
        )
        for key, summary, group in zip(todo, summaries, rows, strict=True):
            summary.pop("wall_time_all_settings", None)
            _CACHE[key] = (summary, group)
    out_summaries, out_rows = [], []
    seen: set[str] = set()
    for key, (tags, _) in zip(keys, points, strict=True):
        summary, group = _CACHE[key]
        # reused: run by an earlier experiment, or already listed in this one
        out_summaries.append({**tags, **summary, "reused": key not in todo or key in seen})
        seen.add(key)
        out_rows.append([{**tags, **row} for row in group])
    return out_summaries, out_rows


def clear_cache() -> None:
    """Forget the settings run in this process."""
    _CACHE.clear()


def _ch4(n_uavs: int, strategy: str, **overrides: Any) -> Point:
    env_kwargs = {**CH4_ENV, "n_uavs": n_uavs, "merge": STRATEGIES[strategy], **overrides}
    if strategy == "UC":
        env_kwargs["comm_range"] = 0.0  # no communication at all; r does not matter
    tags = {
        "strategy": strategy,
        "n_uavs": n_uavs,
        "q": env_kwargs["q"],
        "comm_range": env_kwargs["comm_range"],
    }
    return tags, Setting("sweep", env_kwargs)


def _ch5(algo: str, n_uavs: int, label: str | None = None, **overrides: Any) -> Point:
    policy_kwargs = dict(CH5_POLICY.get(algo, {}))
    for key in ("M", "theta_minus"):
        if key in overrides:
            policy_kwargs[key] = overrides.pop(key)
    env_kwargs = {**CH5_ENV, "n_uavs": n_uavs, **overrides}
    tags = {
        "label": label or algo,
        "algo": algo,
        "n_uavs": n_uavs,
        "n_targets": env_kwargs["n_targets"],
        "comm_range": env_kwargs["comm_range"],
        "grid": "x".join(str(v) for v in env_kwargs["grid_shape"]),
        **policy_kwargs,
    }
    return tags, Setting(algo, env_kwargs, policy_kwargs)


# -- output -------------------------------------------------------------------------------------

SUMMARY_COLUMNS = (
    "mean_time",
    "time_ci95",
    "std_time",
    "median_time",
    "error_rate",
    "error_ci95",
    "fdr",
    "fdr_ci95",
    "truncated_rate",
    "mean_obs_std",
    "solver",
    "runs",
    "cpu_ms_per_episode",
)


def _fmt_t(s: Mapping[str, Any]) -> str:
    ci = s["time_ci95"]
    return f"{s['mean_time']:.1f} ± {ci:.1f}" if math.isfinite(ci) else f"{s['mean_time']:.1f}"


def _markdown(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    lines = ["| " + " | ".join(str(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines.extend("| " + " | ".join(str(c) for c in row) + " |" for row in rows)
    return "\n".join(lines)


def _setting_table(
    summaries: Sequence[Mapping[str, Any]], params: Sequence[str], fdr: bool = False
) -> tuple[list[str], list[list[Any]]]:
    header = [*params, "T ± 95% CI", "e (%)"] + (["FDR"] if fdr else []) + ["trunc (%)"]
    rows = []
    for s in summaries:
        row = [s[p] for p in params] + [_fmt_t(s), f"{100 * s['error_rate']:.1f}"]
        if fdr:
            row.append(f"{s['fdr']:.3f}")
        row.append(f"{100 * s['truncated_rate']:.1f}")
        rows.append(row)
    return header, rows


def _finish(
    name: str,
    title: str,
    summaries: list[dict[str, Any]],
    rows: list[list[dict[str, Any]]],
    header: Sequence[str],
    table_rows: Sequence[Sequence[Any]],
    figure: Callable[[str], None],
    runs: int,
    jobs: int,
    seed: int,
    out_dir: str,
    wall: float,
    save_runs: bool,
    extra: Mapping[str, Any] | None = None,
    csv_params: Sequence[str] = (),
) -> dict[str, Any]:
    """Write ``name``'s PNG, CSV, JSON, Markdown table (and runs); print the table."""
    os.makedirs(out_dir, exist_ok=True)
    stem = os.path.join(out_dir, name)
    figure(stem + ".png")
    params = list(csv_params) or [k for k in summaries[0] if k not in ("env_kwargs",)][:6]
    write_csv(
        stem + ".csv",
        [
            {**{p: s.get(p) for p in params}, **{c: s.get(c) for c in SUMMARY_COLUMNS}}
            for s in summaries
        ],
    )
    text = format_table(table_rows, header)
    markdown = _markdown(table_rows, header)
    with open(stem + ".md", "w") as handle:
        handle.write(f"{title}\n\n{markdown}\n\n{runs} runs per setting, seed {seed}.\n")
    if save_runs:
        flat = [{k: v for k, v in r.items() if k != "obs_std_trace"} for g in rows for r in g]
        keys: list[str] = []
        for row in flat:
            keys.extend(k for k in row if k not in keys)
        with gzip.open(stem + "_runs.csv.gz", "wt", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=keys)
            writer.writeheader()
            writer.writerows(flat)
    cpu = sum(s.get("cpu_ms_per_episode", 0.0) * s["runs"] for s in summaries) / 1000.0
    cpu_now = sum(
        s.get("cpu_ms_per_episode", 0.0) * s["runs"] for s in summaries if not s.get("reused")
    )
    cpu_now /= 1000.0
    result = {
        "name": name,
        "title": title,
        "runs": runs,
        "seed": seed,
        "jobs": jobs,
        "wall_time": wall,
        "cpu_time_episodes": cpu,
        "cpu_time_episodes_run_now": cpu_now,
        "command": f"python -m baselines.reproduce {name} --runs {runs} --jobs {jobs}",
        "summaries": summaries,
        **(extra or {}),
        "figure": stem + ".png",
        "table": text,
    }
    write_json(stem + ".json", result)
    print(
        f"\n{title}\n{text}\n{runs} runs per setting; wall time {wall:.1f} s with {jobs} jobs "
        f"(CPU time of the episodes {cpu:.1f} s, {cpu_now:.1f} s of it run now, the rest "
        f"reused from earlier experiments of this process); {stem}.png"
    )
    return result


def _line_figure(
    path: str,
    title: str,
    groups: Mapping[str, Sequence[Mapping[str, Any]]],
    x_key: str,
    xlabel: str,
    panels: Sequence[tuple[str, str, str, float]],
    styles: Mapping[str, Mapping[str, Any]] | None = None,
    xticks: Sequence[Any] | None = None,
    x_of: Callable[[Mapping[str, Any]], float] | None = None,
) -> None:
    """One panel per ``(key, ci_key, ylabel, scale)``, one line with CI bars per group."""
    plt = pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.6), squeeze=False)
    for ax, (key, ci_key, ylabel, scale) in zip(axes[0], panels, strict=True):
        for label, items in groups.items():
            xs = [x_of(s) if x_of else s[x_key] for s in items]
            ys = np.array([s[key] for s in items], dtype=float) * scale
            err = np.array([s.get(ci_key, math.nan) for s in items], dtype=float) * scale
            style = {"marker": "o", "capsize": 3, "markersize": 4, **(styles or {}).get(label, {})}
            ax.errorbar(xs, ys, yerr=np.nan_to_num(err), label=label, **style)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        if xticks is not None:
            ax.set_xticks(list(xticks))
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


T_PANEL = ("mean_time", "time_ci95", "mean search time T (steps)", 1.0)
E_PANEL = ("error_rate", "error_ci95", "error rate e (%)", 100.0)
FDR_PANEL = ("fdr", "fdr_ci95", "FDR", 1.0)


def _group(summaries: Sequence[Mapping[str, Any]], key: str) -> dict[str, list[Mapping[str, Any]]]:
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for s in summaries:
        groups.setdefault(str(s[key]), []).append(s)
    return groups


# -- chapter 4 ----------------------------------------------------------------------------------

_UC_STYLE = {"UC": {"linestyle": "--", "color": "black"}}


def _fig_q(name: str, n_uavs: int, runs: int, jobs: int, seed: int, out_dir: str, **kw: Any):
    start = time.perf_counter()
    points = [_ch4(n_uavs, s, q=q) for s in STRATEGIES for q in CH4_Q]
    summaries, rows = _run(points, runs, seed, jobs, kw["progress"], name)
    wall = time.perf_counter() - start
    fig_no = {"fig4_5": "4.5", "fig4_6": "4.6"}[name]
    title = f"Fig. {fig_no}: T and e against q, A = {n_uavs}, p = 0.9, r = ∞ (sweep, target (6, 7))"
    header, table = _setting_table(summaries, ["strategy", "q"])
    return _finish(
        name,
        title,
        summaries,
        rows,
        header,
        table,
        lambda path: _line_figure(
            path,
            title,
            _group(summaries, "strategy"),
            "q",
            "false-alarm probability q",
            [T_PANEL, E_PANEL],
            _UC_STYLE,
        ),
        runs,
        jobs,
        seed,
        out_dir,
        wall,
        kw["save_runs"],
        csv_params=["strategy", "n_uavs", "q"],
    )


def fig4_5(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 4.5: T and e of the merging strategies against q, A = 2, r = ∞ (section 4.4)."""
    return _fig_q("fig4_5", 2, runs, jobs, seed, out_dir, progress=progress, save_runs=save_runs)


def fig4_6(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 4.6: as Fig. 4.5 with A = 5."""
    return _fig_q("fig4_6", 5, runs, jobs, seed, out_dir, progress=progress, save_runs=save_runs)


def fig4_7(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 4.7: T and e against A = 1 ... 5, q = 0.2, r = ∞ (A = 1 is UC for every strategy)."""
    start = time.perf_counter()
    points = [_ch4(1, "UC")] + [_ch4(a, s) for s in STRATEGIES for a in TEAM]
    summaries, rows = _run(points, runs, seed, jobs, progress, "fig4_7")
    wall = time.perf_counter() - start
    single = summaries[0]
    groups = {
        s: [single] + [x for x in summaries[1:] if x["strategy"] == s] for s in STRATEGIES
    }  # with one UAV there is nothing to merge: every strategy is UC
    title = "Fig. 4.7: T and e against A, p = 0.9, q = 0.2, r = ∞ (sweep, target (6, 7))"
    header, table = _setting_table(summaries, ["strategy", "n_uavs"])
    return _finish(
        "fig4_7",
        title,
        summaries,
        rows,
        header,
        table,
        lambda path: _line_figure(
            path,
            title,
            groups,
            "n_uavs",
            "number of UAVs A",
            [T_PANEL, E_PANEL],
            _UC_STYLE,
            xticks=range(1, 6),
        ),
        runs,
        jobs,
        seed,
        out_dir,
        wall,
        save_runs,
        csv_params=["strategy", "n_uavs"],
    )


def _fig_r(name: str, n_uavs: int, runs: int, jobs: int, seed: int, out_dir: str, **kw: Any):
    start = time.perf_counter()
    uc = _ch4(n_uavs, "UC")
    points = [uc] + [
        _ch4(n_uavs, s, comm_range=float(r)) for s in STRATEGIES if s != "UC" for r in CH4_R
    ]
    summaries, rows = _run(points, runs, seed, jobs, kw["progress"], name)
    wall = time.perf_counter() - start
    groups = _group(summaries[1:], "strategy")
    groups = {"UC": [{**summaries[0], "comm_range": r} for r in CH4_R], **groups}
    fig_no = {"fig4_8": "4.8", "fig4_9": "4.9"}[name]
    title = f"Fig. {fig_no}: T and e against r, A = {n_uavs}, p = 0.9, q = 0.2 (sweep)"
    header, table = _setting_table(summaries, ["strategy", "comm_range"])
    return _finish(
        name,
        title,
        summaries,
        rows,
        header,
        table,
        lambda path: _line_figure(
            path,
            title,
            groups,
            "comm_range",
            "communication range r (cells)",
            [T_PANEL, E_PANEL],
            _UC_STYLE,
            xticks=CH4_R,
        ),
        runs,
        jobs,
        seed,
        out_dir,
        wall,
        kw["save_runs"],
        csv_params=["strategy", "n_uavs", "comm_range"],
    )


def fig4_8(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 4.8: T and e against the communication range r, A = 2 (UC does not depend on r)."""
    return _fig_r("fig4_8", 2, runs, jobs, seed, out_dir, progress=progress, save_runs=save_runs)


def fig4_9(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 4.9: as Fig. 4.8 with A = 5."""
    return _fig_r("fig4_9", 5, runs, jobs, seed, out_dir, progress=progress, save_runs=save_runs)


def plot_table4_2(
    path: str,
    gains: Mapping[int, Mapping[int, Mapping[str, float]]],
    thesis: Mapping[int, Mapping[int, Mapping[str, float]]],
) -> None:
    """Table 4.2 as bars (ours) and white circles (thesis), one panel per range;
    ``gains[r][A][m]``."""
    plt = pyplot()
    ranges = sorted(gains)
    team = sorted(gains[ranges[0]])
    merged = list(next(iter(gains[ranges[0]].values())))
    fig, axes = plt.subplots(1, len(ranges), figsize=(4.2 * len(ranges) + 1.4, 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    width = 0.8 / len(merged)
    for ax, r in zip(axes, ranges, strict=True):
        for k, m in enumerate(merged):
            xs = np.array(team) + (k - (len(merged) - 1) / 2) * width
            ax.bar(xs, [gains[r][a][m] for a in team], width, label=m)
            ax.plot(xs, [thesis[r][a][m] for a in team], "o", mfc="white", mec="black", ms=6,
                    mew=1.2, zorder=3, label="thesis" if k == 0 else None)  # fmt: skip
        ax.axhline(0, color="black", lw=0.8)
        ax.set_title(f"r = {r}")
        ax.set_xticks(team)
        ax.set_xlabel("number of UAVs A")
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("gain over UC (%)")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8)
    fig.suptitle("Table 4.2: percent gain in T over uncoordinated search (p = 0.9, q = 0.2)")
    fig.tight_layout(rect=(0, 0, 1 - 1.3 / (4.2 * len(ranges) + 1.4), 1))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def table4_2(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Table 4.2: percent gain in T of BU, AVG, WIOG, SDS over UC, r = 2, 6, 14, A = 2 ... 5.

    Returns (besides the common keys) ``gains[r][A][strategy]`` and the thesis's values in
    ``thesis[r][A][strategy]``.
    """
    start = time.perf_counter()
    ranges = sorted(THESIS_TABLE4_2)
    merged = [s for s in STRATEGIES if s != "UC"]
    points = [_ch4(a, "UC") for a in TEAM]
    points += [_ch4(a, s, comm_range=float(r)) for r in ranges for a in TEAM for s in merged]
    summaries, rows = _run(points, runs, seed, jobs, progress, "table4_2")
    wall = time.perf_counter() - start
    uc = {s["n_uavs"]: s for s in summaries[: len(TEAM)]}
    gains: dict[int, dict[int, dict[str, float]]] = {r: {a: {} for a in TEAM} for r in ranges}
    thesis: dict[int, dict[int, dict[str, float]]] = {r: {a: {} for a in TEAM} for r in ranges}
    for s in summaries[len(TEAM) :]:
        r, a = int(s["comm_range"]), s["n_uavs"]
        s["gain"] = percent_gain(uc[a]["mean_time"], s["mean_time"])
        s["thesis_gain"] = THESIS_TABLE4_2[r][a][merged.index(s["strategy"])]
        gains[r][a][s["strategy"]] = s["gain"]
        thesis[r][a][s["strategy"]] = s["thesis_gain"]
    header = ["r", "A", "T (UC)"] + [f"{m} ours / thesis" for m in merged]
    table = [
        [r, a, _fmt_t(uc[a])] + [f"{gains[r][a][m]:+.1f} / {thesis[r][a][m]:+.1f}" for m in merged]
        for r in ranges
        for a in TEAM
    ]

    def figure(path: str) -> None:
        plot_table4_2(path, gains, thesis)

    title = "Table 4.2: percent gain in T over UC, ((T_UC - T) / T_UC) * 100, p = 0.9, q = 0.2"
    return _finish(
        "table4_2",
        title,
        summaries,
        rows,
        header,
        table,
        figure,
        runs,
        jobs,
        seed,
        out_dir,
        wall,
        save_runs,
        extra={"gains": gains, "thesis": thesis},
        csv_params=["strategy", "n_uavs", "comm_range", "gain", "thesis_gain"],
    )


def table4_2_outdated(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Table 4.2 for AVG and WIOG under both readings of *who merges*: every holder for which
    a cell triggers (``merge_receivers="all"``, the env's default, as in :func:`table4_2`) or
    only the holders whose stamp is outdated (``"outdated"``, section 4.3.1), r = 2, 6, 14,
    A = 2 ... 5. BU (outdated by its definition) and SDS (no values are merged) do not depend
    on the reading.

    Returns (besides the common keys) ``gains[reading][r][A][strategy]`` and the thesis's values.
    """
    start = time.perf_counter()
    ranges = sorted(THESIS_TABLE4_2)
    strategies = ("AVG", "WIOG")
    merged = [s for s in STRATEGIES if s != "UC"]
    readings = ("all", "outdated")
    points = [_ch4(a, "UC") for a in TEAM]
    for reading in readings:
        extra = {} if reading == "all" else {"merge_receivers": reading}
        for r in ranges:
            for a in TEAM:
                for strategy in strategies:
                    tags, setting = _ch4(a, strategy, comm_range=float(r), **extra)
                    points.append(({**tags, "merge_receivers": reading}, setting))
    summaries, rows = _run(points, runs, seed, jobs, progress, "table4_2_outdated")
    wall = time.perf_counter() - start
    uc = {s["n_uavs"]: s for s in summaries[: len(TEAM)]}
    gains: dict[str, dict[int, dict[int, dict[str, float]]]] = {
        reading: {r: {a: {} for a in TEAM} for r in ranges} for reading in readings
    }
    for s in summaries[len(TEAM) :]:
        r, a = int(s["comm_range"]), s["n_uavs"]
        s["gain"] = percent_gain(uc[a]["mean_time"], s["mean_time"])
        s["thesis_gain"] = THESIS_TABLE4_2[r][a][merged.index(s["strategy"])]
        gains[s["merge_receivers"]][r][a][s["strategy"]] = s["gain"]
    by_key = {(s["merge_receivers"], int(s["comm_range"]), s["n_uavs"], s["strategy"]): s
              for s in summaries[len(TEAM):]}  # fmt: skip
    header = ["r", "A", "T (UC)"]
    for strategy in strategies:
        header += [f"{strategy} all", f"{strategy} outdated", f"{strategy} thesis",
                   f"e {strategy} all / outdated (%)"]  # fmt: skip
    table = []
    for r in ranges:
        for a in TEAM:
            row: list[Any] = [r, a, _fmt_t(uc[a])]
            for strategy in strategies:
                s_all, s_out = by_key["all", r, a, strategy], by_key["outdated", r, a, strategy]
                row += [
                    f"{s_all['gain']:+.1f}",
                    f"{s_out['gain']:+.1f}",
                    f"{s_all['thesis_gain']:+.1f}",
                    f"{100 * s_all['error_rate']:.1f} / {100 * s_out['error_rate']:.1f}",
                ]
            table.append(row)
    thesis = {r: {a: dict(zip(merged, THESIS_TABLE4_2[r][a], strict=True)) for a in TEAM}
              for r in ranges}  # fmt: skip
    title = "Table 4.2, AVG and WIOG: who merges, every triggered holder or only outdated ones"

    def figure(path: str) -> None:
        plt = pyplot()
        fig, axes = plt.subplots(1, len(ranges), figsize=(4.2 * len(ranges), 3.6), sharey=True)
        for ax, r in zip(np.atleast_1d(axes), ranges, strict=True):
            for k, strategy in enumerate(strategies):
                color = f"C{k}"
                for reading, style in (("all", "-o"), ("outdated", "--s")):
                    ys = [gains[reading][r][a][strategy] for a in TEAM]
                    ax.plot(TEAM, ys, style, color=color, label=f"{strategy} {reading}")
                ax.plot(TEAM, [thesis[r][a][strategy] for a in TEAM], "x", color=color, ms=8,
                        mew=2, label=f"{strategy} thesis")  # fmt: skip
            ax.axhline(0, color="black", lw=0.8)
            ax.set_title(f"r = {r}")
            ax.set_xticks(TEAM)
            ax.set_xlabel("number of UAVs A")
            ax.grid(alpha=0.3)
        np.atleast_1d(axes)[0].set_ylabel("gain over UC (%)")
        np.atleast_1d(axes)[0].legend(fontsize=7)
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    return _finish(
        "table4_2_outdated", title, summaries, rows, header, table, figure, runs, jobs, seed,
        out_dir, wall, save_runs, extra={"gains": gains, "thesis": thesis},
        csv_params=["strategy", "merge_receivers", "n_uavs", "comm_range", "gain", "thesis_gain"],
    )  # fmt: skip


def table4_2_premerge(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Diagnostic for Table 4.2: AVG and WIOG at r = 14 with the declaration threshold also
    checked on each UAV's own map between its Bayes update and the merge (the env checks after
    the merge only), A = 2 ... 5. Exact for the sweep, whose moves do not depend on the maps
    (``premerge`` of :func:`baselines.evaluate.run_episode`).
    """
    start = time.perf_counter()
    strategies = ("AVG", "WIOG")
    points = [_ch4(a, "UC") for a in TEAM]
    for s in strategies:
        for a in TEAM:
            tags, setting = _ch4(a, s, comm_range=14.0)
            points.append((tags, replace(setting, premerge=True)))
    summaries, rows = _run(points, runs, seed, jobs, progress, "table4_2_premerge")
    wall = time.perf_counter() - start
    uc = {s["n_uavs"]: s for s in summaries[: len(TEAM)]}
    merged = [s for s in STRATEGIES if s != "UC"]
    table = []
    for s in summaries[len(TEAM) :]:
        a, ref = s["n_uavs"], uc[s["n_uavs"]]["mean_time"]
        s["gain"] = percent_gain(ref, s["mean_time"])
        s["premerge_gain"] = percent_gain(ref, s["premerge_mean_time"])
        s["thesis_gain"] = THESIS_TABLE4_2[14][a][merged.index(s["strategy"])]
        table.append(
            [
                s["strategy"],
                a,
                _fmt_t(uc[a]),
                _fmt_t(s),
                f"{s['premerge_mean_time']:.1f} ± {s['premerge_time_ci95']:.1f}",
                f"{s['gain']:+.1f}",
                f"{s['premerge_gain']:+.1f}",
                f"{s['thesis_gain']:+.1f}",
                f"{100 * s['error_rate']:.1f}",
                f"{100 * s['premerge_error_rate']:.1f}",
            ]
        )
    header = [
        "strategy", "A", "T (UC)", "T (after merge)", "T (also before merge)", "gain after",
        "gain before", "gain thesis", "e after (%)", "e before (%)",
    ]  # fmt: skip
    title = "Table 4.2 diagnostic: declaring on the own map before the merge (r = 14)"

    def figure(path: str) -> None:
        plt = pyplot()
        fig, axes = plt.subplots(1, len(strategies), figsize=(9, 3.6), sharey=True)
        for ax, strategy in zip(axes, strategies, strict=True):
            mine = [s for s in summaries[len(TEAM) :] if s["strategy"] == strategy]
            for key, label, marker in (
                ("gain", "ours, declared after the merge (env)", "o"),
                ("premerge_gain", "ours, also declared before the merge", "s"),
                ("thesis_gain", "thesis (Table 4.2)", "x"),
            ):
                ax.plot(TEAM, [s[key] for s in mine], marker=marker, label=label)
            ax.axhline(0, color="black", lw=0.8)
            ax.set_title(f"{strategy}, r = 14")
            ax.set_xticks(TEAM)
            ax.set_xlabel("number of UAVs A")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("gain over UC (%)")
        axes[0].legend(fontsize=7)
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    return _finish(
        "table4_2_premerge", title, summaries, rows, header, table, figure, runs, jobs, seed,
        out_dir, wall, save_runs,
        csv_params=[
            "strategy", "n_uavs", "comm_range", "gain", "premerge_gain", "thesis_gain",
            "premerge_mean_time", "premerge_time_ci95", "premerge_error_rate",
        ],
    )  # fmt: skip


# -- chapter 5 ----------------------------------------------------------------------------------


def _ch5_figure(
    name: str,
    title: str,
    points: Sequence[Point],
    params: Sequence[str],
    runs: int,
    jobs: int,
    seed: int,
    out_dir: str,
    progress: bool,
    save_runs: bool,
    figure: Callable[[list[dict[str, Any]]], Callable[[str], None]],
    fdr: bool = False,
) -> dict[str, Any]:
    start = time.perf_counter()
    summaries, rows = _run(points, runs, seed, jobs, progress, name)
    wall = time.perf_counter() - start
    header, table = _setting_table(summaries, params, fdr=fdr)
    header.append("solver")
    for row, s in zip(table, summaries, strict=True):
        row.append(s["solver"] or "-")
    return _finish(
        name,
        title,
        summaries,
        rows,
        header,
        table,
        figure(summaries),
        runs,
        jobs,
        seed,
        out_dir,
        wall,
        save_runs,
        csv_params=[*params, "algo"],
    )


def fig5_4(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.4: T and e against A for CCT (M = 1, 2, 3) and CDI, DDI (θ− = 0.5, 0.1111)."""
    variants = [("CCT", "M", m) for m in (1, 2, 3)]
    variants += [(a, "theta_minus", t) for a in ("CDI", "DDI") for t in (0.5, 0.1111)]
    points = [
        _ch5(algo, n, f"{algo} {'M' if key == 'M' else 'θ−'}={value}", **{key: value})
        for algo, key, value in variants
        for n in TEAM
    ]
    title = "Fig. 5.4: thresholds M (CCT) and θ− (CDI, DDI) against A (B = 1, r = 14)"

    def figure(summaries: list[dict[str, Any]]) -> Callable[[str], None]:
        def draw(path: str) -> None:
            plt = pyplot()
            fig, axes = plt.subplots(2, 3, figsize=(13, 7))
            for col, algo in enumerate(("CCT", "CDI", "DDI")):
                mine = [s for s in summaries if s["algo"] == algo]
                for label, items in _group(mine, "label").items():
                    for row, (key, ci, ylabel, scale) in enumerate((T_PANEL, E_PANEL)):
                        ax = axes[row][col]
                        ax.errorbar(
                            [s["n_uavs"] for s in items],
                            [s[key] * scale for s in items],
                            yerr=[np.nan_to_num(s[ci]) * scale for s in items],
                            marker="o",
                            capsize=3,
                            label=label,
                        )
                        ax.set_ylabel(ylabel)
                        ax.set_xlabel("number of UAVs A")
                        ax.set_xticks(TEAM)
                        ax.grid(alpha=0.3)
                axes[0][col].set_title(algo)
                axes[0][col].legend(fontsize=8)
            fig.suptitle(title, fontsize=10)
            fig.tight_layout()
            fig.savefig(path, dpi=120)
            plt.close(fig)

        return draw

    return _ch5_figure(
        "fig5_4",
        title,
        points,
        ["label", "n_uavs"],
        runs,
        jobs,
        seed,
        out_dir,
        progress,
        save_runs,
        figure,
    )


def fig5_5(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.5: T against the communication range r for CCT, CDI, DDI, DCI, A = 2, B = 1."""
    points = [
        _ch5(algo, 2, comm_range=float(r)) for algo in ("CCT", "CDI", "DDI", "DCI") for r in CH5_R
    ]
    title = "Fig. 5.5: T against r, A = 2, B = 1, θ− = 0.5"

    def figure(summaries: list[dict[str, Any]]) -> Callable[[str], None]:
        return lambda path: _line_figure(
            path,
            title,
            _group(summaries, "label"),
            "comm_range",
            "communication range r (cells)",
            [T_PANEL, E_PANEL],
            xticks=CH5_R,
        )

    return _ch5_figure(
        "fig5_5",
        title,
        points,
        ["label", "comm_range"],
        runs,
        jobs,
        seed,
        out_dir,
        progress,
        save_runs,
        figure,
    )


def fig5_6(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.6: T and e of US, CS, DCS, CCT, CDI, DDI against A = 2 ... 5 (B = 1, r = 14)."""
    points = [_ch5(a, n) for a in ("US", "CS", "DCS", "CCT", "CDI", "DDI") for n in TEAM]
    title = "Fig. 5.6: comparison of algorithms, B = 1, M = 1, θ− = 0.5, r = 14"

    def figure(summaries: list[dict[str, Any]]) -> Callable[[str], None]:
        return lambda path: _line_figure(
            path,
            title,
            _group(summaries, "label"),
            "n_uavs",
            "number of UAVs A",
            [T_PANEL, E_PANEL],
            xticks=TEAM,
        )

    return _ch5_figure(
        "fig5_6",
        title,
        points,
        ["label", "n_uavs"],
        runs,
        jobs,
        seed,
        out_dir,
        progress,
        save_runs,
        figure,
    )


def fig5_7(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.7: standard deviation of the observations per cell over E = 140 steps, A = 3,
    B = 0, for CCT, CDI, DDI, DCS (mean over runs, and run 0).

    Returns (besides the common keys) ``sigma_mean[label]`` and ``sigma_run0[label]``, lists of
    140 values (after steps 1 ... 140).
    """
    steps = FIG5_7_STEPS
    start = time.perf_counter()
    points = [
        (tags, replace(s, trace=True))
        for tags, s in (
            _ch5(a, 3, n_targets=0, max_cycles=steps) for a in ("CCT", "CDI", "DDI", "DCS")
        )
    ]
    summaries, rows = _run(points, runs, seed, jobs, progress, "fig5_7")
    wall = time.perf_counter() - start
    sigma_mean, sigma_sd, sigma_run0 = {}, {}, {}
    for s, group in zip(summaries, rows, strict=True):
        traces = np.array([r["obs_std_trace"] for r in group], dtype=float)  # (runs, E)
        sigma_mean[s["label"]] = traces.mean(axis=0).tolist()
        sigma_sd[s["label"]] = traces.std(axis=0).tolist()
        sigma_run0[s["label"]] = traces[0].tolist()
        s["sigma_half"] = sigma_mean[s["label"]][steps // 2 - 1]
        s["sigma_final"] = sigma_mean[s["label"]][-1]
    title = f"Fig. 5.7: std of the observations per cell over E = {steps} steps, A = 3, B = 0"
    quarter, half = max(1, steps // 4), max(1, steps // 2)
    header = ["algorithm", f"σ at t = {quarter}", f"σ at t = {half}", f"σ at t = {steps}"]
    header.append(f"σ at t = {steps}, run 0")
    table = [
        [lab, *(f"{m[t - 1]:.2f}" for t in (quarter, half, steps)), f"{sigma_run0[lab][-1]:.2f}"]
        for lab, m in sigma_mean.items()
    ]

    def figure(path: str) -> None:
        plt = pyplot()
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
        t = np.arange(1, steps + 1)
        for label in sigma_mean:
            mean, sd = np.array(sigma_mean[label]), np.array(sigma_sd[label])
            (line,) = axes[0].plot(t, mean, label=label)
            axes[0].fill_between(t, mean - sd, mean + sd, alpha=0.15, color=line.get_color())
            axes[1].plot(t, sigma_run0[label], label=label)
        axes[0].set_title(f"mean ± sd over {runs} runs")
        axes[1].set_title("a single run (run 0)")
        for ax in axes:
            ax.set_xlabel("time step t")
            ax.grid(alpha=0.3)
        axes[0].set_ylabel("σ of observations per cell")
        axes[0].legend(fontsize=8)
        fig.suptitle(title, fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
        plt.close(fig)

    return _finish(
        "fig5_7",
        title,
        summaries,
        rows,
        header,
        table,
        figure,
        runs,
        jobs,
        seed,
        out_dir,
        wall,
        save_runs,
        extra={"sigma_mean": sigma_mean, "sigma_sd": sigma_sd, "sigma_run0": sigma_run0},
        csv_params=["label", "n_uavs", "sigma_half", "sigma_final"],
    )


def fig5_8(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.8: T and e against the grid size 4 x 4 ... 20 x 20 for CCT, CDI, DDI (A = 3)."""
    points = [
        _ch5(a, 3, grid_shape=(n, n), comm_range=INF)
        for a in ("CCT", "CDI", "DDI")
        for n in GRID_SIZES
    ]
    title = "Fig. 5.8: T and e against the number of cells, A = 3, B = 1, r = ∞"

    def figure(summaries: list[dict[str, Any]]) -> Callable[[str], None]:
        return lambda path: _line_figure(
            path,
            title,
            _group(summaries, "label"),
            "grid",
            "search region (cells)",
            [T_PANEL, E_PANEL],
            x_of=lambda s: s["env_kwargs"]["grid_shape"][0] * s["env_kwargs"]["grid_shape"][1],
        )

    return _ch5_figure(
        "fig5_8",
        title,
        points,
        ["label", "grid"],
        runs,
        jobs,
        seed,
        out_dir,
        progress,
        save_runs,
        figure,
    )


def fig5_9(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.9: T, e, FDR of CCT, CDI, DDI against A (B = 3) and against B = 1 ... 5 (A = 3)."""
    algos = ("CCT", "CDI", "DDI")
    targets = TARGETS
    points = [_ch5(a, n, n_targets=3) for a in algos for n in TEAM]
    points += [_ch5(a, 3, n_targets=b) for a in algos for b in targets]
    n_first = len(algos) * len(TEAM)
    title = "Fig. 5.9: T, e, FDR against A (B = 3) and against B (A = 3), r = 14"

    def figure(summaries: list[dict[str, Any]]) -> Callable[[str], None]:
        def draw(path: str) -> None:
            plt = pyplot()
            fig, axes = plt.subplots(3, 2, figsize=(10, 10))
            halves = (
                (summaries[:n_first], "n_uavs", "number of UAVs A (B = 3)", TEAM),
                (summaries[n_first:], "n_targets", "number of targets B (A = 3)", targets),
            )
            for col, (part, x_key, xlabel, ticks) in enumerate(halves):
                for label, items in _group(part, "label").items():
                    for row, (key, ci, ylabel, scale) in enumerate((T_PANEL, E_PANEL, FDR_PANEL)):
                        ax = axes[row][col]
                        ax.errorbar(
                            [s[x_key] for s in items],
                            [s[key] * scale for s in items],
                            yerr=[np.nan_to_num(s[ci]) * scale for s in items],
                            marker="o",
                            capsize=3,
                            label=label,
                        )
                        ax.set_ylabel(ylabel)
                        ax.set_xlabel(xlabel)
                        ax.set_xticks(ticks)
                        ax.grid(alpha=0.3)
            axes[0][0].legend(fontsize=8)
            fig.suptitle(title, fontsize=10)
            fig.tight_layout()
            fig.savefig(path, dpi=120)
            plt.close(fig)

        return draw

    return _ch5_figure(
        "fig5_9",
        title,
        points,
        ["label", "n_uavs", "n_targets"],
        runs,
        jobs,
        seed,
        out_dir,
        progress,
        save_runs,
        figure,
        fdr=True,
    )


def fig5_10(
    runs: int = 1000,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    progress: bool = False,
    save_runs: bool = False,
) -> dict[str, Any]:
    """Fig. 5.10: T, e, FDR of DDI against r, B = 3, θ− = 0.5, one line per A = 2 ... 5."""
    points = [
        _ch5("DDI", n, f"DDI A={n}", n_targets=3, comm_range=float(r))
        for n in TEAM
        for r in FIG5_10_R
    ]
    title = "Fig. 5.10: DDI, T, e, FDR against r, B = 3, θ− = 0.5"

    def figure(summaries: list[dict[str, Any]]) -> Callable[[str], None]:
        return lambda path: _line_figure(
            path,
            title,
            _group(summaries, "label"),
            "comm_range",
            "communication range r (cells)",
            [T_PANEL, E_PANEL, FDR_PANEL],
            xticks=FIG5_10_R,
        )

    return _ch5_figure(
        "fig5_10",
        title,
        points,
        ["label", "comm_range"],
        runs,
        jobs,
        seed,
        out_dir,
        progress,
        save_runs,
        figure,
        fdr=True,
    )


# -- chapter 6 (delegated) ----------------------------------------------------------------------


def _chapter6(name: str) -> Callable[..., dict[str, Any]]:
    def run(
        runs: int = 100,
        jobs: int = 1,
        seed: int = 0,
        out_dir: str = "docs/figures",
        progress: bool = False,
        save_runs: bool = False,
    ) -> dict[str, Any]:
        import importlib

        module = importlib.import_module("baselines.reproduce_ch6")
        start = time.perf_counter()
        os.makedirs(out_dir, exist_ok=True)
        result = dict(getattr(module, name)(runs=runs, jobs=jobs, seed=seed, out_dir=out_dir))
        wall = time.perf_counter() - start
        result.update({"name": name, "runs": runs, "seed": seed, "jobs": jobs, "wall_time": wall})
        result["command"] = f"python -m baselines.reproduce {name} --runs {runs} --jobs {jobs}"
        write_json(os.path.join(out_dir, name + ".json"), result)
        print(
            f"\n{name} (baselines.reproduce_ch6): {runs} runs per setting; wall time "
            f"{wall:.1f} s; {result.get('figure')}"
        )
        return result

    run.__name__ = name
    run.__doc__ = f"Chapter 6: :func:`baselines.reproduce_ch6.{name}`, its data to ``{name}.json``."
    return run


CH4 = {
    "table4_2": table4_2,
    "fig4_5": fig4_5,
    "fig4_6": fig4_6,
    "fig4_7": fig4_7,
    "fig4_8": fig4_8,
    "fig4_9": fig4_9,
    "table4_2_premerge": table4_2_premerge,
    "table4_2_outdated": table4_2_outdated,
}
CH5 = {
    "fig5_4": fig5_4,
    "fig5_5": fig5_5,
    "fig5_6": fig5_6,
    "fig5_7": fig5_7,
    "fig5_8": fig5_8,
    "fig5_9": fig5_9,
    "fig5_10": fig5_10,
}
CH6 = {
    name: _chapter6(name) for name in ("fig6_4", "fig6_5", "fig6_6", "fig6_7", "fig6_8", "fig6_9")
}
#: Every experiment by name.
EXPERIMENTS: dict[str, Callable[..., dict[str, Any]]] = {**CH4, **CH5, **CH6}
GROUPS = {"ch4": list(CH4), "ch5": list(CH5), "ch6": list(CH6), "all": list(EXPERIMENTS)}


def run_experiment(name: str, runs: int | None = None, **kwargs: Any) -> dict[str, Any]:
    """Run the experiment ``name`` (see :data:`EXPERIMENTS`); ``runs=None`` is its default
    (1000 for chapters 4-5, 100 for chapter 6). Other arguments: ``jobs``, ``seed``,
    ``out_dir``, ``progress``, ``save_runs``.

    Raises:
        ValueError: unknown name.
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; available: {sorted(EXPERIMENTS)}")
    if runs is not None:
        kwargs["runs"] = runs
    return EXPERIMENTS[name](**kwargs)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m baselines.reproduce`` (see the module docstring)."""
    parser = argparse.ArgumentParser(
        prog="python -m baselines.reproduce",
        description="Regenerate the thesis's tables and figures (data, PNG, Markdown table).",
    )
    choices = sorted(EXPERIMENTS) + sorted(GROUPS)
    parser.add_argument("experiments", nargs="+", metavar="EXPERIMENT", help=", ".join(choices))
    parser.add_argument("--runs", type=int, default=None, help="runs per setting (1000 / 100)")
    parser.add_argument(
        "--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (2)"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of the first run (0)")
    parser.add_argument("--out", default="docs/figures", help="output folder (docs/figures)")
    parser.add_argument("--save-runs", action="store_true", help="also <name>_runs.csv.gz")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True)
    args = parser.parse_args(argv)
    names: list[str] = []
    for item in args.experiments:
        if item not in EXPERIMENTS and item not in GROUPS:
            parser.error(f"unknown experiment {item!r}; choose from {', '.join(choices)}")
        names.extend(n for n in GROUPS.get(item, [item]) if n not in names)
    if (args.runs is not None and args.runs < 1) or args.jobs < 1:
        parser.error("--runs and --jobs must be >= 1")
    total = time.perf_counter()
    for name in names:
        run_experiment(
            name,
            args.runs,
            jobs=args.jobs,
            seed=args.seed,
            out_dir=args.out,
            progress=args.progress and sys.stderr.isatty(),
            save_runs=args.save_runs,
        )
    if len(names) > 1:
        print(f"\n{len(names)} experiments, total wall time {time.perf_counter() - total:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
