"""The cooperative search env's parameters (defined once) and its validated, frozen config.

:data:`PARAMS` is the single source of every argument of ``search_v0.parallel_env``: its name,
default, type, check and one line of documentation. The env constructor's signature, EzPickle,
the vector env, the coordinator, the evaluation CLI's help and the Arguments table of the
documentation page (:mod:`uavsurv_envs.search_v0`) all derive from it. Adding a parameter means
adding one :class:`~uavsurv_envs._core.params.Param` here and the code that uses it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from uavsurv_envs._core import params as _params
from uavsurv_envs._core.params import Param
from uavsurv_envs.search import comms
from uavsurv_envs.search.merging import RECEIVER_RULES, UNVISITED_RULES
from uavsurv_envs.validation import (
    as_sequence,
    boolean,
    check_cell,
    check_cells,
    check_choice,
    check_float,
    check_int,
    check_shape2,
    choice,
    integer,
    optional,
    real,
    render_mode,
)

MERGES = ("none", "bu", "avg", "wiog", "sdm")
TOPOLOGIES = ("uav", "ground_station", "both")
RELAYS = ("none", "connected")
ZERO_RANGES = ("none", "same_cell")
TERMINATIONS = ("any_holder", "team")
STARTS = ("random", "ground_station")
RENDER_MODES = ("human", "rgb_array")
INFO_FORMATS = ("python", "arrays")
GROUND_STATION = "ground_station"


def check_sensor(name: str, p: Any, q: Any) -> tuple[float, float]:
    """Validate an informative binary sensor: 0.5 < p <= 1 and 0 <= q < 0.5 (section 4.2)."""
    return _check_p(f"{name} detection probability p", p), _check_q(
        f"{name} false-alarm probability q", q
    )


def _check_p(name: str, p: Any) -> float:
    return check_float(name, p, 0.5, 1.0, low_open=True, why="informative sensor")


def _check_q(name: str, q: Any) -> float:
    return check_float(name, q, 0.0, 0.5, high_open=True, why="informative sensor")


def _n_cells(ctx: Mapping[str, Any]) -> int:
    return ctx["grid_shape"][0] * ctx["grid_shape"][1]


def _n_targets(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    return check_int(name, value, 0, _n_cells(ctx))


def _target_cells(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    if value is None:
        return None
    cells = check_cells(name, value, ctx["grid_shape"], distinct=True)
    if len(cells) != ctx["n_targets"]:
        raise ValueError(
            f"{name} must contain n_targets={ctx['n_targets']} cells, got {len(cells)}"
        )
    return cells


def _start(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    if isinstance(value, str):
        return STARTS[STARTS.index(check_choice(name, value, STARTS))]
    return check_cells(name, value, ctx["grid_shape"], length=ctx["n_uavs"])


def _cell(name: str, value: Any, ctx: Mapping[str, Any]) -> tuple[int, int]:
    return check_cell(name, value, ctx["grid_shape"])


def _sensors(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    if value is None:
        return None  # n_uavs copies of (p, q), resolved in _finish
    n_uavs = ctx["n_uavs"]
    value = as_sequence(value)
    if not isinstance(value, (list, tuple)) or len(value) != n_uavs:
        raise ValueError(f"{name} must be a list of n_uavs={n_uavs} (p, q) pairs, got {value!r}")
    checked = []
    for i, pair in enumerate(value):
        if not isinstance(pair, (list, tuple)) or len(pair) != 2:
            raise ValueError(f"{name}[{i}] must be a (p, q) pair, got {pair!r}")
        checked.append(check_sensor(f"{name}[{i}]", pair[0], pair[1]))
    return tuple(checked)


def _max_cycles(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    return check_int(name, 10 * _n_cells(ctx) if value is None else value, 1)


def _comm_topology(name: str, value: Any, ctx: Mapping[str, Any]) -> str:
    value = choice(TOPOLOGIES)(name, value, ctx)
    if value != "uav" and ctx["ground_station"] is None:
        raise ValueError(f"{name}={value!r} needs a ground_station cell, got None")
    return value


def _render_map(name: str, value: Any, ctx: Mapping[str, Any]) -> str:
    holders = [f"uav_{i}" for i in range(ctx["n_uavs"])]
    if ctx["ground_station"] is not None:
        holders.append(GROUND_STATION)
    return choice(holders)(name, value, ctx)


PARAMS: tuple[Param, ...] = (
    Param("grid_shape", (10, 10), "tuple[int, int]", "(L, W) rows and columns.",
          lambda n, v, c: check_shape2(n, v)),
    Param("n_uavs", 2, "int", "A.", integer(1)),
    Param("n_targets", 1, "int", "B stationary targets, at most one per cell.", _n_targets),
    Param("target_cells", None, "list[tuple[int, int]] | None",
          "fixed target cells (0-based (row, col)); else uniform per reset.", _target_cells),
    Param("start", "random", "str | list[tuple[int, int]]",
          '"random" (chapter 4), "ground_station" (chapter 5) or A cells (may coincide).',
          _start),
    Param("ground_station", (0, 0), "tuple[int, int] | None",
          "ground-station cell, or None for none.", optional(_cell)),
    Param("p", 0.9, "float", "detection probability, 0.5 < p <= 1 (Eq. 3.4).",
          lambda n, v, c: _check_p("sensor detection probability p", v)),
    Param("q", 0.2, "float", "false-alarm probability, 0 <= q < 0.5 (Eq. 3.4).",
          lambda n, v, c: _check_q("sensor false-alarm probability q", v)),
    Param("sensors", None, "list[tuple[float, float]] | None",
          "per-UAV (p, q) for heterogeneous teams (overrides p, q).", _sensors),
    Param("theta_plus", 0.99, "float", "declaration threshold Θ+ (Eq. 3.9), in (0.5, 1).",
          real(0.5, 1.0, low_open=True, high_open=True)),
    Param("max_cycles", None, "int | None", "truncation; None = 10 * L * W.", _max_cycles),
    Param("comm_range", math.inf, "float",
          "r in cells, Euclidean, <= is in range; 0 = no communication.",
          real(0.0, allow_inf=True)),
    Param("zero_range", "none", "str",
          'r = 0: "none" (section 3.2.6: no links) or "same_cell" (co-located holders link).',
          choice(ZERO_RANGES)),
    Param("relay", "none", "str",
          '"connected": information floods a connected component in one step.',
          choice(RELAYS)),
    Param("merge", "bu", "str",
          '"none" (UC: no communication), "bu", "avg", "wiog" or "sdm" (section 4.3).',
          choice(MERGES)),
    Param("wiog_weight", 0.7, "float", "w of Eq. 4.8 (0 = plain IOG).", real(0.0, 1.0)),
    Param("avg_unvisited", "ignore", "str",
          'reading of Eq. 4.4\'s special case: "ignore" or "literal" (see Merging).',
          choice(UNVISITED_RULES)),
    Param("merge_receivers", "all", "str",
          'who takes an AVG/WIOG merge: "all" or "outdated" (see Merging).',
          choice(RECEIVER_RULES)),
    Param("comm_topology", "uav", "str",
          '"uav", "ground_station" (UAVs only with the station: DCI, 5.3.4) or "both".',
          _comm_topology),
    Param("packet_loss", 0.0, "float",
          "probability that a link drops in a step (each undirected link).",
          real(0.0, 1.0, high_open=True)),
    Param("termination", "any_holder", "str", '"any_holder" (Eq. 3.8) or "team"; see Ending.',
          choice(TERMINATIONS)),
    Param("reward_correct", 1.0, "float",
          "reward per newly declared target cell (team-wide, first time).", real(0.0)),
    Param("penalty_false", 1.0, "float", "penalty per newly declared empty cell.", real(0.0)),
    Param("penalty_time", 0.01, "float", "penalty per step.", real(0.0)),
    Param("state_targets", False, "bool",
          "include the true target layout in state() (for critics).", boolean()),
    Param("action_mask_in_obs", False, "bool",
          "observations become Dict(observation=Box, action_mask=Box(0, 1, (5,), int8)).",
          boolean()),
    Param("info_format", "python", "str",
          'infos as Python values ("python") or fixed-shape arrays for TorchRL ("arrays").',
          choice(INFO_FORMATS)),
    Param("render_mode", None, "str | None", '"rgb_array" or "human".',
          render_mode(RENDER_MODES)),
    Param("render_map", "uav_0", "str", 'whose map the frame shows ("uav_i" or "ground_station").',
          _render_map),
)  # fmt: skip
"""Every argument of the search env, in the order of its signature."""


def _finish(values: dict[str, Any]) -> dict[str, Any]:
    """Relations that involve later parameters, and defaults that depend on several."""
    if values["start"] == "ground_station" and values["ground_station"] is None:
        raise ValueError("start='ground_station' needs a ground_station cell, got None")
    if values["sensors"] is None:
        values["sensors"] = ((values["p"], values["q"]),) * values["n_uavs"]
    return values


class _SearchConfigBase:
    """Derived quantities of a :class:`SearchConfig` (its fields come from :data:`PARAMS`)."""

    grid_shape: tuple[int, int]
    n_uavs: int
    ground_station: tuple[int, int] | None
    comm_topology: str
    comm_range: float
    zero_range: str
    merge: str

    @classmethod
    def create(cls, **kwargs: Any) -> SearchConfig:
        """Validate ``kwargs`` (the env's arguments; missing ones take their defaults).

        Resolves ``max_cycles=None`` to ``10 * L * W`` and ``sensors=None`` to ``n_uavs``
        copies of ``(p, q)``.

        Raises:
            TypeError: an unknown argument.
            ValueError: an invalid value, naming the argument, the value and what is allowed.
        """
        return cls(**_params.resolve(PARAMS, kwargs, "the search env", _finish))

    @property
    def n_cells(self) -> int:
        return self.grid_shape[0] * self.grid_shape[1]

    @property
    def n_holders(self) -> int:
        """Map holders: the UAVs and, if there is one, the ground station (last index)."""
        return self.n_uavs + int(self.ground_station is not None)

    @property
    def ground_station_links(self) -> bool:
        """Whether the ground station takes part in communication and keeps a merged map."""
        return (
            self.ground_station is not None and self.comm_topology != "uav" and self.merge != "none"
        )

    @property
    def range_covers_grid(self) -> bool:
        """Whether ``comm_range`` links every pair of holders wherever they are (at least the
        grid's diagonal; ``r = 0`` links nobody under ``zero_range="none"``, even on one cell)."""
        return comms.range_covers_grid(self.comm_range, self.zero_range, self.grid_shape)

    @property
    def holders(self) -> list[str]:
        """Names of the map holders: ``uav_0 .. uav_{A-1}`` and ``ground_station`` if any."""
        names = [f"uav_{i}" for i in range(self.n_uavs)]
        return names + ([GROUND_STATION] if self.ground_station is not None else [])


SearchConfig = _params.make_config(
    "SearchConfig",
    PARAMS,
    _SearchConfigBase,
    "All settings of the search env, validated and frozen (build with ``SearchConfig.create``;"
    " fields: :data:`PARAMS`).",
)
