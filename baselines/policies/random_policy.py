"""The ``random`` reference policy, for every environment of the suite."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from uavsurv_envs.validation import check_bool

from ..interface import Policy, register_policy, register_policy_factory
from .common import BatteryGuard, live_agents


@register_policy("random")
class RandomPolicy(Policy):
    """Each UAV draws uniformly among the moves its ``infos[agent]["action_mask"]`` allows.

    Works on any env of the suite (search and observation): it reads only the action mask and,
    for ``allow_stay=False``, the env's documented ``stay_action``. On the search env with
    ``flight_time`` the battery guard of :mod:`baselines.policies.common` sends a UAV home to
    recharge in time (no draw is made for a UAV under the guard).

    Args:
        allow_stay: include the stay action (default True: "uniform over available moves").
    """

    name: ClassVar[str] = "random"
    env_name: ClassVar[str] = "any"
    centralized: ClassVar[bool] = False
    solver = None

    def __init__(self, allow_stay: bool = True) -> None:
        self.allow_stay = check_bool("allow_stay", allow_stay)
        self._rng: np.random.Generator | None = None
        self._stay = 0
        self._env: Any = None
        self._guard: BatteryGuard | None = None

    def reset(self, env: Any, seed: int | None = None) -> None:
        """Seed the policy's generator; remember the env's stay action."""
        self._rng = self.make_rng(seed)
        self._stay = int(getattr(env, "stay_action", 0))
        self._env = env
        self._guard = BatteryGuard(env)

    def act(
        self, observations: Mapping[str, Any], infos: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, int]:
        """A uniformly drawn available move for every live UAV."""
        if self._rng is None:
            raise RuntimeError("random: call reset(env, seed) before act()")
        agents = live_agents(list(observations), observations, self._env)
        overrides = self._guard.update(agents, infos)[0] if self._guard is not None else {}
        actions = {}
        for agent in agents:
            if agent in overrides:
                actions[agent] = overrides[agent]
                continue
            mask = np.asarray(infos[agent]["action_mask"]).astype(bool)
            if not self.allow_stay:
                mask[self._stay] = False
            allowed = np.flatnonzero(mask)
            actions[agent] = (
                int(allowed[self._rng.integers(allowed.size)]) if allowed.size else self._stay
            )
        return actions


# The observation env's historical name for the same policy.
register_policy_factory("quadtree-random", RandomPolicy)
