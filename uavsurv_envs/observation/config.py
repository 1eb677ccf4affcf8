"""Validated, frozen configuration of the multi-scale observation environment."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from uavsurv_envs._core.quadtree import MAX_DEPTH, QuadTree
from uavsurv_envs._core.validation import (
    as_sequence,
    check_bool,
    check_choice,
    check_float,
    check_int,
    check_render_mode,
    is_sequence,
)

START_MODES = ("root", "random_leaves")
RENDER_MODES = ("human", "rgb_array")


@dataclass(frozen=True)
class ObservationConfig:
    """All settings of one environment (see :mod:`uavsurv_envs.observation_v0` for meanings).

    Build it with :meth:`create`, which validates every argument; ``start`` is normalised to
    ``"root"``, ``"random_leaves"`` or a tuple of ``(depth, row, column)`` triples.
    """

    region_size: tuple[float, float] = (4096.0, 4096.0)
    depth: int = 5
    n_uavs: int = 3
    n_targets: int = 8
    alpha: float = 0.5
    max_cycles: int = 1000
    start: str | tuple[tuple[int, int, int], ...] = "root"
    target_speed: float = 5.0
    process_noise: float = 0.1
    obs_noise: float = 1.0
    p_detect: float = 1.0
    false_alarm_rate: float = 0.0
    comm_range: float = math.inf
    action_mask_in_obs: bool = False
    render_mode: str | None = None

    @classmethod
    def create(
        cls,
        region_size: Sequence[float] = (4096.0, 4096.0),
        depth: int = 5,
        n_uavs: int = 3,
        n_targets: int = 8,
        alpha: float = 0.5,
        max_cycles: int = 1000,
        start: Any = "root",
        target_speed: float = 5.0,
        process_noise: float = 0.1,
        obs_noise: float = 1.0,
        p_detect: float = 1.0,
        false_alarm_rate: float = 0.0,
        comm_range: float = math.inf,
        action_mask_in_obs: bool = False,
        render_mode: str | None = None,
    ) -> ObservationConfig:
        """Validate the arguments and return the frozen config.

        Raises:
            ValueError: naming the argument, the value and the allowed range.
        """
        if not is_sequence(region_size) or len(region_size) != 2:
            raise ValueError(f"region_size must be a (width, height) pair, got {region_size!r}")
        region_size = as_sequence(region_size)
        size = (
            check_float("region_size[0]", region_size[0], 0.0, low_open=True),
            check_float("region_size[1]", region_size[1], 0.0, low_open=True),
        )
        depth = check_int("depth", depth, 1, MAX_DEPTH)
        n_uavs = check_int("n_uavs", n_uavs, 1)
        if isinstance(start, str):
            start_norm: str | tuple[tuple[int, int, int], ...] = check_choice(
                "start", start, START_MODES
            )
        elif is_sequence(start):
            start = as_sequence(start)
            if len(start) != n_uavs:
                raise ValueError(
                    f"start must give one (depth, row, column) node per UAV ({n_uavs}), "
                    f"got {len(start)}"
                )
            tree = QuadTree(depth, size)
            start_norm = tuple(
                tree.node(tree.check_node(f"start[{i}]", v)) for i, v in enumerate(start)
            )
        else:
            raise ValueError(
                f"start must be one of {START_MODES} or a sequence of (depth, row, column) "
                f"nodes, got {start!r}"
            )
        return cls(
            region_size=size,
            depth=depth,
            n_uavs=n_uavs,
            n_targets=check_int("n_targets", n_targets, 1),
            alpha=check_float("alpha", alpha, 0.0, 1.0),
            max_cycles=check_int("max_cycles", max_cycles, 1),
            start=start_norm,
            target_speed=check_float("target_speed", target_speed, 0.0),
            process_noise=check_float("process_noise", process_noise, 0.0),
            obs_noise=check_float("obs_noise", obs_noise, 0.0),
            p_detect=check_float("p_detect", p_detect, 0.0, 1.0),
            false_alarm_rate=check_float("false_alarm_rate", false_alarm_rate, 0.0, 1.0),
            comm_range=check_float("comm_range", comm_range, 0.0, allow_inf=True),
            action_mask_in_obs=check_bool("action_mask_in_obs", action_mask_in_obs),
            render_mode=check_render_mode(render_mode, RENDER_MODES),
        )

    @property
    def limited_comm(self) -> bool:
        """Whether ``comm_range`` restricts which measurements a UAV receives."""
        return not math.isinf(self.comm_range)
