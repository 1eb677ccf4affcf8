"""Episodes: one adapter per env (a search episode on a ParallelEnv or a batch slot, an
observation episode) and the batch scheduler that steps the episodes of a scripted search
setting together on one :class:`~uavsurv_envs.search.SearchEpisodeBatch`.

Every row depends on its setting and seed only: env and policy are reset with the episode's
seed (the policy draws from its own stream, :func:`baselines.base.policy_rng`).
"""

from __future__ import annotations

import collections
import time
import warnings
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavsurv_envs.search.occupancy import bayes_update
from uavsurv_envs.validation import check_int

from ..base import EnvShiftWarning, Policy, make_policy

__all__ = [
    "BATCH_SLOTS",
    "ENVS",
    "SEARCH_ROW_KEYS",
    "Setting",
    "build_policy",
    "run_chunk",
    "run_episode",
    "run_observation_batch",
    "run_observation_episode",
    "run_search_batch",
]

ENVS = ("search", "observation")
RECORDS = ("rewards", "episode", "paths")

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
        record: observation env: also record any of ``"rewards"`` (``g_t``), ``"episode"``,
            ``"paths"`` (see :func:`run_observation_episode`).
    """

    algo: str
    env_kwargs: Mapping[str, Any]
    policy_kwargs: Mapping[str, Any] = field(default_factory=dict)
    env: str = "search"
    tags: Mapping[str, Any] = field(default_factory=dict)
    trace: bool = False
    premerge: bool = False
    record: tuple[str, ...] = ()


_LEARNED_CACHE: dict[tuple[str, str], Policy] = {}


def build_policy(algo: str, policy_kwargs: Mapping[str, Any]) -> Policy:
    """A fresh scripted policy per episode; learned models are loaded once per process."""
    if ":" not in algo:
        return make_policy(algo, **policy_kwargs)
    key = (algo, repr(sorted(policy_kwargs.items())))
    if key not in _LEARNED_CACHE:
        _LEARNED_CACHE[key] = make_policy(algo, **policy_kwargs)
    return _LEARNED_CACHE[key]


_build_policy = build_policy  # the name video.py imports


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
    record: Sequence[str] = (),
) -> dict[str, Any]:
    """Run one episode of ``algo`` and return its row.

    The environment is built with ``policy.env_kwargs(env_kwargs)``; env and policy are reset
    with ``seed``.

    Args:
        algo: policy name (:func:`~baselines.make_policy`).
        env_kwargs: environment arguments.
        seed: the episode's seed.
        env: ``"search"`` or ``"observation"`` (delegates to
            :func:`run_observation_episode`).
        policy_kwargs: the policy's keyword arguments.
        trace: search env: add ``obs_std_trace``, the standard deviation over cells of the total
            number of observations (all UAVs) after each step, read from ``infos[a]["cell"]``.
        premerge: search env with B = 1: add ``premerge_time`` and ``premerge_error``, the
            search time and error had the declaration threshold also been checked on each UAV's
            own map right after its own Bayes update, before the merge (the env checks after
            the merge). Computed from ``env.belief`` before the step and ``infos[a]
            ["detection"]``; exact for policies whose moves do not depend on the maps (the
            sweeps), whose run is the same in both readings up to that time.
        record: observation env: ``"rewards"``, ``"episode"``, ``"paths"`` to add (see
            :func:`run_observation_episode`).

    Returns:
        Search env: the keys of :data:`SEARCH_ROW_KEYS` but ``run`` (cells as ``"r,c;r,c"``).
        Observation env: the row of ``run_observation_episode``.
    """
    policy = build_policy(algo, policy_kwargs or {})
    if env == "observation":
        unknown = sorted(set(record) - set(RECORDS))
        if unknown:
            raise ValueError(f"record must be a subset of {RECORDS}, got {unknown}")
        flags = {f"record_{name}": name in record for name in RECORDS}
        return run_observation_episode(policy, env_kwargs, seed, **flags)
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
                self.counts[tuple(info["cell"])] += 1  # each UAV observes its cell once a step
            self.stds.append(float(self.counts.std()))
        self.done = not self.env.agents

    def row(self) -> dict[str, Any]:
        episode = self.env.last_episode  # the "episode" info of the last step
        row: dict[str, Any] = {"seed": self.seed}
        for key in SEARCH_ROW_KEYS[2:]:
            value = episode[key]
            row[key] = _cells_text(value) if key in ("declared_cells", "target_cells") else value
        if "all_lost" in episode:  # a loss feature is on (docs/beyond.md)
            row["n_lost"] = len(episode["lost_uavs"])
            row["all_lost"] = episode["all_lost"]
            row["max_cycles"] = self.env.config.max_cycles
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
    env_kwargs = build_policy(setting.algo, setting.policy_kwargs).env_kwargs(setting.env_kwargs)
    batch = SearchEpisodeBatch(min(slots, len(seeds)), **env_kwargs)
    queue = collections.deque(enumerate(seeds))
    running: dict[int, tuple[int, _SearchEpisode]] = {}
    rows: list[dict[str, Any] | None] = [None] * len(seeds)

    def start_next(slot: int) -> None:
        if queue:
            index, seed = queue.popleft()
            policy = build_policy(setting.algo, setting.policy_kwargs)  # fresh, as run_episode
            episode = _SearchEpisode(
                policy, batch.envs[slot], seed, setting.trace, setting.premerge
            )
            running[slot] = (index, episode)

    if not (setting.trace or setting.premerge or batch.core.losses_possible):
        _replay_fixed_moves(batch, queue, running, rows, start_next)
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


REPLAY_WINDOW = 128
"""Steps of fixed moves asked of a policy at a time (:func:`_replay_fixed_moves`)."""


def _replay_fixed_moves(
    batch: Any,
    queue: collections.deque,
    running: dict[int, tuple[int, _SearchEpisode]],
    rows: list[dict[str, Any] | None],
    start_next: Any,
) -> None:
    """Run the episodes of ``queue`` whose policy's moves are fixed in advance
    (:meth:`~baselines.policies.common.SearchPolicy.fixed_moves`: the sweep on an open grid)
    with :meth:`~uavsurv_envs.search.SearchEpisodeBatch.step_actions`, which builds no
    observation or info dicts: the policy is asked for its moves ``REPLAY_WINDOW`` steps at a
    time and every UAV is checked to be in the cell the moves say, every step. The same
    episodes and rows as acting step by step (tests compare them with :func:`run_episode`).

    Returns at once, leaving the queue and ``running`` as they were, if the first episode's
    policy has no fixed moves (the caller then acts step by step).
    """
    n, a, h = batch.n_envs, batch.config.n_uavs, REPLAY_WINDOW
    moves = np.zeros((n, a, h), dtype=np.int64)
    cells = np.zeros((n, a, h), dtype=np.int64)
    base = np.zeros(n, dtype=np.int64)  # the episode step of moves[:, :, 0]

    def window(slot: int, start: int) -> bool:
        episode = running[slot][1]
        fixed_moves = getattr(episode.policy, "fixed_moves", None)  # SearchPolicy's
        if fixed_moves is None:
            return False
        fixed = fixed_moves(episode.infos if start == 0 else None, start, h)
        if fixed is None:
            return False
        moves[slot], cells[slot] = fixed
        base[slot] = start
        return True

    start_next(0)
    if 0 not in running:
        return
    if not window(0, 0):  # step by step instead: give its seed back, reset by the caller
        index, episode = running.pop(0)
        queue.appendleft((index, episode.seed))
        return
    for slot in range(1, batch.n_envs):
        start_next(slot)
        if slot in running and not window(slot, 0):
            raise RuntimeError(f"{running[slot][1].policy.name}: fixed moves in one episode only")
    core = batch.core
    lanes = np.arange(a)[None, :]
    while running:
        slots = np.array(sorted(running), dtype=np.int64)
        k = core.t[slots] - base[slots]
        for slot in slots[k >= h].tolist():
            if not window(slot, int(core.t[slot])):
                raise RuntimeError("a policy's fixed moves ended mid-episode")
        k = core.t[slots] - base[slots]
        if not np.array_equal(core.pos[slots], cells[slots[:, None], lanes, k[:, None]]):
            raise RuntimeError("a UAV is not in the cell of its fixed moves")
        act = np.zeros((n, a), dtype=np.int64)
        act[slots] = moves[slots[:, None], lanes, k[:, None]]
        batch.step_actions(act, slots)
        for slot in slots.tolist():
            index, episode = running[slot]
            if not episode.env.agents:
                episode.done = True
                rows[index] = episode.row()
                del running[slot]
                start_next(slot)
                if slot in running and not window(slot, 0):
                    raise RuntimeError(f"{episode.policy.name}: fixed moves in one episode only")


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


Task = tuple[int, int, Setting, int]
"""A unit of work: (setting index, run, setting, seed)."""


def run_chunk(chunk: Sequence[Task]) -> list[tuple[int, int, dict[str, Any], float]]:
    """Run the chunk's episodes; each with its row and the CPU seconds it took.

    Consecutive search episodes of one scripted setting run together on a
    :class:`~uavsurv_envs.search.SearchEpisodeBatch` (:func:`run_search_batch`); learned
    policies and the observation env run one episode at a time. Either way an episode's row
    depends on its setting and seed only.
    """
    with warnings.catch_warnings():  # said once, by check_setting, not by every chunk
        warnings.simplefilter("ignore", EnvShiftWarning)
        return _run_chunk(chunk)


def _run_chunk(chunk: Sequence[Task]) -> list[tuple[int, int, dict[str, Any], float]]:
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
        elif setting.env == "observation" and len(group) > 1 and _batchable_observation(setting):
            results = run_observation_batch(setting, [seed for *_, seed in group])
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
                    record=setting.record,
                )
                results.append((row, time.process_time() - start))
        for (_, run, _, _), (row, cpu) in zip(group, results, strict=True):
            out.append((index, run, {**setting.tags, "run": run, **row}, cpu))
    return out


def run_observation_episode(
    policy: Policy,
    env_kwargs: Mapping[str, Any],
    seed: int,
    record_rewards: bool = False,
    record_episode: bool = False,
    record_paths: bool = False,
) -> dict[str, Any]:
    """Run one episode of ``policy`` on ``observation_v0.parallel_env``.

    The env is built with ``policy.env_kwargs(env_kwargs)`` (or, without a render mode, the
    env of an earlier episode with the same arguments is reused: ``reset(seed)`` starts it
    afresh, as the vector env's auto-reset does); env and policy are reset with ``seed`` (the
    policy derives its own, independent stream from it).

    Args:
        policy: an observation-env policy (:func:`baselines.make_policy`).
        env_kwargs: arguments of the env.
        seed: episode seed.
        record_rewards: also return ``g_t``, the list of per-step team rewards (Fig. 6.8).
        record_episode: also return ``episode``, the env's full final ``infos[...]["episode"]``
            (per-target counts for Fig. 6.4).
        record_paths: also return ``paths``: per step, every UAV's node ``depth`` (E, A) and
            FOV ``centre`` (E, A, 2) and the targets' true positions ``targets`` (E, B, 2),
            decoded from ``state()`` (layout in :mod:`uavsurv_envs.multiscale.views`)
            (Fig. 6.5).

    Returns:
        A flat row: ``seed``, ``g``, ``upsilon`` = Υ/(B·E), ``psi`` = Ψ/(B·E), ``cost`` = C
        (Eq. 6.6), ``cost_per_uav_step``, ``obs_depth_1 .. obs_depth_ε`` (target observations
        by the best observer's depth), ``uav_depth_1 .. uav_depth_ε`` (UAV-steps per depth),
        ``steps``, and ``g_t`` / ``episode`` when asked.
    """
    env = _observation_env(policy.env_kwargs(env_kwargs))
    obs, infos = env.reset(seed=seed)
    policy.reset(env, seed=seed)
    record = _ObservationRecord(env.tree, env.config, record_paths)
    while env.agents:
        obs, rew, _terms, _truncs, infos = env.step(policy.act(obs, infos))
        record.step(next(iter(rew.values())), env.uav_nodes, env.state)
    episode = env.last_episode  # the episode's statistics, in either info format
    env.close()
    return record.row(seed, episode, record_rewards, record_episode)


class _ObservationRecord:
    """What an observation episode records step by step, and its row."""

    def __init__(self, tree: Any, config: Any, paths: bool) -> None:
        self.tree, self.config = tree, config
        self.rewards: list[float] = []
        self.paths: dict[str, list] | None = (
            {"depth": [], "centre": [], "targets": []} if paths else None
        )
        a, b = config.n_uavs, config.n_targets
        self._truth = slice(1 + 4 * a, 1 + 4 * a + 4 * b)

    def step(self, reward: float, uav_nodes: Any, state: Any) -> None:
        """Record ``g_t``; with paths, read ``uav_nodes()`` and ``state()`` after the step."""
        self.rewards.append(reward)
        if self.paths is not None:
            tree, cfg = self.tree, self.config
            nodes = uav_nodes()
            self.paths["depth"].append(tree.node_depth[nodes].tolist())
            self.paths["centre"].append(tree.centre[nodes].tolist())
            xy = state()[self._truth].reshape(cfg.n_targets, 4)[:, :2] * cfg.region_size
            self.paths["targets"].append(xy.tolist())

    def row(
        self, seed: int, episode: Mapping[str, Any], rewards: bool, full_episode: bool
    ) -> dict[str, Any]:
        """The row of :func:`run_observation_episode` from the final ``episode`` statistics."""
        row: dict[str, Any] = {
            "seed": seed,
            "g": episode["g"],
            "upsilon": episode["upsilon"],
            "psi": episode["psi"],
            "cost": episode["cost"],
            "cost_per_uav_step": episode["cost_per_uav_step"],
            "steps": episode["length"],
        }
        for d, count in enumerate(episode["observations_per_depth"], start=1):
            row[f"obs_depth_{d}"] = count
        for d, count in enumerate(episode["uav_steps_per_depth"], start=1):
            row[f"uav_depth_{d}"] = count
        if rewards:
            row["g_t"] = self.rewards
        if full_episode:
            row["episode"] = episode
        if self.paths is not None:
            row["paths"] = self.paths
        return row


def run_observation_batch(
    setting: Setting, seeds: Sequence[int], slots: int = BATCH_SLOTS
) -> list[tuple[dict[str, Any], float]]:
    """Run the observation episodes of ``setting`` with ``seeds``, ``slots`` at a time on one
    :class:`~uavsurv_envs.multiscale.ObservationCore`.

    For policies whose decisions read only ``infos[agent]["node"]`` and the env's documented
    accessors (``reads_node_infos_only``: the Algorithm 6 baselines); each episode is the one
    :func:`run_episode` gives for its seed (the core's slot gets the generator the ParallelEnv
    makes in ``reset(seed)``; the policy is built and seeded the same way): the batch only saves
    the ParallelEnv's per-step work (its dicts, one core step per episode). Every episode of a
    setting lasts ``max_cycles`` steps, so the slots end together.

    Returns:
        ``(row, cpu_seconds)`` per seed, in order; the batch's CPU time shared out equally.

    Raises:
        ValueError: the policy is not one of those, or the setting is not an observation one.
    """
    from gymnasium.utils import seeding

    from uavsurv_envs.multiscale import ObservationConfig, ObservationCore

    if setting.env != "observation" or not _batchable_observation(setting):
        raise ValueError(
            f"run_observation_batch needs an observation setting of a policy that reads only "
            f"the infos' nodes, without render_mode; got {setting.algo!r} on {setting.env!r}"
        )
    check_int("slots", slots, 1)
    unknown = sorted(set(setting.record) - set(RECORDS))
    if unknown:
        raise ValueError(f"record must be a subset of {RECORDS}, got {unknown}")
    out: list[tuple[dict[str, Any], float]] = []
    config = None
    for first in range(0, len(seeds), slots):
        start = time.process_time()
        group = list(seeds[first : first + slots])
        policies = [build_policy(setting.algo, setting.policy_kwargs) for _ in group]
        if config is None:
            config = ObservationConfig.create(**policies[0].env_kwargs(setting.env_kwargs))
        core = ObservationCore(config, n_envs=len(group))
        core.reset(range(len(group)), [seeding.np_random(seed)[0] for seed in group])
        views = [_ObservationSlot(core, k) for k in range(len(group))]
        records = [_ObservationRecord(core.tree, config, "paths" in setting.record) for _ in group]
        for policy, view, seed in zip(policies, views, group, strict=True):
            policy.reset(view, seed=seed)
        agents = views[0].possible_agents
        no_obs = dict.fromkeys(agents)  # these policies read only the observations' keys
        nodes = views[0].node_tuples
        actions = np.empty((len(group), len(agents)), dtype=np.int64)
        for _ in range(config.max_cycles):
            for k, (policy, flat) in enumerate(zip(policies, core.uav_node.tolist(), strict=True)):
                infos = {agent: {"node": nodes[n]} for agent, n in zip(agents, flat, strict=True)}
                act = policy.act(no_obs, infos)
                actions[k] = [act[agent] for agent in agents]
            rewards = core.step(actions)[0].tolist()
            for reward, record, view in zip(rewards, records, views, strict=True):
                record.step(reward, view.uav_nodes, view.state)
        cpu = (time.process_time() - start) / len(group)
        for k, (record, seed) in enumerate(zip(records, group, strict=True)):
            row = record.row(
                seed,
                core.episode_stats(k),
                "rewards" in setting.record,
                "episode" in setting.record,
            )
            out.append((row, cpu))
    return out


def _batchable_observation(setting: Setting) -> bool:
    """Whether :func:`run_observation_batch` can run ``setting``'s episodes."""
    if ":" in setting.algo or setting.env_kwargs.get("render_mode") is not None:
        return False
    policy = build_policy(setting.algo, setting.policy_kwargs)
    return bool(getattr(policy, "reads_node_infos_only", False))


class _ObservationSlot:
    """One slot of a batched core as the ``reads_node_infos_only`` policies see an env: the
    documented accessors of :class:`~uavsurv_envs.multiscale.MultiScaleObservationEnv` that
    they read, computed as the env computes them."""

    def __init__(self, core: Any, slot: int) -> None:
        from uavsurv_envs.multiscale import Measurements

        self._measurements = Measurements
        self.core, self.slot = core, slot
        self.config, self.tree = core.config, core.tree
        self.possible_agents = [f"uav_{i}" for i in range(self.config.n_uavs)]
        tree = self.tree
        self.node_tuples = list(
            zip(
                tree.node_depth.tolist(),
                tree.node_row.tolist(),
                tree.node_col.tolist(),
                strict=True,
            )
        )

    def measurements(self, agent: str | None = None) -> Any:
        """As :meth:`MultiScaleObservationEnv.measurements`."""
        core, s = self.core, self.slot
        if agent is None:
            z, times = core.team_z[s], core.team_t[s]
        elif agent in self.possible_agents:
            i = self.possible_agents.index(agent)
            z, times = core.uav_z[s, i], core.uav_t[s, i]
        else:
            raise ValueError(f"agent must be one of {self.possible_agents}, got {agent!r}")
        positions = np.where((times >= 0)[:, None], z, np.nan)
        return self._measurements(positions, times.copy(), int(core.t[s]))

    def uav_nodes(self) -> np.ndarray:
        """As :meth:`MultiScaleObservationEnv.uav_nodes`."""
        return self.core.uav_node[self.slot].copy()

    def state(self) -> np.ndarray:
        """As :meth:`MultiScaleObservationEnv.state`."""
        return self.core.state([self.slot])[0]


_OBSERVATION_ENVS: collections.OrderedDict[str, Any] = collections.OrderedDict()
_OBSERVATION_ENVS_KEPT = 8


def _observation_env(env_kwargs: Mapping[str, Any]) -> Any:
    """An ``observation_v0.parallel_env(**env_kwargs)``, reused between the episodes of a
    process (building one, its spaces included, costs about as much as 100 steps)."""
    from uavsurv_envs import observation_v0

    plain = all(_is_plain(v) for v in env_kwargs.values())  # repr is then a faithful key
    if env_kwargs.get("render_mode") is not None or not plain:
        return observation_v0.parallel_env(**env_kwargs)
    key = repr(sorted(env_kwargs.items()))
    env = _OBSERVATION_ENVS.pop(key, None)
    if env is None:
        env = observation_v0.parallel_env(**env_kwargs)
    _OBSERVATION_ENVS[key] = env  # the most recently used last
    while len(_OBSERVATION_ENVS) > _OBSERVATION_ENVS_KEPT:
        _OBSERVATION_ENVS.popitem(last=False)
    return env


def _is_plain(value: Any) -> bool:
    """Whether ``value`` is built of Python scalars, strings, tuples and lists only."""
    if isinstance(value, tuple | list):
        return all(_is_plain(v) for v in value)
    return value is None or type(value) in (bool, int, float, str)
