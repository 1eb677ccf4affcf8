"""The scenario of an evaluation: every env argument as resolved by the env's config, and the
settings that every row of one comparison shares (:func:`like_for_like`).

Like for like: the rows of one comparison (algorithms x team sizes) run on one scenario. Every
env argument is the same in every row except the team size the user asked to vary and the
algorithms' own information sharing (:data:`ALGORITHM_KEYS`: US is the sweep without merging,
DCI is DDI merged through the ground station, sections 5.3.4 and 5.4.1). An argument takes, in
this order of precedence:

1. the user's value (an env argument, or the ``scenario`` preset they named); an algorithm that
   requires another value is refused, never run on a setting the user did not ask for;
2. the value an algorithm requires (:attr:`~baselines.base.Policy.required_env_kwargs`: DDI's
   ``start="ground_station"``, a learned policy's input shape), for every row; two algorithms
   that require different values are refused;
3. the environment a learned policy was made for
   (:attr:`~baselines.base.Policy.preferred_env_kwargs`: its training env), for every row; a
   conflict with another algorithm's requirement or another policy's training env is refused
   (the message says which argument to set to choose one value for every row);
4. the tool's own default (the evaluation command's ``start="ground_station"`` and ``n_uavs=3``),
   else the env's default.

The values of steps 2 and 3 that change the scenario (another value than the env's default or
the tool's) are said, one line per algorithm or group of algorithms that brought them
(``"start='ground_station' for every row: required by DDI"``), and recorded with the results.
A learned policy run on the user's values instead of its training env warns
(:class:`~baselines.base.EnvShiftWarning`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from uavsurv_envs import scenarios as _scenarios
from uavsurv_envs.multiscale.config import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.multiscale.config import ObservationConfig
from uavsurv_envs.search.config import PARAMS as SEARCH_PARAMS
from uavsurv_envs.search.config import SearchConfig

from ..base import same_setting

__all__ = [
    "ALGORITHM_KEYS",
    "argument",
    "common",
    "like_for_like",
    "resolve",
    "scenario_line",
    "scenario_title",
]

_CONFIGS = {
    "search": (SearchConfig, SEARCH_PARAMS),
    "observation": (ObservationConfig, OBSERVATION_PARAMS),
}

ALGORITHM_KEYS: dict[str, tuple[str, ...]] = {
    "search": ("merge", "comm_topology", "relay"),
    "observation": (),
}
"""Env arguments that belong to an algorithm's definition (how its UAVs share information):
each row of a comparison keeps its algorithm's own (its requirement, a learned policy's training
value, else the user's or the env's), shown as "each algorithm's own" in the scenario line."""

PRESENTATION_KEYS = ("render_mode", "render_map", "info_format", "kernel", "action_mask_in_obs")
"""Env arguments that change no episode's numbers: a learned policy's training values of these
are not carried over to the other rows."""


def resolve(env: str, env_kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """Every argument of the env, as its config resolves ``env_kwargs`` (defaults filled in,
    ``max_cycles=None`` made a number, cells as tuples)."""
    config, _ = _CONFIGS[env]
    return dataclasses.asdict(config.create(**env_kwargs))


def common(env: str, scenarios: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The arguments that every scenario shares, in the env's parameter order."""
    _, params = _CONFIGS[env]
    first = scenarios[0]
    return {p.name: first[p.name] for p in params
            if all(s[p.name] == first[p.name] for s in scenarios)}  # fmt: skip


def argument(env: str, kwargs: Mapping[str, Any], name: str) -> Any:
    """The value of the env argument ``name`` that ``kwargs`` give (their ``scenario`` preset's,
    else the env's default), unvalidated."""
    _, params = _CONFIGS[env]
    preset = _scenarios.get(kwargs["scenario"]) if kwargs.get("scenario") else {}
    default = next(p.default for p in params if p.name == name)
    return kwargs.get(name, preset.get(name, default))


def _who(labels: Sequence[str]) -> str:
    return labels[0] if len(labels) == 1 else ", ".join(labels[:-1]) + " and " + labels[-1]


def _needs(labels: Sequence[str]) -> str:
    return f"{_who(labels)} {'needs' if len(labels) == 1 else 'need'}"


def _shape(labels: Sequence[str], learned: set[str]) -> str:
    """What a learned policy's requirement is: the input shape it was trained with."""
    return " (its input shape)" if set(labels) <= learned else ""


def _agreed(wishes: Sequence[tuple[str, Any]], conflict: str, **fields: str) -> Any:
    """The value every ``(label, value)`` wish shares (the same setting as the first's), else a
    ValueError: ``conflict`` formatted with the first wish (``first``, ``value``), the first that
    differs (``label``, ``other``) and ``fields``."""
    first, value = wishes[0]
    for label, other in wishes[1:]:
        if not same_setting(other, value):
            raise ValueError(
                conflict.format(first=first, value=value, label=label, other=other, **fields)
            )
    return value


def like_for_like(
    env: str,
    policies: Sequence[tuple[str, Mapping[str, Any], Mapping[str, Any] | None]],
    given: Mapping[str, Any],
    *,
    vary: Mapping[str, Sequence[Any]] | None = None,
    defaults: Mapping[str, Any] | None = None,
    names: Mapping[str, str] | None = None,
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The env arguments of every row of one comparison (see the module docstring).

    Args:
        env: ``"search"`` or ``"observation"``.
        policies: per algorithm, ``(label, required_env_kwargs, preferred_env_kwargs)``.
        given: the user's env arguments (with ``scenario``, the preset's values count as given).
        vary: arguments the user asked to vary, with their values (``{"n_uavs": [2, 3]}``); they
            are not in the result (each row adds its own).
        defaults: the tool's own defaults (below every algorithm's values).
        names: how the user sets each argument (``{"start": "--start"}``), for the messages.

    Returns:
        ``(env_kwargs, applied)``: the arguments every row is built with (its algorithm then
        adds its own :data:`ALGORITHM_KEYS`), and the values an algorithm brought that change
        the scenario, each a dict ``env_kwargs``, ``required_by``, ``trained_with`` (labels)
        and ``text`` (one line).

    Raises:
        ValueError: one line naming the argument, the values and who asked for them, when the
            user set a value an algorithm cannot run with, two algorithms require different
            values, or a requirement or a training env conflicts with another training env.
    """
    _, params = _CONFIGS[env]
    env_default = {p.name: p.default for p in params}
    given, vary = dict(given), dict(vary or {})
    defaults, names = dict(defaults or {}), dict(names or {})
    preset_name = given.get("scenario")
    preset = _scenarios.get(preset_name) if preset_name else {}
    own = set(ALGORITHM_KEYS[env])

    def where(key: str) -> str:
        return f" ({names[key]})" if key in names else ""

    def asked(key: str) -> tuple[list[Any], str] | None:
        """The user's values of ``key`` and how they were given, or None."""
        if key in vary:
            values = list(vary[key])
            shown = values[0] if len(values) == 1 else values
            return values, f"{key}={shown!r} was given{where(key)}"
        if key in given:
            return [given[key]], f"{key}={given[key]!r} was given{where(key)}"
        if key in preset:
            return [preset[key]], f"the scenario {preset_name!r} sets {key}={preset[key]!r}"
        return None

    learned = {label for label, _, pref in policies if pref is not None}
    required: dict[str, list[tuple[str, Any]]] = {}
    preferred: dict[str, list[tuple[str, Any]]] = {}
    for label, req, pref in policies:
        for key, value in req.items():
            required.setdefault(key, []).append((label, value))
        for key, value in (pref or {}).items():
            if key not in PRESENTATION_KEYS and key not in own:
                preferred.setdefault(key, []).append((label, value))

    shared = dict(given)
    applied: dict[str, tuple[Any, list[str], list[str]]] = {}
    for key, wishes in required.items():
        user = asked(key)
        if user is not None:  # the user's value stays; an algorithm that cannot run with it...
            values, text = user
            for _, wanted in wishes:
                if all(same_setting(v, wanted) for v in values):
                    continue
                holders = [label for label, v in wishes if same_setting(v, wanted)]
                if key in given or key in vary:
                    fix = f"leave {key} out or compare {_who(holders)} separately"
                else:
                    fix = (f"give {key}={wanted!r}{where(key)} to override the preset for every "
                           f"row, or compare {_who(holders)} separately")  # fmt: skip
                raise ValueError(f"{text}, but {_needs(holders)} {key}={wanted!r}"
                                 f"{_shape(holders, learned)}: an explicit setting is never "
                                 f"overridden; {fix}")  # fmt: skip
            continue
        if key in own:
            continue  # each algorithm's own (its Policy.env_kwargs adds it to its rows)
        value = _agreed(wishes, "{first} needs {key}={value!r} and {label} needs {key}={other!r}: "
                        "the rows of one comparison share {key}; compare them separately",
                        key=key)  # fmt: skip
        holders = list(dict.fromkeys(label for label, _ in wishes))
        trained = []
        for label, other in preferred.get(key, []):
            if not same_setting(other, value):
                raise ValueError(
                    f"{_needs(holders)} {key}={value!r}{_shape(holders, learned)}, but {label} "
                    f"was trained with {key}={other!r}: give {key}{where(key)} to run every row "
                    f"with one value ({label} then runs off its training env, with an "
                    "EnvShiftWarning), or compare them separately"
                )
            trained.append(label)
        shared[key] = value
        applied[key] = (value, holders, trained)
    for key, wishes in preferred.items():
        if key in required or asked(key) is not None:
            continue  # a requirement (checked above) or the user's value (the policy warns)
        value = _agreed(wishes, "{first} was trained with {key}={value!r} and {label} with "
                        "{key}={other!r}: give {key}{where} to run every row with one value (a "
                        "policy off its training env runs with an EnvShiftWarning), or compare "
                        "them separately", key=key, where=where(key))  # fmt: skip
        if not same_setting(value, defaults.get(key, env_default.get(key))):
            shared[key] = value
        applied[key] = (value, [], list(dict.fromkeys(label for label, _ in wishes)))
    for key, value in defaults.items():
        if key not in shared and key not in vary and asked(key) is None:
            shared[key] = value
    for key in vary:
        shared.pop(key, None)
    return shared, _applied_notes(applied, env_default, defaults, learned)


def _applied_notes(
    applied: Mapping[str, tuple[Any, list[str], list[str]]],
    env_default: Mapping[str, Any],
    defaults: Mapping[str, Any],
    learned: set[str],
) -> list[dict[str, Any]]:
    """One note per group of values brought by the same algorithms, for those that change the
    scenario (another value than the env's default, or than the tool's)."""
    groups: dict[tuple[tuple[str, ...], tuple[str, ...]], dict[str, Any]] = {}
    for key, (value, by, trained) in applied.items():
        usual = [env_default.get(key)] + ([defaults[key]] if key in defaults else [])
        if all(same_setting(value, u) for u in usual):
            continue
        groups.setdefault((tuple(by), tuple(trained)), {})[key] = value
    notes = []
    for (by, trained), values in groups.items():
        reasons = []
        if by:
            shape = set(by) <= learned
            reasons.append(f"the input shape of {_who(by)}" if shape else f"required by {_who(by)}")
        if trained:
            plural = "s" if len(values) > 1 else ""
            reasons.append(f"the training value{plural} of {_who(trained)}")
        pairs = ", ".join(f"{k}={_text(v)}" for k, v in values.items())
        notes.append({
            "env_kwargs": dict(values),
            "required_by": list(by),
            "trained_with": list(trained),
            "text": f"{pairs} for every row: {'; '.join(reasons)}",
        })  # fmt: skip
    return notes


def _text(value: Any) -> str:
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if isinstance(value, tuple) and all(isinstance(v, tuple) for v in value) and len(value) > 2:
        return f"[{len(value)} pairs]" if value else "[]"
    return repr(value) if isinstance(value, str) else str(value)


def scenario_line(env: str, shared: Mapping[str, Any], varied: Sequence[str]) -> str:
    """One line: the shared arguments that differ from the env's defaults, and which vary."""
    config, _ = _CONFIGS[env]
    defaults = dataclasses.asdict(config.create())
    uniform = (
        "p" in shared
        and "q" in shared
        and "sensors" in shared
        and all(tuple(pq) == (shared["p"], shared["q"]) for pq in shared["sensors"])
    )
    changed = [f"{k}={_text(v)}" for k, v in shared.items()
               if v != defaults.get(k) and not (k == "sensors" and uniform)]  # fmt: skip
    text = f"scenario ({env}): " + (", ".join(changed) if changed else "the env's defaults")
    own = [k for k in varied if k in ALGORITHM_KEYS[env]]
    varying = [k for k in varied if k not in own]
    if varying:
        text += "; varying: " + ", ".join(varying)
    if own:
        text += "; each algorithm's own: " + ", ".join(own)
    return text


def scenario_title(env: str, shared: Mapping[str, Any], width: int = 150) -> str:
    """Every shared argument, wrapped into lines of ``width`` characters (for a figure)."""
    import textwrap

    items = ", ".join(f"{k}={_text(v)}" for k, v in shared.items() if k != "render_mode")
    return "\n".join(textwrap.wrap(f"{env}: {items}", width))
