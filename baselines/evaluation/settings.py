"""What an evaluation runs: a :class:`Setting` (an algorithm, its env and policy arguments, what
to record), the envs and row columns it knows, the episodes stepped together on one batched core
(:data:`BATCH_SLOTS`), and :func:`build_policy`, the one way an episode gets its policy (the
runner, the batched paths, the checks and the videos all build it so).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ..base import Policy, make_policy

__all__ = ["BATCH_SLOTS", "ENVS", "RECORDS", "SEARCH_ROW_KEYS", "Setting", "build_policy"]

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
        premerge: also record ``premerge_time`` and ``premerge_error`` (see
            :func:`~.runner.run_episode`).
        record: observation env: also record any of ``"rewards"`` (``g_t``), ``"episode"``,
            ``"paths"`` (see :func:`~.observation_episodes.run_observation_episode`).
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


BATCH_SLOTS = 16
"""Episodes stepped together on one batched core (:func:`~.runner.run_search_batch`,
:func:`~.observation_episodes.run_observation_batch`)."""
