"""Reproduction of the thesis's chapter 6 experiments (multi-scale observation, Algorithm 6).

Each ``fig6_x(runs=100, jobs=1, seed=0, out_dir="docs/figures", ...)`` runs ``runs`` episodes
per setting (run ``r`` uses seed ``seed + r``, for every setting, so results do not depend on
``jobs``), writes ``out_dir/fig6_x.png`` and returns the data plotted, with a summary
(:func:`baselines.observation_policies.summarize_observation`) per setting.

Settings follow section 6.3: a 4096 m x 4096 m region, E = 1000, Q = 0.1·I, Q̄ = 1·I, target
speed 5 m/step, ε = 5, UAVs start at the root, unless the figure varies one of them. The
thesis does not give the measurement noise of its figures other than 6.9; ``obs_noise`` = 1 m²
(the env's default) is used.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from baselines.base import make_policy
from baselines.evaluation.runner import run_observation_episode
from baselines.evaluation.stats import summarize_observation, t_quantile

__all__ = ["fig6_4", "fig6_5", "fig6_6", "fig6_7", "fig6_8", "fig6_9", "run_settings"]

BASE_ENV: dict[str, Any] = {"n_uavs": 3, "n_targets": 8, "depth": 5, "alpha": 0.5}

Task = tuple[str, dict[str, Any], dict[str, Any], int, dict[str, bool]]


def _run_task(task: Task) -> dict[str, Any]:
    policy, policy_kwargs, env_kwargs, seed, record = task
    return run_observation_episode(make_policy(policy, **policy_kwargs), env_kwargs, seed, **record)


def run_settings(
    settings: Sequence[Mapping[str, Any]],
    runs: int,
    jobs: int = 1,
    seed: int = 0,
    policy: str = "quadtree-greedy",
    policy_kwargs: Mapping[str, Any] | None = None,
    record_rewards: bool = False,
    record_episode: bool = False,
    record_paths: bool = False,
) -> list[list[dict[str, Any]]]:
    """Run ``runs`` episodes for each env-kwargs dict in ``settings`` (``record_*`` as in
    :func:`~baselines.observation_policies.run_observation_episode`).

    Returns:
        One list of rows per setting, in run order (seed ``seed + r``), whatever ``jobs`` is.
    """
    if runs < 1 or jobs < 1:
        raise ValueError(f"runs and jobs must be >= 1, got runs={runs}, jobs={jobs}")
    record = {
        "record_rewards": record_rewards,
        "record_episode": record_episode,
        "record_paths": record_paths,
    }
    tasks: list[Task] = [
        (policy, dict(policy_kwargs or {}), dict(s), seed + r, record)
        for s in settings
        for r in range(runs)
    ]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            rows = list(pool.map(_run_task, tasks, chunksize=max(1, len(tasks) // (4 * jobs))))
    else:
        rows = [_run_task(t) for t in tasks]
    return [rows[i * runs : (i + 1) * runs] for i in range(len(settings))]


def _env(max_cycles: int, **overrides: Any) -> dict[str, Any]:
    return {**BASE_ENV, "max_cycles": max_cycles, **overrides}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, out_dir: str, name: str) -> str:
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(out_dir, f"{name}.png")
    fig.savefig(path, dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    return path


def fig6_4(
    runs: int = 100,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    max_cycles: int = 1000,
    policy: str = "quadtree-greedy",
) -> dict[str, Any]:
    """Fig. 6.4: observations of each target by quad-tree depth, α = 0.9 and 0.1 (A=3, B=8).

    Returns:
        ``alphas``, ``per_target_depth`` (per α a B x ε list of mean counts over runs),
        ``per_depth`` (per α, ε means), ``summaries`` (per α), ``figure`` (PNG path).
    """
    alphas = (0.9, 0.1)
    settings = [_env(max_cycles, alpha=a) for a in alphas]
    results = run_settings(settings, runs, jobs, seed, policy, record_episode=True)
    per_target, per_depth, summaries = [], [], []
    for rows in results:
        counts = np.array([r["episode"]["observations_per_target_depth"] for r in rows], float)
        per_target.append(counts.mean(axis=0).tolist())
        per_depth.append(counts.sum(axis=1).mean(axis=0).tolist())
        summaries.append(summarize_observation(rows))
    plt = _pyplot()
    eps = BASE_ENV["depth"]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharey=True)
    for ax, alpha, counts in zip(axes, alphas, per_target, strict=True):
        counts = np.asarray(counts)  # (B, ε)
        bottom = np.zeros(len(counts))
        targets = np.arange(1, len(counts) + 1)
        for d in range(eps):
            ax.bar(targets, counts[:, d], bottom=bottom, label=f"d = {d + 1}")
            bottom += counts[:, d]
        ax.set_title(f"α = {alpha}")
        ax.set_xlabel("target j")
        ax.set_xticks(targets)
    axes[0].set_ylabel(f"observations (mean of {runs} runs, E = {max_cycles})")
    axes[1].legend(title="depth", fontsize=8)
    fig.suptitle(f"Fig. 6.4: observations by depth, A = 3, B = 8 ({policy})")
    return {
        "alphas": list(alphas),
        "per_target_depth": per_target,
        "per_depth": per_depth,
        "summaries": summaries,
        "figure": _save(fig, out_dir, "fig6_4"),
    }


def fig6_5(
    runs: int = 100,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    max_cycles: int = 1000,
    policy: str = "quadtree-greedy",
    early: int = 100,
    alphas: Sequence[float] = (0.5, 0.1),
) -> dict[str, Any]:
    """Fig. 6.5: time evolution of the paths of A = 3 UAVs observing B = 8 targets.

    The thesis does not state α for this figure; it is drawn for each of ``alphas`` (0.5, the
    value of Fig. 6.8 and 6.9, and 0.1, Fig. 6.4b's). Each row shows run 0 (seed ``seed``), as
    the thesis shows one run: every UAV's FOV centre and altitude ``z / z0 = 2^(ε - d)``
    (Eq. 6.1) in 3-D over the first ``early`` steps and over the mission, beside the targets'
    ground tracks, and the altitudes over time. The thesis's reading of its run ("U1 and U3
    start observing targets with highest resolution during the first E = 100 time steps; U2
    cannot reduce the altitude") is checked over ``runs`` runs: ``leaf_share_early[α][i]`` is
    the share of runs in which UAV ``i`` reaches the leaves (d = ε) within the first ``early``
    steps, ``mean_depth_early[α][i]`` its mean depth then.

    Returns:
        ``alphas``, ``run0`` (per α: ``depth`` (E, A), ``centre`` (E, A, 2), ``targets``
        (E, B, 2)), ``leaf_share_early``, ``mean_depth_early``, ``summaries``, ``figure``.
    """
    settings = [_env(max_cycles, alpha=alpha) for alpha in alphas]
    eps = settings[0]["depth"]
    results = run_settings(settings, runs, jobs, seed, policy, record_paths=True)
    plt = _pyplot()
    fig = plt.figure(figsize=(15, 4.4 * len(alphas)))
    out: dict[str, Any] = {"alphas": list(alphas), "early": early}
    for key in ("run0", "leaf_share_early", "mean_depth_early", "summaries"):
        out[key] = []
    for row_index, (alpha, rows) in enumerate(zip(alphas, results, strict=True)):
        early_depth = np.array([r["paths"]["depth"][:early] for r in rows], dtype=float)
        out["leaf_share_early"].append((early_depth == eps).any(axis=1).mean(axis=0).tolist())
        out["mean_depth_early"].append(early_depth.mean(axis=(0, 1)).tolist())
        out["summaries"].append(
            summarize_observation([{k: v for k, v in r.items() if k != "paths"} for r in rows])
        )
        run0 = rows[0]["paths"]
        targets_dm = np.round(np.array(run0["targets"]), 1).tolist()  # to 0.1 m, for the JSON
        out["run0"].append({**run0, "targets": targets_dm})
        depth = np.array(run0["depth"], dtype=float)  # (E, A)
        centre = np.array(run0["centre"])  # (E, A, 2)
        targets = np.array(run0["targets"])  # (E, B, 2)
        z = 2.0 ** (eps - depth)
        for k, (steps, label) in enumerate(((early, f"first {early} steps"), (len(depth), "E"))):
            ax = fig.add_subplot(len(alphas), 3, 3 * row_index + k + 1, projection="3d")
            for j in range(targets.shape[1]):
                ax.plot(targets[:steps, j, 0], targets[:steps, j, 1], 0.0, color="0.6", lw=0.6)
            for i in range(depth.shape[1]):
                ax.plot(centre[:steps, i, 0], centre[:steps, i, 1], z[:steps, i], lw=0.9,
                        label=f"U{i + 1}")  # fmt: skip
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_zlabel("z / z0")
            ax.set_title(f"α = {alpha}: paths, {label}")
            if k == 0:
                ax.legend(fontsize=8)
        ax = fig.add_subplot(len(alphas), 3, 3 * row_index + 3)
        t = np.arange(1, len(depth) + 1)
        for i in range(depth.shape[1]):
            ax.step(t, z[:, i], where="post", lw=0.8, label=f"U{i + 1}")
        ax.set_yscale("log", base=2)
        ax.set_xlabel("time step t")
        ax.set_ylabel("z / z0 (Eq. 6.1)")
        ax.set_title(f"α = {alpha}: altitude over time")
        ax.legend(fontsize=8)
    fig.subplots_adjust(wspace=0.3, hspace=0.3)
    fig.suptitle(f"Fig. 6.5: paths of A = 3 UAVs, B = 8 targets, run 0 ({policy})")
    out["figure"] = _save(fig, out_dir, "fig6_5")
    return out


def fig6_6(
    runs: int = 100,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    max_cycles: int = 1000,
    policy: str = "quadtree-greedy",
    n_uavs: Sequence[int] = (1, 3, 5, 10),
    n_targets: Sequence[int] = (10, 20, 40, 100),
    alphas: Sequence[float] = (0.1, 0.5, 0.9),
) -> dict[str, Any]:
    """Fig. 6.6: g against A/B for α = 0.1, 0.5, 0.9 (one line per A, B varied).

    The thesis does not list its A and B values; ``n_uavs`` x ``n_targets`` spans A/B from
    0.01 to 1 by default.

    Returns:
        ``alphas``, ``n_uavs``, ``n_targets``, ``g`` and ``g_ci`` indexed ``[alpha][A][B]``,
        ``summaries`` (same nesting), ``figure``.
    """
    grid = [(al, a, b) for al in alphas for a in n_uavs for b in n_targets]
    settings = [_env(max_cycles, alpha=al, n_uavs=a, n_targets=b) for al, a, b in grid]
    results = iter(run_settings(settings, runs, jobs, seed, policy))
    summaries = [[[summarize_observation(next(results)) for _ in n_targets] for _ in n_uavs]
                 for _ in alphas]  # fmt: skip
    g = [[[s["g"] for s in row] for row in block] for block in summaries]
    g_ci = [[[s["g_ci"] for s in row] for row in block] for block in summaries]
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(alphas), figsize=(4 * len(alphas), 3.6), sharey=True)
    axes = np.atleast_1d(axes)
    for ax, alpha, block, ci in zip(axes, alphas, g, g_ci, strict=True):
        for a, row, err in zip(n_uavs, block, ci, strict=True):
            ratio = [a / b for b in n_targets]
            ax.errorbar(
                ratio, row, yerr=np.nan_to_num(err), marker="o", capsize=2, label=f"A = {a}"
            )
        ax.set_xscale("log")
        ax.set_title(f"α = {alpha}")
        ax.set_xlabel("A / B")
    axes[0].set_ylabel("g (Eq. 3.15)")
    axes[-1].legend(fontsize=8)
    fig.suptitle(f"Fig. 6.6: g against A/B ({policy}, {runs} runs)")
    return {
        "alphas": list(alphas),
        "n_uavs": list(n_uavs),
        "n_targets": list(n_targets),
        "g": g,
        "g_ci": g_ci,
        "summaries": summaries,
        "figure": _save(fig, out_dir, "fig6_6"),
    }


def fig6_7(
    runs: int = 100,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    max_cycles: int = 1000,
    policy: str = "quadtree-greedy",
    depths: Sequence[int] = (1, 2, 3, 4, 5, 6, 7),
    alphas: Sequence[float] = (0.1, 0.5, 0.9, 1.0),
) -> dict[str, Any]:
    """Fig. 6.7: g against the quad-tree's depth ε = 1..7 (A = 3, B = 8), one line per α.

    Returns:
        ``depths``, ``alphas``, ``g`` and ``g_ci`` indexed ``[alpha][depth]``, ``summaries``,
        ``figure``.
    """
    settings = [_env(max_cycles, alpha=al, depth=d) for al in alphas for d in depths]
    results = iter(run_settings(settings, runs, jobs, seed, policy))
    summaries = [[summarize_observation(next(results)) for _ in depths] for _ in alphas]
    g = [[s["g"] for s in row] for row in summaries]
    g_ci = [[s["g_ci"] for s in row] for row in summaries]
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for alpha, row, err in zip(alphas, g, g_ci, strict=True):
        ax.errorbar(
            depths, row, yerr=np.nan_to_num(err), marker="o", capsize=2, label=f"α = {alpha}"
        )
    ax.set_xlabel("quad-tree depth ε")
    ax.set_ylabel("g (Eq. 3.15)")
    ax.legend(fontsize=8)
    ax.set_title(f"Fig. 6.7: effect of the quad-tree size, A = 3, B = 8 ({runs} runs)")
    return {
        "depths": list(depths),
        "alphas": list(alphas),
        "g": g,
        "g_ci": g_ci,
        "summaries": summaries,
        "figure": _save(fig, out_dir, "fig6_7"),
    }


def fig6_8(
    runs: int = 100,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    max_cycles: int = 1000,
    policy: str = "quadtree-greedy",
) -> dict[str, Any]:
    """Fig. 6.8: g_t (Eq. 6.4) over time, UAVs starting at the root vs at random leaves.

    A = 3, B = 8, α = 0.5.

    Returns:
        ``starts``, ``g_t`` (per start, the mean over runs at each step), ``g_t_ci``,
        ``summaries``, ``figure``.
    """
    starts = ("root", "random_leaves")
    settings = [_env(max_cycles, start=s) for s in starts]
    results = run_settings(settings, runs, jobs, seed, policy, record_rewards=True)
    g_t, g_t_ci, summaries = [], [], []
    for rows in results:
        curves = np.array([r["g_t"] for r in rows])  # (runs, E)
        g_t.append(curves.mean(axis=0).tolist())
        n = len(rows)
        ci = t_quantile(n - 1) * curves.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else None
        g_t_ci.append(None if ci is None else ci.tolist())
        summaries.append(summarize_observation(rows))
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    steps = np.arange(1, max_cycles + 1)
    for ax, start, mean, ci in zip(axes, starts, g_t, g_t_ci, strict=True):
        ax.plot(steps, mean, lw=0.8)
        if ci is not None:
            ax.fill_between(steps, np.subtract(mean, ci), np.add(mean, ci), alpha=0.3)
        ax.set_title(f"start = {start}")
        ax.set_xlabel("time step t")
    axes[0].set_ylabel("g_t (Eq. 6.4)")
    fig.suptitle(f"Fig. 6.8: UAV initialization, A = 3, B = 8, α = 0.5 ({runs} runs)")
    return {
        "starts": list(starts),
        "g_t": g_t,
        "g_t_ci": g_t_ci,
        "summaries": summaries,
        "figure": _save(fig, out_dir, "fig6_8"),
    }


def fig6_9(
    runs: int = 100,
    jobs: int = 1,
    seed: int = 0,
    out_dir: str = "docs/figures",
    max_cycles: int = 1000,
    policy: str = "quadtree-greedy",
    noises: Sequence[float] = (0.0, 1.0, 10.0, 100.0, 1e3, 1e4, 1e5),
) -> dict[str, Any]:
    """Fig. 6.9: observation noise ``O = u·I`` against g (a) and cost C (b); A=3, B=8, α=0.5.

    Returns:
        ``noises``, ``g``, ``g_ci``, ``cost``, ``cost_ci`` (per u), ``summaries``, ``figure``.
    """
    settings = [_env(max_cycles, obs_noise=u) for u in noises]
    summaries = [
        summarize_observation(rows) for rows in run_settings(settings, runs, jobs, seed, policy)
    ]
    out = {key: [s[key] for s in summaries] for key in ("g", "g_ci", "cost", "cost_ci")}
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    x = np.arange(len(noises))
    for ax, key, label in zip(axes, ("g", "cost"), ("g (Eq. 3.15)", "C (Eq. 6.6)"), strict=True):
        ax.errorbar(x, out[key], yerr=np.nan_to_num(out[f"{key}_ci"]), marker="o", capsize=2)
        ax.set_xticks(x, [f"{u:g}" for u in noises])
        ax.set_xlabel("u (m²)")
        ax.set_ylabel(label)
    fig.suptitle(f"Fig. 6.9: observation noise, A = 3, B = 8, α = 0.5 ({runs} runs)")
    return {
        "noises": list(noises),
        **out,
        "summaries": summaries,
        "figure": _save(fig, out_dir, "fig6_9"),
    }
