"""Named scenario presets: plain mappings of env arguments, documented, for both envs.

::

    import pettingzoo, uavsurv_envs
    from uavsurv_envs import scenarios

    scenarios.names()                           # every preset; names("search") for one env
    env = pettingzoo.make("parallel", "uavsurv/search-v0", scenario="fig5_6", n_uavs=4)
    env = search_v0.parallel_env(scenario="wide-area", comm_range=8)   # overrides win
    scenarios.get("ch4")                        # a copy of the preset's arguments

and ``python -m baselines.evaluate --scenario NAME`` / ``--list-scenarios``, and a training
config's ``env_kwargs: {scenario: NAME}``.

The thesis's set-ups (chapters 4-6) are the single source of the reproduction's env arguments
(``baselines/reproduction``): ``ch4``, ``ch5``, ``ch6`` are the chapters' common set-ups and
every experiment has a preset with what it fixes; what it varies is named in its
documentation (the preset holds one point of it, at the chapter's value). The other presets
are realistic missions built on the features beyond the thesis (docs/beyond.md).
A preset never sets ``render_mode``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

__all__ = ["SCENARIOS", "Scenario", "apply", "check", "describe", "get", "names"]


@dataclass(frozen=True)
class Scenario:
    """A preset: its env (``"search"`` or ``"observation"``), arguments and documentation."""

    name: str
    env: str
    kwargs: Mapping[str, Any]
    doc: str
    varies: str = ""
    source: str = ""
    tags: tuple[str, ...] = field(default=())


def _region_coast(rows: int, cols: int) -> list[list[bool]]:
    """An irregular coastline: the sea (outside the region) in the north-east corner."""
    return [[c < cols - max(0, (rows - r) - rows // 3) for c in range(cols)] for r in range(rows)]


def _block(top: int, left: int, height: int, width: int) -> list[tuple[int, int]]:
    return [(r, c) for r in range(top, top + height) for c in range(left, left + width)]


# -- the thesis -----------------------------------------------------------------------------------

CH4 = {
    "grid_shape": (10, 10),
    "n_targets": 1,
    "target_cells": [(5, 6)],
    "start": "random",
    "p": 0.9,
    "q": 0.2,
    "theta_plus": 0.99,
    "wiog_weight": 0.7,
    "comm_range": math.inf,
}
CH5 = {
    "grid_shape": (10, 10),
    "n_targets": 1,
    "start": "ground_station",
    "ground_station": (0, 0),
    "p": 0.9,
    "q": 0.2,
    "theta_plus": 0.99,
    "comm_range": 14.0,
}
FIG5_7 = {**CH5, "n_uavs": 3, "n_targets": 0, "max_cycles": 140}
"""Fig. 5.7's set-up (the reproduction reads A, B and E from it)."""
CH6 = {"n_uavs": 3, "n_targets": 8, "depth": 5, "alpha": 0.5, "max_cycles": 1000}

_THESIS: list[tuple[str, str, dict[str, Any], str, str, str]] = [
    # name, env, arguments, doc, varies, source
    ("ch4", "search", CH4, "Chapter 4's set-up: 10 x 10 cells, one target at (6, 7) 1-based, "
     "random starts, sweep mobility, p = 0.9, q = 0.2, θ+ = 0.99, w = 0.7, unlimited range.",
     "merge, n_uavs, comm_range, q", "section 4.4"),
    ("table4_2", "search", {**CH4, "comm_range": 6.0},
     "Table 4.2: percent gain of each merging strategy over UC.",
     "merge (UC/BU/AVG/WIOG/SDS), comm_range (2, 6, 14), n_uavs (2-5)", "Table 4.2"),
    ("fig4_5", "search", {**CH4, "n_uavs": 2}, "Fig. 4.5: T and e against q, A = 2.",
     "q (0.05-0.45), merge", "Fig. 4.5"),
    ("fig4_6", "search", {**CH4, "n_uavs": 5}, "Fig. 4.6: T and e against q, A = 5.",
     "q (0.05-0.45), merge", "Fig. 4.6"),
    ("fig4_7", "search", dict(CH4), "Fig. 4.7: T and e against A, unlimited range.",
     "n_uavs (1-5), merge", "Fig. 4.7"),
    ("fig4_8", "search", {**CH4, "n_uavs": 2}, "Fig. 4.8: T and e against r, A = 2.",
     "comm_range (0-14), merge", "Fig. 4.8"),
    ("fig4_9", "search", {**CH4, "n_uavs": 5}, "Fig. 4.9: T and e against r, A = 5.",
     "comm_range (0-14), merge", "Fig. 4.9"),
    ("ch5", "search", CH5, "Chapter 5's set-up: 10 x 10 cells, targets uniformly random, UAVs and "
     "the ground station at (1, 1) 1-based, r = 14 (unlimited on 10 x 10), p = 0.9, q = 0.2, "
     "θ+ = 0.99.", "n_uavs, n_targets, comm_range, grid_shape", "section 5.4.1"),
    ("fig5_4", "search", dict(CH5), "Fig. 5.4: CCT with M = 1-3, CDI and DDI with θ− = 0.5, "
     "0.1111.", "n_uavs (2-5)", "Fig. 5.4"),
    ("fig5_5", "search", {**CH5, "n_uavs": 2}, "Fig. 5.5: T against r for CCT, CDI, DDI, DCI.",
     "comm_range (0-14)", "Fig. 5.5"),
    ("fig5_6", "search", dict(CH5), "Fig. 5.6: US, CS, DCS, CCT, CDI, DDI against A.",
     "n_uavs (2-5)", "Fig. 5.6"),
    ("fig5_7", "search", FIG5_7, "Fig. 5.7: the spread of the observations per cell over "
     f"E = {FIG5_7['max_cycles']} steps, no targets.", "", "Fig. 5.7"),
    ("fig5_8", "search", {**CH5, "n_uavs": 3, "comm_range": math.inf},
     "Fig. 5.8: T and e against the grid size, unlimited communication.",
     "grid_shape (4 x 4 - 20 x 20)", "Fig. 5.8"),
    ("fig5_9", "search", {**CH5, "n_targets": 3}, "Fig. 5.9: T, e, FDR with B = 3 targets.",
     "n_uavs (2-5) with B = 3; n_targets (1-5) with A = 3", "Fig. 5.9"),
    ("fig5_10", "search", {**CH5, "n_targets": 3}, "Fig. 5.10: DDI against r with B = 3.",
     "comm_range (0-14), n_uavs (2-5)", "Fig. 5.10"),
    ("ch6", "observation", CH6, "Chapter 6's set-up: a 4096 m x 4096 m region, E = 1000 steps, a "
     "quad-tree of depth ε = 5, A = 3 UAVs, B = 8 targets, α = 0.5.", "alpha, n_uavs, n_targets, "
     "depth, start, obs_noise", "section 6.3"),
    ("fig6_4", "observation", {**CH6, "alpha": 0.9}, "Fig. 6.4: observations of each target by "
     "depth.", "alpha (0.9, 0.1)", "Fig. 6.4"),
    ("fig6_5", "observation", dict(CH6), "Fig. 6.5: the paths of one run.", "alpha (0.5, 0.1)",
     "Fig. 6.5"),
    ("fig6_6", "observation", dict(CH6), "Fig. 6.6: g against A/B.",
     "alpha (0.1, 0.5, 0.9), n_uavs (1-10), n_targets (10-100)", "Fig. 6.6"),
    ("fig6_7", "observation", dict(CH6), "Fig. 6.7: g against the depth ε.",
     "depth (1-7), alpha (0.1-1)", "Fig. 6.7"),
    ("fig6_8", "observation", dict(CH6), "Fig. 6.8: g_t over time.", "start (root, "
     "random_leaves)", "Fig. 6.8"),
    ("fig6_9", "observation", dict(CH6), "Fig. 6.9: g and C against the measurement noise.",
     "obs_noise (0-1e5)", "Fig. 6.9"),
]  # fmt: skip

# -- beyond the thesis (chapter 7's future work) --------------------------------------------------


def _mission(
    grid_shape: tuple[int, int],
    n_uavs: int,
    n_targets: int,
    comm_range: float,
    max_cycles: int,
    ground_station: tuple[int, int] = (0, 0),
    **features: Any,
) -> dict[str, Any]:
    """A mission beyond the thesis: the UAVs start at the ground station; ``features`` are the
    arguments of the features it is built on."""
    return {
        "grid_shape": grid_shape,
        "n_uavs": n_uavs,
        "n_targets": n_targets,
        "start": "ground_station",
        "ground_station": ground_station,
        "comm_range": comm_range,
        **features,
        "max_cycles": max_cycles,
    }


WIDE_AREA = _mission((50, 50), 10, 5, 10.0, 5000, no_fly_cells=_block(20, 20, 10, 10),
                     flight_time=300, recharge_steps=30)  # fmt: skip
FOREST = _mission((20, 20), 4, 3, 6.0, 4000, occluded_cells=_block(0, 10, 20, 10),
                  occluded_p=0.7, occluded_q=0.3)  # fmt: skip
LOSSY = _mission((20, 20), 5, 2, 6.0, 4000, packet_loss=0.3, comm_delay=3)
ATTRITION = _mission((20, 20), 6, 2, 8.0, 4000, uav_failure_prob=0.002)
COAST = _mission((30, 30), 5, 3, 8.0, 6000, ground_station=(29, 0),
                 region_mask=_region_coast(30, 30))  # fmt: skip

_BEYOND: list[tuple[str, str, dict[str, Any], str]] = [
    ("wide-area", "search", WIDE_AREA, "A 50 x 50 area searched by 10 UAVs from a ground station "
     "in the corner, a 10 x 10 no-fly zone in the middle, 300 steps of flight on a battery (30 "
     "steps to recharge), r = 10, five targets."),
    ("forest", "search", FOREST, "A 20 x 20 area whose eastern half is forest: the canopy "
     "degrades the sensor to p = 0.7, q = 0.3 there; four UAVs, r = 6, three targets."),
    ("lossy-network", "search", LOSSY, "A 20 x 20 area, five UAVs on a poor network: r = 6, "
     "30 % packet loss and messages that take 3 steps; two targets."),
    ("attrition", "search", ATTRITION, "A 20 x 20 area, six UAVs each lost with probability "
     "0.002 per step (about 55 % lost within 400 steps); r = 8, two targets."),
    ("coast", "search", COAST, "An irregular 30 x 30 region (the sea in the north-east corner "
     "cannot be entered and holds no targets), five UAVs from a ground station in the "
     "south-west; r = 8, three targets."),
]  # fmt: skip

SCENARIOS: dict[str, Scenario] = {}
for _name, _env, _kwargs, _doc, _varies, _source in _THESIS:
    SCENARIOS[_name] = Scenario(_name, _env, _kwargs, _doc, _varies, _source, ("thesis",))
for _name, _env, _kwargs, _doc in _BEYOND:
    SCENARIOS[_name] = Scenario(_name, _env, _kwargs, _doc, "", "chapter 7", ("beyond",))


def names(env: str | None = None) -> list[str]:
    """The presets' names (of one env: ``"search"`` or ``"observation"``), in their order."""
    if env is not None and env not in ("search", "observation"):
        raise ValueError(f"env must be 'search', 'observation' or None, got {env!r}")
    return [n for n, s in SCENARIOS.items() if env is None or s.env == env]


def _lookup(name: Any) -> Scenario:
    if not isinstance(name, str) or name not in SCENARIOS:
        import difflib

        close = difflib.get_close_matches(str(name), list(SCENARIOS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown scenario {name!r}{hint}; available: {', '.join(SCENARIOS)}")
    return SCENARIOS[name]


def get(name: str) -> dict[str, Any]:
    """A copy of the preset's env arguments.

    Raises:
        ValueError: unknown name (with a did-you-mean).
    """
    kwargs = _lookup(name).kwargs
    return {k: (list(v) if isinstance(v, list) else v) for k, v in kwargs.items()}


def describe(name: str) -> str:
    """One paragraph: the preset's documentation, what its experiment varies, its source."""
    s = _lookup(name)
    text = f"{s.name} ({s.env} env; {s.source}): {s.doc}"
    return text + (f" Varies: {s.varies}." if s.varies else "")


def apply(env: str, kwargs: Mapping[str, Any]) -> dict[str, Any]:
    """``kwargs`` with its ``scenario`` (if any) expanded: the preset's arguments, overridden by
    the other keys of ``kwargs`` (``scenario`` itself is kept, so the config records it).

    Raises:
        ValueError: an unknown scenario, or one of the other env.
    """
    kwargs = dict(kwargs)
    name = kwargs.get("scenario")
    if name is None:
        return kwargs
    preset = _lookup(name)
    if preset.env != env:
        raise ValueError(f"scenario {name!r} is a preset of the {preset.env} env, not {env!r}")
    return {**get(name), **kwargs}


def check(name: str, value: Any, ctx: Mapping[str, Any]) -> str | None:
    """The ``scenario`` parameter's check (the env configs): None or a known preset."""
    return None if value is None else _lookup(value).name
