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

from uavsurv_envs import scenarios as _scenarios
from uavsurv_envs._core import params as _params
from uavsurv_envs._core.params import DEFAULT_KERNEL, Param, check_kernel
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


def _region_mask(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    """An ``(L, W)`` array of booleans (or 0/1), as a tuple of row tuples; None = every cell."""
    if value is None:
        return None
    import numpy as np

    rows, cols = ctx["grid_shape"]
    try:
        mask = np.asarray(value)
    except (TypeError, ValueError):
        mask = None
    if mask is None or mask.shape != (rows, cols):
        shape = None if mask is None else mask.shape
        raise ValueError(f"{name} must be an (L, W) = {(rows, cols)} array of booleans, got "
                         f"shape {shape}")  # fmt: skip
    if mask.dtype != bool:
        if mask.dtype.kind not in "iuf" or not np.isin(mask, (0, 1)).all():
            raise ValueError(f"{name} must hold booleans or 0/1, got values "
                             f"{sorted(set(mask.ravel().tolist()))[:5]}")  # fmt: skip
        mask = mask.astype(bool)
    if not mask.any():
        raise ValueError(f"{name} must contain at least one cell of the region")
    return tuple(tuple(bool(x) for x in row) for row in mask)


def _cell_set(name: str, value: Any, ctx: Mapping[str, Any]) -> tuple[tuple[int, int], ...]:
    """Cells (duplicates merged), sorted; None or [] = none."""
    if value is None:
        return ()
    return tuple(sorted(set(check_cells(name, value, ctx["grid_shape"]))))


def _comm_delay(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    value = check_int(name, value, 0)
    if value > 0 and ctx["relay"] != "none":
        raise ValueError(f"{name}={value} needs relay='none' (a relayed flood has no delay "
                         f"model), got relay={ctx['relay']!r}")  # fmt: skip
    return value


def _occluded_sensor(kind: str) -> Any:
    def check(name: str, value: Any, ctx: Mapping[str, Any]) -> float:
        return _check_p(name, value) if kind == "p" else _check_q(name, value)

    return check


def _render_map(name: str, value: Any, ctx: Mapping[str, Any]) -> str:
    holders = [f"uav_{i}" for i in range(ctx["n_uavs"])]
    if ctx["ground_station"] is not None:
        holders.append(GROUND_STATION)
    return choice(holders)(name, value, ctx)


PARAMS: tuple[Param, ...] = (
    Param("scenario", None, "str | None",
          "a preset of uavsurv_envs.scenarios; the other arguments override its values.",
          lambda n, v, c: _scenarios.check(n, v, c)),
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
    Param("comm_delay", 0, "int",
          "steps a message takes: a holder merges what its neighbours sent that many steps ago.",
          _comm_delay),
    Param("uav_failure_prob", 0.0, "float",
          "probability that a UAV is lost in a step (each UAV, each step); see UAV loss.",
          real(0.0, 1.0, high_open=True)),
    Param("flight_time", None, "int | None",
          "steps of flight on a full battery; None = unlimited (see Flight time).",
          optional(integer(1))),
    Param("recharge_steps", 1, "int",
          "steps parked at the ground station that refill an empty battery.", integer(1)),
    Param("region_mask", None, "array (L, W) of bool | None",
          "the search region; cells outside hold no targets and cannot be entered.",
          _region_mask),
    Param("no_fly_cells", None, "list[tuple[int, int]] | None",
          "cells that cannot be entered (and hold no targets).", _cell_set),
    Param("occluded_cells", None, "list[tuple[int, int]] | None",
          "cells seen through an occlusion (e.g. a canopy): the sensor is (occluded_p, "
          "occluded_q) there.", _cell_set),
    Param("occluded_p", 0.7, "float", "detection probability in occluded cells.",
          _occluded_sensor("p")),
    Param("occluded_q", 0.3, "float", "false-alarm probability in occluded cells.",
          _occluded_sensor("q")),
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
    Param("kernel", DEFAULT_KERNEL, "str",
          'the step: compiled ("numba", bit-identical) or the numpy reference ("numpy").',
          check_kernel),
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
    _check_region(values)
    return values


def _check_region(values: Mapping[str, Any]) -> None:
    """Cells that must be enterable are; targets fit in the enterable cells."""
    region, no_fly = values["region_mask"], set(values["no_fly_cells"])
    if region is None and not no_fly and not values["occluded_cells"]:
        return
    rows, cols = values["grid_shape"]

    def enterable(cell: tuple[int, int]) -> bool:
        return (region is None or region[cell[0]][cell[1]]) and cell not in no_fly

    blocked = [c for c in values["occluded_cells"] if not enterable(c)]
    if blocked:
        raise ValueError(f"occluded_cells {blocked} are no-fly or outside region_mask")
    n_enterable = sum(enterable((r, c)) for r in range(rows) for c in range(cols))
    if n_enterable == 0:
        raise ValueError("no cell is enterable: region_mask minus no_fly_cells is empty")
    if values["n_targets"] > n_enterable:
        raise ValueError(f"n_targets={values['n_targets']} exceeds the {n_enterable} "
                         "enterable cells (targets are never in no-fly cells or outside "
                         "region_mask)")  # fmt: skip
    named = [("ground_station", [values["ground_station"]] if values["ground_station"] else []),
             ("target_cells", values["target_cells"] or []),
             ("start", [] if isinstance(values["start"], str) else values["start"])]  # fmt: skip
    for name, cells in named:
        bad = [c for c in cells if not enterable(c)]
        if bad:
            raise ValueError(f"{name} {bad} must be enterable cells (not no-fly, inside "
                             "region_mask)")  # fmt: skip


class _SearchConfigBase:
    """Derived quantities of a :class:`SearchConfig` (its fields come from :data:`PARAMS`)."""

    grid_shape: tuple[int, int]
    n_uavs: int
    ground_station: tuple[int, int] | None
    comm_topology: str
    comm_range: float
    zero_range: str
    merge: str
    region_mask: Any
    no_fly_cells: tuple[tuple[int, int], ...]
    occluded_cells: tuple[tuple[int, int], ...]

    @classmethod
    def create(cls, **kwargs: Any) -> SearchConfig:
        """Validate ``kwargs`` (the env's arguments; missing ones take their defaults).

        Resolves ``max_cycles=None`` to ``10 * L * W`` and ``sensors=None`` to ``n_uavs``
        copies of ``(p, q)``.

        Raises:
            TypeError: an unknown argument.
            ValueError: an invalid value, naming the argument, the value and what is allowed.
        """
        kwargs = _scenarios.apply("search", kwargs)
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
    def enterable_cells(self) -> Any:
        """``(C,)`` bool: cells a UAV may enter (inside ``region_mask``, not no-fly)."""
        import numpy as np

        rows, cols = self.grid_shape
        out = np.ones(rows * cols, dtype=bool)
        if self.region_mask is not None:
            out &= np.array(self.region_mask, dtype=bool).reshape(-1)
        for r, c in self.no_fly_cells:
            out[r * cols + c] = False
        return out

    @property
    def occluded_mask(self) -> Any:
        """``(C,)`` bool: occluded cells."""
        import numpy as np

        rows, cols = self.grid_shape
        out = np.zeros(rows * cols, dtype=bool)
        for r, c in self.occluded_cells:
            out[r * cols + c] = True
        return out

    @property
    def has_obstacles(self) -> bool:
        """Some cell of the grid cannot be entered."""
        outside = self.region_mask is not None and not all(map(all, self.region_mask))
        return outside or bool(self.no_fly_cells)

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
