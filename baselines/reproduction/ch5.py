"""Chapter 5 (section 5.4.1): decision making, the planners against the sweeps.

Set-up: 10 x 10 cells, targets uniformly random, all UAVs and the ground station start at
(1, 1) 1-based = (0, 0), r = 14 (unlimited on 10 x 10), B = 1, M = 1, θ− = 0.5, p = 0.9,
q = 0.2, θ+ = 0.99, built-in TSP/MTSP solver, unless the figure varies them. US, CS and DCS
also start at the ground station. All maps are merged by BU with simultaneous observations fused
(``merge_simultaneous="fuse"``, the env's default); ``fig5_6_simultaneous`` adds Eq. 4.3's
lowest-index tie (``"lowest_index"``). Our readings are marked *.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsurv_envs import scenarios

from ..evaluation.plots import pyplot
from ..evaluation.settings import Setting
from .common import (
    E_PANEL,
    FDR_PANEL,
    T_PANEL,
    Experiment,
    Lines,
    Point,
    Result,
    group_by,
    lines_experiment,
    save_figure,
)

__all__ = ["CH5_ENV", "CH5_POLICY", "EXPERIMENTS"]

#: Section 5.4.1: the env arguments of every chapter-5 experiment.
CH5_ENV: dict[str, Any] = scenarios.get("ch5")  # the preset is the one source

#: The planners' parameters of section 5.4.1.
CH5_POLICY: dict[str, dict[str, Any]] = {
    "CCT": {"M": 1},
    "CDI": {"theta_minus": 0.5},
    "DDI": {"theta_minus": 0.5},
    "DCI": {"theta_minus": 0.5},
}

TEAM = (2, 3, 4, 5)
RANGES = (0, 1, 2, 3, 4, 6, 8, 10, 12, 14)
FIG5_10_RANGES = (0, 1, 2, 3, 4, 6, 8, 10, 14)
GRID_SIZES = tuple(range(4, 21, 2))
TARGETS = (1, 2, 3, 4, 5)


def point(
    env: Mapping[str, Any], algo: str, n_uavs: int, label: str | None = None, **overrides: Any
) -> Point:
    """One chapter-5 setting of ``algo`` with ``n_uavs`` UAVs; ``M`` and ``theta_minus`` in
    ``overrides`` are the policy's, the rest the env's."""
    policy_kwargs = dict(CH5_POLICY.get(algo, {}))
    for key in ("M", "theta_minus"):
        if key in overrides:
            policy_kwargs[key] = overrides.pop(key)
    env_kwargs = {**env, "n_uavs": n_uavs, **overrides}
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


def _panel_grid(
    path: str,
    title: str,
    columns: list[tuple[list, str, str, Any]],
    panels: tuple,
    legend_all: bool,
) -> None:
    """Panels ``rows x columns``: each column a set of summaries grouped by label against one
    x key; each row one of ``panels``."""
    plt = pyplot()
    fig, axes = plt.subplots(
        len(panels),
        len(columns),
        figsize=(4.4 * len(columns) - 0.2, 3.4 * len(panels)),
        squeeze=False,
    )
    for col, (part, x_key, xlabel, ticks) in enumerate(columns):
        for label, items in group_by(part, "label").items():
            for row, (key, ci, ylabel, scale) in enumerate(panels):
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
                ax.set_xticks(list(ticks))
                ax.grid(alpha=0.3)
        if legend_all:
            axes[0][col].legend(fontsize=8)
    if not legend_all:
        axes[0][0].legend(fontsize=8)
    save_figure(fig, path, title)


# -- Fig. 5.4 -----------------------------------------------------------------------------------


def _fig5_4_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    variants = [("CCT", "M", m) for m in sweep["M"]]
    variants += [(a, "theta_minus", t) for a in ("CDI", "DDI") for t in sweep["theta_minus"]]
    return [
        point(env, algo, n, f"{algo} {'M' if key == 'M' else 'θ−'}={value}", **{key: value})
        for algo, key, value in variants
        for n in sweep["team"]
    ]


def _fig5_4_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    columns = [
        ([s for s in summaries if s["algo"] == algo], "n_uavs", "number of UAVs A", sweep["team"])
        for algo in ("CCT", "CDI", "DDI")
    ]
    _panel_grid(path, title, columns, (T_PANEL, E_PANEL), legend_all=True)


FIG5_4 = Experiment(
    name="fig5_4",
    title="Fig. 5.4: thresholds M (CCT) and θ− (CDI, DDI) against A (B = 1, r = 14)",
    description="T and e against A for CCT with M = 1, 2, 3 and CDI, DDI with θ− = 0.5, 0.1111",
    sweep={"team": TEAM, "M": (1, 2, 3), "theta_minus": (0.5, 0.1111)},
    env=CH5_ENV,
    points=_fig5_4_points,
    params=["label", "n_uavs"],
    figure=_fig5_4_figure,
    solver=True,
    csv_params=["label", "n_uavs", "algo"],
)


# -- Fig. 5.5, 5.6, 5.8, 5.10 (lines) -----------------------------------------------------------

FIG5_5 = lines_experiment(
    "comm_range",
    "communication range r (cells)",
    xticks="ranges",
    name="fig5_5",
    title="Fig. 5.5: T against r, A = 2, B = 1, θ− = 0.5",
    description="T against r = 0 ... 14* for CCT, CDI, DDI, DCI, A = 2",
    sweep={"algos": ("CCT", "CDI", "DDI", "DCI"), "ranges": RANGES, "n_uavs": 2},
    env=CH5_ENV,
    points=lambda sweep, env: [
        point(env, a, sweep["n_uavs"], comm_range=float(r))
        for a in sweep["algos"]
        for r in sweep["ranges"]
    ],
    solver=True,
)

FIG5_6 = lines_experiment(
    "n_uavs",
    "number of UAVs A",
    xticks="team",
    name="fig5_6",
    title="Fig. 5.6: comparison of algorithms, B = 1, M = 1, θ− = 0.5, r = 14",
    description="T and e against A = 2 ... 5 for US, CS, DCS, CCT, CDI, DDI",
    sweep={"algos": ("US", "CS", "DCS", "CCT", "CDI", "DDI"), "team": TEAM},
    env=CH5_ENV,
    points=lambda sweep, env: [point(env, a, n) for a in sweep["algos"] for n in sweep["team"]],
    solver=True,
)


def _fig5_6_simultaneous_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    out = []
    for reading in ("fuse", "lowest_index"):
        extra = {} if reading == "fuse" else {"merge_simultaneous": reading}
        for algo in sweep["algos"]:
            label = algo if reading == "fuse" else f"{algo} (lowest index)"
            for n in sweep["team"]:
                tags, setting = point(env, algo, n, label, **extra)
                out.append(({**tags, "merge_simultaneous": reading}, setting))
    return out


FIG5_6_SIMULTANEOUS = Experiment(
    name="fig5_6_simultaneous",
    title="Fig. 5.6 under both readings of simultaneous observations (BU): fused (default) and "
    "Eq. 4.3's lowest-index tie",
    description="Fig. 5.6's CS, DCS, CCT, CDI, DDI with merge_simultaneous='fuse' (default) and "
    "'lowest_index'",
    sweep={"algos": ("CS", "DCS", "CCT", "CDI", "DDI"), "team": TEAM},
    env=CH5_ENV,
    points=_fig5_6_simultaneous_points,
    params=["label", "n_uavs"],
    figure=Lines("label", "n_uavs", "number of UAVs A", xticks="team"),
    solver=True,
    csv_params=["label", "merge_simultaneous", "n_uavs", "algo"],
)

FIG5_8 = lines_experiment(
    "grid",
    "search region (cells)",
    x_of=lambda s: s["env_kwargs"]["grid_shape"][0] * s["env_kwargs"]["grid_shape"][1],
    name="fig5_8",
    title="Fig. 5.8: T and e against the number of cells, A = 3, B = 1, r = ∞",
    description="T and e against the grid, 4 x 4 ... 20 x 20, A = 3, CCT, CDI, DDI, r = ∞*",
    sweep={"algos": ("CCT", "CDI", "DDI"), "sizes": GRID_SIZES, "n_uavs": 3},
    env=CH5_ENV,
    points=lambda sweep, env: [
        point(env, a, sweep["n_uavs"], grid_shape=(n, n), comm_range=math.inf)
        for a in sweep["algos"]
        for n in sweep["sizes"]
    ],
    solver=True,
)

FIG5_10 = lines_experiment(
    "comm_range",
    "communication range r (cells)",
    panels=("T", "e", "FDR"),
    xticks="ranges",
    name="fig5_10",
    title="Fig. 5.10: DDI, T, e, FDR against r, B = 3, θ− = 0.5",
    description="T, e, FDR of DDI against r, B = 3, A = 2 ... 5*",
    sweep={"team": TEAM, "ranges": FIG5_10_RANGES, "n_targets": 3},
    env=CH5_ENV,
    points=lambda sweep, env: [
        point(env, "DDI", n, f"DDI A={n}", n_targets=sweep["n_targets"], comm_range=float(r))
        for n in sweep["team"]
        for r in sweep["ranges"]
    ],
    fdr=True,
    solver=True,
)


# -- Fig. 5.7: the distribution of the observations ----------------------------------------------


FIG5_7_ENV: dict[str, Any] = scenarios.get("fig5_7")
"""Fig. 5.7's set-up (A, B = 0, E) from its preset, the one source (chapter 5's env otherwise)."""


def _fig5_7_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    out = []
    for algo in sweep["algos"]:
        tags, setting = point(env, algo, sweep["n_uavs"], n_targets=FIG5_7_ENV["n_targets"],
                              max_cycles=sweep["steps"])  # fmt: skip
        out.append((tags, Setting(**{**setting.__dict__, "trace": True})))
    return out


def _fig5_7_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    steps = sweep["steps"]
    sigma_mean, sigma_sd, sigma_run0 = {}, {}, {}
    for s, group in zip(summaries, rows, strict=True):
        traces = np.array([r["obs_std_trace"] for r in group], dtype=float)  # (runs, E)
        sigma_mean[s["label"]] = traces.mean(axis=0).tolist()
        sigma_sd[s["label"]] = traces.std(axis=0).tolist()
        sigma_run0[s["label"]] = traces[0].tolist()
        s["sigma_half"] = sigma_mean[s["label"]][steps // 2 - 1]
        s["sigma_final"] = sigma_mean[s["label"]][-1]
    quarter, half = max(1, steps // 4), max(1, steps // 2)
    header = ["algorithm", f"σ at t = {quarter}", f"σ at t = {half}", f"σ at t = {steps}"]
    header.append(f"σ at t = {steps}, run 0")
    table = [
        [lab, *(f"{m[t - 1]:.2f}" for t in (quarter, half, steps)), f"{sigma_run0[lab][-1]:.2f}"]
        for lab, m in sigma_mean.items()
    ]
    extra = {
        "sigma_mean": sigma_mean,
        "sigma_sd": sigma_sd,
        "sigma_run0": sigma_run0,
        "runs_traced": len(rows[0]),
    }
    return Result(header, table, extra)


def _fig5_7_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    steps = sweep["steps"]
    sigma_mean, sigma_sd = result.extra["sigma_mean"], result.extra["sigma_sd"]
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    t = np.arange(1, steps + 1)
    for label in sigma_mean:
        mean, sd = np.array(sigma_mean[label]), np.array(sigma_sd[label])
        (line,) = axes[0].plot(t, mean, label=label)
        axes[0].fill_between(t, mean - sd, mean + sd, alpha=0.15, color=line.get_color())
        axes[1].plot(t, result.extra["sigma_run0"][label], label=label)
    axes[0].set_title(f"mean ± sd over {result.extra['runs_traced']} runs")
    axes[1].set_title("a single run (run 0)")
    for ax in axes:
        ax.set_xlabel("time step t")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("σ of observations per cell")
    axes[0].legend(fontsize=8)
    save_figure(fig, path, title)


FIG5_7 = Experiment(
    name="fig5_7",
    title="Fig. 5.7: std of the observations per cell over E = {steps} steps, A = {n_uavs}, "
    f"B = {FIG5_7_ENV['n_targets']}",
    description=f"σ of the observations per cell over E = {FIG5_7_ENV['max_cycles']} steps, "
    f"A = {FIG5_7_ENV['n_uavs']}, B = {FIG5_7_ENV['n_targets']}",
    sweep={
        "algos": ("CCT", "CDI", "DDI", "DCS"),
        "steps": FIG5_7_ENV["max_cycles"],
        "n_uavs": FIG5_7_ENV["n_uavs"],
    },
    env=CH5_ENV,
    points=_fig5_7_points,
    params=["label"],
    analyse=_fig5_7_analyse,
    figure=_fig5_7_figure,
    csv_params=["label", "n_uavs", "sigma_half", "sigma_final"],
)


# -- Fig. 5.9: multiple targets -----------------------------------------------------------------


def _fig5_9_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    points = [point(env, a, n, n_targets=3) for a in sweep["algos"] for n in sweep["team"]]
    points += [point(env, a, 3, n_targets=b) for a in sweep["algos"] for b in sweep["targets"]]
    return points


def _fig5_9_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    n_first = len(sweep["algos"]) * len(sweep["team"])
    columns = [
        (summaries[:n_first], "n_uavs", "number of UAVs A (B = 3)", sweep["team"]),
        (summaries[n_first:], "n_targets", "number of targets B (A = 3)", sweep["targets"]),
    ]
    _panel_grid(path, title, columns, (T_PANEL, E_PANEL, FDR_PANEL), legend_all=False)


FIG5_9 = Experiment(
    name="fig5_9",
    title="Fig. 5.9: T, e, FDR against A (B = 3) and against B (A = 3), r = 14",
    description="T, e, FDR of CCT, CDI, DDI against A (B = 3) and B = 1 ... 5* (A = 3)",
    sweep={"algos": ("CCT", "CDI", "DDI"), "team": TEAM, "targets": TARGETS},
    env=CH5_ENV,
    points=_fig5_9_points,
    params=["label", "n_uavs", "n_targets"],
    figure=_fig5_9_figure,
    fdr=True,
    solver=True,
    csv_params=["label", "n_uavs", "n_targets", "algo"],
)

#: Chapter 5's experiments by name.
EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (FIG5_4, FIG5_5, FIG5_6, FIG5_7, FIG5_8, FIG5_9, FIG5_10, FIG5_6_SIMULTANEOUS)
}
