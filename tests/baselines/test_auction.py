"""The market-based ``auction`` baseline (baselines.policies.auction): its rules on hand-made
cases, determinism, and its place among the policies."""

from __future__ import annotations

import numpy as np
import pytest

from baselines import available_policies, make_policy
from baselines.base import describe_policies
from baselines.evaluate import run_episode
from baselines.policies.auction import AuctionPolicy, link_groups, sequential_auction
from uavsurv_envs import search_v0
from uavsurv_envs.search.actions import SOUTH, STAY, WEST

INF = np.inf


def parallel_env(**kwargs):
    """The search env with Python-value infos (cells as tuples, neighbours by name, the episode
    statistics in the last infos), which these tests read; the policies' decisions under the
    default array infos are the same (test_policies_decide_alike_under_both_info_formats)."""
    return search_v0.parallel_env(**{"info_format": "python", **kwargs})


class MapEnv:
    """A real env whose maps are replaced by hand-made ones."""

    def __init__(self, env, beliefs):
        self._env, self._beliefs = env, beliefs

    def __getattr__(self, name):
        return getattr(self._env, name)

    def belief(self, name):
        return self._beliefs[name].copy()


def auction_step(cells, beliefs, linked=True, shape=(3, 4), **policy_kwargs):
    """One act() of the auction on hand-made maps; returns (actions, goals)."""
    policy = make_policy("auction", **policy_kwargs)
    env = parallel_env(**policy.env_kwargs({"grid_shape": shape, "n_uavs": len(cells)}))
    env.reset(seed=0)
    agents = list(env.possible_agents)
    policy.reset(MapEnv(env, dict(zip(agents, beliefs, strict=True))), seed=0)
    infos = {
        a: {"cell": cell, "neighbours": tuple(b for b in agents if b != a) if linked else (),
            "action_mask": np.ones(5, dtype=np.int8)}
        for a, cell in zip(agents, cells, strict=True)
    }  # fmt: skip
    actions = policy.act(dict.fromkeys(agents), infos)
    return actions, policy.goals


def test_registered_with_a_one_line_description_and_ddi_s_settings():
    assert "auction" in available_policies()
    assert describe_policies()["auction"].startswith("Market-based search")
    policy = make_policy("auction")
    assert isinstance(policy, AuctionPolicy) and not policy.centralized and policy.solver is None
    assert dict(policy.required_env_kwargs) == dict(make_policy("DDI").required_env_kwargs)
    with pytest.raises(ValueError, match="theta_minus"):
        make_policy("auction", theta_minus=0.0)


def test_link_groups_are_the_connected_components():
    infos = {
        "uav_0": {"neighbours": ("uav_2", "ground_station")},
        "uav_1": {"neighbours": ()},
        "uav_2": {"neighbours": ("uav_0", "uav_3")},
        "uav_3": {"neighbours": ("uav_2",)},
    }
    agents = ["uav_0", "uav_1", "uav_2", "uav_3"]
    assert link_groups(agents, infos) == [["uav_0", "uav_2", "uav_3"], ["uav_1"]]
    assert link_groups(["uav_0", "uav_1", "uav_3"], infos) == [["uav_0"], ["uav_1"], ["uav_3"]]


def test_sequential_auction_lowest_bid_first_then_index_then_cell():
    a = np.array([3.0, 1.0, INF, 2.0])
    b = np.array([0.5, 1.0, 4.0, INF])
    assert sequential_auction({"a": [a], "b": [b]}) == {"a": 1, "b": 0}  # b's 0.5 goes first
    # equal bids for the only item: the first bidder gets it, the other its fallback tier
    one = np.array([INF, 2.0, INF, INF])
    fallback = np.array([5.0, INF, 5.0, 9.0])
    won = sequential_auction({"a": [one, fallback], "b": [one, fallback]})
    assert won == {"a": 1, "b": 0}  # b: lowest cell index among its equal fallback bids
    taken = np.array([False, True, False, False])
    assert sequential_auction({"a": [one]}, taken) == {"a": None}  # nothing left to win


def test_two_linked_uavs_split_the_cells_by_their_bids():
    # Cells of 3 x 4; candidates (P >= 0.5) at (0,1), (1,1), (2,2) with P = 0.5, (2,0) with 0.9;
    # the rest 0.1. UAV 0 at (0,0), UAV 1 at (2,1). Bids (1 + d) / P:
    #   UAV 0: (2,0) 3/0.9 = 3.33, (0,1) 2/0.5 = 4, (1,1) 6, (2,2) 10
    #   UAV 1: (2,0) 2/0.9 = 2.22, (1,1) 4, (2,2) 4, (0,1) 6
    belief = np.full((3, 4), 0.1)
    belief[0, 1] = belief[1, 1] = belief[2, 2] = 0.5
    belief[2, 0] = 0.9
    actions, goals = auction_step([(0, 0), (2, 1)], [belief, belief])
    # Round 1: UAV 1's 2.22 for (2,0) is the lowest bid; round 2: UAV 0's 4 for (0,1).
    assert goals == {"uav_0": (0, 1), "uav_1": (2, 0)}
    assert actions == {"uav_0": 4, "uav_1": WEST}
    # Unlinked, each UAV is a market of its own: both buy (2,0).
    actions, goals = auction_step([(0, 0), (2, 1)], [belief, belief], linked=False)
    assert goals == {"uav_0": (2, 0), "uav_1": (2, 0)}
    assert actions == {"uav_0": SOUTH, "uav_1": WEST}


def test_each_uav_bids_from_its_own_map_and_ties_go_to_the_lower_index():
    # 1 x 5: UAVs at both ends, one candidate in the middle, equidistant: UAV 0 wins it; UAV 1
    # has no candidate left and takes its fallback, its own cell (bid 1 / 0.1): it stays.
    belief = np.full((1, 5), 0.1)
    belief[0, 2] = 0.5
    actions, goals = auction_step([(0, 0), (0, 4)], [belief, belief], shape=(1, 5))
    assert goals == {"uav_0": (0, 2), "uav_1": (0, 4)} and actions["uav_1"] == STAY
    # UAV 1's own map has resolved the middle cell and raised (0,3): no conflict left.
    other = belief.copy()
    other[0, 2], other[0, 3] = 0.1, 0.6
    _, goals = auction_step([(0, 0), (0, 4)], [belief, other], shape=(1, 5))
    assert goals == {"uav_0": (0, 2), "uav_1": (0, 3)}


def test_a_positive_cell_is_bought_again():
    belief = np.full((3, 4), 0.5)
    belief[0, 0] = 0.82  # one positive reading where UAV 0 is: 1 / 0.82 beats 2 / 0.5
    actions, goals = auction_step([(0, 0), (2, 3)], [belief, belief])
    assert goals["uav_0"] == (0, 0) and actions["uav_0"] == STAY


def test_goals_are_kept_until_reached_unless_resolved_or_outbid():
    policy = make_policy("auction")
    env = parallel_env(**policy.env_kwargs({"grid_shape": (5, 5), "n_uavs": 2}))
    obs, infos = env.reset(seed=0)
    policy.reset(env, seed=0)
    changes = 0
    while env.agents and env.t < 40:
        before = policy.goals
        actions = policy.act(obs, infos)
        after = policy.goals
        for agent in actions:
            goal = before[agent]
            if goal is None or goal == infos[agent]["cell"] or after[agent] == goal:
                continue
            changes += 1
            still_open = 0.5 <= env.belief(agent)[goal] < env.config.theta_plus
            taken = any(g == goal for a, g in after.items() if a != agent)
            assert not still_open or taken, (env.t, agent, goal)
        obs, _, _, _, infos = env.step(actions)
    assert env.t > 5


@pytest.mark.parametrize(
    "env_kwargs",
    [
        {},
        {"no_fly_cells": [(1, 2), (2, 2), (3, 2)], "flight_time": 20, "recharge_steps": 2},
        {"comm_range": 2.0, "comm_delay": 1, "uav_failure_prob": 0.01},
    ],
)
def test_deterministic_per_seed(env_kwargs):
    kw = {"grid_shape": (6, 6), "n_uavs": 3, "max_cycles": 120, **env_kwargs}
    rows = [run_episode("auction", kw, seed) for seed in (0, 0, 1)]
    assert rows[0] == rows[1]
    assert rows[0]["search_time"] >= 1 and rows[2]["search_time"] >= 1


def test_finds_the_target_on_the_chapter_5_set_up():
    kw = {"grid_shape": (10, 10), "n_uavs": 3, "comm_range": 14.0, "max_cycles": 400}
    rows = [run_episode("auction", kw, seed) for seed in range(10)]
    assert sum(r["terminated"] for r in rows) == 10
    assert np.mean([r["search_time"] for r in rows]) < 100
