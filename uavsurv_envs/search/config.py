"""Validated, frozen configuration of the cooperative search environment."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from uavsurv_envs._core.merging import RECEIVER_RULES, UNVISITED_RULES
from uavsurv_envs._core.validation import (
    as_sequence,
    check_bool,
    check_cell,
    check_cells,
    check_choice,
    check_float,
    check_int,
    check_render_mode,
    check_shape2,
)

MERGES = ("none", "bu", "avg", "wiog", "sdm")
TOPOLOGIES = ("uav", "ground_station", "both")
RELAYS = ("none", "connected")
ZERO_RANGES = ("none", "same_cell")
TERMINATIONS = ("any_holder", "team")
STARTS = ("random", "ground_station")
RENDER_MODES = ("human", "rgb_array")
N_CHANNELS = 5


def check_sensor(name: str, p: Any, q: Any) -> tuple[float, float]:
    """Validate an informative binary sensor: 0.5 < p <= 1 and 0 <= q < 0.5 (section 4.2)."""
    p = check_float(f"{name} detection probability p", p)
    q = check_float(f"{name} false-alarm probability q", q)
    if not 0.5 < p:
        raise ValueError(
            f"{name} detection probability p must be > 0.5 (informative sensor), got {p}"
        )
    if not p <= 1.0:
        raise ValueError(f"{name} detection probability p must be <= 1, got {p}")
    if not 0.0 <= q:
        raise ValueError(f"{name} false-alarm probability q must be >= 0, got {q}")
    if not q < 0.5:
        raise ValueError(
            f"{name} false-alarm probability q must be < 0.5 (informative sensor), got {q}"
        )
    return p, q


@dataclass(frozen=True)
class SearchConfig:
    """All settings of :class:`~uavsurv_envs.search.env.CooperativeSearchEnv`, validated.

    Build with :meth:`create`, which checks every argument and resolves defaults
    (``max_cycles=None`` becomes ``10 * L * W``; ``sensors=None`` becomes ``n_uavs`` copies of
    ``(p, q)``). See the environment's documentation for the meaning of each field.
    """

    grid_shape: tuple[int, int]
    n_uavs: int
    n_targets: int
    target_cells: tuple[tuple[int, int], ...] | None
    start: str | tuple[tuple[int, int], ...]
    ground_station: tuple[int, int] | None
    p: float
    q: float
    sensors: tuple[tuple[float, float], ...]
    theta_plus: float
    max_cycles: int
    comm_range: float
    zero_range: str
    relay: str
    merge: str
    wiog_weight: float
    avg_unvisited: str
    merge_receivers: str
    comm_topology: str
    packet_loss: float
    termination: str
    reward_correct: float
    penalty_false: float
    penalty_time: float
    state_targets: bool
    action_mask_in_obs: bool
    render_mode: str | None
    render_map: str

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

    @classmethod
    def create(
        cls,
        *,
        grid_shape: Any = (10, 10),
        n_uavs: Any = 2,
        n_targets: Any = 1,
        target_cells: Any = None,
        start: Any = "random",
        ground_station: Any = (0, 0),
        p: Any = 0.9,
        q: Any = 0.2,
        sensors: Any = None,
        theta_plus: Any = 0.99,
        max_cycles: Any = None,
        comm_range: Any = math.inf,
        zero_range: Any = "none",
        relay: Any = "none",
        merge: Any = "bu",
        wiog_weight: Any = 0.7,
        avg_unvisited: Any = "ignore",
        merge_receivers: Any = "all",
        comm_topology: Any = "uav",
        packet_loss: Any = 0.0,
        termination: Any = "any_holder",
        reward_correct: Any = 1.0,
        penalty_false: Any = 1.0,
        penalty_time: Any = 0.01,
        state_targets: Any = False,
        action_mask_in_obs: Any = False,
        render_mode: Any = None,
        render_map: Any = "uav_0",
    ) -> SearchConfig:
        grid_shape = check_shape2("grid_shape", grid_shape)
        n_cells = grid_shape[0] * grid_shape[1]
        n_uavs = check_int("n_uavs", n_uavs, 1)
        n_targets = check_int("n_targets", n_targets, 0, n_cells)
        if target_cells is not None:
            target_cells = check_cells("target_cells", target_cells, grid_shape, distinct=True)
            if len(target_cells) != n_targets:
                raise ValueError(
                    f"target_cells must contain n_targets={n_targets} cells, "
                    f"got {len(target_cells)}"
                )
        if ground_station is not None:
            ground_station = check_cell("ground_station", ground_station, grid_shape)
        if isinstance(start, str):
            start = str(check_choice("start", start, STARTS))
            if start == "ground_station" and ground_station is None:
                raise ValueError("start='ground_station' needs a ground_station cell, got None")
        else:
            start = check_cells("start", start, grid_shape, length=n_uavs)
        p, q = check_sensor("sensor", p, q)
        if sensors is None:
            sensors = ((p, q),) * n_uavs
        else:
            sensors = as_sequence(sensors)
            if not isinstance(sensors, (list, tuple)) or len(sensors) != n_uavs:
                raise ValueError(
                    f"sensors must be a list of n_uavs={n_uavs} (p, q) pairs, got {sensors!r}"
                )
            checked = []
            for i, pair in enumerate(sensors):
                if not isinstance(pair, (list, tuple)) or len(pair) != 2:
                    raise ValueError(f"sensors[{i}] must be a (p, q) pair, got {pair!r}")
                checked.append(check_sensor(f"sensors[{i}]", pair[0], pair[1]))
            sensors = tuple(checked)
        theta_plus = check_float("theta_plus", theta_plus, 0.5, 1.0, low_open=True, high_open=True)
        if max_cycles is None:
            max_cycles = 10 * n_cells
        max_cycles = check_int("max_cycles", max_cycles, 1)
        comm_range = check_float("comm_range", comm_range, 0.0, allow_inf=True)
        zero_range = check_choice("zero_range", zero_range, ZERO_RANGES)
        relay = check_choice("relay", relay, RELAYS)
        merge = check_choice("merge", merge, MERGES)
        wiog_weight = check_float("wiog_weight", wiog_weight, 0.0, 1.0)
        avg_unvisited = check_choice("avg_unvisited", avg_unvisited, UNVISITED_RULES)
        merge_receivers = check_choice("merge_receivers", merge_receivers, RECEIVER_RULES)
        comm_topology = check_choice("comm_topology", comm_topology, TOPOLOGIES)
        if comm_topology != "uav" and ground_station is None:
            raise ValueError(
                f"comm_topology={comm_topology!r} needs a ground_station cell, got None"
            )
        packet_loss = check_float("packet_loss", packet_loss, 0.0, 1.0, high_open=True)
        termination = check_choice("termination", termination, TERMINATIONS)
        reward_correct = check_float("reward_correct", reward_correct, 0.0)
        penalty_false = check_float("penalty_false", penalty_false, 0.0)
        penalty_time = check_float("penalty_time", penalty_time, 0.0)
        state_targets = check_bool("state_targets", state_targets)
        action_mask_in_obs = check_bool("action_mask_in_obs", action_mask_in_obs)
        render_mode = check_render_mode(render_mode, RENDER_MODES)
        holders = [f"uav_{i}" for i in range(n_uavs)]
        if ground_station is not None:
            holders.append("ground_station")
        render_map = check_choice("render_map", render_map, holders)
        return cls(
            grid_shape=grid_shape,
            n_uavs=n_uavs,
            n_targets=n_targets,
            target_cells=target_cells,
            start=start,
            ground_station=ground_station,
            p=p,
            q=q,
            sensors=sensors,
            theta_plus=theta_plus,
            max_cycles=max_cycles,
            comm_range=comm_range,
            zero_range=zero_range,
            relay=relay,
            merge=merge,
            wiog_weight=wiog_weight,
            avg_unvisited=avg_unvisited,
            merge_receivers=merge_receivers,
            comm_topology=comm_topology,
            packet_loss=packet_loss,
            termination=termination,
            reward_correct=reward_correct,
            penalty_false=penalty_false,
            penalty_time=penalty_time,
            state_targets=state_targets,
            action_mask_in_obs=action_mask_in_obs,
            render_mode=render_mode,
            render_map=render_map,
        )
