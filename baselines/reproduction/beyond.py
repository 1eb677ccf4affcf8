"""Experiments beyond the thesis (its chapter 7's future work): the baselines against UAV loss,
flight time, a no-fly zone and delayed links, on common random numbers (docs/beyond.md).

Set-up: chapter 5's (:data:`BEYOND_ENV`, the preset ``ch5``: 10 x 10 cells, one random target,
UAVs and the ground station at (0, 0), p = 0.9, q = 0.2, θ+ = 0.99) with the feature varied,
the planners with chapter 5's parameters, and the market-based ``auction`` baseline. A run in
which every UAV is lost counts in T with ``max_cycles`` (it never finishes its search, like a
truncated run). 200 runs per setting.

* ``beyond_failures``: T, e and the UAVs lost against ``uav_failure_prob``, A = 4, r = 14.
* ``beyond_flight_time``: T, e and the UAVs lost against ``flight_time`` (``recharge_steps=5``),
  A = 3, r = 14.
* ``beyond_no_fly``: every search baseline on a 12 x 12 grid, open and with a 4 x 4 no-fly zone
  in its middle, A = 3, r = ∞.
* ``beyond_delay``: T and e against ``comm_delay``, A = 4, r = 4 (links come and go), with BU
  merging (the chapters') and with SDM (sensed data: every reading counted once).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsurv_envs import scenarios

from ..evaluation.plots import pyplot
from ..evaluation.settings import Setting
from .ch5 import CH5_POLICY
from .common import (
    PANELS,
    Experiment,
    Point,
    Result,
    group_by,
    lines_experiment,
    save_figure,
    setting_table,
)

__all__ = ["BEYOND_ENV", "EXPERIMENTS", "NO_FLY_ZONE"]

BEYOND_ENV: dict[str, Any] = scenarios.get("ch5")
NO_FLY_ZONE = [(r, c) for r in range(4, 8) for c in range(4, 8)]
"""The 4 x 4 no-fly zone of ``beyond_no_fly`` (0-based cells), in the middle of 12 x 12."""

PLANNERS = ("CCT", "CDI", "DDI", "auction")


def point(env: Mapping[str, Any], algo: str, label: str | None = None, **over: Any) -> Point:
    """One setting of ``algo``; ``over`` are env arguments (also the point's tags)."""
    env_kwargs = {**env, **over}
    tags = {"label": label or algo, "algo": algo, "n_uavs": env_kwargs["n_uavs"], **over}
    return tags, Setting(algo, env_kwargs, dict(CH5_POLICY.get(algo, {})))


def _lost_table(param: str) -> Any:
    """``analyse`` of the loss experiments: the 95 % half-width of the mean number of lost UAVs
    (Student-t over the runs) in the summaries, and a table with the UAVs lost, the runs in
    which every UAV was lost (counted in T with ``max_cycles``) and the runs that missed the
    target beside T, e and the truncations."""

    def analyse(summaries: list[dict[str, Any]], rows: list, sweep: Mapping[str, Any]) -> Result:
        from ..evaluation.stats import mean_ci

        for s, group in zip(summaries, rows, strict=True):
            lost = [r.get("n_lost", 0) for r in group]
            s["mean_lost"], _, s["mean_lost_ci95"] = mean_ci(np.array(lost, dtype=float))
        header, table = setting_table(summaries, ["label", param])
        header = [*header, "lost ± 95% CI", "all lost (%)", "missed (%)"]
        for row, s in zip(table, summaries, strict=True):
            row += [
                f"{s['mean_lost']:.2f} ± {np.nan_to_num(s['mean_lost_ci95']):.2f}",
                f"{100 * s.get('all_lost_rate', 0.0):.1f}",
                f"{100 * s['mean_missed_targets']:.1f}",
            ]
        return Result(header=header, table=table)

    return analyse


FAILURES = (0.0, 0.002, 0.005, 0.01, 0.02)
FLIGHT_TIMES = (20, 30, 45, 60, 90)
DELAYS = (0, 1, 2, 4, 8)


def _loss_experiment(x: str, values: str, xlabel: str, **fields: Any) -> Experiment:
    """A loss experiment: T, e and the UAVs lost (:func:`_lost_table`) of every algorithm of the
    sweep against the env argument ``x``, whose values are the sweep's ``values``."""
    return lines_experiment(
        x,
        xlabel,
        panels=("T", "e", "lost"),
        points=lambda sweep, env: [
            point(env, a, **{x: v}) for a in sweep["algos"] for v in sweep[values]
        ],
        analyse=_lost_table(x),
        default_runs=200,
        **fields,
    )


BEYOND_FAILURES = _loss_experiment(
    "uav_failure_prob",
    "probs",
    "failure probability per UAV and step",
    name="beyond_failures",
    title="UAV loss: T, e and the UAVs lost against the failure probability per step (A = 4)",
    description="T, e and UAVs lost against uav_failure_prob, CCT, CDI, DDI, auction",
    sweep={"algos": PLANNERS, "probs": FAILURES},
    env={**BEYOND_ENV, "n_uavs": 4},
)

BEYOND_FLIGHT_TIME = _loss_experiment(
    "flight_time",
    "flight_times",
    "flight time on a full battery (steps)",
    xticks="flight_times",
    name="beyond_flight_time",
    title="Flight time: T, e and the UAVs lost against the flight time (A = 3, 5 steps to "
    "recharge)",
    description="T, e and UAVs lost against flight_time, CCT, CDI, DDI, DCS, auction",
    sweep={"algos": (*PLANNERS, "DCS"), "flight_times": FLIGHT_TIMES},
    env={**BEYOND_ENV, "n_uavs": 3, "recharge_steps": 5},
)


def _no_fly_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    out = []
    for algo in sweep["algos"]:
        for zone in ("open", "no-fly zone"):
            over: dict[str, Any] = {"zone": zone}
            tags, setting = point(env, algo, **over)
            kwargs = {k: v for k, v in setting.env_kwargs.items() if k != "zone"}
            if zone != "open":
                kwargs["no_fly_cells"] = NO_FLY_ZONE
            out.append((tags, Setting(algo, kwargs, setting.policy_kwargs)))
    return out


def _no_fly_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), squeeze=False)
    zones = group_by(summaries, "zone")
    algos = list(sweep["algos"])
    width = 0.38
    for ax, (key, ci, ylabel, scale) in zip(axes[0], (PANELS["T"], PANELS["e"]), strict=True):
        for k, (zone, items) in enumerate(zones.items()):
            by_algo = {s["algo"]: s for s in items}
            xs = np.arange(len(algos)) + (k - 0.5) * width
            ys = [by_algo[a][key] * scale for a in algos]
            err = [np.nan_to_num(by_algo[a][ci]) * scale for a in algos]
            ax.bar(xs, ys, width, yerr=err, capsize=3, label=zone)
        ax.set_xticks(range(len(algos)), algos, rotation=30, ha="right")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, axis="y")
    axes[0][0].legend(fontsize=8)
    save_figure(fig, path, title)


BEYOND_NO_FLY = Experiment(
    name="beyond_no_fly",
    title="A 4 x 4 no-fly zone in the middle of 12 x 12 cells: T and e of every search baseline "
    "(A = 3, r = ∞)",
    description="T and e of US, CS, DCS, CCT, CDI, DDI, auction, open and with a no-fly zone",
    sweep={"algos": ("US", "CS", "DCS", "CCT", "CDI", "DDI", "auction")},
    env={**BEYOND_ENV, "n_uavs": 3, "grid_shape": (12, 12), "comm_range": math.inf},
    points=_no_fly_points,
    params=["label", "zone"],
    figure=_no_fly_figure,
    csv_params=["label", "zone", "algo"],
    default_runs=200,
)


def _delay_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    """Every algorithm at every delay, with BU (the chapters' merge) and then with each other
    merge of ``sweep["merges"]`` (labelled ``"<algo> (SDM)"`` ...)."""
    out = []
    for merge in sweep["merges"]:
        for algo in sweep["algos"]:
            label = algo if merge == "bu" else f"{algo} ({merge.upper()})"
            extra = {} if merge == "bu" else {"merge": merge}
            for d in sweep["delays"]:
                tags, setting = point(env, algo, label, comm_delay=d, **extra)
                if merge != "bu":  # the algorithm run with another merge (baselines.with_merge)
                    policy = {**setting.policy_kwargs, "merge": merge}
                    setting = Setting(algo, setting.env_kwargs, policy)
                out.append(({**tags, "merge": merge}, setting))
    return out


BEYOND_DELAY = lines_experiment(
    "comm_delay",
    "link delay (steps)",
    xticks="delays",
    name="beyond_delay",
    title="Delayed links: T and e against the link delay (A = 4, r = 4), BU and SDM merging",
    description="T and e against comm_delay, CS, DCS, DDI, auction, r = 4, BU and SDM",
    sweep={"algos": ("CS", "DCS", "DDI", "auction"), "delays": DELAYS, "merges": ("bu", "sdm")},
    env={**BEYOND_ENV, "n_uavs": 4, "comm_range": 4.0},
    points=_delay_points,
    default_runs=200,
)

EXPERIMENTS: dict[str, Experiment] = {
    e.name: e for e in (BEYOND_FAILURES, BEYOND_FLIGHT_TIME, BEYOND_NO_FLY, BEYOND_DELAY)
}
