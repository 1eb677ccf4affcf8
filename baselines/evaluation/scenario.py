"""The scenario of an evaluation: every env argument as resolved by the env's config."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

from uavsurv_envs.multiscale.config import PARAMS as OBSERVATION_PARAMS
from uavsurv_envs.multiscale.config import ObservationConfig
from uavsurv_envs.search.config import PARAMS as SEARCH_PARAMS
from uavsurv_envs.search.config import SearchConfig

__all__ = ["common", "resolve", "scenario_line", "scenario_title"]

_CONFIGS = {
    "search": (SearchConfig, SEARCH_PARAMS),
    "observation": (ObservationConfig, OBSERVATION_PARAMS),
}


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
    if varied:
        text += "; varying: " + ", ".join(varied)
    return text


def scenario_title(env: str, shared: Mapping[str, Any], width: int = 150) -> str:
    """Every shared argument, wrapped into lines of ``width`` characters (for a figure)."""
    import textwrap

    items = ", ".join(f"{k}={_text(v)}" for k, v in shared.items() if k != "render_mode")
    return "\n".join(textwrap.wrap(f"{env}: {items}", width))
