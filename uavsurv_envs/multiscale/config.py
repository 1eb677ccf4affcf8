"""The multi-scale observation env's parameters (defined once) and its validated config,
:class:`MultiScaleConfig` (also importable as ``ObservationConfig``, its earlier name).

:data:`PARAMS` is the single source of every argument of ``observation_v0.parallel_env``: the
env constructor's signature, EzPickle, the vector env, the coordinator, the evaluation CLI's
help and the Arguments table of :mod:`uavsurv_envs.observation_v0` derive from it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from uavsurv_envs._core import params as _params
from uavsurv_envs._core import shared_params as _shared
from uavsurv_envs._core.params import KERNELS, MAX_STEPS, Param, check_memory
from uavsurv_envs._core.shared_params import INFO_FORMATS as INFO_FORMATS
from uavsurv_envs._core.shared_params import RENDER_MODES as RENDER_MODES
from uavsurv_envs._core.validation import (
    as_sequence,
    check_choice,
    check_float,
    check_int,
    choice_scalar,
    integer,
    is_sequence,
    real,
    short_repr,
)
from uavsurv_envs.multiscale.quadtree import MAX_DEPTH, N_MOVES, QuadTree, n_nodes

START_MODES = ("root", "random_leaves")

MAX_UAVS = 1000
"""Largest ``n_uavs`` of the observation env: each UAV's observation holds 4 (A - 1) teammate
features, so observations and the teammate tables grow as A**2 (memory bounds it further)."""

MAX_TARGETS = 2**16
"""Largest ``n_targets`` (memory bounds A x B further: draws, pictures and observations)."""

REGION_SIDE = (1e-3, 1e9)
"""Bounds of each side of ``region_size`` in metres."""

SPEED_RANGE = (1e-6, 1e9)
"""Bounds of a positive ``target_speed`` in metres per step (0, static start, is allowed too):
the state's velocities ``ẋ / v`` stay finite in float32."""

MAX_NOISE = 1e12
"""Largest ``process_noise`` (m² per step) and ``obs_noise`` (m²): with the other bounds, every
target state, measurement and ``state()`` entry stays finite over any episode (a velocity
drifts by at most about 40 sigma per step times 2**31 steps, far below float32's 3.4e38 after
division by the least positive speed)."""


def _region_size(name: str, value: Any, ctx: Mapping[str, Any]) -> tuple[float, float]:
    if not is_sequence(value) or len(value) != 2:
        raise ValueError(f"{name} must be a (width, height) pair, got {short_repr(value)}")
    value = as_sequence(value)
    low, high = REGION_SIDE
    return (
        check_float(f"{name}[0]", value[0], low, high, why="metres"),
        check_float(f"{name}[1]", value[1], low, high, why="metres"),
    )


def _n_targets(name: str, value: Any, ctx: Mapping[str, Any]) -> int:
    """``n_targets`` in [1, MAX_TARGETS], and the arrays of A UAVs and B targets within the
    memory budget (before anything else is built)."""
    value = check_int(name, value, 1, MAX_TARGETS)
    parts = memory_parts({"depth": ctx["depth"], "n_uavs": ctx["n_uavs"], "n_targets": value})
    check_memory(f"depth={ctx['depth']}, n_uavs={ctx['n_uavs']} with {name}={value}", parts)
    return value


def _target_speed(name: str, value: Any, ctx: Mapping[str, Any]) -> float:
    value = check_float(name, value, 0.0, SPEED_RANGE[1])
    if 0.0 < value < SPEED_RANGE[0]:
        raise ValueError(f"{name} must be 0 or >= {SPEED_RANGE[0]} (the state divides velocities "
                         f"by it), got {value}")  # fmt: skip
    return value


def _noise(name: str, value: Any, ctx: Mapping[str, Any]) -> float:
    return check_float(name, value, 0.0, MAX_NOISE, why="m², the target states stay finite")


def _start(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    plain = choice_scalar(value)
    if isinstance(plain, str):
        return check_choice(name, plain, START_MODES)
    if not is_sequence(value):
        raise ValueError(
            f"{name} must be one of {START_MODES} or a sequence of (depth, row, column) "
            f"nodes, got {short_repr(value)}"
        )
    value = as_sequence(value)
    if len(value) != ctx["n_uavs"]:
        raise ValueError(
            f"{name} must give one (depth, row, column) node per UAV ({ctx['n_uavs']}), "
            f"got {len(value)}"
        )
    tree = QuadTree(ctx["depth"], ctx["region_size"])
    return tuple(tree.node(tree.check_node(f"{name}[{i}]", v)) for i, v in enumerate(value))


PARAMS: tuple[Param, ...] = (
    _shared.SCENARIO,
    Param("region_size", (4096.0, 4096.0), "tuple[float, float]",
          "(width, height) in metres (x east, y south), each 1e-3 to 1e9; non-square gives "
          "rectangular FOVs.", _region_size),
    Param("depth", 5, "int",
          f"ε, levels of the quad-tree, 1 to {MAX_DEPTH} ((4**ε - 1)/3 nodes, 4**(ε-1) leaves).",
          integer(1, MAX_DEPTH)),
    Param("n_uavs", 3, "int", f"A, 1 to {MAX_UAVS} (and within the memory budget).",
          integer(1, MAX_UAVS)),
    Param("n_targets", 8, "int",
          f"B moving targets, 1 to {MAX_TARGETS} (and within the memory budget).", _n_targets),
    Param("alpha", 0.5, "float", "α in [0, 1]: observation time against resolution (Eq. 3.15).",
          real(0.0, 1.0)),
    Param("max_cycles", 1000, "int",
          "E, steps per episode, 1 to 2**31 - 1 (truncation; no termination).",
          integer(1, MAX_STEPS)),
    Param("start", "root", "str | list[tuple[int, int, int]]",
          '"root" (the thesis), "random_leaves" (Fig. 6.8) or A (depth, row, column) nodes.',
          _start),
    Param("target_speed", 5.0, "float",
          "initial speed in m per step, in a uniformly random direction; 0 or 1e-6 to 1e9.",
          _target_speed),
    Param("process_noise", 0.1, "float",
          "q of the process noise Q = q·I₄ (Eq. 3.2), 0 to 1e12.", _noise),
    Param("obs_noise", 1.0, "float",
          "u of the measurement noise O = u·I₂ in m² (Eq. 3.7), 0 to 1e12.", _noise),
    Param("p_detect", 1.0, "float",
          "probability that a target inside a FOV is detected (beyond the thesis).",
          real(0.0, 1.0)),
    Param("false_alarm_rate", 0.0, "float",
          "probability per UAV and step of one spurious measurement (beyond the thesis).",
          real(0.0, 1.0)),
    Param("comm_range", math.inf, "float",
          "metres between FOV centres within which a UAV hears a teammate; inf = always.",
          real(0.0, allow_inf=True)),
    _shared.action_mask_in_obs(N_MOVES),
    _shared.INFO_FORMAT,
    _shared.RENDER_MODE,
    _shared.kernel(f"the step's implementation, one of {KERNELS}: compiled (numba, the default) "
                   "or the numpy reference; both give bit-identical episodes."),
)  # fmt: skip
"""Every argument of the multi-scale observation env, in the order of its signature."""


def memory_parts(values: Mapping[str, Any], n_envs: int = 1, draw_ahead: int = 1) -> dict[str, int]:
    """Estimated bytes of the arrays of ``n_envs`` episodes of a config, by part, at their
    largest (one step's draws, sensing temporaries and observations included).

    Args:
        values: the config's values; only ``depth``, ``n_uavs`` and ``n_targets`` are needed
            (unlimited communication and no detection errors are assumed when the others are
            missing).
        n_envs: episodes stepped together.
        draw_ahead: steps of noise drawn at once (the vector env draws 16).
    """
    a, b, n = values["n_uavs"], values["n_targets"], n_envs
    limited = not math.isinf(values.get("comm_range", math.inf))
    errors = values.get("p_detect", 1.0) < 1.0 or values.get("false_alarm_rate", 0.0) > 0.0
    draws = (4 * b + 2 * a * b) * 8 * (1 + draw_ahead) + (a * b + 4 * a) * 8 * int(errors)
    return {
        # the tree's node tables (neighbours, masks, FOVs, features) and the env's node list
        "quad-tree (depth)": n_nodes(values["depth"]) * 640,
        # seen, resolutions, measurements and pictures per UAV and target, and the step's
        # normal (and uniform) draws
        "targets (n_uavs x n_targets)": n * (a * b * 80 + b * (values["depth"] * 8 + 120) + draws),
        # the sender of each receiver's measurements (limited comm_range): (N, A, A, B)
        "senders (n_uavs x n_uavs x n_targets)": n * a * a * b * 16 * int(limited),
        # the teammate tables (A, A - 1) and (N, A, A - 1, 4), links (N, A, A)
        "teammates (n_uavs x n_uavs)": 8 * a * a + n * a * a * 40,
        "observations (n_uavs x n_targets)": n * a * (18 + 4 * b + 4 * a) * 4 * 2,
    }


def _values(config: Any) -> dict[str, Any]:
    return {f.name: getattr(config, f.name) for f in dataclasses.fields(config)}


def _memory_text(values: Mapping[str, Any]) -> str:
    return f"depth={values['depth']}, n_uavs={values['n_uavs']}, n_targets={values['n_targets']}"


def _finish(values: dict[str, Any]) -> dict[str, Any]:
    """The whole memory estimate, once every argument is known."""
    check_memory(_memory_text(values), memory_parts(values))
    return values


class _MultiScaleConfigBase:
    """Derived quantities of a :class:`MultiScaleConfig` (fields: :data:`PARAMS`)."""

    comm_range: float

    @classmethod
    def create(cls, **kwargs: Any) -> MultiScaleConfig:
        """Validate ``kwargs`` (the env's arguments; missing ones take their defaults);
        ``start`` is normalised to ``"root"``, ``"random_leaves"`` or a tuple of
        ``(depth, row, column)`` triples.

        Raises:
            TypeError: an unknown argument.
            ValueError: an invalid value, naming the argument, the value and what is allowed.
        """
        return cls(**_shared.resolve_env("observation", PARAMS, kwargs, _finish))

    def memory_parts(self, n_envs: int = 1, draw_ahead: int = 1) -> dict[str, int]:
        """Estimated bytes of ``n_envs`` episodes' arrays, by part (:func:`memory_parts`)."""
        return memory_parts(_values(self), n_envs, draw_ahead)

    def check_memory(self, n_envs: int = 1, draw_ahead: int = 1) -> None:
        """Refuse ``n_envs`` episodes (a vector env, drawing ``draw_ahead`` steps of noise at
        once) whose arrays would exceed the memory budget, before allocating.

        Raises:
            ValueError: the estimate, its largest parts and the budget.
        """
        values = _values(self)
        check_memory(f"n_envs={n_envs} episodes of {_memory_text(values)}",
                     memory_parts(values, n_envs, draw_ahead))  # fmt: skip

    @property
    def limited_comm(self) -> bool:
        """Whether ``comm_range`` restricts which measurements a UAV receives."""
        return not math.isinf(self.comm_range)


MultiScaleConfig = _params.make_config(
    "MultiScaleConfig",
    PARAMS,
    _MultiScaleConfigBase,
    "All settings of the multi-scale observation env, validated and frozen (build with "
    "``MultiScaleConfig.create``; fields: :data:`PARAMS`).",
)

ObservationConfig = MultiScaleConfig
"""Alias of :class:`MultiScaleConfig`, its name up to uavsurv 0.3.0 (code and pickles use it)."""
