"""The policy interface every baseline implements, and the registry the policies enter
(:func:`register_policy`): what the policy modules import.

Users build, list and load policies through :mod:`baselines.base`
(:func:`~baselines.base.make_policy`), which re-exports every name defined here; this module
imports no policy, so the policies can import it without a cycle.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

Observations = Mapping[str, Any]
"""A step's observations, by live agent (what ``env.reset`` and ``env.step`` return)."""

Infos = Mapping[str, Mapping[str, Any]]
"""A step's infos, by agent."""

Actions = dict[str, int]
"""The actions of the next ``env.step``, by live agent."""

_REGISTRY: dict[str, Callable[..., Policy]] = {}
"""Every registered policy by name: the scripted ones register when their module is imported
(:mod:`baselines.policies`), others with :func:`register_policy` or
:func:`register_policy_factory`."""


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
    def act(self, observations: Observations, infos: Infos) -> Actions:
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
