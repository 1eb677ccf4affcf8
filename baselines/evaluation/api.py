"""The evaluation in Python: validate settings, run them, summarize each.

from baselines.evaluate import evaluate
summary = evaluate("DDI", {"n_uavs": 3}, runs=200, seed=0, jobs=2)
summary = evaluate("DDI", {"n_uavs": 3}, runs=200, backend="ray")   # the same numbers
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

from ..base import make_policy
from .backends import Journal, execute
from .runner import ENVS, Setting
from .stats import summarize_observation, summarize_search

__all__ = ["check_setting", "evaluate", "evaluate_settings"]


def check_setting(setting: Setting, seed: int) -> dict[str, Any]:
    """Build the policy and the environment once and reset both (a dry run), so that unknown
    names, bad arguments and conflicting settings fail before any episode runs.

    Returns:
        ``env_kwargs`` (effective, with the policy's requirements) and ``solver``.
    """
    if setting.env not in ENVS:
        raise ValueError(f"env must be one of {ENVS}, got {setting.env!r}")
    try:
        policy = make_policy(setting.algo, **setting.policy_kwargs)
    except (OSError, ImportError) as exc:  # a saved policy's missing file or library
        raise ValueError(f"{setting.algo}: {exc}") from None
    policy_env = getattr(policy, "env_name", setting.env)
    if policy_env not in (setting.env, "any"):
        raise ValueError(
            f"{setting.algo} is a policy for the {policy_env!r} environment, not {setting.env!r}"
        )
    env_kwargs = policy.env_kwargs(setting.env_kwargs)
    if setting.env == "search":
        from uavsurv_envs import search_v0 as module
    else:
        from uavsurv_envs import observation_v0 as module
    try:
        env = module.parallel_env(**env_kwargs)
    except TypeError as exc:
        raise ValueError(f"invalid {setting.env} environment argument: {exc}") from exc
    _obs, _infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    env.close()
    return {"env_kwargs": env_kwargs, "solver": getattr(policy, "solver", None)}


def evaluate_settings(
    settings: Sequence[Setting],
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    *,
    progress: bool = False,
    desc: str = "episodes",
    backend: str = "local",
    ray_address: str | None = None,
    journal: Journal | None = None,
    resume: bool = False,
) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """Validate every setting, run them all on one backend and summarize each.

    Args:
        settings, runs, seed, jobs: what to run (episode ``i`` of a setting has seed
            ``seed + i``) and on how many workers.
        progress, desc: a progress bar and its label.
        backend, ray_address: ``"local"`` processes or ``"ray"`` tasks
            (:mod:`~baselines.evaluation.backends`); the numbers do not depend on them.
        journal, resume: rows are saved as they arrive; ``resume`` skips the saved ones.

    Returns:
        ``(summaries, rows)``: per setting, the summary (as :func:`evaluate`) and its rows.

    Raises:
        ValueError: an invalid setting (before any episode runs).
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    checked = [check_setting(s, seed) for s in settings]
    start = time.perf_counter()
    all_rows, cpu = execute(settings, runs, seed, jobs, progress=progress, desc=desc,
                            backend=backend, ray_address=ray_address, journal=journal,
                            resume=resume)  # fmt: skip
    wall = time.perf_counter() - start
    summaries = []
    for setting, info, rows, seconds in zip(settings, checked, all_rows, cpu, strict=True):
        if setting.env == "search":
            stats = summarize_search(rows)
        else:
            stats = summarize_observation(rows)
        summary = {
            **dict(setting.tags),
            "algo": setting.algo,
            "env": setting.env,
            "policy_kwargs": dict(setting.policy_kwargs),
            "env_kwargs": info["env_kwargs"],
            "solver": info["solver"],
            "seed": seed,
            **stats,
            "cpu_ms_per_episode": 1000.0 * seconds / len(rows),
        }
        summaries.append(summary)
    for summary in summaries:
        summary["wall_time_all_settings"] = wall
    return summaries, all_rows


def evaluate(
    algo: str,
    env_kwargs: Mapping[str, Any] | None,
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    env: str = "search",
    *,
    policy_kwargs: Mapping[str, Any] | None = None,
    progress: bool = False,
    return_rows: bool = False,
    backend: str = "local",
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Run ``runs`` episodes of ``algo`` and summarize them.

    Episode ``i`` uses seed ``seed + i`` for the env and the policy; results do not depend on
    ``jobs`` (local processes).

    Args:
        algo: :func:`~baselines.make_policy` name (``"DDI"``, ``"ppo:runs/model.zip"``, ...).
        env_kwargs: environment arguments; the policy's required settings are added and a
            conflicting value raises ``ValueError``.
        runs: number of episodes, >= 1.
        seed: seed of the first episode.
        jobs: worker processes, >= 1.
        env: ``"search"`` (``uavsurv/search-v0``) or ``"observation"`` (``observation-v0``).
        policy_kwargs: the policy's keyword arguments (e.g. ``{"theta_minus": 0.1111}``).
        progress: show a tqdm progress bar (if tqdm is installed).
        return_rows: also return the per-episode rows under ``"rows"``.
        backend: ``"local"`` (processes) or ``"ray"`` (tasks on a local Ray or, with
            ``ray_address``, on a cluster); the numbers are the same.

    Returns:
        Always ``algo``, ``env``, ``env_kwargs`` (as used, with the policy's requirements),
        ``policy_kwargs``, ``solver`` (None for policies that do not plan), ``seed``, ``runs``,
        ``wall_time`` and ``cpu_ms_per_episode`` (mean CPU time of an episode in its worker
        process; these two vary from run to run, everything else is reproducible).
        Search env: ``mean_time``, ``std_time``, ``time_ci95``, ``median_time``,
        ``error_rate``, ``error_ci95``, ``fdr``, ``fdr_ci95``, ``truncated_rate``,
        ``mean_obs_std``, ``mean_false_declarations``, ``mean_missed_targets``. Observation env:
        the keys of :func:`baselines.evaluation.stats.summarize_observation` (``g``,
        ``upsilon``, ``psi``, ``cost`` with ``*_ci`` half-widths, ...).

    Raises:
        ValueError: unknown ``algo`` or ``env``, invalid arguments or conflicting settings.
    """
    setting = Setting(algo, dict(env_kwargs or {}), dict(policy_kwargs or {}), env)
    summaries, rows = evaluate_settings([setting], runs, seed, jobs, progress=progress, desc=algo,
                                        backend=backend, ray_address=ray_address)  # fmt: skip
    summary = summaries[0]
    summary["wall_time"] = summary.pop("wall_time_all_settings")
    if return_rows:
        summary["rows"] = rows[0]
    return summary
