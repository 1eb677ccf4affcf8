"""The agents' names, one rule for both envs, their vector envs and their renderers."""

from __future__ import annotations

GROUND_STATION = "ground_station"
"""The ground station's holder name (search env, section 3.2.6)."""


def agent_name(i: int) -> str:
    """The PettingZoo name of UAV ``i``: ``"uav_i"``."""
    return f"uav_{int(i)}"


def agent_names(n: int) -> list[str]:
    """``possible_agents`` of a team of ``n`` UAVs: ``["uav_0", ..., "uav_{n-1}"]``."""
    return [agent_name(i) for i in range(int(n))]
