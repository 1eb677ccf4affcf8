"""The multi-scale observation env's parameters (defined once) and its validated config.

:data:`PARAMS` is the single source of every argument of ``observation_v0.parallel_env``: the
env constructor's signature, EzPickle, the vector env, the coordinator, the evaluation CLI's
help and the Arguments table of :mod:`uavsurv_envs.observation_v0` derive from it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from uavsurv_envs import scenarios as _scenarios
from uavsurv_envs._core import params as _params
from uavsurv_envs._core.params import DEFAULT_KERNEL, KERNELS, Param, check_kernel
from uavsurv_envs.multiscale.quadtree import MAX_DEPTH, QuadTree
from uavsurv_envs.validation import (
    as_sequence,
    boolean,
    check_choice,
    check_float,
    choice,
    integer,
    is_sequence,
    real,
    render_mode,
)

START_MODES = ("root", "random_leaves")
RENDER_MODES = ("human", "rgb_array")
INFO_FORMATS = ("python", "arrays")


def _region_size(name: str, value: Any, ctx: Mapping[str, Any]) -> tuple[float, float]:
    if not is_sequence(value) or len(value) != 2:
        raise ValueError(f"{name} must be a (width, height) pair, got {value!r}")
    value = as_sequence(value)
    return (
        check_float(f"{name}[0]", value[0], 0.0, low_open=True),
        check_float(f"{name}[1]", value[1], 0.0, low_open=True),
    )


def _start(name: str, value: Any, ctx: Mapping[str, Any]) -> Any:
    if isinstance(value, str):
        return START_MODES[START_MODES.index(check_choice(name, value, START_MODES))]
    if not is_sequence(value):
        raise ValueError(
            f"{name} must be one of {START_MODES} or a sequence of (depth, row, column) "
            f"nodes, got {value!r}"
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
    Param("scenario", None, "str | None",
          "a preset of uavsurv_envs.scenarios; the other arguments override its values.",
          lambda n, v, c: _scenarios.check(n, v, c)),
    Param("region_size", (4096.0, 4096.0), "tuple[float, float]",
          "(width, height) in metres (x east, y south); non-square gives rectangular FOVs.",
          _region_size),
    Param("depth", 5, "int",
          f"ε, levels of the quad-tree, 1 to {MAX_DEPTH} ((4**ε - 1)/3 nodes, 4**(ε-1) leaves).",
          integer(1, MAX_DEPTH)),
    Param("n_uavs", 3, "int", "A.", integer(1)),
    Param("n_targets", 8, "int", "B moving targets.", integer(1)),
    Param("alpha", 0.5, "float", "α in [0, 1]: observation time against resolution (Eq. 3.15).",
          real(0.0, 1.0)),
    Param("max_cycles", 1000, "int", "E, steps per episode (truncation; no termination).",
          integer(1)),
    Param("start", "root", "str | list[tuple[int, int, int]]",
          '"root" (the thesis), "random_leaves" (Fig. 6.8) or A (depth, row, column) nodes.',
          _start),
    Param("target_speed", 5.0, "float",
          "initial speed in m per step, in a uniformly random direction.", real(0.0)),
    Param("process_noise", 0.1, "float", "q of the process noise Q = q·I₄ (Eq. 3.2).",
          real(0.0)),
    Param("obs_noise", 1.0, "float", "u of the measurement noise O = u·I₂ in m² (Eq. 3.7).",
          real(0.0)),
    Param("p_detect", 1.0, "float",
          "probability that a target inside a FOV is detected (beyond the thesis).",
          real(0.0, 1.0)),
    Param("false_alarm_rate", 0.0, "float",
          "probability per UAV and step of one spurious measurement (beyond the thesis).",
          real(0.0, 1.0)),
    Param("comm_range", math.inf, "float",
          "metres between FOV centres within which a UAV hears a teammate; inf = always.",
          real(0.0, allow_inf=True)),
    Param("action_mask_in_obs", False, "bool",
          "observations become Dict(observation=Box, action_mask=Box(0, 1, (14,), int8)).",
          boolean()),
    Param("info_format", "python", "str",
          'infos as Python values ("python") or fixed-shape arrays for TorchRL ("arrays").',
          choice(INFO_FORMATS)),
    Param("render_mode", None, "str | None", '"rgb_array" or "human".',
          render_mode(RENDER_MODES)),
    Param("kernel", DEFAULT_KERNEL, "str",
          f"the step's implementation, one of {KERNELS}: compiled (numba, the default) or the "
          "numpy reference; both give bit-identical episodes.",
          check_kernel),
)  # fmt: skip
"""Every argument of the multi-scale observation env, in the order of its signature."""


class _ObservationConfigBase:
    """Derived quantities of an :class:`ObservationConfig` (fields: :data:`PARAMS`)."""

    comm_range: float

    @classmethod
    def create(cls, **kwargs: Any) -> ObservationConfig:
        """Validate ``kwargs`` (the env's arguments; missing ones take their defaults);
        ``start`` is normalised to ``"root"``, ``"random_leaves"`` or a tuple of
        ``(depth, row, column)`` triples.

        Raises:
            TypeError: an unknown argument.
            ValueError: an invalid value, naming the argument, the value and what is allowed.
        """
        kwargs = _scenarios.apply("observation", kwargs)
        return cls(**_params.resolve(PARAMS, kwargs, "the observation env"))

    @property
    def limited_comm(self) -> bool:
        """Whether ``comm_range`` restricts which measurements a UAV receives."""
        return not math.isinf(self.comm_range)


ObservationConfig = _params.make_config(
    "ObservationConfig",
    PARAMS,
    _ObservationConfigBase,
    "All settings of the multi-scale observation env, validated and frozen (build with "
    "``ObservationConfig.create``; fields: :data:`PARAMS`).",
)
