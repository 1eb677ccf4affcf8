"""What every reproduced experiment shares: the description as data, the run with a cache of
shared settings, tables, line figures and the one finishing function that writes the results.

An :class:`Experiment` is data: its name and title, its *sweep* (the swept values, which a
caller may override, e.g. ``sweep={"team": (2,)}`` for a quick run), the settings it runs
(``points(sweep, env)``), its table and its figure. :meth:`Experiment.__call__` runs it:
points -> :func:`run_points` (:func:`baselines.evaluate.evaluate_settings`, every setting run
once per process) -> ``analyse`` -> table and figure -> :func:`finish`.
"""

from __future__ import annotations

import csv
import gzip
import json
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavsurv_envs.search import SearchConfig

from ..evaluation.api import evaluate_settings
from ..evaluation.io import atomic_write, jsonable, write_csv, write_json
from ..evaluation.plots import pyplot
from ..evaluation.settings import Setting
from ..evaluation.tables import format_table

__all__ = [
    "E_PANEL",
    "FDR_PANEL",
    "SUMMARY_COLUMNS",
    "T_PANEL",
    "Experiment",
    "Lines",
    "Options",
    "Point",
    "clear_cache",
    "fmt_t",
    "group_by",
    "lines_experiment",
    "markdown",
    "output_name",
    "run_points",
    "save_figure",
    "setting_table",
]

Point = tuple[dict[str, Any], Setting]
"""A setting of an experiment and the tags that name it in tables (strategy, A, r, ...)."""

T_PANEL = ("mean_time", "time_ci95", "mean search time T (steps)", 1.0)
E_PANEL = ("error_rate", "error_ci95", "error rate e (%)", 100.0)
FDR_PANEL = ("fdr", "fdr_ci95", "FDR", 1.0)
LOST_PANEL = ("mean_lost", "mean_lost_ci95", "UAVs lost per episode", 1.0)
PANELS = {"T": T_PANEL, "e": E_PANEL, "FDR": FDR_PANEL, "lost": LOST_PANEL}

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
    "g",
    "g_ci",
    "upsilon",
    "psi",
    "cost",
    "solver",
    "runs",
    "cpu_ms_per_episode",
)


#: Where an experiment writes by default: a results folder relative to the current folder
#: (``results/`` is git-ignored), so that a run never overwrites the committed figures of
#: ``docs/figures`` unless asked (``out_dir="docs/figures"``, as ``make reproduce`` does).
DEFAULT_OUT = os.path.join("results", "reproduction")


@dataclass(frozen=True)
class Options:
    """How an experiment is run: runs per setting, worker processes, first seed, output, and
    where the episodes run (``backend``: ``"local"`` processes or ``"ray"`` tasks; the numbers
    do not depend on it)."""

    runs: int
    jobs: int = 1
    seed: int = 0
    out_dir: str = DEFAULT_OUT
    progress: bool = False
    save_runs: bool = False
    backend: str = "local"
    ray_address: str | None = None


def output_name(name: str, seed: int) -> str:
    """The file stem of experiment ``name``'s outputs on the seed set starting at ``seed``:
    ``name`` for the first set (seed 0, the files the docs show), ``name_seed<seed>`` for any
    other, so that the outputs of two seed sets never overwrite each other."""
    return name if seed == 0 else f"{name}_seed{seed}"


# -- running, with a per-process cache of shared settings -------------------------------------

_CACHE: dict[str, tuple[dict[str, Any], list[dict[str, Any]]]] = {}


def _cache_key(setting: Setting, runs: int, seed: int) -> str:
    """Settings that give identical episodes share a key: a range that covers the grid is
    unlimited communication."""
    env_kwargs = dict(setting.env_kwargs)
    if setting.env == "search" and "comm_range" in env_kwargs:
        shape = env_kwargs.get("grid_shape", (10, 10))
        zero_range = env_kwargs.get("zero_range", "none")
        covers = SearchConfig.create(
            grid_shape=shape, comm_range=env_kwargs["comm_range"], zero_range=zero_range
        ).range_covers_grid
        if covers:
            env_kwargs["comm_range"] = math.inf
    data = [setting.algo, env_kwargs, dict(setting.policy_kwargs), setting.env]
    data += [setting.trace, setting.premerge, list(setting.record)]
    return json.dumps(jsonable([data, runs, seed]), sort_keys=True)


def run_points(
    points: Sequence[Point], opts: Options, desc: str
) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """Summaries and rows (tagged) of every point, running only the settings not run yet in
    this process; a summary says ``reused`` when it comes from an earlier experiment or from
    an earlier point of this one."""
    keys = [_cache_key(s, opts.runs, opts.seed) for _, s in points]
    todo: dict[str, Setting] = {}
    for key, (_, setting) in zip(keys, points, strict=True):
        if key not in _CACHE:
            todo.setdefault(key, Setting(**{**setting.__dict__, "tags": {}}))
    if todo:
        summaries, rows = evaluate_settings(
            list(todo.values()),
            opts.runs,
            opts.seed,
            opts.jobs,
            progress=opts.progress,
            desc=desc,
            backend=opts.backend,
            ray_address=opts.ray_address,
        )
        for key, summary, group in zip(todo, summaries, rows, strict=True):
            summary.pop("wall_time_all_settings", None)
            _CACHE[key] = (summary, group)
    out_summaries, out_rows = [], []
    seen: set[str] = set()
    for key, (tags, _) in zip(keys, points, strict=True):
        summary, group = _CACHE[key]
        out_summaries.append({**tags, **summary, "reused": key not in todo or key in seen})
        seen.add(key)
        out_rows.append([{**tags, **row} for row in group])
    return out_summaries, out_rows


def clear_cache() -> None:
    """Forget the settings run in this process."""
    _CACHE.clear()


# -- tables and figures -------------------------------------------------------------------------


def fmt_t(s: Mapping[str, Any]) -> str:
    """``T ± CI`` of a summary."""
    ci = s["time_ci95"]
    return f"{s['mean_time']:.1f} ± {ci:.1f}" if math.isfinite(ci) else f"{s['mean_time']:.1f}"


def markdown(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(str(h) for h in header) + " |"]
    lines.append("|" + "|".join("---" for _ in header) + "|")
    lines.extend("| " + " | ".join(str(c) for c in row) + " |" for row in rows)
    return "\n".join(lines)


def setting_table(
    summaries: Sequence[Mapping[str, Any]],
    params: Sequence[str],
    fdr: bool = False,
    solver: bool = False,
) -> tuple[list[str], list[list[Any]]]:
    """The usual table: the setting's parameters, T ± CI, e, (FDR), truncation, (solver)."""
    header = [*params, "T ± 95% CI", "e (%)"] + (["FDR"] if fdr else []) + ["trunc (%)"]
    header += ["solver"] if solver else []
    rows = []
    for s in summaries:
        row = [s[p] for p in params] + [fmt_t(s), f"{100 * s['error_rate']:.1f}"]
        if fdr:
            row.append(f"{s['fdr']:.3f}")
        row.append(f"{100 * s['truncated_rate']:.1f}")
        if solver:
            row.append(s["solver"] or "-")
        rows.append(row)
    return header, rows


def group_by(
    summaries: Sequence[Mapping[str, Any]], key: str
) -> dict[str, list[Mapping[str, Any]]]:
    """Summaries grouped by the value of ``key``, in first-seen order."""
    groups: dict[str, list[Mapping[str, Any]]] = {}
    for s in summaries:
        groups.setdefault(str(s[key]), []).append(s)
    return groups


def save_figure(fig: Any, path: str, title: str | None = None) -> None:
    """Give ``fig`` its title, lay it out, write it to ``path`` (120 dpi) and close it."""
    if title is not None:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    with atomic_write(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=120, bbox_inches="tight")
    pyplot().close(fig)


@dataclass(frozen=True)
class Lines:
    """A figure of lines with CI bars: one line per ``group``, ``x`` on the abscissa, one panel
    per entry of ``panels`` (``"T"``, ``"e"``, ``"FDR"``).

    Attributes:
        xticks: name of the sweep entry whose values are the ticks (None: automatic).
        x_of: the abscissa of a summary when it is not ``summary[x]``.
        styles: matplotlib styles by group label.
    """

    group: str
    x: str
    xlabel: str
    panels: tuple[str, ...] = ("T", "e")
    xticks: str | None = None
    x_of: Callable[[Mapping[str, Any]], float] | None = None
    styles: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def draw(
        self,
        path: str,
        title: str,
        groups: Mapping[str, Sequence[Mapping[str, Any]]],
        sweep: Mapping[str, Any],
    ) -> None:
        plt = pyplot()
        panels = [PANELS[p] for p in self.panels]
        fig, axes = plt.subplots(1, len(panels), figsize=(4.4 * len(panels), 3.6), squeeze=False)
        for ax, (key, ci_key, ylabel, scale) in zip(axes[0], panels, strict=True):
            for label, items in groups.items():
                xs = [self.x_of(s) if self.x_of else s[self.x] for s in items]
                ys = np.array([s[key] for s in items], dtype=float) * scale
                err = np.array([s.get(ci_key, math.nan) for s in items], dtype=float) * scale
                style = {"marker": "o", "capsize": 3, "markersize": 4, **self.styles.get(label, {})}
                ax.errorbar(xs, ys, yerr=np.nan_to_num(err), label=label, **style)
            ax.set_xlabel(self.xlabel)
            ax.set_ylabel(ylabel)
            if self.xticks is not None:
                ax.set_xticks(list(sweep[self.xticks]))
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=8)
        save_figure(fig, path, title)


# -- the experiment -----------------------------------------------------------------------------


@dataclass
class Result:
    """What an experiment's ``analyse`` step adds: a custom table, extra data for the JSON and
    the figure, other groups for a :class:`Lines` figure."""

    header: Sequence[str] | None = None
    table: Sequence[Sequence[Any]] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    groups: Mapping[str, Sequence[Mapping[str, Any]]] | None = None


Analyse = Callable[[list[dict[str, Any]], list[list[dict[str, Any]]], Mapping[str, Any]], Result]
Figure = Callable[[str, str, list[dict[str, Any]], Result, Mapping[str, Any]], None]


@dataclass(frozen=True)
class Experiment:
    """One reproduced table or figure, described as data.

    Attributes:
        name: the command-line name (``"table4_2"``).
        title: the title; ``{key}`` fields are filled from the sweep.
        sweep: the swept values (team sizes, ranges, q ...), overridable when run.
        points: ``points(sweep, env)`` -> the settings; ``env`` is the chapter's env arguments
            (with the caller's overrides).
        env: the chapter's env arguments (``CH4_ENV`` ...).
        params: the columns that name a setting in the default table.
        figure: a :class:`Lines` description or ``figure(path, title, summaries, result,
            sweep)``.
        analyse: ``analyse(summaries, rows, sweep)`` -> :class:`Result` (extra columns of
            the summaries may be set in place).
        csv_params: the parameter columns of ``<name>.csv``.
        fdr, solver: add those columns to the default table.
        default_runs: runs per setting when none is given.
        description: one line for ``--help`` and the docs.
    """

    name: str
    title: str
    sweep: Mapping[str, Any]
    points: Callable[[Mapping[str, Any], Mapping[str, Any]], list[Point]]
    env: Mapping[str, Any]
    params: Sequence[str]
    figure: Lines | Figure
    analyse: Analyse | None = None
    csv_params: Sequence[str] = ()
    fdr: bool = False
    solver: bool = False
    default_runs: int = 1000
    description: str = ""

    def __call__(
        self,
        runs: int | None = None,
        jobs: int = 1,
        seed: int = 0,
        out_dir: str = DEFAULT_OUT,
        progress: bool = False,
        save_runs: bool = False,
        sweep: Mapping[str, Any] | None = None,
        env: Mapping[str, Any] | None = None,
        backend: str = "local",
        ray_address: str | None = None,
    ) -> dict[str, Any]:
        """Run the experiment and write its results (see :func:`finish`).

        Args:
            runs: runs per setting (``default_runs`` if None).
            jobs, seed, out_dir, progress, save_runs, backend, ray_address: see
                :class:`Options`.
            sweep: overrides of the swept values (e.g. ``{"team": (2,)}``).
            env: overrides of the chapter's env arguments (e.g. a smaller grid).

        Raises:
            ValueError: an unknown sweep key.
        """
        unknown = sorted(set(sweep or {}) - set(self.sweep))
        if unknown:
            raise ValueError(f"{self.name}: unknown sweep keys {unknown}; known {list(self.sweep)}")
        opts = Options(
            self.default_runs if runs is None else runs,
            jobs,
            seed,
            out_dir,
            progress,
            save_runs,
            backend,
            ray_address,
        )
        values = {**self.sweep, **(sweep or {})}
        start = time.perf_counter()
        summaries, rows = run_points(
            self.points(values, {**self.env, **(env or {})}), opts, self.name
        )
        result = self.analyse(summaries, rows, values) if self.analyse else Result()
        wall = time.perf_counter() - start
        if result.table is None:
            header, table = setting_table(summaries, self.params, self.fdr, self.solver)
        else:
            header, table = list(result.header or []), list(result.table)
        title = self.title.format(**values)
        if isinstance(self.figure, Lines):
            lines = self.figure
            groups = result.groups or group_by(summaries, lines.group)

            def figure(path: str) -> None:
                lines.draw(path, title, groups, values)
        else:
            draw = self.figure

            def figure(path: str) -> None:
                draw(path, title, summaries, result, values)

        return finish(
            self.name,
            title,
            summaries,
            rows,
            header,
            table,
            figure,
            opts,
            wall,
            result.extra,
            list(self.csv_params) or list(self.params),
        )


def lines_experiment(
    x: str,
    xlabel: str,
    *,
    panels: tuple[str, ...] = ("T", "e"),
    xticks: str | None = None,
    x_of: Callable[[Mapping[str, Any]], float] | None = None,
    **fields: Any,
) -> Experiment:
    """An experiment drawn as lines, one per label against ``x`` (a :class:`Lines` figure of
    ``panels``): its table names each point by label and ``x``, its CSV also by algorithm.
    ``fields`` are the other :class:`Experiment` fields (name, title, sweep, points, env ...)."""
    figure = Lines("label", x, xlabel, panels=panels, xticks=xticks, x_of=x_of)
    return Experiment(params=["label", x], figure=figure, csv_params=["label", x, "algo"], **fields)


def finish(
    name: str,
    title: str,
    summaries: list[dict[str, Any]],
    rows: list[list[dict[str, Any]]],
    header: Sequence[str],
    table: Sequence[Sequence[Any]],
    figure: Callable[[str], None],
    opts: Options,
    wall: float,
    extra: Mapping[str, Any],
    csv_params: Sequence[str],
) -> dict[str, Any]:
    """Write ``name``'s PNG, CSV (one row per setting), JSON (summaries, set-up, timings,
    ``extra``), Markdown table (and with ``save_runs`` every episode's row), each atomically,
    under the stem :func:`output_name` (``<name>`` for seed 0, ``<name>_seed<seed>``
    otherwise); print the table.

    Returns:
        The JSON's content: ``name``, ``title``, ``runs``, ``seed``, ``jobs``, ``wall_time``,
        ``cpu_time_episodes``, ``cpu_time_episodes_run_now``, ``command``, ``summaries``, the
        ``extra`` keys, ``figure``, ``table``.
    """
    os.makedirs(opts.out_dir, exist_ok=True)
    stem = os.path.join(opts.out_dir, output_name(name, opts.seed))
    figure(stem + ".png")
    write_csv(
        stem + ".csv",
        [
            {**{p: s.get(p) for p in csv_params}, **{c: s[c] for c in SUMMARY_COLUMNS if c in s}}
            for s in summaries
        ],
    )
    text = format_table(table, header)
    with atomic_write(stem + ".md") as handle:
        handle.write(
            f"{title}\n\n{markdown(table, header)}\n\n{opts.runs} runs per setting, "
            f"seed {opts.seed}.\n"
        )
    if opts.save_runs:
        drop = ("obs_std_trace", "g_t", "paths", "episode")
        flat = [{k: v for k, v in r.items() if k not in drop} for g in rows for r in g]
        keys: list[str] = []
        for row in flat:
            keys.extend(k for k in row if k not in keys)
        with (
            atomic_write(stem + "_runs.csv.gz", "wb") as raw,
            gzip.open(raw, "wt", newline="") as handle,
        ):
            writer = csv.DictWriter(handle, fieldnames=keys)
            writer.writeheader()
            writer.writerows(flat)
    cpu = sum(s.get("cpu_ms_per_episode", 0.0) * s["runs"] for s in summaries) / 1000.0
    cpu_now = (
        sum(s.get("cpu_ms_per_episode", 0.0) * s["runs"] for s in summaries if not s.get("reused"))
        / 1000.0
    )
    result = {
        "name": name,
        "title": title,
        "runs": opts.runs,
        "seed": opts.seed,
        "jobs": opts.jobs,
        "wall_time": wall,
        "cpu_time_episodes": cpu,
        "cpu_time_episodes_run_now": cpu_now,
        "command": f"python -m baselines.reproduce {name} --runs {opts.runs} --jobs {opts.jobs}"
        + (f" --seed {opts.seed}" if opts.seed else ""),
        "summaries": summaries,
        **extra,
        "figure": stem + ".png",
        "table": text,
    }
    write_json(stem + ".json", result)
    print(
        f"\n{title}\n{text}\n{opts.runs} runs per setting; wall time {wall:.1f} s with "
        f"{opts.jobs} jobs (CPU time of the episodes {cpu:.1f} s, {cpu_now:.1f} s of it run now, "
        f"the rest reused from earlier experiments of this process); {stem}.png"
    )
    return result
