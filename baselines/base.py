"""The common policy interface of all baselines (scripted and learned).

A policy is built with :func:`make_policy` (``make_policy("DDI", theta_minus=0.5)``), reset with
the environment and a seed at the start of each episode, and maps the ParallelEnv's observations
and infos to the action dict of the next ``env.step``::

    policy = make_policy("CS")
    env = search_v0.parallel_env(**policy.env_kwargs({"n_uavs": 3}))
    obs, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    while env.agents:
        obs, rewards, terms, truncs, infos = env.step(policy.act(obs, infos))

Policies read only public observations, infos and the environments' documented accessors
(``env.belief``, ``env.timestamps``, ``env.observation_counts``, ``env.config`` ...), never private
attributes. A *distributed* policy decides each UAV's move from that UAV's own information (its
map, its infos, what its neighbours told it); a *centralized* one may use the ground station's map.

Each policy declares in :attr:`Policy.required_env_kwargs` the environment settings it needs
(merge strategy, communication topology, start at the ground station, ...).
:meth:`Policy.env_kwargs` merges them into the user's kwargs and raises ``ValueError`` when the
user asked for a conflicting value, so that an algorithm cannot be paired with the wrong
environment by accident. A policy made for one environment (a learned policy: its training env)
declares the rest of that environment in :attr:`Policy.preferred_env_kwargs`: settings it runs
best with but does not need. A comparison of several policies runs every row with both, or
refuses (:func:`baselines.evaluation.scenario.like_for_like`).

:class:`Policy` and the registry's decorators are defined in :mod:`baselines.interface` (what
the policy modules import) and re-exported here; this module adds the registry's users
(:func:`make_policy`, :func:`available_policies`, the loaders of saved policies).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from .interface import (
    _REGISTRY,
    POLICY_STREAM,
    EnvShiftWarning,
    Policy,
    policy_rng,
    register_policy,
    register_policy_factory,
    same_setting,
)

__all__ = [
    "LOADER_GROUP",
    "MERGE_OVERRIDES",
    "POLICY_STREAM",
    "EnvShiftWarning",
    "Policy",
    "available_policies",
    "describe_policies",
    "make_policy",
    "policy_loaders",
    "policy_rng",
    "register_policy",
    "register_policy_factory",
    "register_policy_loader",
    "same_setting",
    "with_merge",
]


def _load_builtin() -> None:
    """Import the scripted policies (importing them registers them)."""
    from . import policies  # noqa: F401


LOADER_GROUP = "uavsurv.policy_loaders"
"""Entry-point group of the loaders of saved policies (``NAME:PATH`` in :func:`make_policy`)."""

_LOADERS: dict[str, Callable[..., Policy]] = {}
_LOADERS_FROM_ENTRY_POINTS = False


def register_policy_loader(prefix: str, loader: Callable[..., Policy]) -> None:
    """Register ``loader(path, algo=prefix, **kwargs) -> Policy`` for ``make_policy(
    "prefix:path")``. The training package registers its loaders through the entry-point group
    :data:`LOADER_GROUP` (``pyproject.toml``), so that the baselines never import it."""
    key = prefix.lower()
    if key in _LOADERS and _LOADERS[key] is not loader:
        raise ValueError(f"a policy loader for {prefix!r} is already registered")
    _LOADERS[key] = loader


def policy_loaders() -> dict[str, Callable[..., Policy]]:
    """The loaders by prefix: those registered and those of the installed entry points."""
    global _LOADERS_FROM_ENTRY_POINTS
    if not _LOADERS_FROM_ENTRY_POINTS:
        from importlib.metadata import entry_points

        for ep in entry_points(group=LOADER_GROUP):
            if ep.name.lower() not in _LOADERS:
                try:
                    _LOADERS[ep.name.lower()] = ep.load()
                except ImportError:  # the loader's package (e.g. the train extra) is missing
                    continue
        _LOADERS_FROM_ENTRY_POINTS = True
    return dict(_LOADERS)


def describe_policies() -> dict[str, str]:
    """Every registered name with the first line of its documentation."""
    _load_builtin()
    return {name: (_REGISTRY[name].__doc__ or "").strip().splitlines()[0] if _REGISTRY[name].__doc__
            else "" for name in sorted(_REGISTRY)}  # fmt: skip


def available_policies() -> list[str]:
    """Names accepted by :func:`make_policy`."""
    _load_builtin()
    return sorted(_REGISTRY)


def make_policy(name: str, **kwargs: Any) -> Policy:
    """Build the policy registered as ``name`` with its keyword arguments.

    ``name`` may also be ``"PREFIX:PATH"`` to load a saved policy with the loader registered
    for ``PREFIX`` (:func:`register_policy_loader`): ``ppo:``, ``a2c:``, ``dqn:`` load models
    trained with ``python -m training.train`` (the ``train`` extra).

    A scripted search policy also takes ``merge``: the information merging to run it with
    instead of the one it requires (:func:`with_merge`).

    Raises:
        ValueError: unknown name or loader, or invalid keyword arguments for that policy.
    """
    _load_builtin()
    if ":" in name:
        prefix, path = name.split(":", 1)
        loaders = policy_loaders()
        if prefix.lower() not in loaders:
            raise ValueError(
                f"no loader for saved policies {prefix!r} ({name!r}); available: "
                f"{sorted(loaders) or 'none (install the train extra)'}"
            )
        return loaders[prefix.lower()](path, algo=prefix.lower(), **kwargs)
    if name not in _REGISTRY:
        raise ValueError(f"unknown policy {name!r}; available: {sorted(_REGISTRY)}")
    merge = kwargs.pop("merge", None)
    try:
        policy = _REGISTRY[name](**kwargs)
    except TypeError as exc:
        raise ValueError(f"invalid arguments for policy {name!r}: {exc}") from exc
    return policy if merge is None else with_merge(policy, merge)


MERGE_OVERRIDES = ("bu", "avg", "wiog", "sdm")
"""The merges :func:`with_merge` accepts (every strategy of section 4.3)."""


def with_merge(policy: Policy, merge: str) -> Policy:
    """``policy`` run with the information merging ``merge`` instead of the one it requires
    (``make_policy(name, merge=...)``): its ``required_env_kwargs`` with ``merge`` replaced,
    for studies beyond the thesis (docs/beyond.md: SDM under delayed links). The policy's
    decisions read the maps through the env's accessors only, so they do not depend on how
    the maps were merged.

    Raises:
        ValueError: ``merge`` is no merge strategy, or the policy requires none (e.g. US).
    """
    if merge not in MERGE_OVERRIDES:
        raise ValueError(f"merge must be one of {MERGE_OVERRIDES}, got {merge!r}")
    if policy.required_env_kwargs.get("merge", "none") == "none":
        raise ValueError(f"{policy.name} requires no information merging to replace")
    policy.required_env_kwargs = {**policy.required_env_kwargs, "merge": merge}
    return policy
