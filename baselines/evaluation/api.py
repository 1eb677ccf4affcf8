"""The evaluation in Python: validate settings, run them, summarize each.

from baselines.evaluate import evaluate
summary = evaluate("DDI", {"n_uavs": 3}, runs=200, seed=0, jobs=2)
summary = evaluate("DDI", {"n_uavs": 3}, runs=200, backend="ray")   # the same numbers
result = evaluate_comparison(["random", "CS", "DDI"], {"grid_shape": (8, 8)}, runs=200,
                             n_uavs=[2, 3])   # every row on one scenario (like for like)

:func:`evaluate` and :func:`evaluate_comparison` run their rows like for like
(:func:`~baselines.evaluation.scenario.like_for_like`: the user's values, else what an algorithm
requires, else a learned policy's training env, for every row, said in ``applied``);
:func:`evaluate_settings` runs settings as they are given (each with its policy's
requirements), for studies whose points differ on purpose (the reproduction).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from ..base import Policy
from .backends import Journal, check_counts, execute
from .scenario import argument, common, like_for_like, resolve
from .settings import ENVS, Setting, build_policy
from .specs import AlgoSpec, parse_algo
from .stats import summarize_observation, summarize_search

__all__ = [
    "Comparison",
    "check_setting",
    "evaluate",
    "evaluate_comparison",
    "evaluate_settings",
    "plan_comparison",
]


def _policy(algo: str, policy_kwargs: Mapping[str, Any], env: str) -> Policy:
    """The policy of a setting (a learned one loaded once per process), checked for ``env``."""
    if env not in ENVS:
        raise ValueError(f"env must be one of {ENVS}, got {env!r}")
    try:
        policy = build_policy(algo, policy_kwargs)
    except (OSError, ImportError) as exc:  # a saved policy's missing file or library
        raise ValueError(f"{algo}: {exc}") from None
    policy_env = getattr(policy, "env_name", env)
    if policy_env not in (env, "any"):
        raise ValueError(f"{algo} is a policy for the {policy_env!r} environment, not {env!r}")
    return policy


@dataclass(frozen=True)
class Comparison:
    """The settings of one comparison, like for like.

    Attributes:
        settings: per algorithm and team size (tags ``label`` and ``n_uavs``), in that order.
        env_kwargs: what every row is built with (before its team size and its algorithm's own
            information sharing).
        applied: the values algorithms brought to every row (see
            :func:`~baselines.evaluation.scenario.like_for_like`); each has a one-line ``text``.
    """

    settings: list[Setting]
    env_kwargs: dict[str, Any]
    applied: list[dict[str, Any]] = field(default_factory=list)


def plan_comparison(
    algos: Sequence[str | AlgoSpec],
    env: str,
    env_kwargs: Mapping[str, Any] | None,
    *,
    n_uavs: Sequence[int] | None = None,
    defaults: Mapping[str, Any] | None = None,
    names: Mapping[str, str] | None = None,
) -> Comparison:
    """The settings that compare ``algos`` on one scenario (no episode is run).

    Args:
        algos: :func:`~baselines.make_policy` names or ``NAME[key=value,...]`` items, or
            :class:`~baselines.evaluation.specs.AlgoSpec` (label, name, policy kwargs).
        env: ``"search"`` or ``"observation"``.
        env_kwargs: the user's environment arguments.
        n_uavs: the team sizes to run every algorithm with (else the one team size of the
            scenario: the user's, an algorithm's, else the env's or ``defaults``').
        defaults: the caller's own defaults, below every algorithm's values.
        names: how the user sets each argument, for the messages (``{"start": "--start"}``).

    Raises:
        ValueError: unknown algorithms, bad arguments, or settings the rows cannot share (one
            line: which argument, which values, who asked for them).
    """
    specs = [parse_algo(a) if isinstance(a, str) else a for a in algos]
    if not specs:
        raise ValueError("no algorithm given")
    labels = [s.label for s in specs]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise ValueError(f"algorithms given more than once: {duplicates}")
    kwargs = dict(env_kwargs or {})
    if n_uavs is not None:
        if "n_uavs" in kwargs:
            raise ValueError("give the team sizes once: n_uavs, or env_kwargs['n_uavs']")
        n_uavs = sorted(set(n_uavs))
        if not n_uavs:
            raise ValueError("n_uavs: no team size given")
    policies = [(s.label, _policy(s.name, s.kwargs, env)) for s in specs]
    demands = [(label, p.required_env_kwargs, p.preferred_env_kwargs) for label, p in policies]
    vary = {} if n_uavs is None else {"n_uavs": list(n_uavs)}
    shared, applied = like_for_like(env, demands, kwargs, vary=vary, defaults=defaults,
                                    names=names)  # fmt: skip
    sizes = list(n_uavs) if n_uavs is not None else [argument(env, shared, "n_uavs")]
    settings = []
    for spec in specs:
        for n in sizes:
            row = {**shared, "n_uavs": n}
            tags = {"label": spec.label, "n_uavs": n}
            settings.append(Setting(spec.name, row, dict(spec.kwargs), env, tags))
    return Comparison(settings, shared, applied)


def check_setting(setting: Setting, seed: int) -> dict[str, Any]:
    """Build the policy and the environment once and reset both (a dry run), so that unknown
    names, bad arguments and conflicting settings fail before any episode runs.

    Returns:
        ``env_kwargs`` (effective, with the policy's requirements) and ``solver``.
    """
    policy = _policy(setting.algo, setting.policy_kwargs, setting.env)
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
    check_counts(runs, jobs)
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
        env_kwargs: environment arguments; the policy's required settings are added (a
            conflicting value raises ``ValueError``), and a learned policy's training values
            fill in the others (said in ``applied``, as :func:`evaluate_comparison`).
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
        ``applied`` (the values the policy brought, :func:`plan_comparison`),
        ``policy_kwargs``, ``solver`` (None for policies that do not plan), ``seed``, ``runs``,
        ``wall_time`` and ``cpu_ms_per_episode`` (mean CPU time of an episode in its worker
        process; these two vary from run to run, everything else is reproducible).
        Search env: ``mean_time``, ``std_time``, ``time_ci95``, ``median_time``,
        ``error_rate``, ``error_ci95`` (Wald half-width), ``error_ci95_low`` and
        ``error_ci95_high`` (95 % Wilson score interval), ``fdr``, ``fdr_ci95``, ``truncated_rate``,
        ``mean_obs_std``, ``mean_false_declarations``, ``mean_missed_targets``. Observation env:
        the keys of :func:`baselines.evaluation.stats.summarize_observation` (``g``,
        ``upsilon``, ``psi``, ``cost`` with ``*_ci`` half-widths, ...).

    Raises:
        ValueError: unknown ``algo`` or ``env``, invalid arguments or conflicting settings.
    """
    spec = AlgoSpec(algo, algo, dict(policy_kwargs or {}))
    plan = plan_comparison([spec], env, env_kwargs)
    setting = dataclasses.replace(plan.settings[0], tags={})
    summaries, rows = evaluate_settings([setting], runs, seed, jobs, progress=progress, desc=algo,
                                        backend=backend, ray_address=ray_address)  # fmt: skip
    summary = summaries[0]
    summary["wall_time"] = summary.pop("wall_time_all_settings")
    summary["applied"] = plan.applied
    if return_rows:
        summary["rows"] = rows[0]
    return summary


def evaluate_comparison(
    algos: Sequence[str | AlgoSpec],
    env_kwargs: Mapping[str, Any] | None,
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    env: str = "search",
    *,
    n_uavs: Sequence[int] | None = None,
    progress: bool = False,
    return_rows: bool = False,
    backend: str = "local",
    ray_address: str | None = None,
) -> dict[str, Any]:
    """Compare ``algos`` on one scenario, like for like, on the same episodes.

    Every row (algorithm x team size) runs with the same env arguments but the team size and
    its algorithm's own information sharing: the user's ``env_kwargs``, else what an algorithm
    requires, else a learned policy's training env (:func:`plan_comparison`); settings the rows
    cannot share are refused before any episode runs.

    Args:
        algos: names, ``NAME[key=value,...,label=...]`` items or
            :class:`~baselines.evaluation.specs.AlgoSpec`.
        env_kwargs, runs, seed, jobs, env, progress, backend, ray_address: as :func:`evaluate`.
        n_uavs: team sizes to run every algorithm with (default: the scenario's one size).
        return_rows: also return the episodes' rows (per summary) under ``"rows"``.

    Returns:
        ``summaries`` (as :func:`evaluate`'s, with ``label`` and ``n_uavs``, per algorithm
        then team size), ``env_kwargs`` (every row's, before its team size and own settings),
        ``applied`` (what algorithms brought to every row, each with a one-line ``text``),
        ``scenario`` (the resolved arguments every row shares), ``varied`` (those that differ:
        the team size and the algorithms' own), ``wall_time``.

    Raises:
        ValueError: as :func:`plan_comparison` and :func:`evaluate`.
    """
    plan = plan_comparison(algos, env, env_kwargs, n_uavs=n_uavs)
    summaries, rows = evaluate_settings(plan.settings, runs, seed, jobs, progress=progress,
                                        backend=backend, ray_address=ray_address)  # fmt: skip
    wall = summaries[0].pop("wall_time_all_settings")
    for summary in summaries:
        summary.pop("wall_time_all_settings", None)
    scenarios = [resolve(env, s["env_kwargs"]) for s in summaries]
    shared = common(env, scenarios)
    result: dict[str, Any] = {
        "summaries": summaries,
        "env_kwargs": plan.env_kwargs,
        "applied": plan.applied,
        "scenario": shared,
        "varied": [k for k in scenarios[0] if k not in shared],
        "wall_time": wall,
    }
    if return_rows:
        result["rows"] = rows
    return result
