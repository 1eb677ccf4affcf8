"""Evaluate and compare policies on the uavsurv environments (the project's main command).

Run from the repository root::

    python -m baselines.evaluate                       # default comparison, < 1 min on 2 cores
    python -m baselines.evaluate --algos US CS DDI --n-uavs 2-5 --runs 1000 --jobs 2
    python -m baselines.evaluate --algos 'CCT[M=2]' 'DDI[theta_minus=0.1111]' DDI --reference DDI
    python -m baselines.evaluate --algos sweep --merge avg --comm-range 6 --start random
    python -m baselines.evaluate --env observation --algos quadtree-greedy,quadtree-random

or from Python::

    from baselines.evaluate import evaluate
    summary = evaluate("DDI", {"n_uavs": 3}, runs=200, seed=0, jobs=2)
    summary["mean_time"], summary["time_ci95"], summary["error_rate"], summary["fdr"]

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

Environment settings
    Only the options given on the command line are passed to the environment, the rest keep the
    environment's defaults, with one exception: the search env's ``start`` defaults to
    ``"ground_station"`` here (the chapter-5 set-up, which the planners CCT/CDI/DDI/DCI need).
    Each algorithm then adds the settings it requires (``policy.env_kwargs``, e.g.
    ``merge="none"`` for US). An option given explicitly that contradicts a requirement (e.g.
    ``--merge avg`` with ``US``) is an error, reported before any episode runs, like unknown
    names, bad policy arguments and invalid environment values. ``--env-kwargs`` takes a JSON
    object of further environment arguments (``'{"target_cells": [[5, 6]], "wiog_weight": 0.7}'``).

Runs and determinism
    Episode ``i`` (``0 <= i < runs``) uses seed ``seed + i`` for ``env.reset`` and
    ``policy.reset``, for every algorithm and team size (common random numbers: the same target
    layouts for every algorithm). Episodes are spread over ``--jobs`` local processes in chunks;
    rows are collected and ordered by setting and run index, so every number is the same whatever
    ``--jobs`` is (except with ``solver=ortools``, whose search stops on wall-clock time).

Outputs (in ``--out``, default ``results/``, file stem ``--name``, default ``evaluate``)
    ``<name>.csv``: one row per episode (label, team size, run, seed and the env's episode
    metrics); ``<name>.json``: the summaries and the command's settings; ``<name>.png``: mean
    search time T with 95% confidence intervals and the error rate e per algorithm against the
    team size (search env) or g, Υ, Ψ, C (observation env). The table printed shows, per
    algorithm and team size A, T ± its 95% CI (Student t), e, FDR, the percent gain over the
    reference algorithm ``((T_ref - T) / T_ref) * 100`` (Table 4.2), the share of truncated
    episodes and the TSP/MTSP solver.

Metrics (search env, thesis section 5.4.1, from ``infos[agent]["episode"]``)
    T is the episode's ``search_time``, averaged over all runs (a truncated run counts with
    ``max_cycles``; ``truncated_rate`` says how often that happened). e is the share of runs
    with ``error`` (a declared cell is empty), FDR the mean of ``fdr`` (false declarations / B).
"""

from __future__ import annotations

import argparse
import ast
import collections
import inspect
import json
import math
import os
import sys
import time
from collections.abc import Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines.base import Policy, available_policies, make_policy
from baselines.stats import mean_ci, percent_gain, proportion_ci, t_quantile
from uavsurv_envs.search.occupancy import bayes_update
from uavsurv_envs.validation import check_int

__all__ = [
    "AlgoSpec",
    "Setting",
    "evaluate",
    "evaluate_settings",
    "main",
    "parse_algos",
    "percent_gain",
    "run_episode",
    "run_episodes",
    "summarize_search",
    "t_quantile",
]

ENVS = ("search", "observation")
DEFAULT_SEARCH_ALGOS = ("random", "US", "CS", "CCT", "CDI", "DDI", "DCI", "DCS")
DEFAULT_OBSERVATION_ALGOS = ("quadtree-greedy", "quadtree-greedy-marginal", "quadtree-random")

#: Columns of a search-env row, in CSV order (after the setting's tags).
SEARCH_ROW_KEYS = (
    "run",
    "seed",
    "search_time",
    "terminated",
    "truncated",
    "error",
    "fdr",
    "false_declarations",
    "missed_targets",
    "n_declared",
    "declared_by",
    "declared_cells",
    "target_cells",
    "obs_std",
    "obs_mean",
)


# -- statistics -----------------------------------------------------------------------------------


def summarize_search(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Summary statistics of search-env rows (:func:`run_episode`).

    Returns:
        ``runs``, ``mean_time``, ``std_time``, ``time_ci95`` (Student-t half-width),
        ``median_time``, ``error_rate`` with ``error_ci95`` (normal approximation), ``fdr`` with
        ``fdr_ci95``, ``truncated_rate``, ``mean_obs_std``, ``mean_false_declarations``,
        ``mean_missed_targets``; with ``premerge`` rows also ``premerge_mean_time``,
        ``premerge_time_ci95``, ``premerge_error_rate``.
    """
    if not rows:
        raise ValueError("rows must contain at least one episode")
    times = np.array([r["search_time"] for r in rows], dtype=np.float64)
    errors = np.array([bool(r["error"]) for r in rows], dtype=np.float64)
    fdrs = np.array([r["fdr"] for r in rows], dtype=np.float64)
    n = len(rows)
    mean_time, std_time, time_ci = mean_ci(times)
    error_rate = float(errors.mean())
    fdr, _, fdr_ci = mean_ci(fdrs)
    extra: dict[str, float] = {}
    if "premerge_time" in rows[0]:
        pre = np.array([r["premerge_time"] for r in rows], dtype=np.float64)
        extra["premerge_mean_time"], _, extra["premerge_time_ci95"] = mean_ci(pre)
        extra["premerge_error_rate"] = float(np.mean([bool(r["premerge_error"]) for r in rows]))
    return {
        "runs": n,
        "mean_time": mean_time,
        "std_time": std_time,
        "time_ci95": time_ci,
        "median_time": float(np.median(times)),
        "error_rate": error_rate,
        "error_ci95": proportion_ci(error_rate, n),
        "fdr": fdr,
        "fdr_ci95": fdr_ci,
        "truncated_rate": float(np.mean([bool(r["truncated"]) for r in rows])),
        "mean_obs_std": float(np.mean([r["obs_std"] for r in rows])),
        "mean_false_declarations": float(np.mean([r["false_declarations"] for r in rows])),
        "mean_missed_targets": float(np.mean([r["missed_targets"] for r in rows])),
        **extra,
    }


# -- algorithm specifications ---------------------------------------------------------------------


@dataclass(frozen=True)
class AlgoSpec:
    """An algorithm as given on the command line: ``NAME`` or ``NAME[key=value,...]``.

    Attributes:
        label: the item as written (the algorithm's name in tables and plots).
        name: the :func:`~baselines.make_policy` name.
        kwargs: the policy's keyword arguments.
    """

    label: str
    name: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)


def _literal(text: str) -> Any:
    """A bracket value: a Python literal where possible (``inf`` is a float), else the string."""
    lowered = text.strip().lower()
    if lowered in ("inf", "+inf", "infinity"):
        return math.inf
    if lowered in ("true", "false"):
        return lowered == "true"
    if lowered == "none":
        return None
    try:
        return ast.literal_eval(text.strip())
    except (ValueError, SyntaxError):
        return text.strip()


def _split_top_level(text: str) -> list[str]:
    """Split on commas that are not inside brackets."""
    parts, depth, current = [], 0, []
    for char in text:
        if char == "[":
            depth += 1
        elif char == "]":
            depth -= 1
            if depth < 0:
                raise ValueError(f"unbalanced ']' in {text!r}")
        if char == "," and depth == 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(char)
    if depth != 0:
        raise ValueError(f"unbalanced '[' in {text!r}")
    parts.append("".join(current))
    return [p.strip() for p in parts if p.strip()]


def parse_algo(item: str) -> AlgoSpec:
    """Parse ``NAME`` or ``NAME[key=value,...]`` (see the module docstring).

    Raises:
        ValueError: malformed brackets or keyword arguments.
    """
    item = item.strip()
    if "[" not in item:
        if "]" in item or not item:
            raise ValueError(f"malformed algorithm {item!r}")
        return AlgoSpec(item, item, {})
    if not item.endswith("]") or item.index("[") == 0:
        raise ValueError(f"malformed algorithm {item!r}; expected NAME or NAME[key=value,...]")
    name, inner = item[:-1].split("[", 1)
    kwargs: dict[str, Any] = {}
    for pair in (p for p in inner.split(",") if p.strip()):
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise ValueError(f"malformed keyword argument {pair!r} in {item!r}; expected key=value")
        if key in kwargs:
            raise ValueError(f"keyword argument {key!r} given twice in {item!r}")
        kwargs[key] = _literal(value)
    return AlgoSpec(item, name.strip(), kwargs)


def parse_algos(items: Iterable[str]) -> list[AlgoSpec]:
    """Parse ``--algos`` items (each may hold several algorithms separated by commas).

    Raises:
        ValueError: malformed items or a label given twice.
    """
    specs = [parse_algo(part) for item in items for part in _split_top_level(item)]
    labels = [s.label for s in specs]
    duplicates = sorted({label for label in labels if labels.count(label) > 1})
    if duplicates:
        raise ValueError(f"algorithms given more than once: {duplicates}")
    if not specs:
        raise ValueError("no algorithm given")
    return specs


def _accepts(name: str, parameter: str) -> bool:
    """Whether the registered policy ``name`` takes the keyword argument ``parameter``."""
    if ":" in name:  # learned models: their loader decides; global options are not passed
        return False
    policy = make_policy(name)
    return parameter in inspect.signature(type(policy).__init__).parameters


# -- episodes -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Setting:
    """One configuration to run ``runs`` episodes of.

    Attributes:
        algo: :func:`~baselines.make_policy` name.
        env_kwargs: the user's environment arguments (the policy's requirements are added).
        policy_kwargs: the policy's keyword arguments.
        env: ``"search"`` or ``"observation"``.
        tags: columns put in front of every row of this setting (e.g. label, team size).
        trace: also record ``obs_std_trace``, the standard deviation over cells of the number of
            observations after every step (search env, Fig. 5.7).
        premerge: also record ``premerge_time`` and ``premerge_error`` (see :func:`run_episode`).
    """

    algo: str
    env_kwargs: Mapping[str, Any]
    policy_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env: str = "search"
    tags: Mapping[str, Any] = field(default_factory=dict)
    trace: bool = False
    premerge: bool = False


_LEARNED_CACHE: dict[tuple[str, str], Policy] = {}


def _build_policy(algo: str, policy_kwargs: Mapping[str, Any]) -> Policy:
    """A fresh scripted policy per episode; learned models are loaded once per process."""
    if ":" not in algo:
        return make_policy(algo, **policy_kwargs)
    key = (algo, repr(sorted(policy_kwargs.items())))
    if key not in _LEARNED_CACHE:
        _LEARNED_CACHE[key] = make_policy(algo, **policy_kwargs)
    return _LEARNED_CACHE[key]


def _cells_text(cells: Iterable[Sequence[int]]) -> str:
    return ";".join(f"{int(r)},{int(c)}" for r, c in cells)


def run_episode(
    algo: str,
    env_kwargs: Mapping[str, Any],
    seed: int,
    *,
    env: str = "search",
    policy_kwargs: Mapping[str, Any] | None = None,
    trace: bool = False,
    premerge: bool = False,
) -> dict[str, Any]:
    """Run one episode of ``algo`` and return its row.

    The environment is built with ``policy.env_kwargs(env_kwargs)``; env and policy are reset
    with ``seed``.

    Args:
        algo: policy name (:func:`~baselines.make_policy`).
        env_kwargs: environment arguments.
        seed: the episode's seed.
        env: ``"search"`` or ``"observation"`` (delegates to
            :func:`baselines.observation_policies.run_observation_episode`).
        policy_kwargs: the policy's keyword arguments.
        trace: search env: add ``obs_std_trace``, the standard deviation over cells of the total
            number of observations (all UAVs) after each step, read from ``infos[a]["cell"]``.
        premerge: search env with B = 1: add ``premerge_time`` and ``premerge_error``, the
            search time and error had the declaration threshold also been checked on each UAV's
            own map right after its own Bayes update, before the merge (the env checks after
            the merge). Computed from ``env.belief`` before the step and ``infos[a]
            ["detection"]``; exact for policies whose moves do not depend on the maps (the
            sweeps), whose run is the same in both readings up to that time.

    Returns:
        Search env: the keys of :data:`SEARCH_ROW_KEYS` but ``run`` (cells as ``"r,c;r,c"``).
        Observation env: the row of ``run_observation_episode``.
    """
    policy = _build_policy(algo, policy_kwargs or {})
    if env == "observation":
        from baselines.observation_policies import run_observation_episode

        return run_observation_episode(policy, env_kwargs, seed)
    if env != "search":
        raise ValueError(f"env must be one of {ENVS}, got {env!r}")
    from uavsurv_envs import search_v0

    search_env = search_v0.parallel_env(**policy.env_kwargs(env_kwargs))
    episode = _SearchEpisode(policy, search_env, seed, trace, premerge)
    while not episode.done:
        episode.observe(search_env.step(episode.act()))
    search_env.close()
    return episode.row()


class _SearchEpisode:
    """One search episode of a policy on a ParallelEnv (standalone or a batch slot): resets
    both with ``seed``, then alternates :meth:`act` and :meth:`observe` until :attr:`done`."""

    def __init__(self, policy: Policy, env: Any, seed: int, trace: bool, premerge: bool) -> None:
        self.policy, self.env, self.seed = policy, env, seed
        self.obs, self.infos = env.reset(seed=seed)
        policy.reset(env, seed=seed)
        self.counts = np.zeros(env.grid_shape, dtype=np.int64) if trace else None
        self.stds: list[float] = []
        self.check = _PreMerge(env) if premerge else None
        self.done = False

    def act(self) -> dict[str, int]:
        if self.check is not None:
            self.check.before()
        return self.policy.act(self.obs, self.infos)

    def observe(self, step: tuple[dict, dict, dict, dict, dict]) -> None:
        self.obs, _rewards, _terms, _truncs, self.infos = step
        if self.check is not None:
            self.check.after(self.infos)
        if self.counts is not None:
            for info in self.infos.values():
                self.counts[info["cell"]] += 1  # every UAV observes the cell it is in, once a step
            self.stds.append(float(self.counts.std()))
        self.done = not self.env.agents

    def row(self) -> dict[str, Any]:
        episode = next(iter(self.infos.values()))["episode"]
        row: dict[str, Any] = {"seed": self.seed}
        for key in SEARCH_ROW_KEYS[2:]:
            value = episode[key]
            row[key] = _cells_text(value) if key in ("declared_cells", "target_cells") else value
        if self.counts is not None:
            row["obs_std_trace"] = self.stds
        if self.check is not None:
            row.update(self.check.result(episode))
        return row


BATCH_SLOTS = 16
"""Episodes stepped together by :func:`run_search_batch` (one batched core)."""
CHUNK_EPISODES = 100
"""At most this many episodes form one unit of work of a worker process."""


def run_search_batch(
    setting: Setting, seeds: Sequence[int], slots: int = BATCH_SLOTS
) -> list[tuple[dict[str, Any], float]]:
    """Run the search episodes of ``setting`` with ``seeds`` on one
    :class:`~uavsurv_envs.search.SearchEpisodeBatch` of ``slots`` episodes.

    Each episode is the one :func:`run_episode` gives for its seed (same env, same policy
    construction and seeding; a slot is a ParallelEnv): the batch only saves the per-step
    overhead. A slot whose episode ends takes the next seed at once.

    Returns:
        ``(row, cpu_seconds)`` per seed, in order; the batch's CPU time is shared out in
        proportion to the episodes' numbers of steps.
    """
    from uavsurv_envs.search import SearchEpisodeBatch

    if not seeds:
        return []
    check_int("slots", slots, 1)
    start = time.process_time()
    env_kwargs = _build_policy(setting.algo, setting.policy_kwargs).env_kwargs(setting.env_kwargs)
    batch = SearchEpisodeBatch(min(slots, len(seeds)), **env_kwargs)
    queue = collections.deque(enumerate(seeds))
    running: dict[int, tuple[int, _SearchEpisode]] = {}
    rows: list[dict[str, Any] | None] = [None] * len(seeds)

    def start_next(slot: int) -> None:
        if queue:
            index, seed = queue.popleft()
            policy = _build_policy(setting.algo, setting.policy_kwargs)  # fresh, as run_episode
            episode = _SearchEpisode(
                policy, batch.envs[slot], seed, setting.trace, setting.premerge
            )
            running[slot] = (index, episode)

    for slot in range(batch.n_envs):
        start_next(slot)
    while running:
        out = batch.step({slot: episode.act() for slot, (_, episode) in running.items()})
        for slot, step in out.items():
            index, episode = running[slot]
            episode.observe(step)
            if episode.done:
                rows[index] = episode.row()
                del running[slot]
                start_next(slot)
    cpu = time.process_time() - start
    steps = [max(1, int(row["search_time"])) for row in rows]
    return [(row, cpu * n / sum(steps)) for row, n in zip(rows, steps, strict=True)]


class _PreMerge:
    """The declaration check on every UAV's own map between its Bayes update and the merge."""

    def __init__(self, env: Any) -> None:
        config = env.config
        if config.n_targets != 1:
            raise ValueError(f"premerge needs n_targets=1, got {config.n_targets}")
        self.env = env
        self.agents = list(env.possible_agents)
        self.sensors = dict(zip(self.agents, config.sensors, strict=True))
        self.theta = float(config.theta_plus)
        self.time: int | None = None
        self.cells: list[tuple[int, int]] = []
        self._beliefs: dict[str, np.ndarray] = {}

    def before(self) -> None:
        if self.time is None:
            self._beliefs = {a: self.env.belief(a) for a in self.env.agents}

    def after(self, infos: Mapping[str, Mapping[str, Any]]) -> None:
        if self.time is not None:
            return
        for agent, belief in self._beliefs.items():
            cell = tuple(infos[agent]["cell"])
            p, q = self.sensors[agent]
            post = bayes_update(float(belief[cell]), bool(infos[agent]["detection"]), p, q)
            if post >= self.theta:
                self.cells.append((int(cell[0]), int(cell[1])))
        if self.cells:
            self.time = int(infos[self.agents[0]]["step"])

    def result(self, episode: Mapping[str, Any]) -> dict[str, Any]:
        targets = {tuple(c) for c in episode["target_cells"]}
        pre_error = any(c not in targets for c in self.cells)
        if self.time is None or self.time > episode["search_time"]:
            return {"premerge_time": episode["search_time"], "premerge_error": episode["error"]}
        if self.time == episode["search_time"]:  # both checks fire in the same step
            pre_error = pre_error or bool(episode["error"])
        return {"premerge_time": self.time, "premerge_error": pre_error}


_Task = tuple[int, int, Setting, int]  # (setting index, run, setting, seed)


def _run_chunk(chunk: Sequence[_Task]) -> list[tuple[int, int, dict[str, Any], float]]:
    """Run the chunk's episodes; each with its row and the CPU seconds it took.

    Consecutive search episodes of one scripted setting run together on a
    :class:`~uavsurv_envs.search.SearchEpisodeBatch` (:func:`run_search_batch`); learned
    policies and the observation env run one episode at a time. Either way an episode's row
    depends on its setting and seed only.
    """
    out = []
    k = 0
    while k < len(chunk):
        index, _, setting, _ = chunk[k]
        end = k
        while end < len(chunk) and chunk[end][0] == index:
            end += 1
        group, k = chunk[k:end], end
        if setting.env == "search" and ":" not in setting.algo and len(group) > 1:
            results = run_search_batch(setting, [seed for *_, seed in group])
        else:
            results = []
            for *_, seed in group:
                start = time.process_time()
                row = run_episode(
                    setting.algo,
                    setting.env_kwargs,
                    seed,
                    env=setting.env,
                    policy_kwargs=setting.policy_kwargs,
                    trace=setting.trace,
                    premerge=setting.premerge,
                )
                results.append((row, time.process_time() - start))
        for (_, run, _, _), (row, cpu) in zip(group, results, strict=True):
            out.append((index, run, {**setting.tags, "run": run, **row}, cpu))
    return out


def _progress_bar(total: int, desc: str, enabled: bool) -> Any:
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # tqdm is optional (the eval extra)
        return None
    return tqdm(total=total, desc=desc, unit="ep", dynamic_ncols=True, leave=False)


def run_episodes(
    settings: Sequence[Setting],
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    *,
    progress: bool = False,
    desc: str = "episodes",
) -> list[list[dict[str, Any]]]:
    """Run ``runs`` episodes of every setting, over ``jobs`` local processes.

    Episode ``i`` of every setting uses seed ``seed + i``. The work is cut into chunks of a few
    episodes handed to a :class:`~concurrent.futures.ProcessPoolExecutor`; the rows are put back
    in order, so the result does not depend on ``jobs``.

    Returns:
        One list of rows per setting, in run order; each row starts with the setting's tags and
        ``run``.
    """
    return _execute(settings, runs, seed, jobs, progress, desc)[0]


def _execute(
    settings: Sequence[Setting], runs: int, seed: int, jobs: int, progress: bool, desc: str
) -> tuple[list[list[dict[str, Any]]], list[float]]:
    """:func:`run_episodes`, plus the CPU seconds spent on each setting's episodes."""
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    tasks: list[_Task] = [
        (index, run, setting, seed + run)
        for index, setting in enumerate(settings)
        for run in range(runs)
    ]
    results: list[list[dict[str, Any] | None]] = [[None] * runs for _ in settings]
    cpu = [0.0] * len(settings)

    def collect(done: Sequence[tuple[int, int, dict[str, Any], float]]) -> None:
        for index, run, row, seconds in done:
            results[index][run] = row
            cpu[index] += seconds
        if bar is not None:
            bar.update(len(done))

    bar = _progress_bar(len(tasks), desc, progress)
    try:
        size = max(1, min(CHUNK_EPISODES, math.ceil(len(tasks) / (jobs * 8))))
        chunks = [tasks[i : i + size] for i in range(0, len(tasks), size)]
        if jobs == 1 or len(chunks) == 1:
            for chunk in chunks:
                collect(_run_chunk(chunk))
        else:
            with ProcessPoolExecutor(max_workers=min(jobs, len(chunks))) as pool:
                futures = [pool.submit(_run_chunk, chunk) for chunk in chunks]
                for future in as_completed(futures):
                    collect(future.result())
    finally:
        if bar is not None:
            bar.close()
    return [[row for row in rows if row is not None] for rows in results], cpu


# -- validation and evaluation --------------------------------------------------------------------


def _check_setting(setting: Setting, seed: int) -> dict[str, Any]:
    """Build the policy and the environment once and reset both (a dry run), so that unknown
    names, bad arguments and conflicting settings fail before any episode runs.

    Returns:
        ``env_kwargs`` (effective, with the policy's requirements) and ``solver``.
    """
    if setting.env not in ENVS:
        raise ValueError(f"env must be one of {ENVS}, got {setting.env!r}")
    policy = make_policy(setting.algo, **setting.policy_kwargs)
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


def _jsonable(value: Any) -> Any:
    """``value`` with tuples as lists, numpy scalars as Python numbers and inf/NaN as strings."""
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


def evaluate_settings(
    settings: Sequence[Setting],
    runs: int,
    seed: int = 0,
    jobs: int = 1,
    *,
    progress: bool = False,
    desc: str = "episodes",
) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]]]]:
    """Validate every setting, run them all in one process pool and summarize each.

    Returns:
        ``(summaries, rows)``: per setting, the summary (as :func:`evaluate`) and its rows.

    Raises:
        ValueError: an invalid setting (before any episode runs).
    """
    if runs < 1:
        raise ValueError(f"runs must be >= 1, got {runs}")
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1, got {jobs}")
    checked = [_check_setting(s, seed) for s in settings]
    start = time.perf_counter()
    all_rows, cpu = _execute(settings, runs, seed, jobs, progress, desc)
    wall = time.perf_counter() - start
    summaries = []
    for setting, info, rows, seconds in zip(settings, checked, all_rows, cpu, strict=True):
        if setting.env == "search":
            stats = summarize_search(rows)
        else:
            from baselines.observation_policies import summarize_observation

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

    Returns:
        Always ``algo``, ``env``, ``env_kwargs`` (as used, with the policy's requirements),
        ``policy_kwargs``, ``solver`` (None for policies that do not plan), ``seed``, ``runs``,
        ``wall_time`` and ``cpu_ms_per_episode`` (mean CPU time of an episode in its worker
        process; these two vary from run to run, everything else is reproducible).
        Search env: ``mean_time``, ``std_time``, ``time_ci95``, ``median_time``,
        ``error_rate``, ``error_ci95``, ``fdr``, ``fdr_ci95``, ``truncated_rate``,
        ``mean_obs_std``, ``mean_false_declarations``, ``mean_missed_targets``. Observation env:
        the keys of :func:`baselines.observation_policies.summarize_observation` (``g``,
        ``upsilon``, ``psi``, ``cost`` with ``*_ci`` half-widths, ...).

    Raises:
        ValueError: unknown ``algo`` or ``env``, invalid arguments or conflicting settings.
    """
    setting = Setting(algo, dict(env_kwargs or {}), dict(policy_kwargs or {}), env)
    summaries, rows = evaluate_settings([setting], runs, seed, jobs, progress=progress, desc=algo)
    summary = summaries[0]
    summary["wall_time"] = summary.pop("wall_time_all_settings")
    if return_rows:
        summary["rows"] = rows[0]
    return summary


# -- output ---------------------------------------------------------------------------------------


def write_csv(path: str, rows: Sequence[Mapping[str, Any]]) -> None:
    """Write rows (dicts; the union of their keys, in first-seen order) to ``path``."""
    import csv

    keys: list[str] = []
    for row in rows:
        keys.extend(k for k in row if k not in keys)
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: _csv_value(row.get(k)) for k in keys})


def _csv_value(value: Any) -> Any:
    if isinstance(value, (list, tuple)):
        return json.dumps(_jsonable(value))
    if isinstance(value, np.generic):
        return value.item()
    return value


def write_json(path: str, data: Any) -> None:
    """Write ``data`` as indented JSON (inf and NaN as strings)."""
    with open(path, "w") as handle:
        json.dump(_jsonable(data), handle, indent=2)
        handle.write("\n")


def _fmt_time(summary: Mapping[str, Any]) -> str:
    ci = summary.get("time_ci95", math.nan)
    ci_text = "n/a" if not math.isfinite(ci) else f"{ci:.1f}"
    return f"{summary['mean_time']:.1f} ± {ci_text}"


def format_table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> str:
    """A plain-text table with right-aligned columns (the first left-aligned)."""
    cells = [[str(h) for h in header]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]

    def line(row: Sequence[str]) -> str:
        pairs = enumerate(zip(row, widths, strict=True))
        return "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in pairs)

    out = [line(cells[0]), "  ".join("-" * w for w in widths)]
    out.extend(line(r) for r in cells[1:])
    return "\n".join(out)


def search_table(summaries: Sequence[Mapping[str, Any]], reference: str | None) -> str:
    """The comparison table: algorithm, A, T ± 95% CI, e, FDR, gain over ``reference``, ..."""
    ref_time = {
        s["n_uavs"]: s["mean_time"] for s in summaries if reference and s["label"] == reference
    }
    rows = []
    for s in summaries:
        gain = percent_gain(ref_time.get(s["n_uavs"], math.nan), s["mean_time"])
        rows.append(
            [
                s["label"],
                s["n_uavs"],
                _fmt_time(s),
                f"{100 * s['error_rate']:.1f}%",
                f"{s['fdr']:.3f}",
                "n/a" if math.isnan(gain) else f"{gain:+.1f}",
                f"{100 * s['truncated_rate']:.1f}%",
                s["solver"] or "-",
            ]
        )
    header = [
        "algorithm",
        "A",
        "T ± 95% CI",
        "e",
        "FDR",
        "gain %",
        "trunc",
        "solver",
    ]
    return format_table(rows, header)


def observation_table(summaries: Sequence[Mapping[str, Any]]) -> str:
    """The observation-env table: algorithm, A, g, Υ, Ψ, C (means ± 95% CI)."""

    def cell(s: Mapping[str, Any], key: str) -> str:
        ci = s.get(f"{key}_ci", math.nan)
        return f"{s[key]:.4g}" + ("" if not math.isfinite(ci) else f" ± {ci:.2g}")

    rows = [
        [s["label"], s["n_uavs"], *(cell(s, k) for k in ("g", "upsilon", "psi", "cost"))]
        for s in summaries
    ]
    return format_table(rows, ["algorithm", "A", "g", "Υ/(B·E)", "Ψ/(B·E)", "C"])


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_comparison(
    summaries: Sequence[Mapping[str, Any]], path: str, env: str = "search", title: str = ""
) -> str:
    """Per algorithm against the team size A: T with 95% CI and e (search env) or g, Υ, Ψ, C
    (observation env). Writes a PNG to ``path`` and returns ``path``."""
    plt = _pyplot()
    if env == "search":
        panels = [
            ("mean_time", "time_ci95", "mean search time T (steps)", 1.0),
            ("error_rate", "error_ci95", "error rate e (%)", 100.0),
        ]
    else:
        panels = [(k, f"{k}_ci", k, 1.0) for k in ("g", "upsilon", "psi", "cost")]
    labels = list(dict.fromkeys(s["label"] for s in summaries))
    team_sizes = sorted({s["n_uavs"] for s in summaries})
    fig, axes = plt.subplots(1, len(panels), figsize=(4.6 * len(panels), 3.8), squeeze=False)
    for ax, (key, ci_key, ylabel, scale) in zip(axes[0], panels, strict=True):
        for k, label in enumerate(labels):
            mine = sorted((s for s in summaries if s["label"] == label), key=lambda s: s["n_uavs"])
            xs = np.array([s["n_uavs"] for s in mine], dtype=float)
            if len(team_sizes) == 1:  # a categorical comparison: spread the points
                xs = np.array([k], dtype=float)
            ys = np.array([s[key] for s in mine]) * scale
            err = np.array([s.get(ci_key, math.nan) for s in mine], dtype=float) * scale
            err = np.where(np.isfinite(err), err, 0.0)
            ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=label)
        if len(team_sizes) == 1:
            ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
            ax.set_xlabel(f"algorithm (A = {team_sizes[0]})")
        else:
            ax.set_xticks(team_sizes)
            ax.set_xlabel("number of UAVs A")
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    if len(team_sizes) > 1:
        axes[0][0].legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# -- command line ---------------------------------------------------------------------------------


def _team_sizes(items: Sequence[str]) -> list[int]:
    """``["2-5"]``, ``["2,3"]``, ``["2", "4"]`` -> sorted distinct team sizes."""
    sizes: list[int] = []
    for item in items:
        for part in (p.strip() for p in item.split(",") if p.strip()):
            try:
                if "-" in part[1:]:
                    low, high = part.split("-", 1)
                    sizes.extend(range(int(low), int(high) + 1))
                else:
                    sizes.append(int(part))
            except ValueError:
                raise ValueError(f"--n-uavs: not a team size or range: {part!r}") from None
    if not sizes or min(sizes) < 1:
        raise ValueError(f"--n-uavs: team sizes must be >= 1, got {items}")
    return sorted(set(sizes))


def _grid(text: str) -> tuple[int, int]:
    parts = text.lower().replace("×", "x").split("x")
    try:
        shape = tuple(int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"grid must be LxW or N, got {text!r}") from None
    if len(shape) == 1:
        shape = (shape[0], shape[0])
    if len(shape) != 2:
        raise argparse.ArgumentTypeError(f"grid must be LxW or N, got {text!r}")
    return shape  # type: ignore[return-value]


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser of ``python -m baselines.evaluate``."""
    parser = argparse.ArgumentParser(
        prog="python -m baselines.evaluate",
        description="Compare search (or observation) policies over many seeded episodes.",
        epilog="Algorithms: NAME or 'NAME[key=value,...]' (e.g. 'CCT[M=2]'); see the module "
        "docstring (python -c 'import baselines.evaluate as e; help(e)').",
    )
    add = parser.add_argument
    add("--env", choices=ENVS, default="search", help="environment (default: search)")
    add("--algos", nargs="+", default=None, help="algorithms (default: all search baselines)")
    add("--n-uavs", nargs="+", default=["3"], help="team sizes A: 3 | 2 3 5 | 2-5 (default 3)")
    add("--n-targets", type=int, default=None, help="B (env default 1; observation env 8)")
    add("--grid", type=_grid, default=None, help="search grid LxW, e.g. 10x10 (default 10x10)")
    add("--p", type=float, default=None, help="detection probability (default 0.9)")
    add("--q", type=float, default=None, help="false-alarm probability (default 0.2)")
    add("--theta-plus", type=float, default=None, help="declaration threshold (default 0.99)")
    add("--theta-minus", type=float, default=None, help="theta_minus of CDI/DDI/DCI")
    add("--comm-range", type=float, default=None, help="r in cells, 'inf' allowed (default inf)")
    add("--merge", default=None, help="merge strategy: none, bu, avg, wiog, sdm")
    add("--comm-topology", default=None, help="uav, ground_station or both")
    add(
        "--start",
        default=None,
        help="search env: ground_station (default here) or random; observation env: root, ...",
    )
    add("--max-cycles", type=int, default=None, help="truncation (default 10*L*W / 1000)")
    add("--env-kwargs", default=None, help="JSON object of further environment arguments")
    add("--solver", choices=("builtin", "ortools"), default=None, help="TSP/MTSP solver")
    add("--runs", type=int, default=100, help="episodes per algorithm and team size (100)")
    add("--seed", type=int, default=0, help="seed of the first episode (0)")
    add("--jobs", type=int, default=min(2, os.cpu_count() or 1), help="worker processes (2)")
    add("--reference", default=None, help="label of the algorithm for the gain column")
    add("--out", default="results", help="output folder (default results/)")
    add("--name", default="evaluate", help="file stem of the outputs (default evaluate)")
    add(
        "--plot",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write <name>.png (default on)",
    )
    add("--progress", action=argparse.BooleanOptionalAction, default=True, help="progress bar")
    return parser


def _user_env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    """Environment arguments the user gave (plus the search env's ground-station start)."""
    search_only = {
        "grid_shape": args.grid,
        "p": args.p,
        "q": args.q,
        "theta_plus": args.theta_plus,
        "merge": args.merge,
        "comm_topology": args.comm_topology,
    }
    kwargs: dict[str, Any] = {}
    if args.env == "search":
        kwargs.update({k: v for k, v in search_only.items() if v is not None})
        kwargs["start"] = args.start if args.start is not None else "ground_station"
    else:
        given = [k for k, v in search_only.items() if v is not None]
        if given:
            raise ValueError(
                f"options for the search env only given with --env observation: {given}"
            )
        if args.start is not None:
            kwargs["start"] = args.start
    if args.n_targets is not None:
        kwargs["n_targets"] = args.n_targets
    if args.comm_range is not None:
        kwargs["comm_range"] = args.comm_range
    if args.max_cycles is not None:
        kwargs["max_cycles"] = args.max_cycles
    if args.env_kwargs:
        try:
            extra = json.loads(args.env_kwargs)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--env-kwargs is not valid JSON: {exc}") from None
        if not isinstance(extra, dict):
            raise ValueError("--env-kwargs must be a JSON object")
        if "n_uavs" in extra:
            raise ValueError("set the team size with --n-uavs, not --env-kwargs")
        kwargs.update(extra)
    return kwargs


def build_settings(args: argparse.Namespace) -> list[Setting]:
    """The settings (algorithm x team size) of a command line, validated for names.

    Raises:
        ValueError: unknown algorithms, malformed items, unusable global options.
    """
    default_algos = DEFAULT_SEARCH_ALGOS if args.env == "search" else DEFAULT_OBSERVATION_ALGOS
    specs = parse_algos(args.algos or default_algos)
    known = available_policies()
    unknown = [s.name for s in specs if ":" not in s.name and s.name not in known]
    if unknown:
        raise ValueError(f"unknown algorithms {unknown}; available: {known}")
    globals_ = {"theta_minus": args.theta_minus, "solver": args.solver}
    policy_kwargs: dict[str, dict[str, Any]] = {s.label: dict(s.kwargs) for s in specs}
    for key, value in globals_.items():
        if value is None:
            continue
        takers = [s for s in specs if _accepts(s.name, key)]
        if not takers:
            option = "--" + key.replace("_", "-")
            raise ValueError(f"{option} is not an argument of any of {[s.label for s in specs]}")
        for spec in takers:
            policy_kwargs[spec.label].setdefault(key, value)
    env_kwargs = _user_env_kwargs(args)
    return [
        Setting(
            spec.name,
            {**env_kwargs, "n_uavs": n_uavs},
            policy_kwargs[spec.label],
            args.env,
            tags={"label": spec.label, "n_uavs": n_uavs},
        )
        for spec in specs
        for n_uavs in _team_sizes(args.n_uavs)
    ]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m baselines.evaluate`` (see the module docstring).

    Returns:
        0 on success. Invalid arguments exit with status 2 and a message, before any episode.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.runs < 1 or args.jobs < 1:
            raise ValueError(f"--runs and --jobs must be >= 1, got {args.runs} and {args.jobs}")
        settings = build_settings(args)
        labels = list(dict.fromkeys(s.tags["label"] for s in settings))
        reference = args.reference
        if reference is None and args.env == "search":
            reference = "US" if "US" in labels else labels[0]
        if reference is not None and reference not in labels:
            raise ValueError(f"--reference {reference!r} is not one of the algorithms {labels}")
        start = time.perf_counter()
        summaries, rows = evaluate_settings(
            settings,
            args.runs,
            args.seed,
            args.jobs,
            progress=args.progress and sys.stderr.isatty(),
        )
    except ValueError as exc:
        parser.error(str(exc))
    wall = time.perf_counter() - start
    for summary in summaries:
        summary.pop("wall_time_all_settings", None)
    os.makedirs(args.out, exist_ok=True)
    stem = os.path.join(args.out, args.name)
    write_csv(stem + ".csv", [row for group in rows for row in group])
    write_json(
        stem + ".json",
        {
            "command": "python -m baselines.evaluate " + " ".join(argv or sys.argv[1:]),
            "env": args.env,
            "runs": args.runs,
            "seed": args.seed,
            "jobs": args.jobs,
            "reference": reference,
            "wall_time": wall,
            "summaries": summaries,
        },
    )
    if args.env == "search":
        table = search_table(summaries, reference)
    else:
        table = observation_table(summaries)
    print(table)
    if args.env == "search":
        print(f"gain % = ((T_ref - T) / T_ref) * 100 with T_ref the mean T of {reference}")
    print(
        f"\n{args.runs} runs per row, seeds {args.seed}..{args.seed + args.runs - 1}, "
        f"{args.jobs} jobs, {wall:.1f} s; rows in {stem}.csv, summaries in {stem}.json"
    )
    if args.plot:
        try:
            path = plot_comparison(summaries, stem + ".png", args.env)
            print(f"figure: {path}")
        except ImportError:
            print(
                "matplotlib is not installed (pip install -e '.[eval]'): no figure", file=sys.stderr
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
