"""Chapter 4 (section 4.4): the merging strategies with sweep mobility.

Set-up: 10 x 10 cells, one stationary target at (6, 7) 1-based = (5, 6) 0-based, UAVs start at
random cells, sweep mobility (the ``sweep`` policy: the lawnmower with the random initial leg
of section 5.4.1*), p = 0.9, q = 0.2, θ+ = 0.99, w = 0.7 (WIOG). Strategies: UC =
``merge="none"``, BU = ``"bu"``, AVG = ``"avg"``, WIOG = ``"wiog"``, SDS = ``"sdm"``; AVG and
WIOG read Eq. 4.4 as printed (the env's default ``avg_unvisited="literal"``; ``table4_2_unvisited``
and ``fig4_9_unvisited`` add the option ``"ignore"``). UC does not communicate, so it is run
once per team size and shown for every r. Our readings are marked *.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from uavsurv_envs import scenarios

from ..evaluation.io import atomic_write
from ..evaluation.plots import pyplot
from ..evaluation.settings import Setting
from ..evaluation.stats import percent_gain
from .common import Experiment, Lines, Point, Result, fmt_t, save_figure

__all__ = ["CH4_ENV", "EXPERIMENTS", "STRATEGIES", "THESIS_TABLE4_2", "plot_table4_2"]

#: Section 4.4: the env arguments of every chapter-4 experiment (team size, q, r, merge vary).
CH4_ENV: dict[str, Any] = scenarios.get("ch4")  # the preset is the one source

#: The thesis's strategy names (Table 4.2) and the env's merge strategies.
STRATEGIES: dict[str, str] = {"UC": "none", "BU": "bu", "AVG": "avg", "WIOG": "wiog", "SDS": "sdm"}
MERGED = [s for s in STRATEGIES if s != "UC"]

#: Table 4.2 of the thesis: percent gain over UC, ``[r][A] = (BU, AVG, WIOG, SDS)``.
THESIS_TABLE4_2: dict[int, dict[int, tuple[float, float, float, float]]] = {
    2: {
        2: (15.6, -7.2, 14.7, 36.7),
        3: (20.4, -2.1, 16.2, 48.0),
        4: (39.6, 5.80, 28.7, 67.6),
        5: (41.6, 8.00, 29.7, 70.9),
    },
    6: {
        2: (30.9, 22.9, 32.6, 37.0),
        3: (50.6, 14.5, 36.8, 52.3),
        4: (64.0, 23.9, 51.3, 68.6),
        5: (70.0, 40.0, 61.1, 69.5),
    },
    14: {
        2: (39.8, 27.4, 32.1, 39.9),
        3: (54.5, 23.1, 33.1, 52.0),
        4: (63.5, 25.6, 43.8, 64.8),
        5: (69.4, 37.0, 57.8, 69.8),
    },
}

TEAM = (2, 3, 4, 5)
Q_VALUES = tuple(round(0.05 * k, 2) for k in range(1, 10))
RANGES = (0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 14)
UC_STYLE = {"UC": {"linestyle": "--", "color": "black"}}


def point(env: Mapping[str, Any], n_uavs: int, strategy: str, **overrides: Any) -> Point:
    """One chapter-4 setting: the sweep with ``strategy``'s merge and ``n_uavs`` UAVs."""
    env_kwargs = {**env, "n_uavs": n_uavs, "merge": STRATEGIES[strategy], **overrides}
    if strategy == "UC":
        env_kwargs["comm_range"] = 0.0  # no communication at all; r does not matter
    tags = {
        "strategy": strategy,
        "n_uavs": n_uavs,
        "q": env_kwargs["q"],
        "comm_range": env_kwargs["comm_range"],
    }
    return tags, Setting("sweep", env_kwargs)


def _gain_axes(axes: Any, titles: Sequence[str], team: Sequence[int]) -> None:
    """The common frame of the gain panels: zero line, titles, team-size ticks, labels."""
    for ax, title in zip(axes, titles, strict=True):
        ax.axhline(0, color="black", lw=0.8)
        ax.set_title(title)
        ax.set_xticks(list(team))
        ax.set_xlabel("number of UAVs A")
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("gain over UC (%)")


def _thesis_gain(r: int, a: int, strategy: str) -> float:
    return THESIS_TABLE4_2[r][a][MERGED.index(strategy)]


# -- Table 4.2 ----------------------------------------------------------------------------------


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
            ax.plot(
                xs,
                [thesis[r][a][m] for a in team],
                "o",
                mfc="white",
                mec="black",
                ms=6,
                mew=1.2,
                zorder=3,
                label="thesis" if k == 0 else None,
            )
    _gain_axes(axes, [f"r = {r}" for r in ranges], team)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8)
    fig.suptitle("Table 4.2: percent gain in T over uncoordinated search (p = 0.9, q = 0.2)")
    fig.tight_layout(rect=(0, 0, 1 - 1.3 / (4.2 * len(ranges) + 1.4), 1))
    with atomic_write(path, "wb") as handle:
        fig.savefig(handle, format="png", dpi=120)
    plt.close(fig)


def _table4_2_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    points = [point(env, a, "UC") for a in sweep["team"]]
    points += [
        point(env, a, s, comm_range=float(r))
        for r in sweep["ranges"]
        for a in sweep["team"]
        for s in MERGED
    ]
    return points


def _table4_2_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    team, ranges = sweep["team"], sweep["ranges"]
    uc = {s["n_uavs"]: s for s in summaries[: len(team)]}
    gains: dict[int, dict[int, dict[str, float]]] = {r: {a: {} for a in team} for r in ranges}
    thesis: dict[int, dict[int, dict[str, float]]] = {r: {a: {} for a in team} for r in ranges}
    for s in summaries[len(team) :]:
        r, a = int(s["comm_range"]), s["n_uavs"]
        s["gain"] = percent_gain(uc[a]["mean_time"], s["mean_time"])
        s["thesis_gain"] = _thesis_gain(r, a, s["strategy"])
        gains[r][a][s["strategy"]] = s["gain"]
        thesis[r][a][s["strategy"]] = s["thesis_gain"]
    header = ["r", "A", "T (UC)"] + [f"{m} ours / thesis" for m in MERGED]
    table = [
        [r, a, fmt_t(uc[a])] + [f"{gains[r][a][m]:+.1f} / {thesis[r][a][m]:+.1f}" for m in MERGED]
        for r in ranges
        for a in team
    ]
    return Result(header, table, {"gains": gains, "thesis": thesis})


def _table4_2_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    plot_table4_2(path, result.extra["gains"], result.extra["thesis"])


TABLE4_2 = Experiment(
    name="table4_2",
    title="Table 4.2: percent gain in T over UC, ((T_UC - T) / T_UC) * 100, p = 0.9, q = 0.2",
    description="percent gain over UC of BU, AVG, WIOG, SDS, r = 2, 6, 14, A = 2 ... 5",
    sweep={"team": TEAM, "ranges": tuple(sorted(THESIS_TABLE4_2))},
    env=CH4_ENV,
    points=_table4_2_points,
    params=["strategy", "n_uavs", "comm_range"],
    analyse=_table4_2_analyse,
    figure=_table4_2_figure,
    csv_params=["strategy", "n_uavs", "comm_range", "gain", "thesis_gain"],
)


# -- Table 4.2's AVG and WIOG under two readings of one rule --------------------------------------

READINGS = ("all", "outdated")
"""``merge_receivers``: who takes an AVG/WIOG merge (the default first)."""
UNVISITED_READINGS = ("literal", "ignore")
"""``avg_unvisited``: Eq. 4.4 as printed (the default) and the option that leaves unvisited 0.5
values out of the mean."""


def _readings_experiment(
    name: str, param: str, readings: Sequence[str], title: str, description: str
) -> Experiment:
    """Table 4.2's AVG and WIOG with the env argument ``param`` at each of ``readings`` (the
    first is the env's default, whose settings are Table 4.2's own), their gains, the thesis's
    and the error rates side by side."""

    def points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
        out = [point(env, a, "UC") for a in sweep["team"]]
        for reading in readings:
            extra = {} if reading == readings[0] else {param: reading}
            for r in sweep["ranges"]:
                for a in sweep["team"]:
                    for strategy in ("AVG", "WIOG"):
                        tags, setting = point(env, a, strategy, comm_range=float(r), **extra)
                        out.append(({**tags, param: reading}, setting))
        return out

    def analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
        team, ranges = sweep["team"], sweep["ranges"]
        uc = {s["n_uavs"]: s for s in summaries[: len(team)]}
        gains: dict[str, dict[int, dict[int, dict[str, float]]]] = {
            reading: {r: {a: {} for a in team} for r in ranges} for reading in readings
        }
        by_key = {}
        for s in summaries[len(team) :]:
            r, a = int(s["comm_range"]), s["n_uavs"]
            s["gain"] = percent_gain(uc[a]["mean_time"], s["mean_time"])
            s["thesis_gain"] = _thesis_gain(r, a, s["strategy"])
            gains[s[param]][r][a][s["strategy"]] = s["gain"]
            by_key[s[param], r, a, s["strategy"]] = s
        header = ["r", "A", "T (UC)"]
        for strategy in ("AVG", "WIOG"):
            header += [f"{strategy} {reading}" for reading in readings]
            header += [f"{strategy} thesis", f"e {strategy} {' / '.join(readings)} (%)"]
        table = []
        for r in ranges:
            for a in team:
                row: list[Any] = [r, a, fmt_t(uc[a])]
                for strategy in ("AVG", "WIOG"):
                    mine = [by_key[reading, r, a, strategy] for reading in readings]
                    row += [f"{m['gain']:+.1f}" for m in mine]
                    row += [f"{mine[0]['thesis_gain']:+.1f}",
                            " / ".join(f"{100 * m['error_rate']:.1f}" for m in mine)]  # fmt: skip
                table.append(row)
        thesis = {
            r: {a: dict(zip(MERGED, THESIS_TABLE4_2[r][a], strict=True)) for a in team}
            for r in ranges
        }
        return Result(header, table, {"gains": gains, "thesis": thesis})

    def figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
        gains, thesis = result.extra["gains"], result.extra["thesis"]
        team, ranges = sweep["team"], sweep["ranges"]
        plt = pyplot()
        fig, axes = plt.subplots(1, len(ranges), figsize=(4.2 * len(ranges), 3.6), sharey=True)
        axes = np.atleast_1d(axes)
        for ax, r in zip(axes, ranges, strict=True):
            for k, strategy in enumerate(("AVG", "WIOG")):
                color = f"C{k}"
                for reading, style in zip(readings, ("-o", "--s"), strict=False):
                    ys = [gains[reading][r][a][strategy] for a in team]
                    ax.plot(team, ys, style, color=color, label=f"{strategy} {reading}")
                ax.plot(team, [thesis[r][a][strategy] for a in team], "x", color=color, ms=8,
                        mew=2, label=f"{strategy} thesis")  # fmt: skip
        _gain_axes(axes, [f"r = {r}" for r in ranges], team)
        axes[0].legend(fontsize=7)
        save_figure(fig, path, title)

    return Experiment(
        name=name,
        title=title,
        description=description,
        sweep={"team": TEAM, "ranges": tuple(sorted(THESIS_TABLE4_2))},
        env=CH4_ENV,
        points=points,
        params=["strategy", param, "n_uavs", "comm_range"],
        analyse=analyse,
        figure=figure,
        csv_params=["strategy", param, "n_uavs", "comm_range", "gain", "thesis_gain"],
    )


TABLE4_2_OUTDATED = _readings_experiment(
    "table4_2_outdated",
    "merge_receivers",
    READINGS,
    "Table 4.2, AVG and WIOG: who merges, every triggered holder or only outdated ones",
    "Table 4.2's AVG and WIOG with merge_receivers='all' (default) and 'outdated'",
)

TABLE4_2_UNVISITED = _readings_experiment(
    "table4_2_unvisited",
    "avg_unvisited",
    UNVISITED_READINGS,
    "Table 4.2, AVG and WIOG: Eq. 4.4 as printed ('literal') and unvisited values left out "
    "('ignore')",
    "Table 4.2's AVG and WIOG with avg_unvisited='literal' (default, Eq. 4.4) and 'ignore'",
)


# -- Table 4.2 diagnostic: declaring before the merge ---------------------------------------------


def _premerge_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    points = [point(env, a, "UC") for a in sweep["team"]]
    for strategy in ("AVG", "WIOG"):
        for a in sweep["team"]:
            tags, setting = point(env, a, strategy, comm_range=14.0)
            points.append((tags, Setting(**{**setting.__dict__, "premerge": True})))
    return points


def _premerge_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    team = sweep["team"]
    uc = {s["n_uavs"]: s for s in summaries[: len(team)]}
    table = []
    for s in summaries[len(team) :]:
        a, ref = s["n_uavs"], uc[s["n_uavs"]]["mean_time"]
        s["gain"] = percent_gain(ref, s["mean_time"])
        s["premerge_gain"] = percent_gain(ref, s["premerge_mean_time"])
        s["thesis_gain"] = _thesis_gain(14, a, s["strategy"])
        table.append(
            [
                s["strategy"],
                a,
                fmt_t(uc[a]),
                fmt_t(s),
                f"{s['premerge_mean_time']:.1f} ± {s['premerge_time_ci95']:.1f}",
                f"{s['gain']:+.1f}",
                f"{s['premerge_gain']:+.1f}",
                f"{s['thesis_gain']:+.1f}",
                f"{100 * s['error_rate']:.1f}",
                f"{100 * s['premerge_error_rate']:.1f}",
            ]
        )
    header = [
        "strategy",
        "A",
        "T (UC)",
        "T (after merge)",
        "T (also before merge)",
        "gain after",
        "gain before",
        "gain thesis",
        "e after (%)",
        "e before (%)",
    ]
    return Result(header, table)


def _premerge_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    team = sweep["team"]
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), sharey=True)
    for ax, strategy in zip(axes, ("AVG", "WIOG"), strict=True):
        mine = [s for s in summaries[len(team) :] if s["strategy"] == strategy]
        for key, label, marker in (
            ("gain", "ours, declared after the merge (env)", "o"),
            ("premerge_gain", "ours, also declared before the merge", "s"),
            ("thesis_gain", "thesis (Table 4.2)", "x"),
        ):
            ax.plot(team, [s[key] for s in mine], marker=marker, label=label)
    _gain_axes(axes, [f"{strategy}, r = 14" for strategy in ("AVG", "WIOG")], team)
    axes[0].legend(fontsize=7)
    save_figure(fig, path, title)


TABLE4_2_PREMERGE = Experiment(
    name="table4_2_premerge",
    title="Table 4.2 diagnostic: declaring on the own map before the merge (r = 14)",
    description="AVG and WIOG at r = 14 with the threshold also checked before the merge",
    sweep={"team": TEAM},
    env=CH4_ENV,
    points=_premerge_points,
    params=["strategy", "n_uavs"],
    analyse=_premerge_analyse,
    figure=_premerge_figure,
    csv_params=[
        "strategy",
        "n_uavs",
        "comm_range",
        "gain",
        "premerge_gain",
        "thesis_gain",
        "premerge_mean_time",
        "premerge_time_ci95",
        "premerge_error_rate",
    ],
)


# -- Fig. 4.5 - 4.9 -----------------------------------------------------------------------------


def _q_experiment(name: str, fig_no: str, n_uavs: int) -> Experiment:
    def points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
        return [point(env, sweep["n_uavs"], s, q=q) for s in STRATEGIES for q in sweep["q"]]

    return Experiment(
        name=name,
        title=f"Fig. {fig_no}: T and e against q, A = {{n_uavs}}, p = 0.9, r = ∞ (sweep, "
        "target (6, 7))",
        description=f"T and e against q = 0.05 ... 0.45*, A = {n_uavs}, r = ∞",
        sweep={"n_uavs": n_uavs, "q": Q_VALUES},
        env=CH4_ENV,
        points=points,
        params=["strategy", "q"],
        figure=Lines("strategy", "q", "false-alarm probability q", styles=UC_STYLE),
        csv_params=["strategy", "n_uavs", "q"],
    )


def _fig4_7_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    return [point(env, 1, "UC")] + [point(env, a, s) for s in STRATEGIES for a in sweep["team"]]


def _fig4_7_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    single = summaries[0]  # with one UAV there is nothing to merge: every strategy is UC
    groups = {s: [single] + [x for x in summaries[1:] if x["strategy"] == s] for s in STRATEGIES}
    return Result(groups=groups)


FIG4_7 = Experiment(
    name="fig4_7",
    title="Fig. 4.7: T and e against A, p = 0.9, q = 0.2, r = ∞ (sweep, target (6, 7))",
    description="T and e against A = 1 ... 5, q = 0.2, r = ∞",
    sweep={"team": TEAM, "ticks": (1, *TEAM)},
    env=CH4_ENV,
    points=_fig4_7_points,
    params=["strategy", "n_uavs"],
    analyse=_fig4_7_analyse,
    figure=Lines("strategy", "n_uavs", "number of UAVs A", xticks="ticks", styles=UC_STYLE),
    csv_params=["strategy", "n_uavs"],
)


def _r_experiment(name: str, fig_no: str, n_uavs: int) -> Experiment:
    def points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
        a = sweep["n_uavs"]
        return [point(env, a, "UC")] + [
            point(env, a, s, comm_range=float(r)) for s in MERGED for r in sweep["ranges"]
        ]

    def analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
        groups: dict[str, Sequence[Mapping[str, Any]]] = {
            "UC": [{**summaries[0], "comm_range": r} for r in sweep["ranges"]]
        }
        for s in summaries[1:]:
            groups.setdefault(s["strategy"], []).append(s)  # type: ignore[union-attr]
        return Result(groups=groups)

    return Experiment(
        name=name,
        title=f"Fig. {fig_no}: T and e against r, A = {{n_uavs}}, p = 0.9, q = 0.2 (sweep)",
        description=f"T and e against r = 0 ... 14*, A = {n_uavs}",
        sweep={"n_uavs": n_uavs, "ranges": RANGES},
        env=CH4_ENV,
        points=points,
        params=["strategy", "comm_range"],
        analyse=analyse,
        figure=Lines(
            "strategy",
            "comm_range",
            "communication range r (cells)",
            xticks="ranges",
            styles=UC_STYLE,
        ),
        csv_params=["strategy", "n_uavs", "comm_range"],
    )


def _fig4_9_unvisited_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    a = sweep["n_uavs"]
    tags, setting = point(env, a, "UC")
    out = [({**tags, "avg_unvisited": "-", "label": "UC"}, setting)]
    for reading in UNVISITED_READINGS:
        extra = {} if reading == UNVISITED_READINGS[0] else {"avg_unvisited": reading}
        for strategy in ("AVG", "WIOG"):
            for r in sweep["ranges"]:
                tags, setting = point(env, a, strategy, comm_range=float(r), **extra)
                label = f"{strategy} ({'Eq. 4.4' if reading == 'literal' else reading})"
                out.append(({**tags, "avg_unvisited": reading, "label": label}, setting))
    return out


def _fig4_9_unvisited_analyse(
    summaries: list[dict], rows: list, sweep: Mapping[str, Any]
) -> Result:
    groups: dict[str, Sequence[Mapping[str, Any]]] = {
        "UC": [{**summaries[0], "comm_range": r} for r in sweep["ranges"]]
    }
    for s in summaries[1:]:
        groups.setdefault(s["label"], []).append(s)  # type: ignore[union-attr]
    return Result(groups=groups)


FIG4_9_UNVISITED = Experiment(
    name="fig4_9_unvisited",
    title="Fig. 4.9, AVG and WIOG under both readings of unvisited cells, A = {n_uavs}, p = 0.9, "
    "q = 0.2 (sweep)",
    description="Fig. 4.9's AVG and WIOG with avg_unvisited='literal' (default) and 'ignore'",
    sweep={"n_uavs": 5, "ranges": RANGES},
    env=CH4_ENV,
    points=_fig4_9_unvisited_points,
    params=["strategy", "avg_unvisited", "comm_range"],
    analyse=_fig4_9_unvisited_analyse,
    figure=Lines(
        "label",
        "comm_range",
        "communication range r (cells)",
        xticks="ranges",
        styles={
            **UC_STYLE,
            "AVG (ignore)": {"linestyle": "--", "color": "C0"},
            "AVG (Eq. 4.4)": {"color": "C0"},
            "WIOG (ignore)": {"linestyle": "--", "color": "C1"},
            "WIOG (Eq. 4.4)": {"color": "C1"},
        },
    ),
    csv_params=["strategy", "avg_unvisited", "n_uavs", "comm_range"],
)


#: Chapter 4's experiments by name, in the order ``ch4`` runs them.
EXPERIMENTS: dict[str, Experiment] = {
    e.name: e
    for e in (
        TABLE4_2,
        _q_experiment("fig4_5", "4.5", 2),
        _q_experiment("fig4_6", "4.6", 5),
        FIG4_7,
        _r_experiment("fig4_8", "4.8", 2),
        _r_experiment("fig4_9", "4.9", 5),
        TABLE4_2_PREMERGE,
        TABLE4_2_OUTDATED,
        TABLE4_2_UNVISITED,
        FIG4_9_UNVISITED,
    )
}
