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
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

_REGISTRY: dict[str, Callable[..., Policy]] = {}


class EnvShiftWarning(UserWarning):
    """A policy is evaluated on other env settings than it was made for (a learned policy off
    its training env): legitimate for robustness studies, and said once per setting."""


def same_setting(a: Any, b: Any) -> bool:
    """Whether two values of an env argument are the same setting (lists as tuples: JSON and
    YAML give lists where the env configs hold tuples)."""

    def plain(value: Any) -> Any:
        if isinstance(value, (list, tuple)):
            return tuple(plain(v) for v in value)
        return value

    return bool(plain(a) == plain(b))


POLICY_STREAM = 0x0B5E
"""Key that separates every policy's random stream from the env's (see :func:`policy_rng`)."""


def policy_rng(seed: int | None) -> np.random.Generator:
    """The random generator of a policy in the episode seeded with ``seed``.

    The envs seed their generator with ``SeedSequence(seed)`` (``gymnasium.utils.seeding``);
    a policy draws from ``SeedSequence([seed, POLICY_STREAM])`` instead: reproducible from the
    episode seed alone, yet never the same bits as the env's (which would tie the policy's
    "random" choices to the target layout). ``None`` gives fresh OS entropy.

    Raises:
        ValueError: ``seed`` is not a non-negative integer or None.
    """
    if seed is None:
        return np.random.default_rng()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
    return np.random.default_rng([int(seed), POLICY_STREAM])


class Policy(ABC):
    """Base class of every baseline policy.

    Class attributes:
        name: the registry name.
        env_name: ``"search"`` or ``"observation"``.
        centralized: whether decisions use the ground station's (global) information.
        required_env_kwargs: environment settings the algorithm needs (see module docstring).
        preferred_env_kwargs: None, or the environment the policy was made for (a learned
            policy's training env): every argument but the required ones, those not listed at
            the env's defaults. Other values are allowed (with an :class:`EnvShiftWarning`).
    """

    name: ClassVar[str] = "policy"
    env_name: ClassVar[str] = "search"
    centralized: ClassVar[bool] = False
    required_env_kwargs: ClassVar[Mapping[str, Any]] = {}
    preferred_env_kwargs: ClassVar[Mapping[str, Any] | None] = None

    def env_kwargs(self, user_kwargs: Mapping[str, Any] | None = None) -> dict[str, Any]:
        """Return ``user_kwargs`` completed with :attr:`required_env_kwargs`.

        Raises:
            ValueError: if the user (or the ``scenario`` preset they named) set one of the
                required keys to another value.
        """
        from uavsurv_envs import scenarios

        kwargs = dict(user_kwargs or {})
        preset = scenarios.get(kwargs["scenario"]) if kwargs.get("scenario") else {}
        for key, value in self.required_env_kwargs.items():
            given = kwargs.get(key, preset.get(key, value))
            if not same_setting(given, value):
                source = "" if key in kwargs else f" (by the scenario {kwargs['scenario']!r})"
                raise ValueError(
                    f"{self.name} needs the environment setting {key}={value!r}, "
                    f"but {key}={given!r} was given{source}"
                )
            kwargs[key] = value
        return kwargs

    def check_env(self, env: Any) -> None:
        """Raise ``ValueError`` if ``env`` does not have the settings this policy needs."""
        config = getattr(env, "config", None)
        wrong = []
        for key, value in self.required_env_kwargs.items():
            actual = getattr(config, key, None) if config is not None else None
            if actual != value:
                wrong.append((key, value, actual))
        if wrong:
            needs = ", ".join(f"{key}={value!r}" for key, value, _ in wrong)
            has = ", ".join(f"{key}={actual!r}" for key, _, actual in wrong)
            every = ", ".join(f"{k}={v!r}" for k, v in self.required_env_kwargs.items())
            module = f"{self.env_name}_v0"
            raise ValueError(
                f"{self.name} needs the environment setting{'s' * (len(wrong) > 1)} {needs}, but "
                f"the environment has "
                f"{has}. Build the environment with every setting {self.name} needs "
                f"(policy.required_env_kwargs): {module}.parallel_env({every}) with your other "
                f"arguments added, or {module}.parallel_env(**policy.env_kwargs(your_kwargs))"
            )

    @abstractmethod
    def reset(self, env: Any, seed: int | None = None) -> None:
        """Start a new episode on ``env`` (already reset). ``seed`` seeds the policy's own RNG."""

    @abstractmethod
    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """Return the action of every live agent for the next step."""

    @staticmethod
    def make_rng(seed: int | None) -> np.random.Generator:
        """The policy's own generator for an episode seeded with ``seed`` (:func:`policy_rng`)."""
        return policy_rng(seed)


def register_policy(name: str) -> Callable[[type[Policy]], type[Policy]]:
    """Class decorator that registers a policy under ``name`` (case-sensitive)."""

    def decorator(cls: type[Policy]) -> type[Policy]:
        if name in _REGISTRY:
            raise ValueError(f"policy name {name!r} is already registered")
        _REGISTRY[name] = cls
        return cls

    return decorator


def register_policy_factory(name: str, factory: Callable[..., Policy]) -> None:
    """Register a factory function (for example a learned-policy loader) under ``name``."""
    if name in _REGISTRY:
        raise ValueError(f"policy name {name!r} is already registered")
    _REGISTRY[name] = factory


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
