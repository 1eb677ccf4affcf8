"""Chapter 6 (section 6.3): multi-scale observation of moving targets with Algorithm 6.

Set-up: a 4096 m x 4096 m region, E = 1000, Q = 0.1·I, Q̄ = 1·I, target speed 5 m/step,
ε = 5, A = 3, B = 8, α = 0.5, UAVs start at the root, unless the figure varies one of them;
policy ``quadtree-greedy`` (Algorithm 6). The thesis does not give the measurement noise of its
figures other than 6.9; ``obs_noise`` = 1 m² (the env's default) is used. 100 runs per setting.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from uavsurv_envs import scenarios

from ..evaluation.plots import pyplot
from ..evaluation.settings import Setting
from ..evaluation.stats import t_quantile
from .common import Experiment, Point, Result, save_figure

__all__ = ["CH6_ENV", "EXPERIMENTS"]

#: Section 6.3: the env arguments of every chapter-6 experiment.
CH6_ENV: dict[str, Any] = scenarios.get("ch6")  # the preset is the one source
POLICY = "quadtree-greedy"


def point(env: Mapping[str, Any], policy: str, record: tuple[str, ...] = (), **over: Any) -> Point:
    """One chapter-6 setting (tags: the overridden env arguments)."""
    env_kwargs = {**env, **over}
    tags = {k: env_kwargs[k] for k in ("alpha", "n_uavs", "n_targets", "depth")} | over
    return tags, Setting(policy, env_kwargs, env="observation", record=record)


def _against(param: str, values: str, record: tuple[str, ...] = (), **fields: Any) -> Experiment:
    """A chapter-6 experiment of Algorithm 6 against the env argument ``param``, whose values are
    the sweep's ``values``; every setting records ``record``; 100 runs per setting."""
    return Experiment(
        env=CH6_ENV,
        points=lambda sweep, env: [point(env, POLICY, record, **{param: v}) for v in sweep[values]],
        params=[param],
        default_runs=100,
        **fields,
    )


def _g_table(summaries: list[dict], params: list[str]) -> tuple[list[str], list[list[Any]]]:
    header = [*params, "g ± 95% CI", "Υ/(B·E)", "Ψ/(B·E)", "C"]
    rows = [
        [s[p] for p in params]
        + [
            f"{s['g']:.4f} ± {s['g_ci']:.4f}",
            f"{s['upsilon']:.4f}",
            f"{s['psi']:.4f}",
            f"{s['cost']:.0f}",
        ]
        for s in summaries
    ]
    return header, rows


# -- Fig. 6.4: observations by depth ------------------------------------------------------------


def _fig6_4_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    per_target, per_depth = [], []
    for group in rows:
        counts = np.array([r["episode"]["observations_per_target_depth"] for r in group], float)
        per_target.append(counts.mean(axis=0).tolist())
        per_depth.append(counts.sum(axis=1).mean(axis=0).tolist())
    eps = len(per_depth[0])
    header = ["α", *(f"d = {d}" for d in range(1, eps + 1)), "g"]
    table = [
        [s["alpha"], *(f"{v:.1f}" for v in depth), f"{s['g']:.4f}"]
        for s, depth in zip(summaries, per_depth, strict=True)
    ]
    extra = {
        "alphas": list(sweep["alphas"]),
        "per_target_depth": per_target,
        "per_depth": per_depth,
    }
    return Result(header, table, extra)


def _fig6_4_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    plt = pyplot()
    per_target = result.extra["per_target_depth"]
    fig, axes = plt.subplots(1, len(per_target), figsize=(5 * len(per_target), 3.8), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, alpha, counts in zip(axes, sweep["alphas"], per_target, strict=True):
        counts = np.asarray(counts)  # (B, ε)
        bottom = np.zeros(len(counts))
        targets = np.arange(1, len(counts) + 1)
        for d in range(counts.shape[1]):
            ax.bar(targets, counts[:, d], bottom=bottom, label=f"d = {d + 1}")
            bottom += counts[:, d]
        ax.set_title(f"α = {alpha}")
        ax.set_xlabel("target j")
        ax.set_xticks(targets)
    axes[0].set_ylabel(f"observations (mean of {summaries[0]['runs']} runs)")
    axes[-1].legend(title="depth", fontsize=8)
    save_figure(fig, path, title)


FIG6_4 = _against(
    "alpha",
    "alphas",
    ("episode",),
    name="fig6_4",
    title="Fig. 6.4: observations by depth, A = 3, B = 8 (Algorithm 6)",
    description="observations of each target by quad-tree depth, α = 0.9 and 0.1",
    sweep={"alphas": (0.9, 0.1)},
    analyse=_fig6_4_analyse,
    figure=_fig6_4_figure,
)


# -- Fig. 6.5: paths of one run -----------------------------------------------------------------


def _fig6_5_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    early, eps = sweep["early"], summaries[0]["env_kwargs"]["depth"]
    extra: dict[str, Any] = {"alphas": list(sweep["alphas"]), "early": early}
    for key in ("run0", "leaf_share_early", "mean_depth_early"):
        extra[key] = []
    for group in rows:
        early_depth = np.array([r["paths"]["depth"][:early] for r in group], dtype=float)
        extra["leaf_share_early"].append((early_depth == eps).any(axis=1).mean(axis=0).tolist())
        extra["mean_depth_early"].append(early_depth.mean(axis=(0, 1)).tolist())
        run0 = group[0]["paths"]
        targets = np.round(np.array(run0["targets"]), 1).tolist()  # to 0.1 m, for the JSON
        extra["run0"].append({**run0, "targets": targets})
    header = [
        "α",
        "UAV",
        f"reaches the leaves within {early} steps (share of runs)",
        f"mean depth over the first {early} steps",
    ]
    table = [
        [alpha, f"U{i + 1}", f"{share[i]:.2f}", f"{depth[i]:.2f}"]
        for alpha, share, depth in zip(
            sweep["alphas"], extra["leaf_share_early"], extra["mean_depth_early"], strict=True
        )
        for i in range(len(share))
    ]
    return Result(header, table, extra)


def _fig6_5_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    alphas, early = sweep["alphas"], sweep["early"]
    eps = summaries[0]["env_kwargs"]["depth"]
    plt = pyplot()
    fig = plt.figure(figsize=(15, 4.4 * len(alphas)))
    for row, (alpha, run0) in enumerate(zip(alphas, result.extra["run0"], strict=True)):
        depth = np.array(run0["depth"], dtype=float)  # (E, A)
        centre = np.array(run0["centre"])  # (E, A, 2)
        targets = np.array(run0["targets"])  # (E, B, 2)
        z = 2.0 ** (eps - depth)
        for k, (steps, label) in enumerate(((early, f"first {early} steps"), (len(depth), "E"))):
            ax = fig.add_subplot(len(alphas), 3, 3 * row + k + 1, projection="3d")
            for j in range(targets.shape[1]):
                ax.plot(targets[:steps, j, 0], targets[:steps, j, 1], 0.0, color="0.6", lw=0.6)
            for i in range(depth.shape[1]):
                ax.plot(
                    centre[:steps, i, 0],
                    centre[:steps, i, 1],
                    z[:steps, i],
                    lw=0.9,
                    label=f"U{i + 1}",
                )
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_zlabel("z / z0")
            ax.set_title(f"α = {alpha}: paths, {label}")
            if k == 0:
                ax.legend(fontsize=8)
        ax = fig.add_subplot(len(alphas), 3, 3 * row + 3)
        t = np.arange(1, len(depth) + 1)
        for i in range(depth.shape[1]):
            ax.step(t, z[:, i], where="post", lw=0.8, label=f"U{i + 1}")
        ax.set_yscale("log", base=2)
        ax.set_xlabel("time step t")
        ax.set_ylabel("z / z0 (Eq. 6.1)")
        ax.set_title(f"α = {alpha}: altitude over time")
        ax.legend(fontsize=8)
    save_figure(fig, path, title)


FIG6_5 = _against(
    "alpha",
    "alphas",
    ("paths",),
    name="fig6_5",
    title="Fig. 6.5: paths of A = 3 UAVs, B = 8 targets, run 0 (Algorithm 6)",
    description="paths of one run (α = 0.5 and 0.1: the thesis does not state α) and, over the "
    "runs, which UAVs reach the leaves in the first 100 steps",
    sweep={"alphas": (0.5, 0.1), "early": 100},
    analyse=_fig6_5_analyse,
    figure=_fig6_5_figure,
)


# -- Fig. 6.6: g against A/B --------------------------------------------------------------------


def _fig6_6_points(sweep: Mapping[str, Any], env: Mapping[str, Any]) -> list[Point]:
    return [
        point(env, POLICY, alpha=al, n_uavs=a, n_targets=b)
        for al in sweep["alphas"]
        for a in sweep["n_uavs"]
        for b in sweep["n_targets"]
    ]


def _nested(summaries: list[dict], key: str, sizes: tuple[int, ...]) -> list:
    values = [s[key] for s in summaries]
    for size in reversed(sizes[1:]):
        values = [values[i : i + size] for i in range(0, len(values), size)]
    return values


def _g_grid(
    summaries: list[dict],
    sweep: Mapping[str, Any],
    params: list[str],
    axes: tuple[str, ...],
    listed: tuple[str, ...],
) -> Result:
    """The g table of ``params`` and, for the JSON and the figure, the sweep's ``listed``
    values, then g and its CI nested by the sweep's ``axes`` (the order of the points)."""
    sizes = tuple(len(sweep[key]) for key in axes)
    header, table = _g_table(summaries, params)
    extra = {key: list(sweep[key]) for key in listed}
    extra["g"] = _nested(summaries, "g", sizes)
    extra["g_ci"] = _nested(summaries, "g_ci", sizes)
    return Result(header, table, extra)


def _fig6_6_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    axes = ("alphas", "n_uavs", "n_targets")
    return _g_grid(summaries, sweep, ["alpha", "n_uavs", "n_targets"], axes, axes)


def _fig6_6_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    alphas, n_uavs, n_targets = sweep["alphas"], sweep["n_uavs"], sweep["n_targets"]
    plt = pyplot()
    fig, axes = plt.subplots(1, len(alphas), figsize=(4 * len(alphas), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, alpha, block, ci in zip(
        axes, alphas, result.extra["g"], result.extra["g_ci"], strict=True
    ):
        for a, row, err in zip(n_uavs, block, ci, strict=True):
            ax.errorbar(
                [a / b for b in n_targets],
                row,
                yerr=np.nan_to_num(err),
                marker="o",
                capsize=2,
                label=f"A = {a}",
            )
        ax.set_xscale("log")
        ax.set_title(f"α = {alpha}")
        ax.set_xlabel("A / B")
    axes[0].set_ylabel("g (Eq. 3.15)")
    axes[-1].legend(fontsize=8)
    save_figure(fig, path, title)


FIG6_6 = Experiment(
    name="fig6_6",
    title="Fig. 6.6: g against A/B (Algorithm 6)",
    description="g against A/B for α = 0.1, 0.5, 0.9 (the thesis gives no A, B values: A/B "
    "spans 0.01 to 1)",
    sweep={"alphas": (0.1, 0.5, 0.9), "n_uavs": (1, 3, 5, 10), "n_targets": (10, 20, 40, 100)},
    env=CH6_ENV,
    points=_fig6_6_points,
    params=["alpha", "n_uavs", "n_targets"],
    analyse=_fig6_6_analyse,
    figure=_fig6_6_figure,
    default_runs=100,
)


# -- Fig. 6.7: the size of the quad-tree --------------------------------------------------------


def _fig6_7_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    return _g_grid(summaries, sweep, ["alpha", "depth"], ("alphas", "depths"), ("depths", "alphas"))


def _fig6_7_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for alpha, row, err in zip(
        sweep["alphas"], result.extra["g"], result.extra["g_ci"], strict=True
    ):
        ax.errorbar(
            sweep["depths"],
            row,
            yerr=np.nan_to_num(err),
            marker="o",
            capsize=2,
            label=f"α = {alpha}",
        )
    ax.set_xlabel("quad-tree depth ε")
    ax.set_ylabel("g (Eq. 3.15)")
    ax.legend(fontsize=8)
    ax.set_title(title)
    save_figure(fig, path)


FIG6_7 = Experiment(
    name="fig6_7",
    title="Fig. 6.7: effect of the quad-tree size, A = 3, B = 8",
    description="g against the depth ε = 1 ... 7, one line per α",
    sweep={"depths": (1, 2, 3, 4, 5, 6, 7), "alphas": (0.1, 0.5, 0.9, 1.0)},
    env=CH6_ENV,
    points=lambda sweep, env: [
        point(env, POLICY, alpha=al, depth=d) for al in sweep["alphas"] for d in sweep["depths"]
    ],
    params=["alpha", "depth"],
    analyse=_fig6_7_analyse,
    figure=_fig6_7_figure,
    default_runs=100,
)


# -- Fig. 6.8: the start nodes ------------------------------------------------------------------


def _fig6_8_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    g_t, g_t_ci = [], []
    for group in rows:
        curves = np.array([r["g_t"] for r in group])  # (runs, E)
        g_t.append(curves.mean(axis=0).tolist())
        n = len(group)
        ci = t_quantile(n - 1) * curves.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else None
        g_t_ci.append(None if ci is None else ci.tolist())
    header = ["start", "g ± 95% CI", "mean g_t, t ≤ 50", "mean g_t, t > 500"]
    table = [
        [
            s["start"],
            f"{s['g']:.4f} ± {s['g_ci']:.4f}",
            f"{np.mean(c[:50]):.4f}",
            f"{np.mean(c[500:]) if len(c) > 500 else float('nan'):.4f}",
        ]
        for s, c in zip(summaries, g_t, strict=True)
    ]
    return Result(header, table, {"starts": list(sweep["starts"]), "g_t": g_t, "g_t_ci": g_t_ci})


def _fig6_8_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    plt = pyplot()
    starts = sweep["starts"]
    fig, axes = plt.subplots(1, len(starts), figsize=(5 * len(starts), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, start, mean, ci in zip(
        axes, starts, result.extra["g_t"], result.extra["g_t_ci"], strict=True
    ):
        steps = np.arange(1, len(mean) + 1)
        ax.plot(steps, mean, lw=0.8)
        if ci is not None:
            ax.fill_between(steps, np.subtract(mean, ci), np.add(mean, ci), alpha=0.3)
        ax.set_title(f"start = {start}")
        ax.set_xlabel("time step t")
    axes[0].set_ylabel("g_t (Eq. 6.4)")
    save_figure(fig, path, title)


FIG6_8 = _against(
    "start",
    "starts",
    ("rewards",),
    name="fig6_8",
    title="Fig. 6.8: UAV initialization, A = 3, B = 8, α = 0.5",
    description="g_t over time, UAVs starting at the root vs at random leaves",
    sweep={"starts": ("root", "random_leaves")},
    analyse=_fig6_8_analyse,
    figure=_fig6_8_figure,
)


# -- Fig. 6.9: observation noise ----------------------------------------------------------------


def _fig6_9_analyse(summaries: list[dict], rows: list, sweep: Mapping[str, Any]) -> Result:
    header, table = _g_table(summaries, ["obs_noise"])
    extra = {"noises": list(sweep["noises"])}
    extra.update({key: [s[key] for s in summaries] for key in ("g", "g_ci", "cost", "cost_ci")})
    return Result(header, table, extra)


def _fig6_9_figure(path: str, title: str, summaries: list, result: Result, sweep: Any) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    x = np.arange(len(sweep["noises"]))
    for ax, key, label in zip(axes, ("g", "cost"), ("g (Eq. 3.15)", "C (Eq. 6.6)"), strict=True):
        ax.errorbar(
            x,
            result.extra[key],
            yerr=np.nan_to_num(result.extra[f"{key}_ci"]),
            marker="o",
            capsize=2,
        )
        ax.set_xticks(x, [f"{u:g}" for u in sweep["noises"]])
        ax.set_xlabel("u (m²)")
        ax.set_ylabel(label)
    save_figure(fig, path, title)


FIG6_9 = _against(
    "obs_noise",
    "noises",
    name="fig6_9",
    title="Fig. 6.9: observation noise, A = 3, B = 8, α = 0.5",
    description="g and the cost C against the measurement noise O = u·I",
    sweep={"noises": (0.0, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5)},
    analyse=_fig6_9_analyse,
    figure=_fig6_9_figure,
)

#: Chapter 6's experiments by name.
EXPERIMENTS: dict[str, Experiment] = {
    e.name: e for e in (FIG6_4, FIG6_5, FIG6_6, FIG6_7, FIG6_8, FIG6_9)
}
