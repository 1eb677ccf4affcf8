"""The cooperative search env's parameters (defined once) and its validated, frozen config.

:data:`PARAMS` is the single source of every argument of ``search_v0.parallel_env``: its name,
default, type, check and one line of documentation. The env constructor's signature, EzPickle,
the vector env, the coordinator, the evaluation CLI's help and the Arguments table of the
documentation page (:mod:`uavsurv_envs.search_v0`) all derive from it. Adding a parameter means
adding one :class:`~uavsurv_envs._core.params.Param` here and the code that uses it.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from typing import Any

from uavsurv_envs._core import params as _params
from uavsurv_envs._core import shared_params as _shared
from uavsurv_envs._core.names import GROUND_STATION, agent_names
from uavsurv_envs._core.params import MAX_REWARD, MAX_STEPS, Param, check_memory
from uavsurv_envs._core.shared_params import INFO_FORMATS as INFO_FORMATS
from uavsurv_envs._core.shared_params import RENDER_MODES as RENDER_MODES
from uavsurv_envs._core.validation import (
    as_sequence,
    boolean,
    check_cell,
    check_cells,
    check_choice,
    check_float,
    check_int,
    check_shape2,
    choice,
    choice_scalar,
    is_sequence,
    optional,
    real,
    short_repr,
)
from uavsurv_envs.search import comms
from uavsurv_envs.search.actions import N_ACTIONS
from uavsurv_envs.search.merging import (
    MERGE_RULES,
    RECEIVER_RULES,
    SIMULTANEOUS_RULES,
    UNVISITED_RULES,
)

MERGES = tuple(MERGE_RULES)  # the merge-rule registry (merging.MERGE_RULES)
TOPOLOGIES = ("uav", "ground_station", "both")
RELAYS = ("none", "connected")
ZERO_RANGES = ("none", "same_cell")
TERMINATIONS = ("any_holder", "team")
STARTS = ("random", "ground_station")

MAX_GRID_SIDE = 2**15
"""Largest side of ``grid_shape``: a grid has at most 2**30 cells, whose flat indices fit the
int32 of the sensor log and the compiled step (memory bounds the product further)."""

MAX_UAVS = 1000
"""Largest ``n_uavs`` of the search env: the maps, observations and state channels grow with
A x L x W, and what linked holders learn of each other's logs in a step with A**3 (7.5 GiB at
A = 1000, where a step already takes seconds); memory bounds it further."""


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


def _n_uavs(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    """``n_uavs`` in [1, MAX_UAVS], and the team's maps and observations on ``grid_shape`` within
    the memory budget (checked here, before any later argument builds anything of the grid's
    size; the whole estimate is checked once every argument is known)."""
    value = check_int(name, value, 1, MAX_UAVS)
    parts = memory_parts({"grid_shape": ctx["grid_shape"], "n_uavs": value})
    check_memory(f"grid_shape={ctx['grid_shape']} with {name}={value}", parts)
    return value


def _n_targets(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    return check_int(name, value, 0, _n_cells(ctx), why="at most one target per cell")


def _target_cells(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    if value is None:
        return None
    cells = check_cells(name, value, ctx["grid_shape"], distinct=True)
    if len(cells) != ctx["n_targets"]:
        raise ValueError(
            f"{name} must contain n_targets={ctx['n_targets']} cells, got {len(cells)}"
        )
    return cells or None  # no target: the same episodes as n_targets=0 with None


def _start(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    plain = choice_scalar(value)
    if isinstance(plain, str):
        return check_choice(name, plain, STARTS)
    if not is_sequence(value):
        raise ValueError(f"{name} must be one of {STARTS} or n_uavs={ctx['n_uavs']} (row, "
                         f"column) cells, got {short_repr(value)}")  # fmt: skip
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
    if value is None:
        return min(10 * _n_cells(ctx), MAX_STEPS)
    return check_int(name, value, 1, MAX_STEPS)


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
    max_cycles = ctx["max_cycles"]
    why = f"a message must be able to arrive within max_cycles={max_cycles}"
    value = check_int(name, value, 0, max_cycles, why=why)
    if value > 0 and ctx["relay"] != "none":
        raise ValueError(f"{name}={value} needs relay='none' (a relayed flood has no delay "
                         f"model), got relay={ctx['relay']!r}")  # fmt: skip
    return value


def _occluded_sensor(kind: str) -> Any:
    def check(name: str, value: Any, ctx: Mapping[str, Any]) -> float:
        return _check_p(name, value) if kind == "p" else _check_q(name, value)

    return check


def _render_map(name: str, value: Any, ctx: Mapping[str, Any]) -> str:
    """A holder's name: ``"uav_i"`` (``0 <= i < n_uavs``) or ``"ground_station"`` if there is
    one (matched without listing every UAV)."""
    n, station = ctx["n_uavs"], ctx["ground_station"] is not None
    plain = choice_scalar(value)
    if type(plain) is str:
        if plain == GROUND_STATION and station:
            return GROUND_STATION
        uav = re.fullmatch(r"uav_(0|[1-9][0-9]{0,5})", plain)
        if uav is not None and int(uav.group(1)) < n:
            return plain
    holders = ("'uav_0'" if n == 1 else f"'uav_0' ... 'uav_{n - 1}'") + (
        f" or {GROUND_STATION!r}" if station else "")  # fmt: skip
    raise ValueError(f"{name} must be one of {holders}, got {short_repr(value)}")


def _reward(name: str, value: Any, ctx: Mapping[str, Any]) -> float:
    return check_float(name, value, 0.0, MAX_REWARD, why="rewards and returns stay finite")


def _steps(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    return check_int(name, value, 1, MAX_STEPS)


PARAMS: tuple[Param, ...] = (
    _shared.SCENARIO,
    Param("grid_shape", (10, 10), "tuple[int, int]",
          f"(L, W) rows and columns, each 1 to {MAX_GRID_SIDE} (and within the memory budget).",
          lambda n, v, c: check_shape2(n, v, 1, MAX_GRID_SIDE)),
    Param("n_uavs", 2, "int", f"A, 1 to {MAX_UAVS} (and within the memory budget).", _n_uavs),
    Param("n_targets", 1, "int",
          "B stationary targets, 0 to L * W (at most one per cell; 0: episodes only truncate).",
          _n_targets),
    Param("target_cells", None, "list[tuple[int, int]] | None",
          "fixed target cells (0-based (row, col)); else uniform per reset ([] = None).",
          _target_cells),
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
    Param("max_cycles", None, "int | None",
          "truncation, 1 to 2**31 - 1; None = 10 * L * W (capped there).", _max_cycles),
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
    Param("avg_unvisited", "literal", "str",
          'unvisited cells in AVG/WIOG\'s mean: "literal" (Eq. 4.4 as printed) or "ignore" '
          "(see Merging).",
          choice(UNVISITED_RULES)),
    Param("merge_receivers", "all", "str",
          'who takes an AVG/WIOG merge: "all" or "outdated" (see Merging).',
          choice(RECEIVER_RULES)),
    Param("merge_simultaneous", "fuse", "str",
          'simultaneous observations of a cell (equal newest stamps): "fuse" (Bayes, once each) '
          'or "lowest_index" (Eq. 4.3\'s tie to the lowest index, nothing fused; see Merging).',
          choice(SIMULTANEOUS_RULES)),
    Param("comm_topology", "uav", "str",
          '"uav", "ground_station" (UAVs only with the station: DCI, 5.3.4) or "both".',
          _comm_topology),
    Param("packet_loss", 0.0, "float",
          "probability that a link drops in a step (each undirected link).",
          real(0.0, 1.0, high_open=True)),
    Param("comm_delay", 0, "int",
          "steps a message takes (0 to max_cycles): a holder merges what its neighbours sent that "
          "many steps ago.", _comm_delay),
    Param("uav_failure_prob", 0.0, "float",
          "probability that a UAV is lost in a step (each UAV, each step); see UAV loss.",
          real(0.0, 1.0, high_open=True)),
    Param("flight_time", None, "int | None",
          "steps of flight on a full battery, 1 to 2**31 - 1; None = unlimited (see Flight time).",
          optional(_steps)),
    Param("recharge_steps", 1, "int",
          "steps parked at the ground station that refill an empty battery, 1 to 2**31 - 1.",
          _steps),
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
          "reward per newly declared target cell (team-wide, first time), 0 to 1e9.", _reward),
    Param("penalty_false", 1.0, "float", "penalty per newly declared empty cell, 0 to 1e9.",
          _reward),
    Param("penalty_time", 0.01, "float", "penalty per step, 0 to 1e9.", _reward),
    Param("state_targets", False, "bool",
          "include the true target layout in state() (for critics).", boolean()),
    _shared.action_mask_in_obs(N_ACTIONS),
    _shared.INFO_FORMAT,
    _shared.kernel('the step: compiled ("numba", bit-identical) or the numpy reference '
                   '("numpy").'),
    _shared.RENDER_MODE,
    Param("render_map", "uav_0", "str", 'whose map the frame shows ("uav_i" or "ground_station").',
          _render_map),
)  # fmt: skip
"""Every argument of the search env, in the order of its signature."""


def _log_capacity(max_cycles: int) -> int:
    """Steps the sensor log holds at the end of an episode of ``max_cycles`` steps (it starts
    with ``min(max_cycles, 1024)`` and doubles)."""
    if max_cycles <= 1024:
        return max_cycles
    return 1024 << math.ceil(math.log2(max_cycles / 1024))


def memory_parts(values: Mapping[str, Any] | Any, n_envs: int = 1) -> dict[str, int]:
    """Estimated bytes of the arrays of ``n_envs`` episodes of a config, by part, at their
    largest: the state, one step's observations and work space, one ``state()``, and the
    sensor log of an episode of up to ``10 L W`` steps (the default ``max_cycles``; beyond, the
    log grows by 5 bytes per UAV and step, so that a huge ``max_cycles`` may stand for "until
    the search ends").

    Args:
        values: the config's values (a :class:`SearchConfig` or its dict); only
            ``grid_shape`` and ``n_uavs`` are needed, and the other values default to the least
            they could cost (no ground station, one sensor class, no log, no delay).
        n_envs: episodes stepped together (a vector env's ``n_envs``).

    Returns:
        ``{part: bytes}``; the parts name the arguments they grow with.
    """
    get: Callable[..., Any] = (
        values.get if isinstance(values, Mapping) else lambda k, d=None: getattr(values, k, d)
    )
    rows, cols = get("grid_shape")
    c, a, n = rows * cols, get("n_uavs"), n_envs
    h = a + int(get("ground_station") is not None)
    k = len(set(get("sensors") or ((0.0, 0.0),)))  # sensor classes of the counts
    obstacles = get("region_mask") is not None or bool(get("no_fly_cells"))
    battery = get("flight_time") is not None
    obs_channels = 5 + int(battery) + int(obstacles) + int(bool(get("occluded_cells")))
    state_channels = a + 2 * h + 2 + int(obstacles) + (a if battery else 0)
    log_steps = _log_capacity(min(get("max_cycles", 0), 10 * c))
    d = get("comm_delay", 0)
    return {
        # log-odds, time stamps, per-class counts (N, H, [K,] C); targets, declared cells (N, C)
        "maps (grid_shape x n_uavs)": n * h * c * (16 + 8 * k) + 2 * n * c,
        # one step's (N, A, K, C) float32 channels and the belief's (N, A, C) float64 tanh
        "observations (grid_shape x n_uavs)": n * a * c * (4 * obs_channels + 8),
        "state() (grid_shape x n_uavs)": n * state_channels * c * 4,
        # cell (int32) and outcome (bool) of every UAV's reading
        "sensor log (n_uavs x max_cycles)": n * a * log_steps * 5,
        # links, adjacency (N, H, H); what each holder knows of each log (N, H, A) int64 and,
        # gathered per link in a step of the reference, (N, H, H, A); the infos' neighbours
        "links (n_uavs x n_uavs x n_uavs)": n * h * (8 * a + 3 * h + 8 * h * a) + 8 * a * h,
        # the messages in flight (d, N, H, ...) and the merge of 2H maps when they arrive
        "delayed messages (comm_delay)": d * n * h * (16 * c + 8 * a + h)
        + 48 * n * h * c * (d > 0),
        # a step's merge temporaries (a few maps' size), the compiled step's written cells and
        # dirty lists
        "work space (grid_shape x n_uavs)": 48 * n * h * c + n * a * c // 2,
        # the move and mask tables (C, 5), the region's cells, the env's (row, col) of each cell
        "cell tables (grid_shape)": 288 * c,
    }


def _finish(values: dict[str, Any]) -> dict[str, Any]:
    """Relations that involve later parameters, and defaults that depend on several."""
    if values["start"] == "ground_station" and values["ground_station"] is None:
        raise ValueError("start='ground_station' needs a ground_station cell, got None")
    if values["sensors"] is None:
        values["sensors"] = ((values["p"], values["q"]),) * values["n_uavs"]
    check_memory(_memory_text(values), memory_parts(values))
    _check_region(values)
    return values


def _memory_text(values: Mapping[str, Any], n_envs: int | None = None) -> str:
    """The arguments the memory estimate depends on, for its message."""
    text = (f"grid_shape={tuple(values['grid_shape'])}, n_uavs={values['n_uavs']}, "
            f"max_cycles={values['max_cycles']}")  # fmt: skip
    if values["comm_delay"]:
        text += f", comm_delay={values['comm_delay']}"
    return text if n_envs is None else f"n_envs={n_envs} episodes of {text}"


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
        return cls(**_shared.resolve_env("search", PARAMS, kwargs, _finish))

    def memory_parts(self, n_envs: int = 1) -> dict[str, int]:
        """Estimated bytes of ``n_envs`` episodes' arrays, by part (:func:`memory_parts`)."""
        return memory_parts(self, n_envs)

    def check_memory(self, n_envs: int = 1) -> None:
        """Refuse ``n_envs`` episodes (a vector env, a batch) whose arrays would exceed the
        memory budget (:func:`uavsurv_envs._core.params.check_memory`), before allocating.

        Raises:
            ValueError: the estimate, its largest parts and the budget.
        """
        fields = dataclasses.fields(self)  # type: ignore[arg-type]  # a dataclass made at run time
        values = {f.name: getattr(self, f.name) for f in fields}
        check_memory(_memory_text(values, n_envs), memory_parts(self, n_envs))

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
        names = agent_names(self.n_uavs)
        return names + ([GROUND_STATION] if self.ground_station is not None else [])


SearchConfig = _params.make_config(
    "SearchConfig",
    PARAMS,
    _SearchConfigBase,
    "All settings of the search env, validated and frozen (build with ``SearchConfig.create``;"
    " fields: :data:`PARAMS`).",
)
